//! What the Krylov solvers share: the operator interface, options and
//! statistics, and a workspace holding the vector kernels, the dot products
//! into a GPU scalar buffer, and the outer loop that judges convergence on
//! the solver's recursive residual every `check_every` iterations (one
//! 4-byte read), stops a stalled solve, and checks the true residual
//! b - A x once at the end (computed aside: replacing the recursive residual
//! by it made CG diverge once it reached the f32 floor).
use anyhow::{ensure, Result};

use super::field_split::ScalarBlock;
use super::multigrid::CellOperator;
use super::ranks::{sum_scalar, sync_halo, Ranks};
use super::vec_ops::VecOps;
use super::{Preconditioner, Reducer, Reduction};
use crate::gpu::Gpu;

/// Scalar slots the workspace owns; solvers use the slots below them.
pub(super) const SCALARS: usize = 16;
const RR: u32 = 14;
const ONE: u32 = 15;
/// Checks without a new best true residual before a solve counts as stalled.
const STALL_CHECKS: u32 = 20;
/// A solve ending this far above its best check returns the best iterate.
const BLOW_UP: f32 = 10.0;

/// A linear operator on GPU vectors of f32.
pub trait Operator {
    /// Rows (= columns).
    fn rows(&self) -> u32;
    /// Records y = A x (an operator of several passes may submit between
    /// them, leaving a fresh encoder).
    fn apply(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) -> Result<()>;
    /// Records out = 1 / diag(A) (for Jacobi).
    fn inverse_diagonal(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, out: &wgpu::Buffer);
    /// The operator as couplings between background cells, for the cell
    /// multigrid; None for operators without that structure.
    fn cells(&self) -> Option<&dyn CellOperator> {
        None
    }
    /// The ranks this operator's rows are spread over; None on one rank.
    fn ranks(&self) -> Option<&dyn Ranks> {
        None
    }
    /// For a block system, the block of one unknown per particle that a
    /// field split preconditions on its own; None for scalar operators.
    fn scalar_block(&self) -> Option<ScalarBlock<'_>> {
        None
    }
}

/// When a solve stops: |r|/|b| below `tol`, or `max_iter` iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    pub tol: f32,
    pub max_iter: u32,
    /// Iterations between convergence checks; each check is one 4-byte
    /// read-back (a host round trip), so counts come in steps of this.
    pub check_every: u32,
}

impl SolveOptions {
    /// Tolerance and iteration cap, checked every 5 iterations.
    pub fn new(tol: f32, max_iter: u32) -> Self {
        Self { tol, max_iter, check_every: 5 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveStats {
    pub iterations: u32,
    /// |r_k| / |b| of the solver's own recursion at the last check: what
    /// `tol` is judged on.
    pub residual: f32,
    /// |b - A x| / |b| recomputed at the end.
    pub true_residual: f32,
    /// What f32 can attain for this system: `FLOOR_FACTOR` eps |A| |x| / |b|,
    /// |A| estimated as twice the largest diagonal (Gershgorin, for the
    /// diagonally dominant operators here).
    pub floor: f32,
    /// The recursion reached `tol` and the true residual is below
    /// max(tol, floor).
    pub converged: bool,
}

/// x stored in f32 (~6e-8 relative) floors |b - A x| / |b| however far the
/// recursion goes, and the floor grows with the system's size and
/// conditioning (1e-5 on a 10³-row PPE, 1e-4 on 10⁴ rows). The true residual
/// is held to max(tol, the backward-error floor): above it the recursion has
/// drifted from the truth and the solve is reported as not converged.
pub const FLOOR_FACTOR: f32 = 10.0;

/// The system a solve works on: A x = b, x holding the initial guess.
#[derive(Clone, Copy)]
pub(super) struct System<'a> {
    pub a: &'a dyn Operator,
    pub b: &'a wgpu::Buffer,
    pub x: &'a wgpu::Buffer,
}

/// sqrt of a squared norm, keeping NaN (f32::max would turn it into 0 and a
/// broken solve into a converged one).
fn norm(squared: f32) -> f32 {
    if squared.is_nan() {
        f32::NAN
    } else {
        squared.max(0.0).sqrt()
    }
}

pub(super) struct Workspace {
    pub n: u32,
    pub ops: VecOps,
    reducer: Reducer,
    /// The solver's scalars (slots below `RR`), the residual and a 1.
    pub scalars: wgpu::Buffer,
    one: wgpu::Buffer,
    ax: wgpu::Buffer,
    res: wgpu::Buffer,
    dinv: wgpu::Buffer,
    /// The iterate with the smallest residual so far.
    best_x: wgpu::Buffer,
}

impl Workspace {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let ops = VecOps::new(gpu, n)?;
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let mut init = [0f32; SCALARS];
        init[ONE as usize] = 1.0;
        Ok(Self {
            n,
            reducer: Reducer::new(gpu, n)?,
            scalars: gpu.storage_init("krylov scalars", &init)?,
            one: ops.slot(gpu, ONE),
            ax: v("krylov A x")?,
            res: v("krylov true residual")?,
            dinv: v("krylov inverse diagonal")?,
            best_x: v("krylov best iterate")?,
            ops,
        })
    }

    /// The uniform that makes the vector ops scale by scalar `slot`.
    pub fn op(&self, gpu: &Gpu, slot: u32) -> wgpu::Buffer {
        self.ops.slot(gpu, slot)
    }

    /// y += s * x
    pub fn axpy(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        s: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.ops.axpy(gpu, enc, s, &self.scalars, x, y);
    }

    /// y -= s * x
    pub fn axmy(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        s: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.ops.axmy(gpu, enc, s, &self.scalars, x, y);
    }

    /// y = x + s * y
    pub fn xpby(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        s: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.ops.xpby(gpu, enc, s, &self.scalars, x, y);
    }

    pub fn copy(&self, enc: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer) {
        self.ops.copy(enc, from, to);
    }

    /// scalars[slot] = x . y (over the rows of all ranks of `a`)
    pub fn dot(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
        slot: u32,
    ) -> Result<()> {
        self.reducer.record(gpu, enc, Reduction::Dot, x, Some(y));
        enc.copy_buffer_to_buffer(self.reducer.result(), 0, &self.scalars, slot as u64 * 4, 4);
        sum_scalar(gpu, enc, a, &self.scalars, slot)
    }

    /// Records y = A x, x's halo refreshed first on several ranks.
    pub fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) -> Result<()> {
        sync_halo(gpu, enc, a, x)?;
        a.apply(gpu, enc, x, y)?;
        Ok(())
    }

    /// Records r = b - A x.
    pub fn residual(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        r: &wgpu::Buffer,
    ) -> Result<()> {
        self.apply(gpu, enc, a, x, &self.ax)?;
        self.copy(enc, b, r);
        self.axmy(gpu, enc, &self.one, &self.ax, r);
        Ok(())
    }

    fn read_norm(&self, gpu: &Gpu, enc: wgpu::CommandEncoder, a: &dyn Operator, v: &wgpu::Buffer) -> Result<f32> {
        let mut enc = enc;
        self.dot(gpu, &mut enc, a, v, v, RR)?;
        gpu.submit(enc);
        Ok(norm(gpu.read_at::<f32>(&self.scalars, RR as usize, 1)?[0]))
    }

    /// |b - A x| (read back), computed aside.
    fn true_residual(&self, gpu: &Gpu, a: &dyn Operator, b: &wgpu::Buffer, x: &wgpu::Buffer) -> Result<f32> {
        let mut enc = gpu.encoder("krylov true residual");
        self.residual(gpu, &mut enc, a, b, x, &self.res)?;
        self.read_norm(gpu, enc, a, &self.res)
    }

    /// Fits the reductions to the `n` rows of this solve (up to the capacity
    /// the workspace was built for) and, when `n` changed, clears `vectors`
    /// and the workspace's own: entries past `n` stay zero, so the vector
    /// updates (over the capacity) never carry stale values into a row.
    pub fn fit(&self, gpu: &Gpu, n: u32, vectors: &[&wgpu::Buffer]) -> Result<()> {
        ensure!(n <= self.n, "operator has {n} rows, the solver room for {}", self.n);
        if self.reducer.reduced_len() == n {
            return Ok(());
        }
        self.reducer.set_len(gpu, n);
        let mut enc = gpu.encoder("krylov fit");
        for v in vectors.iter().chain([&&self.ax, &&self.res, &&self.dinv]) {
            enc.clear_buffer(v, 0, None);
        }
        gpu.submit(enc);
        Ok(())
    }

    /// Before a solve: the preconditioner's setup and |b|. None when b = 0 (x is
    /// then set to 0, the exact solution).
    pub fn begin(&self, gpu: &Gpu, sys: System, pre: &dyn Preconditioner) -> Result<Option<f32>> {
        let System { a, b, x } = sys;
        ensure!(a.rows() <= self.n, "operator has {} rows, the solver room for {}", a.rows(), self.n);
        pre.setup(gpu, a)?;
        let enc = gpu.encoder("krylov begin");
        let b_norm = self.read_norm(gpu, enc, a, b)?;
        ensure!(b_norm.is_finite(), "the right-hand side is not finite");
        if b_norm > 0.0 {
            return Ok(Some(b_norm));
        }
        let mut enc = gpu.encoder("krylov zero");
        enc.clear_buffer(x, 0, None);
        gpu.submit(enc);
        Ok(None)
    }

    /// The outer loop: records `iteration` `opts.check_every` times per
    /// submission, then judges the true residual; stops at `tol`,
    /// `max_iter`, or after `STALL_CHECKS` checks without a new best. A
    /// solve that ends well above its best check (an f32 breakdown can
    /// blow the iterate up) returns the best iterate instead.
    pub fn iterate(
        &self,
        gpu: &Gpu,
        sys: System,
        r: &wgpu::Buffer,
        b_norm: f32,
        opts: SolveOptions,
        mut iteration: impl FnMut(&mut wgpu::CommandEncoder) -> Result<()>,
    ) -> Result<SolveStats> {
        let SolveOptions { tol, max_iter, check_every } = opts;
        let System { a, b, x } = sys;
        let mut residual = self.read_norm(gpu, gpu.encoder("krylov |r0|"), a, r)? / b_norm;
        let (mut best, mut stalled, mut it) = (residual, 0, 0);
        let mut enc = gpu.encoder("krylov keep start");
        self.copy(&mut enc, x, &self.best_x);
        gpu.submit(enc);
        while residual >= tol && it < max_iter && stalled < STALL_CHECKS {
            let mut enc = gpu.encoder("krylov iterations");
            for _ in 0..check_every.max(1).min(max_iter - it) {
                iteration(&mut enc)?;
                it += 1;
            }
            residual = self.read_norm(gpu, enc, a, r)? / b_norm;
            if !residual.is_finite() {
                break;
            }
            if residual < best {
                (best, stalled) = (residual, 0);
                let mut enc = gpu.encoder("krylov keep best");
                self.copy(&mut enc, x, &self.best_x);
                gpu.submit(enc);
            } else {
                stalled += 1;
            }
        }
        if residual.is_nan() || residual > BLOW_UP * best {
            tracing::debug!(residual, best, iterations = it, "krylov: back to the best iterate");
            let mut enc = gpu.encoder("krylov restore best");
            self.copy(&mut enc, &self.best_x, x);
            gpu.submit(enc);
            residual = best;
        }
        let true_residual = self.true_residual(gpu, a, b, x)? / b_norm;
        let floor = self.floor(gpu, a, x, b_norm)?;
        let converged = residual < tol && true_residual < tol.max(floor);
        Ok(SolveStats { iterations: it, residual, true_residual, floor, converged })
    }

    /// `FLOOR_FACTOR` eps 2 max(diag A) |x| / |b|.
    fn floor(&self, gpu: &Gpu, a: &dyn Operator, x: &wgpu::Buffer, b_norm: f32) -> Result<f32> {
        let mut enc = gpu.encoder("krylov floor");
        a.inverse_diagonal(gpu, &mut enc, &self.dinv);
        self.reducer.record(gpu, &mut enc, Reduction::Min, &self.dinv, None);
        gpu.submit(enc);
        let mut min_dinv = gpu.read::<f32>(self.reducer.result(), 1)?[0];
        if let Some(r) = a.ranks() {
            min_dinv = r.min(min_dinv);
        }
        let x_norm = self.read_norm(gpu, gpu.encoder("krylov |x|"), a, x)?;
        Ok(FLOOR_FACTOR * f32::EPSILON * 2.0 / min_dinv.abs().max(f32::MIN_POSITIVE) * x_norm / b_norm)
    }
}

/// The stats of a solve whose right-hand side is zero.
pub(super) const EXACT: SolveStats =
    SolveStats { iterations: 0, residual: 0.0, true_residual: 0.0, floor: 0.0, converged: true };
