// The smoothed particle-to-cell prolongator P_s = (I - w D^-1 A) P (see
// linalg/multigrid/mg_smoothed.wgsl). Reads the importer's lv (the
// operator's cells, omega = w), couplings (A P, 3^d a row) and inv_diag.

// P_s[i][c(i) + o] for the coupling index k of o (centre: o = 0).
fn smoothed_entry(i: u32, k: u32) -> f32 {
    let p = -lv.omega * couplings[i * lv.stencil + k] * inv_diag[i];
    return select(p, p + 1.0, k == lv.stencil / 2u);
}
