//! A field-split preconditioner for block systems with several unknowns per
//! particle (the VMS velocity–pressure system): Jacobi on every row, then
//! the operator's scalar block (one unknown per particle, rows scaled) by
//! its own preconditioner — the cell multigrid where the block is a
//! Laplacian on the background cells.
use anyhow::{Context as _, Result};
use bytemuck::{Pod, Zeroable};

use super::vec_ops::VecOps;
use super::{Operator, Preconditioner};
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const WG: u32 = 256;

/// Matches `Split` in `shaders/shared/split.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Split {
    n: u32,
    stride: u32,
    component: u32,
    _pad: u32,
}

/// Rows `component`, `component + stride`, .. of a block operator are
/// `scale` (one per particle) times the rows of `op`, whose columns are the
/// same field: the block a field split preconditions on its own.
pub struct ScalarBlock<'a> {
    pub op: &'a dyn Operator,
    pub stride: u32,
    pub component: u32,
    pub scale: &'a wgpu::Buffer,
}

/// z = D^-1 r, then z's field = M_block^-1 (r's field / scale).
pub struct FieldSplit {
    name: &'static str,
    inner: Box<dyn Preconditioner>,
    ops: VecOps,
    dinv: wgpu::Buffer,
    gather: Kernel,
    scatter: Kernel,
    split: wgpu::Buffer,
    r_field: wgpu::Buffer,
    z_field: wgpu::Buffer,
}

impl FieldSplit {
    /// For block operators of at most `n` rows whose scalar block has at
    /// most `particles` rows, preconditioned by `inner`.
    pub fn new(gpu: &Gpu, name: &'static str, n: u32, particles: u32, inner: Box<dyn Preconditioner>) -> Result<Self> {
        let k = |file: &str| Kernel::new(gpu, file, "main", Dim::Two, WG, &[]);
        let field = |label: &str| gpu.storage(label, particles as u64 * 4);
        Ok(Self {
            name,
            inner,
            ops: VecOps::new(gpu, n)?,
            dinv: gpu.storage("field split inverse diagonal", n as u64 * 4)?,
            gather: k("split_gather")?,
            scatter: k("split_scatter")?,
            split: gpu.params("field split", &Split { n: 0, stride: 1, component: 0, _pad: 0 }),
            r_field: field("field split r")?,
            z_field: field("field split z")?,
        })
    }

    fn block<'a>(a: &'a dyn Operator) -> Result<ScalarBlock<'a>> {
        a.scalar_block().context("the field split needs an operator with a scalar block")
    }
}

impl Preconditioner for FieldSplit {
    fn name(&self) -> &'static str {
        self.name
    }

    fn setup(&self, gpu: &Gpu, a: &dyn Operator) -> Result<()> {
        let block = Self::block(a)?;
        let split = Split { n: block.op.rows(), stride: block.stride, component: block.component, _pad: 0 };
        gpu.queue.write_buffer(&self.split, 0, bytemuck::bytes_of(&split));
        let mut enc = gpu.encoder("field split setup");
        a.inverse_diagonal(gpu, &mut enc, &self.dinv);
        // The block's vectors past its rows stay zero.
        enc.clear_buffer(&self.r_field, 0, None);
        enc.clear_buffer(&self.z_field, 0, None);
        gpu.submit(enc);
        self.inner.setup(gpu, block.op)
    }

    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        let block = Self::block(a)?;
        let n = block.op.rows();
        self.ops.diag(gpu, enc, &self.dinv, r, z);
        self.gather.run(
            gpu,
            enc,
            &[("split", &self.split), ("scale", block.scale), ("r", r), ("field", &self.r_field)],
            n,
        );
        self.inner.apply(gpu, enc, block.op, &self.r_field, &self.z_field)?;
        self.scatter.run(gpu, enc, &[("split", &self.split), ("field", &self.z_field), ("z", z)], n);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<Split>("shared/split.wgsl", "Split");
    }
}
