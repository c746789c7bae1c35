// Transfers between two cell levels (piecewise constant, R = P^T):
//   restrict: coarse[C] = sum of fine[c] over the 2^d children c of C
//   prolong:  fine[c] += fine_level.scale * coarse[parent(c)]
// One thread per destination cell, so neither needs atomics. On windows of
// the levels (a rank's cells and halo) a rank's own cells find their
// children and parents within the windows; halo cells may not, and are
// overwritten by the halo exchange.

#import dispatch
#import stencil

@group(0) @binding(0) var<storage, read> fine: Level;
@group(0) @binding(1) var<storage, read> coarse: Level;
@group(0) @binding(2) var<storage, read> from_level: array<f32>;
@group(0) @binding(3) var<storage, read_write> to_level: array<f32>;

@compute @workgroup_size(WG)
fn restrict_sum(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= coarse.n {
        return;
    }
    let cc = level_cell(coarse, i);
    var sum = 0.0;
    for (var ch = 0u; ch < (1u << DIM); ch++) {
        var f = 2 * cc;
        for (var a = 0u; a < DIM; a++) {
            f[a] += i32((ch >> a) & 1u);
        }
        if level_inside(fine, f) {
            sum += from_level[level_key(fine, f)];
        }
    }
    to_level[i] = sum;
}

@compute @workgroup_size(WG)
fn prolong(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= fine.n {
        return;
    }
    let parent = level_cell(fine, i) >> uvecd(1u);
    if level_inside(coarse, parent) {
        to_level[i] += fine.scale * from_level[level_key(coarse, parent)];
    }
}
