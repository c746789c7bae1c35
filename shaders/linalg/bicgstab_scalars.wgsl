// The BiCGStab scalars from the latest dot products, on the GPU. Slots:
//   0 rho, 1 rho_new (rhat.r), 2 alpha, 3 omega, 4 beta, 5 rhat.v,
//   6 t.s, 7 t.t (the Krylov workspace owns the slots above).
// A vanishing denominator gives 0, so a breakdown stalls the iteration
// (and shows as no convergence) instead of producing NaN.

@group(0) @binding(0) var<storage, read_write> s: array<f32>;

fn ratio(a: f32, b: f32) -> f32 {
    return select(0.0, a / b, b != 0.0);
}

// beta = (rho_new / rho) (alpha / omega); rho = rho_new.
@compute @workgroup_size(1)
fn beta() {
    s[4] = ratio(s[1], s[0]) * ratio(s[2], s[3]);
    s[0] = s[1];
}

// alpha = rho / (rhat . v)
@compute @workgroup_size(1)
fn alpha() {
    s[2] = ratio(s[0], s[5]);
}

// omega = (t . s) / (t . t)
@compute @workgroup_size(1)
fn omega() {
    s[3] = ratio(s[6], s[7]);
}
