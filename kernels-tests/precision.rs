//! Positions keep their precision kilometres from the origin: 10^4 steps of
//! 1e-4 m at x = 5000 m land within 1e-5 m of the exact result.
use wgsph::particles::{Drift, HostParticles, Kind, ParticleSet};
use wgsph::Dim;

use crate::common::{gpu, Rng};

#[test]
fn drift_keeps_sub_micron_precision_at_5_km() {
    let gpu = gpu();
    let mut rng = Rng::fresh("precision");
    let steps = 10_000u32;
    let dt = 1e-4f32;
    for dim in [Dim::Two, Dim::Three] {
        let mut host = HostParticles::default();
        host.push([5000.0, 0.25, 0.5], [1.0, 0.0, 0.0], 1000.0, 1.0, Kind::Fluid);
        for _ in 0..999 {
            let p = [rng.range(0.0, 6000.0), rng.range(0.0, 3000.0), rng.range(0.0, 100.0)];
            let v = [rng.range(-3.0, 3.0) as f32, rng.range(-3.0, 3.0) as f32, rng.range(-1.0, 1.0) as f32];
            host.push(p, v, 1000.0, 1.0, Kind::Fluid);
        }
        let set = ParticleSet::upload(gpu, dim, [0.0; 3], &host).unwrap();
        let drift = Drift::new(gpu, dim).unwrap();
        drift.set_dt(gpu, dt);
        let mut enc = gpu.encoder("drift");
        drift.record(gpu, &mut enc, &set, steps);
        gpu.submit(enc);
        let out = set.download(gpu).unwrap();
        let mut worst = 0.0f64;
        for i in 0..host.len() {
            for a in 0..dim.n() {
                // The step the GPU takes is the f32 product v * dt.
                let step = (host.vel[i][a] * dt) as f64;
                let exact = host.pos[i][a] + steps as f64 * step;
                worst = worst.max((out.pos[i][a] - exact).abs());
            }
        }
        assert!(worst < 1e-5, "{dim:?}: worst error {worst} m");
        let x = out.pos[0][0];
        assert!((x - 5001.0).abs() < 1e-5, "{dim:?}: x = {x}");
    }
    // The test discriminates: plain f32 positions cannot even take the step.
    let mut x = 5000.0f32;
    for _ in 0..steps {
        x += dt;
    }
    assert!((x as f64 - 5001.0).abs() > 0.5, "f32 reached {x}");
}
