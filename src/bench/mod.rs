//! Kernel throughput: the device's copy bandwidth as the baseline, then the
//! cell sort (with reorder) and summation density at 10^5 and 10^6
//! particles in 2D and 3D, each as time, particles/s, effective GB/s on the
//! bytes the kernel must move, and that as a % of the copy bandwidth.
//! Shared by `wgsph bench` and `cargo bench`.
mod copy;
mod lattice;
mod ranks;
mod solver;
mod step;
mod vms;

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use serde::Serialize;

pub use copy::CopyKernel;
pub use lattice::block_lattice;
pub use ranks::{ranks_table, RankRow};
pub use solver::{solver_table, Combo, SolverRow, COMBOS};
pub use step::{dam_break_case, wcsph_kernels, wcsph_step};
pub use vms::{vms_table, VmsRow};

use crate::gpu::{DeviceReport, Gpu, Profiler};
use crate::grid::{CellSort, Grid};
use crate::linalg::{Reducer, Reduction};
use crate::particles::{bytes_per_particle, Drift, ParticleSet};
use crate::render::{Camera, Colormap, Frame, RenderField, Renderer};
use crate::sph::SummationDensity;
use crate::Dim;

pub struct BenchOptions {
    /// Only benches whose name contains this.
    pub filter: Option<String>,
    pub sizes: Vec<u32>,
    pub repeats: usize,
    pub json: Option<PathBuf>,
    /// Particle counts of the solver table's 2D and 3D dam breaks.
    pub solver_sizes: Vec<usize>,
    pub solver_sizes_3d: Vec<usize>,
    /// Rank counts of the rank table (run only when the filter names it).
    pub ranks: Vec<usize>,
    /// Spacings and steps of the VMS table (run only for `--filter vms`).
    pub vms_spacings: Vec<f64>,
    pub vms_steps: u32,
    /// Where the solver table writes its systems (Matrix Market), if anywhere.
    pub dump_systems: Option<PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            filter: None,
            sizes: vec![100_000, 1_000_000],
            repeats: 10,
            json: None,
            solver_sizes: vec![1_000, 4_000, 10_000, 24_000],
            solver_sizes_3d: vec![20_000],
            ranks: vec![1, 2, 4],
            vms_spacings: vec![0.01, 0.0075, 0.005],
            vms_steps: 20,
            dump_systems: None,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub name: String,
    pub dim: usize,
    pub n: u64,
    pub median_ms: f64,
    pub particles_per_s: f64,
    pub bytes: u64,
    pub gb_per_s: f64,
    pub pct_of_copy: f64,
    /// Compute dispatches per step (whole-step rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dispatches: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub device: DeviceReport,
    pub timing: String,
    pub git_revision: String,
    /// Driver buffer copy, the 100 % of `pct_of_copy`.
    pub copy_gb_per_s: f64,
    pub rows: Vec<Row>,
    /// Iterations and times of the pressure solves of ISPH dam breaks.
    pub solvers: Vec<SolverRow>,
    /// Step time split over rank counts (`--filter ranks`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ranks: Vec<RankRow>,
    /// The VMS solve per spacing and preconditioner (`--filter vms`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub vms: Vec<VmsRow>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Median seconds of `repeats` runs of `record`, after one warm-up.
fn time(gpu: &Gpu, prof: &Profiler, repeats: usize, mut record: impl FnMut(&mut wgpu::CommandEncoder)) -> Result<f64> {
    prof.time(gpu, &mut record)?;
    let samples = (0..repeats.max(1)).map(|_| prof.time(gpu, &mut record)).collect::<Result<Vec<_>>>()?;
    Ok(median(samples))
}

/// Median seconds of each marked stage over `repeats` runs, and of the total.
pub(crate) type MarkedRecord<'a> =
    dyn FnMut(&mut wgpu::CommandEncoder, &mut dyn FnMut(&mut wgpu::CommandEncoder, &'static str)) + 'a;

fn time_stages(
    gpu: &Gpu,
    prof: &Profiler,
    repeats: usize,
    record: &mut MarkedRecord,
) -> Result<(f64, Vec<(&'static str, f64)>)> {
    prof.time_stages(gpu, &mut *record)?;
    let runs = (0..repeats.max(1)).map(|_| prof.time_stages(gpu, &mut *record)).collect::<Result<Vec<_>>>()?;
    let total = median(runs.iter().map(|r| r.iter().map(|(_, t)| t).sum()).collect());
    let stages = (0..runs[0].len())
        .map(|k| (runs[0][k].0, median(runs.iter().map(|r| r[k].1).collect())))
        .filter(|(l, _)| *l != "end")
        .collect();
    Ok((total, stages))
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// Copy bandwidth (read + write bytes per second) of the driver's buffer
/// copy, the baseline, and of a compute kernel that only copies.
fn copy_bandwidth(gpu: &Gpu, prof: &Profiler, repeats: usize) -> Result<(f64, f64)> {
    let bytes = (256u64 << 20).min(gpu.limits.max_storage_buffer_binding_size).min(gpu.limits.max_buffer_size) & !255;
    let a = gpu.storage("copy src", bytes)?;
    let b = gpu.storage("copy dst", bytes)?;
    let t = time(gpu, prof, repeats, |enc| enc.copy_buffer_to_buffer(&a, 0, &b, 0, bytes))?;
    let kernel = CopyKernel::new(gpu, (bytes / 16) as u32)?;
    let tk = time(gpu, prof, repeats, |enc| kernel.record(gpu, enc, &a, &b))?;
    Ok((2.0 * bytes as f64 / t, 2.0 * bytes as f64 / tk))
}

pub fn run(gpu: &Gpu, opts: &BenchOptions) -> Result<Report> {
    let prof = Profiler::new(gpu);
    let wanted = |name: &str| opts.filter.as_ref().is_none_or(|f| name.contains(f.as_str()));
    let (copy, kernel_copy) = copy_bandwidth(gpu, &prof, opts.repeats)?;
    let baseline = |name: &str, bw: f64| Row {
        name: name.into(),
        dim: 0,
        n: 0,
        median_ms: f64::NAN,
        particles_per_s: f64::NAN,
        bytes: 0,
        gb_per_s: bw / 1e9,
        pct_of_copy: 100.0 * bw / copy,
        dispatches: None,
    };
    let mut rows = vec![baseline("copy", copy), baseline("copy kernel", kernel_copy)];
    let row = |name: &str, dim: Dim, n: u32, secs: f64, bytes: u64| Row {
        name: name.into(),
        dim: dim.n(),
        n: n as u64,
        median_ms: secs * 1e3,
        particles_per_s: n as f64 / secs,
        bytes,
        gb_per_s: bytes as f64 / secs / 1e9,
        pct_of_copy: 100.0 * bytes as f64 / secs / copy,
        dispatches: None,
    };
    for dim in [Dim::Two, Dim::Three] {
        for &n in &opts.sizes {
            if !["sort", "density", "drift", "reduce"].iter().any(|k| wanted(k)) {
                continue;
            }
            let case = block_lattice(dim, n as usize, 1.3);
            let grid = Grid::new(gpu, dim, case.lo, case.hi, 2.0 * case.h)?;
            let mut set = ParticleSet::upload(gpu, dim, case.lo, &case.particles)?;
            let n = set.n;
            let sort = CellSort::new(gpu, dim, &grid, n)?;
            let density = SummationDensity::new(gpu, dim, &grid, case.h)?;
            // Start from a sorted set: the steady state of a run, where particles
            // move little between sorts.
            let mut enc = gpu.encoder("bench setup");
            sort.record(gpu, &mut enc, &grid, &mut set);
            gpu.submit(enc);
            gpu.wait()?;
            if wanted("sort") {
                let (t, stages) = time_stages(gpu, &prof, opts.repeats, &mut |enc, mark| {
                    sort.record_marked(gpu, enc, &grid, &mut set, mark)
                })?;
                // Every persistent array read once and written once.
                let state = bytes_per_particle(dim);
                rows.push(row("sort+reorder", dim, n, t, 2 * state * n as u64));
                // What each stage must move per particle (cell arrays per cell).
                let vec = dim.vec_words() as u64 * 4;
                let cells = grid.cell_start_len() as u64;
                for (stage, secs) in stages {
                    let bytes = match stage {
                        "keys" => (2 * vec + 16) * n as u64,
                        "scan" => 16 * cells,
                        "scatter" => 20 * n as u64,
                        "rank" => 24 * n as u64,
                        _ => (2 * state + 32) * n as u64,
                    };
                    rows.push(row(&format!("  sort: {stage}"), dim, n, secs, bytes));
                }
            }
            if wanted("drift") {
                let drift = Drift::new(gpu, dim)?;
                drift.set_dt(gpu, 0.0);
                let t = time(gpu, &prof, opts.repeats, |enc| drift.record(gpu, enc, &set, 1))?;
                // vel and both position words read, positions written.
                rows.push(row("drift", dim, n, t, 5 * dim.vec_words() as u64 * 4 * n as u64));
            }
            if wanted("reduce") {
                let reducer = Reducer::new(gpu, n)?;
                let t = time(gpu, &prof, opts.repeats, |enc| {
                    reducer.record(gpu, enc, Reduction::Sum, &set.bufs.density, None)
                })?;
                rows.push(row("reduce (sum)", dim, n, t, 4 * n as u64));
            }
            if wanted("density") {
                let t = time(gpu, &prof, opts.repeats, |enc| density.record(gpu, enc, &grid, sort.cell_start(), &set))?;
                // Positions (hi, lo), mass and kind read; density written.
                let per = 2 * dim.vec_words() as u64 * 4 + 3 * 4;
                rows.push(row("density", dim, n, t, per * n as u64));
            }
        }
    }
    for dim in [Dim::Two, Dim::Three] {
        for &n in &opts.sizes {
            if wanted("wcsph") {
                let (n, stages) = wcsph_kernels(gpu, &prof, dim, n as usize, opts.repeats)?;
                let vec = dim.vec_words() as u64 * 4;
                for (stage, secs) in stages {
                    // What each kernel must read and write per particle.
                    let bytes = match stage {
                        "walls" => 2 * vec + 12,
                        "forces" => 4 * vec + 24,
                        "predict" => 8 * vec + 24,
                        "correct" => 7 * vec + 20,
                        // A probe touches only its neighbourhood: no per-particle bytes.
                        _ => 0,
                    } * n as u64;
                    rows.push(row(&format!("wcsph: {stage}"), dim, n, secs, bytes));
                }
            }
            if wanted("wcsph step") {
                let (n, t, dispatches) = wcsph_step(gpu, dim, n as usize, opts.repeats.min(5))?;
                // A whole step is compute-bound: no bytes figure.
                rows.push(Row {
                    bytes: 0,
                    gb_per_s: f64::NAN,
                    pct_of_copy: f64::NAN,
                    dispatches: Some(dispatches),
                    ..row("wcsph step", dim, n, t, 0)
                });
            }
        }
    }
    // Frames last: on lavapipe, timestamps written after a render pass no
    // longer bracket later compute work, so every timestamped row comes first.
    for dim in [Dim::Two, Dim::Three] {
        for &n in &opts.sizes {
            if !wanted("render") {
                continue;
            }
            let case = block_lattice(dim, n as usize, 1.3);
            let set = ParticleSet::upload(gpu, dim, case.lo, &case.particles)?;
            let n = set.n;
            let renderer = Renderer::new(gpu, dim, n)?;
            let camera = match dim {
                Dim::Two => Camera::Fit { lo: [case.lo[0], case.lo[1]], hi: [case.hi[0], case.hi[1]] },
                Dim::Three => {
                    let c = [0, 1, 2].map(|a| 0.5 * (case.lo[a] + case.hi[a]));
                    let s = case.hi[0] - case.lo[0];
                    Camera::Perspective { position: [c[0], c[1] - 1.5 * s, c[2] + 0.5 * s], target: c, fov_deg: 40.0 }
                }
            };
            let frame = Frame {
                width: 1280,
                height: 720,
                field: RenderField::Density,
                colormap: Colormap::Viridis,
                range: None,
                camera,
                radius: 0.5 * case.dx,
                time: 0.0,
            };
            renderer.render(gpu, &set, &frame)?;
            let mut samples = Vec::new();
            for _ in 0..opts.repeats.clamp(1, 5) {
                let t0 = std::time::Instant::now();
                renderer.render(gpu, &set, &frame)?;
                samples.push(t0.elapsed().as_secs_f64());
            }
            rows.push(Row {
                bytes: 0,
                gb_per_s: f64::NAN,
                pct_of_copy: f64::NAN,
                ..row("render 1280x720", dim, n, median(samples), 0)
            });
        }
    }
    let solvers = if wanted("solver") {
        solver_table(gpu, &opts.solver_sizes, &opts.solver_sizes_3d, 1e-6, opts.dump_systems.as_deref())?
    } else {
        Vec::new()
    };
    // Launches of its own (several processes): only when asked for by name.
    let ranks = match opts.filter.as_deref() {
        Some(f) if "ranks".contains(f) => ranks_table(&opts.ranks, &std::env::temp_dir().join("wgsph-bench-ranks"))?,
        _ => Vec::new(),
    };
    let vms = match opts.filter.as_deref() {
        Some("vms") => {
            vms_table(gpu, &opts.vms_spacings, opts.vms_steps, &std::env::temp_dir().join("wgsph-bench-vms"))?
        }
        _ => Vec::new(),
    };
    let report = Report {
        device: gpu.report(),
        timing: prof.method().into(),
        git_revision: git_revision(),
        copy_gb_per_s: copy / 1e9,
        rows,
        solvers,
        ranks,
        vms,
    };
    if let Some(path) = &opts.json {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}

/// The report as a Markdown table (what `benches/RESULTS.md` keeps).
pub fn table(report: &Report) -> String {
    let d = &report.device;
    let mut s = format!(
        "Device: {} ({}, {}, driver {} {}), timing by {}, revision {}\n\n",
        d.name, d.backend, d.device_type, d.driver, d.driver_info, report.timing, report.git_revision
    );
    s.push_str("| kernel | dim | N | median ms | particles/s | bytes moved | GB/s | % of copy |\n");
    s.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in &report.rows {
        if r.n == 0 {
            s.push_str(&format!("| {} | – | – | – | – | – | {:.2} | {:.1} |\n", r.name, r.gb_per_s, r.pct_of_copy));
        } else if r.name.starts_with("render") {
            s.push_str(&format!(
                "| {} | {}D | {} | {:.3} | {:.2} frames/s (incl. readback) | – | – | – |\n",
                r.name,
                r.dim,
                r.n,
                r.median_ms,
                1e3 / r.median_ms
            ));
        } else if r.name == "wcsph step" {
            s.push_str(&format!(
                "| {} | {}D | {} | {:.3} | {:.3e} particle-steps/s, {:.0} dispatches a step | – | – | – |\n",
                r.name,
                r.dim,
                r.n,
                r.median_ms,
                r.particles_per_s,
                r.dispatches.unwrap_or(f64::NAN)
            ));
        } else if r.bytes == 0 {
            s.push_str(&format!("| {} | {}D | {} | {:.3} | – | – | – | – |\n", r.name, r.dim, r.n, r.median_ms));
        } else {
            s.push_str(&format!(
                "| {} | {}D | {} | {:.3} | {:.3e} | {} | {:.2} | {:.1} |\n",
                r.name, r.dim, r.n, r.median_ms, r.particles_per_s, r.bytes, r.gb_per_s, r.pct_of_copy
            ));
        }
    }
    if !report.solvers.is_empty() {
        s.push_str(
            "\n| dim | dx | particles | Laplacian | solver | preconditioner | cycle | transfer | check every | iterations | true residual | converged | ms | apply ms | M⁻¹ ms |\n",
        );
        s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &report.solvers {
            s.push_str(&format!(
                "| {}D | {:.4} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2e} | {} | {:.1} | {:.2} | {:.2} |\n",
                r.dim,
                r.dx,
                r.particles,
                r.laplacian,
                r.solver,
                r.preconditioner,
                r.cycle,
                r.transfer,
                r.check_every,
                r.iterations,
                r.true_residual,
                r.converged,
                r.ms,
                r.apply_ms,
                r.precondition_ms
            ));
        }
    }
    if !report.ranks.is_empty() {
        s.push_str(
            "\n| case | ranks | particles | steps | ms/step | halo ms | reductions ms | compute ms | bytes/step | iterations \
             | MG exchanges/apply | MG bytes sent/apply | MG bytes received/apply |\n",
        );
        s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &report.ranks {
            let cells = r.cells.as_ref().map_or("– | – | –".into(), |c| {
                format!("{:.1} | {:.0} | {:.0}", c.exchanges, c.bytes_sent, c.bytes_received)
            });
            s.push_str(&format!(
                "| {} | {}{} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} | {} | {cells} |\n",
                r.case,
                r.ranks,
                if r.oversubscribed { " (oversubscribed)" } else { "" },
                r.particles,
                r.steps,
                r.step_ms,
                r.halo_ms,
                r.reduce_ms,
                r.compute_ms,
                r.bytes_per_step,
                r.iterations_mean.map_or("–".into(), |m| format!("{m:.2}")),
            ));
        }
    }
    if !report.vms.is_empty() {
        s.push_str("\n| VMS constriction dx | particles | preconditioner | steps | ms/step | iterations mean | max | unconverged | RSE |\n");
        s.push_str("|---|---|---|---|---|---|---|---|---|\n");
        for r in &report.vms {
            s.push_str(&format!(
                "| {} | {} | {} | {}{} | {:.1} | {:.2} | {} | {} | {:.4} % |\n",
                r.dx,
                r.particles,
                r.preconditioner,
                r.steps,
                if r.failed.is_some() { " (diverged)" } else { "" },
                r.step_ms,
                r.iterations_mean,
                r.iterations_max,
                r.unconverged,
                100.0 * r.rse
            ));
        }
    }
    s
}
