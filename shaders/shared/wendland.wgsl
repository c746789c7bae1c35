// Wendland C2 kernel with support 2h:
//   W(q) = a_d (1 - q/2)^4 (2q + 1),  q = r/h,
//   a_2 = 7/(4 pi h^2), a_3 = 21/(16 pi h^3).
// The host passes 1/h and a_d (`sph::kernel_norm`), so GPU and CPU twins
// evaluate the same products.

fn wendland(r: f32, inv_h: f32, norm: f32) -> f32 {
    let q = r * inv_h;
    if q >= 2.0 {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    return norm * t2 * t2 * (2.0 * q + 1.0);
}

// grad W = wendland_grad(r) * r_vec (r_vec = x_i - x_j): dW/dq = -5 q t^3,
// so grad W = -5 a_d t^3 / h^2 r_vec, with no division by r.
fn wendland_grad(r: f32, inv_h: f32, norm: f32) -> f32 {
    let q = r * inv_h;
    if q >= 2.0 {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    return -5.0 * norm * inv_h * inv_h * t * t * t;
}
