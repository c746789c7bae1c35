//! The compute-kernel copy (`shaders/bench/copy.wgsl`), the second bandwidth
//! baseline beside the driver's buffer copy.
use anyhow::Result;

use crate::gpu::{Gpu, Kernel};
use crate::particles::CountUniform;
use crate::Dim;

pub struct CopyKernel {
    kernel: Kernel,
    count: wgpu::Buffer,
    n: u32,
}

impl CopyKernel {
    /// For buffers of `n` 16-byte elements.
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        Ok(Self {
            kernel: Kernel::new(gpu, "copy", "main", Dim::Two, 256, &[])?,
            count: gpu.params("copy count", &CountUniform::new(n)),
            n,
        })
    }

    pub fn record(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, src: &wgpu::Buffer, dst: &wgpu::Buffer) {
        self.kernel.run(gpu, encoder, &[("count_in", &self.count), ("src", src), ("dst", dst)], self.n);
    }
}
