//! `wgsph run`: a case from its file to its outputs. `setup` builds the
//! particles, the state and the scheme; `steps` advances them, sampling
//! probes and writing snapshots and frames at their own cadences
//! (`outputs`); `summary` writes `summary.json` at the start and at each
//! output (status `running`) and at the end, also when the run diverges
//! (then it stops with an error naming step, time and cause).
//! On several ranks each rank advances its slice; rank 0 writes the
//! probes, the frames (from the gathered particles), the `.pvtu`/`.pvd`
//! files over the ranks' `.vtu` pieces and the summary.
pub mod check;
mod checkpoint;
pub mod hydrostatic;
mod outputs;
mod setup;
pub mod sites;
mod steps;
mod summary;

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use indicatif::ProgressBar;

use crate::case::{Case, Scheme as SchemeKind};
use crate::gpu::Gpu;
use crate::particles::bytes_per_particle;
use crate::ranks::{Comm, Solo};
use crate::sph::isph::Isph;
use crate::sph::vms::Vms;
use crate::sph::wcsph::Wcsph;
use crate::sph::{Damping, Inundation, Pistons, Probes, Scheme, SphState};

pub use crate::ranks::report::RankReport;
pub use checkpoint::{Interrupted, Restart};
pub use outputs::frame_for;
pub use summary::{Counts, HostMemory, InundationReport, RunSummary};

/// Bytes per particle a run keeps on the device: two banks of state, the
/// sort's arrays, the scheme's transients.
pub fn device_bytes_per_particle(case: &Case) -> u64 {
    let dim = case.dimension();
    let scheme = match case.scheme {
        SchemeKind::Wcsph(_) => Wcsph::bytes_per_particle(dim),
        SchemeKind::Isph(ref i) => Isph::bytes_per_particle(dim, i),
        SchemeKind::Vms(_) => Vms::bytes_per_particle(dim),
    };
    2 * bytes_per_particle(dim) + 16 + scheme + Probes::bytes_per_particle(case)
}

/// How `run_with` runs, beyond the case.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub progress: bool,
    /// Write this step's pressure system to `out/ppe/` (implicit schemes).
    pub dump_ppe: Option<u64>,
    /// The most steps recorded per submission (default `clock::MAX_BATCH`;
    /// 1 reads the clock back after every step).
    pub steps_per_submit: Option<u32>,
    /// Replace a finished or stopped run in the output folder (else it is
    /// refused).
    pub overwrite: bool,
    /// Resume from a checkpoint in (or named for) the output folder.
    pub restart: Option<Restart>,
    /// Stop after this many steps, before the end (a trial, `wgsph check`:
    /// the summary's status is then `trial`).
    pub max_steps: Option<u64>,
}

pub fn run(gpu: &Gpu, case: &Case, case_name: &str, out: &Path, progress: bool) -> Result<RunSummary> {
    run_with(gpu, case, case_name, out, RunOptions { progress, ..RunOptions::default() })
}

pub fn run_with(gpu: &Gpu, case: &Case, case_name: &str, out: &Path, opts: RunOptions) -> Result<RunSummary> {
    run_on(gpu, &Solo, case, case_name, out, opts)
}

/// `run_with` on this rank of `comm` (rank 0 writes the shared outputs).
pub fn run_on(
    gpu: &Gpu,
    comm: &dyn Comm,
    case: &Case,
    case_name: &str,
    out: &Path,
    opts: RunOptions,
) -> Result<RunSummary> {
    checkpoint::watch_signals();
    let mut run = Run::new(gpu, comm, case, case_name, out, opts)?;
    let result = run.write_summary().and_then(|()| run.advance_to_end());
    run.finish(result)
}

/// A run in progress on this rank: what it advances, what it writes, and
/// how far it is.
struct Run<'a> {
    gpu: &'a Gpu,
    comm: &'a dyn Comm,
    case: &'a Case,
    out: &'a Path,
    opts: RunOptions,
    state: SphState<'a>,
    scheme: Box<dyn Scheme>,
    probes: Probes,
    inundation: Option<Inundation>,
    damping: Option<Damping>,
    pistons: Option<Pistons>,
    outputs: outputs::Outputs<'a>,
    checkpoints: checkpoint::Schedule,
    /// The built particles' count and hash (a checkpoint's case check).
    built: (usize, String),
    /// The fluid's centre of mass at the start (the hydrostatic drift).
    centre0: f64,
    /// Resumed from a checkpoint: the first probe row is in probes.csv.
    resumed: bool,
    summary: RunSummary,
    /// Resident host memory after the first step.
    first_step_rss: Option<u64>,
    /// When the first batch of steps was read back, and the steps then.
    warm: Option<(Instant, u64)>,
    /// The simulated time the host has read back.
    t: f64,
    started: Instant,
    /// Wall time before the checkpoint this run resumed from.
    wall_before: f64,
    bar: ProgressBar,
}
