//! How neighbour loops find their candidates, and the neighbour lists of the
//! `lists` strategy. `cells` walks the cell strips around each particle (a
//! GPU's best: coalesced loads, no memory beyond the sort's). `lists` keeps,
//! per particle, the candidates of its strips within a cutoff a little past
//! the support, built once after each sort and read by every neighbour pass
//! of the step: a CPU driver, which pays per loaded candidate, then loads
//! ~0.4 of them (2D; 0.3 in 3D), and gains where a build serves enough
//! passes (`Neighbours::resolve`). Both visit the same pairs in the same
//! order (`shaders/shared/walk.wgsl`), so the results agree to the bit.
use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use anyhow::{bail, Result};
use bytemuck::{Pod, Zeroable};

use super::{CellSort, Grid};
use crate::gpu::{Gpu, Kernel};
use crate::particles::ParticleSet;
use crate::Dim;

const WG: u32 = 64;

/// A neighbour-loop strategy (`--neighbours`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Neighbours {
    /// Per kernel family and device (`resolve`).
    Auto,
    Cells,
    Lists,
}

/// The strategy `--neighbours` chose for the whole process.
static FORCED: OnceLock<Neighbours> = OnceLock::new();

impl Neighbours {
    /// Makes `chosen` answer `self` from now on (`--neighbours`).
    pub fn force(self) {
        let _ = FORCED.set(self);
    }

    /// The process's choice: `--neighbours`, else `Auto`.
    pub fn chosen() -> Self {
        FORCED.get().copied().unwrap_or(Self::Auto)
    }

    /// `Auto` made concrete for kernels that walk the same neighbourhoods
    /// `passes` times per build on `info`'s device: lists on a CPU driver
    /// where they were measured to pay (3D, or a build serving more than a
    /// 2D WCSPH step's four passes: benches/RESULTS.md), cells otherwise.
    pub fn resolve(self, info: &wgpu::AdapterInfo, dim: Dim, passes: u32) -> Self {
        match self {
            Self::Auto if info.device_type == wgpu::DeviceType::Cpu && (dim == Dim::Three || passes > 4) => Self::Lists,
            Self::Auto => Self::Cells,
            chosen => chosen,
        }
    }
}

impl fmt::Display for Neighbours {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Cells => "cells",
            Self::Lists => "lists",
        })
    }
}

impl FromStr for Neighbours {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Self::Auto),
            "cells" => Ok(Self::Cells),
            "lists" => Ok(Self::Lists),
            _ => bail!("unknown neighbour strategy `{s}`: use `auto`, `cells` or `lists`"),
        }
    }
}

/// Which candidates a plain wall particle's row holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallRows {
    /// All of them, for readers that sum wall pairs too.
    All,
    /// Fluid ones only, for readers that skip the rest (WCSPH's wall
    /// pressure): the rows of walls far from water are then empty.
    Fluid,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ListParams {
    cutoff2: f32,
    _pad: [f32; 3],
}

/// The rows that `walk.wgsl` reads: NB_STRIDE words per particle (a count,
/// then the candidates), or one unused word under `cells`; under
/// `WallRows::Fluid` also the plain fluid particles in each cell
/// (`fluid_strips.wgsl`), whichever the strategy.
pub struct NeighbourList {
    strategy: Neighbours,
    stride: u32,
    build: Option<Kernel>,
    /// Counts `cell_fluid` (one unused word under `WallRows::All`).
    fluid: Option<Kernel>,
    cell_fluid: wgpu::Buffer,
    uniform: wgpu::Buffer,
    rows: wgpu::Buffer,
}

impl NeighbourList {
    /// Lists of the candidates within `cutoff` (≥ the support) for up to
    /// `capacity` particles spaced about `dx` (`strategy` resolved: `Auto`
    /// walks the cells), wall rows as `walls` says. A row holds 1.5 times
    /// a lattice's count; a denser neighbourhood falls back to the strips.
    pub fn new(
        gpu: &Gpu,
        grid: &Grid,
        capacity: usize,
        dx: f64,
        cutoff: f64,
        strategy: Neighbours,
        walls: WallRows,
    ) -> Result<Self> {
        let dim = grid.dim;
        // Rows are built from the positions' high words: a low word adds at
        // most 2^-24 of the coordinate (< the domain's extent) per axis.
        let extent = grid.params.extent.iter().fold(0f32, |m, &e| m.max(e.abs())) as f64;
        let widened = cutoff * (1.0 + 1e-5) + 4.0 * extent * 2f64.powi(-24);
        let uniform = gpu.params("neighbour list", &ListParams { cutoff2: (widened * widened) as f32, _pad: [0.0; 3] });
        let (fluid, cell_fluid) = match walls {
            WallRows::Fluid => (
                Some(Kernel::new(gpu, "cell_fluid", "main", dim, WG, &[])?),
                gpu.storage("cell fluid", grid.n_cells as u64 * 4)?,
            ),
            WallRows::All => (None, gpu.storage("cell fluid (unused)", 4)?),
        };
        if strategy != Neighbours::Lists {
            let rows = gpu.storage("neighbour list (unused)", 4)?;
            return Ok(Self { strategy, stride: 1, build: None, fluid, cell_fluid, uniform, rows });
        }
        let q = cutoff / dx;
        let lattice = match dim {
            Dim::Two => std::f64::consts::PI * q * q,
            Dim::Three => 4.0 / 3.0 * std::f64::consts::PI * q * q * q,
        };
        let stride = ((1.5 * lattice) as u32 + 1).next_multiple_of(4);
        let bytes = capacity as u64 * stride as u64 * 4;
        let limit = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size).min(1 << 32);
        if bytes > limit {
            // The strips give the same bits: only slower on this device.
            tracing::warn!("neighbour lists of {capacity} particles need {bytes} bytes (the device binds {limit}): walking the cells");
            return Self::new(gpu, grid, capacity, dx, cutoff, Neighbours::Cells, walls);
        }
        let rows = gpu.storage("neighbour list", bytes)?;
        let fluid_rows = f64::from(u8::from(walls == WallRows::Fluid));
        let constants = [("NB_STRIDE", stride as f64), ("WALL_ROWS_FLUID", fluid_rows)];
        let build = Kernel::new(gpu, "neighbour_list", "main", dim, WG, &constants)?;
        Ok(Self { strategy, stride, build: Some(build), fluid, cell_fluid, uniform, rows })
    }

    /// The override constants of a kernel that walks with `walk.wgsl`.
    pub fn constants(&self) -> [(&'static str, f64); 2] {
        [("NB_LISTS", f64::from(u8::from(self.strategy == Neighbours::Lists))), ("NB_STRIDE", self.stride as f64)]
    }

    /// The buffer a walking kernel binds as `nb_list`.
    pub fn rows(&self) -> &wgpu::Buffer {
        &self.rows
    }

    /// Makes the per-cell fluid counts room for `grid`'s cells (a rank's
    /// slice changes as the ranks rebalance).
    pub fn fit(&mut self, gpu: &Gpu, grid: &Grid) -> Result<()> {
        let bytes = grid.n_cells as u64 * 4;
        if self.fluid.is_some() && self.cell_fluid.size() < bytes {
            self.cell_fluid = gpu.storage("cell fluid", bytes)?;
        }
        Ok(())
    }

    /// The per-cell fluid counts a kernel importing `fluid_strips.wgsl`
    /// binds as `cell_fluid`.
    pub fn cell_fluid(&self) -> &wgpu::Buffer {
        &self.cell_fluid
    }

    /// Counts the fluid in each cell and rebuilds the rows from the sorted
    /// set, as far as the strategy and `WallRows` need.
    pub fn record(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, grid: &Grid, sort: &CellSort, set: &ParticleSet) {
        let b = &set.bufs;
        if let Some(fluid) = &self.fluid {
            let cells = [
                ("grid_in", &grid.uniform),
                ("cell_start", sort.cell_start()),
                ("kind", &b.kind),
                ("cell_fluid", &self.cell_fluid),
            ];
            fluid.run(gpu, enc, &cells, grid.n_cells);
        }
        let Some(build) = &self.build else { return };
        build.run(
            gpu,
            enc,
            &[
                ("grid_in", &grid.uniform),
                ("count_in", &set.count),
                ("prm_in", &self.uniform),
                ("cell_start", sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("kind", &b.kind),
                ("nb_list", &self.rows),
                ("cell_fluid", &self.cell_fluid),
            ],
            set.n,
        );
    }
}
