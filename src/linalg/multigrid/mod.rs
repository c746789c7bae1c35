//! The cell multigrid preconditioner M^-1 = D^-1 + P L_1^-1 R: particle
//! residuals restricted to the background cells (R), the Galerkin cell
//! operator L_1 = R A P solved approximately by a V-cycle over the cell
//! hierarchy (or a W-cycle), the correction prolonged back to the particles
//! (P = R^T, piecewise constant). Offered additively (Jacobi plus coarse correction)
//! and multiplicatively (pre-smooth on the particles, restrict, coarse
//! correction, prolong, post-smooth); both are symmetric, so CG may use them.
//!
//! It knows no SPH: an operator offers its cell structure through
//! `CellOperator` (rows sorted by cell, which rows are free, its Galerkin
//! product on the cells).
mod hierarchy;

use anyhow::{ensure, Context as _, Result};
use bytemuck::{Pod, Zeroable};

pub use hierarchy::{level_layouts, LevelUniform, DENSE_MAX};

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

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MgOptions {
    pub form: Form,
    pub cycle: Cycle,
    /// Jacobi sweeps before and after the coarse correction on each cell level.
    pub sweeps: u32,
    /// Jacobi damping on the cell levels and (multiplicative) the particles.
    pub omega: f32,
    /// Scale of every prolonged correction: piecewise-constant aggregates
    /// make the Galerkin operators too stiff (by about 2 per level), so the
    /// V-cycle under-corrects more as levels are added; 1.5 keeps the
    /// iteration counts flat across resolutions (20 at dx = 0.02 and 0.005
    /// on the dam break's PPE, where 1.0 gives 17 and 28).
    pub scale: f32,
}

impl Default for MgOptions {
    fn default() -> Self {
        Self { form: Form::Multiplicative, cycle: Cycle::W, sweeps: 2, omega: 0.7, scale: 1.5 }
    }
}

/// Matches `Transfer` in `shaders/mg_particles.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct TransferUniform {
    n_cells: u32,
    free_row: u32,
    scale: f32,
    _pad: u32,
}

pub struct CellMultigrid {
    opts: MgOptions,
    layout: CellLayout,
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
        ensure!(opts.sweeps >= 1, "the cell multigrid needs at least one smoothing sweep");
        let dim = layout.dim;
        let cells = Hierarchy::new(gpu, layout, &opts).context("building the cell multigrid")?;
        let k = |entry: &str| Kernel::new(gpu, "mg_particles", entry, dim, 64, &[]);
        let ops = VecOps::new(gpu, n)?;
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let transfer = TransferUniform { n_cells: cells.levels[0].n, free_row: FREE_ROW, scale: opts.scale, _pad: 0 };
        Ok(Self {
            restrict: k("restrict_sum")?,
            prolong: k("prolong")?,
            transfer: gpu.uniform("mg particle transfer", &transfer),
            dinv: v("mg inverse diagonal")?,
            dinv_raw: v("mg raw inverse diagonal")?,
            scalars: gpu.storage_init("mg scalars", &[opts.omega, 1.0])?,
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
        c: &dyn CellOperator,
        v: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) {
        let top = &self.cells.levels[0];
        self.restrict.run(gpu, enc, &[&self.transfer, c.cell_start(), c.row_class(), v, &top.b], top.n);
        self.cells.cycle(gpu, enc, 0);
        self.prolong.run(gpu, enc, &[&self.transfer, c.cell_start(), c.row_class(), &top.x, z], top.n);
    }

    /// t = r - A z
    fn residual(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) {
        a.apply(gpu, enc, z, &self.az);
        self.ops.copy(enc, r, &self.t);
        self.ops.axmy(gpu, enc, &self.by_one, &self.scalars, &self.az, &self.t);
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
        let mut enc = gpu.encoder("mg setup");
        match self.opts.form {
            Form::Additive => a.inverse_diagonal(gpu, &mut enc, &self.dinv),
            Form::Multiplicative => {
                a.inverse_diagonal(gpu, &mut enc, &self.dinv_raw);
                enc.clear_buffer(&self.dinv, 0, None);
                self.ops.axpy(gpu, &mut enc, &self.by_omega, &self.scalars, &self.dinv_raw, &self.dinv);
            }
        }
        c.galerkin(gpu, &mut enc, &self.cells.levels[0].stencil);
        self.cells.record_setup(gpu, &mut enc);
        gpu.submit(enc);
        Ok(())
    }

    fn apply(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, a: &dyn Operator, r: &wgpu::Buffer, z: &wgpu::Buffer) {
        let Ok(c) = self.cell_operator(a) else {
            // `setup` has already refused this operator.
            return;
        };
        self.ops.diag(gpu, enc, &self.dinv, r, z);
        match self.opts.form {
            Form::Additive => self.coarse(gpu, enc, c, r, z),
            Form::Multiplicative => {
                self.residual(gpu, enc, a, r, z);
                self.coarse(gpu, enc, c, &self.t, z);
                self.residual(gpu, enc, a, r, z);
                self.ops.diag_add(gpu, enc, &self.dinv, &self.t, z);
            }
        }
    }
}
