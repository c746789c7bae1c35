//! SPH operators shared by the schemes; one folder per scheme joins them.
mod density;

pub use density::SummationDensity;

use crate::Dim;

/// Wendland C2 normalisation a_d for smoothing length h (support 2h).
pub fn kernel_norm(dim: Dim, h: f64) -> f64 {
    use std::f64::consts::PI;
    match dim {
        Dim::Two => 7.0 / (4.0 * PI * h * h),
        Dim::Three => 21.0 / (16.0 * PI * h * h * h),
    }
}

/// Wendland C2 W(r) in f64, the reference the GPU kernels are checked against.
pub fn wendland(dim: Dim, r: f64, h: f64) -> f64 {
    let q = r / h;
    if q >= 2.0 {
        return 0.0;
    }
    kernel_norm(dim, h) * (1.0 - 0.5 * q).powi(4) * (2.0 * q + 1.0)
}

/// Factor f with grad W = f * (x_i - x_j), in f64.
pub fn wendland_grad(dim: Dim, r: f64, h: f64) -> f64 {
    let q = r / h;
    if q >= 2.0 {
        return 0.0;
    }
    -5.0 * kernel_norm(dim, h) / (h * h) * (1.0 - 0.5 * q).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel integrates to one (midpoint rule over a fine lattice).
    #[test]
    fn wendland_is_normalised() {
        let h = 0.1;
        for dim in [Dim::Two, Dim::Three] {
            let dx = h / 40.0;
            let m = (2.0 * h / dx) as i64 + 1;
            let mut sum = 0.0;
            for i in -m..=m {
                for j in -m..=m {
                    let ks = if dim == Dim::Three { -m..=m } else { 0..=0 };
                    for k in ks {
                        let r = ((i * i + j * j + k * k) as f64).sqrt() * dx;
                        sum += wendland(dim, r, h) * dx.powi(dim.n() as i32);
                    }
                }
            }
            assert!((sum - 1.0).abs() < 2e-3, "{dim:?}: {sum}");
        }
    }

    /// The gradient factor is dW/dr / r (central differences).
    #[test]
    fn gradient_matches_the_derivative() {
        let h = 0.05;
        for dim in [Dim::Two, Dim::Three] {
            for k in 1..40 {
                let r = k as f64 * 0.05 * h;
                let e = 1e-7;
                let dwdr = (wendland(dim, r + e, h) - wendland(dim, r - e, h)) / (2.0 * e);
                let f = wendland_grad(dim, r, h) * r;
                assert!((dwdr - f).abs() <= 1e-5 * dwdr.abs().max(1.0), "{dim:?} r={r}: {dwdr} vs {f}");
            }
        }
    }
}
