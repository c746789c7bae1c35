// The end of a step whose dt the GPU picks (one workgroup): the time-step
// bound is the minimum of the bound reduction's last block (`a`, at most
// ITEMS * WG partials, folded here rather than in a pass of its own), then
// dt = min(cfl bound, cap), or the limit when it is at most 1 % above
// that, and the clock advances (`advanced`). A bound of -1 (a non-finite
// particle) or -2 (a particle over max_speed) stops the run, as does a dt
// that is not positive; a stopped run takes dt = 0.

#import advance
#import reduce_block

struct Rule {
    cfl: f32,
    cap: f32,
    limit: f32,
    _pad: f32,
}

@group(0) @binding(0) var<storage, read_write> clock: Clock;
@group(0) @binding(1) var<storage, read> level: Level;
@group(0) @binding(2) var<storage, read> a: array<f32>;
@group(0) @binding(3) var<storage, read> rule: Rule;
@group(0) @binding(4) var<storage, read> schedule: Schedule;
@group(0) @binding(5) var<storage, read_write> dt_log: array<f32>;
@group(0) @binding(6) var<storage, read_write> sample_steps: array<u32>;

fn with_dt(now: Clock, b: f32) -> Clock {
    var c = now;
    var status = c.status;
    // The limit (what is left to the end) within 1 % above the free step
    // is taken whole: no sliver of a step is left (`sph::step_within`).
    let free = min(rule.cfl * b, rule.cap);
    let dt = select(free, rule.limit, rule.limit <= 1.01 * free);
    if status == 0u {
        if b == -1.0 {
            status = STOP_NON_FINITE;
        } else if b == -2.0 {
            status = STOP_TOO_FAST;
        } else if !(dt > 0.0) {
            status = STOP_DT_COLLAPSED;
        }
    }
    if status != 0u && c.status == 0u {
        c.stop_dt = dt;
    }
    c.status = status;
    c.dt = select(0.0, dt, status == 0u);
    return c;
}

@compute @workgroup_size(WG)
fn main(@builtin(local_invocation_index) lid: u32) {
    let b = tree(OP_MIN, fold(OP_MIN, 0u, lid), lid);
    if lid == 0u {
        clock = advanced(with_dt(clock, b), schedule);
    }
}
