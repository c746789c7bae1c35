// Kernel-gradient correction (Bonet & Lok): with
//   B_i = sum_j V_j grad W_ij (x_j - x_i)^T   (symmetric),
// sum_j V_j (f_j - f_i) B_i^-1 grad W_ij is exact for every linear field f
// on any support: next to walls, in gaps, under the free surface.
// Kernels accumulate B's rows b0, b1, b2 (2D: b2 = (0, 0, 1)).

// B^-1, or the identity where B is near singular (a particle with almost
// no neighbours keeps the plain SPH gradient).
fn correction_inverse(b0: vec3<f32>, b1: vec3<f32>, b2: vec3<f32>) -> mat3x3<f32> {
    let c0 = cross(b1, b2);
    let c1 = cross(b2, b0);
    let c2 = cross(b0, b1);
    let det = dot(b0, c0);
    let tr = (b0.x + b1.y + b2.z) / 3.0;
    if !(abs(det) > 1e-3 * tr * tr * tr) {
        return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    }
    return mat3x3<f32>(c0 / det, c1 / det, c2 / det);
}
