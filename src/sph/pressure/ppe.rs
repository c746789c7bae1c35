//! The pressure Poisson equation of projection ISPH on the GPU: its
//! assembly at the predicted positions (row classes, right-hand side,
//! diagonal) and the matrix-free operator the Krylov solvers apply, with its
//! Galerkin product on the background cells for the cell multigrid.
use anyhow::Result;

use super::host;

use crate::gpu::{Gpu, Kernel};
use crate::grid::{NeighbourList, WallRows};
use crate::linalg::{CellLayout, CellOperator, Operator, Ranks, SmoothedInputs};
use crate::ranks::halo::SliceRanks;
use crate::sph::SphState;

const WG: u32 = 64;

/// The PPE kernels and the per-row arrays of the current system.
pub struct Ppe {
    /// The candidates of the operator's rows within the support (every
    /// coupling past it is zero), built with the system.
    neighbours: NeighbourList,
    surface: Kernel,
    rhs_kernel: Kernel,
    /// The corrected Laplacian's coefficients (when the case asks for it).
    corrected: Option<Kernel>,
    apply: Kernel,
    galerkin: Kernel,
    couplings: Kernel,
    smoothed: Kernel,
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
    /// The system's arrays for particles spaced about `dx`.
    pub fn new(gpu: &Gpu, state: &SphState, corrected: bool, dx: f64) -> Result<Self> {
        let dim = state.set.dim;
        let n = state.set.capacity as u64;
        let support = state.grid.edge;
        // One pass per operator apply: tens a solve.
        let strategy = state.neighbours.resolve(&gpu.info, dim, u32::MAX);
        let neighbours = NeighbourList::new(gpu, &state.grid, n as usize, dx, support, strategy, WallRows::All)?;
        let walking = neighbours.constants();
        let k = |file: &str| Kernel::new(gpu, file, "main", dim, WG, &[]);
        Ok(Self {
            surface: k("ppe_surface")?,
            rhs_kernel: k("ppe_rhs")?,
            corrected: if corrected { Some(k("ppe_corrected")?) } else { None },
            apply: Kernel::new(gpu, "ppe_apply", "main", dim, WG, &walking)?,
            neighbours,
            galerkin: k("ppe_galerkin")?,
            couplings: k("ppe_couplings")?,
            smoothed: k("ppe_smoothed")?,
            row_class: gpu.storage("ppe row class", n * 4)?,
            rhs: gpu.storage("ppe rhs", n * 4)?,
            inv_diag: gpu.storage("ppe inverse diagonal", n * 4)?,
            vacuum: gpu.storage("ppe vacuum coupling", n * 4)?,
            ls: gpu.storage("ppe corrected Laplacian", if corrected { n * LS_STRIDE * 4 } else { 4 })?,
        })
    }

    /// The rows' neighbour lists (for the kernels of a system built on this one).
    pub fn neighbours(&self) -> &NeighbourList {
        &self.neighbours
    }

    /// Records the system at the current (predicted, sorted) positions and
    /// velocities v*: densities, row classes, right-hand side, diagonal.
    /// On several ranks the owners' densities and row classes are copied over
    /// the halo before the right-hand side reads them, and the arrays past
    /// the particle count are cleared (the solvers' dot products see zeros).
    pub fn assemble(
        &self,
        gpu: &Gpu,
        enc: wgpu::CommandEncoder,
        state: &SphState,
        params: &wgpu::Buffer,
    ) -> Result<wgpu::CommandEncoder> {
        let mut enc = enc;
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        let cs = state.sort.cell_start();
        self.neighbours.record(gpu, &mut enc, g, &state.sort, s);
        if state.halo.is_some() {
            enc.clear_buffer(&self.rhs, 0, None);
            enc.clear_buffer(&self.inv_diag, 0, None);
        }
        self.surface.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", params),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("density", &b.density),
                ("row_class", &self.row_class),
            ],
            s.n,
        );
        let mut enc = state.sync_arrays(gpu, enc, &[(&b.density, 1), (&self.row_class, 1)])?;
        self.rhs_kernel.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", params),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("density", &b.density),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("row_class", &self.row_class),
                ("rhs", &self.rhs),
                ("inv_diag", &self.inv_diag),
                ("vacuum", &self.vacuum),
            ],
            s.n,
        );
        if let Some(k) = &self.corrected {
            k.run(
                gpu,
                &mut enc,
                &[
                    ("grid_in", &g.uniform),
                    ("count_in", &s.count),
                    ("prm_in", params),
                    ("cell_start", cs),
                    ("pos_hi", &b.pos_hi),
                    ("pos_lo", &b.pos_lo),
                    ("mass", &b.mass),
                    ("density", &b.density),
                    ("row_class", &self.row_class),
                    ("ls", &self.ls),
                    ("inv_diag", &self.inv_diag),
                    ("vacuum", &self.vacuum),
                ],
                s.n,
            );
        }
        Ok(enc)
    }

    /// A system with neither a free-surface (vacuum) coupling nor a spray
    /// row fixes the pressure only up to a constant: refused at the first
    /// step, with the fix.
    pub fn check_free_surface(&self, gpu: &Gpu, state: &SphState) -> Result<()> {
        let n = state.set.n as usize;
        let class: Vec<u32> = gpu.read(&self.row_class, n)?;
        let vacuum: Vec<f32> = gpu.read(&self.vacuum, n)?;
        let diag: Vec<f32> = gpu.read(&self.inv_diag, n)?;
        // Vacuum couplings of a full support are rounding noise.
        let own = |i: &usize| state.set.is_owned(*i as u32);
        let here = (0..n).filter(own).any(|i| class[i] == host::ROW_SURFACE || vacuum[i] * diag[i] > 1e-3);
        let anchored = state.comm().all_max(here as u8 as f64) > 0.0;
        anyhow::ensure!(
            anchored,
            "the pressure equation has no free surface (no fluid particle next to empty space), so the \
             pressure is undetermined: leave room above the fluid, or open the tank (`open_top = true`)"
        );
        Ok(())
    }

    /// The operator of the assembled system.
    pub fn operator<'a>(&'a self, state: &'a SphState<'a>, params: &'a wgpu::Buffer) -> PpeOperator<'a> {
        let ranks = state.halo.as_ref().map(|halo| SliceRanks { halo, words: 1 });
        PpeOperator { ppe: self, state, params, ranks }
    }
}

/// K = -grad^2 of the assembled system, bound to the state's current bank
/// (on several ranks, this rank's rows, halo rows zero).
pub struct PpeOperator<'a> {
    ppe: &'a Ppe,
    state: &'a SphState<'a>,
    params: &'a wgpu::Buffer,
    ranks: Option<SliceRanks<'a>>,
}

impl Operator for PpeOperator<'_> {
    fn rows(&self) -> u32 {
        self.state.set.n
    }

    fn apply(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) -> Result<()> {
        let s = &self.state.set;
        let b = &s.bufs;
        let g = &self.state.grid;
        self.ppe.apply.run(
            gpu,
            enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", self.params),
                ("cell_start", self.state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("row_class", &self.ppe.row_class),
                ("x", x),
                ("vacuum", &self.ppe.vacuum),
                ("ls", &self.ppe.ls),
                ("y", y),
                ("nb_list", self.ppe.neighbours.rows()),
            ],
            s.n,
        );
        Ok(())
    }

    fn inverse_diagonal(&self, _gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(&self.ppe.inv_diag, 0, out, 0, self.state.set.n as u64 * 4);
    }

    fn cells(&self) -> Option<&dyn CellOperator> {
        Some(self)
    }

    fn ranks(&self) -> Option<&dyn Ranks> {
        self.ranks.as_ref().map(|r| r as &dyn Ranks)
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
                ("grid_in", &g.uniform),
                ("prm_in", self.params),
                ("cell_start", self.state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("row_class", &self.ppe.row_class),
                ("vacuum", &self.ppe.vacuum),
                ("stencils", out),
            ],
            g.n_cells,
        );
    }

    fn has_particle_couplings(&self) -> bool {
        true
    }

    /// The Shao-Lo Laplacian's only (`ppe_smoothed` builds on its K_ij).
    fn has_smoothed_couplings(&self) -> bool {
        self.ppe.corrected.is_none()
    }

    fn particle_couplings(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        let s = &self.state.set;
        let b = &s.bufs;
        let g = &self.state.grid;
        self.ppe.couplings.run(
            gpu,
            enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", self.params),
                ("cell_start", self.state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("row_class", &self.ppe.row_class),
                ("vacuum", &self.ppe.vacuum),
                ("ls", &self.ppe.ls),
                ("couplings", out),
            ],
            s.n,
        );
    }

    fn smoothed_couplings(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, bufs: SmoothedInputs) {
        let s = &self.state.set;
        let b = &s.bufs;
        let g = &self.state.grid;
        self.ppe.smoothed.run(
            gpu,
            enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", self.params),
                ("lv", bufs.smoothing),
                ("cell_start", self.state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("row_class", &self.ppe.row_class),
                ("couplings", bufs.couplings),
                ("inv_diag", bufs.inv_diag),
                ("rows", bufs.out),
            ],
            s.n,
        );
    }
}

/// The background grid as the multigrid sees it (a rank's slice of it).
pub fn cell_layout(state: &SphState) -> CellLayout {
    let g = &state.grid;
    let mut strides = [0u32; 3];
    strides.copy_from_slice(&g.params.strides[..3]);
    CellLayout { dim: g.dim, dims: g.dims, strides }
}

/// The whole domain's background grid, on several ranks.
pub fn whole_layout(state: &SphState) -> Result<Option<CellLayout>> {
    let Some(h) = &state.halo else {
        return Ok(None);
    };
    let d = h.domain();
    let (layout, u) = crate::grid::Grid::layout(d.dim, d.lo, d.hi, d.edge)?;
    let mut strides = [0u32; 3];
    strides.copy_from_slice(&u.strides[..3]);
    Ok(Some(CellLayout { dim: d.dim, dims: layout.dims, strides }))
}
