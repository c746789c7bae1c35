// Deterministic reductions of f32 arrays: each workgroup folds a fixed
// block of ITEMS * WG elements in a fixed tree, writing one partial per
// block; `linalg::Reducer` repeats that until one value is left. The order
// of operations depends only on n, so reruns give the same bits.

#import dispatch
#import reduce_block

@group(0) @binding(0) var<storage, read> level: Level;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read_write> partial: array<f32>;
// Only the dot product's first level reads b.
@group(0) @binding(3) var<storage, read> b: array<f32>;

@compute @workgroup_size(WG)
fn sum(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
       @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    let v = tree(OP_SUM, fold(OP_SUM, g, lid), lid);
    if lid == 0u {
        partial[g] = v;
    }
}

@compute @workgroup_size(WG)
fn max_value(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    let v = tree(OP_MAX, fold(OP_MAX, g, lid), lid);
    if lid == 0u {
        partial[g] = v;
    }
}

@compute @workgroup_size(WG)
fn min_value(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    let v = tree(OP_MIN, fold(OP_MIN, g, lid), lid);
    if lid == 0u {
        partial[g] = v;
    }
}

// First level of a dot product: sums a[i] * b[i].
@compute @workgroup_size(WG)
fn dot_product(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    var acc = 0.0;
    for (var k = 0u; k < ITEMS; k++) {
        let i = (g * ITEMS + k) * WG + lid;
        if i < level.n {
            acc += a[i] * b[i];
        }
    }
    let v = tree(OP_SUM, acc, lid);
    if lid == 0u {
        partial[g] = v;
    }
}
