//! The piston kernel against its twin: the particles of the paddle's id
//! range (own or halo copies: both sides must move alike) move by the
//! path's displacement along x and take its velocity; every other particle
//! keeps its bits.
use wgsph::case::{parse, Case};
use wgsph::sph::{Goring, Pistons, SphState};
use wgsph::Dim;

use crate::common::{gpu, random_particles, Rng};

#[test]
fn piston_moves_its_id_range_by_the_path() {
    let mut rng = Rng::fresh("piston");
    let gpu = gpu();
    for dim in [Dim::Two, Dim::Three] {
        let d = dim.n();
        let (lo, hi, plo, phi) = if d == 2 {
            ("[0.0, 0.0]", "[1.0, 0.5]", "[0.0, 0.0]", "[0.06, 0.3]")
        } else {
            ("[0.0, 0.0, 0.0]", "[1.0, 0.5, 0.5]", "[0.0, 0.0, 0.0]", "[0.06, 0.5, 0.3]")
        };
        let text = format!(
            "dim = {d}\ndx = 0.02\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
             gravity = {}\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\nlo = {lo}\nhi = {hi}\n\
             [[wall]]\ntype = \"piston\"\nlo = {plo}\nhi = {phi}\nheight = 0.05\ndepth = 0.2\n",
            if d == 2 { "[0.0, -9.81]" } else { "[0.0, 0.0, -9.81]" }
        );
        let c: Case = parse(&text, &[]).unwrap();
        c.validate().unwrap();
        let host = random_particles(&mut rng, dim, 1500, [0.0; 3], [0.5; 3]);
        let ids = 300..700u32;
        let state = SphState::new(gpu, &c, &host).unwrap();
        let before = state.set.download(gpu).unwrap();
        let mut pistons = Pistons::new(gpu, &c, &state, std::slice::from_ref(&ids)).unwrap().unwrap();
        let t = 1.2;
        let mut enc = gpu.encoder("piston twin");
        pistons.advance(gpu, &mut enc, &state, t).unwrap();
        gpu.submit(enc);
        let after = state.set.download(gpu).unwrap();
        let path = Goring::new(0.05, 0.2, 9.81);
        let x = path.advance(0.0, 0.0, t);
        assert!((pistons.displacement()[0] - x).abs() < 1e-12);
        assert!(x > 0.1 * path.stroke(), "the paddle has moved by t = {t}: {x}");
        let speed = path.speed(x, t) as f32;
        for i in 0..before.len() {
            if ids.contains(&before.id[i]) {
                assert!((after.pos[i][0] - before.pos[i][0] - x).abs() < 1e-6, "{dim:?} particle {i}: moved");
                for a in 1..d {
                    assert_eq!(after.pos[i][a], before.pos[i][a]);
                }
                assert_eq!(after.vel[i][0], speed);
                assert!(after.vel[i][1..d].iter().all(|&v| v == 0.0));
            } else {
                assert_eq!(after.pos[i], before.pos[i], "{dim:?} particle {i} is not the paddle's");
                assert_eq!(after.vel[i], before.vel[i]);
            }
        }
    }
}
