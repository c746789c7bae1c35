//! SPH operators shared by the schemes, the state every scheme advances,
//! and one folder per scheme behind the `Scheme` time-step interface.
pub mod clock;
mod damping;
mod density;
mod inundation;
pub mod isph;
pub mod piston;
pub mod pressure;
mod probes;
pub mod vms;
pub mod wcsph;

use anyhow::Result;

pub use clock::{Clock, Stop};
pub use damping::{damping_factor, Damping};
pub use density::SummationDensity;
pub use inundation::{Inundation, Maps};
pub use piston::{Goring, Pistons};
pub use probes::{Grounds, Probes};

use crate::case::Case;
use crate::gpu::Gpu;
use crate::grid::{CellSort, Grid, Neighbours};
use crate::particles::{Field, HostParticles, ParticleSet};
use crate::ranks::halo::{Arrays, Halo};
use crate::ranks::slices::Domain;
use crate::ranks::{Comm, Solo};
use crate::Dim;

/// A run's particles on the GPU, binned into background cells; on one of
/// several ranks, this rank's slice of them with its halo.
pub struct SphState<'c> {
    pub grid: Grid,
    pub set: ParticleSet,
    pub sort: CellSort,
    /// The exchange with the neighbour ranks (none on one rank).
    pub halo: Option<Halo<'c>>,
    /// Counts the grids this state has had: a rebalancing gives the rank
    /// another slice, and what a scheme built on the cells is rebuilt.
    pub grid_version: u64,
    /// Time, step and the step's dt, on the GPU.
    pub clock: Clock,
    /// How the schemes built on this state walk neighbours (`--neighbours`,
    /// else per kernel family and device; set before they are built).
    pub neighbours: Neighbours,
}

impl SphState<'static> {
    /// One rank holding every particle.
    pub fn new(gpu: &Gpu, case: &Case, host: &HostParticles) -> Result<Self> {
        let domain = domain(case);
        let grid = Grid::new(gpu, domain.dim, domain.lo, domain.hi, domain.edge)?;
        let set = ParticleSet::upload(gpu, domain.dim, domain.lo, host)?;
        let sort = CellSort::new(gpu, domain.dim, &grid, set.capacity)?;
        let clock = Clock::new(gpu)?;
        let neighbours = Neighbours::chosen();
        let mut state = Self { grid, set, sort, halo: None, grid_version: 0, clock, neighbours };
        state.bin(gpu)?;
        Ok(state)
    }
}

impl<'c> SphState<'c> {
    /// This rank's slice: `host` holds the particles of its layers, the
    /// arrays room for `capacity`.
    pub fn distributed(gpu: &Gpu, host: &HostParticles, capacity: usize, halo: Halo<'c>) -> Result<Self> {
        let domain = halo.domain();
        let grid = halo.grid(gpu, &halo.slices)?;
        let set = ParticleSet::upload_with_capacity(gpu, domain.dim, domain.lo, host, capacity)?;
        let sort = CellSort::new(gpu, domain.dim, &grid, set.capacity)?;
        let clock = Clock::new(gpu)?;
        let neighbours = Neighbours::chosen();
        let mut state = Self { grid, set, sort, halo: Some(halo), grid_version: 0, clock, neighbours };
        state.bin(gpu)?;
        Ok(state)
    }

    /// Sorts the particles into their cells (a step's start); on several
    /// ranks also migrates them and fills the halo.
    pub fn bin(&mut self, gpu: &Gpu) -> Result<()> {
        let enc = self.bin_into(gpu, gpu.encoder("sort"))?;
        gpu.submit(enc);
        Ok(())
    }

    /// As `bin`, recorded into `enc` on one rank (nothing to wait for); on
    /// several, `enc` is submitted first and a fresh encoder returned.
    pub fn bin_into(&mut self, gpu: &Gpu, enc: wgpu::CommandEncoder) -> Result<wgpu::CommandEncoder> {
        let mut enc = enc;
        match &mut self.halo {
            None => {
                self.sort.record(gpu, &mut enc, &self.grid, &mut self.set);
                Ok(enc)
            }
            Some(h) => {
                gpu.submit(enc);
                if h.exchange(gpu, &mut self.grid, &mut self.sort, &mut self.set)? {
                    self.grid_version += 1;
                }
                Ok(gpu.encoder("after the exchange"))
            }
        }
    }

    /// Between kernels: on several ranks, submits `enc` and copies the
    /// owners' `fields` over the halo copies, returning a fresh encoder; on
    /// one rank, `enc` itself (nothing to wait for).
    pub fn sync(&self, gpu: &Gpu, enc: wgpu::CommandEncoder, fields: &[Field]) -> Result<wgpu::CommandEncoder> {
        let arrays: Vec<_> = fields.iter().map(|&f| self.set.bufs.field(self.set.dim, f)).collect();
        self.sync_arrays(gpu, enc, &arrays)
    }

    /// As `sync`, for any per-particle arrays (a scheme's own).
    pub fn sync_arrays(&self, gpu: &Gpu, enc: wgpu::CommandEncoder, arrays: &Arrays) -> Result<wgpu::CommandEncoder> {
        let Some(h) = &self.halo else {
            return Ok(enc);
        };
        gpu.submit(enc);
        h.refresh_arrays(gpu, arrays)?;
        Ok(gpu.encoder("after halo refresh"))
    }

    /// Copies the owners' `fields` over the halo copies (several ranks).
    pub fn refresh(&self, gpu: &Gpu, fields: &[Field]) -> Result<()> {
        match &self.halo {
            Some(h) => h.refresh(gpu, &self.set, fields),
            None => Ok(()),
        }
    }

    /// The least `x` of all ranks (timed on several).
    pub fn all_min(&self, x: f64) -> f64 {
        match &self.halo {
            Some(h) => h.reduce(|c| c.all_min(x)),
            None => x,
        }
    }

    /// The communicator (the one-rank one when not distributed).
    pub fn comm(&self) -> &dyn Comm {
        match &self.halo {
            Some(h) => h.comm,
            None => &Solo,
        }
    }
}

/// The whole domain's grid geometry of a case.
pub fn domain(case: &Case) -> Domain {
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    lo[..case.dim].copy_from_slice(&case.domain.lo);
    hi[..case.dim].copy_from_slice(&case.domain.hi);
    Domain { dim: case.dimension(), lo, hi, edge: 2.0 * case.h() }
}

/// The step to take: the one the flow allows, or `limit` (what is left to
/// the end) when that lies within 1 % above it, so no sliver of a step is
/// left at the end (a pressure scheme's source scales with 1/dt).
/// `shaders/sph/clock_dt.wgsl` applies the same rule on the GPU.
pub fn step_within(free: f64, limit: f64) -> f64 {
    if limit <= 1.01 * free {
        limit
    } else {
        free
    }
}

/// A run stopped because the state is no longer physical.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Diverged(pub String);

/// One time-step interface for every pressure scheme.
pub trait Scheme {
    fn name(&self) -> &'static str;
    /// Advances `state` by one step of at most `dt_limit` seconds, submitted
    /// and waited for, and returns the step taken; `Diverged` when the state
    /// blew up.
    fn step(&mut self, gpu: &Gpu, state: &mut SphState<'_>, dt_limit: f64) -> Result<f64>;
    /// Records one step of at most `dt_limit` seconds after what `enc` holds,
    /// the clock's advance by its dt included, and returns the encoder to go
    /// on with. Schemes that pick dt on the host submit, step and write it
    /// there; those with a `dt_ceiling` record the whole step.
    fn record_step(
        &mut self,
        gpu: &Gpu,
        enc: wgpu::CommandEncoder,
        state: &mut SphState<'_>,
        dt_limit: f64,
    ) -> Result<wgpu::CommandEncoder> {
        gpu.submit(enc);
        let dt = self.step(gpu, state, dt_limit)?;
        state.clock.write_dt(gpu, dt as f32);
        let mut enc = gpu.encoder("after the step");
        state.clock.record_advance(gpu, &mut enc);
        Ok(enc)
    }
    /// A bound on every dt this scheme takes when it picks dt on the GPU:
    /// then a run records as many steps per submission as cannot pass its
    /// next output. None: one step a submission.
    fn dt_ceiling(&self) -> Option<f64> {
        None
    }
    /// Why the GPU stopped the run, in the case's terms.
    fn stop_cause(&self, stop: Stop) -> String {
        stop.to_string()
    }
    /// What the run's linear solves did (implicit schemes), for summary.json.
    fn solver_report(&self) -> Option<serde_json::Value> {
        None
    }
    /// The scheme's own host state a checkpoint keeps (its step count, its
    /// solves' report); everything else it carries is in the particles.
    fn save_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    /// The state `save_state` gave.
    fn restore_state(&mut self, state: serde_json::Value) -> Result<()> {
        let _ = state;
        Ok(())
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
