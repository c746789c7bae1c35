//! The cell hierarchy: level 0 is the background grid, each further level
//! halves every axis (Galerkin coarsening with piecewise-constant
//! transfers) until at most `DENSE_MAX` cells are left, which are solved
//! exactly. Level 0's stencils reach 1 cell (3^d couplings) or, after a
//! smoothed particle transfer, 3 (7^d); coarsening shrinks the reach
//! (`level_radii`). `cycle` approximates A_0^-1 b with damped Jacobi smoothing and
//! one (V) or two (W) coarse corrections per level; with equal pre- and
//! post-sweeps it is a symmetric operator, so CG may use it. On several
//! ranks the finer levels are this rank's windows of them, their halo
//! layers exchanged before each step that reads them, and the coarser ones
//! whole (`split`).
use std::ops::Range;

use anyhow::{ensure, Context as _, Result};
use bytemuck::{Pod, Zeroable};

use super::split::Split;
use super::{CellLayout, MgOptions, Spread};
use crate::gpu::{Gpu, Kernel};
use crate::linalg::Ranks;

const WG: u32 = 64;
/// Cells of the coarsest level, solved by a dense inverse.
pub const DENSE_MAX: u32 = 16;

/// Matches `Level` in `shaders/shared/stencil.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LevelUniform {
    pub dims: [i32; 4],
    pub strides: [u32; 4],
    pub origin: [i32; 4],
    pub whole: [i32; 4],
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
        Self::window(layout, 0..layout.dims[layout.slowest()], omega, scale, radius)
    }

    /// As `of`, for the window of `whole` that holds its `layers` along
    /// the slowest key axis (a rank's part of the level and its halo).
    pub fn window(whole: CellLayout, layers: Range<u32>, omega: f32, scale: f32, radius: u32) -> Self {
        let local = whole.layers(layers.clone());
        let d = whole.dim.n();
        let (mut dims, mut all) = ([1i32; 4], [1i32; 4]);
        let mut strides = [0u32; 4];
        for a in 0..d {
            dims[a] = local.dims[a] as i32;
            all[a] = whole.dims[a] as i32;
            strides[a] = whole.strides[a];
        }
        let mut origin = [0i32; 4];
        origin[whole.slowest()] = layers.start as i32;
        let n = local.cells() as u32;
        let stencil = stencil_len(whole.dim, radius);
        Self { dims, strides, origin, whole: all, n, omega, scale, stencil, radius, _pad: [0; 3] }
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

/// A level's arrays: on a split level this rank's window of it.
pub struct Level {
    pub n: u32,
    pub uniform: wgpu::Buffer,
    pub stencil: wgpu::Buffer,
    /// Right-hand side and solution of this level's V-cycle.
    pub b: wgpu::Buffer,
    pub x: wgpu::Buffer,
    /// Residual / Jacobi target.
    pub tmp: wgpu::Buffer,
    /// Stencil entries a cell.
    len: u32,
}

/// The operator's cells on this rank where level 0 is gathered whole: its
/// window of level 0, whose own layers are copied into the level before
/// the gather and the whole window back after the cycle.
struct Window {
    b: wgpu::Buffer,
    x: wgpu::Buffer,
    stencil: wgpu::Buffer,
}

pub struct Hierarchy {
    pub levels: Vec<Level>,
    /// Level 0's cells on this rank.
    top: CellLayout,
    window: Option<Window>,
    /// On several ranks: which levels are windows (`split`).
    split: Option<Split>,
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

/// What the cycle moves between ranks on the split levels.
#[derive(Clone, Copy)]
enum Words {
    One,
    Stencil,
}

impl Hierarchy {
    /// The hierarchy of the cells `base` (the whole domain's), split over
    /// the ranks as `spread` says if given.
    pub fn new(gpu: &Gpu, base: CellLayout, opts: &MgOptions, spread: Option<&Spread>) -> Result<Self> {
        let (omega, scale) = (opts.omega, opts.scale);
        let dim = base.dim;
        let layouts = level_layouts(base);
        let split = spread.map(|s| Split::new(&layouts, s.rank, s.bounds, s.gather_cells)).transpose()?;
        let top = match &split {
            Some(s) => layouts[0].layers(s.window(0)),
            None => layouts[0],
        };
        let radii = level_radii(opts.transfer.cell_radius(), layouts.len());
        let mut levels = Vec::new();
        for (l, (layout, radius)) in layouts.into_iter().zip(radii).enumerate() {
            let window = split.as_ref().filter(|s| s.is_split(l)).map(|s| s.window(l));
            let len = stencil_len(dim, radius);
            let cells = window.clone().map_or(layout, |w| layout.layers(w)).cells();
            ensure!(cells < u32::MAX as u64 / len as u64, "{cells} cells are too many for the multigrid");
            let u = match window {
                Some(w) => LevelUniform::window(layout, w, omega, scale, radius),
                None => LevelUniform::of(layout, omega, scale, radius),
            };
            let n = u.n;
            let v = |label: &str| gpu.storage(label, n as u64 * 4);
            levels.push(Level {
                n,
                uniform: gpu.params("mg level", &u),
                stencil: gpu.storage("mg stencil", n as u64 * len as u64 * 4)?,
                b: v("mg b")?,
                x: v("mg x")?,
                tmp: v("mg tmp")?,
                len,
            });
        }
        let window = match &split {
            Some(s) if s.gathered() == 0 => {
                let n = top.cells();
                let len = levels[0].len as u64;
                Some(Window {
                    b: gpu.storage("mg window b", n * 4)?,
                    x: gpu.storage("mg window x", n * 4)?,
                    stencil: gpu.storage("mg window stencil", n * len * 4)?,
                })
            }
            _ => None,
        };
        let bottom = levels.last().unwrap().n as u64;
        let k = |file: &str, entry: &str, wg: u32| Kernel::new(gpu, file, entry, dim, wg, &[]);
        Ok(Self {
            levels,
            top,
            window,
            split,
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

    pub fn top(&self) -> CellLayout {
        self.top
    }

    /// The operator's cells' right-hand side, correction and stencils on
    /// this rank (level 0's arrays, or its window of the gathered level 0).
    pub fn top_b(&self) -> &wgpu::Buffer {
        self.window.as_ref().map_or(&self.levels[0].b, |w| &w.b)
    }

    pub fn top_x(&self) -> &wgpu::Buffer {
        self.window.as_ref().map_or(&self.levels[0].x, |w| &w.x)
    }

    pub fn top_stencil(&self) -> &wgpu::Buffer {
        self.window.as_ref().map_or(&self.levels[0].stencil, |w| &w.stencil)
    }

    /// Records the correction `top_x` of the residual `top_b`, right on
    /// the operator's cells and their halo.
    pub fn solve_top(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, ranks: Option<&dyn Ranks>) -> Result<()> {
        let top = &self.levels[0];
        self.window_to_level(gpu, enc, ranks, self.top_b(), &top.b, Words::One)?;
        self.cycle(gpu, enc, ranks, 0)?;
        // The coupled residual reads the cells around a rank's own.
        self.exchange(gpu, enc, ranks, 0, &top.x)?;
        self.level_to_window(enc, &top.x, self.top_x(), 1);
        Ok(())
    }

    /// On a gathered level 0: this rank's own cells of the window array
    /// `from` into the level array `to`, then gathered. Elsewhere nothing.
    fn window_to_level(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        ranks: Option<&dyn Ranks>,
        from: &wgpu::Buffer,
        to: &wgpu::Buffer,
        words: Words,
    ) -> Result<()> {
        let (Some(s), Some(_)) = (&self.split, &self.window) else { return Ok(()) };
        let per = s.layer_cells(0) * self.words(0, words) as u64 * 4;
        let (own, window) = (s.own(0), s.window(0));
        let len = own.len() as u64 * per;
        enc.copy_buffer_to_buffer(from, (own.start - window.start) as u64 * per, to, own.start as u64 * per, len);
        self.move_cells(gpu, enc, ranks, 0, to, words, true)
    }

    /// On a gathered level 0: this rank's window of the level array `from`
    /// into the window array `to` (`words` f32 a cell). Elsewhere nothing.
    fn level_to_window(&self, enc: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer, words: u32) {
        let (Some(s), Some(_)) = (&self.split, &self.window) else { return };
        let per = s.layer_cells(0) * words as u64 * 4;
        let window = s.window(0);
        enc.copy_buffer_to_buffer(from, window.start as u64 * per, to, 0, window.len() as u64 * per);
    }

    fn words(&self, l: usize, words: Words) -> u32 {
        match words {
            Words::One => 1,
            Words::Stencil => self.levels[l].len,
        }
    }

    pub fn is_split(&self) -> bool {
        self.split.is_some()
    }

    /// Entries of a level-0 stencil.
    pub fn stencil_len(&self) -> u32 {
        self.levels[0].len
    }

    /// On a split level `l`: submits `enc`, copies the neighbours' own
    /// layers of `buf` over this rank's halo layers and leaves a fresh
    /// encoder. Elsewhere nothing.
    pub fn exchange(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        ranks: Option<&dyn Ranks>,
        l: usize,
        buf: &wgpu::Buffer,
    ) -> Result<()> {
        self.move_cells(gpu, enc, ranks, l, buf, Words::One, false)
    }

    /// `exchange` of `words` a cell, or with `gather`, on the gathered
    /// level only: every rank's own layers of `buf` onto every rank.
    #[allow(clippy::too_many_arguments)]
    fn move_cells(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        ranks: Option<&dyn Ranks>,
        l: usize,
        buf: &wgpu::Buffer,
        words: Words,
        gather: bool,
    ) -> Result<()> {
        let Some(split) = &self.split else { return Ok(()) };
        let gathering = l == split.gathered();
        if gather != gathering || !gathering && !split.is_split(l) {
            return Ok(());
        }
        let ranks = ranks.context("a cell multigrid split over the ranks was given an operator on one rank")?;
        let words = self.words(l, words);
        gpu.submit(std::mem::replace(enc, gpu.encoder("mg after exchange")));
        if gathering {
            ranks.gather_cells(gpu, buf, &split.parts(words))
        } else {
            ranks.swap_cells(gpu, buf, &split.halo(l, words))
        }
    }

    /// Records the coarse operators and the bottom inverse from the
    /// operator's cells' stencils (in `top_stencil`; on several ranks
    /// right on this rank's own cells).
    pub fn setup(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, ranks: Option<&dyn Ranks>) -> Result<()> {
        let top = &self.levels[0].stencil;
        self.window_to_level(gpu, enc, ranks, self.top_stencil(), top, Words::Stencil)?;
        self.move_cells(gpu, enc, ranks, 0, top, Words::Stencil, false)?;
        for (l, w) in self.levels.windows(2).enumerate() {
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
            for gather in [false, true] {
                self.move_cells(gpu, enc, ranks, l + 1, &w[1].stencil, Words::Stencil, gather)?;
            }
        }
        let last = self.levels.last().unwrap();
        self.factor.run_groups(
            gpu,
            enc,
            &[("lv", &last.uniform), ("stencil", &last.stencil), ("inv", &self.inverse)],
            1,
        );
        Ok(())
    }

    /// Records x_l ~= A_l^-1 b_l for level `l` (b in `levels[l].b`, result
    /// in `levels[l].x`; on a split level, right on this rank's own cells).
    pub fn cycle(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, ranks: Option<&dyn Ranks>, l: usize) -> Result<()> {
        let lv = &self.levels[l];
        if l + 1 == self.levels.len() {
            self.solve.run(gpu, enc, &[("lv", &lv.uniform), ("inv", &self.inverse), ("b", &lv.b), ("x", &lv.x)], lv.n);
            return Ok(());
        }
        enc.clear_buffer(&lv.x, 0, None);
        self.smooth(gpu, enc, ranks, l, true)?;
        let next = &self.levels[l + 1];
        // A second exact solve of the bottom would change nothing.
        let visits = if l + 2 == self.levels.len() { 1 } else { self.visits };
        for _ in 0..visits {
            self.exchange(gpu, enc, ranks, l, &lv.x)?;
            self.residual.run(
                gpu,
                enc,
                &[("lv", &lv.uniform), ("stencil", &lv.stencil), ("b", &lv.b), ("x", &lv.x), ("out", &lv.tmp)],
                lv.n,
            );
            self.exchange(gpu, enc, ranks, l, &lv.tmp)?;
            self.restrict.run(
                gpu,
                enc,
                &[("fine", &lv.uniform), ("coarse", &next.uniform), ("from_level", &lv.tmp), ("to_level", &next.b)],
                next.n,
            );
            self.move_cells(gpu, enc, ranks, l + 1, &next.b, Words::One, true)?;
            self.cycle(gpu, enc, ranks, l + 1)?;
            self.exchange(gpu, enc, ranks, l + 1, &next.x)?;
            self.prolong.run(
                gpu,
                enc,
                &[("fine", &lv.uniform), ("coarse", &next.uniform), ("from_level", &next.x), ("to_level", &lv.x)],
                lv.n,
            );
        }
        self.smooth(gpu, enc, ranks, l, false)
    }

    /// Jacobi sweeps on level `l`, the halo of x refreshed before each
    /// (but the first from a cleared x).
    fn smooth(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        ranks: Option<&dyn Ranks>,
        l: usize,
        from_zero: bool,
    ) -> Result<()> {
        let lv = &self.levels[l];
        for sweep in 0..self.sweeps {
            if sweep > 0 || !from_zero {
                self.exchange(gpu, enc, ranks, l, &lv.x)?;
            }
            self.jacobi.run(
                gpu,
                enc,
                &[("lv", &lv.uniform), ("stencil", &lv.stencil), ("b", &lv.b), ("x", &lv.x), ("out", &lv.tmp)],
                lv.n,
            );
            enc.copy_buffer_to_buffer(&lv.tmp, 0, &lv.x, 0, lv.n as u64 * 4);
        }
        Ok(())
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
