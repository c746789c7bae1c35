//! x += v dt on the GPU in double-single form (`shaders/particles/drift.wgsl`).
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::ParticleSet;
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    dt: f32,
    _pad: [u32; 3],
}

pub struct Drift {
    kernel: Kernel,
    params: wgpu::Buffer,
}

impl Drift {
    pub fn new(gpu: &Gpu, dim: Dim) -> Result<Self> {
        Ok(Self {
            kernel: Kernel::new(gpu, "drift", "main", dim, 64, &[])?,
            params: gpu.params("drift params", &Params { dt: 0.0, _pad: [0; 3] }),
        })
    }

    /// Sets dt for the next submission (all drifts in it use the same dt).
    pub fn set_dt(&self, gpu: &Gpu, dt: f32) {
        gpu.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&Params { dt, _pad: [0; 3] }));
    }

    pub fn record(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, set: &ParticleSet, steps: u32) {
        self.record_by(gpu, encoder, set, &set.bufs.vel, steps);
    }

    /// x += v dt with `v` any per-particle vector array (with dt = 1: a
    /// displacement).
    pub fn record_by(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        set: &ParticleSet,
        v: &wgpu::Buffer,
        steps: u32,
    ) {
        let b = &set.bufs;
        let bind = self.kernel.bind(
            gpu,
            &[
                ("count_in", &set.count),
                ("prm_in", &self.params),
                ("vel", v),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
            ],
        );
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("drift"), timestamp_writes: None });
        for _ in 0..steps {
            self.kernel.dispatch(gpu, &mut pass, &bind, set.n);
        }
    }
}
