//! Multi-level exclusive prefix sum of u32 on the GPU, for any length: scan
//! blocks, scan the block totals (recursively), add them back.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const WG: u32 = 256;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LevelUniform {
    n: u32,
    _pad: [u32; 3],
}

struct Level {
    n: u32,
    uniform: wgpu::Buffer,
    /// Totals of this level's blocks: the next level's data.
    sums: wgpu::Buffer,
}

/// A scan plan for arrays of a fixed length `n`.
pub struct Scan {
    n: u32,
    scan_blocks: Kernel,
    add_sums: Kernel,
    levels: Vec<Level>,
}

impl Scan {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let mut levels = Vec::new();
        let mut len = n;
        loop {
            let blocks = len.div_ceil(WG).max(1);
            levels.push(Level {
                n: len,
                uniform: gpu.uniform("scan level", &LevelUniform { n: len, _pad: [0; 3] }),
                sums: gpu.storage("scan block sums", blocks as u64 * 4)?,
            });
            if blocks == 1 {
                break;
            }
            len = blocks;
        }
        Ok(Self {
            n,
            scan_blocks: Kernel::new(gpu, "scan", "scan_blocks", Dim::Two, WG, &[])?,
            add_sums: Kernel::new(gpu, "scan", "add_sums", Dim::Two, WG, &[])?,
            levels,
        })
    }

    pub fn len(&self) -> u32 {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The total of the scanned array, left on the GPU (one u32).
    pub fn total(&self) -> &wgpu::Buffer {
        &self.levels.last().unwrap().sums
    }

    /// Records the in-place exclusive scan of the first `n` elements of `data`.
    pub fn record(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, data: &wgpu::Buffer) {
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("scan"), timestamp_writes: None });
        let binds: Vec<_> = self
            .levels
            .iter()
            .enumerate()
            .map(|(l, lv)| {
                let d = if l == 0 { data } else { &self.levels[l - 1].sums };
                (
                    self.scan_blocks.bind(gpu, &[&lv.uniform, d, &lv.sums]),
                    self.add_sums.bind(gpu, &[&lv.uniform, d, &lv.sums]),
                )
            })
            .collect();
        for (lv, (up, _)) in self.levels.iter().zip(&binds) {
            self.scan_blocks.dispatch_groups(gpu, &mut pass, up, lv.n.div_ceil(WG));
        }
        // The top level fits one block and is complete; add totals downwards.
        for (lv, (_, down)) in self.levels.iter().zip(&binds).rev().skip(1) {
            self.add_sums.dispatch_groups(gpu, &mut pass, down, lv.n.div_ceil(WG));
        }
    }
}
