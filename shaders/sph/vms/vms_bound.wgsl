// The VMS time-step bound per fluid particle at v^n: min(h / |v|,
// sqrt(h / |g|)), or -1 (a non-finite velocity) / -2 (faster than
// max_speed) to flag divergence through the minimum. Others: no bound.

#import dispatch
#import particle
#import vms

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> prm_in: Isph;
@group(0) @binding(2) var<storage, read> vms_in: Vms;
@group(0) @binding(3) var<storage, read> kind: array<u32>;
@group(0) @binding(4) var<storage, read> vel: array<vecd>;
@group(0) @binding(5) var<storage, read_write> dt_bound: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;
var<private> prm: Isph;
var<private> vms: Vms;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    prm = prm_in;
    vms = vms_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    var bound = 3.0e38;
    if kind[i] == KIND_FLUID && !is_halo(count, i) {
        let speed = length(vel[i]);
        // From rest, the free fall over h bounds the first step too.
        let fall = sqrt(prm.h / max(length(prm.gravity.xyz), 1e-30));
        bound = min(prm.h / max(speed, 1e-30), fall);
        if !finite(speed) {
            bound = -1.0;
        } else if speed > vms.max_speed {
            bound = -2.0;
        }
    }
    dt_bound[i] = bound;
}
