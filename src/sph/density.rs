//! Summation density over the background-cell neighbour loop
//! (`shaders/sph/density.wgsl`).
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use crate::gpu::{Gpu, Kernel};
use crate::grid::Grid;
use crate::particles::ParticleSet;
use crate::Dim;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    inv_h: f32,
    norm: f32,
    support2: f32,
    _pad: u32,
}

pub struct SummationDensity {
    kernel: Kernel,
    params: wgpu::Buffer,
}

impl SummationDensity {
    /// For smoothing length `h`; `grid`'s edge must cover the support 2h.
    pub fn new(gpu: &Gpu, dim: Dim, grid: &Grid, h: f64) -> Result<Self> {
        anyhow::ensure!(
            grid.edge >= 2.0 * h * (1.0 - 1e-9),
            "cell edge {} m is below the kernel support 2h = {} m",
            grid.edge,
            2.0 * h
        );
        let params = Params {
            inv_h: (1.0 / h) as f32,
            norm: super::kernel_norm(dim, h) as f32,
            support2: (4.0 * h * h) as f32,
            _pad: 0,
        };
        Ok(Self {
            kernel: Kernel::new(gpu, "density", "main", dim, 64, &[])?,
            params: gpu.params("density params", &params),
        })
    }

    /// Records rho_i for every particle of `set`, sorted into `cell_start`.
    pub fn record(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        grid: &Grid,
        cell_start: &wgpu::Buffer,
        set: &ParticleSet,
    ) {
        let b = &set.bufs;
        self.kernel.run(
            gpu,
            encoder,
            &[
                ("grid_in", &grid.uniform),
                ("count_in", &set.count),
                ("prm_in", &self.params),
                ("cell_start", cell_start),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("density", &b.density),
            ],
            set.n,
        );
    }
}
