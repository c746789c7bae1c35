//! The cell multigrid preconditioner M^-1 = D^-1 + P L_1^-1 R: particle
//! residuals restricted to the background cells (R), the Galerkin cell
//! operator L_1 = R A P solved approximately by a V-cycle over the cell
//! hierarchy (or a W-cycle), the correction prolonged back to the particles
//! (P = R^T, piecewise constant, or smoothed: `Transfer`). Offered additively (Jacobi plus coarse correction)
//! and multiplicatively (pre-smooth on the particles, restrict, coarse
//! correction, prolong, post-smooth); both are symmetric, so CG may use them.
//! The multiplicative form's residual after the coarse correction comes
//! from the operator's rows against the cells (A P, recorded once per
//! setup where the operator offers it), not from a second operator apply.
//!
//! It knows no SPH: an operator offers its cell structure through
//! `CellOperator` (rows sorted by cell, which rows are free, its Galerkin
//! product on the cells).
//!
//! On several ranks each rank smooths, restricts and prolongs its own cells
//! of the finer levels, with one halo layer of cells exchanged with each
//! neighbour (`split`); the first level of at most `Spread::gather_cells`
//! cells, or the first a rank would own no layer of, is gathered whole onto
//! every rank, and the coarser ones run redundantly.
//! Every cell value is the one-rank value, so the preconditioner is the
//! one-rank one and the iteration counts do not depend on the rank count
//! (the dot products' partial sums aside).
mod hierarchy;
mod split;

use std::ops::Range;

use anyhow::{ensure, Context as _, Result};
use bytemuck::{Pod, Zeroable};

pub use hierarchy::{level_layouts, level_radii, stencil_len, LevelUniform, DENSE_MAX};
pub use split::HaloRanges;

use super::ranks::sync_halo;
use super::vec_ops::VecOps;
use super::{Operator, Preconditioner};
use crate::gpu::{Gpu, Kernel};
use crate::Dim;
use hierarchy::Hierarchy;

/// Rows whose class is at least this are unknowns the coarse correction may
/// change; lower classes are fixed rows (identity, e.g. Dirichlet).
pub const FREE_ROW: u32 = 2;

/// A box of cells with keys sum c[a] strides[a].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellLayout {
    pub dim: Dim,
    pub dims: [u32; 3],
    pub strides: [u32; 3],
}

impl CellLayout {
    pub fn cells(&self) -> u64 {
        self.dims[..self.dim.n()].iter().map(|&d| d as u64).product()
    }

    /// The axis of the largest stride (of the longer axis where a
    /// one-cell axis ties it): its layers are contiguous runs of keys.
    pub fn slowest(&self) -> usize {
        (0..self.dim.n()).max_by_key(|&a| (self.strides[a], self.dims[a])).unwrap_or(0)
    }

    /// Cells of one layer along the slowest axis.
    pub fn layer_cells(&self) -> u64 {
        self.cells() / self.dims[self.slowest()].max(1) as u64
    }

    /// The box of `layers` along the slowest axis (same strides).
    pub fn layers(&self, layers: Range<u32>) -> CellLayout {
        let mut out = *self;
        out.dims[self.slowest()] = layers.len() as u32;
        out
    }
}

/// An operator whose rows are grouped by background cell.
pub trait CellOperator {
    fn layout(&self) -> CellLayout;
    /// Rows of cell k are `cell_start[k]..cell_start[k + 1]`.
    fn cell_start(&self) -> &wgpu::Buffer;
    /// Per row: `>= FREE_ROW` for unknowns, below for fixed rows.
    fn row_class(&self) -> &wgpu::Buffer;
    /// Records R A P over the free rows into `out`: per cell its 3^d
    /// couplings, index sum (o[a] + 1) 3^a for neighbour offset o.
    fn galerkin(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer);
    /// Whether `particle_couplings` records anything.
    fn has_particle_couplings(&self) -> bool {
        false
    }
    /// Records A P (the operator's own rows, not the Galerkin operator's)
    /// into `out`: per row its 3^d couplings to the cells around its own,
    /// indexed as in `galerkin`, zero for fixed and halo rows. Operators
    /// without it leave the multigrid to apply them instead.
    fn particle_couplings(&self, _gpu: &Gpu, _enc: &mut wgpu::CommandEncoder, _out: &wgpu::Buffer) {}
    /// Whether `smoothed_couplings` records anything.
    fn has_smoothed_couplings(&self) -> bool {
        false
    }
    /// Records A P_s for the smoothed transfer (`Transfer::Smoothed`) into
    /// `out`: per row its 5^d couplings to the cells within 2 of its own
    /// (index `offset_of(k, 2)` in stencil.wgsl), from the row couplings
    /// A P in `couplings`, 1 / diag(A) in `inv_diag` and the damping w,
    /// the omega of `smoothing` (a level uniform of the operator's cells);
    /// zero for fixed and halo rows. Offered where `has_smoothed_couplings`.
    fn smoothed_couplings(&self, _gpu: &Gpu, _enc: &mut wgpu::CommandEncoder, _bufs: SmoothedInputs) {}
}

/// What `CellOperator::smoothed_couplings` reads and writes.
pub struct SmoothedInputs<'a> {
    pub smoothing: &'a wgpu::Buffer,
    pub couplings: &'a wgpu::Buffer,
    pub inv_diag: &'a wgpu::Buffer,
    pub out: &'a wgpu::Buffer,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// z = D^-1 r + P L^-1 R r
    Additive,
    /// Particle Jacobi, coarse correction of its residual, Jacobi again.
    Multiplicative,
}

/// How often each cell level corrects from the next coarser one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cycle {
    /// Once: the cheapest, but piecewise-constant aggregates lose a little
    /// per level, so its iteration counts creep up as levels are added
    /// (dam-break PPE, MG-PCG: 13 at 1 071 particles, 20 at 40 844).
    V,
    /// Twice: flat counts (14 to 16 over the same range) for about twice
    /// the cell-level work, which is small beside the particle level.
    W,
}

impl Cycle {
    /// Coarse corrections per visit of a level.
    pub fn visits(self) -> u32 {
        match self {
            Cycle::V => 1,
            Cycle::W => 2,
        }
    }
}

/// How corrections pass between the particles and the finest cell level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transfer {
    /// Piecewise constant over a cell's free rows; the cell operator
    /// R A P couples each cell to its 3^d neighbours.
    Constant,
    /// Smoothed aggregation: P_s = (I - w D^-1 A) P with w = `SMOOTHING`,
    /// R = P_s^T. Its cell operator P_s^T A P_s couples each cell to the
    /// 7^d within 3 (the next level 5^d, then 3^d), built from the
    /// operator's rows A P_s (5^d each, which also give the residual after
    /// the correction). With `particle_omega` and `particle_visits` the
    /// dam-break systems take 8-9 CG iterations instead of 14-17
    /// (benches/RESULTS.md). Needs the operator's row couplings and
    /// smoothed rows (the Shao-Lo Laplacian) and one rank.
    Smoothed,
}

impl Transfer {
    /// Stencil radius of the finest cell level's operator.
    pub fn cell_radius(self) -> u32 {
        match self {
            Transfer::Constant => 1,
            Transfer::Smoothed => 3,
        }
    }

    /// The multiplicative form's Jacobi damping on the particles, given
    /// the cell levels' `omega`. With the smoothed transfer 0.9 (the SciPy
    /// model, `benches/amg/cell_mg_variants.py`: 9-10 iterations against
    /// 10-11 at 0.7; below 0.7 they rise).
    pub fn particle_omega(self, omega: f32) -> f32 {
        match self {
            Transfer::Constant => omega,
            Transfer::Smoothed => 0.9,
        }
    }

    /// Coarse corrections of the particles per application (multiplicative
    /// form). The smoothed transfer's second one costs no operator apply
    /// (its residual comes from the stored rows A P_s) and flattens the
    /// counts (8-9 over 37x the free rows of the dam-break systems).
    pub fn particle_visits(self) -> u32 {
        match self {
            Transfer::Constant => 1,
            Transfer::Smoothed => 2,
        }
    }
}

/// The prolongator's damping w in `Transfer::Smoothed`: smoothed
/// aggregation's 4 / (3 lambda_max(D^-1 A)) for the lambda_max of 1.3-1.45
/// that 50 power iterations give on the dam-break systems (Gershgorin
/// bounds it by 2); the iteration counts are flat for w in 0.8-1.1.
pub const SMOOTHING: f32 = 0.9;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MgOptions {
    pub form: Form,
    pub cycle: Cycle,
    pub transfer: Transfer,
    /// Jacobi sweeps before and after the coarse correction on each cell level.
    pub sweeps: u32,
    /// Jacobi damping on the cell levels and (multiplicative) the particles.
    pub omega: f32,
    /// Scale of every piecewise-constant prolonged correction (the cell
    /// levels', and the particles' with `Transfer::Constant`): such aggregates
    /// make the Galerkin operators too stiff (by about 2 per level), so the
    /// V-cycle under-corrects more as levels are added; 1.5 keeps the
    /// iteration counts flat across resolutions (20 at dx = 0.02 and 0.005
    /// on the dam break's PPE, where 1.0 gives 17 and 28).
    pub scale: f32,
}

impl Default for MgOptions {
    fn default() -> Self {
        Self {
            form: Form::Multiplicative,
            cycle: Cycle::W,
            transfer: Transfer::Constant,
            sweeps: 2,
            omega: 0.7,
            scale: 1.5,
        }
    }
}

/// Matches `Transfer` in `shaders/shared/transfer.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct TransferUniform {
    n_cells: u32,
    free_row: u32,
    scale: f32,
    _pad: u32,
}

/// Where one rank's operator sits among the ranks'.
pub struct Spread<'a> {
    /// The whole domain's cells.
    pub whole: CellLayout,
    pub rank: usize,
    /// The slices: rank r owns layers `bounds[r]..bounds[r + 1]` of
    /// `whole` along its slowest key axis.
    pub bounds: &'a [u32],
    /// Levels of more cells are split over the ranks (`split`).
    pub gather_cells: u64,
}

/// The default `parallel.mg_gather_cells`: a split level costs about nine
/// halo exchanges a visit (each a GPU-host round trip and a message), a
/// gathered one an all-gather of its cells per visit of the level above
/// and none below, so levels are gathered from 2^18 cells (1 MB) down.
pub const GATHER_CELLS: u64 = 1 << 18;

/// The smoothed transfer's buffers and kernels (`Transfer::Smoothed`).
struct Smoothed {
    /// The operator's cells with omega = `SMOOTHING`.
    level: wgpu::Buffer,
    /// A P_s per row, 5^d each.
    rows: wgpu::Buffer,
    /// The operator's cells with radius 2 and no scale (`mg_coupled` on `rows`).
    coupled_level: wgpu::Buffer,
    galerkin: Kernel,
    restrict: Kernel,
    prolong: Kernel,
}

pub struct CellMultigrid {
    opts: MgOptions,
    /// The operator's cells (a rank's slice on several ranks).
    layout: CellLayout,
    /// `layout` as a level (for `mg_coupled`).
    layout_level: wgpu::Buffer,
    /// A P per row (multiplicative form or smoothed transfer; made at the
    /// first setup whose operator offers it).
    couplings: std::cell::OnceCell<wgpu::Buffer>,
    smoothed: Option<Smoothed>,
    coupled: Kernel,
    ops: VecOps,
    cells: Hierarchy,
    restrict: Kernel,
    prolong: Kernel,
    transfer: wgpu::Buffer,
    /// 1 / diag(A), times omega in the multiplicative form.
    dinv: wgpu::Buffer,
    dinv_raw: wgpu::Buffer,
    /// [omega, 1]: scalars of the vector updates.
    scalars: wgpu::Buffer,
    by_omega: wgpu::Buffer,
    by_one: wgpu::Buffer,
    az: wgpu::Buffer,
    t: wgpu::Buffer,
}

impl CellMultigrid {
    /// For operators of `n` rows on the cells `layout`.
    pub fn new(gpu: &Gpu, n: u32, layout: CellLayout, opts: MgOptions) -> Result<Self> {
        Self::spread(gpu, n, layout, None, opts)
    }

    /// As `new`, for an operator on a rank's slice `layout` (its layers
    /// and their halo) of the cells `spread.whole`, or on all of them (None).
    pub fn spread(gpu: &Gpu, n: u32, layout: CellLayout, spread: Option<Spread>, opts: MgOptions) -> Result<Self> {
        ensure!(opts.sweeps >= 1, "the cell multigrid needs at least one smoothing sweep");
        ensure!(
            spread.is_none() || opts.transfer == Transfer::Constant,
            "the smoothed cell transfer (scheme.solver.mg_transfer = \"smoothed\") runs on one rank only; \
             set mg_transfer = \"constant\" to run on several"
        );
        let dim = layout.dim;
        let base = spread.as_ref().map_or(layout, |s| s.whole);
        let cells = Hierarchy::new(gpu, base, &opts, spread.as_ref()).context("building the cell multigrid")?;
        ensure!(
            cells.top() == layout,
            "the operator's cells {layout:?} are not the multigrid's finest level {:?} on this rank",
            cells.top()
        );
        let k = |entry: &str| Kernel::new(gpu, "mg_particles", entry, dim, 64, &[]);
        let ops = VecOps::new(gpu, n)?;
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let n_cells = layout.cells() as u32;
        // A smoothed prolongator is no stiffer than the operator: no scale.
        let scale = if opts.transfer == Transfer::Smoothed { 1.0 } else { opts.scale };
        let transfer = TransferUniform { n_cells, free_row: FREE_ROW, scale, _pad: 0 };
        let layout_level = gpu.params("mg operator cells", &LevelUniform::of(layout, opts.omega, opts.scale, 1));
        let smoothed = match opts.transfer {
            Transfer::Constant => None,
            Transfer::Smoothed => {
                let s = |entry: &str| Kernel::new(gpu, "mg_smoothed", entry, dim, 64, &[]);
                Some(Smoothed {
                    level: gpu.params("mg smoothing", &LevelUniform::of(layout, SMOOTHING, 1.0, 1)),
                    rows: gpu.storage("mg smoothed rows", n as u64 * stencil_len(dim, 2) as u64 * 4)?,
                    coupled_level: gpu.params("mg smoothed rows' cells", &LevelUniform::of(layout, opts.omega, 1.0, 2)),
                    galerkin: Kernel::new(gpu, "mg_smoothed_galerkin", "main", dim, 64, &[])?,
                    restrict: s("restrict_smoothed")?,
                    prolong: s("prolong_smoothed")?,
                })
            }
        };
        Ok(Self {
            layout_level,
            couplings: std::cell::OnceCell::new(),
            smoothed,
            coupled: Kernel::new(gpu, "mg_coupled", "main", dim, 64, &[])?,
            restrict: k("restrict_sum")?,
            prolong: k("prolong")?,
            transfer: gpu.params("mg particle transfer", &transfer),
            dinv: v("mg inverse diagonal")?,
            dinv_raw: v("mg raw inverse diagonal")?,
            scalars: gpu.storage_init("mg scalars", &[opts.transfer.particle_omega(opts.omega), 1.0])?,
            by_omega: ops.slot(gpu, 0),
            by_one: ops.slot(gpu, 1),
            az: v("mg A z")?,
            t: v("mg residual")?,
            ops,
            cells,
            layout,
            opts,
        })
    }

    pub fn levels(&self) -> usize {
        self.cells.levels.len()
    }

    /// The Galerkin stencils of level `l` (for tests).
    pub fn stencils(&self, l: usize) -> &wgpu::Buffer {
        &self.cells.levels[l].stencil
    }

    pub fn stencil_len(&self) -> u32 {
        self.cells.stencil_len()
    }

    fn cell_operator<'a>(&self, a: &'a dyn Operator) -> Result<&'a dyn CellOperator> {
        let c = a.cells().context("the cell multigrid needs an operator on background cells")?;
        ensure!(c.layout() == self.layout, "the operator's cells differ from the multigrid's");
        Ok(c)
    }

    /// z += scale P L^-1 R v: the coarse correction.
    fn coarse(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        c: &dyn CellOperator,
        v: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        let cells = self.layout.cells() as u32;
        self.transfer_kernel(gpu, enc, c, true, v, self.cells.top_b(), cells);
        self.cells.solve_top(gpu, enc, a.ranks())?;
        self.transfer_kernel(gpu, enc, c, false, self.cells.top_x(), z, cells);
        Ok(())
    }

    /// Restricts `from` (particles) into `to` (cells), or prolongs `from`
    /// (cells) onto `to` (particles, added), with the transfer chosen.
    #[allow(clippy::too_many_arguments)]
    fn transfer_kernel(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        c: &dyn CellOperator,
        restrict: bool,
        from: &wgpu::Buffer,
        to: &wgpu::Buffer,
        cells: u32,
    ) {
        let common = [("tr", &self.transfer), ("cell_start", c.cell_start()), ("row_class", c.row_class())];
        match (&self.smoothed, self.couplings.get()) {
            (Some(sm), Some(couplings)) => {
                let kernel = if restrict { &sm.restrict } else { &sm.prolong };
                let bufs = [
                    common[0],
                    ("lv", &sm.level),
                    common[1],
                    common[2],
                    ("couplings", couplings),
                    ("inv_diag", &self.dinv_raw),
                    ("from_vec", from),
                    ("to_vec", to),
                ];
                kernel.run(gpu, enc, &bufs, cells);
            }
            _ => {
                let kernel = if restrict { &self.restrict } else { &self.prolong };
                let bufs = [common[0], common[1], common[2], ("from_vec", from), ("to_vec", to)];
                kernel.run(gpu, enc, &bufs, cells);
            }
        }
    }

    /// Records the finest cell level's operator P_s^T A P_s (the row
    /// couplings already recorded).
    fn smoothed_galerkin(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, c: &dyn CellOperator, sm: &Smoothed) {
        let couplings = self.couplings.get().expect("recorded before");
        let inputs = SmoothedInputs { smoothing: &sm.level, couplings, inv_diag: &self.dinv_raw, out: &sm.rows };
        c.smoothed_couplings(gpu, enc, inputs);
        sm.galerkin.run(
            gpu,
            enc,
            &[
                ("tr", &self.transfer),
                ("lv", &sm.level),
                ("cell_start", c.cell_start()),
                ("row_class", c.row_class()),
                ("couplings", couplings),
                ("inv_diag", &self.dinv_raw),
                ("rows", &sm.rows),
                ("stencils", &self.cells.levels[0].stencil),
            ],
            self.cells.levels[0].n * 7,
        );
    }

    /// t -= scale A P x, x the coarse correction `coarse` just prolonged:
    /// the residual of the corrected z without an operator apply.
    /// With the smoothed transfer, t -= A P_s x from the rows K P_s.
    fn coupled_update(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        c: &dyn CellOperator,
        couplings: &wgpu::Buffer,
    ) {
        let x = self.cells.top_x();
        let (lv, couplings) = match &self.smoothed {
            Some(sm) => (&sm.coupled_level, &sm.rows),
            None => (&self.layout_level, couplings),
        };
        self.coupled.run(
            gpu,
            enc,
            &[
                ("lv", lv),
                ("cell_start", c.cell_start()),
                ("couplings", couplings),
                ("from_level", x),
                ("to_vec", &self.t),
            ],
            self.layout.cells() as u32,
        );
    }

    /// t = r - A z
    fn residual(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        sync_halo(gpu, enc, a, z)?;
        a.apply(gpu, enc, z, &self.az)?;
        self.ops.copy(enc, r, &self.t);
        self.ops.axmy(gpu, enc, &self.by_one, &self.scalars, &self.az, &self.t);
        Ok(())
    }
}

impl Preconditioner for CellMultigrid {
    fn name(&self) -> &'static str {
        match self.opts.form {
            Form::Additive => "mg-additive",
            Form::Multiplicative => "mg",
        }
    }

    fn setup(&self, gpu: &Gpu, a: &dyn Operator) -> Result<()> {
        let c = self.cell_operator(a)?;
        ensure!(
            self.smoothed.is_none() || (c.has_particle_couplings() && c.has_smoothed_couplings()),
            "the smoothed cell transfer (scheme.solver.mg_transfer = \"smoothed\") needs the operator's rows \
             against its cells, which only the Shao-Lo Laplacian offers; set mg_transfer = \"constant\""
        );
        let mut enc = gpu.encoder("mg setup");
        // Rows past the operator's (several ranks) stay zero.
        enc.clear_buffer(&self.az, 0, None);
        enc.clear_buffer(&self.t, 0, None);
        a.inverse_diagonal(gpu, &mut enc, &self.dinv_raw);
        enc.clear_buffer(&self.dinv, 0, None);
        let w = if self.opts.form == Form::Additive { &self.by_one } else { &self.by_omega };
        self.ops.axpy(gpu, &mut enc, w, &self.scalars, &self.dinv_raw, &self.dinv);
        let wants_couplings = self.opts.form == Form::Multiplicative || self.smoothed.is_some();
        if wants_couplings && c.has_particle_couplings() {
            let words = self.ops.n as u64 * 3u64.pow(self.layout.dim.n() as u32);
            let out = match self.couplings.get() {
                Some(out) => out,
                None => {
                    let made = gpu.storage("mg particle couplings", words * 4)?;
                    self.couplings.get_or_init(|| made)
                }
            };
            c.particle_couplings(gpu, &mut enc, out);
        }
        ensure!(
            self.cells.is_split() == a.ranks().is_some(),
            "the cell multigrid was built for another distribution of the operator's rows"
        );
        match &self.smoothed {
            Some(sm) => self.smoothed_galerkin(gpu, &mut enc, c, sm),
            None => c.galerkin(gpu, &mut enc, self.cells.top_stencil()),
        }
        self.cells.setup(gpu, &mut enc, a.ranks())?;
        gpu.submit(enc);
        Ok(())
    }

    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        let c = self.cell_operator(a)?;
        self.ops.diag(gpu, enc, &self.dinv, r, z);
        match self.opts.form {
            Form::Additive => self.coarse(gpu, enc, a, c, r, z),
            Form::Multiplicative => {
                self.residual(gpu, enc, a, r, z)?;
                for _ in 0..self.opts.transfer.particle_visits() {
                    self.coarse(gpu, enc, a, c, &self.t, z)?;
                    match self.couplings.get().filter(|_| c.has_particle_couplings()) {
                        Some(couplings) => self.coupled_update(gpu, enc, c, couplings),
                        None => self.residual(gpu, enc, a, r, z)?,
                    }
                }
                self.ops.diag_add(gpu, enc, &self.dinv, &self.t, z);
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<TransferUniform>("shared/transfer.wgsl", "Transfer");
    }
}
