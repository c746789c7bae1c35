// Damped Jacobi sweep and residual on one cell level of the multigrid:
//   jacobi:   out = x + omega (b - A x) / a_cc   (0 where a_cc <= 0: an
//             empty cell, which has no unknowns)
//   residual: out = b - A x

#import dispatch
#import stencil

@group(0) @binding(0) var<storage, read> lv: Level;
@group(0) @binding(1) var<storage, read> stencil: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read> x: array<f32>;
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

// A x at cell `key` of the level: the offsets in index order (an
// odometer, not a division per entry), zero couplings skipped.
fn stencil_apply(lv: Level, key: u32, c: ivecd) -> f32 {
    let r = i32(lv.radius);
    var o = ivecd(-r);
    var sum = 0.0;
    for (var k = 0u; k < lv.stencil; k++) {
        let a_k = stencil[key * lv.stencil + k];
        let nb = c + o;
        if a_k != 0.0 && level_inside(lv, nb) {
            sum += a_k * x[level_key(lv, nb)];
        }
        o[0] += 1;
        for (var a = 0u; a + 1u < DIM && o[a] > r; a++) {
            o[a] = -r;
            o[a + 1u] += 1;
        }
    }
    return sum;
}

@compute @workgroup_size(WG)
fn jacobi(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= lv.n {
        return;
    }
    let diag = stencil[i * lv.stencil + lv.stencil / 2u];
    if diag <= 0.0 {
        out[i] = 0.0;
        return;
    }
    let ax = stencil_apply(lv, i, level_cell(lv, i));
    out[i] = x[i] + lv.omega * (b[i] - ax) / diag;
}

@compute @workgroup_size(WG)
fn residual(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= lv.n {
        return;
    }
    // An empty cell's row is zero.
    if stencil[i * lv.stencil + lv.stencil / 2u] <= 0.0 {
        out[i] = b[i];
        return;
    }
    out[i] = b[i] - stencil_apply(lv, i, level_cell(lv, i));
}
