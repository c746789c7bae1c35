//! Background cells: the uniform grid whose edge is the kernel support, its
//! key layout, and the GPU sort that bins particles into it every step. The
//! same cells are the multigrid's finest coarse level and the unit of the
//! domain decomposition.
mod neighbour_list;
mod scan;
mod sort;

use anyhow::{bail, ensure, Result};
use bytemuck::{Pod, Zeroable};

pub use neighbour_list::{NeighbourList, Neighbours, WallRows};
pub use scan::Scan;
pub use sort::CellSort;

use crate::gpu::Gpu;
use crate::Dim;

/// Matches `Grid` in `shaders/shared/cells.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GridUniform {
    pub dims: [i32; 4],
    pub strides: [u32; 4],
    pub extent: [f32; 4],
    pub n_cells: u32,
    pub fast_axis: u32,
    pub n_strips: u32,
    pub inv_edge: f32,
    pub strips: [[i32; 4]; 9],
    /// The global cell of local cell 0 (a rank's slice of the grid).
    pub offset: [i32; 4],
}

/// The geometry of the background cells (host side) and its uniform.
pub struct Grid {
    pub dim: Dim,
    /// Absolute position of the grid's lower corner; particle positions are
    /// stored relative to it.
    pub origin: [f64; 3],
    pub edge: f64,
    pub dims: [u32; 3],
    pub n_cells: u32,
    /// Axes from slowest to fastest in the key: the first is the longest
    /// (the decomposition axis), the last has stride 1.
    pub axis_order: Vec<usize>,
    /// The global layers covered along the slowest axis (all on one rank).
    pub layers: std::ops::Range<u32>,
    pub params: GridUniform,
    pub uniform: wgpu::Buffer,
}

impl Grid {
    /// Cells of edge `edge` covering the box `lo`..`hi`.
    pub fn new(gpu: &Gpu, dim: Dim, lo: [f64; 3], hi: [f64; 3], edge: f64) -> Result<Self> {
        Self::slice(gpu, dim, lo, hi, edge, None)
    }

    /// As `new`, or only the cell layers `layers` (global indices along the
    /// slowest key axis of the whole grid) when given: a rank's slice.
    pub fn slice(
        gpu: &Gpu,
        dim: Dim,
        lo: [f64; 3],
        hi: [f64; 3],
        edge: f64,
        layers: Option<std::ops::Range<u32>>,
    ) -> Result<Self> {
        let (layout, params) = Self::layout_slice(dim, lo, hi, edge, layers)?;
        let uniform = gpu.params("grid", &params);
        Ok(Self {
            dim,
            origin: lo,
            edge,
            dims: layout.dims,
            n_cells: layout.n_cells,
            axis_order: layout.axis_order,
            layers: layout.layers,
            params,
            uniform,
        })
    }

    /// The key layout without a device (shared by `new` and the CPU twins).
    pub fn layout(dim: Dim, lo: [f64; 3], hi: [f64; 3], edge: f64) -> Result<(Layout, GridUniform)> {
        Self::layout_slice(dim, lo, hi, edge, None)
    }

    /// The layout of the layers `layers` of the grid over `lo`..`hi`; the
    /// axis order is the whole grid's, so every slice keys cells alike.
    pub fn layout_slice(
        dim: Dim,
        lo: [f64; 3],
        hi: [f64; 3],
        edge: f64,
        layers: Option<std::ops::Range<u32>>,
    ) -> Result<(Layout, GridUniform)> {
        ensure!(edge.is_finite() && edge > 0.0, "cell edge must be positive, got {edge}");
        let d = dim.n();
        let mut dims = [1u32; 3];
        for a in 0..d {
            let len = hi[a] - lo[a];
            ensure!(len.is_finite() && len > 0.0, "domain axis {a} has non-positive length {len}");
            let n = (len / edge).ceil().max(1.0);
            ensure!(n < (i32::MAX / 2) as f64, "domain axis {a}: {n} cells of edge {edge} m is too many");
            dims[a] = n as u32;
        }
        // Slowest axis: the longest (ties to the lower index); fastest: the last of the rest.
        let mut axis_order: Vec<usize> = (0..d).collect();
        axis_order.sort_by(|&a, &b| dims[b].cmp(&dims[a]).then(a.cmp(&b)));
        let slow = axis_order[0];
        let mut rest: Vec<usize> = (0..d).filter(|&a| a != slow).collect();
        rest.sort();
        axis_order = std::iter::once(slow).chain(rest).collect();
        let layers = layers.unwrap_or(0..dims[slow]);
        ensure!(
            layers.start < layers.end && layers.end <= dims[slow],
            "cell layers {layers:?} are not a slice of the grid's {} layers",
            dims[slow]
        );
        let mut offset = [0i32; 4];
        offset[slow] = layers.start as i32;
        dims[slow] = layers.end - layers.start;
        let total: u64 = dims[..d].iter().map(|&n| n as u64).product();
        // Keys are u32; n_cells and n_cells + 1 are the out and discard buckets.
        if total > (u32::MAX - 3) as u64 {
            bail!(
                "the background grid would have {total} cells (edge {edge} m), more than 32-bit cell \
                 keys allow: use a larger dx or a smaller domain, or split it over more ranks"
            );
        }
        let fast = *axis_order.last().unwrap();
        let mut strides = [0u32; 4];
        let mut s = 1u32;
        for &a in axis_order.iter().rev() {
            strides[a] = s;
            s = s.saturating_mul(dims[a]);
        }
        // Strip offsets: every combination of -1, 0, 1 on the non-fast axes.
        let others: Vec<usize> = (0..d).filter(|&a| a != fast).collect();
        let n_strips = 3u32.pow(others.len() as u32);
        let mut strips = [[0i32; 4]; 9];
        for (k, strip) in strips.iter_mut().enumerate().take(n_strips as usize) {
            let mut rem = k as i32;
            for &a in &others {
                strip[a] = rem % 3 - 1;
                rem /= 3;
            }
        }
        let mut dims4 = [1i32; 4];
        let mut extent = [0f32; 4];
        for a in 0..d {
            dims4[a] = dims[a] as i32;
            extent[a] = (hi[a] - lo[a]) as f32;
        }
        let uniform = GridUniform {
            dims: dims4,
            strides,
            extent,
            n_cells: total as u32,
            fast_axis: fast as u32,
            n_strips,
            inv_edge: (1.0 / edge) as f32,
            strips,
            offset,
        };
        Ok((Layout { dims, n_cells: total as u32, axis_order, layers }, uniform))
    }

    pub fn cell_start_len(&self) -> usize {
        self.n_cells as usize + 3
    }

    /// Cells in one layer along the slowest axis (the key stride of a layer).
    pub fn layer_cells(&self) -> u32 {
        self.n_cells / self.dims[self.axis_order[0]]
    }
}

/// Host-side result of `Grid::layout`.
pub struct Layout {
    /// Cells per axis of this grid (of the slice, along the slowest axis).
    pub dims: [u32; 3],
    pub n_cells: u32,
    pub axis_order: Vec<usize>,
    /// The global layers this grid covers along the slowest axis.
    pub layers: std::ops::Range<u32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<GridUniform>("shared/cells.wgsl", "Grid");
    }

    #[test]
    fn slowest_axis_is_the_longest() {
        let (l, u) = Grid::layout(Dim::Three, [0.0; 3], [1.0, 4.0, 2.0], 0.5).unwrap();
        assert_eq!(l.dims, [2, 8, 4]);
        assert_eq!(l.axis_order, vec![1, 0, 2]);
        assert_eq!(u.strides[2], 1);
        assert_eq!(u.strides[0], 4);
        assert_eq!(u.strides[1], 8);
        assert_eq!(u.n_strips, 9);
        assert_eq!(l.n_cells, 64);
    }

    #[test]
    fn too_many_cells_is_refused_with_the_fix() {
        let err = Grid::layout(Dim::Three, [0.0; 3], [10_000.0, 10_000.0, 100.0], 0.01).err().unwrap();
        let msg = err.to_string();
        assert!(msg.contains("32-bit cell keys") && msg.contains("larger dx"), "{msg}");
    }
}
