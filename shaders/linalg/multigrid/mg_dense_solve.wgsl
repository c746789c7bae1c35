// x = A^-1 b on the coarsest cell level with the inverse from
// `mg_dense_factor`, one thread per row.

#import dispatch
#import stencil

@group(0) @binding(0) var<storage, read> lv: Level;
@group(0) @binding(1) var<storage, read> inv: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= lv.n {
        return;
    }
    var sum = 0.0;
    for (var j = 0u; j < lv.n; j++) {
        sum += inv[i * lv.n + j] * b[j];
    }
    x[i] = sum;
}
