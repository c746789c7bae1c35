//! The pressure Poisson equation of projection ISPH on the GPU: its
//! assembly at the predicted positions (row classes, right-hand side,
//! diagonal) and the matrix-free operator the Krylov solvers apply, with its
//! Galerkin product on the background cells for the cell multigrid.
use anyhow::Result;

use crate::gpu::{Gpu, Kernel};
use crate::linalg::{CellLayout, CellOperator, Operator};
use crate::sph::SphState;

const WG: u32 = 64;

/// The PPE kernels and the per-row arrays of the current system.
pub struct Ppe {
    surface: Kernel,
    rhs_kernel: Kernel,
    /// The corrected Laplacian's coefficients (when the case asks for it).
    corrected: Option<Kernel>,
    apply: Kernel,
    galerkin: Kernel,
    pub row_class: wgpu::Buffer,
    pub rhs: wgpu::Buffer,
    pub inv_diag: wgpu::Buffer,
    /// Diagonal coupling of surface-band rows to the vacuum.
    pub vacuum: wgpu::Buffer,
    /// Per row a_i and its flag (`LS_STRIDE` words, see shared/isph.wgsl);
    /// one unused word for the Shao-Lo Laplacian.
    pub ls: wgpu::Buffer,
}

/// Words per row of `Ppe::ls`.
pub const LS_STRIDE: u64 = 10;

impl Ppe {
    pub fn new(gpu: &Gpu, state: &SphState, corrected: bool) -> Result<Self> {
        let dim = state.set.dim;
        let n = state.set.n as u64;
        let k = |file: &str| Kernel::new(gpu, file, "main", dim, WG, &[]);
        Ok(Self {
            surface: k("ppe_surface")?,
            rhs_kernel: k("ppe_rhs")?,
            corrected: if corrected { Some(k("ppe_corrected")?) } else { None },
            apply: k("ppe_apply")?,
            galerkin: k("ppe_galerkin")?,
            row_class: gpu.storage("ppe row class", n * 4)?,
            rhs: gpu.storage("ppe rhs", n * 4)?,
            inv_diag: gpu.storage("ppe inverse diagonal", n * 4)?,
            vacuum: gpu.storage("ppe vacuum coupling", n * 4)?,
            ls: gpu.storage("ppe corrected Laplacian", if corrected { n * LS_STRIDE * 4 } else { 4 })?,
        })
    }

    /// Records the system at the current (predicted, sorted) positions and
    /// velocities v*: densities, row classes, right-hand side, diagonal.
    pub fn assemble(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, params: &wgpu::Buffer) {
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        let cs = state.sort.cell_start();
        self.surface.run(
            gpu,
            enc,
            &[&g.uniform, &s.count, params, cs, &b.pos_hi, &b.pos_lo, &b.mass, &b.kind, &b.density, &self.row_class],
            s.n,
        );
        self.rhs_kernel.run(
            gpu,
            enc,
            &[
                &g.uniform,
                &s.count,
                params,
                cs,
                &b.pos_hi,
                &b.pos_lo,
                &b.vel,
                &b.density,
                &b.mass,
                &b.kind,
                &self.row_class,
                &self.rhs,
                &self.inv_diag,
                &self.vacuum,
            ],
            s.n,
        );
        if let Some(k) = &self.corrected {
            k.run(
                gpu,
                enc,
                &[
                    &g.uniform,
                    &s.count,
                    params,
                    cs,
                    &b.pos_hi,
                    &b.pos_lo,
                    &b.mass,
                    &b.density,
                    &self.row_class,
                    &self.ls,
                    &self.inv_diag,
                    &self.vacuum,
                ],
                s.n,
            );
        }
    }

    /// The operator of the assembled system.
    pub fn operator<'a>(&'a self, state: &'a SphState, params: &'a wgpu::Buffer) -> PpeOperator<'a> {
        PpeOperator { ppe: self, state, params }
    }
}

/// K = -grad^2 of the assembled system, bound to the state's current bank.
pub struct PpeOperator<'a> {
    ppe: &'a Ppe,
    state: &'a SphState,
    params: &'a wgpu::Buffer,
}

impl Operator for PpeOperator<'_> {
    fn rows(&self) -> u32 {
        self.state.set.n
    }

    fn apply(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) {
        let s = &self.state.set;
        let b = &s.bufs;
        let g = &self.state.grid;
        self.ppe.apply.run(
            gpu,
            enc,
            &[
                &g.uniform,
                &s.count,
                self.params,
                self.state.sort.cell_start(),
                &b.pos_hi,
                &b.pos_lo,
                &b.mass,
                &self.ppe.row_class,
                x,
                &self.ppe.vacuum,
                &self.ppe.ls,
                y,
            ],
            s.n,
        );
    }

    fn inverse_diagonal(&self, _gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(&self.ppe.inv_diag, 0, out, 0, self.state.set.n as u64 * 4);
    }

    fn cells(&self) -> Option<&dyn CellOperator> {
        Some(self)
    }
}

impl CellOperator for PpeOperator<'_> {
    fn layout(&self) -> CellLayout {
        cell_layout(self.state)
    }

    fn cell_start(&self) -> &wgpu::Buffer {
        self.state.sort.cell_start()
    }

    fn row_class(&self) -> &wgpu::Buffer {
        &self.ppe.row_class
    }

    fn galerkin(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        let b = &self.state.set.bufs;
        let g = &self.state.grid;
        self.ppe.galerkin.run(
            gpu,
            enc,
            &[
                &g.uniform,
                self.params,
                self.state.sort.cell_start(),
                &b.pos_hi,
                &b.pos_lo,
                &b.mass,
                &self.ppe.row_class,
                &self.ppe.vacuum,
                out,
            ],
            g.n_cells,
        );
    }
}

/// The background grid as the multigrid sees it.
pub fn cell_layout(state: &SphState) -> CellLayout {
    let g = &state.grid;
    let mut strides = [0u32; 3];
    strides.copy_from_slice(&g.params.strides[..3]);
    CellLayout { dim: g.dim, dims: g.dims, strides }
}
