//! Checkpoints and restarts. A checkpoint is taken between two batches of
//! steps, when every probe row, snapshot and frame due so far is written:
//! every `[output.checkpoint] steps` steps, every `every` of wall time, at
//! the end, and when SIGTERM or SIGINT asks the run to stop. Each rank
//! writes `checkpoints/step-<step>-rank-<r>-of-<R>.ckpt` (`io::checkpoint`):
//! its particle arrays in their sorted order, the clock, the exchange's
//! slices, the inundation maxima and in the header the host's state (time,
//! counters, paddles, the scheme's report, where the outputs stood). A
//! restart rebuilds the run from the case, then puts that state back, so it
//! goes on with the same bits on the same device and ranks.
use std::hash::Hasher as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context as _, Result};
use serde::{Deserialize, Serialize};

use super::outputs::OutputsResume;
use super::Run;
use crate::case::Case;
use crate::io::checkpoint::{self as file, Blobs};
use crate::particles::HostParticles;
use crate::ranks::halo::HaloResume;
use crate::ranks::Comm;
use crate::sph::clock::ClockState;

/// Which checkpoint `--restart` resumes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Restart {
    /// The newest complete set in the output folder.
    Newest,
    /// This file (any rank's: each rank takes its own of the same step).
    File(PathBuf),
}

/// A run stopped by a signal after writing its checkpoint.
#[derive(Debug, thiserror::Error)]
#[error(
    "stopped by {signal} at step {step}, t = {t:.6} s; the state is in {}: resume with \
     `wgsph run CASE --out DIR --restart`",
    path.display()
)]
pub struct Interrupted {
    pub signal: &'static str,
    /// 128 + the signal's number, what a shell reports for it.
    pub exit_code: u8,
    pub step: u64,
    pub t: f64,
    pub path: PathBuf,
}

/// The signal that asked to stop (0: none). A second one ends the process
/// at once.
fn stop_signal() -> usize {
    static FLAG: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    let flag = FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicUsize::new(0));
        let term = Arc::new(std::sync::atomic::AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            // Registration fails only for forbidden signals; these are not.
            let _ = signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&term));
            let _ = signal_hook::flag::register(sig, Arc::clone(&term));
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize);
        }
        flag
    });
    flag.load(Ordering::Relaxed)
}

/// Installs the handlers (a run calls it at its start).
pub(super) fn watch_signals() {
    stop_signal();
}

/// When the next checkpoint is due.
pub(super) struct Schedule {
    steps: Option<u64>,
    every: Option<Duration>,
    keep: usize,
    last: Instant,
    /// The step of the last checkpoint written or resumed from (none twice).
    last_step: Option<u64>,
}

impl Schedule {
    pub fn of(case: &Case) -> Result<Self> {
        let c = case.output.checkpoint.as_ref();
        let every = c.map(|c| c.every()).transpose().map_err(anyhow::Error::msg)?.flatten();
        Ok(Self {
            steps: c.and_then(|c| c.steps),
            every,
            keep: c.map_or(2, |c| c.keep),
            last: Instant::now(),
            last_step: None,
        })
    }

    pub fn configured(&self) -> bool {
        self.steps.is_some() || self.every.is_some()
    }

    /// Steps left to the next checkpoint by step count (a batch stops there).
    pub fn steps_left(&self, steps: u64) -> Option<u64> {
        self.steps.map(|n| n - steps % n)
    }
}

/// Why a checkpoint is taken now.
enum Due {
    Cadence,
    Signal(usize),
}

/// What a checkpoint's header says; the blobs hold the GPU arrays.
#[derive(Serialize, Deserialize)]
pub(super) struct Header {
    engine: String,
    case_name: String,
    /// The case as parsed, in Rust's debug form, less what a restart may
    /// change (`time.end`, `[output.checkpoint]`).
    case: String,
    /// The particles the case builds: their count and hash (a changed
    /// terrain, STL or series file shows here).
    built: (usize, String),
    device: String,
    ranks: usize,
    rank: usize,
    pub capacity: u32,
    step: u64,
    t: f64,
    progress: Progress,
    pub halo: Option<HaloResume>,
    pistons: Option<(Vec<f64>, f64)>,
    scheme: serde_json::Value,
    outputs: OutputsResume,
}

/// The summary's counters at the checkpoint.
#[derive(Serialize, Deserialize)]
struct Progress {
    steps: u64,
    dt_min: Option<f64>,
    dt_max: f64,
    step_batches: u64,
    snapshots: usize,
    frames: usize,
    probe_samples: usize,
    wall_time_s: f64,
}

/// A checkpoint read back for this rank.
pub(super) struct Resume {
    pub header: Header,
    blobs: Blobs,
    path: PathBuf,
}

/// The engine a checkpoint needs: this version with these kernels.
fn engine() -> String {
    let mut h = crate::io::checkpoint::Fnv1a::default();
    for (name, src) in crate::gpu::shaders::files() {
        h.write(name.as_bytes());
        h.write(src.as_bytes());
    }
    format!("wgsph {} (kernels {:016x})", env!("CARGO_PKG_VERSION"), h.finish())
}

/// The case less what a restart may change.
fn case_text(case: &Case) -> String {
    let mut c = case.clone();
    c.time.end = 0.0;
    c.output.checkpoint = None;
    format!("{c:#?}")
}

/// The built particles' count and hash.
pub(super) fn built(host: &HostParticles) -> (usize, String) {
    let mut h = crate::io::checkpoint::Fnv1a::default();
    h.write(bytemuck::cast_slice(&host.pos));
    h.write(bytemuck::cast_slice(&host.vel));
    for a in [&host.density, &host.pressure, &host.mass] {
        h.write(bytemuck::cast_slice(a));
    }
    h.write(bytemuck::cast_slice(&host.kind));
    h.write(bytemuck::cast_slice(&host.id));
    (host.len(), format!("{:016x}", h.finish()))
}

fn name(step: u64, rank: usize, ranks: usize) -> String {
    format!("step-{step:010}-rank-{rank}-of-{ranks}.ckpt")
}

/// (step, rank, ranks) of a checkpoint's file name.
fn parse_name(name: &str) -> Option<(u64, usize, usize)> {
    let rest = name.strip_prefix("step-")?.strip_suffix(".ckpt")?;
    let (step, rest) = rest.split_once("-rank-")?;
    let (rank, ranks) = rest.split_once("-of-")?;
    Some((step.parse().ok()?, rank.parse().ok()?, ranks.parse().ok()?))
}

/// The checkpoints in `dir`: (step, rank, ranks) by file.
fn listed(dir: &Path) -> Vec<(u64, usize, usize)> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    entries.flatten().filter_map(|e| parse_name(&e.file_name().to_string_lossy())).collect()
}

/// This rank's file of the checkpoint `restart` names.
fn locate(restart: &Restart, out: &Path, comm: &dyn Comm) -> Result<PathBuf> {
    let (rank, ranks) = (comm.rank(), comm.size());
    let (dir, step) = match restart {
        Restart::File(path) => {
            let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let Some((step, _, of)) = parse_name(&file) else {
                bail!("--restart {}: not a checkpoint's name (step-<step>-rank-<r>-of-<R>.ckpt)", path.display())
            };
            ensure!(
                of == ranks,
                "--restart {}: that checkpoint was written by {of} ranks and this run has {ranks}; restart on {of} \
                 ranks (a checkpoint is not re-decomposed)",
                path.display()
            );
            (path.parent().unwrap_or(Path::new(".")).to_path_buf(), step)
        }
        Restart::Newest => {
            let dir = out.join("checkpoints");
            let all = listed(&dir);
            let complete = |s: u64| (0..ranks).all(|r| all.contains(&(s, r, ranks)));
            let newest = all.iter().filter(|c| c.2 == ranks && complete(c.0)).map(|c| c.0).max();
            let Some(step) = newest else {
                if let Some(c) = all.iter().max() {
                    bail!(
                        "{} holds checkpoints of {} ranks and none complete for this run's {ranks}: restart on {} \
                         ranks (a checkpoint is not re-decomposed)",
                        dir.display(),
                        c.2,
                        c.2
                    );
                }
                bail!(
                    "--restart: no checkpoint in {}: a run writes one with [output.checkpoint], at its end and when \
                     stopped by SIGTERM or SIGINT",
                    dir.display()
                );
            };
            (dir, step)
        }
    };
    let path = dir.join(name(step, rank, ranks));
    ensure!(path.exists(), "--restart: rank {rank}'s checkpoint {} is missing", path.display());
    Ok(path)
}

/// Reads this rank's checkpoint and checks it was written by this engine,
/// for this case and rank count.
pub(super) fn load(restart: &Restart, out: &Path, comm: &dyn Comm, case: &Case) -> Result<Resume> {
    let path = locate(restart, out, comm)?;
    let (header, blobs): (Header, Blobs) = file::read(&path)?;
    let here = engine();
    ensure!(
        header.engine == here,
        "checkpoint {} was written by {}, this is {here}: restart with the build that wrote it",
        path.display(),
        header.engine
    );
    ensure!(
        header.ranks == comm.size() && header.rank == comm.rank(),
        "checkpoint {} is rank {} of {}, this is rank {} of {}",
        path.display(),
        header.rank,
        header.ranks,
        comm.rank(),
        comm.size()
    );
    let text = case_text(case);
    if header.case != text {
        let (there, now) =
            header.case.lines().zip(text.lines()).find(|(a, b)| a != b).unwrap_or(("(the end)", "(more)"));
        bail!(
            "checkpoint {} is of another case: `{}` there, `{}` here; restart with the case file and --set \
             overrides the run started with (only time.end and [output.checkpoint] may change)",
            path.display(),
            there.trim().trim_end_matches(','),
            now.trim().trim_end_matches(',')
        );
    }
    Ok(Resume { header, blobs, path })
}

impl Resume {
    pub fn outputs(&self) -> &OutputsResume {
        &self.header.outputs
    }

    /// Refuses a case whose data files changed since the checkpoint.
    pub fn check_built(&self, host: &HostParticles) -> Result<()> {
        let now = built(host);
        ensure!(
            now == self.header.built,
            "checkpoint {}: the case now builds {} particles (hash {}), the checkpoint's run built {} (hash {}): a \
             terrain, STL or series file it reads has changed",
            self.path.display(),
            now.0,
            now.1,
            self.header.built.0,
            self.header.built.1
        );
        Ok(())
    }
}

impl Run<'_> {
    /// Whether a checkpoint is due now (collective on several ranks: all
    /// take it or none).
    fn checkpoint_due(&self) -> Option<Due> {
        let s = &self.checkpoints;
        let steps = self.summary.steps;
        let by_steps = s.steps.is_some_and(|n| steps > 0 && steps % n == 0 && s.last_step != Some(steps));
        let by_time = s.every.is_some_and(|e| s.last.elapsed() >= e);
        let (mut signal, mut timed) = (stop_signal(), by_time);
        if self.comm.size() > 1 {
            let all = self.comm.all_gather_u64(&[signal as u64, by_time as u64]);
            signal = all.iter().map(|v| v[0] as usize).max().unwrap_or(0);
            timed = all.iter().any(|v| v[1] > 0);
        }
        if signal != 0 {
            Some(Due::Signal(signal))
        } else if by_steps || timed {
            Some(Due::Cadence)
        } else {
            None
        }
    }

    /// Takes the checkpoint due now, if one is; a signal then stops the run.
    pub(super) fn checkpoint_if_due(&mut self) -> Result<()> {
        let Some(due) = self.checkpoint_due() else { return Ok(()) };
        let path = self.checkpoint()?;
        if let Due::Signal(sig) = due {
            let signal = if sig == signal_hook::consts::SIGINT as usize { "SIGINT" } else { "SIGTERM" };
            return Err(
                Interrupted { signal, exit_code: 128 + sig as u8, step: self.summary.steps, t: self.t, path }.into()
            );
        }
        Ok(())
    }

    /// The checkpoint at the end of a run that asked for them.
    pub(super) fn checkpoint_at_end(&mut self) -> Result<()> {
        if self.checkpoints.configured() {
            self.checkpoint()?;
        }
        Ok(())
    }

    /// Writes this rank's checkpoint, then (once every rank's is on disk)
    /// removes this rank's older ones past `keep`.
    fn checkpoint(&mut self) -> Result<PathBuf> {
        let (gpu, comm) = (self.gpu, self.comm);
        let mut blobs = Blobs::new();
        self.state.set.save(gpu, &mut blobs)?;
        blobs.insert("clock".into(), bytemuck::bytes_of(&self.state.clock.save(gpu)?).to_vec());
        if let Some(m) = &self.inundation {
            m.save(gpu, &mut blobs)?;
        }
        self.note_progress();
        let s = &self.summary;
        let header = Header {
            engine: engine(),
            case_name: s.case.clone(),
            case: case_text(self.case),
            built: self.built.clone(),
            device: gpu.info.name.clone(),
            ranks: comm.size(),
            rank: comm.rank(),
            capacity: self.state.set.capacity,
            step: s.steps,
            t: self.t,
            progress: Progress {
                steps: s.steps,
                dt_min: Some(s.dt_min).filter(|d| d.is_finite()),
                dt_max: s.dt_max,
                step_batches: s.step_batches,
                snapshots: s.snapshots,
                frames: s.frames,
                probe_samples: s.probe_samples,
                wall_time_s: s.wall_time_s,
            },
            halo: self.state.halo.as_ref().map(|h| h.save()),
            pistons: self.pistons.as_ref().map(|p| p.save()),
            scheme: self.scheme.save_state(),
            outputs: self.outputs.save(),
        };
        let dir = self.out.join("checkpoints");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(name(s.steps, comm.rank(), comm.size()));
        file::write(&path, &header, &blobs)?;
        comm.all_min(0.0);
        self.prune(&dir)?;
        self.checkpoints.last = Instant::now();
        self.checkpoints.last_step = Some(s.steps);
        tracing::info!(step = self.summary.steps, t = self.t, path = %path.display(), "checkpoint written");
        Ok(path)
    }

    /// Keeps this rank's newest `keep` checkpoints.
    fn prune(&self, dir: &Path) -> Result<()> {
        let (rank, ranks) = (self.comm.rank(), self.comm.size());
        let mut mine: Vec<u64> = listed(dir).into_iter().filter(|c| c.1 == rank && c.2 == ranks).map(|c| c.0).collect();
        mine.sort_unstable();
        let old = mine.len().saturating_sub(self.checkpoints.keep);
        for step in &mine[..old] {
            let path = dir.join(name(*step, rank, ranks));
            std::fs::remove_file(&path).with_context(|| format!("removing the old checkpoint {}", path.display()))?;
        }
        Ok(())
    }

    /// Puts a checkpoint's state into a run built afresh from its case.
    pub(super) fn resume(&mut self, r: Resume) -> Result<()> {
        let gpu = self.gpu;
        let h = r.header;
        if h.device != gpu.info.name {
            tracing::warn!(
                then = %h.device,
                now = %gpu.info.name,
                "resuming on another device: the run goes on, but not bit for bit"
            );
        }
        if let (Some(halo), Some(saved)) = (&mut self.state.halo, h.halo) {
            halo.restore(saved)?;
        }
        if let Some(m) = &self.inundation {
            m.restore(gpu, &r.blobs)?;
        }
        if let Some(p) = &mut self.pistons {
            p.restore(gpu, h.pistons.context("the checkpoint has no paddle state")?)?;
        }
        self.scheme.restore_state(h.scheme)?;
        self.outputs.resume(h.outputs, h.progress.frames)?;
        let (s, p) = (&mut self.summary, h.progress);
        s.steps = p.steps;
        s.dt_min = p.dt_min.unwrap_or(f64::INFINITY);
        s.dt_max = p.dt_max;
        s.step_batches = p.step_batches;
        s.snapshots = p.snapshots;
        s.frames = p.frames;
        s.probe_samples = p.probe_samples;
        self.wall_before = p.wall_time_s;
        self.t = h.t;
        self.checkpoints.last_step = Some(h.step);
        self.resumed = true;
        tracing::info!(step = h.step, t = h.t, path = %r.path.display(), "resumed from the checkpoint");
        Ok(())
    }
}

/// The particle arrays and clock of a checkpoint, into the state before
/// the scheme is built on it.
pub(super) fn restore_particles(state: &mut crate::sph::SphState, gpu: &crate::gpu::Gpu, r: &Resume) -> Result<()> {
    state.set.restore(gpu, &r.blobs)?;
    let clock = r.blobs.get("clock").filter(|c| c.len() == std::mem::size_of::<ClockState>());
    let clock = clock.context("the checkpoint lacks the clock")?;
    state.clock.restore(gpu, bytemuck::pod_read_unaligned(clock));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(parse_name(&name(1234, 1, 2)), Some((1234, 1, 2)));
        assert_eq!(parse_name("step-12-rank-0-of-1.ckpt.tmp"), None);
        assert_eq!(parse_name(".step-0000000012-rank-0-of-1.ckpt.tmp"), None);
    }
}
