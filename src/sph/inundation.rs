//! Inundation maps as tsunami engineers read them: the highest water
//! surface and the highest flow speed reached over each cell of a
//! horizontal map, accumulated on the GPU every step
//! (`shaders/sph/inundation.wgsl`), and at the end the maximum flow depth
//! (surface less ground) and speed per cell, maxima over the ranks, and
//! the maximum rise: the highest surface less the initial one (less the
//! ground where the cell starts dry), so the still water is not counted.
use anyhow::{Context as _, Result};
use bytemuck::{Pod, Zeroable};

use super::SphState;
use crate::case::{terrain::Ground, Case};
use crate::gpu::{Gpu, Kernel};
use crate::io::checkpoint::Blobs;

/// Matches `Map` in `shaders/sph/inundation.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct MapUniform {
    lo: [f32; 2],
    inv_cell: f32,
    half_dx: f32,
    cells: [u32; 2],
    _pad: [u32; 2],
}

/// The finished maps: row-major from the south-west cell (x fastest);
/// NaN where the cell was never wet (or has no ground).
#[derive(Debug, Clone, PartialEq)]
pub struct Maps {
    /// Centre of the south-west cell.
    pub x0: f64,
    pub y0: f64,
    pub cell: f64,
    pub nx: usize,
    pub ny: usize,
    pub ground: Vec<f64>,
    pub depth: Vec<f64>,
    pub speed: Vec<f64>,
    /// The highest surface over the initial one (the ground where the
    /// cell started dry).
    pub rise: Vec<f64>,
}

impl Maps {
    /// Cells ever wet.
    pub fn wet(&self) -> usize {
        self.depth.iter().filter(|d| !d.is_nan()).count()
    }
}

pub struct Inundation {
    kernel: Kernel,
    uniform: wgpu::Buffer,
    surface: wgpu::Buffer,
    speed: wgpu::Buffer,
    /// The surface at t = 0 (`record_initial`).
    initial: wgpu::Buffer,
    lo: [f64; 2],
    cell: f64,
    cells: [usize; 2],
    ground: Vec<f64>,
}

/// Inverse of the shader's `ordered`.
pub fn unordered(u: u32) -> f32 {
    f32::from_bits(if u & 0x8000_0000 != 0 { u & 0x7fff_ffff } else { !u })
}

impl Inundation {
    /// The maps `case` asks for (`[output.inundation]`), or None.
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState) -> Result<Option<Self>> {
        let Some(spec) = &case.output.inundation else {
            return Ok(None);
        };
        let ground = case.ground()?.context("`output.inundation` needs a terrain wall")?;
        let d = case.dim;
        let cell = spec.cell.unwrap_or(match &ground {
            Ground::Grid(dem) => dem.cellsize,
            Ground::Profile(_) => 2.0 * case.dx,
        });
        let (lo, hi) = (&case.domain.lo, &case.domain.hi);
        let horizontal = d - 1;
        let mut cells = [1usize; 2];
        let mut lo2 = [0.0; 2];
        for a in 0..horizontal {
            cells[a] = ((hi[a] - lo[a]) / cell).ceil().max(1.0) as usize;
            lo2[a] = lo[a];
        }
        let n = cells[0] * cells[1];
        anyhow::ensure!(n <= 1 << 26, "`output.inundation.cell` = {cell} m gives {n} map cells: use a larger cell");
        let mut heights = Vec::with_capacity(n);
        for j in 0..cells[1] {
            for i in 0..cells[0] {
                let at = [lo2[0] + (i as f64 + 0.5) * cell, lo2[1] + (j as f64 + 0.5) * cell];
                heights.push(ground.height(&at[..horizontal]));
            }
        }
        let origin = state.grid.origin;
        let uniform = MapUniform {
            lo: [(lo2[0] - origin[0]) as f32, if d == 3 { (lo2[1] - origin[1]) as f32 } else { 0.0 }],
            inv_cell: (1.0 / cell) as f32,
            half_dx: (0.5 * case.dx) as f32,
            cells: [cells[0] as u32, cells[1] as u32],
            _pad: [0; 2],
        };
        Ok(Some(Self {
            kernel: Kernel::new(gpu, "inundation", "main", case.dimension(), 64, &[])?,
            uniform: gpu.params("inundation map", &uniform),
            surface: gpu.storage("inundation surface", n as u64 * 4)?,
            speed: gpu.storage("inundation speed", n as u64 * 4)?,
            initial: gpu.storage("inundation initial surface", n as u64 * 4)?,
            lo: lo2,
            cell,
            cells,
            ground: heights,
        }))
    }

    /// Records this step's contribution (own fluid particles).
    pub fn record(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState) {
        self.record_into(gpu, enc, state, &self.surface);
    }

    /// Records the start: the initial surface (for the rise) and the
    /// maxima's first values.
    pub fn record_initial(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState) {
        self.record_into(gpu, enc, state, &self.initial);
        self.record(gpu, enc, state);
    }

    fn record_into(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, surface: &wgpu::Buffer) {
        let s = &state.set;
        let b = &s.bufs;
        self.kernel.run(
            gpu,
            enc,
            &[
                ("count_in", &s.count),
                ("map", &self.uniform),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("kind", &b.kind),
                ("surface", surface),
                ("speed", &self.speed),
            ],
            s.n,
        );
    }

    /// The maxima so far (this rank's), for a checkpoint.
    pub fn save(&self, gpu: &Gpu, blobs: &mut Blobs) -> Result<()> {
        let bytes = (self.cells[0] * self.cells[1] * 4) as u64;
        blobs.insert("inundation.surface".into(), gpu.read_ranges(&[(&self.surface, 0, bytes)])?);
        blobs.insert("inundation.speed".into(), gpu.read_ranges(&[(&self.speed, 0, bytes)])?);
        blobs.insert("inundation.initial".into(), gpu.read_ranges(&[(&self.initial, 0, bytes)])?);
        Ok(())
    }

    /// The maxima `save` kept.
    pub fn restore(&self, gpu: &Gpu, blobs: &Blobs) -> Result<()> {
        let bytes = self.cells[0] * self.cells[1] * 4;
        let arrays = [
            ("inundation.surface", &self.surface),
            ("inundation.speed", &self.speed),
            ("inundation.initial", &self.initial),
        ];
        for (name, buf) in arrays {
            let data = blobs.get(name).filter(|d| d.len() == bytes);
            let data = data.ok_or_else(|| anyhow::anyhow!("the checkpoint lacks `{name}` for this map"))?;
            gpu.queue.write_buffer(buf, 0, data);
        }
        Ok(())
    }

    /// The maps so far, maxima over the ranks of `state`; the vertical
    /// coordinate is relative to the particles' origin, `origin_z` adds it.
    pub fn maps(&self, gpu: &Gpu, state: &SphState) -> Result<Maps> {
        let n = self.cells[0] * self.cells[1];
        let mut surface: Vec<u32> = gpu.read(&self.surface, n)?;
        let mut speed: Vec<u32> = gpu.read(&self.speed, n)?;
        let mut initial: Vec<u32> = gpu.read(&self.initial, n)?;
        if let Some(h) = &state.halo {
            // The encodings order like their values: the maximum of the
            // words is the word of the maximum.
            let mine: Vec<u8> = surface.iter().chain(&speed).chain(&initial).flat_map(|w| w.to_le_bytes()).collect();
            for other in h.comm.all_gather_bytes(&mine) {
                let words: Vec<u32> = bytemuck::pod_collect_to_vec(&other);
                for k in 0..n {
                    surface[k] = surface[k].max(words[k]);
                    speed[k] = speed[k].max(words[n + k]);
                    initial[k] = initial[k].max(words[2 * n + k]);
                }
            }
        }
        let v = state.set.dim.n() - 1;
        let z0 = state.grid.origin[v];
        let mut depth = Vec::with_capacity(n);
        let mut max_speed = Vec::with_capacity(n);
        let mut rise = Vec::with_capacity(n);
        for k in 0..n {
            let wet = surface[k] != 0 && !self.ground[k].is_nan();
            let top = z0 + unordered(surface[k]) as f64;
            let start = if initial[k] != 0 { z0 + unordered(initial[k]) as f64 } else { self.ground[k] };
            depth.push(if wet { (top - self.ground[k]).max(0.0) } else { f64::NAN });
            max_speed.push(if wet { f32::from_bits(speed[k]) as f64 } else { f64::NAN });
            rise.push(if wet { (top - start).max(0.0) } else { f64::NAN });
        }
        Ok(Maps {
            x0: self.lo[0] + 0.5 * self.cell,
            y0: self.lo[1] + 0.5 * self.cell,
            cell: self.cell,
            nx: self.cells[0],
            ny: self.cells[1],
            ground: self.ground.clone(),
            depth,
            speed: max_speed,
            rise,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<MapUniform>("inundation.wgsl", "Map");
    }

    /// The shader's encoding, in Rust: monotone, and `unordered` inverts it.
    fn ordered(x: f32) -> u32 {
        let b = x.to_bits();
        if b & 0x8000_0000 != 0 {
            !b
        } else {
            b | 0x8000_0000
        }
    }

    #[test]
    fn the_encoding_orders_like_the_floats_and_inverts() {
        let xs = [-1e30f32, -2.5, -1e-20, -0.0, 0.0, 1e-20, 0.3, 7.0, 1e30];
        for w in xs.windows(2) {
            assert!(ordered(w[0]) <= ordered(w[1]), "{} {}", w[0], w[1]);
        }
        for x in xs {
            assert_eq!(unordered(ordered(x)).to_bits(), x.to_bits());
            assert!(ordered(x) > 0, "0 must stay below every float");
        }
    }
}
