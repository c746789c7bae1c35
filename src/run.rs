//! `wgsph run`: a case from its file to its outputs. Builds the particles,
//! advances the scheme, samples probes and writes snapshots at their own
//! intervals, and writes `summary.json` at the end, also when the run
//! diverges (then it stops with an error naming step, time and cause).
//! On several ranks each rank advances its slice; rank 0 writes the
//! probes, the frames (from the gathered particles), the `.pvtu`/`.pvd`
//! files over the ranks' `.vtu` pieces and the summary.
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::case::{build_with_pistons, Case, RenderOutput, Scheme as SchemeKind};
use crate::dist::halo::{Halo, HaloStats};
use crate::dist::{Comm, Solo};
use crate::gpu::{DeviceReport, Gpu};
use crate::io::{write_pvtu, write_vtu, ProbeCsv, Series};
use crate::particles::{bytes_per_particle, Field, HostParticles, Kind, FLAG_OUT};
use crate::render::{Camera, Frame, Renderer};
use crate::sph::clock::MAX_BATCH;
use crate::sph::isph::Isph;
use crate::sph::vms::Vms;
use crate::sph::wcsph::Wcsph;
use crate::sph::{domain, Damping, Diverged, Inundation, Pistons, Probes, Scheme, SphState};

#[derive(Debug, Clone, Serialize)]
pub struct Counts {
    pub fluid: usize,
    pub wall: usize,
    pub total: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub case: String,
    pub scheme: String,
    pub status: String,
    pub error: Option<String>,
    pub device: DeviceReport,
    pub dim: usize,
    pub particles: Counts,
    pub bytes_on_device: u64,
    pub steps: u64,
    pub sim_time: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    pub dt_min: f64,
    pub dt_max: f64,
    /// Submissions of steps whose clock was then read back: fewer than the
    /// steps when the scheme picks dt on the GPU.
    pub step_batches: u64,
    pub snapshots: usize,
    pub frames: usize,
    pub probe_samples: usize,
    pub out_of_domain: u32,
    /// The pressure solves of an implicit scheme: iterations (mean, max),
    /// the largest final residual, how many did not converge.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<serde_json::Value>,
    /// Per rank, on several ranks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranks: Option<Vec<RankReport>>,
    /// With `[output.inundation]`: map cells ever wet and the largest
    /// depth and speed over them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inundation: Option<InundationReport>,
    /// Host memory (Linux): resident bytes after the first step and at the
    /// end, and the peak. The first two stay level over a long run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub host_memory: Option<HostMemory>,
    /// With `validation = "hydrostatic"`: the final pressure against
    /// rho g (H - y).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hydrostatic: Option<crate::validate::HydrostaticFigures>,
}

#[derive(Debug, Clone, Serialize)]
pub struct HostMemory {
    pub after_first_step: u64,
    pub end: u64,
    pub peak: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct InundationReport {
    pub cells: usize,
    pub wet_cells: usize,
    pub max_depth: f64,
    pub max_speed: f64,
}

/// One rank's share of a run on several ranks.
#[derive(Debug, Clone, Serialize)]
pub struct RankReport {
    pub rank: usize,
    /// Cell layers (along the slice axis) at the end.
    pub layers: [u32; 2],
    /// Own particles at the end (halo copies not counted).
    pub particles: u64,
    pub capacity: u64,
    pub halo: HaloStats,
    /// Bytes sent per step (exchange and refreshes).
    pub bytes_per_step: f64,
}

/// Bytes per particle a run keeps on the device: two banks of state, the
/// sort's arrays, the scheme's transients.
pub fn device_bytes_per_particle(case: &Case) -> u64 {
    let dim = case.dimension();
    let scheme = match case.scheme {
        SchemeKind::Wcsph(_) => Wcsph::bytes_per_particle(dim),
        SchemeKind::Isph(ref i) => Isph::bytes_per_particle(dim, i),
        SchemeKind::Vms(_) => Vms::bytes_per_particle(dim),
    };
    2 * bytes_per_particle(dim) + 16 + scheme
}

/// The frame a case's `[output.render]` asks for at time `t`.
pub fn frame_for(case: &Case, spec: &RenderOutput, t: f64) -> Frame {
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    let camera = match (case.dim, &spec.camera) {
        (2, _) => Camera::Fit { lo: [lo[0], lo[1]], hi: [hi[0], hi[1]] },
        (_, Some(c)) => Camera::Perspective {
            position: [c.position[0], c.position[1], c.position[2]],
            target: [c.target[0], c.target[1], c.target[2]],
            fov_deg: c.fov,
        },
        _ => {
            let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
            let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
            Camera::Perspective {
                position: [c[0] + 0.3 * size, c[1] - 1.6 * size, c[2] + 0.9 * size],
                target: c,
                fov_deg: 40.0,
            }
        }
    };
    Frame {
        width: spec.width,
        height: spec.height,
        field: spec.field,
        colormap: spec.colormap,
        range: spec.range,
        camera,
        radius: 0.5 * case.dx,
        time: t,
    }
}

/// How `run_with` runs, beyond the case.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    pub progress: bool,
    /// Write this step's pressure system to `out/ppe/` (implicit schemes).
    pub dump_ppe: Option<u64>,
    /// The most steps recorded per submission (default `clock::MAX_BATCH`;
    /// 1 reads the clock back after every step).
    pub steps_per_submit: Option<u32>,
}

pub fn run(gpu: &Gpu, case: &Case, case_name: &str, out: &Path, progress: bool) -> Result<RunSummary> {
    run_with(gpu, case, case_name, out, RunOptions { progress, ..RunOptions::default() })
}

pub fn run_with(gpu: &Gpu, case: &Case, case_name: &str, out: &Path, opts: RunOptions) -> Result<RunSummary> {
    run_on(gpu, &Solo, case, case_name, out, opts)
}

/// What the halo copies need before output: every field a probe, a
/// snapshot or a frame reads.
const OUTPUT_FIELDS: [Field; 6] =
    [Field::PosHi, Field::PosLo, Field::Vel, Field::Density, Field::Pressure, Field::Kind];

/// `run_with` on this rank of `comm` (rank 0 writes the shared outputs).
pub fn run_on(
    gpu: &Gpu,
    comm: &dyn Comm,
    case: &Case,
    case_name: &str,
    out: &Path,
    opts: RunOptions,
) -> Result<RunSummary> {
    let progress = opts.progress && comm.rank() == 0;
    let root = comm.rank() == 0;
    let ranks = comm.size();
    let dim = case.dimension();
    let per = device_bytes_per_particle(case);
    // The largest single array is a vector array; it must fit one binding.
    let max_binding = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size);
    let max_particles = (max_binding / (dim.vec_words() as u64 * 4)).min(u32::MAX as u64 / 4);
    let (host, piston_ids) =
        build_with_pistons(case, max_particles * ranks as u64, per).with_context(|| format!("case {case_name}"))?;
    let fluid = host.kind.iter().filter(|&&k| k == Kind::Fluid as u32).count();
    let counts = Counts { fluid, wall: host.len() - fluid, total: host.len() };
    if root {
        tracing::info!(particles = host.len(), fluid, bytes = per * host.len() as u64, ranks, "particles built");
    }

    std::fs::create_dir_all(out.join("vtk"))
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    let mut state = if ranks == 1 {
        SphState::new(gpu, case, &host)?
    } else {
        let plan = crate::dist::plan::plan_for(case, &host, ranks)?;
        let capacity = plan.capacity();
        let need = per * capacity as u64;
        anyhow::ensure!(
            capacity as u64 <= max_particles,
            "rank {} would hold up to {capacity} particles ({need} bytes), more than this device binds: \
             run on more ranks",
            comm.rank()
        );
        if root {
            tracing::info!(capacity, bytes_per_rank = need, "slices:\n{}", plan.report());
        }
        let mine = plan.particles_of(&host, comm.rank());
        let halo = Halo::new(comm, plan.slices.clone(), domain(case), plan.align, &case.parallel);
        SphState::distributed(gpu, &mine, capacity, halo)?
    };
    let mut scheme: Box<dyn Scheme> = match case.scheme {
        SchemeKind::Wcsph(_) => Box::new(Wcsph::new(gpu, case, &state)?),
        SchemeKind::Isph(_) => Box::new(Isph::new(gpu, case, &state)?),
        SchemeKind::Vms(_) => Box::new(Vms::new(gpu, case, &state)?),
    };
    if let Some(step) = opts.dump_ppe {
        scheme.dump_system_at(step, &out.join("ppe"))?;
    }
    let probes = Probes::new(gpu, case, &state)?;
    let inundation = Inundation::new(gpu, case, &state)?;
    let damping = Damping::new(gpu, case, &state)?;
    let mut pistons = Pistons::new(gpu, case, &state, &piston_ids)?;
    let mut csv = if root { Some(ProbeCsv::create(&out.join("probes.csv"), &probes.names)?) } else { None };
    let mut series = Series::new(out.join("vtk").join("series.pvd"));
    let mut summary = RunSummary {
        case: case_name.to_string(),
        scheme: scheme.name().to_string(),
        status: "running".into(),
        error: None,
        device: gpu.report(),
        dim: case.dim,
        particles: counts.clone(),
        bytes_on_device: per * state.set.capacity as u64 * ranks as u64,
        steps: 0,
        sim_time: 0.0,
        wall_time_s: 0.0,
        particle_steps_per_s: 0.0,
        dt_min: f64::INFINITY,
        dt_max: 0.0,
        step_batches: 0,
        snapshots: 0,
        frames: 0,
        probe_samples: 0,
        out_of_domain: 0,
        solver: None,
        ranks: None,
        inundation: None,
        host_memory: None,
        hydrostatic: None,
    };
    let mut first_step_rss = None;
    drop(host);

    let snapshot = |state: &SphState, series: &mut Series, t: f64| -> Result<()> {
        let stem = format!("{:05}", series.len());
        let vtk = out.join("vtk");
        let mine = state.set.download_owned(gpu)?;
        if ranks == 1 {
            write_vtu(&vtk.join(format!("{stem}.vtu")), &mine, &case.output.fields, t)?;
            return series.push(t, format!("{stem}.vtu"));
        }
        write_vtu(&vtk.join(format!("{stem}_r{}.vtu", comm.rank())), &mine, &case.output.fields, t)?;
        // Every piece is on disk before the file naming them.
        comm.all_min(0.0);
        if root {
            let pieces: Vec<String> = (0..ranks).map(|r| format!("{stem}_r{r}.vtu")).collect();
            write_pvtu(&vtk.join(format!("{stem}.pvtu")), &pieces, &case.output.fields)?;
            series.push(t, format!("{stem}.pvtu"))?;
        } else {
            series.push_entry(t, format!("{stem}.pvtu"));
        }
        Ok(())
    };

    let renderer = match &case.output.render {
        Some(_) if root => {
            std::fs::create_dir_all(out.join("frames"))
                .with_context(|| format!("cannot create {}", out.join("frames").display()))?;
            Some(Renderer::new(gpu, dim, counts.total as u32)?)
        }
        _ => None,
    };
    // Frames: rank 0 draws every rank's particles (gathered on several ranks).
    let render = |state: &SphState, spec: &RenderOutput, k: usize, t: f64| -> Result<()> {
        let frame = frame_for(case, spec, t);
        let gathered;
        let set = if ranks == 1 {
            &state.set
        } else {
            let all = comm.gather_bytes(&state.set.download_owned(gpu)?.to_bytes());
            if !root {
                return Ok(());
            }
            let mut host = HostParticles::default();
            for bytes in &all {
                host.extend_from_bytes(bytes);
            }
            gathered = crate::particles::ParticleSet::upload(gpu, dim, state.set.origin, &host)?;
            &gathered
        };
        let img = renderer.as_ref().expect("rank 0 has a renderer with output.render").render(gpu, set, &frame)?;
        img.save_png(&out.join("frames").join(format!("{k:05}.png")))
    };
    let mut next_frame = case.output.render.as_ref().map(|_| 0.0);

    let end = case.time.end;
    let mut next_vtk = case.output.vtk_interval.map(|_| 0.0);
    let bar = if progress { ProgressBar::new(1000) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{bar:40} {percent:>3}% t={msg} eta {eta}").expect("valid template"));
    let started = Instant::now();
    let mut t = 0.0;
    // Times within eps count as reached (t accumulates rounding).
    let eps = 1e-9 * end;
    state.clock.schedule_probes(gpu, case.output.probe_interval, eps);
    // Steps go in batches when the scheme picks dt on the GPU and nothing
    // between two steps needs the host (a piston's path, the ranks' halos).
    let ceiling = scheme.dt_ceiling().filter(|_| ranks == 1 && pistons.is_none());
    let max_batch = opts.steps_per_submit.unwrap_or(MAX_BATCH).clamp(1, MAX_BATCH);
    let diverged = |steps: u64, t: f64, cause: &dyn std::fmt::Display| {
        anyhow::anyhow!(
            "run diverged at step {}, t = {t:.6} s: {cause}; the outputs written so far are kept in {}",
            steps + 1,
            out.display()
        )
    };
    let result = (|| -> Result<()> {
        // The clock at t = 0 with dt = 0: the first probe row.
        let mut enc = gpu.encoder("first probe row");
        state.clock.record_advance(gpu, &mut enc);
        if state.halo.is_some() {
            gpu.submit(enc);
            state.refresh(gpu, &OUTPUT_FIELDS)?;
            enc = gpu.encoder("first probe row");
        }
        probes.record_due(gpu, &mut enc, &state);
        gpu.submit(enc);
        loop {
            // What the GPU did since the last read: steps, probe rows, a stop.
            let tick = state.clock.read(gpu)?;
            let (t0, first) = (t, summary.steps);
            let mut after = Vec::with_capacity(tick.dts.len());
            for &dt in &tick.dts {
                let dt = dt as f64;
                t += dt;
                after.push(t);
                summary.steps += 1;
                summary.dt_min = summary.dt_min.min(dt);
                summary.dt_max = summary.dt_max.max(dt);
            }
            let indices: Vec<u32> = tick.rows.iter().map(|r| r.0).collect();
            for (&(_, step), values) in tick.rows.iter().zip(probes.rows(gpu, &state, &indices)?) {
                let at = if step as u64 == first { t0 } else { after[(step as u64 - first - 1) as usize] };
                if let Some(csv) = csv.as_mut() {
                    csv.row(at, &values)?;
                }
                summary.probe_samples += 1;
            }
            if first_step_rss.is_none() && summary.steps > 0 {
                first_step_rss = crate::host_memory::resident().map(|r| r.0);
            }
            if let Some(stop) = tick.stop {
                return Err(diverged(summary.steps, t, &scheme.stop_cause(stop)));
            }
            let rate = summary.steps as f64 / started.elapsed().as_secs_f64();
            bar.set_position((1000.0 * t / end) as u64);
            bar.set_message(format!("{t:.4} s  {rate:.0} steps/s"));
            let due = |next: Option<f64>| next.is_some_and(|n| t >= n - eps);
            if state.halo.is_some() && (due(next_vtk) || due(next_frame)) {
                state.refresh(gpu, &OUTPUT_FIELDS)?;
            }
            if let (Some(next), Some(every)) = (next_vtk, case.output.vtk_interval) {
                if t >= next - eps {
                    snapshot(&state, &mut series, t)?;
                    summary.snapshots += 1;
                    let mut n = next;
                    while n <= t + eps {
                        n += every;
                    }
                    next_vtk = Some(n);
                }
            }
            if let (Some(next), Some(spec)) = (next_frame, &case.output.render) {
                if t >= next - eps {
                    render(&state, spec, summary.frames, t)?;
                    summary.frames += 1;
                    let mut n = next;
                    while n <= t + eps {
                        n += spec.interval;
                    }
                    next_frame = Some(n);
                }
            }
            if t >= end - eps {
                return Ok(());
            }
            // As many steps as cannot reach the next snapshot, frame or the end.
            let batch = match ceiling {
                Some(c) => {
                    let next = [next_vtk, next_frame].into_iter().flatten().fold(end, f64::min);
                    (((next - eps - t) / c).floor() as u32).clamp(1, max_batch)
                }
                None => 1,
            };
            // Within a longer batch no step can reach the end: no limit.
            let limit = if batch == 1 { end - t } else { f64::INFINITY };
            let mut enc = gpu.encoder("steps");
            for _ in 0..batch {
                enc = scheme.record_step(gpu, enc, &mut state, limit).map_err(|e| match e.downcast::<Diverged>() {
                    Ok(d) => diverged(summary.steps, t, &d),
                    Err(e) => e,
                })?;
                if let Some(p) = &mut pistons {
                    gpu.submit(enc);
                    let dt = state.clock.now(gpu)?.dt as f64;
                    enc = gpu.encoder("piston");
                    p.advance(gpu, &mut enc, &state, t + dt)?;
                }
                if let Some(d) = &damping {
                    d.record(gpu, &mut enc, &state);
                }
                if let Some(m) = &inundation {
                    m.record(gpu, &mut enc, &state);
                }
                if state.halo.is_some() {
                    gpu.submit(enc);
                    if state.clock.now(gpu)?.due == 1 {
                        state.refresh(gpu, &OUTPUT_FIELDS)?;
                    }
                    enc = gpu.encoder("probes");
                }
                probes.record_due(gpu, &mut enc, &state);
            }
            gpu.submit(enc);
            summary.step_batches += 1;
        }
    })();
    bar.finish_and_clear();
    summary.sim_time = t;
    summary.wall_time_s = started.elapsed().as_secs_f64();
    summary.particle_steps_per_s =
        summary.steps as f64 * summary.particles.total as f64 / summary.wall_time_s.max(1e-9);
    let owned = state.set.download_owned(gpu);
    let out_here = owned.as_ref().map(|p| p.kind.iter().filter(|&&k| k & FLAG_OUT != 0).count() as u64).unwrap_or(0);
    summary.out_of_domain = comm.all_sum_u64(&[out_here])[0] as u32;
    if let Some(h) = &state.halo {
        let mine = owned.as_ref().map(|p| p.len() as u64).unwrap_or(0);
        let l = h.slices.layers(comm.rank());
        let st = h.stats();
        let row = [
            l.start as f64,
            l.end as f64,
            mine as f64,
            state.set.capacity as f64,
            st.exchanges as f64,
            st.refreshes as f64,
            st.bytes_sent as f64,
            st.comm_s,
            st.migrated_out as f64,
            st.rebalances as f64,
            st.reduce_s,
            st.reductions as f64,
        ];
        let steps = summary.steps.max(1) as f64;
        summary.ranks = Some(
            comm.all_gather_f64(&row)
                .iter()
                .enumerate()
                .map(|(rank, r)| RankReport {
                    rank,
                    layers: [r[0] as u32, r[1] as u32],
                    particles: r[2] as u64,
                    capacity: r[3] as u64,
                    halo: HaloStats {
                        exchanges: r[4] as u64,
                        refreshes: r[5] as u64,
                        bytes_sent: r[6] as u64,
                        comm_s: r[7],
                        migrated_out: r[8] as u64,
                        rebalances: r[9] as u64,
                        reduce_s: r[10],
                        reductions: r[11] as u64,
                    },
                    bytes_per_step: r[6] / steps,
                })
                .collect(),
        );
    }
    summary.solver = scheme.solver_report();
    summary.host_memory = first_step_rss.zip(crate::host_memory::resident()).map(|(first, (end, peak))| HostMemory {
        after_first_step: first,
        end,
        peak,
    });
    if case.validation.as_deref() == Some("hydrostatic") {
        let mut sums = match &owned {
            Ok(p) => crate::validate::hydrostatic_sums(case, p),
            Err(_) => [0.0; 4],
        };
        let max = comm.all_max(sums[2]);
        let total = comm.all_sum(&[sums[0], sums[1], sums[3]]);
        sums = [total[0], total[1], max, total[2]];
        summary.hydrostatic = Some(crate::validate::hydrostatic_figures(case, sums));
    }
    if let Some(m) = &inundation {
        let maps = m.maps(gpu, &state)?;
        let top = |v: &[f64]| v.iter().copied().filter(|x| x.is_finite()).fold(0.0, f64::max);
        summary.inundation = Some(InundationReport {
            cells: maps.nx * maps.ny,
            wet_cells: maps.wet(),
            max_depth: top(&maps.depth),
            max_speed: top(&maps.speed),
        });
        if root {
            crate::io::inundation::write_maps(&out.join("inundation"), &maps)?;
        }
    }
    match &result {
        Ok(()) => summary.status = "completed".into(),
        Err(e) => {
            summary.status = "failed".into();
            summary.error = Some(format!("{e:#}"));
        }
    }
    if root {
        std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", out.join("summary.json").display()))?;
    }
    result.map(|()| summary)
}
