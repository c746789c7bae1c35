// Kernel-gradient correction (Bonet & Lok): with
//   B_i = sum_j V_j grad W_ij (x_j - x_i)^T   (symmetric),
// sum_j V_j (f_j - f_i) B_i^-1 grad W_ij is exact for every linear field f
// on any support: next to walls, in gaps, under the free surface.
// Kernels accumulate B's rows b0, b1, b2 (2D: b2 = (0, 0, 1)).

// Smallest eigenvalue of the symmetric B (closed form for 3x3; in 2D the
// padding row adds the eigenvalue 1, above any floor).
fn correction_min_eigenvalue(b0: vec3<f32>, b1: vec3<f32>, b2: vec3<f32>) -> f32 {
    let off = b0.y * b0.y + b0.z * b0.z + b1.z * b1.z;
    let m = (b0.x + b1.y + b2.z) / 3.0;
    let dev = vec3<f32>(b0.x, b1.y, b2.z) - m;
    let p = sqrt((dot(dev, dev) + 2.0 * off) / 6.0);
    if !(p > 1e-12 * max(abs(m), 1e-30)) {
        return min(b0.x, min(b1.y, b2.z));
    }
    let c0 = (b0 - vec3<f32>(m, 0.0, 0.0)) / p;
    let c1 = (b1 - vec3<f32>(0.0, m, 0.0)) / p;
    let c2 = (b2 - vec3<f32>(0.0, 0.0, m)) / p;
    let r = clamp(0.5 * dot(c0, cross(c1, c2)), -1.0, 1.0);
    return m + 2.0 * p * cos(acos(r) / 3.0 + 2.0943951);
}

// (B + s I)^-1 with s lifting B's smallest eigenvalue to `floor` (0: B^-1
// itself); the identity where that is still near singular (a particle with
// almost no neighbours keeps the plain SPH gradient). The floor bounds the
// correction where a support is one-sided to a sliver, as for a wall
// particle that sees the fluid only through the kernel's tail: B^-1 would
// amplify that direction a thousandfold.
fn correction_inverse(b0_in: vec3<f32>, b1_in: vec3<f32>, b2_in: vec3<f32>, floor: f32) -> mat3x3<f32> {
    let s = max(0.0, floor - correction_min_eigenvalue(b0_in, b1_in, b2_in));
    let b0 = b0_in + vec3<f32>(s, 0.0, 0.0);
    let b1 = b1_in + vec3<f32>(0.0, s, 0.0);
    let b2 = b2_in + vec3<f32>(0.0, 0.0, s);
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
