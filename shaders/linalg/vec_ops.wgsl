// Vector updates of the Krylov solvers, with their scalars read from a small
// GPU buffer (so an iteration needs no host round trip):
//   axpy:  y += s[A] * x
//   axmy:  y -= s[A] * x
//   xpby:  y = x + s[A] * y
//   diag:  y = c * x elementwise (c the inverse diagonal: Jacobi)
//   diag_add: y += c * x elementwise (a damped Jacobi sweep)
// `slot` picks the scalar: coef[slot]; `diag` reads coef as a vector.

#import dispatch

struct Op {
    n: u32,
    slot: u32,
}

@group(0) @binding(0) var<storage, read> op: Op;
@group(0) @binding(1) var<storage, read> coef: array<f32>;
@group(0) @binding(2) var<storage, read> x: array<f32>;
@group(0) @binding(3) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(WG)
fn axpy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < op.n {
        y[i] += coef[op.slot] * x[i];
    }
}

@compute @workgroup_size(WG)
fn axmy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < op.n {
        y[i] -= coef[op.slot] * x[i];
    }
}

@compute @workgroup_size(WG)
fn xpby(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < op.n {
        y[i] = x[i] + coef[op.slot] * y[i];
    }
}

@compute @workgroup_size(WG)
fn diag(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < op.n {
        y[i] = coef[i] * x[i];
    }
}

@compute @workgroup_size(WG)
fn diag_add(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < op.n {
        y[i] += coef[i] * x[i];
    }
}

