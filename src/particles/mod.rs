//! The particle set on the GPU (structure of arrays, double-buffered for the
//! sort's reorder) and its host mirror, used only for input and output.
//!
//! Positions are double-single (hi + lo f32 pairs) relative to the domain
//! origin rather than cell-relative f32: precision is then independent of
//! the cell size and of how far the particle is from the origin (~1e-14
//! relative), neighbour vectors need one extra add, the integrator never
//! re-bins, and the cell size can change between steps without touching
//! the positions. The price is 2x position memory, the same as
//! cell-relative storage with integer cell coordinates.
mod drift;

use anyhow::{ensure, Result};
use bytemuck::{Pod, Zeroable};

pub use drift::Drift;

use crate::gpu::Gpu;
use crate::Dim;

/// Particle kinds, as stored in the low bits of `kind` (see `particle.wgsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Kind {
    Fluid = 0,
    Wall = 1,
}

/// Set in `kind` once a particle has left the background grid.
pub const FLAG_OUT: u32 = 0x8000_0000;

/// Matches `Count` in `particle.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct CountUniform {
    pub n: u32,
    pub one: f32,
    pub _pad: [u32; 2],
}

impl CountUniform {
    pub fn new(n: u32) -> Self {
        Self { n, one: 1.0, _pad: [0; 2] }
    }
}

/// Host copy of a particle set: absolute f64 positions for I/O.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostParticles {
    pub pos: Vec<[f64; 3]>,
    pub vel: Vec<[f32; 3]>,
    pub density: Vec<f32>,
    pub pressure: Vec<f32>,
    pub mass: Vec<f32>,
    pub kind: Vec<u32>,
    pub id: Vec<u32>,
}

impl HostParticles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn push(&mut self, pos: [f64; 3], vel: [f32; 3], density: f32, mass: f32, kind: Kind) {
        self.id.push(self.pos.len() as u32);
        self.pos.push(pos);
        self.vel.push(vel);
        self.density.push(density);
        self.pressure.push(0.0);
        self.mass.push(mass);
        self.kind.push(kind as u32);
    }
}

/// Splits x into (hi, lo) f32 with hi + lo == x to ~48 bits.
pub fn split_ds(x: f64) -> (f32, f32) {
    let hi = x as f32;
    (hi, (x - hi as f64) as f32)
}

/// One bank of the persistent per-particle arrays.
pub struct ParticleBuffers {
    pub pos_hi: wgpu::Buffer,
    pub pos_lo: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    pub density: wgpu::Buffer,
    pub pressure: wgpu::Buffer,
    pub mass: wgpu::Buffer,
    pub kind: wgpu::Buffer,
    pub id: wgpu::Buffer,
}

impl ParticleBuffers {
    fn new(gpu: &Gpu, dim: Dim, n: u32, tag: &str) -> Result<Self> {
        let n = n as u64;
        let vec_bytes = n * dim.vec_words() as u64 * 4;
        let s = |name: &str, bytes: u64| gpu.storage(&format!("{name}{tag}"), bytes);
        Ok(Self {
            pos_hi: s("pos_hi", vec_bytes)?,
            pos_lo: s("pos_lo", vec_bytes)?,
            vel: s("vel", vec_bytes)?,
            density: s("density", n * 4)?,
            pressure: s("pressure", n * 4)?,
            mass: s("mass", n * 4)?,
            kind: s("kind", n * 4)?,
            id: s("id", n * 4)?,
        })
    }

    /// Every array with its 32-bit words per element: what the sort reorders.
    pub fn fields(&self, dim: Dim) -> [(&wgpu::Buffer, u32); 8] {
        let v = dim.vec_words();
        [
            (&self.pos_hi, v),
            (&self.pos_lo, v),
            (&self.vel, v),
            (&self.density, 1),
            (&self.pressure, 1),
            (&self.mass, 1),
            (&self.kind, 1),
            (&self.id, 1),
        ]
    }
}

/// Bytes of persistent state per particle (one bank).
pub fn bytes_per_particle(dim: Dim) -> u64 {
    (3 * dim.vec_words() as u64 + 5) * 4
}

pub struct ParticleSet {
    pub dim: Dim,
    pub n: u32,
    /// Absolute position of the coordinate origin (the domain's lower corner).
    pub origin: [f64; 3],
    pub bufs: ParticleBuffers,
    /// Target of the sort's reorder; swapped with `bufs` afterwards.
    pub spare: ParticleBuffers,
    pub count: wgpu::Buffer,
}

impl ParticleSet {
    pub fn upload(gpu: &Gpu, dim: Dim, origin: [f64; 3], host: &HostParticles) -> Result<Self> {
        let n = host.len();
        ensure!(n < u32::MAX as usize / 4, "{n} particles do not fit one device's 32-bit indices");
        let set = Self {
            dim,
            n: n as u32,
            origin,
            bufs: ParticleBuffers::new(gpu, dim, n as u32, "")?,
            spare: ParticleBuffers::new(gpu, dim, n as u32, " (spare)")?,
            count: gpu.uniform("particle count", &CountUniform::new(n as u32)),
        };
        set.write(gpu, host);
        Ok(set)
    }

    fn write(&self, gpu: &Gpu, host: &HostParticles) {
        let w = self.dim.vec_words() as usize;
        let d = self.dim.n();
        let mut hi = vec![0f32; host.len() * w];
        let mut lo = vec![0f32; host.len() * w];
        let mut vel = vec![0f32; host.len() * w];
        for i in 0..host.len() {
            for a in 0..d {
                let (h, l) = split_ds(host.pos[i][a] - self.origin[a]);
                hi[i * w + a] = h;
                lo[i * w + a] = l;
                vel[i * w + a] = host.vel[i][a];
            }
        }
        let q = &gpu.queue;
        let b = &self.bufs;
        let put = |buf: &wgpu::Buffer, data: &[u8]| {
            if !data.is_empty() {
                q.write_buffer(buf, 0, data);
            }
        };
        put(&b.pos_hi, bytemuck::cast_slice(&hi));
        put(&b.pos_lo, bytemuck::cast_slice(&lo));
        put(&b.vel, bytemuck::cast_slice(&vel));
        put(&b.density, bytemuck::cast_slice(&host.density));
        put(&b.pressure, bytemuck::cast_slice(&host.pressure));
        put(&b.mass, bytemuck::cast_slice(&host.mass));
        put(&b.kind, bytemuck::cast_slice(&host.kind));
        put(&b.id, bytemuck::cast_slice(&host.id));
    }

    /// Reads the whole set back (for output and tests).
    pub fn download(&self, gpu: &Gpu) -> Result<HostParticles> {
        let n = self.n as usize;
        let w = self.dim.vec_words() as usize;
        let b = &self.bufs;
        let hi: Vec<f32> = gpu.read(&b.pos_hi, n * w)?;
        let lo: Vec<f32> = gpu.read(&b.pos_lo, n * w)?;
        let vel: Vec<f32> = gpu.read(&b.vel, n * w)?;
        let mut host = HostParticles {
            density: gpu.read(&b.density, n)?,
            pressure: gpu.read(&b.pressure, n)?,
            mass: gpu.read(&b.mass, n)?,
            kind: gpu.read(&b.kind, n)?,
            id: gpu.read(&b.id, n)?,
            ..Default::default()
        };
        for i in 0..n {
            let mut p = [0.0; 3];
            let mut v = [0.0; 3];
            for a in 0..self.dim.n() {
                p[a] = self.origin[a] + hi[i * w + a] as f64 + lo[i * w + a] as f64;
                v[a] = vel[i * w + a];
            }
            host.pos.push(p);
            host.vel.push(v);
        }
        Ok(host)
    }

    pub fn swap_banks(&mut self) {
        std::mem::swap(&mut self.bufs, &mut self.spare);
    }
}
