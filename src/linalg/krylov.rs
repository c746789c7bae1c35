//! What the Krylov solvers share: the operator interface, options and
//! statistics, and a workspace holding the vector kernels, the dot products
//! into a GPU scalar buffer, and the outer loop that judges convergence.
//!
//! The iterate is kept in double-single: the solver's updates go into an
//! f32 increment `dx`, folded at every check into (x, x_lo) with x the f32
//! rounding of the sum. An iterate stored in f32 alone floors |b - A x|/|b|
//! at about eps |A| |x| / |b| (4e-7 to 4e-5 on the dam-break PPEs, above a
//! tolerance of 1e-6), however far the recursion goes; the extended residual
//! b - A x - A x_lo has no such floor for operators applied in difference
//! form. The loop judges the recursive residual every `check_every`
//! iterations (one 4-byte read) and, when it has fallen by `RELIABLE` or
//! below `tol`, replaces it by the extended true residual (a reliable
//! update), which alone decides convergence. A solve whose true residual
//! stops falling above `tol` stops there and says so (`on_floor`).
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
/// Iterations without a new best recursive residual before a solve counts
/// as stalled (counted in iterations, not checks: checking every iteration
/// must not make a slow solve's plateau a stall).
const STALL_ITERATIONS: u32 = 100;
/// The recursive residual's fall, since the last true one, that triggers a
/// reliable update.
const RELIABLE: f32 = 0.01;
/// Reliable updates in a row that do not lower the best true residual by
/// `GAIN`, over `FLOOR_ITERATIONS` or more, before a solve is judged to be
/// on its floor, where the true residual is below `FLOOR_MAX`: no f32
/// floor lies that high, a solve stuck there stalled. (Updates come close
/// together just above `tol`, where the recursion keeps dipping below it:
/// two of them a few iterations apart say nothing of a floor.)
const FLOOR_UPDATES: u32 = 2;
const FLOOR_ITERATIONS: u32 = 2 * UPDATE_ITERATIONS;
const GAIN: f32 = 0.9;
const FLOOR_MAX: f32 = 1e-3;
/// Iterations after which a reliable update comes anyway (so a solve on
/// its floor, whose recursion falls slowly from the replaced residual, is seen).
const UPDATE_ITERATIONS: u32 = 20;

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
    /// |r_k| / |b| of the solver's own recursion at the last check.
    pub residual: f32,
    /// |b - A x| / |b| of the returned iterate (its double-single value),
    /// recomputed at the end: what convergence is judged on.
    pub true_residual: f32,
    /// The solve stopped above `tol` because its residual stopped falling
    /// (not at `max_iter`): it asked for more than this system's arithmetic
    /// gives.
    pub on_floor: bool,
    /// The true residual is below `tol`.
    pub converged: bool,
}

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
    /// The solver's change of the iterate since the last fold.
    pub dx: wgpu::Buffer,
    /// The low words of the double-single iterate (x holds the high ones).
    x_lo: wgpu::Buffer,
    /// The iterate with the smallest residual so far.
    best_x: wgpu::Buffer,
    best_lo: wgpu::Buffer,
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
            dx: v("krylov increment")?,
            x_lo: v("krylov iterate low words")?,
            best_x: v("krylov best iterate")?,
            best_lo: v("krylov best iterate low words")?,
            ops,
        })
    }

    pub fn low_words(&self) -> &wgpu::Buffer {
        &self.x_lo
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

    /// Records r = b - A (x + x_lo): the residual of the double-single
    /// iterate, whose terms the f32 x alone would round away.
    pub fn extended_residual(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        sys: System,
        r: &wgpu::Buffer,
    ) -> Result<()> {
        self.residual(gpu, enc, sys.a, sys.b, sys.x, r)?;
        self.apply(gpu, enc, sys.a, &self.x_lo, &self.ax)?;
        self.axmy(gpu, enc, &self.one, &self.ax, r);
        Ok(())
    }

    /// Records (x, x_lo) += dx, dx = 0.
    fn fold(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer) {
        self.ops.fold(gpu, enc, &self.one, &self.scalars, &self.dx, x, &self.x_lo);
        enc.clear_buffer(&self.dx, 0, None);
    }

    fn read_norm(&self, gpu: &Gpu, enc: wgpu::CommandEncoder, a: &dyn Operator, v: &wgpu::Buffer) -> Result<f32> {
        let mut enc = enc;
        self.dot(gpu, &mut enc, a, v, v, RR)?;
        gpu.submit(enc);
        Ok(norm(gpu.read_at::<f32>(&self.scalars, RR as usize, 1)?[0]))
    }

    /// Replaces r by the extended true residual; returns |r| (read back).
    fn reliable_update(&self, gpu: &Gpu, sys: System, r: &wgpu::Buffer) -> Result<f32> {
        let mut enc = gpu.encoder("krylov reliable update");
        self.extended_residual(gpu, &mut enc, sys, r)?;
        self.read_norm(gpu, enc, sys.a, r)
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
        for v in vectors.iter().chain([&&self.ax, &&self.res]) {
            enc.clear_buffer(v, 0, None);
        }
        gpu.submit(enc);
        Ok(())
    }

    /// Before a solve: the preconditioner's setup and |b|, the iterate's
    /// low words and increment cleared. None when b = 0 (x is then set to
    /// 0, the exact solution).
    pub fn begin(&self, gpu: &Gpu, sys: System, pre: &dyn Preconditioner) -> Result<Option<f32>> {
        let System { a, b, x } = sys;
        ensure!(a.rows() <= self.n, "operator has {} rows, the solver room for {}", a.rows(), self.n);
        pre.setup(gpu, a)?;
        let mut enc = gpu.encoder("krylov begin");
        enc.clear_buffer(&self.x_lo, 0, None);
        enc.clear_buffer(&self.dx, 0, None);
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

    /// The outer loop: records `iteration` (which updates `dx`, not x)
    /// `opts.check_every` times per submission, folds dx into the iterate
    /// and reads the recursive residual; replaces it by the true one when it
    /// has fallen by `RELIABLE` or below `tol`, or after `UPDATE_ITERATIONS`.
    /// Stops when the true residual is below `tol`, at `max_iter`, after
    /// `STALL_ITERATIONS` without a new best, or on the floor
    /// (`FLOOR_UPDATES` reliable updates in a row without a gain). A solve
    /// that ends above the best true residual its reliable updates saw (past
    /// the floor, or after an f32 breakdown) returns that iterate instead.
    /// `r` must hold b - A (x + x_lo) on entry.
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
        let (a, x) = (sys.a, sys.x);
        let mut residual = self.read_norm(gpu, gpu.encoder("krylov |r0|"), a, r)? / b_norm;
        // truth: the true residual of the last reliable update; fresh: the
        // iterate has not moved since.
        let (mut truth, mut best_truth, mut fresh) = (residual, residual, true);
        let (mut best, mut stalled, mut flat, mut it, mut since) = (residual, 0, 0, 0, 0);
        // The iteration of the last reliable update that gained.
        let mut gained_at = 0;
        let on_its_floor =
            |flat: u32, it: u32, gained_at: u32| flat >= FLOOR_UPDATES && it - gained_at >= FLOOR_ITERATIONS;
        self.save_best(gpu, x);
        while truth >= tol && it < max_iter && stalled < STALL_ITERATIONS && !on_its_floor(flat, it, gained_at) {
            let mut enc = gpu.encoder("krylov iterations");
            let step = check_every.max(1).min(max_iter - it);
            for _ in 0..step {
                iteration(&mut enc)?;
                it += 1;
            }
            self.fold(gpu, &mut enc, x);
            residual = self.read_norm(gpu, enc, a, r)? / b_norm;
            (fresh, since) = (false, since + check_every.max(1));
            if !residual.is_finite() {
                break;
            }
            if residual < tol || residual < RELIABLE * truth || since >= UPDATE_ITERATIONS {
                truth = self.reliable_update(gpu, sys, r)? / b_norm;
                (fresh, since) = (true, 0);
                if truth >= GAIN * best_truth && truth < FLOOR_MAX {
                    flat += 1;
                } else {
                    (flat, gained_at) = (0, it);
                }
                if truth < best_truth {
                    best_truth = truth;
                    self.save_best(gpu, x);
                }
                residual = truth;
            }
            if residual < best {
                (best, stalled) = (residual, 0);
            } else {
                stalled += step;
            }
        }
        let mut true_residual = if fresh {
            truth
        } else {
            let mut enc = gpu.encoder("krylov true residual");
            self.extended_residual(gpu, &mut enc, sys, &self.res)?;
            self.read_norm(gpu, enc, a, &self.res)? / b_norm
        };
        // Past the floor, or after an f32 breakdown, the iterate can wander
        // from the best one its reliable updates saw: that one is returned.
        if true_residual.is_nan() || true_residual > best_truth {
            tracing::debug!(true_residual, best_truth, iterations = it, "krylov: back to the best iterate");
            self.restore_best(gpu, x);
            true_residual = best_truth;
        }
        let converged = true_residual < tol;
        // A stall (no new best in `STALL_ITERATIONS`) is the same limit seen
        // from the recursion.
        let on_floor = !converged
            && true_residual.is_finite()
            && (on_its_floor(flat, it, gained_at) || stalled >= STALL_ITERATIONS);
        Ok(SolveStats { iterations: it, residual, true_residual, on_floor, converged })
    }

    fn save_best(&self, gpu: &Gpu, x: &wgpu::Buffer) {
        let mut enc = gpu.encoder("krylov keep best");
        self.copy(&mut enc, x, &self.best_x);
        self.copy(&mut enc, &self.x_lo, &self.best_lo);
        gpu.submit(enc);
    }

    fn restore_best(&self, gpu: &Gpu, x: &wgpu::Buffer) {
        let mut enc = gpu.encoder("krylov restore best");
        self.copy(&mut enc, &self.best_x, x);
        self.copy(&mut enc, &self.best_lo, &self.x_lo);
        gpu.submit(enc);
    }
}

/// The stats of a solve whose right-hand side is zero.
pub(super) const EXACT: SolveStats =
    SolveStats { iterations: 0, residual: 0.0, true_residual: 0.0, on_floor: false, converged: true };
