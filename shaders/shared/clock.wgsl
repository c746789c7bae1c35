// The simulation clock on the GPU, so a run records many steps per
// submission and the host reads back only when it has something to write.
// Mirrors `sph::clock::ClockState`. The time is double-single (`ds.wgsl`):
// it decides when a probe row is due; the host keeps its own f64 sum of
// the steps' dt, read back from `dt_log`.

struct Clock {
    t_hi: f32,
    t_lo: f32,
    // This step's dt: set by the scheme (a kernel, or the host), 0 once the
    // run has stopped.
    dt: f32,
    // 0 while running, else why the run stopped (`STOP_*`); later steps then
    // take dt = 0 and are not counted.
    status: u32,
    // Steps taken (`dt_log[k % LOG]` is step k's dt).
    steps: u32,
    // Probe rows written (row k holds the probes at step `sample_steps[k % RING]`).
    samples: u32,
    // 1 when `advance` found a probe row due: the probe kernel writes row
    // `samples - 1`.
    due: u32,
    next_hi: f32,
    next_lo: f32,
    // The dt the step that stopped the run would have taken.
    stop_dt: f32,
    _pad0: u32,
    _pad1: u32,
}

const STOP_NON_FINITE: u32 = 1u;
const STOP_TOO_FAST: u32 = 2u;
const STOP_DT_COLLAPSED: u32 = 3u;
