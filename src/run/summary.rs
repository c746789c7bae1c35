//! `summary.json`: what a run did, filled in at its end (also when it
//! failed).
use anyhow::Result;
use serde::Serialize;

use super::Run;
use crate::gpu::DeviceReport;
use crate::particles::{HostParticles, FLAG_OUT};
use crate::ranks::report::{gather_reports, RankReport};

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
    /// Steps a second after the first batch (without the setup, the
    /// shaders' first use and the first batch); None before a second.
    pub steady_steps_per_s: Option<f64>,
    pub dt_min: f64,
    pub dt_max: f64,
    /// Submissions of steps whose clock was then read back: fewer than the
    /// steps when the scheme picks dt on the GPU.
    pub step_batches: u64,
    pub snapshots: usize,
    pub frames: usize,
    pub probe_samples: usize,
    pub out_of_domain: u32,
    /// Water the builder left out over terrain (columns shallower than
    /// dx/2), per fluid block that lost any.
    pub dropped_water: Vec<crate::case::Dropped>,
    /// Where each point probe and level gauge sits at the start: wet, dry
    /// or in a wall.
    pub probes_at_start: Vec<super::sites::Site>,
    /// Per runup probe: the highest runup over the run's samples and when
    /// (None while the region stayed dry).
    pub runup: Vec<RunupMax>,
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
    pub hydrostatic: Option<super::hydrostatic::HydrostaticFigures>,
}

impl RunSummary {
    /// A run about to start: nothing done yet.
    pub(super) fn start(
        case: String,
        scheme: &str,
        device: DeviceReport,
        dim: usize,
        particles: Counts,
        bytes: u64,
    ) -> Self {
        Self {
            case,
            scheme: scheme.to_string(),
            status: "running".into(),
            error: None,
            device,
            dim,
            particles,
            bytes_on_device: bytes,
            steps: 0,
            sim_time: 0.0,
            wall_time_s: 0.0,
            particle_steps_per_s: 0.0,
            steady_steps_per_s: None,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            step_batches: 0,
            snapshots: 0,
            frames: 0,
            probe_samples: 0,
            out_of_domain: 0,
            dropped_water: Vec::new(),
            probes_at_start: Vec::new(),
            runup: Vec::new(),
            solver: None,
            ranks: None,
            inundation: None,
            host_memory: None,
            hydrostatic: None,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct RunupMax {
    pub probe: String,
    pub max: Option<f64>,
    pub time: Option<f64>,
}

/// The runup probes' maxima over the rows of `probes.csv` in `out` (all of
/// the run's, a resumed one's too); NaN rows (a dry region) are skipped.
fn runup_maxima(case: &crate::case::Case, out: &std::path::Path) -> Vec<RunupMax> {
    let names: Vec<&str> =
        case.probe.iter().filter(|p| matches!(p, crate::case::Probe::Runup { .. })).map(|p| p.name()).collect();
    if names.is_empty() {
        return Vec::new();
    }
    let text = std::fs::read_to_string(out.join("probes.csv")).unwrap_or_default();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').map(|v| v.trim().parse().unwrap_or(f64::NAN)).collect()).collect();
    names
        .into_iter()
        .map(|name| {
            let col = header.iter().position(|h| *h == name);
            let best = col.and_then(|c| {
                rows.iter()
                    .filter(|r| r.get(c).is_some_and(|v| v.is_finite()))
                    .max_by(|a, b| a[c].total_cmp(&b[c]))
                    .map(|r| (r[c], r[0]))
            });
            RunupMax { probe: name.to_string(), max: best.map(|b| b.0), time: best.map(|b| b.1) }
        })
        .collect()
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
    pub max_rise: f64,
}

impl Run<'_> {
    /// Fills in the summary from the end state (collective on several
    /// ranks), writes the inundation maps and `summary.json` (rank 0), and
    /// hands back the summary or the run's error.
    pub(super) fn finish(mut self, result: Result<()>) -> Result<RunSummary> {
        self.bar.finish_and_clear();
        let (gpu, comm) = (self.gpu, self.comm);
        let owned = self.state.set.download_owned(gpu);
        let out_here =
            owned.as_ref().map(|p| p.kind.iter().filter(|&&k| k & FLAG_OUT != 0).count() as u64).unwrap_or(0);
        let broken_here = owned.as_ref().map(non_finite).unwrap_or(0);
        let counts = comm.all_sum_u64(&[out_here, broken_here]);
        let (out_of_domain, broken) = (counts[0] as u32, counts[1]);
        let steps = self.summary.steps;
        let ranks = self.state.halo.as_ref().map(|h| {
            let mine = owned.as_ref().map(|p| p.len() as u64).unwrap_or(0);
            gather_reports(comm, h, mine, self.state.set.capacity as u64, steps)
        });
        let hydrostatic =
            (self.case.validation.as_deref() == Some("hydrostatic")).then(|| hydrostatic(&self, owned.as_ref().ok()));
        let inundation = self.inundation_maps()?;
        self.note_progress();
        let cut_short = self.trial_done() && self.t < self.case.time.end - self.eps();
        let s = &mut self.summary;
        s.out_of_domain = out_of_domain;
        s.ranks = ranks;
        s.solver = self.scheme.solver_report();
        s.host_memory = self
            .first_step_rss
            .zip(crate::host_memory::resident())
            .map(|(first, (end, peak))| HostMemory { after_first_step: first, end, peak });
        s.hydrostatic = hydrostatic;
        s.inundation = inundation;
        if comm.rank() == 0 {
            s.runup = runup_maxima(self.case, self.out);
        }
        let t = self.t;
        let result = result
            .and_then(|()| finite_at_the_end(broken, t))
            .and_then(|()| kept_in_the_domain(out_of_domain, s.particles.fluid, t));
        match &result {
            Ok(()) if cut_short => s.status = "trial".into(),
            Ok(()) => s.status = "completed".into(),
            Err(e) => {
                let stopped = e.downcast_ref::<super::Interrupted>().is_some();
                s.status = if stopped { "interrupted" } else { "failed" }.into();
                s.error = Some(format!("{e:#}"));
            }
        }
        self.write_summary()?;
        result.map(|()| self.summary)
    }

    /// How far the run got, into the summary.
    pub(super) fn note_progress(&mut self) {
        let s = &mut self.summary;
        s.sim_time = self.t;
        s.wall_time_s = self.wall_before + self.started.elapsed().as_secs_f64();
        s.particle_steps_per_s = s.steps as f64 * s.particles.total as f64 / s.wall_time_s.max(1e-9);
        s.steady_steps_per_s = self
            .warm
            .filter(|&(_, at)| s.steps > at)
            .map(|(since, at)| (s.steps - at) as f64 / since.elapsed().as_secs_f64().max(1e-9));
    }

    /// Writes `summary.json` as it stands (rank 0): at the start and at
    /// each output with status `running`, so a killed run still says how
    /// far it got, and at the end.
    pub(super) fn write_summary(&mut self) -> Result<()> {
        self.note_progress();
        if self.comm.rank() == 0 {
            let path = self.out.join("summary.json");
            crate::io::atomic::write(&path, serde_json::to_string_pretty(&self.summary)?.as_bytes())?;
        }
        Ok(())
    }

    /// With `[output.inundation]`: the maps (written by rank 0) and their
    /// figures.
    fn inundation_maps(&self) -> Result<Option<InundationReport>> {
        let Some(m) = &self.inundation else { return Ok(None) };
        let maps = m.maps(self.gpu, &self.state)?;
        if self.comm.rank() == 0 {
            crate::io::inundation::write_maps(&self.out.join("inundation"), &maps)?;
        }
        let top = |v: &[f64]| v.iter().copied().filter(|x| x.is_finite()).fold(0.0, f64::max);
        Ok(Some(InundationReport {
            cells: maps.nx * maps.ny,
            wet_cells: maps.wet(),
            max_depth: top(&maps.depth),
            max_speed: top(&maps.speed),
            max_rise: top(&maps.rise),
        }))
    }
}

/// Particles whose position, velocity, density or pressure is not finite
/// (the implicit schemes check each step's start state; this is the last).
fn non_finite(p: &HostParticles) -> u64 {
    let finite = |i: usize| {
        p.pos[i].iter().all(|x| x.is_finite())
            && p.vel[i].iter().all(|x| x.is_finite())
            && p.density[i].is_finite()
            && p.pressure[i].is_finite()
    };
    (0..p.len()).filter(|&i| !finite(i)).count() as u64
}

fn finite_at_the_end(broken: u64, t: f64) -> Result<()> {
    anyhow::ensure!(
        broken == 0,
        "{broken} particles hold non-finite positions, velocities, densities or pressures at t = {t:.6} s: the \
         last step blew up (lower scheme.cfl or time.dt_max); the outputs are kept"
    );
    Ok(())
}

/// A run that lost more than 1 % of its fluid through the domain's faces
/// went wrong (a stray splash may leave; garbage leaves in bulk).
fn kept_in_the_domain(out: u32, fluid: usize, t: f64) -> Result<()> {
    anyhow::ensure!(
        out as f64 <= 0.01 * fluid as f64,
        "{out} of {fluid} fluid particles left the domain by t = {t:.6} s: the flow went wrong (lower scheme.cfl \
         or time.dt_max) or the domain is too small for it (enlarge it); the outputs are kept"
    );
    Ok(())
}

/// The hydrostatic figures over every rank's fluid (collective).
fn hydrostatic(run: &Run, owned: Option<&HostParticles>) -> super::hydrostatic::HydrostaticFigures {
    let sums = owned.map(|p| super::hydrostatic::partial_sums(run.case, p)).unwrap_or([0.0; 8]);
    let max = run.comm.all_max(sums[2]);
    let mut total: super::hydrostatic::Sums = run.comm.all_sum(&sums).try_into().expect("eight sums");
    total[2] = max;
    super::hydrostatic::figures(run.case, total, run.centre0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_particle_fails_the_run() {
        let mut p = HostParticles::default();
        for k in 0..4 {
            p.push([k as f64, 0.0, 0.0], [0.0; 3], 1000.0, 1.0, crate::particles::Kind::Fluid);
        }
        assert_eq!(non_finite(&p), 0);
        p.pressure[1] = f32::NAN;
        p.vel[3][1] = f32::INFINITY;
        assert_eq!(non_finite(&p), 2);
        let e = finite_at_the_end(2, 0.5).unwrap_err().to_string();
        assert!(e.starts_with("2 particles hold non-finite positions") && e.contains("t = 0.500000 s"), "{e}");
    }
}
