// The end of a step on the clock (`clock.wgsl`), for the kernels that
// close a step: `clock_advance` (dt from the host) and `clock_dt` (dt from
// the GPU's bound).

#import clock

struct Schedule {
    // The probe interval, double-single.
    every_hi: f32,
    every_lo: f32,
    eps: f32,
    log_len: u32,
    ring_len: u32,
    one: f32,
    _pad0: u32,
    _pad1: u32,
}

// hi + lo of a + b for double-single scalars.
fn ds_sum(a_hi: f32, a_lo: f32, b_hi: f32, b_lo: f32, one: f32) -> vec2<f32> {
    let s = a_hi + b_hi;
    let bb = s * one - a_hi;
    let e = (a_hi - (s - bb) * one) + (b_hi - bb) + a_lo + b_lo;
    let hi = s + e;
    return vec2<f32>(hi, e - (hi * one - s));
}

// The clock after a step: time and step count advance by the step's dt, which is
// logged; then a probe row is due when t has reached the next probe time
// (within eps), which moves on past t. The including kernel declares
// `dt_log: array<f32>` and `sample_steps: array<u32>` (read_write).
fn advanced(now: Clock, s: Schedule) -> Clock {
    var c = now;
    if c.status == 0u && c.dt > 0.0 {
        let t = ds_sum(c.t_hi, c.t_lo, c.dt, 0.0, s.one);
        c.t_hi = t.x;
        c.t_lo = t.y;
        dt_log[c.steps % s.log_len] = c.dt;
        c.steps += 1u;
    }
    // t - next, accurate near 0 (Sterbenz on the high words).
    let behind = (c.t_hi - c.next_hi) + (c.t_lo - c.next_lo);
    c.due = u32(behind >= -s.eps);
    if c.due == 1u {
        sample_steps[c.samples % s.ring_len] = c.steps;
        c.samples += 1u;
        // At most one row a step, as many intervals skipped as t passed
        // (bounded: an interval far below dt gives a row every step).
        for (var k = 0u; k < 64u; k++) {
            let next = ds_sum(c.next_hi, c.next_lo, s.every_hi, s.every_lo, s.one);
            c.next_hi = next.x;
            c.next_lo = next.y;
            if (c.t_hi - c.next_hi) + (c.t_lo - c.next_lo) < -s.eps {
                break;
            }
        }
        if (c.t_hi - c.next_hi) + (c.t_lo - c.next_lo) >= -s.eps {
            c.next_hi = c.t_hi + s.every_hi;
            c.next_lo = 0.0;
        }
    }
    return c;
}
