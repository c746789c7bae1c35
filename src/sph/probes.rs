//! Pressure points, water-level gauges and runup sampled on the GPU
//! (`shaders/sph/probes.wgsl`); only the probe values come back to the host.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::clock::LOG;
use super::SphState;
use crate::case::{Case, Probe};
use crate::gpu::{Gpu, Kernel};

/// The ground's surface under each level gauge (dx/2 over its top static
/// wall particle), by name.
pub type Grounds = std::collections::HashMap<String, f64>;

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ProbeDef {
    pos: [f32; 4],
    kind: u32,
    axis: u32,
    largest: u32,
    /// Level gauges: wall particles up to this height are their ground.
    ground: f32,
    /// Runup: its bit in the `reached` marks, its list's first slot, the
    /// least water depth over wet ground.
    bit: u32,
    list: u32,
    film: f32,
    _pad: u32,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Params {
    inv_h: f32,
    norm: f32,
    support2: f32,
    dx: f32,
    inv_rho0: f32,
    gated: u32,
    probes: u32,
    ring: u32,
}

/// How the ranks' values of a probe make the probe's value.
#[derive(Debug, Clone, Copy)]
enum Combine {
    /// The value of the rank owning this cell layer (whose halo completes
    /// the probe's neighbourhood, so it reads what one rank would).
    Owner(u32),
    Max,
    Min,
    /// The ranks' own particles' contributions, added in rank order.
    Sum,
}

pub struct Probes {
    pub names: Vec<String>,
    combine: Vec<Combine>,
    kernel: Kernel,
    defs: wgpu::Buffer,
    /// Sampling now into row 0, and when the clock has a row due into the
    /// ring of `clock::LOG` rows.
    params: wgpu::Buffer,
    params_gated: wgpu::Buffer,
    values: wgpu::Buffer,
    /// Runup probes' scratch: a bit a probe per particle (joined to the
    /// region's lowest water) and a list of the region's fluid particles.
    reached: wgpu::Buffer,
    film_list: wgpu::Buffer,
    /// Added to each value on the host: the origin's coordinate for runup
    /// (plus dx/2: the ground over the top wall layer) and front (the kernel
    /// works relative to the domain origin), else 0.
    offsets: Vec<f32>,
    defs_host: Vec<ProbeDef>,
    /// The grid's origin, slowest axis and cell edge (a gauge's owner).
    origin: [f64; 3],
    slow: usize,
    edge: f64,
}

impl Probes {
    /// Device bytes a particle of `case` takes in the runup probes'
    /// scratch: its marks and a slot in each probe's list.
    pub fn bytes_per_particle(case: &Case) -> u64 {
        let runups = case.probe.iter().filter(|p| matches!(p, Probe::Runup { .. })).count() as u64;
        if runups == 0 {
            0
        } else {
            4 * (1 + runups)
        }
    }

    /// The case's probes (`[[probe]]`, transects expanded); `grounds` maps
    /// level gauges to the ground under them at the start (`run::sites`).
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState, grounds: &Grounds) -> Result<Self> {
        Self::of(gpu, case, state, case.probe.iter().flat_map(Probe::expand).collect(), grounds)
    }

    /// `probes` sampled on `case`'s particles. A level gauge missing from
    /// `grounds` takes the walls up to dx/2 over its `bottom` as ground.
    pub fn of(gpu: &Gpu, case: &Case, state: &SphState, probes: Vec<Probe>, grounds: &Grounds) -> Result<Self> {
        let dim = case.dimension();
        let origin = state.grid.origin;
        let v = case.dim - 1;
        let slow = state.grid.axis_order[0];
        let layer = |x: f64| ((x - origin[slow]) / state.grid.edge).floor().max(0.0) as u32;
        let mut combine = Vec::new();
        for p in &probes {
            combine.push(match p {
                Probe::Pressure { at, .. } | Probe::Velocity { at, .. } => Combine::Owner(layer(at[slow])),
                Probe::Discharge { .. } => Combine::Sum,
                Probe::Level { at, name, .. } => {
                    anyhow::ensure!(
                        slow != v || state.halo.is_none(),
                        "level probe `{name}` scans the vertical axis, along which this domain is cut into \
                         slices on several ranks: run it on one rank, or widen the domain so its longest \
                         axis is horizontal"
                    );
                    Combine::Owner(if slow == v { 0 } else { layer(at[slow]) })
                }
                Probe::Runup { .. } => Combine::Max,
                Probe::Levels { .. } => unreachable!("transects are expanded into level probes"),
                Probe::Front { toward, .. } => {
                    if toward == "+x" {
                        Combine::Max
                    } else {
                        Combine::Min
                    }
                }
            });
        }
        let runups = probes.iter().filter(|p| matches!(p, Probe::Runup { .. })).count();
        anyhow::ensure!(runups <= 32, "{runups} runup probes: at most 32 are sampled at once");
        let cap = state.set.capacity;
        let list_bytes = 4 * runups as u64 * cap as u64;
        anyhow::ensure!(
            list_bytes <= gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size),
            "{runups} runup probes over {cap} particles need {list_bytes} bytes of lists, past the device's \
             largest buffer: use fewer runup probes"
        );
        let mut runup = 0;
        let defs: Vec<ProbeDef> = probes
            .iter()
            .map(|p| {
                let (mut bit, mut list, mut film) = (0, 0, 0.0);
                let mut pos = [0f32; 4];
                let (mut axis, mut largest, mut ground) = (0, 0, 0.0);
                let region = |lo: &[f64], hi: &[f64], pos: &mut [f32; 4]| {
                    for a in 0..v {
                        pos[a] = (lo[a] - origin[a]) as f32;
                        pos[2 + a] = (hi[a] - origin[a]) as f32;
                    }
                };
                let kind = match p {
                    Probe::Pressure { at, .. } => {
                        for a in 0..case.dim {
                            pos[a] = (at[a] - origin[a]) as f32;
                        }
                        0
                    }
                    Probe::Velocity { at, axis: component, .. } => {
                        for a in 0..case.dim {
                            pos[a] = (at[a] - origin[a]) as f32;
                        }
                        axis = *component as u32;
                        3
                    }
                    Probe::Discharge { x, lo, hi, .. } => {
                        pos[0] = (x - origin[0]) as f32;
                        let (y0, y1) = if case.dim == 3 {
                            (lo.unwrap_or(case.domain.lo[1]), hi.unwrap_or(case.domain.hi[1]))
                        } else {
                            (0.0, 0.0)
                        };
                        pos[1] = (y0 - origin[1]) as f32;
                        pos[2] = (y1 - origin[1]) as f32;
                        4
                    }
                    Probe::Level { at, bottom, name, .. } => {
                        for a in 0..v {
                            pos[a] = (at[a] - origin[a]) as f32;
                        }
                        pos[3] = (bottom - origin[v]) as f32;
                        let surface = grounds.get(name).copied().unwrap_or(bottom + 0.5 * case.dx);
                        ground = (surface - origin[v]) as f32;
                        1
                    }
                    Probe::Runup { lo, hi, film: least, .. } => {
                        region(lo, hi, &mut pos);
                        (axis, largest) = (v as u32, 1);
                        (bit, list) = (1 << runup, runup * cap);
                        film = least.unwrap_or(0.25 * case.dx) as f32;
                        runup += 1;
                        5
                    }
                    Probe::Front { lo, hi, toward, .. } => {
                        region(lo, hi, &mut pos);
                        largest = (toward == "+x") as u32;
                        2
                    }
                    Probe::Levels { .. } => unreachable!("transects are expanded into level probes"),
                };
                ProbeDef { pos, kind, axis, largest, ground, bit, list, film, _pad: 0 }
            })
            .collect();
        let h = case.h();
        let params = Params {
            inv_h: (1.0 / h) as f32,
            norm: super::kernel_norm(dim, h) as f32,
            support2: (4.0 * h * h) as f32,
            dx: case.dx as f32,
            inv_rho0: (1.0 / case.physics.rho0) as f32,
            gated: 0,
            probes: probes.len() as u32,
            ring: LOG,
        };
        let offsets = probes
            .iter()
            .map(|p| match p {
                // The top wall layer lies half a spacing under the ground.
                Probe::Runup { .. } => (origin[v] + 0.5 * case.dx) as f32,
                Probe::Front { .. } => origin[0] as f32,
                // Heights above the bottom as elevations above the datum.
                Probe::Level { bottom, datum: Some(d), .. } => (bottom - d) as f32,
                _ => 0.0,
            })
            .collect();
        Ok(Self {
            combine,
            offsets,
            names: probes.iter().map(|p| p.name().to_string()).collect(),
            kernel: Kernel::new(gpu, "probes", "main", dim, 64, &[])?,
            defs: gpu.storage_init("probe definitions", &defs)?,
            params: gpu.params("probe params", &params),
            params_gated: gpu.params("probe params (clock)", &Params { gated: 1, ..params }),
            values: gpu.storage("probe values", LOG as u64 * defs.len() as u64 * 4)?,
            reached: gpu.storage("runup marks", 4 * if runups == 0 { 1 } else { cap.max(1) as u64 })?,
            film_list: gpu.storage("runup lists", list_bytes.max(4))?,
            defs_host: defs,
            origin,
            slow,
            edge: state.grid.edge,
        })
    }

    /// Moves level probe `k` to the horizontal position `at` (a gauge that
    /// follows a moving paddle).
    pub fn move_level(&mut self, gpu: &Gpu, k: usize, at: &[f64]) {
        let def = &mut self.defs_host[k];
        for (a, x) in at.iter().enumerate() {
            def.pos[a] = (x - self.origin[a]) as f32;
        }
        if let Combine::Owner(layer) = &mut self.combine[k] {
            if self.slow < at.len() {
                *layer = ((at[self.slow] - self.origin[self.slow]) / self.edge).floor().max(0.0) as u32;
            }
        }
        let size = std::mem::size_of::<ProbeDef>() as u64;
        gpu.queue.write_buffer(&self.defs, k as u64 * size, bytemuck::bytes_of(&self.defs_host[k]));
    }

    /// Records the probe kernel (one workgroup a probe) into `encoder`:
    /// every probe now, into row 0.
    pub fn record(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState) {
        self.record_with(gpu, encoder, state, &self.params);
    }

    /// As `record`, when the clock has a row due (after its `advance`), into
    /// that row of the ring.
    pub fn record_due(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState) {
        self.record_with(gpu, encoder, state, &self.params_gated);
    }

    fn record_with(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState, params: &wgpu::Buffer) {
        if self.names.is_empty() {
            return;
        }
        let b = &state.set.bufs;
        self.kernel.run_groups(
            gpu,
            encoder,
            &[
                ("grid_in", &state.grid.uniform),
                ("prm_in", params),
                ("probes", &self.defs),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("density", &b.density),
                ("pressure", &b.pressure),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("values", &self.values),
                ("count_in", &state.set.count),
                ("vel", &b.vel),
                ("clock", &state.clock.state),
                ("reached", &self.reached),
                ("film_list", &self.film_list),
            ],
            self.names.len() as u32,
        );
    }

    /// Samples every probe now (blocking read of one float per probe).
    pub fn sample(&self, gpu: &Gpu, state: &SphState) -> Result<Vec<f32>> {
        if self.names.is_empty() {
            return Ok(Vec::new());
        }
        let mut enc = gpu.encoder("probes");
        self.record(gpu, &mut enc, state);
        gpu.submit(enc);
        let values: Vec<f32> = gpu.read(&self.values, self.names.len())?;
        Ok(self.finish(state, vec![values]).remove(0))
    }

    /// Ring rows `rows` (indices the clock gave them), read back in one go.
    pub fn rows(&self, gpu: &Gpu, state: &SphState, rows: &[u32]) -> Result<Vec<Vec<f32>>> {
        let n = self.names.len();
        if n == 0 || rows.is_empty() {
            return Ok(vec![Vec::new(); rows.len()]);
        }
        let bytes = (n * 4) as u64;
        let ranges: Vec<_> = rows.iter().map(|&r| (&self.values, (r % LOG) as u64 * bytes, bytes)).collect();
        let values: Vec<f32> = bytemuck::pod_collect_to_vec(&gpu.read_ranges(&ranges)?);
        Ok(self.finish(state, values.chunks(n).map(<[f32]>::to_vec).collect()))
    }

    /// Rows of this rank's values made the probes' values: combined over the
    /// ranks, offsets added.
    fn finish(&self, state: &SphState, rows: Vec<Vec<f32>>) -> Vec<Vec<f32>> {
        let n = self.names.len();
        let rows = match &state.halo {
            None => rows,
            Some(h) => {
                let local: Vec<f64> = rows.iter().flatten().map(|&v| v as f64).collect();
                let all = h.comm.all_gather_f64(&local);
                let pick = |f: fn(f64, f64) -> f64, k: usize| {
                    all.iter().map(|v| v[k]).filter(|x| !x.is_nan()).reduce(f).unwrap_or(f64::NAN)
                };
                (0..rows.len())
                    .map(|r| {
                        (0..n)
                            .map(|p| {
                                let k = r * n + p;
                                (match self.combine[p] {
                                    Combine::Owner(l) => all[h.slices.owner(l)][k],
                                    Combine::Max => pick(f64::max, k),
                                    Combine::Min => pick(f64::min, k),
                                    Combine::Sum => all.iter().map(|v| v[k]).sum(),
                                }) as f32
                            })
                            .collect()
                    })
                    .collect()
            }
        };
        rows.into_iter().map(|row| row.iter().zip(&self.offsets).map(|(v, o)| v + o).collect()).collect()
    }
}
