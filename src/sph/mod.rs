//! SPH operators shared by the schemes, the state every scheme advances,
//! and one folder per scheme behind the `Scheme` time-step interface.
mod density;
pub mod isph;
mod probes;
pub mod wcsph;

use anyhow::Result;

pub use density::SummationDensity;
pub use probes::Probes;

use crate::case::Case;
use crate::gpu::Gpu;
use crate::grid::{CellSort, Grid};
use crate::particles::{HostParticles, ParticleSet};
use crate::Dim;

/// A run's particles on the GPU, binned into background cells.
pub struct SphState {
    pub grid: Grid,
    pub set: ParticleSet,
    pub sort: CellSort,
}

impl SphState {
    pub fn new(gpu: &Gpu, case: &Case, host: &HostParticles) -> Result<Self> {
        let dim = case.dimension();
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        lo[..case.dim].copy_from_slice(&case.domain.lo);
        hi[..case.dim].copy_from_slice(&case.domain.hi);
        let grid = Grid::new(gpu, dim, lo, hi, 2.0 * case.h())?;
        let set = ParticleSet::upload(gpu, dim, lo, host)?;
        let sort = CellSort::new(gpu, dim, &grid, set.n)?;
        let mut state = Self { grid, set, sort };
        state.resort(gpu);
        Ok(state)
    }

    /// Sorts now, so cell ranges match the particles.
    fn resort(&mut self, gpu: &Gpu) {
        let mut enc = gpu.encoder("sort");
        self.sort.record(gpu, &mut enc, &self.grid, &mut self.set);
        gpu.submit(enc);
    }
}

/// A run stopped because the state is no longer physical.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Diverged(pub String);

/// One time-step interface for every pressure scheme.
pub trait Scheme {
    fn name(&self) -> &'static str;
    /// Advances `state` by one step of at most `dt_limit` seconds and returns
    /// the step taken; `Diverged` when the state blew up.
    fn step(&mut self, gpu: &Gpu, state: &mut SphState, dt_limit: f64) -> Result<f64>;
    /// What the run's linear solves did (implicit schemes), for summary.json.
    fn solver_report(&self) -> Option<serde_json::Value> {
        None
    }
    /// Asks for the linear system of step `step` (1-based) to be written to
    /// `dir` in Matrix Market format.
    fn dump_system_at(&mut self, step: u64, dir: &std::path::Path) -> Result<()> {
        let _ = dir;
        anyhow::bail!(
            "the {} scheme solves no linear system to dump at step {step}: use scheme.type = \"isph\"",
            self.name()
        )
    }
}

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
