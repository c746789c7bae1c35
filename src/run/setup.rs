//! A run's start: the case's particles on the device (split over the ranks
//! when there are several), the scheme, probes, wave makers, absorbing
//! layers, inundation maps and the output files.
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result};
use indicatif::{ProgressBar, ProgressStyle};

use super::checkpoint::{self, Resume};
use super::outputs::Outputs;
use super::summary::{Counts, RunSummary};
use super::{device_bytes_per_particle, Run, RunOptions};
use crate::case::{build_with_pistons, Built, Case, Scheme as SchemeKind};
use crate::gpu::Gpu;
use crate::particles::{HostParticles, Kind};
use crate::ranks::halo::Halo;
use crate::ranks::{Comm, Slices};
use crate::sph::isph::Isph;
use crate::sph::vms::Vms;
use crate::sph::wcsph::Wcsph;
use crate::sph::{domain, Damping, Inundation, Pistons, Probes, Scheme, SphState};

impl<'a> Run<'a> {
    pub(super) fn new(
        gpu: &'a Gpu,
        comm: &'a dyn Comm,
        case: &'a Case,
        case_name: &str,
        out: &'a Path,
        opts: RunOptions,
    ) -> Result<Self> {
        let ranks = comm.size();
        comm.set_timeout(std::time::Duration::from_secs_f64(case.parallel.collective_timeout));
        let resume = opts.restart.as_ref().map(|r| checkpoint::load(r, out, comm, case)).transpose()?;
        let claimed = match () {
            _ if comm.rank() != 0 || resume.is_some() => Ok(()),
            _ => super::outputs::claim(out, opts.overwrite),
        };
        if comm.all_sum_u64(&[claimed.is_err() as u64])[0] > 0 {
            return Err(claimed.err().unwrap_or_else(|| anyhow::anyhow!("rank 0 could not claim {}", out.display())));
        }
        let per = device_bytes_per_particle(case);
        // The largest single array is a vector array; it must fit one binding.
        let max_binding = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size);
        let max_particles = (max_binding / (case.dimension().vec_words() as u64 * 4)).min(u32::MAX as u64 / 4);
        let Built { host, pistons: piston_ids, dropped } =
            build_with_pistons(case, max_particles * ranks as u64, per).with_context(|| format!("case {case_name}"))?;
        let sites = super::sites::sites(case, &host, &piston_ids);
        // A trial's (`wgsph check`) are the check's to report.
        if comm.rank() == 0 && opts.max_steps.is_none() {
            for d in &dropped {
                tracing::warn!("{}", d.message(case.dim, case.dx));
            }
            for w in case.thin_walls() {
                tracing::warn!("{w}");
            }
            super::sites::log(&sites);
        }
        let built = checkpoint::built(&host);
        let centre0 = super::hydrostatic::fluid_centre(case.dim, &host);
        if let Some(r) = &resume {
            r.check_built(&host)?;
        }
        let fluid = host.kind.iter().filter(|&&k| k == Kind::Fluid as u32).count();
        let counts = Counts { fluid, wall: host.len() - fluid, total: host.len() };
        if comm.rank() == 0 {
            tracing::info!(particles = host.len(), fluid, bytes = per * host.len() as u64, ranks, "particles built");
        }
        std::fs::create_dir_all(out.join("vtk"))
            .with_context(|| format!("cannot create output folder {}", out.display()))?;
        let mut state = state_on(gpu, comm, case, &host, per, max_particles, resume.as_ref())?;
        drop(host);
        if let Some(r) = &resume {
            checkpoint::restore_particles(&mut state, gpu, r)?;
        }
        let mut scheme: Box<dyn Scheme> = match case.scheme {
            SchemeKind::Wcsph(_) => Box::new(Wcsph::new(gpu, case, &state)?),
            SchemeKind::Isph(_) => Box::new(Isph::new(gpu, case, &state)?),
            SchemeKind::Vms(_) => Box::new(Vms::new(gpu, case, &state)?),
        };
        if let Some(step) = opts.dump_ppe {
            scheme.dump_system_at(step, &out.join("ppe"))?;
        }
        let probes = Probes::new(gpu, case, &state, &super::sites::grounds(&sites))?;
        let outputs = Outputs::create(
            gpu,
            comm,
            case,
            out,
            &probes.names,
            counts.total as u32,
            resume.as_ref().map(|r| r.outputs()),
        )?;
        let bytes = per * state.set.capacity as u64 * ranks as u64;
        let mut summary =
            RunSummary::start(case_name.to_string(), scheme.name(), gpu.report(), case.dim, counts, bytes);
        summary.dropped_water = dropped;
        summary.probes_at_start = sites;
        let bar = if opts.progress && comm.rank() == 0 { ProgressBar::new(1000) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% t={msg} eta {eta}").expect("valid template"),
        );
        let mut run = Self {
            gpu,
            comm,
            case,
            out,
            opts,
            inundation: Inundation::new(gpu, case, &state)?,
            damping: Damping::new(gpu, case, &state)?,
            pistons: Pistons::new(gpu, case, &state, &piston_ids)?,
            state,
            scheme,
            probes,
            outputs,
            summary,
            checkpoints: checkpoint::Schedule::of(case)?,
            built,
            centre0,
            resumed: false,
            first_step_rss: None,
            warm: None,
            t: 0.0,
            started: Instant::now(),
            wall_before: 0.0,
            bar,
        };
        if let Some(r) = resume {
            run.resume(r)?;
        }
        Ok(run)
    }
}

/// The particles on this rank's device: all of them on one rank, else the
/// rank's slice of the decomposition with room for the run to shift load.
fn state_on<'a>(
    gpu: &Gpu,
    comm: &'a dyn Comm,
    case: &Case,
    host: &HostParticles,
    per: u64,
    max_particles: u64,
    resume: Option<&Resume>,
) -> Result<SphState<'a>> {
    if comm.size() == 1 {
        return SphState::new(gpu, case, host);
    }
    let plan = crate::ranks::plan::plan_for(case, host, comm.size())?;
    // A resumed run takes the slices and room it had (rebalancing moves them).
    let slices = resume.and_then(|r| r.header.halo.as_ref()).map(|h| Slices { bounds: h.bounds.clone() });
    let capacity = resume.map_or(plan.capacity(), |r| r.header.capacity as usize);
    let need = per * capacity as u64;
    anyhow::ensure!(
        capacity as u64 <= max_particles,
        "rank {} would hold up to {capacity} particles ({need} bytes), more than this device binds: run on more ranks",
        comm.rank()
    );
    if comm.rank() == 0 {
        tracing::info!(capacity, bytes_per_rank = need, "slices:\n{}", plan.report());
    }
    let mine = plan.particles_of(host, comm.rank());
    let halo = Halo::new(comm, slices.unwrap_or(plan.slices.clone()), domain(case), plan.align, &case.parallel);
    SphState::distributed(gpu, &mine, capacity, halo)
}
