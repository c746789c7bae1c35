//! The end of a step on the clock: dt from the last block of the bound's
//! reduction against the host's minimum, the clock advanced by it, and a
//! flagged bound stopping the run with dt 0.
use wgsph::linalg::{Reducer, Reduction};
use wgsph::sph::clock::{Clock, DtRule, Stop};

use crate::common::{gpu, Rng};

#[test]
fn dt_rule_folds_the_bound_and_advances_the_clock() {
    let gpu = gpu();
    let mut rng = Rng::fresh("dt rule");
    for n in [1usize, 1000, 1024, 1025, 5000, 300_000] {
        let mut bound: Vec<f32> = (0..n).map(|_| rng.range(1e-3, 1.0) as f32).collect();
        let reducer = Reducer::new(gpu, n as u32).unwrap();
        let mut rule = DtRule::new(gpu, 0.25, 1.0).unwrap();
        let mut clock = Clock::new(gpu).unwrap();
        let step = |bound: &[f32], clock: &Clock, rule: &DtRule| {
            let buf = gpu.storage_init("bound", bound).unwrap();
            let mut enc = gpu.encoder("step end");
            let last = reducer.record_but_last(gpu, &mut enc, Reduction::Min, &buf);
            rule.record(gpu, &mut enc, clock, last);
            gpu.submit(enc);
            clock.now(gpu).unwrap()
        };
        let min = bound.iter().copied().fold(f32::MAX, f32::min);
        let now = step(&bound, &clock, &rule);
        assert_eq!(now.dt, 0.25 * min, "n={n}: dt");
        assert_eq!((now.steps, now.t_hi), (1, 0.25 * min), "n={n}: the clock advanced by dt");

        // The limit caps dt; the log holds both steps.
        rule.set_limit(gpu, 1e-5);
        let now = step(&bound, &clock, &rule);
        assert_eq!((now.dt, now.steps), (1e-5, 2), "n={n}: limited");
        assert_eq!(clock.read(gpu).unwrap().dts, [0.25 * min, 1e-5], "n={n}: dt log");

        // A limit within 1 % above the free step is taken whole (no sliver of
        // a step is left at the end); 2 % above it is not.
        let free = 0.25 * min;
        for (limit, want) in [(free * 1.005, free * 1.005), (free * 1.02, free)] {
            rule.set_limit(gpu, limit as f64);
            assert_eq!(step(&bound, &clock, &rule).dt, want, "n={n}: limit {limit} over {free}");
            assert_eq!(wgsph::sph::step_within(free as f64, limit as f64) as f32, want, "the host's rule");
        }

        // A non-finite particle anywhere stops the run: dt 0, no step counted.
        bound[rng.below(n)] = -1.0;
        let now = step(&bound, &clock, &rule);
        assert_eq!((Stop::of(&now), now.dt, now.steps), (Some(Stop::NonFinite), 0.0, 4), "n={n}: stop");
    }
}
