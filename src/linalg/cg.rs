//! Preconditioned conjugate gradients on the GPU for any symmetric positive
//! definite `Operator`. The scalars (α, β) are computed on the GPU from the
//! dot products, so an iteration has no host round trip. Every
//! `check_every` iterations the true residual b - A x is computed aside and
//! its norm read back: convergence is judged on it, not on the recursive
//! residual (which drifts from it in f32). Replacing the recursive residual
//! by it instead made CG diverge once it reached the f32 floor.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::{Reducer, Reduction};
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const WG: u32 = 256;
const RZ: u32 = 0;
const PAP: u32 = 1;
const RZ_NEW: u32 = 2;
const ALPHA: u32 = 3;
const BETA: u32 = 4;
const RR: u32 = 5;
const ONE: u32 = 6;

/// sqrt of a squared norm, keeping NaN (f32::max would turn it into 0 and a
/// broken solve into a converged one).
pub(super) fn norm(squared: f32) -> f32 {
    if squared.is_nan() {
        f32::NAN
    } else {
        squared.max(0.0).sqrt()
    }
}

/// A linear operator on GPU vectors of f32.
pub trait Operator {
    /// Rows (= columns).
    fn rows(&self) -> u32;
    /// Records y = A x.
    fn apply(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer);
    /// Records out = 1 / diag(A) (for Jacobi).
    fn inverse_diagonal(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, out: &wgpu::Buffer);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preconditioner {
    None,
    Jacobi,
}

/// When a solve stops: |r|/|b| below `tol`, or `max_iter` iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    pub pre: Preconditioner,
    pub tol: f32,
    pub max_iter: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveStats {
    pub iterations: u32,
    /// |b - A x| / |b| at the last check.
    pub residual: f32,
    pub converged: bool,
}

/// Matches `Op` in `shaders/vec_ops.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct OpUniform {
    n: u32,
    slot: u32,
    _pad: [u32; 2],
}

impl OpUniform {
    pub(super) fn new(n: u32, slot: u32) -> Self {
        Self { n, slot, _pad: [0; 2] }
    }
}

pub struct Cg {
    n: u32,
    axpy: Kernel,
    axmy: Kernel,
    xpby: Kernel,
    diag: Kernel,
    alpha: Kernel,
    beta: Kernel,
    reducer: Reducer,
    scalars: wgpu::Buffer,
    ops: [wgpu::Buffer; 3],
    r: wgpu::Buffer,
    z: wgpu::Buffer,
    p: wgpu::Buffer,
    ap: wgpu::Buffer,
    dinv: wgpu::Buffer,
    /// Scratch for the true residual.
    res: wgpu::Buffer,
    /// Iterations between convergence checks (each check reads 4 bytes back).
    pub check_every: u32,
}

/// Checks without a new best true residual before a solve counts as stalled.
pub(super) const STALL_CHECKS: u32 = 20;

impl Cg {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let k = |file: &str, entry: &str, wg: u32| Kernel::new(gpu, file, entry, Dim::Two, wg, &[]);
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let op = |slot: u32| gpu.uniform("cg op", &OpUniform::new(n, slot));
        let mut init = [0f32; 8];
        init[ONE as usize] = 1.0;
        Ok(Self {
            n,
            axpy: k("vec_ops", "axpy", WG)?,
            axmy: k("vec_ops", "axmy", WG)?,
            xpby: k("vec_ops", "xpby", WG)?,
            diag: k("vec_ops", "diag", WG)?,
            alpha: k("cg_scalars", "alpha", 1)?,
            beta: k("cg_scalars", "beta", 1)?,
            reducer: Reducer::new(gpu, n)?,
            scalars: gpu.storage_init("cg scalars", &init)?,
            ops: [op(ALPHA), op(BETA), op(ONE)],
            r: v("cg r")?,
            z: v("cg z")?,
            p: v("cg p")?,
            ap: v("cg Ap")?,
            dinv: v("cg inverse diagonal")?,
            res: v("cg true residual")?,
            check_every: 5,
        })
    }

    fn dot(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, a: &wgpu::Buffer, b: &wgpu::Buffer, slot: u32) {
        self.reducer.record(gpu, enc, Reduction::Dot, a, Some(b));
        enc.copy_buffer_to_buffer(self.reducer.result(), 0, &self.scalars, slot as u64 * 4, 4);
    }

    fn precondition(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, pre: Preconditioner) {
        match pre {
            Preconditioner::Jacobi => self.diag.run(gpu, enc, &[&self.ops[2], &self.dinv, &self.r, &self.z], self.n),
            Preconditioner::None => enc.copy_buffer_to_buffer(&self.r, 0, &self.z, 0, self.n as u64 * 4),
        }
    }

    /// |b - A x| (read back), computed in scratch; uses `ap` as scratch too.
    fn true_residual(&self, gpu: &Gpu, a: &dyn Operator, b: &wgpu::Buffer, x: &wgpu::Buffer) -> Result<f32> {
        let mut enc = gpu.encoder("cg true residual");
        a.apply(gpu, &mut enc, x, &self.ap);
        enc.copy_buffer_to_buffer(b, 0, &self.res, 0, self.n as u64 * 4);
        self.axmy.run(gpu, &mut enc, &[&self.ops[2], &self.scalars, &self.ap, &self.res], self.n);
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
        let mut enc = gpu.encoder("cg setup");
        if pre == Preconditioner::Jacobi {
            a.inverse_diagonal(gpu, &mut enc, &self.dinv);
        }
        self.dot(gpu, &mut enc, b, b, RR);
        gpu.submit(enc);
        let b_norm = norm(gpu.read_at::<f32>(&self.scalars, RR as usize, 1)?[0]);
        anyhow::ensure!(b_norm.is_finite(), "the right-hand side is not finite");
        if b_norm == 0.0 {
            let mut enc = gpu.encoder("cg zero");
            enc.clear_buffer(x, 0, None);
            gpu.submit(enc);
            return Ok(SolveStats { iterations: 0, residual: 0.0, converged: true });
        }
        // r = b - A x; z = M^-1 r; p = z; rz = r.z
        let mut enc = gpu.encoder("cg start");
        a.apply(gpu, &mut enc, x, &self.ap);
        enc.copy_buffer_to_buffer(b, 0, &self.r, 0, self.n as u64 * 4);
        self.axmy.run(gpu, &mut enc, &[&self.ops[2], &self.scalars, &self.ap, &self.r], self.n);
        self.precondition(gpu, &mut enc, pre);
        enc.copy_buffer_to_buffer(&self.z, 0, &self.p, 0, self.n as u64 * 4);
        self.dot(gpu, &mut enc, &self.r, &self.z, RZ);
        gpu.submit(enc);
        let mut residual = self.true_residual(gpu, a, b, x)? / b_norm;
        let (mut best, mut stalled) = (residual, 0);
        let mut it = 0;
        while residual >= tol && it < max_iter && stalled < STALL_CHECKS {
            let mut enc = gpu.encoder("cg iterations");
            for _ in 0..self.check_every.min(max_iter - it) {
                a.apply(gpu, &mut enc, &self.p, &self.ap);
                self.dot(gpu, &mut enc, &self.p, &self.ap, PAP);
                self.alpha.run_groups(gpu, &mut enc, &[&self.scalars], 1);
                self.axpy.run(gpu, &mut enc, &[&self.ops[0], &self.scalars, &self.p, x], self.n);
                self.axmy.run(gpu, &mut enc, &[&self.ops[0], &self.scalars, &self.ap, &self.r], self.n);
                self.precondition(gpu, &mut enc, pre);
                self.dot(gpu, &mut enc, &self.r, &self.z, RZ_NEW);
                self.beta.run_groups(gpu, &mut enc, &[&self.scalars], 1);
                self.xpby.run(gpu, &mut enc, &[&self.ops[1], &self.scalars, &self.z, &self.p], self.n);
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
