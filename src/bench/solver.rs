//! The solver table: the ISPH pressure Poisson equation of a dam break a
//! few steps after release (a real PPE: free surface, wall rows, moving
//! fluid), at growing resolutions, solved from zero to |r|/|b| < tol by
//! CG and BiCGStab with Jacobi and with the cell multigrid (both forms, W-
//! and V-cycles), and the same step's system with the corrected Laplacian
//! (non-symmetric: BiCGStab). Jacobi's iterations grow like 1/dx; the
//! multigrid's should not.
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use super::dam_break_case;
use crate::case::build_particles;
use crate::gpu::Gpu;
use crate::linalg::{Cycle, MgOptions, Operator, SolveOptions, Transfer};
use crate::sph::isph::Isph;
use crate::sph::pressure::{preconditioner, Krylov};
use crate::sph::{Scheme, SphState};
use crate::Dim;

/// One row of the table per size.
#[derive(Debug, Clone, Copy)]
pub struct Combo {
    pub laplacian: &'static str,
    pub method: &'static str,
    pub preconditioner: &'static str,
    pub cycle: Cycle,
    pub transfer: Transfer,
    /// Iterations between convergence checks (1: exact counts).
    pub check_every: u32,
}

const fn combo(
    laplacian: &'static str,
    method: &'static str,
    preconditioner: &'static str,
    cycle: Cycle,
    check_every: u32,
) -> Combo {
    Combo { laplacian, method, preconditioner, cycle, transfer: Transfer::Constant, check_every }
}

const fn smoothed(c: Combo) -> Combo {
    Combo { transfer: Transfer::Smoothed, ..c }
}

/// Every pair with exact counts; the V-cycle beside the W-cycle; the
/// smoothed transfer beside the piecewise-constant one; the CG rows again
/// with the default check every 5 (what the round trips cost); the
/// corrected Laplacian with BiCGStab.
pub const COMBOS: [Combo; 13] = [
    combo("shao-lo", "cg", "jacobi", Cycle::W, 1),
    combo("shao-lo", "cg", "mg", Cycle::W, 1),
    combo("shao-lo", "cg", "mg", Cycle::V, 1),
    smoothed(combo("shao-lo", "cg", "mg", Cycle::W, 1)),
    combo("shao-lo", "cg", "mg-additive", Cycle::W, 1),
    combo("shao-lo", "bicgstab", "jacobi", Cycle::W, 1),
    combo("shao-lo", "bicgstab", "mg", Cycle::W, 1),
    smoothed(combo("shao-lo", "bicgstab", "mg", Cycle::W, 1)),
    combo("shao-lo", "cg", "jacobi", Cycle::W, 5),
    combo("shao-lo", "cg", "mg", Cycle::W, 5),
    smoothed(combo("shao-lo", "cg", "mg", Cycle::W, 5)),
    combo("corrected", "bicgstab", "jacobi", Cycle::W, 1),
    combo("corrected", "bicgstab", "mg", Cycle::W, 1),
];

#[derive(Debug, Clone, Serialize)]
pub struct SolverRow {
    pub dim: usize,
    pub dx: f64,
    pub particles: u32,
    pub laplacian: String,
    pub solver: String,
    pub preconditioner: String,
    /// "v" or "w" for the multigrid, "-" otherwise.
    pub cycle: String,
    /// The multigrid's particle-to-cell transfer: "constant" or
    /// "smoothed" ("-" without the multigrid).
    #[serde(default)]
    pub transfer: String,
    pub check_every: u32,
    pub iterations: u32,
    pub true_residual: f32,
    pub converged: bool,
    pub ms: f64,
    /// One operator apply and one preconditioner application (medians of
    /// `TIMED` each, after the solve): what an iteration is made of.
    pub apply_ms: f64,
    pub precondition_ms: f64,
}

/// Repeats of the timed apply and preconditioner application.
const TIMED: usize = 5;

/// Median wall time of `TIMED` runs of `record`, each submitted and waited for.
fn median_ms(gpu: &Gpu, mut record: impl FnMut(&mut wgpu::CommandEncoder) -> Result<()>) -> Result<f64> {
    let mut times = Vec::with_capacity(TIMED);
    for _ in 0..TIMED {
        let mut enc = gpu.encoder("solver bench timing");
        let t0 = Instant::now();
        record(&mut enc)?;
        gpu.submit(enc);
        gpu.wait()?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[TIMED / 2])
}

/// Rows for dam breaks of about `sizes` particles (2D) and `sizes_3d` (3D);
/// with `dump`, each Shao-Lo system is also written there as Matrix Market
/// files named `dam_break_<d>d_<rows>`.
pub fn solver_table(
    gpu: &Gpu,
    sizes: &[usize],
    sizes_3d: &[usize],
    tol: f32,
    dump: Option<&std::path::Path>,
) -> Result<Vec<SolverRow>> {
    let mut rows = Vec::new();
    for (dim, &n) in sizes.iter().map(|n| (Dim::Two, n)).chain(sizes_3d.iter().map(|n| (Dim::Three, n))) {
        let case = dam_break_case(dim, n, "type = \"isph\"")?;
        let host = build_particles(&case, u32::MAX as u64 / 4, 0)?;
        let mut state = SphState::new(gpu, &case, &host)?;
        let mut isph = Isph::new(gpu, &case, &state)?;
        for _ in 0..5 {
            isph.step(gpu, &mut state, 1.0)?;
        }
        let dt = isph.time_step(gpu, &mut state, 1.0)?;
        isph.predict_and_assemble(gpu, &mut state, dt)?;
        if let Some(dir) = dump {
            std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
            let stem = dir.join(format!("dam_break_{}d_{}", dim.n(), state.set.n));
            isph.write_system(gpu, &state, &stem, "the solver bench's dam break five steps after release")?;
        }
        let corrected_case = dam_break_case(
            dim,
            n,
            "type = \"isph\"\nlaplacian = \"corrected\"\n[scheme.solver]\nmethod = \"bicgstab\"",
        )?;
        let mut corrected = Isph::new(gpu, &corrected_case, &state)?;
        corrected.assemble_as(gpu, &state, isph.params())?;
        let x = gpu.storage("solver bench x", state.set.n as u64 * 4)?;
        let scratch = gpu.storage("solver bench y", state.set.capacity as u64 * 4)?;
        for c in COMBOS {
            let system = if c.laplacian == "corrected" { &corrected } else { &isph };
            let op = system.ppe.operator(&state, &system.uniform);
            let krylov = Krylov::new(gpu, c.method, state.set.n)?;
            let mg = MgOptions { cycle: c.cycle, transfer: c.transfer, ..MgOptions::default() };
            let pre = preconditioner(gpu, c.preconditioner, &state, mg)?;
            let mut enc = gpu.encoder("x0");
            enc.clear_buffer(&x, 0, None);
            gpu.submit(enc);
            gpu.wait()?;
            let t0 = Instant::now();
            let opts = SolveOptions { tol, max_iter: 5000, check_every: c.check_every };
            let stats = krylov.solve(gpu, &op, pre.as_ref(), &system.ppe.rhs, &x, opts)?;
            gpu.wait()?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            tracing::info!(dim = dim.n(), n = state.set.n, ?c, iterations = stats.iterations, ms, "solve");
            let y = &scratch;
            let apply_ms = median_ms(gpu, |enc| op.apply(gpu, enc, &x, y))?;
            let precondition_ms = median_ms(gpu, |enc| pre.apply(gpu, enc, &op, &system.ppe.rhs, y))?;
            let multigrid = c.preconditioner.starts_with("mg");
            rows.push(SolverRow {
                dim: dim.n(),
                dx: case.dx,
                particles: state.set.n,
                laplacian: c.laplacian.into(),
                solver: c.method.into(),
                preconditioner: c.preconditioner.into(),
                cycle: if multigrid { format!("{:?}", c.cycle).to_lowercase() } else { "-".into() },
                transfer: if multigrid { format!("{:?}", c.transfer).to_lowercase() } else { "-".into() },
                check_every: c.check_every,
                iterations: stats.iterations,
                true_residual: stats.true_residual,
                converged: stats.converged,
                ms,
                apply_ms,
                precondition_ms,
            });
        }
    }
    Ok(rows)
}
