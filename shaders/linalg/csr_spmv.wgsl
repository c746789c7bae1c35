// y = A x for a sparse matrix in compressed sparse rows, one thread per
// row (the general operator of the solver tests and of matrix exports),
// and the matrix diagonal for Jacobi.

#import dispatch

struct Rows {
    n: u32,
}

@group(0) @binding(0) var<storage, read> rows: Rows;
@group(0) @binding(1) var<storage, read> row_start: array<u32>;
@group(0) @binding(2) var<storage, read> col: array<u32>;
@group(0) @binding(3) var<storage, read> val: array<f32>;
@group(0) @binding(4) var<storage, read> x: array<f32>;
@group(0) @binding(5) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(WG)
fn spmv(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= rows.n {
        return;
    }
    var acc = 0.0;
    for (var k = row_start[i]; k < row_start[i + 1u]; k++) {
        acc += val[k] * x[col[k]];
    }
    y[i] = acc;
}
