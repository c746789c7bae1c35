// A piston wave maker's step: its wall particles (a contiguous id range)
// move by the paddle's displacement along x and take its velocity.

#import dispatch
#import particle
#import ds

struct Piston {
    // First and end id of the paddle's particles.
    ids: vec2<u32>,
    // Displacement this step and the paddle's velocity now [m, m/s].
    shift: f32,
    speed: f32,
}

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> piston: Piston;
@group(0) @binding(2) var<storage, read> id: array<u32>;
@group(0) @binding(3) var<storage, read_write> pos_hi: array<vecd>;
@group(0) @binding(4) var<storage, read_write> pos_lo: array<vecd>;
@group(0) @binding(5) var<storage, read_write> vel: array<vecd>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || id[i] < piston.ids.x || id[i] >= piston.ids.y {
        return;
    }
    var d = vecd(0.0);
    d[0] = piston.shift;
    let p = ds_add(pos_hi[i], pos_lo[i], d, count.one);
    pos_hi[i] = p.hi;
    pos_lo[i] = p.lo;
    var v = vecd(0.0);
    v[0] = piston.speed;
    vel[i] = v;
}
