//! The VMS monolithic scheme end to end from case files: the constriction
//! tank against rho g (H - y) (docs/vms.md reports RSE = 0.47 %), a tank
//! at rest for 1000 steps, the dam break against the experiment, and the case
//! rules of line walls.
#[path = "../kernels-tests/common.rs"]
#[allow(dead_code)]
mod common;

use std::path::{Path, PathBuf};

use wgsph::case::Case;

use common::gpu;

fn config(name: &str, sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    wgsph::case::load_case(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name), &sets).unwrap()
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// RSE of the final particles against rho0 g (H - y), recomputed here from
/// the downloaded state (not from summary.json's figure).
fn rse(case: &Case, parts: &wgsph::particles::HostParticles, level: f64) -> (f64, usize) {
    let (mut err, mut norm, mut n) = (0.0, 0.0, 0);
    for i in 0..parts.len() {
        if parts.kind[i] == 0 {
            let exact = case.physics.rho0 * 9.81 * (level - parts.pos[i][1]);
            err += (parts.pressure[i] as f64 - exact).powi(2);
            norm += exact * exact;
            n += 1;
        }
    }
    (err / norm, n)
}

/// After 100 steps the constriction tank holds rho g (H - y) with
/// RSE < 0.47 % (the seed's figure) at dx = 0.01, where the neck is two
/// particles wide and each of them has both walls within its support.
#[test]
fn constriction_tank_beats_the_seeds_pressure_error() {
    let c = config("hydrostatic_constriction_2d.toml", &[]);
    let out = out_dir("vms_constriction");
    let s = wgsph::run::run(gpu(), &c, "constriction", &out, false).unwrap();
    assert_eq!((s.scheme.as_str(), s.steps), ("vms", 100));
    let h = s.hydrostatic.expect("validation = \"hydrostatic\" reports the error");
    assert!(h.rse < 0.0047, "RSE {:.4} %", 100.0 * h.rse);
    // The same figure from the final snapshot read back independently.
    let parts = wgsph::io::read_vtu(&out.join("vtk/00002.vtu")).unwrap().particles;
    let (e, n) = rse(&c, &parts, 0.36);
    assert_eq!(n as u64, h.fluid_particles);
    assert!((e - h.rse).abs() < 1e-6 + 1e-3 * h.rse, "snapshot RSE {e} vs summary {}", h.rse);
    // The neck: fluid with a wall on either side within the support 2h.
    let support = 2.0 * c.h();
    let walls: Vec<[f64; 3]> = (0..parts.len()).filter(|&i| parts.kind[i] != 0).map(|i| parts.pos[i]).collect();
    let two_walls = (0..parts.len())
        .filter(|&i| parts.kind[i] == 0 && (0.16..0.22).contains(&parts.pos[i][1]))
        .filter(|&i| {
            let p = parts.pos[i];
            let near = |side: f64| {
                walls.iter().any(|w| (w[0] - p[0]) * side > 0.0 && (w[0] - p[0]).hypot(w[1] - p[1]) < support)
            };
            near(-1.0) && near(1.0)
        })
        .count();
    assert!(two_walls >= 10, "only {two_walls} neck particles see both walls");
    let solver = s.solver.unwrap();
    assert_eq!(solver["unconverged"].as_u64(), Some(0), "{solver}");
}

/// A tank of one-layer walls at rest for 1000 steps: the pressure stays
/// rho g (H' - y) (H' the top row, the Dirichlet surface) and nothing moves.
#[test]
fn vms_tank_at_rest_for_1000_steps() {
    let text = "dim = 2\ndx = 0.02\nvalidation = \"hydrostatic\"\n[domain]\nlo = [-0.05, -0.05]\nhi = [0.25, 0.25]\n\
                [physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"vms\"\n\
                [scheme.solver]\npreconditioner = \"jacobi\"\n[time]\nend = 1.0\ndt_max = 1e-3\n\
                [[fluid]]\nlo = [0.0, 0.0]\nhi = [0.2, 0.16]\n[[wall]]\ntype = \"line\"\nclosed = false\n\
                points = [[0.0, 0.16], [0.0, 0.0], [0.2, 0.0], [0.2, 0.16]]\n[output]\nvtk_interval = 0.5\n";
    let c: Case = wgsph::case::parse(text, &[]).unwrap();
    c.validate().unwrap();
    let out = out_dir("vms_tank_1000");
    let s = wgsph::run::run(gpu(), &c, "tank", &out, false).unwrap();
    assert_eq!(s.steps, 1000);
    // The last snapshot: at rest, and rho g (H' - y) up to the solver's
    // tolerance against the Dirichlet surface's level H'.
    let end = wgsph::io::read_vtu(&out.join("vtk/00002.vtu")).unwrap();
    assert!((end.time - 1.0).abs() < 1e-9);
    let (e, n) = rse(&c, &end.particles, 0.16 - 0.5 * c.dx);
    assert_eq!(n, 80);
    assert!(e < 1e-6, "RSE against H' {e}");
    let p = &end.particles;
    let fastest = (0..p.len()).filter(|&i| p.kind[i] == 0).map(|i| p.vel[i][0].hypot(p.vel[i][1])).fold(0.0, f32::max);
    assert!(fastest < 1e-4, "a particle moves at {fastest} m/s");
    let h = s.hydrostatic.unwrap();
    // Against the fill level H the error is the surface's half spacing.
    assert!(h.rse < 0.75 * (c.dx / 0.16f64).powi(2) * 1.05, "RSE {:.4} %", 100.0 * h.rse);
}

/// The Lobovský dam break at dx = 0.02 (H/15) to t = 0.9 s against the
/// experiment (validation/data/lobovsky2014): every solve converges in
/// few iterations, nothing leaves the tank, the fronts reach H2-H4 within
/// 12 % (the front is its leading particles, which lead or lag by a
/// layer), the impact at sensor 1 within 20 % and the quasi-static
/// pressure after it at least 40 % of the experiment's. The impact and
/// what follows are not converged at this spacing: solves to true
/// residuals of 1e-5, 3e-6, 1e-6 and 5e-7 put the impact at +5.5, +14.6,
/// +6.2 and +10.5 % and the post-impact mean at 0.70, 0.59, 0.37 and 0.55
/// (the experiment's band 0.53-0.92), while the fronts stay within 10 %
/// (VALIDATION.md). Before the collisions, the wet-wall rule and the
/// surface threshold of the thirteenth session the run stopped as
/// diverged at t = 0.39 s.
#[test]
fn vms_dam_break_agrees_with_the_experiment() {
    let c = config(
        "dam_break_lobovsky_vms_2d.toml",
        &["dx=0.02", "time.dt_max=1e-3", "time.end=0.9", "output.vtk_interval=0.9"],
    );
    let out = out_dir("vms_dam_break");
    let s = wgsph::run::run(gpu(), &c, "dam break", &out, false).unwrap();
    assert!(s.sim_time >= 0.9 - 1e-9, "stopped at t = {}", s.sim_time);
    assert_eq!(s.out_of_domain, 0);
    let solver = s.solver.unwrap();
    assert_eq!(solver["unconverged"], 0, "{solver}");
    let mean = solver["iterations"]["mean"].as_f64().unwrap();
    assert!(mean < 20.0, "{mean} iterations a solve");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/lobovsky2014");
    let f = wgsph::validate::validate_lobovsky(&out, &data).unwrap();
    for a in &f.front_arrival {
        assert!(a.rel_error.abs() < 0.12, "{}", f.report());
    }
    assert!(f.impact_rel_error.abs() < 0.20, "{}", f.report());
    assert!(f.sensor1_post_sim > 0.4 * f.sensor1_post_experiment, "{}", f.report());
    for name in ["P1", "H1", "H2", "H3", "H4"] {
        assert!(out.join("plots").join(format!("{name}.png")).exists());
    }
}

/// Case rules of the VMS scheme and its line walls, each refused with the
/// field and the fix.
#[test]
fn vms_case_rules_name_the_field_and_the_fix() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hydrostatic_constriction_2d.toml");
    let refused = |sets: &[&str], expect: &str| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let err = format!("{:#}", wgsph::case::load_case(&file, &sets).unwrap_err());
        assert!(err.contains(expect), "{sets:?}: {err}");
    };
    refused(&["scheme.type=\"isph\""], "only the VMS scheme's Dirichlet walls");
    refused(&["scheme.solver.method=\"cg\""], "set `scheme.solver.method = \"bicgstab\"`");
    refused(&["scheme.c1=0"], "`scheme.c1` must be positive");
    refused(&["wall.0.points=[[0.0, 0.0], [0.0, 0.0], [0.3, 0.0]]"], "points 0 and 1 coincide");
    refused(&["wall.0.points=[[0.0, 0.0], [0.3, 0.0]]"], "needs at least 3 points");
    refused(&["wall.0.points=[[0.0, 0.0], [0.3, 0.0], [0.9, 0.4]]"], "outside the domain");
}
