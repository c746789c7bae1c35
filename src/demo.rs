//! The foundation's main job: a water block in a tank of wall particles,
//! sorted into background cells and given summation density on the GPU,
//! with neighbour statistics printed and written to `summary.json`.
use std::io::Write as _;
use std::path::Path;

use anyhow::{bail, ensure, Context as _, Result};
use serde::{Deserialize, Serialize};

use crate::gpu::{DeviceReport, Gpu, Profiler};
use crate::grid::{CellSort, Grid};
use crate::particles::{bytes_per_particle, HostParticles, Kind, ParticleSet};
use crate::sph::SummationDensity;
use crate::Dim;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoCase {
    pub dim: usize,
    pub dx: f64,
    pub h_ratio: f64,
    pub rho0: f64,
    pub wall_layers: u32,
    pub tank: BoxSpec,
    pub fluid: BoxSpec,
}

impl DemoCase {
    fn validate(&self) -> Result<Dim> {
        let dim = Dim::from_n(self.dim).with_context(|| format!("`dim` must be 2 or 3, got {}", self.dim))?;
        for (name, v) in [("dx", self.dx), ("h_ratio", self.h_ratio), ("rho0", self.rho0)] {
            ensure!(v.is_finite() && v > 0.0, "`{name}` must be positive, got {v}");
        }
        ensure!(self.wall_layers >= 1, "`wall_layers` must be at least 1");
        for (name, b) in [("tank", &self.tank), ("fluid", &self.fluid)] {
            ensure!(
                b.lo.len() == self.dim && b.hi.len() == self.dim,
                "`{name}.lo` and `{name}.hi` need {} coordinates each",
                self.dim
            );
            for a in 0..self.dim {
                ensure!(b.hi[a] > b.lo[a], "`{name}`: hi[{a}] = {} must exceed lo[{a}] = {}", b.hi[a], b.lo[a]);
            }
        }
        for a in 0..self.dim {
            if self.fluid.lo[a] < self.tank.lo[a] || self.fluid.hi[a] > self.tank.hi[a] {
                bail!("`fluid` lies outside `tank` along axis {a}: move it inside the tank walls");
            }
        }
        Ok(dim)
    }

    fn get(v: &[f64], a: usize) -> f64 {
        v.get(a).copied().unwrap_or(0.0)
    }

    /// Fluid on a lattice inside `fluid`; `wall_layers` of wall particles
    /// below and beside the tank (no lid; the last axis is vertical).
    fn particles(&self, dim: Dim) -> (HostParticles, [f64; 3], [f64; 3]) {
        let d = dim.n();
        let band = self.wall_layers as f64 * self.dx;
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        let mut n = [1usize; 3];
        for a in 0..d {
            lo[a] = Self::get(&self.tank.lo, a) - band;
            hi[a] = Self::get(&self.tank.hi, a) + band;
            n[a] = ((hi[a] - lo[a]) / self.dx).round() as usize;
        }
        let mass = (self.rho0 * self.dx.powi(d as i32)) as f32;
        let rho = self.rho0 as f32;
        let mut host = HostParticles::default();
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    let mut p = [0.0; 3];
                    for (a, idx) in [i, j, k].into_iter().enumerate().take(d) {
                        p[a] = lo[a] + (idx as f64 + 0.5) * self.dx;
                    }
                    let inside = |b: &BoxSpec| (0..d).all(|a| p[a] > b.lo[a] && p[a] < b.hi[a]);
                    if inside(&self.tank) {
                        if inside(&self.fluid) {
                            host.push(p, [0.0; 3], rho, mass, Kind::Fluid);
                        }
                    } else if p[d - 1] < self.tank.hi[d - 1] {
                        host.push(p, [0.0; 3], rho, mass, Kind::Wall);
                    }
                }
            }
        }
        (host, lo, hi)
    }

    /// Fluid particles whose support lies in fluid or walls only.
    fn interior(&self, d: usize, p: &[f64; 3], support: f64) -> bool {
        (0..d).all(|a| {
            let lo_ok = self.fluid.lo[a] <= self.tank.lo[a] || p[a] - support >= self.fluid.lo[a];
            let hi_ok = self.fluid.hi[a] >= self.tank.hi[a] || p[a] + support <= self.fluid.hi[a];
            lo_ok && hi_ok
        })
    }
}

#[derive(Debug, Serialize)]
pub struct Stats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

impl Stats {
    fn of(v: impl Iterator<Item = f64>) -> Self {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for x in v {
            min = min.min(x);
            max = max.max(x);
            sum += x;
            n += 1;
        }
        Self { min, mean: if n > 0 { sum / n as f64 } else { f64::NAN }, max }
    }
}

#[derive(Debug, Serialize)]
pub struct DemoSummary {
    pub device: DeviceReport,
    pub dim: usize,
    pub particles: u32,
    pub fluid: usize,
    pub wall: usize,
    pub bytes_on_device: u64,
    pub grid_dims: [u32; 3],
    pub cells: u32,
    pub occupied_cells: usize,
    pub particles_per_occupied_cell: Stats,
    pub neighbours_per_fluid_particle: Stats,
    pub fluid_density: Stats,
    pub interior_particles: usize,
    pub interior_density_max_rel_error: f64,
    pub out_of_domain: u32,
    pub sort_ms: f64,
    pub density_ms: f64,
    pub timing: String,
}

/// Runs the demo case at `path` and writes `summary.json` and
/// `particles.csv` to `out`.
pub fn run(gpu: &Gpu, path: &Path, sets: &[String], out: &Path) -> Result<DemoSummary> {
    let case: DemoCase = crate::case::load(path, sets)?;
    let dim = case.validate().with_context(|| format!("case file {}", path.display()))?;
    let (host, lo, hi) = case.particles(dim);
    let need = 2 * bytes_per_particle(dim) * host.len() as u64;
    tracing::info!(particles = host.len(), bytes = need, "particles built");
    let h = case.h_ratio * case.dx;
    let grid = Grid::new(gpu, dim, lo, hi, 2.0 * h)?;
    let mut set = ParticleSet::upload(gpu, dim, lo, &host)?;
    let sort = CellSort::new(gpu, dim, &grid, set.n)?;
    let density = SummationDensity::new(gpu, dim, &grid, h)?;

    let prof = Profiler::new(gpu);
    // The first sort orders the freshly built set; time the second, the
    // steady state of a run, and density after a warm-up.
    prof.time(gpu, |enc| sort.record(gpu, enc, &grid, &mut set))?;
    prof.time(gpu, |enc| density.record(gpu, enc, &grid, sort.cell_start(), &set))?;
    let sort_s = prof.time(gpu, |enc| sort.record(gpu, enc, &grid, &mut set))?;
    let density_s = prof.time(gpu, |enc| density.record(gpu, enc, &grid, sort.cell_start(), &set))?;
    let sorted = set.download(gpu)?;
    let cell_start: Vec<u32> = gpu.read(sort.cell_start(), grid.cell_start_len())?;
    let out_of_domain = sort.out_count(gpu)?;

    // Neighbour counts from the GPU's cell ranges (host-side statistics).
    let d = dim.n();
    let support2 = 4.0 * h * h;
    let cell_of = |p: &[f64; 3]| -> [i64; 3] {
        let mut c = [0i64; 3];
        for a in 0..d {
            c[a] = ((p[a] - lo[a]) / grid.edge).floor() as i64;
        }
        c
    };
    let key = |c: [i64; 3]| -> Option<usize> {
        let mut k = 0u64;
        for (a, &ca) in c.iter().enumerate().take(d) {
            if ca < 0 || ca >= grid.dims[a] as i64 {
                return None;
            }
            k += ca as u64 * grid.params.strides[a] as u64;
        }
        Some(k as usize)
    };
    let fluid: Vec<usize> = (0..sorted.len()).filter(|&i| sorted.kind[i] == Kind::Fluid as u32).collect();
    let span = |a: usize| if a < d { -1..=1i64 } else { 0..=0 };
    let neighbours: Vec<usize> = fluid
        .iter()
        .map(|&i| {
            let c = cell_of(&sorted.pos[i]);
            let mut count = 0;
            for ox in span(0) {
                for oy in span(1) {
                    for oz in span(2) {
                        if let Some(k) = key([c[0] + ox, c[1] + oy, c[2] + oz]) {
                            for j in cell_start[k] as usize..cell_start[k + 1] as usize {
                                let r2: f64 = (0..d).map(|a| (sorted.pos[i][a] - sorted.pos[j][a]).powi(2)).sum();
                                count += usize::from(r2 < support2 && j != i);
                            }
                        }
                    }
                }
            }
            count
        })
        .collect();
    let occupancy: Vec<f64> =
        cell_start[..grid.n_cells as usize + 1].windows(2).map(|w| (w[1] - w[0]) as f64).filter(|&c| c > 0.0).collect();
    let interior: Vec<usize> = fluid.iter().copied().filter(|&i| case.interior(d, &sorted.pos[i], 2.0 * h)).collect();
    let interior_err = interior.iter().map(|&i| (sorted.density[i] as f64 / case.rho0 - 1.0).abs()).fold(0.0, f64::max);

    let summary = DemoSummary {
        device: gpu.report(),
        dim: d,
        particles: set.n,
        fluid: fluid.len(),
        wall: sorted.len() - fluid.len(),
        bytes_on_device: need,
        grid_dims: grid.dims,
        cells: grid.n_cells,
        occupied_cells: occupancy.len(),
        particles_per_occupied_cell: Stats::of(occupancy.iter().copied()),
        neighbours_per_fluid_particle: Stats::of(neighbours.iter().map(|&n| n as f64)),
        fluid_density: Stats::of(fluid.iter().map(|&i| sorted.density[i] as f64)),
        interior_particles: interior.len(),
        interior_density_max_rel_error: interior_err,
        out_of_domain,
        sort_ms: sort_s * 1e3,
        density_ms: density_s * 1e3,
        timing: prof.method().into(),
    };

    std::fs::create_dir_all(out).with_context(|| format!("cannot create output folder {}", out.display()))?;
    crate::io::atomic::write(&out.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    write_csv(&out.join("particles.csv"), d, &sorted, &fluid, &neighbours)?;
    Ok(summary)
}

fn write_csv(path: &Path, d: usize, p: &HostParticles, fluid: &[usize], neighbours: &[usize]) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let axes = ["x", "y", "z"];
    writeln!(w, "{},kind,id,density,neighbours", axes[..d].join(","))?;
    let mut count = vec![None; p.len()];
    for (&i, &n) in fluid.iter().zip(neighbours) {
        count[i] = Some(n);
    }
    for (i, n) in count.iter().enumerate() {
        let coords: Vec<String> = (0..d).map(|a| format!("{:.6}", p.pos[i][a])).collect();
        let n = n.map(|n| n.to_string()).unwrap_or_default();
        writeln!(w, "{},{},{},{},{}", coords.join(","), p.kind[i], p.id[i], p.density[i], n)?;
    }
    w.flush()?;
    Ok(())
}
