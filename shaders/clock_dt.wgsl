// The step's dt from the reduced time-step bound (one thread):
// dt = min(cfl bound, cap, limit). A bound of -1 (a non-finite particle) or
// -2 (a particle over max_speed) stops the run, as does a dt that is not
// positive; a stopped run takes dt = 0.

#import clock

struct Rule {
    cfl: f32,
    cap: f32,
    limit: f32,
    _pad: f32,
}

@group(0) @binding(0) var<storage, read_write> clock: Clock;
@group(0) @binding(1) var<storage, read> bound: array<f32>;
@group(0) @binding(2) var<storage, read> rule: Rule;

@compute @workgroup_size(1)
fn main() {
    let b = bound[0];
    var status = clock.status;
    let dt = min(min(rule.cfl * b, rule.cap), rule.limit);
    if status == 0u {
        if b == -1.0 {
            status = STOP_NON_FINITE;
        } else if b == -2.0 {
            status = STOP_TOO_FAST;
        } else if !(dt > 0.0) {
            status = STOP_DT_COLLAPSED;
        }
    }
    if status != 0u && clock.status == 0u {
        clock.stop_dt = dt;
    }
    clock.status = status;
    clock.dt = select(0.0, dt, status == 0u);
}
