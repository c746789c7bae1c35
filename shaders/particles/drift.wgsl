// x += v dt in double-single form: the building block of every position
// update, exact to ~1e-14 relative however far the particle is from the
// origin.

#import dispatch
#import particle
#import ds

struct Params {
    dt: f32,
}

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> prm_in: Params;
@group(0) @binding(2) var<storage, read> vel: array<vecd>;
@group(0) @binding(3) var<storage, read_write> pos_hi: array<vecd>;
@group(0) @binding(4) var<storage, read_write> pos_lo: array<vecd>;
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
    let p = ds_add(pos_hi[i], pos_lo[i], vel[i] * prm.dt, count.one);
    pos_hi[i] = p.hi;
    pos_lo[i] = p.lo;
}
