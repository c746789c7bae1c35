//! The absorbing layers' kernel against the formula (`damping_factor`, f64):
//! random fluid and wall particles, two zones (one at each end, ramps of
//! opposite sense), some particles halo copies: only own fluid particles
//! inside a zone slow down, by exp(-strength t² dt).
use wgsph::case::{parse, Case};
use wgsph::particles::{CountUniform, Kind};
use wgsph::sph::{damping_factor, Damping, SphState};
use wgsph::Dim;

use crate::common::{gpu, random_particles, Rng};

#[test]
fn damping_matches_the_formula() {
    let mut rng = Rng::fresh("damping");
    let gpu = gpu();
    for dim in [Dim::Two, Dim::Three] {
        let d = dim.n();
        let (lo, hi) = if d == 2 { ("[0.0, 0.0]", "[2.0, 0.5]") } else { ("[0.0, 0.0, 0.0]", "[2.0, 0.5, 0.5]") };
        let text = format!(
            "dim = {d}\ndx = 0.02\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
             gravity = {}\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\nlo = {lo}\nhi = {hi}\n\
             [[damping]]\nx0 = 1.5\nx1 = 2.0\n[[damping]]\nx0 = 0.4\nx1 = 0.0\nstrength = 7.0\n",
            if d == 2 { "[0.0, -9.81]" } else { "[0.0, 0.0, -9.81]" }
        );
        let c: Case = parse(&text, &[]).unwrap();
        c.validate().unwrap();
        let host = random_particles(&mut rng, dim, 2000, [0.0; 3], [2.0, 0.5, 0.5]);
        let mut state = SphState::new(gpu, &c, &host).unwrap();
        let n = state.set.n;
        state.set.set_ranges(gpu, CountUniform::with_halo(n, 200..n - 300, n - 100));
        let before = state.set.download(gpu).unwrap();
        let dt = 0.01;
        let damping = Damping::new(gpu, &c, &state).unwrap().unwrap();
        let mut enc = gpu.encoder("damping twin");
        state.clock.write_dt(gpu, dt as f32);
        damping.record(gpu, &mut enc, &state);
        gpu.submit(enc);
        let after = state.set.download(gpu).unwrap();
        let mut slowed = 0;
        for i in 0..n as usize {
            let own_fluid = before.kind[i] == Kind::Fluid as u32 && state.set.is_owned(i as u32);
            let f = if own_fluid { damping_factor(&c, before.pos[i][0], dt) } else { 1.0 };
            slowed += (f < 1.0) as usize;
            for a in 0..d {
                let want = before.vel[i][a] as f64 * f;
                let got = after.vel[i][a] as f64;
                assert!((got - want).abs() <= 2e-6 * (1.0 + want.abs()), "{dim:?} particle {i}: {got} vs {want}");
            }
        }
        assert!(slowed > 300, "{dim:?}: {slowed} particles in the zones");
    }
}
