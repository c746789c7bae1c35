//! The inundation maps' kernel against a plain-Rust twin: random fluid and
//! wall particles over a terrain (a 2D profile, a 3D grid), some of them
//! halo copies; per map cell the highest water surface (z + dx/2, in f32
//! as the kernel sums it) less the ground, and the highest speed, over the
//! own fluid particles only.
use wgsph::case::{parse, Case};
use wgsph::particles::{CountUniform, Kind};
use wgsph::sph::{Inundation, SphState};
use wgsph::Dim;

use crate::common::{gpu, random_particles, Rng};

#[test]
fn inundation_maps_match_the_twin() {
    let mut rng = Rng::fresh("inundation");
    let gpu = gpu();
    let dir = std::env::temp_dir().join("wgsph-inundation-twin");
    std::fs::create_dir_all(&dir).unwrap();
    let asc = dir.join("ground.asc");
    let mut grid = String::from("ncols 4\nnrows 3\nxllcenter 0.0\nyllcenter 0.0\ncellsize 0.2\n");
    for j in 0..3 {
        let row: Vec<String> = (0..4).map(|i| format!("{}", 0.01 * (i + 2 * j) as f64)).collect();
        grid.push_str(&row.join(" "));
        grid.push('\n');
    }
    std::fs::write(&asc, grid).unwrap();
    for dim in [Dim::Two, Dim::Three] {
        let d = dim.n();
        let dx = 0.02;
        let (lo, hi, terrain) = match dim {
            Dim::Two => ([0.0, -0.1, 0.0], [0.6, 0.5, 0.0], "profile = [[0.0, 0.0], [0.6, 0.06]]".to_string()),
            Dim::Three => ([0.0, 0.0, -0.1], [0.6, 0.4, 0.5], format!("grid = \"{}\"", asc.display())),
        };
        let v = |a: &[f64; 3]| format!("{:?}", &a[..d]);
        let text = format!(
            "dim = {d}\ndx = {dx}\n[domain]\nlo = {}\nhi = {}\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
             gravity = {}\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\nlo = {}\nhi = {}\n\
             [[wall]]\ntype = \"terrain\"\n{terrain}\n[output.inundation]\ncell = 0.05\n",
            v(&lo),
            v(&hi),
            if d == 2 { "[0.0, -9.81]" } else { "[0.0, 0.0, -9.81]" },
            v(&lo),
            v(&hi),
        );
        let c: Case = parse(&text, &[]).unwrap();
        c.validate().unwrap();
        let host = random_particles(&mut rng, dim, 3000, lo, hi);
        let mut state = SphState::new(gpu, &c, &host).unwrap();
        let n = state.set.n;
        let ranges = CountUniform::with_halo(n, 300..n - 200, n - 100);
        state.set.set_ranges(gpu, ranges);
        let maps = Inundation::new(gpu, &c, &state).unwrap().unwrap();
        let mut enc = gpu.encoder("inundation twin");
        maps.record(gpu, &mut enc, &state);
        gpu.submit(enc);
        let got = maps.maps(gpu, &state).unwrap();

        let sorted = state.set.download(gpu).unwrap();
        let ground = c.ground().unwrap().unwrap();
        let cell = 0.05;
        let (nx, ny) = (got.nx, got.ny);
        assert_eq!(nx, 12);
        assert_eq!(ny, if d == 3 { 8 } else { 1 });
        let (mut top, mut fast) = (vec![f32::NEG_INFINITY; nx * ny], vec![f32::NEG_INFINITY; nx * ny]);
        for i in 0..n as usize {
            if sorted.kind[i] != Kind::Fluid as u32 || !state.set.is_owned(i as u32) {
                continue;
            }
            let q = sorted.pos[i];
            let (ix, iy) = (
                ((q[0] - lo[0]) / cell).floor() as usize,
                if d == 3 { ((q[1] - lo[1]) / cell).floor() as usize } else { 0 },
            );
            let k = iy * nx + ix;
            // The kernel's f32 sum: hi + lo relative to the origin, plus dx/2.
            let rel = (q[d - 1] - lo[d - 1]) as f32 + (0.5 * dx) as f32;
            top[k] = top[k].max(rel);
            let s = sorted.vel[i][..d].iter().map(|x| x * x).sum::<f32>().sqrt();
            fast[k] = fast[k].max(s);
        }
        let mut wet = 0;
        for k in 0..nx * ny {
            let at = [lo[0] + ((k % nx) as f64 + 0.5) * cell, lo[1] + ((k / nx) as f64 + 0.5) * cell];
            let g = ground.height(&at[..d - 1]);
            assert!((got.ground[k] - g).abs() < 1e-12);
            if top[k] == f32::NEG_INFINITY {
                assert!(got.depth[k].is_nan() && got.speed[k].is_nan(), "{dim:?} cell {k}: dry in the twin");
                continue;
            }
            wet += 1;
            let depth = (lo[d - 1] + top[k] as f64 - g).max(0.0);
            assert!((got.depth[k] - depth).abs() < 1e-5, "{dim:?} cell {k}: depth {} vs {depth}", got.depth[k]);
            assert!((got.speed[k] - fast[k] as f64).abs() < 1e-6 * (1.0 + fast[k] as f64), "{dim:?} cell {k}: speed");
        }
        assert!(wet > nx * ny / 2, "{dim:?}: {wet} wet cells");
        assert_eq!(got.wet(), wet);
    }
}
