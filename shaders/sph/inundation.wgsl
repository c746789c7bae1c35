// Inundation maps, every step: each own fluid particle raises the highest
// water surface (its vertical coordinate plus dx/2) and the highest speed
// seen in its map column. Maxima of floats as u32 atomics on an
// order-preserving encoding (no float atomics); a maximum is independent of
// the order of the atomics, so the maps repeat bit for bit.

#import dispatch
#import particle

struct Map {
    // Lower corner of the map relative to the particles' origin (x, y).
    lo: vec2<f32>,
    inv_cell: f32,
    half_dx: f32,
    cells: vec2<u32>,
}

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> map: Map;
@group(0) @binding(2) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(4) var<storage, read> vel: array<vecd>;
@group(0) @binding(5) var<storage, read> kind: array<u32>;
@group(0) @binding(6) var<storage, read_write> surface: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> speed: array<atomic<u32>>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;

// Monotone in x: negative floats flipped below the positive ones; 0 stays
// below every float (the never-wet value).
fn ordered(x: f32) -> u32 {
    let b = bitcast<u32>(x);
    return select(b | 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_FLUID || is_halo(count, i) {
        return;
    }
    let p = pos_hi[i] + pos_lo[i];
    let v = DIM - 1u;
    let fx = floor((p[0] - map.lo.x) * map.inv_cell);
    var fy = 0.0;
    if DIM == 3u {
        fy = floor((p[1] - map.lo.y) * map.inv_cell);
    }
    if fx < 0.0 || fy < 0.0 || fx >= f32(map.cells.x) || fy >= f32(map.cells.y) {
        return;
    }
    let k = u32(fy) * map.cells.x + u32(fx);
    atomicMax(&surface[k], ordered(p[v] + map.half_dx));
    atomicMax(&speed[k], bitcast<u32>(length(vel[i])));
}
