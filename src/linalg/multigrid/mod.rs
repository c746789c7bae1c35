//! The cell multigrid preconditioner M^-1 = D^-1 + P L_1^-1 R: particle
//! residuals restricted to the background cells (R), the Galerkin cell
//! operator L_1 = R A P solved approximately by a V-cycle over the cell
//! hierarchy (or a W-cycle), the correction prolonged back to the particles
//! (P = R^T, piecewise constant). Offered additively (Jacobi plus coarse correction)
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
//! On several ranks every rank holds the whole cell hierarchy: each rank's
//! own cells of the Galerkin stencils (once per solve) and of the restricted
//! residual (once per application) are gathered onto all ranks, which then
//! run the same cycle redundantly, so the preconditioner is the one-rank one
//! and the iteration counts do not depend on the rank count. It costs one
//! gather of the finest cell level (about 1/9 of the particles in 2D, 1/27
//! in 3D) per application.
mod hierarchy;

use anyhow::{ensure, Context as _, Result};
use bytemuck::{Pod, Zeroable};

pub use hierarchy::{level_layouts, LevelUniform, DENSE_MAX};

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

/// Matches `Transfer` in `shaders/linalg/multigrid/mg_particles.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct TransferUniform {
    n_cells: u32,
    free_row: u32,
    scale: f32,
    _pad: u32,
}

/// The finest level as one rank's operator sees it: its slice of the
/// cells (own layers and halo), apart from the whole hierarchy's level 0.
struct LocalCells {
    n: u32,
    b: wgpu::Buffer,
    x: wgpu::Buffer,
    stencil: wgpu::Buffer,
}

pub struct CellMultigrid {
    opts: MgOptions,
    /// The operator's cells (a rank's slice on several ranks).
    layout: CellLayout,
    /// `layout` as a level (for `mg_coupled`).
    layout_level: wgpu::Buffer,
    /// A P per row (multiplicative form; made at the first setup whose
    /// operator offers it).
    couplings: std::cell::OnceCell<wgpu::Buffer>,
    coupled: Kernel,
    local: Option<LocalCells>,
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

    /// As `new`, for an operator on a rank's slice `layout` of the cells
    /// `whole` (the hierarchy is built on `whole`), or on all of them (None).
    pub fn spread(gpu: &Gpu, n: u32, layout: CellLayout, whole: Option<CellLayout>, opts: MgOptions) -> Result<Self> {
        ensure!(opts.sweeps >= 1, "the cell multigrid needs at least one smoothing sweep");
        let dim = layout.dim;
        let cells = Hierarchy::new(gpu, whole.unwrap_or(layout), &opts).context("building the cell multigrid")?;
        let k = |entry: &str| Kernel::new(gpu, "mg_particles", entry, dim, 64, &[]);
        let ops = VecOps::new(gpu, n)?;
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        let local = match whole {
            None => None,
            Some(_) => {
                let m = layout.cells();
                Some(LocalCells {
                    n: m as u32,
                    b: gpu.storage("mg slice residual", m * 4)?,
                    x: gpu.storage("mg slice correction", m * 4)?,
                    stencil: gpu.storage("mg slice stencils", m * cells.stencil_len() as u64 * 4)?,
                })
            }
        };
        let n_cells = local.as_ref().map_or(cells.levels[0].n, |l| l.n);
        let transfer = TransferUniform { n_cells, free_row: FREE_ROW, scale: opts.scale, _pad: 0 };
        let layout_level = gpu.params("mg operator cells", &LevelUniform::of(layout, opts.omega, opts.scale));
        Ok(Self {
            layout_level,
            couplings: std::cell::OnceCell::new(),
            coupled: Kernel::new(gpu, "mg_coupled", "main", dim, 64, &[])?,
            restrict: k("restrict_sum")?,
            prolong: k("prolong")?,
            transfer: gpu.params("mg particle transfer", &transfer),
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
            local,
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
        let top = &self.cells.levels[0];
        let (cells, b, x) = match &self.local {
            None => (top.n, &top.b, &top.x),
            Some(l) => (l.n, &l.b, &l.x),
        };
        self.restrict.run(
            gpu,
            enc,
            &[
                ("tr", &self.transfer),
                ("cell_start", c.cell_start()),
                ("row_class", c.row_class()),
                ("from_vec", v),
                ("to_vec", b),
            ],
            cells,
        );
        if let (Some(l), Some(r)) = (&self.local, a.ranks()) {
            gpu.submit(std::mem::replace(enc, gpu.encoder("mg after gather")));
            r.gather_cells(gpu, &l.b, &top.b, 1)?;
        }
        self.cells.cycle(gpu, enc, 0);
        if let (Some(l), Some(r)) = (&self.local, a.ranks()) {
            enc.copy_buffer_to_buffer(&top.x, r.cell_offset() as u64 * 4, &l.x, 0, l.n as u64 * 4);
        }
        self.prolong.run(
            gpu,
            enc,
            &[
                ("tr", &self.transfer),
                ("cell_start", c.cell_start()),
                ("row_class", c.row_class()),
                ("from_vec", x),
                ("to_vec", z),
            ],
            cells,
        );
        Ok(())
    }

    /// t -= scale A P x, x the coarse correction `coarse` just prolonged:
    /// the residual of the corrected z without an operator apply.
    fn coupled_update(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        c: &dyn CellOperator,
        couplings: &wgpu::Buffer,
    ) {
        let x = match &self.local {
            None => &self.cells.levels[0].x,
            Some(l) => &l.x,
        };
        self.coupled.run(
            gpu,
            enc,
            &[
                ("lv", &self.layout_level),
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
        let mut enc = gpu.encoder("mg setup");
        // Rows past the operator's (several ranks) stay zero.
        enc.clear_buffer(&self.az, 0, None);
        enc.clear_buffer(&self.t, 0, None);
        match self.opts.form {
            Form::Additive => a.inverse_diagonal(gpu, &mut enc, &self.dinv),
            Form::Multiplicative => {
                a.inverse_diagonal(gpu, &mut enc, &self.dinv_raw);
                enc.clear_buffer(&self.dinv, 0, None);
                self.ops.axpy(gpu, &mut enc, &self.by_omega, &self.scalars, &self.dinv_raw, &self.dinv);
            }
        }
        match (&self.local, a.ranks()) {
            (Some(l), Some(r)) => {
                c.galerkin(gpu, &mut enc, &l.stencil);
                gpu.submit(std::mem::replace(&mut enc, gpu.encoder("mg setup after gather")));
                r.gather_cells(gpu, &l.stencil, &self.cells.levels[0].stencil, self.cells.stencil_len())?;
            }
            (None, None) => c.galerkin(gpu, &mut enc, &self.cells.levels[0].stencil),
            _ => anyhow::bail!("the cell multigrid was built for another distribution of the operator's rows"),
        }
        self.cells.record_setup(gpu, &mut enc);
        if self.opts.form == Form::Multiplicative && c.has_particle_couplings() {
            let words = self.ops.n as u64 * self.cells.stencil_len() as u64;
            let out = match self.couplings.get() {
                Some(out) => out,
                None => {
                    let made = gpu.storage("mg particle couplings", words * 4)?;
                    self.couplings.get_or_init(|| made)
                }
            };
            c.particle_couplings(gpu, &mut enc, out);
        }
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
                self.coarse(gpu, enc, a, c, &self.t, z)?;
                match self.couplings.get().filter(|_| c.has_particle_couplings()) {
                    Some(couplings) => self.coupled_update(gpu, enc, c, couplings),
                    None => self.residual(gpu, enc, a, r, z)?,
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
        crate::gpu::assert_mirrors::<TransferUniform>("mg_particles.wgsl", "Transfer");
    }
}
