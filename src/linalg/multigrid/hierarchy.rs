//! The cell hierarchy: level 0 is the background grid, each further level
//! halves every axis (Galerkin coarsening with piecewise-constant
//! transfers) until at most `DENSE_MAX` cells are left, which are solved
//! exactly. Level 0's stencils reach 1 cell (3^d couplings) or, after a
//! smoothed particle transfer, 3 (7^d); coarsening shrinks the reach
//! (`level_radii`). `cycle` approximates A_0^-1 b with damped Jacobi smoothing and
//! one (V) or two (W) coarse corrections per level; with equal pre- and
//! post-sweeps it is a symmetric operator, so CG may use it.
use anyhow::{ensure, Result};
use bytemuck::{Pod, Zeroable};

use super::{CellLayout, MgOptions};
use crate::gpu::{Gpu, Kernel};

const WG: u32 = 64;
/// Cells of the coarsest level, solved by a dense inverse.
pub const DENSE_MAX: u32 = 16;

/// Matches `Level` in `shaders/shared/stencil.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LevelUniform {
    pub dims: [i32; 4],
    pub strides: [u32; 4],
    pub n: u32,
    pub omega: f32,
    pub scale: f32,
    pub stencil: u32,
    pub radius: u32,
    pub _pad: [u32; 3],
}

impl LevelUniform {
    /// The uniform of a level on `layout` whose stencils reach `radius`
    /// cells along every axis.
    pub fn of(layout: CellLayout, omega: f32, scale: f32, radius: u32) -> Self {
        let d = layout.dim.n();
        let mut dims = [1i32; 4];
        let mut strides = [0u32; 4];
        for a in 0..d {
            dims[a] = layout.dims[a] as i32;
            strides[a] = layout.strides[a];
        }
        let n = layout.cells() as u32;
        Self { dims, strides, n, omega, scale, stencil: stencil_len(layout.dim, radius), radius, _pad: [0; 3] }
    }
}

/// Entries of a stencil of `radius` cells: (2 radius + 1)^d.
pub fn stencil_len(dim: crate::Dim, radius: u32) -> u32 {
    (2 * radius + 1).pow(dim.n() as u32)
}

/// The stencil radius of every level, finest first: `first` on level 0,
/// then what piecewise-constant coarsening makes of it (offsets within r
/// fine cells land within ceil(r / 2) coarse ones), never below 1.
pub fn level_radii(first: u32, levels: usize) -> Vec<u32> {
    std::iter::successors(Some(first), |&r| Some(r.div_ceil(2).max(1))).take(levels).collect()
}

/// The layouts of every level, finest first (host side, shared with the twins).
pub fn level_layouts(base: CellLayout) -> Vec<CellLayout> {
    let d = base.dim.n();
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| base.strides[b].cmp(&base.strides[a]));
    let mut levels = vec![base];
    while levels.last().unwrap().cells() > DENSE_MAX as u64 {
        let prev = *levels.last().unwrap();
        let mut next = prev;
        for a in 0..d {
            next.dims[a] = prev.dims[a].div_ceil(2);
        }
        let mut s = 1;
        for &a in order.iter().rev() {
            next.strides[a] = s;
            s *= next.dims[a];
        }
        levels.push(next);
    }
    levels
}

pub struct Level {
    pub n: u32,
    pub uniform: wgpu::Buffer,
    pub stencil: wgpu::Buffer,
    /// Right-hand side and solution of this level's V-cycle.
    pub b: wgpu::Buffer,
    pub x: wgpu::Buffer,
    /// Residual / Jacobi target.
    pub tmp: wgpu::Buffer,
}

pub struct Hierarchy {
    pub levels: Vec<Level>,
    stencil_len: u32,
    sweeps: u32,
    visits: u32,
    jacobi: Kernel,
    residual: Kernel,
    coarsen: Kernel,
    restrict: Kernel,
    prolong: Kernel,
    factor: Kernel,
    solve: Kernel,
    inverse: wgpu::Buffer,
}

impl Hierarchy {
    pub fn new(gpu: &Gpu, base: CellLayout, opts: &MgOptions) -> Result<Self> {
        let (omega, scale) = (opts.omega, opts.scale);
        let dim = base.dim;
        let layouts = level_layouts(base);
        let radii = level_radii(opts.transfer.cell_radius(), layouts.len());
        let mut levels = Vec::new();
        for (l, radius) in layouts.into_iter().zip(radii) {
            let cells = l.cells();
            let len = stencil_len(dim, radius) as u64;
            ensure!(cells < u32::MAX as u64 / len, "{cells} cells are too many for the multigrid");
            let n = cells as u32;
            let u = LevelUniform::of(l, omega, scale, radius);
            let v = |label: &str| gpu.storage(label, n as u64 * 4);
            levels.push(Level {
                n,
                uniform: gpu.params("mg level", &u),
                stencil: gpu.storage("mg stencil", n as u64 * len * 4)?,
                b: v("mg b")?,
                x: v("mg x")?,
                tmp: v("mg tmp")?,
            });
        }
        let stencil_len = stencil_len(dim, opts.transfer.cell_radius());
        let bottom = levels.last().unwrap().n as u64;
        let k = |file: &str, entry: &str, wg: u32| Kernel::new(gpu, file, entry, dim, wg, &[]);
        Ok(Self {
            levels,
            stencil_len,
            sweeps: opts.sweeps,
            visits: opts.cycle.visits(),
            jacobi: k("mg_smooth", "jacobi", WG)?,
            residual: k("mg_smooth", "residual", WG)?,
            coarsen: k("mg_coarsen", "main", WG)?,
            restrict: k("mg_transfer", "restrict_sum", WG)?,
            prolong: k("mg_transfer", "prolong", WG)?,
            factor: k("mg_dense_factor", "main", 1)?,
            solve: k("mg_dense_solve", "main", WG)?,
            inverse: gpu.storage("mg dense inverse", bottom * bottom * 4)?,
        })
    }

    /// Entries of a level-0 stencil.
    pub fn stencil_len(&self) -> u32 {
        self.stencil_len
    }

    /// Records the coarse operators and the bottom inverse from level 0's
    /// stencils (already written).
    pub fn record_setup(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder) {
        for w in self.levels.windows(2) {
            self.coarsen.run(
                gpu,
                enc,
                &[
                    ("fine", &w[0].uniform),
                    ("coarse", &w[1].uniform),
                    ("fine_stencil", &w[0].stencil),
                    ("coarse_stencil", &w[1].stencil),
                ],
                w[1].n,
            );
        }
        let last = self.levels.last().unwrap();
        self.factor.run_groups(
            gpu,
            enc,
            &[("lv", &last.uniform), ("stencil", &last.stencil), ("inv", &self.inverse)],
            1,
        );
    }

    /// Records x_l ~= A_l^-1 b_l for level `l` (b in `levels[l].b`, result
    /// in `levels[l].x`).
    pub fn cycle(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, l: usize) {
        let lv = &self.levels[l];
        if l + 1 == self.levels.len() {
            self.solve.run(gpu, enc, &[("lv", &lv.uniform), ("inv", &self.inverse), ("b", &lv.b), ("x", &lv.x)], lv.n);
            return;
        }
        enc.clear_buffer(&lv.x, 0, None);
        self.smooth(gpu, enc, lv);
        let next = &self.levels[l + 1];
        // A second exact solve of the bottom would change nothing.
        let visits = if l + 2 == self.levels.len() { 1 } else { self.visits };
        for _ in 0..visits {
            self.residual.run(
                gpu,
                enc,
                &[("lv", &lv.uniform), ("stencil", &lv.stencil), ("b", &lv.b), ("x", &lv.x), ("out", &lv.tmp)],
                lv.n,
            );
            self.restrict.run(
                gpu,
                enc,
                &[("fine", &lv.uniform), ("coarse", &next.uniform), ("from_level", &lv.tmp), ("to_level", &next.b)],
                next.n,
            );
            self.cycle(gpu, enc, l + 1);
            self.prolong.run(
                gpu,
                enc,
                &[("fine", &lv.uniform), ("coarse", &next.uniform), ("from_level", &next.x), ("to_level", &lv.x)],
                lv.n,
            );
        }
        self.smooth(gpu, enc, lv);
    }

    fn smooth(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, lv: &Level) {
        for _ in 0..self.sweeps {
            self.jacobi.run(
                gpu,
                enc,
                &[("lv", &lv.uniform), ("stencil", &lv.stencil), ("b", &lv.b), ("x", &lv.x), ("out", &lv.tmp)],
                lv.n,
            );
            enc.copy_buffer_to_buffer(&lv.tmp, 0, &lv.x, 0, lv.n as u64 * 4);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<LevelUniform>("shared/stencil.wgsl", "Level");
    }
}
