// ISPH predictor for fluid particles: v* = v^n + dt a (viscosity and
// gravity). Positions stay at x^n: the pressure equation is posed there
// (posing it at x* = x^n + dt v* shifts the fluid against the walls by
// dt^2 g and biases a tank at rest by ~5 %).

#import dispatch
#import particle
#import isph

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> prm_in: Isph;
@group(0) @binding(2) var<storage, read> kind: array<u32>;
@group(0) @binding(3) var<storage, read> acc: array<vecd>;
@group(0) @binding(4) var<storage, read_write> vel: array<vecd>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;
var<private> prm: Isph;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    prm = prm_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_FLUID {
        return;
    }
    vel[i] += prm.dt * acc[i];
}
