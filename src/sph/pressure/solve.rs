//! The pressure solve: Krylov method and preconditioner by their case-file
//! names, one solve with its statistics, and what summary.json reports.
use anyhow::{bail, Result};
use serde::Serialize;

use super::{cell_layout, whole_layout};
use crate::case;
use crate::gpu::Gpu;
use crate::linalg::multigrid::Spread;
use crate::linalg::{
    BiCgStab, CellMultigrid, Cg, Cycle, Form, Identity, Jacobi, MgOptions, Preconditioner, SolveOptions, SolveStats,
    Transfer,
};
use crate::sph::{Diverged, SphState};

/// The linear solver and preconditioner of the pressure solve.
pub enum Krylov {
    Cg(Box<Cg>),
    BiCgStab(Box<BiCgStab>),
}

impl Krylov {
    pub fn new(gpu: &Gpu, method: &str, n: u32) -> Result<Self> {
        Ok(match method {
            "cg" => Krylov::Cg(Box::new(Cg::new(gpu, n)?)),
            "bicgstab" => Krylov::BiCgStab(Box::new(BiCgStab::new(gpu, n)?)),
            other => bail!("unknown solver method {other:?}: use \"cg\" or \"bicgstab\""),
        })
    }

    pub fn solve(
        &self,
        gpu: &Gpu,
        a: &dyn crate::linalg::Operator,
        pre: &dyn Preconditioner,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        opts: SolveOptions,
    ) -> Result<SolveStats> {
        match self {
            Krylov::Cg(s) => s.solve(gpu, a, pre, b, x, opts),
            Krylov::BiCgStab(s) => s.solve(gpu, a, pre, b, x, opts),
        }
    }
}

/// A preconditioner by its case-file name for the PPE of `state` (on
/// several ranks, the multigrid's levels split over the ranks' slices).
pub fn preconditioner(gpu: &Gpu, name: &str, state: &SphState, mg: MgOptions) -> Result<Box<dyn Preconditioner>> {
    let n = state.set.capacity;
    let whole = whole_layout(state)?;
    let spread = || {
        let (h, whole) = state.halo.as_ref().zip(whole)?;
        Some(Spread { whole, rank: h.comm.rank(), bounds: &h.slices.bounds, gather_cells: h.mg_gather_cells })
    };
    let cell_mg = |form| CellMultigrid::spread(gpu, n, cell_layout(state), spread(), MgOptions { form, ..mg });
    Ok(match name {
        "none" => Box::new(Identity::new(n)),
        "jacobi" => Box::new(Jacobi::new(gpu, n)?),
        "mg" => Box::new(cell_mg(Form::Multiplicative)?),
        "mg-additive" => Box::new(cell_mg(Form::Additive)?),
        other => bail!("unknown preconditioner {other:?}: use one of {:?}", case::PRECONDITIONERS),
    })
}

/// The multigrid settings of a case's solver table.
pub fn mg_options(s: &case::Solver) -> MgOptions {
    let transfer = match s.mg_transfer {
        case::MgTransfer::Constant => Transfer::Constant,
        case::MgTransfer::Smoothed => Transfer::Smoothed,
    };
    MgOptions {
        form: Form::Multiplicative,
        cycle: match s.mg_cycle {
            case::MgCycle::V => Cycle::V,
            case::MgCycle::W => Cycle::W,
        },
        transfer,
        sweeps: s.mg_sweeps,
        omega: s.mg_omega as f32,
        scale: s.mg_scale as f32,
    }
}

/// One solve of an implicit scheme: a failure or a non-finite residual is
/// divergence; the statistics go into `report`, and an unconverged solve
/// is logged (the first five, then every hundredth).
#[allow(clippy::too_many_arguments)]
pub fn solve_reported(
    gpu: &Gpu,
    krylov: &Krylov,
    a: &dyn crate::linalg::Operator,
    pre: &dyn Preconditioner,
    b: &wgpu::Buffer,
    x: &wgpu::Buffer,
    opts: SolveOptions,
    report: &mut SolverReport,
) -> Result<SolveStats> {
    let stats = krylov
        .solve(gpu, a, pre, b, x, opts)
        .map_err(|e| Diverged(format!("the {} solve failed: {e:#}", report.system)))?;
    if !(stats.residual.is_finite() && stats.true_residual.is_finite()) {
        return Err(Diverged(format!("the {} solve produced a non-finite residual", report.system)).into());
    }
    report.add(&stats);
    tracing::debug!(
        iterations = stats.iterations,
        residual = stats.residual,
        true_residual = stats.true_residual,
        converged = stats.converged,
        "{} solve",
        report.system
    );
    if stats.on_floor && report.on_floor == 1 {
        tracing::warn!(
            true_residual = stats.true_residual,
            tol = opts.tol,
            "{} solve: scheme.solver.tol = {:e} is below what this system reaches in f32 arithmetic (its true \
             residual stopped falling at {:.1e}); raise scheme.solver.tol to at least {:.0e} (counted as on_floor \
             in summary.json)",
            report.system,
            opts.tol,
            stats.true_residual,
            stats.true_residual * 2.0
        );
    } else if !stats.converged && !stats.on_floor {
        let k = report.unconverged - report.on_floor;
        if k <= 5 || k % 100 == 0 {
            tracing::warn!(
                iterations = stats.iterations,
                residual = stats.residual,
                true_residual = stats.true_residual,
                tol = opts.tol,
                unconverged = k,
                "{} solve did not converge (raise scheme.solver.max_iter, or use preconditioner = \"mg\")",
                report.system
            );
        }
    }
    Ok(stats)
}

/// What an implicit scheme carries from step to step on the host (its
/// step count and its solves' report), as a checkpoint keeps it.
#[derive(Serialize, serde::Deserialize)]
pub struct HostState {
    pub steps: u64,
    pub report: SolverReport,
}

impl HostState {
    pub fn save(steps: u64, report: &SolverReport) -> serde_json::Value {
        serde_json::to_value(Self { steps, report: report.clone() }).unwrap_or_default()
    }

    pub fn restore(value: serde_json::Value) -> anyhow::Result<Self> {
        use anyhow::Context as _;
        serde_json::from_value(value).context("the checkpoint's solver state")
    }
}

/// What summary.json says of a run's pressure solves.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct SolverReport {
    /// What is solved: "pressure" (ISPH), "velocity-pressure" (VMS).
    pub system: String,
    pub method: String,
    pub preconditioner: String,
    pub tol: f64,
    pub solves: u64,
    pub iterations: IterationStats,
    pub residual: ResidualStats,
    /// Solves whose true residual ended above `tol` (at max_iter, stalled
    /// or on the floor).
    pub unconverged: u64,
    /// Of those, the solves whose true residual stopped falling: `tol` is
    /// below what the system reaches in f32 arithmetic.
    #[serde(default)]
    pub on_floor: u64,
}

#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct IterationStats {
    pub mean: f64,
    pub max: u32,
    pub total: u64,
    /// Solves by their iteration count.
    #[serde(default)]
    pub histogram: std::collections::BTreeMap<u32, u64>,
}

#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct ResidualStats {
    /// Largest final recursive residual |r|/|b| of the solver's recursion.
    pub max: f64,
    /// Largest final true residual |b - A x|/|b| (what `tol` is judged on).
    pub true_max: f64,
}

impl SolverReport {
    pub fn add(&mut self, s: &SolveStats) {
        self.solves += 1;
        self.iterations.total += s.iterations as u64;
        self.iterations.max = self.iterations.max.max(s.iterations);
        self.iterations.mean = self.iterations.total as f64 / self.solves as f64;
        *self.iterations.histogram.entry(s.iterations).or_default() += 1;
        self.residual.max = self.residual.max.max(s.residual as f64);
        self.residual.true_max = self.residual.true_max.max(s.true_residual as f64);
        if !s.converged {
            self.unconverged += 1;
        }
        if s.on_floor {
            self.on_floor += 1;
        }
    }
}
