//! Multi-level exclusive prefix sum of u32 on the GPU, for any length: scan
//! blocks, scan the block totals (recursively), add them back.
use anyhow::Result;

use crate::gpu::{levels, Gpu, Kernel, Level};
use crate::Dim;

const WG: u32 = 256;

/// A scan plan for arrays of a fixed length `n`.
pub struct Scan {
    scan_blocks: Kernel,
    add_sums: Kernel,
    levels: Vec<Level>,
}

impl Scan {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let levels = levels(gpu, "scan level", n, WG)?;
        Ok(Self {
            scan_blocks: Kernel::new(gpu, "scan", "scan_blocks", Dim::Two, WG, &[])?,
            add_sums: Kernel::new(gpu, "scan", "add_sums", Dim::Two, WG, &[])?,
            levels,
        })
    }

    /// The total of the scanned array, left on the GPU (one u32).
    pub fn total(&self) -> &wgpu::Buffer {
        &self.levels.last().unwrap().out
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
                let d = if l == 0 { data } else { &self.levels[l - 1].out };
                (
                    self.scan_blocks.bind(gpu, &[("level", &lv.uniform), ("data", d), ("sums", &lv.out)]),
                    self.add_sums.bind(gpu, &[("level", &lv.uniform), ("data", d), ("sums", &lv.out)]),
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
