//! The simulation clock on the GPU (`shaders/clock_*.wgsl`): a scheme's
//! step ends there, with its dt picked by a kernel from the reduced
//! time-step bound (`DtRule`) or written by the host, and the clock's
//! advance (`shaders/shared/advance.wgsl`) moves time and step count on,
//! logs the dt and schedules the probe rows. So a run records many steps in
//! one submission and reads back one small block when it has output due.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use crate::gpu::{length_uniform, Gpu, Kernel};
use crate::linalg::Reducer;
use crate::Dim;

/// Entries of the dt log and of the probe-row ring: a batch of steps is
/// read back before either wraps.
pub const LOG: u32 = 256;
/// The most steps a run records in one submission.
pub const MAX_BATCH: u32 = LOG - 2;

/// Matches `Clock` in `shaders/shared/clock.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct ClockState {
    pub t_hi: f32,
    pub t_lo: f32,
    pub dt: f32,
    pub status: u32,
    pub steps: u32,
    pub samples: u32,
    pub due: u32,
    pub next_hi: f32,
    pub next_lo: f32,
    /// The dt the step that stopped the run would have taken.
    pub stop_dt: f32,
    _pad: [u32; 2],
}

/// Why the GPU stopped a run (`STOP_*` in the shader).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    NonFinite,
    TooFast,
    DtCollapsed(f32),
}

impl Stop {
    pub fn of(state: &ClockState) -> Option<Self> {
        match state.status {
            0 => None,
            1 => Some(Self::NonFinite),
            2 => Some(Self::TooFast),
            _ => Some(Self::DtCollapsed(state.stop_dt)),
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite => write!(f, "a particle has a non-finite velocity, acceleration, density or pressure"),
            Self::TooFast => {
                write!(f, "a particle is faster than scheme.max_speed (raise it, lower dt, or check the case)")
            }
            Self::DtCollapsed(dt) => write!(f, "time step collapsed to {dt:e} s"),
        }
    }
}

/// Matches `Schedule` in `shaders/shared/advance.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Schedule {
    every_hi: f32,
    every_lo: f32,
    eps: f32,
    log_len: u32,
    ring_len: u32,
    one: f32,
    _pad: [u32; 2],
}

/// What the clock did since the last `read`: the new steps' dt and the
/// steps at which the new probe rows were taken.
#[derive(Debug, Clone, Default)]
pub struct Tick {
    pub dts: Vec<f32>,
    /// For each new probe row: (its index, the step count when taken).
    pub rows: Vec<(u32, u32)>,
    pub stop: Option<Stop>,
}

pub struct Clock {
    pub state: wgpu::Buffer,
    schedule: wgpu::Buffer,
    dt_log: wgpu::Buffer,
    sample_steps: wgpu::Buffer,
    advance: Kernel,
    /// Steps and rows already read back.
    seen: (u32, u32),
}

impl Clock {
    /// At t = 0 with a probe row due now and none after (until `schedule_probes`).
    pub fn new(gpu: &Gpu) -> Result<Self> {
        Ok(Self {
            state: gpu.storage_init("clock", &[ClockState::default()])?,
            schedule: gpu.params("clock schedule", &schedule(f64::INFINITY, 0.0)),
            dt_log: gpu.storage("dt log", LOG as u64 * 4)?,
            sample_steps: gpu.storage("probe row steps", LOG as u64 * 4)?,
            advance: Kernel::new(gpu, "clock_advance", "main", Dim::Two, 1, &[])?,
            seen: (0, 0),
        })
    }

    /// Probe rows every `every` seconds from t = 0, a time within `eps` of
    /// one counting as reached.
    pub fn schedule_probes(&self, gpu: &Gpu, every: f64, eps: f64) {
        gpu.queue.write_buffer(&self.schedule, 0, bytemuck::bytes_of(&schedule(every, eps)));
    }

    /// The step's dt from the host (schemes that pick it there).
    pub fn write_dt(&self, gpu: &Gpu, dt: f32) {
        gpu.queue.write_buffer(&self.state, 8, bytemuck::bytes_of(&dt));
    }

    /// Records the end of a step: time, step count, log, probe schedule.
    pub fn record_advance(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder) {
        self.advance.run_groups(
            gpu,
            enc,
            &[
                ("clock", &self.state),
                ("schedule", &self.schedule),
                ("dt_log", &self.dt_log),
                ("sample_steps", &self.sample_steps),
            ],
            1,
        );
    }

    /// The clock as the GPU left it (one blocking read).
    pub fn now(&self, gpu: &Gpu) -> Result<ClockState> {
        Ok(gpu.read::<ClockState>(&self.state, 1)?[0])
    }

    /// The clock as a checkpoint keeps it; its logs are read back by then.
    pub fn save(&self, gpu: &Gpu) -> Result<ClockState> {
        self.now(gpu)
    }

    /// The clock `save` kept: time, step, dt and the next probe row.
    pub fn restore(&mut self, gpu: &Gpu, state: ClockState) {
        gpu.queue.write_buffer(&self.state, 0, bytemuck::bytes_of(&state));
        self.seen = (state.steps, state.samples);
    }

    /// What happened since the last call (one blocking read).
    pub fn read(&mut self, gpu: &Gpu) -> Result<Tick> {
        let bytes = gpu.read_ranges(&[
            (&self.state, 0, std::mem::size_of::<ClockState>() as u64),
            (&self.dt_log, 0, LOG as u64 * 4),
            (&self.sample_steps, 0, LOG as u64 * 4),
        ])?;
        let (head, rest) = bytes.split_at(std::mem::size_of::<ClockState>());
        let now: ClockState = bytemuck::pod_read_unaligned(head);
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(rest);
        let (log, steps) = words.split_at(LOG as usize);
        let (seen_steps, seen_rows) = self.seen;
        anyhow::ensure!(
            now.steps - seen_steps <= LOG && now.samples - seen_rows <= LOG,
            "the clock ran {} steps between reads, more than its log holds (a wgsph bug)",
            now.steps - seen_steps
        );
        let tick = Tick {
            dts: (seen_steps..now.steps).map(|k| f32::from_bits(log[(k % LOG) as usize])).collect(),
            rows: (seen_rows..now.samples).map(|k| (k, steps[(k % LOG) as usize])).collect(),
            stop: Stop::of(&now),
        };
        self.seen = (now.steps, now.samples);
        Ok(tick)
    }
}

fn schedule(every: f64, eps: f64) -> Schedule {
    let every_hi = every.min(f32::MAX as f64) as f32;
    let every_lo = if every.is_finite() { (every - every_hi as f64) as f32 } else { 0.0 };
    Schedule { every_hi, every_lo, eps: eps as f32, log_len: LOG, ring_len: LOG, one: 1.0, _pad: [0; 2] }
}

/// Matches `Rule` in `shaders/sph/clock_dt.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Rule {
    cfl: f32,
    cap: f32,
    limit: f32,
    _pad: f32,
}

/// A scheme's dt on the GPU: min(cfl bound, cap, limit) from the last
/// block of a bound's reduction, into the clock, which then advances: the
/// end of the step in one pass.
pub struct DtRule {
    kernel: Kernel,
    rule: Rule,
    buffer: wgpu::Buffer,
    /// One element: a bound reduced on the host (several ranks).
    one: wgpu::Buffer,
}

impl DtRule {
    pub fn new(gpu: &Gpu, cfl: f64, cap: f64) -> Result<Self> {
        let rule = Rule { cfl: cfl as f32, cap: cap.min(f32::MAX as f64) as f32, limit: f32::MAX, _pad: 0.0 };
        Ok(Self {
            kernel: Kernel::new(gpu, "clock_dt", "main", Dim::Two, Reducer::WORKGROUP, &[])?,
            buffer: gpu.params("dt rule", &rule),
            one: length_uniform(gpu, "one bound", 1),
            rule,
        })
    }

    /// No step longer than `limit` seconds from the next submission on.
    pub fn set_limit(&mut self, gpu: &Gpu, limit: f64) {
        let limit = limit.min(f32::MAX as f64) as f32;
        if limit != self.rule.limit {
            self.rule.limit = limit;
            gpu.queue.write_buffer(&self.buffer, 0, bytemuck::bytes_of(&self.rule));
        }
    }

    /// Records the end of a step whose bound is the minimum of `bound`
    /// (the elements `len`, a `Level` uniform, says: what
    /// `Reducer::record_but_last` returns).
    pub fn record(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        clock: &Clock,
        bound: (&wgpu::Buffer, &wgpu::Buffer),
    ) {
        let (values, len) = bound;
        self.kernel.run_groups(
            gpu,
            enc,
            &[
                ("clock", &clock.state),
                ("level", len),
                ("a", values),
                ("rule", &self.buffer),
                ("schedule", &clock.schedule),
                ("dt_log", &clock.dt_log),
                ("sample_steps", &clock.sample_steps),
            ],
            1,
        );
    }

    /// As `record`, for a bound that is the first element of `bound`.
    pub fn record_one(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, clock: &Clock, bound: &wgpu::Buffer) {
        self.record(gpu, enc, clock, (bound, &self.one));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<ClockState>("shared/clock.wgsl", "Clock");
        crate::gpu::assert_mirrors::<Schedule>("shared/advance.wgsl", "Schedule");
        crate::gpu::assert_mirrors::<Rule>("clock_dt.wgsl", "Rule");
    }
}
