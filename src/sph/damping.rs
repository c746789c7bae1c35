//! Absorbing layers (`[[damping]]`): after each step the fluid velocity in
//! each zone relaxes towards rest (`shaders/sph/damping.wgsl`), so long runs do
//! not fill with the waves their far walls would reflect.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::SphState;
use crate::case::Case;
use crate::gpu::{Gpu, Kernel};

/// Matches `Zones` in `shaders/sph/damping.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ZonesUniform {
    zone: [[f32; 4]; 4],
    count: u32,
    _pad: [u32; 3],
}

pub struct Damping {
    kernel: Kernel,
    uniform: wgpu::Buffer,
}

impl Damping {
    /// The case's zones, or None without any.
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState) -> Result<Option<Self>> {
        if case.damping.is_empty() {
            return Ok(None);
        }
        let x = state.grid.origin[0];
        let mut zones = ZonesUniform { zone: [[0.0; 4]; 4], count: case.damping.len() as u32, _pad: [0; 3] };
        for (k, z) in case.damping.iter().enumerate() {
            zones.zone[k] = [(z.x0 - x) as f32, (z.x1 - x) as f32, z.strength as f32, 0.0];
        }
        Ok(Some(Self {
            kernel: Kernel::new(gpu, "damping", "main", case.dimension(), 64, &[])?,
            uniform: gpu.params("damping zones", &zones),
        }))
    }

    /// Records the damping of the step whose dt is in the clock.
    pub fn record(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState) {
        let s = &state.set;
        let b = &s.bufs;
        let bufs = [
            ("count_in", &s.count),
            ("zones", &self.uniform),
            ("pos_hi", &b.pos_hi),
            ("pos_lo", &b.pos_lo),
            ("kind", &b.kind),
            ("vel", &b.vel),
            ("clock", &state.clock.state),
        ];
        self.kernel.run(gpu, enc, &bufs, s.n);
    }
}

/// The factor a particle at `x` takes over `dt` (the kernel's formula in
/// f64, for tests).
pub fn damping_factor(case: &Case, x: f64, dt: f64) -> f64 {
    let rate: f64 =
        case.damping.iter().map(|z| z.strength * ((x - z.x0) / (z.x1 - z.x0)).clamp(0.0, 1.0).powi(2)).sum();
    (-rate * dt).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<ZonesUniform>("damping.wgsl", "Zones");
    }
}
