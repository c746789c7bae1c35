//! The stable counting sort of particles into background cells, every step
//! on the GPU: keys and histogram, scan, scatter of ids, rank by id within
//! each cell, reorder of every particle array. Within a cell the order is by
//! particle id, so the result depends only on the particles, never on the
//! order of atomics or of the input.
use anyhow::Result;

use super::{Grid, Scan};
use crate::gpu::{Gpu, Kernel, Staging};
use crate::particles::ParticleSet;
use crate::Dim;

const WG: u32 = 64;

/// The particle arrays in `ParticleBuffers::fields` order, as `reorder.wgsl`
/// names them (the sorted copies add `_out`).
const FIELD_NAMES: [&str; 8] = ["pos_hi", "pos_lo", "vel", "density", "pressure", "mass", "kind", "id"];

pub struct CellSort {
    keys_kernel: Kernel,
    scatter: Kernel,
    rank: Kernel,
    reorder: Kernel,
    scan: Scan,
    keys: wgpu::Buffer,
    slots: wgpu::Buffer,
    cell_ids: wgpu::Buffer,
    perm: wgpu::Buffer,
    /// Start of every cell in the sorted arrays: length n_cells + 3, entry
    /// n_cells is the out-of-domain bucket, n_cells + 1 the discarded halo
    /// copies (several ranks) and the last entry is n.
    cell_start: wgpu::Buffer,
    n_cells: u32,
}

impl CellSort {
    pub fn new(gpu: &Gpu, dim: Dim, grid: &Grid, n: u32) -> Result<Self> {
        let n64 = n as u64;
        let buckets = grid.cell_start_len();
        Ok(Self {
            keys_kernel: Kernel::new(gpu, "cell_keys", "main", dim, WG, &[])?,
            scatter: Kernel::new(gpu, "cell_scatter", "main", dim, WG, &[])?,
            rank: Kernel::new(gpu, "cell_rank", "main", dim, WG, &[])?,
            reorder: Kernel::new(gpu, "reorder", "main", dim, WG, &[])?,
            scan: Scan::new(gpu, buckets as u32)?,
            keys: gpu.storage("cell keys", n64 * 4)?,
            slots: gpu.storage("cell slots", n64 * 4)?,
            cell_ids: gpu.storage("cell ids", n64 * 4)?,
            perm: gpu.storage("sort permutation", n64 * 4)?,
            cell_start: gpu.storage("cell start", buckets as u64 * 4)?,
            n_cells: grid.n_cells,
        })
    }

    pub fn cell_start(&self) -> &wgpu::Buffer {
        &self.cell_start
    }

    /// Records the sort of `set` into `grid`'s cells and swaps its banks.
    pub fn record(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, grid: &Grid, set: &mut ParticleSet) {
        self.record_marked(gpu, encoder, grid, set, &mut |_, _| {});
    }

    /// As `record`, calling `mark` after each stage (for the profiler).
    pub fn record_marked(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        grid: &Grid,
        set: &mut ParticleSet,
        mark: &mut dyn FnMut(&mut wgpu::CommandEncoder, &'static str),
    ) {
        let n = set.n;
        encoder.clear_buffer(&self.cell_start, 0, None);
        {
            let b = &set.bufs;
            self.keys_kernel.run(
                gpu,
                encoder,
                &[
                    ("grid_in", &grid.uniform),
                    ("count_in", &set.count),
                    ("pos_hi", &b.pos_hi),
                    ("pos_lo", &b.pos_lo),
                    ("kind", &b.kind),
                    ("keys", &self.keys),
                    ("slots", &self.slots),
                    ("counts", &self.cell_start),
                ],
                n,
            );
        }
        mark(encoder, "keys");
        self.scan.record(gpu, encoder, &self.cell_start);
        mark(encoder, "scan");
        let b = &set.bufs;
        self.scatter.run(
            gpu,
            encoder,
            &[
                ("count_in", &set.count),
                ("keys", &self.keys),
                ("slots", &self.slots),
                ("cell_start", &self.cell_start),
                ("id", &b.id),
                ("cell_ids", &self.cell_ids),
            ],
            n,
        );
        mark(encoder, "scatter");
        self.rank.run(
            gpu,
            encoder,
            &[
                ("count_in", &set.count),
                ("keys", &self.keys),
                ("cell_start", &self.cell_start),
                ("id", &b.id),
                ("cell_ids", &self.cell_ids),
                ("perm", &self.perm),
                ("grid_in", &grid.uniform),
                ("slots", &self.slots),
            ],
            n,
        );
        mark(encoder, "rank");
        let outs = FIELD_NAMES.map(|f| format!("{f}_out"));
        let mut arrays = vec![("count_in", &set.count), ("perm", &self.perm)];
        arrays.extend(FIELD_NAMES.iter().zip(b.fields(set.dim)).map(|(name, f)| (*name, f.0)));
        arrays.extend(outs.iter().zip(set.spare.fields(set.dim)).map(|(name, f)| (name.as_str(), f.0)));
        self.reorder.run(gpu, encoder, &arrays, n);
        mark(encoder, "reorder");
        set.swap_banks();
    }

    /// The sorted-array start of each of `keys` (cell keys, or n_cells and
    /// n_cells + 1 for the out and discard buckets), in one read-back.
    pub fn starts(&self, gpu: &Gpu, keys: &[u32], staging: &Staging) -> Result<Vec<u32>> {
        let ranges: Vec<_> = keys.iter().map(|&k| (&self.cell_start, k as u64 * 4, 4)).collect();
        Ok(bytemuck::pod_collect_to_vec(&gpu.read_ranges_via(&ranges, staging)?))
    }

    /// Particles flagged out of the domain (reads back two words).
    pub fn out_count(&self, gpu: &Gpu) -> Result<u32> {
        let tail: Vec<u32> = gpu.read_at(&self.cell_start, self.n_cells as usize, 2)?;
        Ok(tail[1] - tail[0])
    }
}
