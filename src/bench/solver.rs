//! The solver table: iterations and time of CG and BiCGStab, with and
//! without Jacobi, on the 5-point Poisson matrix (Dirichlet, a smooth fixed
//! right-hand side) at growing sizes, to |r|/|b| < 1e-4: with this
//! right-hand side f32 floors the true residual near 4e-5 already at 32². The cell-multigrid rows join
//! when the ISPH preconditioner lands; Jacobi-CG's growth like 1/dx is the
//! baseline they are measured against.
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use crate::gpu::Gpu;
use crate::linalg::{BiCgStab, Cg, CsrMatrix, Identity, Jacobi, Preconditioner, SolveOptions};

#[derive(Debug, Clone, Serialize)]
pub struct SolverRow {
    pub solver: String,
    pub preconditioner: String,
    pub unknowns: u32,
    pub iterations: u32,
    pub residual: f32,
    pub converged: bool,
    pub ms: f64,
}

/// CSR arrays of the 5-point Laplacian on an m x m grid.
fn poisson(m: usize) -> (Vec<u32>, Vec<u32>, Vec<f32>) {
    let (mut row_start, mut col, mut val) = (vec![0u32], Vec::new(), Vec::new());
    for i in 0..m {
        for j in 0..m {
            let r = i * m + j;
            let mut push = |c: usize, v: f32| {
                col.push(c as u32);
                val.push(v);
            };
            if i > 0 {
                push(r - m, -1.0);
            }
            if j > 0 {
                push(r - 1, -1.0);
            }
            push(r, 4.0);
            if j + 1 < m {
                push(r + 1, -1.0);
            }
            if i + 1 < m {
                push(r + m, -1.0);
            }
            row_start.push(col.len() as u32);
        }
    }
    (row_start, col, val)
}

pub fn solver_table(gpu: &Gpu, sides: &[usize], tol: f32) -> Result<Vec<SolverRow>> {
    let mut rows = Vec::new();
    for &m in sides {
        let n = (m * m) as u32;
        let (rs, col, val) = poisson(m);
        let a = CsrMatrix::new(gpu, &rs, &col, &val)?;
        // A smooth right-hand side: the slowest modes dominate, as in a PPE.
        let b: Vec<f32> = (0..m * m).map(|k| (((k / m) as f32 + 0.5) / m as f32 * 3.0).sin()).collect();
        let bb = gpu.storage_init("solver bench b", &b)?;
        let x = gpu.storage("solver bench x", n as u64 * 4)?;
        let cg = Cg::new(gpu, n)?;
        let bicg = BiCgStab::new(gpu, n)?;
        let pres: [Box<dyn Preconditioner>; 2] = [Box::new(Identity::new(n)), Box::new(Jacobi::new(gpu, n)?)];
        for solver in ["cg", "bicgstab"] {
            for pre in &pres {
                let mut enc = gpu.encoder("x0");
                enc.clear_buffer(&x, 0, None);
                gpu.submit(enc);
                gpu.wait()?;
                let opts = SolveOptions { tol, max_iter: 20 * m as u32 + 100 };
                let t0 = Instant::now();
                let stats = match solver {
                    "cg" => cg.solve(gpu, &a, pre.as_ref(), &bb, &x, opts)?,
                    _ => bicg.solve(gpu, &a, pre.as_ref(), &bb, &x, opts)?,
                };
                gpu.wait()?;
                rows.push(SolverRow {
                    solver: solver.into(),
                    preconditioner: pre.name().into(),
                    unknowns: n,
                    iterations: stats.iterations,
                    residual: stats.residual,
                    converged: stats.converged,
                    ms: t0.elapsed().as_secs_f64() * 1e3,
                });
            }
        }
    }
    Ok(rows)
}
