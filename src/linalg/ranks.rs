//! What a solve on several ranks needs of them, and no more: sums and
//! minima of scalars, the owners' entries of a vector copied over its halo
//! copies before an operator reads neighbours, and the cell multigrid's
//! halo layers and gathered coarse level. An operator on one rank offers
//! none of it, and the solvers then never wait.
//!
//! The solvers keep every vector's halo entries where a dot product needs
//! them: operators write 0 on halo rows and right-hand sides are 0 there,
//! so each rank's partial dot product sums its own rows only.
use std::ops::Range;

use anyhow::Result;

use super::multigrid::HaloRanges;
use super::Operator;
use crate::gpu::Gpu;

pub trait Ranks {
    /// `x` summed over the ranks (in rank order: the same bits on each).
    fn sum(&self, x: f32) -> f32;
    fn min(&self, x: f32) -> f32;
    /// Copies the owners' entries of the particle vector `v` (one f32 per
    /// particle) over this rank's halo copies.
    fn refresh(&self, gpu: &Gpu, v: &wgpu::Buffer) -> Result<()>;
    /// Swaps cell layers of `buf` with the neighbours: `h.send` (byte
    /// ranges) to rank - 1 and rank + 1, what they send into `h.recv`.
    fn swap_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, h: &HaloRanges) -> Result<()>;
    /// Rank r's byte range `parts[r]` of `buf` from rank r onto every rank.
    fn gather_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, parts: &[Range<u64>]) -> Result<()>;
}

/// Before `a` reads `x` at neighbours: on several ranks, submits what `enc`
/// holds, refreshes `x`'s halo and leaves a fresh encoder in `enc`.
pub fn sync_halo(gpu: &Gpu, enc: &mut wgpu::CommandEncoder, a: &dyn Operator, x: &wgpu::Buffer) -> Result<()> {
    if let Some(r) = a.ranks() {
        gpu.submit(std::mem::replace(enc, gpu.encoder("after halo refresh")));
        r.refresh(gpu, x)?;
    }
    Ok(())
}

/// On several ranks: submits `enc`, sums the scalar at `slot` of
/// `scalars` over the ranks in place, and leaves a fresh encoder.
pub fn sum_scalar(
    gpu: &Gpu,
    enc: &mut wgpu::CommandEncoder,
    a: &dyn Operator,
    scalars: &wgpu::Buffer,
    slot: u32,
) -> Result<()> {
    if let Some(r) = a.ranks() {
        gpu.submit(std::mem::replace(enc, gpu.encoder("after global sum")));
        let local = gpu.read_at::<f32>(scalars, slot as usize, 1)?[0];
        gpu.queue.write_buffer(scalars, slot as u64 * 4, bytemuck::bytes_of(&r.sum(local)));
    }
    Ok(())
}
