//! Long runs of a tank at rest: 10⁵ WCSPH steps, 10⁴ ISPH and 10⁴ VMS
//! steps, and what must not drift over them. Not in `.ci/run` (about ten
//! minutes here); run with `cargo test --release --test drift -- --ignored
//! --nocapture`; the figures are in VALIDATION.md.
//!
//! The bounds, in the units `summary.json` reports them:
//! - no fluid particle leaves the domain and the run completes (nothing
//!   leaks through the walls or blows up);
//! - kinetic energy below 1e-4 M g H: a rms speed under 1.5 % of
//!   sqrt(2 g H) (3 cm/s at H = 0.5 m), the settling noise of a column
//!   started hydrostatic, not a flow;
//! - the centre of mass within 0.5 % of H of where it started, and Σ m/ρ
//!   within 1 % of Σ m/ρ0: WCSPH's sound speed makes ρ g H / (ρ0 c0²)
//!   about 1/200, so its column may shorten by half a percent; the
//!   incompressible schemes hold the volume by construction;
//! - the pressure's RSE against ρ0 g (H − y) below 1 % (WCSPH) and 0.5 %
//!   (ISPH, VMS), what the short validation runs reach, so it does not grow.
#[path = "../kernels-tests/common.rs"]
#[allow(dead_code)]
mod common;

use std::path::Path;

use wgsph::case::{load_case, Case};

struct Bounds {
    steps: u64,
    rse: f64,
}

fn long_run(file: &str, sets: &[&str], bounds: Bounds) {
    let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    sets.push("validation=\"hydrostatic\"".into());
    let case: Case = load_case(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(file), &sets).unwrap();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("drift").join(file);
    let _ = std::fs::remove_dir_all(&out);
    let s = wgsph::run::run(common::gpu(), &case, file, &out, false).unwrap();
    let h = s.hydrostatic.expect("validation = hydrostatic");
    eprintln!(
        "{file}: {} steps, t = {:.3} s, {} fluid, RSE {:.3e}, largest error {:.3e}, kinetic {:.2e}, centre sunk {:.2e}, \
         volume {:+.2e}, {:.0} s",
        s.steps, s.sim_time, h.fluid_particles, h.rse, h.max_error, h.kinetic, h.centre_drop, h.volume_change, s.wall_time_s
    );
    assert!(s.steps >= bounds.steps, "{} steps", s.steps);
    assert_eq!(s.out_of_domain, 0);
    assert_eq!(h.fluid_particles as usize, s.particles.fluid, "fluid lost");
    assert!(h.kinetic < 1e-4, "kinetic energy {:e} M g H", h.kinetic);
    assert!(h.centre_drop.abs() < 5e-3, "centre of mass moved {:e} H", h.centre_drop);
    assert!(h.volume_change.abs() < 1e-2, "volume changed by {:e}", h.volume_change);
    assert!(h.rse < bounds.rse, "RSE {:e}", h.rse);
}

#[test]
#[ignore = "about five minutes: run with --ignored"]
fn wcsph_tank_at_rest_for_1e5_steps() {
    let sets = ["dx=0.04", "domain.lo=[-0.2,-0.2]", "domain.hi=[1.2,0.8]", "time.end=40", "output.probe_interval=0.1"];
    long_run("hydrostatic_2d.toml", &sets, Bounds { steps: 100_000, rse: 1e-2 });
}

#[test]
#[ignore = "about two minutes: run with --ignored"]
fn isph_tank_at_rest_for_1e4_steps() {
    let sets = ["dx=0.04", "domain.lo=[-0.2,-0.2]", "domain.hi=[1.2,0.8]", "time.dt_max=1e-3", "time.end=10"];
    long_run("hydrostatic_isph_2d.toml", &sets, Bounds { steps: 10_000, rse: 5e-3 });
}

#[test]
#[ignore = "about five minutes: run with --ignored"]
fn vms_tank_at_rest_for_1e4_steps() {
    let sets = ["dx=0.015", "time.dt_max=1e-3", "time.end=10", "output.probe_interval=0.1"];
    long_run("hydrostatic_constriction_2d.toml", &sets, Bounds { steps: 10_000, rse: 5e-3 });
}
