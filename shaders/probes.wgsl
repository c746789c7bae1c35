// Probes, one workgroup each (fixed-order tree reductions, so the values
// repeat bit for bit):
//  - pressure at a point: Shepard interpolation from fluid particles,
//    sum p_f W V_f / sum W V_f with V_f = m_f / rho_f;
//  - water level at a gauge: the top of the highest fluid particle within
//    dx horizontally (z + dx/2), above the probe's bottom; 0 when dry.
// Probe positions are relative to the domain origin; `pos.w` holds the
// level probe's bottom.

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland

struct ProbeDef {
    pos: vec4<f32>,
    kind: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct Params {
    inv_h: f32,
    norm: f32,
    support2: f32,
    dx: f32,
}

const PROBE_PRESSURE: u32 = 0u;

@group(0) @binding(0) var<uniform> grid: Grid;
@group(0) @binding(1) var<uniform> prm: Params;
@group(0) @binding(2) var<storage, read> probes: array<ProbeDef>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> density: array<f32>;
@group(0) @binding(7) var<storage, read> pressure: array<f32>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> kind: array<u32>;
@group(0) @binding(10) var<storage, read_write> values: array<f32>;

var<workgroup> red_a: array<f32, WG>;
var<workgroup> red_b: array<f32, WG>;

fn pressure_sums(p: vecd, t: u32) -> vec2<f32> {
    var acc = vec2<f32>(0.0);
    if t >= grid.n_strips {
        return acc;
    }
    let r = strip_range(cell_of(p), t);
    for (var j = r.x; j < r.y; j++) {
        if kind[j] != KIND_FLUID {
            continue;
        }
        let d = p - pos_hi[j] - pos_lo[j];
        let r2 = dot(d, d);
        if r2 < prm.support2 {
            let wv = wendland(sqrt(r2), prm.inv_h, prm.norm) * mass[j] / density[j];
            acc += vec2<f32>(pressure[j] * wv, wv);
        }
    }
    return acc;
}

fn level_max(p: vecd, t: u32) -> f32 {
    let v = DIM - 1u;
    let dims = ivecd_of(grid.dims);
    let columns = select(9u, 3u, DIM == 2u);
    let items = u32(dims[v]) * columns;
    var top = -1e30;
    let base = cell_of(p);
    for (var it = t; it < items; it += WG) {
        var c = base;
        c[v] = i32(it / columns);
        let col = it % columns;
        c[0] += i32(col % 3u) - 1;
        if DIM == 3u {
            c[1] += i32(col / 3u) - 1;
        }
        var inside = true;
        for (var a = 0u; a < DIM; a++) {
            inside = inside && c[a] >= 0 && c[a] < dims[a];
        }
        if !inside {
            continue;
        }
        let k = key_of(c);
        for (var j = cell_start[k]; j < cell_start[k + 1u]; j++) {
            if kind[j] != KIND_FLUID {
                continue;
            }
            let x = pos_hi[j] + pos_lo[j];
            var d = x - p;
            d[v] = 0.0;
            if dot(d, d) < prm.dx * prm.dx {
                top = max(top, x[v]);
            }
        }
    }
    return top;
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let probe = probes[flat_group(wid, nwg)];
    let p = vecd_of(probe.pos);
    let is_pressure = probe.kind == PROBE_PRESSURE;
    if is_pressure {
        let s = pressure_sums(p, lid);
        red_a[lid] = s.x;
        red_b[lid] = s.y;
    } else {
        red_a[lid] = level_max(p, lid);
    }
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if lid < s {
            if is_pressure {
                red_a[lid] += red_a[lid + s];
                red_b[lid] += red_b[lid + s];
            } else {
                red_a[lid] = max(red_a[lid], red_a[lid + s]);
            }
        }
        workgroupBarrier();
    }
    if lid == 0u {
        var value = 0.0;
        if is_pressure {
            if red_b[0] > 0.0 {
                value = red_a[0] / red_b[0];
            }
        } else {
            value = max(red_a[0] + 0.5 * prm.dx - probe.pos.w, 0.0);
        }
        values[flat_group(wid, nwg)] = value;
    }
}
