//! `wgsph check`: a case built and tried, not run. It builds the particles
//! (counts by kind, the bytes a run keeps on the device, the water left out
//! over terrain, where the probes sit), then times a short trial of a few
//! steps on the chosen adapter in a scratch folder, and from the trial's
//! time steps and wall time per step estimates the steps to the end and
//! the wall time of the whole run (outputs not counted).
use std::fmt;
use std::path::Path;

use anyhow::{Context as _, Result};
use serde::Serialize;

use super::sites::{sites, Place, Site};
use super::{device_bytes_per_particle, run_with, RunOptions};
use crate::case::{build_with_pistons, Built, Case, Dropped, Scheme as SchemeKind};
use crate::gpu::Gpu;
use crate::particles::Kind;

#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub case: String,
    pub scheme: String,
    pub adapter: String,
    pub dim: usize,
    pub dx: f64,
    pub fluid: usize,
    pub wall: usize,
    pub bytes_on_device: u64,
    pub dropped_water: Vec<Dropped>,
    pub probes: Vec<Site>,
    pub trial: Option<Trial>,
    pub warnings: Vec<String>,
}

/// The timed trial and what it predicts.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub steps: u64,
    pub dt_min: f64,
    pub dt_max: f64,
    pub dt_mean: f64,
    pub wall_per_step_s: f64,
    /// At the trial's mean dt (an implicit scheme's or a wave's dt may
    /// shrink later: a lower bound then).
    pub steps_to_end: f64,
    pub wall_to_end_s: f64,
}

/// Builds `case` and, unless `steps` is 0, times that many steps of it.
pub fn check(gpu: &Gpu, case: &Case, name: &str, steps: u64) -> Result<CheckReport> {
    let per = device_bytes_per_particle(case);
    let max_binding = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size);
    let max_particles = (max_binding / (case.dimension().vec_words() as u64 * 4)).min(u32::MAX as u64 / 4);
    let Built { host, dropped, pistons } = build_with_pistons(case, max_particles, per)?;
    let fluid = host.kind.iter().filter(|&&k| k == Kind::Fluid as u32).count();
    let probes = sites(case, &host, &pistons);
    let mut warnings: Vec<String> = dropped.iter().map(|d| d.message(case.dim, case.dx)).collect();
    warnings.extend(case.thin_walls());
    warnings.extend(probes.iter().filter_map(|s| s.warning()));
    let wall = host.len() - fluid;
    if wall > 4 * fluid {
        warnings.push(format!(
            "{:.0} % of the particles are walls: those far from water cost little work but their memory and \
             sort time; a terrain's `top` leaves out ground the water cannot reach",
            100.0 * wall as f64 / host.len() as f64
        ));
    }
    let total = host.len();
    drop(host);
    let trial = (steps > 0).then(|| trial(gpu, case, name, steps)).transpose()?;
    Ok(CheckReport {
        case: name.to_string(),
        scheme: match case.scheme {
            SchemeKind::Wcsph(_) => "wcsph",
            SchemeKind::Isph(_) => "isph",
            SchemeKind::Vms(_) => "vms",
        }
        .to_string(),
        adapter: gpu.info.name.clone(),
        dim: case.dim,
        dx: case.dx,
        fluid,
        wall,
        bytes_on_device: per * total as u64,
        dropped_water: dropped,
        probes,
        trial,
        warnings,
    })
}

/// `steps` steps of `case` in a scratch folder, without its outputs.
fn trial(gpu: &Gpu, case: &Case, name: &str, steps: u64) -> Result<Trial> {
    let scratch = std::env::temp_dir().join(format!("wgsph-check-{}", std::process::id()));
    let mut quiet = case.clone();
    quiet.output.vtk_interval = None;
    quiet.output.render = None;
    quiet.output.checkpoint = None;
    quiet.validation = None;
    // Four submissions: the first (shaders' first use) is not timed.
    let batch = steps.div_ceil(4).max(1) as u32;
    let opts =
        RunOptions { overwrite: true, max_steps: Some(steps), steps_per_submit: Some(batch), ..RunOptions::default() };
    let done = run_with(gpu, &quiet, name, &scratch, opts);
    let _ = std::fs::remove_dir_all(&scratch);
    let s = done.context("the trial steps failed")?;
    let taken = s.steps.max(1);
    let dt_mean = s.sim_time / taken as f64;
    let wall_per_step_s = s.steady_steps_per_s.map_or(s.wall_time_s / taken as f64, |r| 1.0 / r);
    let steps_to_end = if dt_mean > 0.0 { case.time.end / dt_mean } else { f64::INFINITY };
    Ok(Trial {
        steps: s.steps,
        dt_min: s.dt_min,
        dt_max: s.dt_max,
        dt_mean,
        wall_per_step_s,
        steps_to_end,
        wall_to_end_s: steps_to_end * wall_per_step_s,
    })
}

fn place(p: Place) -> &'static str {
    match p {
        Place::Wet => "in the water",
        Place::Dry => "dry",
        Place::InWall => "in a wall",
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "case          {} ({}, {}D, dx = {} m) on {}",
            self.case, self.scheme, self.dim, self.dx, self.adapter
        )?;
        writeln!(
            f,
            "particles     {} ({} fluid, {} wall), {:.3e} bytes on the device",
            self.fluid + self.wall,
            self.fluid,
            self.wall,
            self.bytes_on_device as f64
        )?;
        for s in &self.probes {
            write!(f, "probe         {} at {:?}: {}", s.probe, s.at, place(s.place))?;
            match s.ground {
                Some(z) => writeln!(f, ", ground {z:.4} m")?,
                None => writeln!(f)?,
            }
        }
        if let Some(t) = &self.trial {
            writeln!(
                f,
                "trial         {} steps: dt {:.3e} s mean ({:.3e}..{:.3e}); {:.3e} s wall a step",
                t.steps, t.dt_mean, t.dt_min, t.dt_max, t.wall_per_step_s
            )?;
            writeln!(
                f,
                "estimate      {:.3e} steps to the end, {} of wall time (outputs not counted)",
                t.steps_to_end,
                duration(t.wall_to_end_s)
            )?;
        }
        for w in &self.warnings {
            writeln!(f, "warning       {w}")?;
        }
        Ok(())
    }
}

/// Seconds as h:mm:ss (or s below a minute).
fn duration(s: f64) -> String {
    if !s.is_finite() {
        return "unbounded".into();
    }
    if s < 60.0 {
        return format!("{s:.1} s");
    }
    let t = s.round() as u64;
    format!("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
}

/// `check` with the report written as JSON to `json` too.
pub fn check_to(gpu: &Gpu, case: &Case, name: &str, steps: u64, json: Option<&Path>) -> Result<CheckReport> {
    let report = check(gpu, case, name, steps)?;
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&report)?;
        crate::io::atomic::write(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}
