//! Preconditioned BiCGStab on the GPU for non-symmetric operators (the
//! corrected SPH Laplacians, the VMS block system). The scalars are computed
//! on the GPU (`shaders/linalg/bicgstab_scalars.wgsl`); convergence is judged by
//! the shared Krylov loop.
use anyhow::Result;

use super::krylov::{Operator, SolveOptions, SolveStats, System, Workspace, EXACT};
use super::Preconditioner;
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const RHO: u32 = 0;
const RHO_NEW: u32 = 1;
const ALPHA: u32 = 2;
const OMEGA: u32 = 3;
const BETA: u32 = 4;
const RHAT_V: u32 = 5;
const TS: u32 = 6;
const TT: u32 = 7;
/// Restarts after a stalled leg.
const RESTARTS: u32 = 3;

pub struct BiCgStab {
    ws: Workspace,
    beta: Kernel,
    alpha: Kernel,
    omega: Kernel,
    by_alpha: wgpu::Buffer,
    by_omega: wgpu::Buffer,
    by_beta: wgpu::Buffer,
    r: wgpu::Buffer,
    rhat: wgpu::Buffer,
    p: wgpu::Buffer,
    phat: wgpu::Buffer,
    v: wgpu::Buffer,
    s: wgpu::Buffer,
    shat: wgpu::Buffer,
    t: wgpu::Buffer,
}

impl BiCgStab {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let ws = Workspace::new(gpu, n)?;
        let k = |entry: &str| Kernel::new(gpu, "bicgstab_scalars", entry, Dim::Two, 1, &[]);
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        Ok(Self {
            beta: k("beta")?,
            alpha: k("alpha")?,
            omega: k("omega")?,
            by_alpha: ws.op(gpu, ALPHA),
            by_omega: ws.op(gpu, OMEGA),
            by_beta: ws.op(gpu, BETA),
            r: v("bicgstab r")?,
            rhat: v("bicgstab rhat")?,
            p: v("bicgstab p")?,
            phat: v("bicgstab phat")?,
            v: v("bicgstab v")?,
            s: v("bicgstab s")?,
            shat: v("bicgstab shat")?,
            t: v("bicgstab t")?,
            ws,
        })
    }

    /// The low words of the last solve's double-single iterate (its high
    /// words are the solution buffer): for checking its true residual.
    pub fn low_words(&self) -> &wgpu::Buffer {
        self.ws.low_words()
    }

    /// Solves A x = b from the initial guess in `x`.
    pub fn solve(
        &self,
        gpu: &Gpu,
        a: &dyn Operator,
        pre: &dyn Preconditioner,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        opts: SolveOptions,
    ) -> Result<SolveStats> {
        let ws = &self.ws;
        ws.fit(gpu, a.rows(), &[&self.r, &self.rhat, &self.p, &self.phat, &self.v, &self.s, &self.shat, &self.t])?;
        let Some(b_norm) = ws.begin(gpu, System { a, b, x }, pre)? else {
            return Ok(EXACT);
        };
        // A leg that stalls (a breakdown, or the recursion's residual
        // drifting from the true one in f32) restarts from its x, while
        // legs still gain and the true residual is above the target.
        let (mut used, mut legs, mut last_true) = (0, 0, f32::INFINITY);
        loop {
            let left = SolveOptions { max_iter: opts.max_iter - used, ..opts };
            let mut stats = self.leg(gpu, a, pre, b, x, b_norm, left)?;
            used += stats.iterations;
            legs += 1;
            let gained = stats.true_residual < 0.5 * last_true;
            let done = stats.converged || used >= opts.max_iter || !stats.true_residual.is_finite();
            if done || !gained || legs > RESTARTS || stats.iterations == 0 {
                stats.iterations = used;
                return Ok(stats);
            }
            last_true = stats.true_residual;
        }
    }

    /// One leg of BiCGStab from the current x.
    #[allow(clippy::too_many_arguments)]
    fn leg(
        &self,
        gpu: &Gpu,
        a: &dyn Operator,
        pre: &dyn Preconditioner,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        b_norm: f32,
        opts: SolveOptions,
    ) -> Result<SolveStats> {
        let ws = &self.ws;
        // r = rhat = b - A x; rho = alpha = omega = 1; p = v = 0.
        let mut enc = gpu.encoder("bicgstab start");
        ws.extended_residual(gpu, &mut enc, System { a, b, x }, &self.r)?;
        ws.copy(&mut enc, &self.r, &self.rhat);
        enc.clear_buffer(&self.p, 0, None);
        enc.clear_buffer(&self.v, 0, None);
        let mut init = [0f32; OMEGA as usize + 1];
        for slot in [RHO, ALPHA, OMEGA] {
            init[slot as usize] = 1.0;
        }
        gpu.queue.write_buffer(&ws.scalars, 0, bytemuck::cast_slice(&init));
        gpu.submit(enc);
        ws.iterate(gpu, System { a, b, x }, &self.r, b_norm, opts, |enc| {
            ws.dot(gpu, enc, a, &self.rhat, &self.r, RHO_NEW)?;
            self.beta.run_groups(gpu, enc, &[("s", &ws.scalars)], 1);
            // p = r + beta (p - omega v)
            ws.axmy(gpu, enc, &self.by_omega, &self.v, &self.p);
            ws.xpby(gpu, enc, &self.by_beta, &self.r, &self.p);
            pre.apply(gpu, enc, a, &self.p, &self.phat)?;
            ws.apply(gpu, enc, a, &self.phat, &self.v)?;
            ws.dot(gpu, enc, a, &self.rhat, &self.v, RHAT_V)?;
            self.alpha.run_groups(gpu, enc, &[("s", &ws.scalars)], 1);
            // s = r - alpha v
            ws.copy(enc, &self.r, &self.s);
            ws.axmy(gpu, enc, &self.by_alpha, &self.v, &self.s);
            pre.apply(gpu, enc, a, &self.s, &self.shat)?;
            ws.apply(gpu, enc, a, &self.shat, &self.t)?;
            ws.dot(gpu, enc, a, &self.t, &self.s, TS)?;
            ws.dot(gpu, enc, a, &self.t, &self.t, TT)?;
            self.omega.run_groups(gpu, enc, &[("s", &ws.scalars)], 1);
            // x += alpha phat + omega shat; r = s - omega t
            ws.axpy(gpu, enc, &self.by_alpha, &self.phat, &ws.dx);
            ws.axpy(gpu, enc, &self.by_omega, &self.shat, &ws.dx);
            ws.copy(enc, &self.s, &self.r);
            ws.axmy(gpu, enc, &self.by_omega, &self.t, &self.r);
            Ok(())
        })
    }
}
