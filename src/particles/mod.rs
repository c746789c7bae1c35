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
use crate::io::checkpoint::Blobs;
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
    pub own_lo: u32,
    pub own_hi: u32,
    pub out_start: u32,
    pub _pad: [u32; 3],
}

impl CountUniform {
    /// `n` elements, all owned.
    pub fn new(n: u32) -> Self {
        Self::with_halo(n, 0..n, n)
    }

    /// `n` particles of which `own` and `out_start..n` are this rank's, the
    /// rest halo copies (see `Count` in `particle.wgsl`).
    pub fn with_halo(n: u32, own: std::ops::Range<u32>, out_start: u32) -> Self {
        Self { n, one: 1.0, own_lo: own.start, own_hi: own.end, out_start, _pad: [0; 3] }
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
    /// Host bytes a particle takes in a `HostParticles`.
    pub const BYTES_PER_PARTICLE: u64 = 24 + 12 + 5 * 4;

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The particles at `indices`, in that order.
    pub fn select(&self, indices: &[usize]) -> Self {
        Self {
            pos: indices.iter().map(|&i| self.pos[i]).collect(),
            vel: indices.iter().map(|&i| self.vel[i]).collect(),
            density: indices.iter().map(|&i| self.density[i]).collect(),
            pressure: indices.iter().map(|&i| self.pressure[i]).collect(),
            mass: indices.iter().map(|&i| self.mass[i]).collect(),
            kind: indices.iter().map(|&i| self.kind[i]).collect(),
            id: indices.iter().map(|&i| self.id[i]).collect(),
        }
    }

    /// Packed for sending to another rank (`from_bytes` unpacks).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.len() * HOST_BYTES);
        for i in 0..self.len() {
            out.extend(self.pos[i].iter().flat_map(|x| x.to_le_bytes()));
            out.extend(self.vel[i].iter().flat_map(|x| x.to_le_bytes()));
            for x in [self.density[i], self.pressure[i], self.mass[i]] {
                out.extend(x.to_le_bytes());
            }
            out.extend(self.kind[i].to_le_bytes());
            out.extend(self.id[i].to_le_bytes());
        }
        out
    }

    /// Appends the particles `to_bytes` packed.
    pub fn extend_from_bytes(&mut self, bytes: &[u8]) {
        let f64_at = |c: &[u8], k: usize| f64::from_le_bytes(c[k..k + 8].try_into().expect("8 bytes"));
        let u32_at = |c: &[u8], k: usize| u32::from_le_bytes(c[k..k + 4].try_into().expect("4 bytes"));
        for c in bytes.chunks_exact(HOST_BYTES) {
            self.pos.push([f64_at(c, 0), f64_at(c, 8), f64_at(c, 16)]);
            self.vel.push([0, 1, 2].map(|a| f32::from_bits(u32_at(c, 24 + 4 * a))));
            self.density.push(f32::from_bits(u32_at(c, 36)));
            self.pressure.push(f32::from_bits(u32_at(c, 40)));
            self.mass.push(f32::from_bits(u32_at(c, 44)));
            self.kind.push(u32_at(c, 48));
            self.id.push(u32_at(c, 52));
        }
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

/// Bytes of one particle in `HostParticles::to_bytes`.
const HOST_BYTES: usize = 3 * 8 + 3 * 4 + 3 * 4 + 2 * 4;

/// Splits x into (hi, lo) f32 with hi + lo == x to ~48 bits.
pub fn split_ds(x: f64) -> (f32, f32) {
    let hi = x as f32;
    (hi, (x - hi as f64) as f32)
}

/// The persistent per-particle arrays by name, in `fields` order (what halo
/// swaps and migration move).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    PosHi,
    PosLo,
    Vel,
    Density,
    Pressure,
    Mass,
    Kind,
    Id,
}

impl Field {
    pub const ALL: [Field; 8] =
        [Field::PosHi, Field::PosLo, Field::Vel, Field::Density, Field::Pressure, Field::Mass, Field::Kind, Field::Id];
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

    /// One array with its 32-bit words per element.
    pub fn field(&self, dim: Dim, f: Field) -> (&wgpu::Buffer, u32) {
        self.fields(dim)[f as usize]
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
    /// Particles in the arrays now (halo copies included on several ranks).
    pub n: u32,
    /// What the arrays hold; `n` varies up to it on several ranks.
    pub capacity: u32,
    /// What `count` says (kept on the host too, for downloads).
    pub ranges: CountUniform,
    /// Absolute position of the coordinate origin (the domain's lower corner).
    pub origin: [f64; 3],
    pub bufs: ParticleBuffers,
    /// Target of the sort's reorder; swapped with `bufs` afterwards.
    pub spare: ParticleBuffers,
    pub count: wgpu::Buffer,
}

impl ParticleSet {
    pub fn upload(gpu: &Gpu, dim: Dim, origin: [f64; 3], host: &HostParticles) -> Result<Self> {
        Self::upload_with_capacity(gpu, dim, origin, host, host.len())
    }

    /// As `upload`, with room for `capacity` particles (several ranks:
    /// migrants and halo copies come and go).
    pub fn upload_with_capacity(
        gpu: &Gpu,
        dim: Dim,
        origin: [f64; 3],
        host: &HostParticles,
        capacity: usize,
    ) -> Result<Self> {
        let n = host.len();
        ensure!(capacity >= n, "capacity {capacity} is below the {n} particles to upload");
        ensure!(capacity < u32::MAX as usize / 4, "{capacity} particles do not fit one device's 32-bit indices");
        let cap = capacity as u32;
        let ranges = CountUniform::new(n as u32);
        let set = Self {
            dim,
            n: n as u32,
            capacity: cap,
            ranges,
            origin,
            bufs: ParticleBuffers::new(gpu, dim, cap, "")?,
            spare: ParticleBuffers::new(gpu, dim, cap, " (spare)")?,
            count: gpu.params("particle count", &ranges),
        };
        set.write_at(gpu, host, 0);
        Ok(set)
    }

    /// Sets the particle count and which of them are owned.
    pub fn set_ranges(&mut self, gpu: &Gpu, ranges: CountUniform) {
        self.n = ranges.n;
        self.ranges = ranges;
        gpu.queue.write_buffer(&self.count, 0, bytemuck::bytes_of(&ranges));
    }

    /// True for the indices of this rank's particles (not halo copies).
    pub fn is_owned(&self, i: u32) -> bool {
        let r = &self.ranges;
        (r.own_lo..r.own_hi).contains(&i) || (r.out_start..r.n).contains(&i)
    }

    /// Writes `host` into the arrays from particle `first` on.
    pub fn write_at(&self, gpu: &Gpu, host: &HostParticles, first: usize) {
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
                let per = data.len() / host.len();
                q.write_buffer(buf, (first * per) as u64, data);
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

    /// This rank's particles only (halo copies left out), for output.
    pub fn download_owned(&self, gpu: &Gpu) -> Result<HostParticles> {
        let all = self.download(gpu)?;
        if self.ranges.own_lo == 0 && self.ranges.own_hi == self.ranges.out_start {
            return Ok(all);
        }
        let keep: Vec<usize> = (0..self.n).filter(|&i| self.is_owned(i)).map(|i| i as usize).collect();
        Ok(all.select(&keep))
    }

    /// Every array of the current bank, as far as `n`, and the count: what
    /// a checkpoint keeps, in the order the arrays hold them now.
    pub fn save(&self, gpu: &Gpu, blobs: &mut Blobs) -> Result<()> {
        // Array by array: one staging buffer the size of the whole set
        // could pass the device's buffer limit.
        for (f, &(buf, words)) in Field::ALL.iter().zip(self.bufs.fields(self.dim).iter()) {
            let bytes = gpu.read_ranges(&[(buf, 0, self.n as u64 * words as u64 * 4)])?;
            blobs.insert(format!("particles.{f:?}"), bytes);
        }
        blobs.insert("particles.count".into(), bytemuck::bytes_of(&self.ranges).to_vec());
        Ok(())
    }

    /// The arrays and count `save` kept, into the current bank.
    pub fn restore(&mut self, gpu: &Gpu, blobs: &Blobs) -> Result<()> {
        let blob = |name: String| blobs.get(&name).ok_or_else(|| anyhow::anyhow!("the checkpoint lacks `{name}`"));
        let count = blob("particles.count".into())?;
        ensure!(count.len() == std::mem::size_of::<CountUniform>(), "the checkpoint's `particles.count` is damaged");
        let ranges: CountUniform = bytemuck::pod_read_unaligned(count);
        ensure!(
            ranges.n <= self.capacity,
            "the checkpoint holds {} particles on this rank, more than the {} this run has room for",
            ranges.n,
            self.capacity
        );
        for (f, &(buf, words)) in Field::ALL.iter().zip(self.bufs.fields(self.dim).iter()) {
            let data = blob(format!("particles.{f:?}"))?;
            ensure!(
                data.len() as u64 == ranges.n as u64 * words as u64 * 4,
                "the checkpoint's `particles.{f:?}` does not hold {} particles",
                ranges.n
            );
            if !data.is_empty() {
                gpu.queue.write_buffer(buf, 0, data);
            }
        }
        self.set_ranges(gpu, ranges);
        Ok(())
    }

    pub fn swap_banks(&mut self) {
        std::mem::swap(&mut self.bufs, &mut self.spare);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<CountUniform>("shared/particle.wgsl", "Count");
    }
}
