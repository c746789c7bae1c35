// The colour field of every fluid particle, as two arrays whose min and max
// reductions give the automatic colour range (+/-3e38 elsewhere, so walls
// and out-of-domain particles never set it).

#import dispatch
#import particle

struct Params {
    // 0 speed, 1 pressure, 2 density, 3 kind
    field: u32,
}

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> prm_in: Params;
@group(0) @binding(2) var<storage, read> vel: array<vecd>;
@group(0) @binding(3) var<storage, read> pressure: array<f32>;
@group(0) @binding(4) var<storage, read> density: array<f32>;
@group(0) @binding(5) var<storage, read> kind: array<u32>;
@group(0) @binding(6) var<storage, read_write> lo: array<f32>;
@group(0) @binding(7) var<storage, read_write> hi: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;
var<private> prm: Params;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    prm = prm_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    if kind[i] != KIND_FLUID {
        lo[i] = 3.0e38;
        hi[i] = -3.0e38;
        return;
    }
    var v = 0.0;
    switch prm.field {
        case 0u: { v = length(vel[i]); }
        case 1u: { v = pressure[i]; }
        case 2u: { v = density[i]; }
        default: { v = 0.0; }
    }
    lo[i] = v;
    hi[i] = v;
}
