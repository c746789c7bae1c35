//! The element-wise vector kernels of the solvers (`shaders/linalg/vec_ops.wgsl`):
//! scaled updates whose scalar is read from a GPU buffer slot,
//! element-wise products with a coefficient vector, and the fold of an
//! increment into a double-single iterate (`shaders/linalg/ds_fold.wgsl`).
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const WG: u32 = 256;

/// Matches `Op` in `shaders/linalg/vec_ops.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OpUniform {
    n: u32,
    slot: u32,
    _pad: [u32; 2],
}

pub struct VecOps {
    pub n: u32,
    axpy: Kernel,
    axmy: Kernel,
    xpby: Kernel,
    diag: Kernel,
    diag_add: Kernel,
    fold: Kernel,
    len: wgpu::Buffer,
}

impl VecOps {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let k = |entry: &str| Kernel::new(gpu, "vec_ops", entry, Dim::Two, WG, &[]);
        Ok(Self {
            n,
            axpy: k("axpy")?,
            axmy: k("axmy")?,
            xpby: k("xpby")?,
            diag: k("diag")?,
            diag_add: k("diag_add")?,
            fold: Kernel::new(gpu, "ds_fold", "main", Dim::Two, WG, &[])?,
            len: gpu.params("vector length", &OpUniform { n, slot: 0, _pad: [0; 2] }),
        })
    }

    /// The uniform that makes the scaled updates use `scalars[slot]`.
    pub fn slot(&self, gpu: &Gpu, slot: u32) -> wgpu::Buffer {
        gpu.params("vector op", &OpUniform { n: self.n, slot, _pad: [0; 2] })
    }

    /// y += s x, s = scalars[slot of `op`]
    pub fn axpy(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        op: &wgpu::Buffer,
        scalars: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.axpy.run(gpu, enc, &[("op", op), ("coef", scalars), ("x", x), ("y", y)], self.n);
    }

    /// y -= s x
    pub fn axmy(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        op: &wgpu::Buffer,
        scalars: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.axmy.run(gpu, enc, &[("op", op), ("coef", scalars), ("x", x), ("y", y)], self.n);
    }

    /// y = x + s y
    pub fn xpby(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        op: &wgpu::Buffer,
        scalars: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.xpby.run(gpu, enc, &[("op", op), ("coef", scalars), ("x", x), ("y", y)], self.n);
    }

    /// y = c x element-wise
    pub fn diag(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        c: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.diag.run(gpu, enc, &[("op", &self.len), ("coef", c), ("x", x), ("y", y)], self.n);
    }

    /// y += c x element-wise
    pub fn diag_add(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        c: &wgpu::Buffer,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) {
        self.diag_add.run(gpu, enc, &[("op", &self.len), ("coef", c), ("x", x), ("y", y)], self.n);
    }

    /// (hi, lo) += d in double-single arithmetic; `one` is the uniform of a
    /// scalar slot holding 1.0. d is left as it was.
    #[allow(clippy::too_many_arguments)]
    pub fn fold(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        one: &wgpu::Buffer,
        scalars: &wgpu::Buffer,
        d: &wgpu::Buffer,
        hi: &wgpu::Buffer,
        lo: &wgpu::Buffer,
    ) {
        self.fold.run(gpu, enc, &[("op", one), ("coef", scalars), ("d", d), ("hi", hi), ("lo", lo)], self.n);
    }

    pub fn copy(&self, enc: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(from, 0, to, 0, self.n as u64 * 4);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<OpUniform>("vec_ops.wgsl", "Op");
        crate::gpu::assert_mirrors::<OpUniform>("ds_fold.wgsl", "Op");
    }
}
