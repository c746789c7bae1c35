//! The solver table: the ISPH pressure Poisson equation of a dam break a
//! few steps after release (a real PPE: free surface, wall rows, moving
//! fluid), at growing resolutions, solved from zero to |r|/|b| < tol by
//! CG and BiCGStab with Jacobi and with the cell multigrid (both forms).
//! Jacobi-PCG's iterations grow like 1/dx; the multigrid's should not.
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use super::dam_break_case;
use crate::case::build_particles;
use crate::gpu::Gpu;
use crate::linalg::{MgOptions, SolveOptions};
use crate::sph::isph::{preconditioner, Isph, Krylov};
use crate::sph::{Scheme, SphState};
use crate::Dim;

/// (method, preconditioner, iterations between convergence checks) of the
/// table: every pair checked each iteration (exact counts), and the two CG
/// rows again with the default check every 5 (what the round trips cost).
pub const COMBOS: [(&str, &str, u32); 7] = [
    ("cg", "jacobi", 1),
    ("cg", "mg", 1),
    ("cg", "mg-additive", 1),
    ("bicgstab", "jacobi", 1),
    ("bicgstab", "mg", 1),
    ("cg", "jacobi", 5),
    ("cg", "mg", 5),
];

#[derive(Debug, Clone, Serialize)]
pub struct SolverRow {
    pub dim: usize,
    pub dx: f64,
    pub particles: u32,
    pub solver: String,
    pub preconditioner: String,
    pub check_every: u32,
    pub iterations: u32,
    pub true_residual: f32,
    pub converged: bool,
    pub ms: f64,
}

/// Rows for dam breaks of about `sizes` particles (2D) and `sizes_3d` (3D).
pub fn solver_table(gpu: &Gpu, sizes: &[usize], sizes_3d: &[usize], tol: f32) -> Result<Vec<SolverRow>> {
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
        isph.predict_and_assemble(gpu, &mut state, dt);
        let op = isph.ppe.operator(&state, &isph.uniform);
        let x = gpu.storage("solver bench x", state.set.n as u64 * 4)?;
        for (method, pre_name, check_every) in COMBOS {
            let krylov = Krylov::new(gpu, method, state.set.n)?;
            let pre = preconditioner(gpu, pre_name, &state, MgOptions::default())?;
            let mut enc = gpu.encoder("x0");
            enc.clear_buffer(&x, 0, None);
            gpu.submit(enc);
            gpu.wait()?;
            let t0 = Instant::now();
            let stats = krylov.solve(
                gpu,
                &op,
                pre.as_ref(),
                &isph.ppe.rhs,
                &x,
                SolveOptions { tol, max_iter: 5000, check_every },
            )?;
            gpu.wait()?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            tracing::info!(
                dim = dim.n(),
                n = state.set.n,
                method,
                pre_name,
                iterations = stats.iterations,
                ms,
                "solve"
            );
            rows.push(SolverRow {
                dim: dim.n(),
                dx: case.dx,
                particles: state.set.n,
                solver: method.into(),
                preconditioner: pre_name.into(),
                check_every,
                iterations: stats.iterations,
                true_residual: stats.true_residual,
                converged: stats.converged,
                ms,
            });
        }
    }
    Ok(rows)
}
