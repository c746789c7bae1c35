// The CG scalars from the latest dot products, on the GPU. Slots:
//   0 rz (r.z of the current iterate), 1 pAp, 2 rz_new, 3 alpha, 4 beta
//   (the Krylov workspace owns the slots above).
// `alpha`: alpha = rz / pAp.  `beta`: beta = rz_new / rz, then rz = rz_new.
// For an SPD operator both denominators are positive; when rounding (or a
// non-SPD operator) breaks that, the step is 0, so the solve stagnates and
// reports no convergence instead of diverging.

@group(0) @binding(0) var<storage, read_write> s: array<f32>;

@compute @workgroup_size(1)
fn alpha() {
    s[3] = select(0.0, s[0] / s[1], s[1] > 0.0);
}

@compute @workgroup_size(1)
fn beta() {
    s[4] = select(0.0, s[2] / s[0], s[0] > 0.0);
    s[0] = s[2];
}
