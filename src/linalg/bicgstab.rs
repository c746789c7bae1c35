//! Preconditioned BiCGStab on the GPU for non-symmetric operators (the
//! corrected SPH Laplacians, the VMS block system), built like `Cg`: the
//! scalars stay on the GPU, and every `check_every` iterations the true
//! residual is computed aside and judged, the recursion left alone.
use anyhow::Result;

use super::cg::{norm, OpUniform, Operator, Preconditioner, SolveOptions, SolveStats, STALL_CHECKS};
use super::{Reducer, Reduction};
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const WG: u32 = 256;
const RHO_NEW: u32 = 1;
const ALPHA: u32 = 2;
const OMEGA: u32 = 3;
const BETA: u32 = 4;
const RHAT_V: u32 = 5;
const TS: u32 = 6;
const TT: u32 = 7;
const RR: u32 = 8;
const ONE: u32 = 9;

pub struct BiCgStab {
    n: u32,
    axpy: Kernel,
    axmy: Kernel,
    xpby: Kernel,
    diag: Kernel,
    beta: Kernel,
    alpha: Kernel,
    omega: Kernel,
    reducer: Reducer,
    scalars: wgpu::Buffer,
    /// Vector-op uniforms by scalar slot: alpha, omega, beta, one.
    ops: [wgpu::Buffer; 4],
    r: wgpu::Buffer,
    rhat: wgpu::Buffer,
    p: wgpu::Buffer,
    phat: wgpu::Buffer,
    v: wgpu::Buffer,
    s: wgpu::Buffer,
    shat: wgpu::Buffer,
    t: wgpu::Buffer,
    dinv: wgpu::Buffer,
    /// Scratch for the true residual.
    res: wgpu::Buffer,
    pub check_every: u32,
}

impl BiCgStab {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let k = |file: &str, entry: &str, wg: u32| Kernel::new(gpu, file, entry, Dim::Two, wg, &[]);
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let op = |slot: u32| gpu.uniform("bicgstab op", &OpUniform::new(n, slot));
        let mut init = [0f32; 12];
        init[ONE as usize] = 1.0;
        Ok(Self {
            n,
            axpy: k("vec_ops", "axpy", WG)?,
            axmy: k("vec_ops", "axmy", WG)?,
            xpby: k("vec_ops", "xpby", WG)?,
            diag: k("vec_ops", "diag", WG)?,
            beta: k("bicgstab_scalars", "beta", 1)?,
            alpha: k("bicgstab_scalars", "alpha", 1)?,
            omega: k("bicgstab_scalars", "omega", 1)?,
            reducer: Reducer::new(gpu, n)?,
            scalars: gpu.storage_init("bicgstab scalars", &init)?,
            ops: [op(ALPHA), op(OMEGA), op(BETA), op(ONE)],
            r: v("bicgstab r")?,
            rhat: v("bicgstab rhat")?,
            p: v("bicgstab p")?,
            phat: v("bicgstab phat")?,
            v: v("bicgstab v")?,
            s: v("bicgstab s")?,
            shat: v("bicgstab shat")?,
            t: v("bicgstab t")?,
            dinv: v("bicgstab inverse diagonal")?,
            res: v("bicgstab true residual")?,
            check_every: 5,
        })
    }

    fn dot(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, a: &wgpu::Buffer, b: &wgpu::Buffer, slot: u32) {
        self.reducer.record(gpu, enc, Reduction::Dot, a, Some(b));
        enc.copy_buffer_to_buffer(self.reducer.result(), 0, &self.scalars, slot as u64 * 4, 4);
    }

    fn precondition(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        pre: Preconditioner,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        match pre {
            Preconditioner::Jacobi => self.diag.run(gpu, enc, &[&self.ops[3], &self.dinv, x, y], self.n),
            Preconditioner::None => enc.copy_buffer_to_buffer(x, 0, y, 0, self.n as u64 * 4),
        }
    }

    /// res = b - A x (`t` as scratch); returns |res| (read back).
    fn true_residual(&self, gpu: &Gpu, a: &dyn Operator, b: &wgpu::Buffer, x: &wgpu::Buffer) -> Result<f32> {
        let mut enc = gpu.encoder("bicgstab residual");
        a.apply(gpu, &mut enc, x, &self.t);
        enc.copy_buffer_to_buffer(b, 0, &self.res, 0, self.n as u64 * 4);
        self.axmy.run(gpu, &mut enc, &[&self.ops[3], &self.scalars, &self.t, &self.res], self.n);
        self.dot(gpu, &mut enc, &self.res, &self.res, RR);
        gpu.submit(enc);
        Ok(norm(gpu.read_at::<f32>(&self.scalars, RR as usize, 1)?[0]))
    }

    /// Solves A x = b from the initial guess in `x`.
    pub fn solve(
        &self,
        gpu: &Gpu,
        a: &dyn Operator,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        opts: SolveOptions,
    ) -> Result<SolveStats> {
        let SolveOptions { pre, tol, max_iter } = opts;
        anyhow::ensure!(a.rows() == self.n, "operator has {} rows, the solver {}", a.rows(), self.n);
        let bytes = self.n as u64 * 4;
        let mut enc = gpu.encoder("bicgstab setup");
        if pre == Preconditioner::Jacobi {
            a.inverse_diagonal(gpu, &mut enc, &self.dinv);
        }
        self.dot(gpu, &mut enc, b, b, RR);
        gpu.submit(enc);
        let b_norm = norm(gpu.read_at::<f32>(&self.scalars, RR as usize, 1)?[0]);
        anyhow::ensure!(b_norm.is_finite(), "the right-hand side is not finite");
        if b_norm == 0.0 {
            let mut enc = gpu.encoder("bicgstab zero");
            enc.clear_buffer(x, 0, None);
            gpu.submit(enc);
            return Ok(SolveStats { iterations: 0, residual: 0.0, converged: true });
        }
        let mut residual = self.true_residual(gpu, a, b, x)? / b_norm;
        // r = rhat = b - A x; rho = alpha = omega = 1; p = v = 0.
        let mut enc = gpu.encoder("bicgstab start");
        enc.copy_buffer_to_buffer(&self.res, 0, &self.r, 0, bytes);
        enc.copy_buffer_to_buffer(&self.res, 0, &self.rhat, 0, bytes);
        enc.clear_buffer(&self.p, 0, None);
        enc.clear_buffer(&self.v, 0, None);
        let mut init = [0f32; 12];
        init[0] = 1.0;
        init[ALPHA as usize] = 1.0;
        init[OMEGA as usize] = 1.0;
        init[ONE as usize] = 1.0;
        gpu.queue.write_buffer(&self.scalars, 0, bytemuck::cast_slice(&init[..ONE as usize + 1]));
        gpu.submit(enc);
        let (mut best, mut stalled) = (residual, 0);
        let mut it = 0;
        while residual >= tol && it < max_iter && stalled < STALL_CHECKS {
            let mut enc = gpu.encoder("bicgstab iterations");
            for _ in 0..self.check_every.min(max_iter - it) {
                let run =
                    |k: &Kernel, enc: &mut wgpu::CommandEncoder, op: usize, x: &wgpu::Buffer, y: &wgpu::Buffer| {
                        k.run(gpu, enc, &[&self.ops[op], &self.scalars, x, y], self.n)
                    };
                self.dot(gpu, &mut enc, &self.rhat, &self.r, RHO_NEW);
                self.beta.run_groups(gpu, &mut enc, &[&self.scalars], 1);
                // p = r + beta (p - omega v)
                run(&self.axmy, &mut enc, 1, &self.v, &self.p);
                run(&self.xpby, &mut enc, 2, &self.r, &self.p);
                self.precondition(gpu, &mut enc, pre, &self.p, &self.phat);
                a.apply(gpu, &mut enc, &self.phat, &self.v);
                self.dot(gpu, &mut enc, &self.rhat, &self.v, RHAT_V);
                self.alpha.run_groups(gpu, &mut enc, &[&self.scalars], 1);
                // s = r - alpha v
                enc.copy_buffer_to_buffer(&self.r, 0, &self.s, 0, bytes);
                run(&self.axmy, &mut enc, 0, &self.v, &self.s);
                self.precondition(gpu, &mut enc, pre, &self.s, &self.shat);
                a.apply(gpu, &mut enc, &self.shat, &self.t);
                self.dot(gpu, &mut enc, &self.t, &self.s, TS);
                self.dot(gpu, &mut enc, &self.t, &self.t, TT);
                self.omega.run_groups(gpu, &mut enc, &[&self.scalars], 1);
                // x += alpha phat + omega shat; r = s - omega t
                run(&self.axpy, &mut enc, 0, &self.phat, x);
                run(&self.axpy, &mut enc, 1, &self.shat, x);
                enc.copy_buffer_to_buffer(&self.s, 0, &self.r, 0, bytes);
                run(&self.axmy, &mut enc, 1, &self.t, &self.r);
                it += 1;
            }
            gpu.submit(enc);
            residual = self.true_residual(gpu, a, b, x)? / b_norm;
            if residual < best {
                (best, stalled) = (residual, 0);
            } else {
                stalled += 1;
            }
        }
        Ok(SolveStats { iterations: it, residual, converged: residual < tol })
    }
}
