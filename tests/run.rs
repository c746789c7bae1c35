//! End-to-end runs from case text to outputs: hydrostatic tanks in 2D and
//! 3D against p = rho0 g (H - y), the Lobovsky dam break's front arrival
//! against the experiment, the output files read back with an independent
//! XML parser, and one test per case-file rule.
#[path = "../kernels-tests/common.rs"]
#[allow(dead_code)]
mod common;

use std::path::{Path, PathBuf};

use base64::Engine as _;
use wgsph::case::{parse, Case};

use common::gpu;

fn case(text: &str, sets: &[&str]) -> anyhow::Result<Case> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let c: Case = parse(text, &sets)?;
    c.validate()?;
    Ok(c)
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// (header, rows) of a probes.csv.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    (header, rows)
}

/// Point fields of a .vtu, decoded with roxmltree and base64 (not the writer's code).
struct Vtu {
    points: Vec<[f64; 3]>,
    pressure: Vec<f32>,
    kind: Vec<i32>,
    id: Vec<u32>,
    velocity: Vec<f32>,
}

fn decode(node: roxmltree::Node) -> Vec<u8> {
    let raw = base64::engine::general_purpose::STANDARD.decode(node.text().unwrap().trim()).unwrap();
    let len = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    assert_eq!(raw.len(), 8 + len, "header length");
    raw[8..].to_vec()
}

fn read_vtu(path: &Path) -> Vtu {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("type"), Some("UnstructuredGrid"));
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    let n: usize = piece.attribute("NumberOfPoints").unwrap().parse().unwrap();
    let array = |name: &str| {
        doc.descendants().find(|x| x.has_tag_name("DataArray") && x.attribute("Name") == Some(name)).unwrap()
    };
    let f32s = |b: Vec<u8>| b.chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect::<Vec<_>>();
    let pts: Vec<f64> = decode(array("Points")).chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    let v = Vtu {
        points: pts.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
        pressure: f32s(decode(array("pressure"))),
        kind: decode(array("kind")).chunks(4).map(|c| i32::from_le_bytes(c.try_into().unwrap())).collect(),
        id: decode(array("id")).chunks(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect(),
        velocity: f32s(decode(array("velocity"))),
    };
    assert_eq!(v.points.len(), n);
    assert_eq!(v.pressure.len(), n);
    assert_eq!(v.velocity.len(), 3 * n);
    v
}

const TANK_2D: &str = r#"
dim = 2
dx = 0.02
[domain]
lo = [-0.1, -0.1]
hi = [0.5, 0.5]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [0.0, -9.81]
[scheme]
type = "wcsph"
alpha = 0.02
[time]
end = 0.6
[[fluid]]
lo = [0.0, 0.0]
hi = [0.4, 0.3]
[[wall]]
type = "tank"
lo = [0.0, 0.0]
hi = [0.4, 0.4]
[output]
vtk_interval = 0.3
probe_interval = 0.05
[[probe]]
type = "pressure"
name = "bottom"
at = [0.2, 0.05]
[[probe]]
type = "level"
name = "level"
at = [0.2]
"#;

/// RMS and largest |p - rho0 g (H - y)| over fluid particles below the top
/// two layers, relative to rho0 g H.
fn hydrostatic_error(v: &Vtu, vertical: usize, h: f64, dx: f64) -> (f64, f64) {
    let rgh = 1000.0 * 9.81 * h;
    let (mut sum, mut n, mut worst) = (0.0, 0, 0.0f64);
    for i in 0..v.points.len() {
        let y = v.points[i][vertical];
        if v.kind[i] == 0 && y < h - 2.0 * dx {
            let e = (v.pressure[i] as f64 - 1000.0 * 9.81 * (h - y)).abs() / rgh;
            sum += e * e;
            n += 1;
            worst = worst.max(e);
        }
    }
    ((sum / n as f64).sqrt(), worst)
}

#[test]
fn hydrostatic_tank_2d_holds_rho_g_h_minus_y() {
    let c = case(TANK_2D, &[]).unwrap();
    let out = out_dir("hydrostatic_2d");
    let s = wgsph::run::run(gpu(), &c, "tank", &out, false).unwrap();
    assert_eq!(s.status, "completed");
    assert_eq!(s.particles.fluid, 20 * 15);
    assert!((s.sim_time - 0.6).abs() < 1e-9);
    // Snapshots at 0, 0.3, 0.6 s, read back independently.
    let pvd = std::fs::read_to_string(out.join("vtk/series.pvd")).unwrap();
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    let files: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .map(|n| n.attribute("file").unwrap().to_string())
        .collect();
    assert_eq!(files.len(), 3);
    let last = read_vtu(&out.join("vtk").join(&files[2]));
    assert_eq!(last.points.len(), s.particles.total);
    let mut ids = last.id.clone();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), s.particles.total, "ids unique");
    let (rms, worst) = hydrostatic_error(&last, 1, 0.3, 0.02);
    eprintln!("2D hydrostatic: rms {rms:.4}, worst {worst:.4} of rho g H");
    assert!(rms < 0.012 && worst < 0.025, "pressure error rms {rms}, worst {worst} of rho g H");
    let speed = last.velocity.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
    assert!(speed < 0.05, "tank at rest moves at {speed} m/s");
    // Probes: bottom pressure rho g (H - 0.05), level H, no drift over time.
    let (header, rows) = read_csv(&out.join("probes.csv"));
    assert_eq!(header, ["time", "bottom", "level"]);
    // No drift once the start-up waves have passed.
    let late: Vec<f64> = rows[4..].iter().map(|r| r[1]).collect();
    let spread = late.iter().copied().fold(f64::MIN, f64::max) - late.iter().copied().fold(f64::MAX, f64::min);
    assert!(spread < 0.005 * 1000.0 * 9.81 * 0.25, "bottom pressure drifts by {spread} Pa");
    assert_eq!(rows.len(), 13);
    let want = 1000.0 * 9.81 * 0.25;
    for r in &rows[4..] {
        eprintln!("t={:.2} bottom {:.1} (want {want:.1}) level {:.4}", r[0], r[1], r[2]);
        assert!((r[1] - want).abs() < 0.02 * want, "t={} bottom pressure {} vs {want}", r[0], r[1]);
        assert!((r[2] - 0.3).abs() < 0.011, "t={} level {}", r[0], r[2]);
    }
}

#[test]
fn hydrostatic_tank_3d() {
    let text = r#"
dim = 3
dx = 0.025
[domain]
lo = [-0.1, -0.1, -0.1]
hi = [0.3, 0.3, 0.3]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [0.0, 0.0, -9.81]
[scheme]
type = "wcsph"
alpha = 0.02
[time]
end = 0.15
[[fluid]]
lo = [0.0, 0.0, 0.0]
hi = [0.15, 0.15, 0.15]
[[wall]]
type = "tank"
lo = [0.0, 0.0, 0.0]
hi = [0.15, 0.15, 0.2]
[output]
vtk_interval = 0.15
probe_interval = 0.05
[[probe]]
type = "level"
name = "level"
at = [0.075, 0.075]
"#;
    let c = case(text, &[]).unwrap();
    let out = out_dir("hydrostatic_3d");
    let s = wgsph::run::run(gpu(), &c, "tank3d", &out, false).unwrap();
    assert_eq!(s.particles.fluid, 6 * 6 * 6);
    let v = read_vtu(&out.join("vtk/00001.vtu"));
    let (rms, worst) = hydrostatic_error(&v, 2, 0.15, 0.025);
    eprintln!("3D hydrostatic: rms {rms:.4}, worst {worst:.4} of rho g H");
    assert!(rms < 0.012 && worst < 0.025, "3D pressure error rms {rms}, worst {worst} of rho g H");
    let (_, rows) = read_csv(&out.join("probes.csv"));
    assert!((rows.last().unwrap()[1] - 0.15).abs() < 0.013);
}

fn config(name: &str, sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    wgsph::case::load_case(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name), &sets).unwrap()
}

#[test]
fn obstacle_dam_break_3d_runs_and_keeps_its_water() {
    let c = config("dam_break_obstacle_3d.toml", &["dx=0.05", "time.end=0.1", "output.vtk_interval=0.1"]);
    let out = out_dir("obstacle_3d");
    let s = wgsph::run::run(gpu(), &c, "obstacle", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let v = read_vtu(&out.join("vtk/00001.vtu"));
    // The column has started to fall: its top is lower, its front further.
    let fluid: Vec<_> = (0..v.points.len()).filter(|&i| v.kind[i] == 0).map(|i| v.points[i]).collect();
    let top = fluid.iter().map(|p| p[2]).fold(f64::MIN, f64::max);
    let front = fluid.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
    assert!(top < 0.29 && front > 0.41, "top {top}, front {front}");
}

/// The front reaches H2, H3, H4 (h/H > 0.02) at t sqrt(g/H) = 1.03, 1.66,
/// 2.17 in the experiment. At dx = H/15 the SPH front may lead by a
/// particle layer; 8 % (about 0.015 s at H4) covers that and the
/// experiment's own run-to-run spread. The validation figures are written
/// and the quasi-static pressure after the impact lies in the experiment's
/// band.
#[test]
fn dam_break_front_reaches_the_gauges_on_time() {
    let c = config(
        "dam_break_lobovsky_2d.toml",
        &["dx=0.02", "time.end=0.9", "output.vtk_interval=0.9", "output.probe_interval=0.002"],
    );
    let out = out_dir("dam_break");
    wgsph::run::run(gpu(), &c, "dam", &out, false).unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/lobovsky2014");
    let f = wgsph::validate::validate_lobovsky(&out, &data).unwrap();
    assert!(f.sensor1_post_within_band, "{}", f.report());
    assert!(f.gauge_rms.iter().all(|g| g.rms < 0.06), "{}", f.report());
    for name in ["P1", "P2", "P3", "P4", "H1", "H2", "H3", "H4"] {
        assert!(out.join("plots").join(format!("{name}.png")).exists());
    }
    // Frames every 0.05 s from [output.render], t = 0 to 0.9 s.
    let frames = std::fs::read_dir(out.join("frames")).unwrap().count();
    assert_eq!(frames, 19);
    let (header, rows) = read_csv(&out.join("probes.csv"));
    let scale = (9.81f64 / 0.3).sqrt();
    for (gauge, want) in [("H2", 1.03), ("H3", 1.66), ("H4", 2.17)] {
        let col = header.iter().position(|h| h == gauge).unwrap();
        let t = rows.iter().find(|r| r[col] / 0.3 > 0.02).map(|r| r[0] * scale).unwrap_or(f64::INFINITY);
        assert!((t - want).abs() < 0.08 * want, "{gauge}: front at t*sqrt(g/H) = {t:.3}, experiment {want}");
    }
}

/// Steps recorded many to a submission (dt picked on the GPU, probe rows
/// scheduled there) give the bits of one step a submission with the clock
/// read back after each: probes, the last snapshot and the step count. The
/// collapsing column with an absorbing layer exercises every per-step pass
/// that reads the clock's dt.
#[test]
fn steps_batched_on_the_gpu_give_the_bits_of_one_step_a_submission() {
    let sets = ["fluid.0.hi=[0.2, 0.3]", "time.end=0.08", "output.probe_interval=0.001", "output.vtk_interval=0.04"];
    let text = format!("{TANK_2D}[[damping]]\nx0 = 0.3\nx1 = 0.4\nstrength = 5.0\n");
    let c = case(&text, &sets).unwrap_or_else(|e| panic!("{e:#}"));
    let run = |k: u32| {
        let out = out_dir(&format!("batched_{k}"));
        let opts = wgsph::run::RunOptions { steps_per_submit: Some(k), ..Default::default() };
        let s = wgsph::run::run_with(gpu(), &c, "batched", &out, opts).unwrap_or_else(|e| panic!("{e:#}"));
        let csv = std::fs::read_to_string(out.join("probes.csv")).unwrap();
        (s, csv, read_vtu(&out.join("vtk/00002.vtu")))
    };
    let (one, csv_one, last_one) = run(1);
    let (many, csv_many, last_many) = run(254);
    assert_eq!(one.steps, many.steps);
    assert_eq!(one.step_batches, one.steps, "one step a submission");
    assert!(many.step_batches * 10 < many.steps, "{} batches for {} steps", many.step_batches, many.steps);
    assert!(one.probe_samples > 70, "{} probe rows", one.probe_samples);
    assert_eq!(csv_one, csv_many, "probes.csv");
    let bits = |v: &Vtu| (v.points.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>(), v.pressure.clone());
    assert_eq!(bits(&last_one), bits(&last_many), "last snapshot");
}

#[test]
fn diverging_run_names_step_time_and_cause_and_keeps_outputs() {
    // A sound speed far below the flow speed: particles outrun max_speed.
    let c = case(TANK_2D, &["scheme.c0=0.5", "scheme.max_speed=0.2", "fluid.0.hi=[0.2, 0.3]"])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let out = out_dir("diverged");
    let e = format!("{:#}", wgsph::run::run(gpu(), &c, "bad", &out, false).unwrap_err());
    assert!(e.contains("diverged at step") && e.contains("t = ") && e.contains("max_speed"), "{e}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(!read_csv(&out.join("probes.csv")).1.is_empty());
    assert!(out.join("vtk/00000.vtu").exists());
}

fn rule(sets: &[&str], expect: &[&str]) {
    let e = match case(TANK_2D, sets) {
        Ok(c) => format!("{:#}", wgsph::run::run(gpu(), &c, "bad", &out_dir("rule"), false).unwrap_err()),
        Err(e) => format!("{e:#}"),
    };
    for x in expect {
        assert!(e.contains(x), "{sets:?}: `{e}` lacks `{x}`");
    }
}

#[test]
fn unknown_key_is_refused() {
    rule(&["physics.rho=1000"], &["unknown field `rho`"]);
    rule(&["scheme.cfll=0.1"], &["unknown field `cfll`"]);
}

#[test]
fn missing_key_is_refused() {
    let text = TANK_2D.replace("[time]\nend = 0.6\n", "");
    let e = format!("{:#}", case(&text, &[]).unwrap_err());
    assert!(e.contains("missing field `time`"), "{e}");
}

#[test]
fn non_positive_spacing_density_and_smoothing_are_refused() {
    rule(&["dx=0"], &["`dx` must be positive"]);
    rule(&["dx=-0.01"], &["`dx` must be positive"]);
    rule(&["physics.rho0=0"], &["`physics.rho0` must be positive"]);
    rule(&["h_ratio=-1.3"], &["`h_ratio` must be positive"]);
}

#[test]
fn fluid_outside_the_domain_is_refused() {
    rule(&["fluid.0.hi=[0.4, 0.6]"], &["`fluid[0]` lies outside the domain", "enlarge `[domain]`"]);
}

#[test]
fn fluid_overlapping_a_wall_is_refused() {
    rule(&["fluid.0.lo=[-0.05, 0.0]"], &["`fluid[0]` overlaps `wall[0]`"]);
}

#[test]
fn inconsistent_wall_friction_is_refused() {
    rule(&["physics.wall_friction={ roughness = -0.001 }"], &["`physics.wall_friction.roughness` is a length"]);
    rule(&["physics.wall_friction={ roughnes = 0.0 }"], &["unknown field `roughnes`"]);
    let vms = ["scheme={ type = \"vms\" }", "physics.wall_friction={ roughness = 0.0 }"];
    rule(&vms, &["`physics.wall_friction` is a wall function", "VMS"]);
}

#[test]
fn the_smoothed_cell_transfer_off_its_operator_is_refused() {
    let corrected = [
        "scheme={ type = \"isph\", laplacian = \"corrected\" }",
        "scheme.solver={ method = \"bicgstab\", mg_transfer = \"smoothed\" }",
    ];
    rule(&corrected, &["`scheme.solver.mg_transfer = \"smoothed\"` needs `scheme.laplacian = \"shao-lo\"`"]);
    let vms = ["scheme={ type = \"vms\" }", "scheme.solver={ method = \"bicgstab\", mg_transfer = \"smoothed\" }"];
    rule(&vms, &["the VMS pressure block", "mg_transfer = \"constant\""]);
    rule(
        &["scheme={ type = \"isph\" }", "scheme.solver.mg_transfer=\"smooth\""],
        &["unknown variant `smooth`", "`smoothed`"],
    );
}

#[test]
fn case_too_large_for_the_device_is_refused_with_the_estimate() {
    rule(&["dx=0.00002"], &["particles (", "bytes on the device", "--set dx="]);
}

/// ISPH holds a tank at rest: the probes stay within 1 % of
/// rho0 g (H - y) for 0.5 s at dx = 0.02 (H = 0.5 m, 25 layers; it is
/// within 0.5 % here, and 0.1 % at dx = 0.01), the level stays put, and
/// summary.json reports the pressure solves, all converged.
/// Returns the mean iterations a solve.
fn isph_hydrostatic(name: &str, extra: &[&str], preconditioner: &str) -> f64 {
    let mut sets = vec!["dx=0.02", "time.end=0.5", "output.probe_interval=0.02"];
    sets.extend_from_slice(extra);
    let c = config("hydrostatic_isph_2d.toml", &sets);
    let out = out_dir(name);
    let s = wgsph::run::run(gpu(), &c, "isph tank", &out, false).unwrap();
    assert_eq!(s.scheme, "isph");
    let (header, rows) = read_csv(&out.join("probes.csv"));
    assert_eq!(header, ["time", "p_bottom", "p_mid", "level"]);
    for r in &rows {
        for (k, y) in [(1, 0.05), (2, 0.25)] {
            let want = 1000.0 * 9.81 * (0.5 - y);
            assert!((r[k] - want).abs() < 0.01 * want, "t={}: {} = {} Pa, want {want:.1}", r[0], header[k], r[k]);
        }
        assert!((r[3] - 0.5).abs() < 0.011, "t={}: level {}", r[0], r[3]);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let solver = &summary["solver"];
    assert_eq!(solver["preconditioner"], preconditioner);
    assert_eq!(solver["solves"].as_u64(), Some(s.steps));
    assert_eq!(solver["unconverged"].as_u64(), Some(0), "{solver}");
    let (mean, max) = (solver["iterations"]["mean"].as_f64().unwrap(), solver["iterations"]["max"].as_u64().unwrap());
    assert!(mean > 0.0 && max >= mean as u64 && max < 100, "{solver}");
    assert!(solver["residual"]["max"].as_f64().unwrap() < 1e-6, "{solver}");
    mean
}

#[test]
fn isph_hydrostatic_tank_holds_rho_g_h_minus_y() {
    isph_hydrostatic("isph_hydrostatic", &[], "mg");
}

/// The same with the smoothed cell transfer, in fewer iterations (7.4 a
/// solve where the piecewise-constant one takes 12.7).
#[test]
fn isph_hydrostatic_tank_with_the_smoothed_cell_transfer_holds_rho_g_h_minus_y() {
    let mean = isph_hydrostatic("isph_hydrostatic_smoothed", &["scheme.solver.mg_transfer=\"smoothed\""], "mg");
    assert!(mean < 10.0, "{mean} iterations a solve");
}

/// The same with the corrected Laplacian (BiCGStab, additive multigrid).
#[test]
fn corrected_isph_hydrostatic_tank_holds_rho_g_h_minus_y() {
    let corrected =
        ["scheme.laplacian=corrected", "scheme.solver.method=bicgstab", "scheme.solver.preconditioner=mg-additive"];
    isph_hydrostatic("isph_hydrostatic_corrected", &corrected, "mg-additive");
}

/// `--dump-ppe 3` writes that step's system; read back independently, the
/// GPU's solution solves it to the solver's tolerance (in f64), and the
/// matrix is symmetric (Shao-Lo with CG) or not (corrected, BiCGStab).
fn check_dump(name: &str, extra: &[&str], symmetric: bool) {
    let mut sets = vec!["dx=0.025", "time.end=0.05"];
    sets.extend_from_slice(extra);
    let c = config("hydrostatic_isph_2d.toml", &sets);
    let out = out_dir(name);
    let opts = wgsph::run::RunOptions { dump_ppe: Some(3), ..Default::default() };
    wgsph::run::run_with(gpu(), &c, "dump", &out, opts).unwrap();
    use wgsph::io::matrix_market::{read_matrix, read_vector};
    let (n, entries) = read_matrix(&out.join("ppe/ppe_step000003.A.mtx")).unwrap();
    let b = read_vector(&out.join("ppe/ppe_step000003.b.mtx")).unwrap();
    let x = read_vector(&out.join("ppe/ppe_step000003.x.mtx")).unwrap();
    assert_eq!((b.len(), x.len()), (n, n));
    let mut ax = vec![0.0; n];
    let mut map = std::collections::HashMap::new();
    for &(i, j, v) in &entries {
        ax[i] += v * x[j];
        map.insert((i, j), v);
    }
    let res = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt()
        / b.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(res < 1e-4, "|b - A x| / |b| = {res:e} with the dumped matrix");
    let asymmetric = map
        .iter()
        .filter(|&(&(i, j), &v)| (v - map.get(&(j, i)).copied().unwrap_or(0.0)).abs() > 1e-9 * v.abs().max(1.0))
        .count();
    if symmetric {
        assert_eq!(asymmetric, 0, "the Shao-Lo matrix is not symmetric");
    } else {
        assert!(asymmetric > entries.len() / 10, "only {asymmetric} entries are asymmetric");
    }
}

#[test]
fn dumped_ppe_is_the_system_the_gpu_solved() {
    check_dump("isph_dump", &[], true);
}

#[test]
fn dumped_corrected_ppe_is_the_system_the_gpu_solved() {
    check_dump("isph_dump_corrected", &["scheme.laplacian=corrected", "scheme.solver.method=bicgstab"], false);
}

/// A WCSPH run has no linear system to dump, and says so before running.
#[test]
fn dump_ppe_needs_an_implicit_scheme() {
    let c = case(TANK_2D, &[]).unwrap();
    let opts = wgsph::run::RunOptions { dump_ppe: Some(1), ..Default::default() };
    let e = format!("{:#}", wgsph::run::run_with(gpu(), &c, "x", &out_dir("dump_wcsph"), opts).unwrap_err());
    assert!(e.contains("no linear system") && e.contains("isph"), "{e}");
}

/// The ISPH dam break at dx = H/15 through the first impact: fronts at H2-H4
/// within 8 % of the experiment (as for WCSPH; here -0.8, -7.5, -2.3 %),
/// sensor 1's post-impact pressure inside the experiment's band, every
/// pressure solve converged, no particle lost through the walls.
#[test]
fn isph_dam_break_front_and_impact() {
    let c = config(
        "dam_break_lobovsky_isph_2d.toml",
        &["dx=0.02", "time.end=0.9", "output.vtk_interval=0.9", "output.probe_interval=0.002"],
    );
    let out = out_dir("isph_dam_break");
    let s = wgsph::run::run(gpu(), &c, "isph dam", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/lobovsky2014");
    let f = wgsph::validate::validate_lobovsky(&out, &data).unwrap();
    assert!(f.sensor1_post_within_band, "{}", f.report());
    let (header, rows) = read_csv(&out.join("probes.csv"));
    let scale = (9.81f64 / 0.3).sqrt();
    for (gauge, want) in [("H2", 1.03), ("H3", 1.66), ("H4", 2.17)] {
        let col = header.iter().position(|h| h == gauge).unwrap();
        let t = rows.iter().find(|r| r[col] / 0.3 > 0.02).map(|r| r[0] * scale).unwrap_or(f64::INFINITY);
        assert!((t - want).abs() < 0.08 * want, "{gauge}: front at t*sqrt(g/H) = {t:.3}, experiment {want}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["solver"]["unconverged"].as_u64(), Some(0), "{}", summary["solver"]);
}

/// A launcher's several ranks with a build that has no MPI: refused with
/// the rebuild command, not run R times over the same outputs.
#[cfg(not(feature = "mpi"))]
#[test]
fn ranks_without_mpi_support_are_refused_with_the_fix() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wgsph"))
        .args(["ranks"])
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("built without MPI") && stderr.contains("--features mpi"), "{stderr}");
}

/// The last snapshot's fluid particles, each with the ground height under it.
fn fluid_over_ground(out: &Path, vertical: usize, ground: impl Fn(&[f64; 3]) -> f64) -> Vec<(f64, f64)> {
    let series = std::fs::read_to_string(out.join("vtk/series.pvd")).unwrap();
    let last = series.rsplit("file=\"").next().unwrap().split('"').next().unwrap().to_string();
    let v = read_vtu(&out.join("vtk").join(last));
    v.points.iter().zip(&v.kind).filter(|(_, &k)| k == 0).map(|(p, _)| (p[vertical], ground(p))).collect()
}

/// Water at rest in a valley of terrain walls (a profile): after 0.5 s no
/// particle has gone into the ground or left, the level has settled by
/// less than 0.75 dx (measured 0.6 dx: the water fills the clearance left
/// along the banks' staircase of wall particles) and the bed pressure
/// holds the column: its mean over 0.35-0.5 s within 3 % of
/// rho0 g (0.2 - 0.05) (measured -1.9 %), each sample within 12 % (the
/// weakly compressible start rings with sound waves that take a few tenths
/// of a second to die down).
#[test]
fn terrain_profile_holds_water_at_rest() {
    let c = config("terrain_valley_2d.toml", &["output.probe_interval=0.02"]);
    let out = out_dir("terrain_valley");
    let s = wgsph::run::run(gpu(), &c, "valley", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    assert!(s.particles.fluid > 700, "{}", s.particles.fluid);
    // The shallows the banks leave out (a column shallower than dx/2 each
    // side at most) are reported, in summary.json too.
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written["dropped_water"].as_array().map(|d| d.len()), Some(s.dropped_water.len()));
    assert!(s.dropped_water.iter().all(|d| d.columns <= 2 && d.fraction < 0.01), "{:?}", s.dropped_water);
    let profile = [[0.0, 0.3], [0.3, 0.0], [0.5, 0.0], [0.8, 0.3]];
    let parts = fluid_over_ground(&out, 1, |p| wgsph::case::terrain::profile_height(&profile, p[0]));
    assert_eq!(parts.len(), s.particles.fluid);
    // The wall particles step along a slope; a particle may sit in a notch
    // of that staircase, but not deeper than half a spacing.
    for (z, g) in parts {
        assert!(z > g - 0.5 * c.dx, "a fluid particle at height {z} is in the ground at {g}");
    }
    let (header, rows) = read_csv(&out.join("probes.csv"));
    let late: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] >= 0.35).collect();
    let mean = |k: usize| late.iter().map(|r| r[k]).sum::<f64>() / late.len() as f64;
    let (p, level) = (mean(1), mean(2));
    assert!((level - 0.2).abs() < 0.75 * c.dx, "the level settled at {level} m, filled to 0.2 m");
    let want = 1000.0 * 9.81 * (0.2 - 0.05);
    assert!((p - want).abs() < 0.03 * want, "{}: mean {p:.0} Pa over 0.35-0.5 s, want {want:.0}", header[1]);
    for r in late {
        assert!(
            (r[1] - want).abs() < 0.12 * want,
            "{}: {:.0} Pa at {} s, want {want:.0} +- 12 %",
            header[1],
            r[1],
            r[0]
        );
    }
}

/// The same in 3D with the ground from a GIS grid (configs/terrain/bowl.asc):
/// nothing through the terrain in 0.1 s.
#[test]
fn terrain_grid_holds_water_in_3d() {
    let c = config("terrain_bowl_3d.toml", &["time.end=0.1", "output.vtk_interval=0.1", "output.inundation.cell=0.05"]);
    let out = out_dir("terrain_bowl");
    let s = wgsph::run::run(gpu(), &c, "bowl", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let dem =
        wgsph::case::terrain::Dem::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain/bowl.asc")))
            .unwrap();
    // The inundation map of water at rest: over every cell whose ground is a
    // spacing below the still-water level (0.15 m), the depth is that level
    // less the ground (within a spacing: the top particles sit dx/2 below
    // the surface, the map adds dx/2, and the water settles); above it, dry.
    let depth = wgsph::case::terrain::Dem::load(&out.join("inundation/max_depth.asc")).unwrap();
    let mut wet = 0;
    for j in 0..depth.nrows {
        for i in 0..depth.ncols {
            let (x, y) = (depth.x0 + i as f64 * depth.cellsize, depth.y0 + j as f64 * depth.cellsize);
            let (g, h) = (dem.height(x, y), depth.z[j * depth.ncols + i]);
            if g < 0.15 - c.dx && x > 0.0 && y > 0.0 && x < 0.65 && y < 0.65 {
                wet += 1;
                assert!((h - (0.15 - g)).abs() < c.dx, "({x}, {y}): depth {h}, still water {}", 0.15 - g);
            } else if g > 0.15 + c.dx {
                assert!(h.is_nan(), "({x}, {y}): ground {g} above the water, depth {h}");
            }
        }
    }
    assert!(wet > 20, "{wet} wet cells");
    // The rise over the initial surface, the still water excluded: water at
    // rest rises less than a spacing anywhere it is.
    let rise = wgsph::case::terrain::Dem::load(&out.join("inundation/max_rise.asc")).unwrap();
    let risen: Vec<f64> = rise.z.iter().copied().filter(|r| !r.is_nan()).collect();
    assert_eq!(risen.len(), depth.z.iter().filter(|d| !d.is_nan()).count());
    assert!(risen.iter().all(|&r| (0.0..c.dx).contains(&r)), "{risen:?}");
    let m = s.inundation.as_ref().unwrap();
    assert!(m.max_rise < c.dx && m.max_depth > 5.0 * m.max_rise, "{m:?}");
    assert!(out.join("inundation/max_depth.png").exists() && out.join("inundation/max_speed.asc").exists());
    assert_eq!(s.inundation.as_ref().map(|m| m.cells), Some(depth.ncols * depth.nrows));
    let parts = fluid_over_ground(&out, 2, |p| dem.height(p[0], p[1]));
    assert!(parts.len() > 1000 && parts.len() == s.particles.fluid, "{} fluid particles", parts.len());
    // The wall particles step along a slope; a particle may sit in a notch
    // of that staircase, but not deeper than half a spacing.
    for (z, g) in parts {
        assert!(z > g - 0.5 * c.dx, "a fluid particle at height {z} is in the ground at {g}");
    }
}

/// Inundation maps without ground to measure depth from are refused.
#[test]
fn inundation_maps_need_a_terrain() {
    let e = format!("{:#}", case(TANK_2D, &["output.inundation.cell=0.1"]).unwrap_err());
    assert!(e.contains("output.inundation") && e.contains("terrain"), "{e}");
}

/// Water over a NODATA cell of a terrain grid is refused, naming the fix.
#[test]
fn water_over_missing_terrain_is_refused() {
    let dir = out_dir("terrain_nodata");
    std::fs::create_dir_all(&dir).unwrap();
    let grid = dir.join("hole.asc");
    std::fs::write(&grid, "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.5\nNODATA_value -1\n0 0\n0 -1\n")
        .unwrap();
    let mut c = config("terrain_bowl_3d.toml", &[]);
    c.wall = vec![wgsph::case::Wall::Terrain {
        profile: None,
        grid: Some(grid),
        layers: None,
        values: None,
        offset: 0.0,
        top: None,
        sides: Vec::new(),
        side_top: None,
    }];
    c.fluid[0].hi = vec![1.0, 1.0, 0.1];
    c.domain.hi = vec![1.0, 1.0, 0.5];
    let e = format!("{:#}", wgsph::run::run(gpu(), &c, "hole", &dir, false).unwrap_err());
    assert!(e.contains("NODATA") && e.contains("fill the grid"), "{e}");
}

/// Terrain walls: a profile is 2D, a grid 3D, exactly one of them, x
/// increasing along a profile, a grid's errors named with file and line.
#[test]
fn inconsistent_terrain_is_refused() {
    let valley = |wall: &str| {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_valley_2d.toml")).unwrap();
        let start = text.find("[[wall]]").unwrap();
        let end = text.find("[output]").unwrap();
        format!("{}[[wall]]\ntype = \"terrain\"\n{wall}\n{}", &text[..start], &text[end..])
    };
    for (wall, expect) in [
        ("profile = [[0.0, 0.3], [0.3, 0.0], [0.2, 0.1]]", "x must increase"),
        ("grid = \"bowl.asc\"", ".grid` is a 3D terrain"),
        ("", "exactly one of `profile`"),
        ("profile = [[0.0, 0.3]]", "at least 2 points"),
    ] {
        let e = format!("{:#}", case(&valley(wall), &[]).unwrap_err());
        assert!(e.contains(expect), "{wall}: `{e}` lacks `{expect}`");
    }
    let dir = out_dir("terrain_bad_grid");
    std::fs::create_dir_all(&dir).unwrap();
    let grid = dir.join("bad.asc");
    std::fs::write(&grid, "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.5\n0 0\n0\n").unwrap();
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_bowl_3d.toml")).unwrap();
    let text = text.replace("grid = \"terrain/bowl.asc\"", &format!("grid = {:?}", grid.display().to_string()));
    let e = format!("{:#}", case(&text, &[]).unwrap_err());
    assert!(e.contains("bad.asc:7") && e.contains("1 values in this row, ncols = 2"), "{e}");
}

/// Numbers that once hung or aborted a run are refused up front: output
/// intervals that would write a million outputs, spacings whose estimate
/// overflowed to NaN (the host then ran out of memory), ground heights of
/// inf, 1e300 or NaN in a profile and inf in a grid; overlapping fluid
/// blocks; a frame larger than the GPU's textures (it was "a wgsph bug").
#[test]
fn hostile_numbers_are_refused_not_hung() {
    for key in ["output.vtk_interval", "output.probe_interval"] {
        rule(&[&format!("{key}=1e-300")], &[key, "more than a million outputs", "use at least"]);
    }
    for dx in ["1e-308", "1e-300"] {
        let c = config("hydrostatic_constriction_2d.toml", &[&format!("dx={dx}")]);
        let e = format!("{:#}", wgsph::case::build_particles(&c, 1 << 24, 416).unwrap_err());
        assert!(
            e.contains("use a larger spacing (e.g. --set dx=8.") && !e.contains("inf") && !e.contains("NaN"),
            "{e}"
        );
    }
    let valley =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_valley_2d.toml")).unwrap();
    for z in ["inf", "1e300", "nan"] {
        let text = valley.replace("profile = [[0.0, 0.3]", &format!("profile = [[0.0, {z}]"));
        let e = format!("{:#}", case(&text, &[]).unwrap_err());
        assert!(e.contains("profile` point 0: height") && e.contains("far outside the domain"), "{z}: {e}");
    }
    let dir = out_dir("terrain_inf");
    std::fs::create_dir_all(&dir).unwrap();
    let grid = dir.join("inf.asc");
    std::fs::write(&grid, "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.5\n0 0\n0 inf\n").unwrap();
    let bowl = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_bowl_3d.toml")).unwrap();
    let text = bowl.replace("grid = \"terrain/bowl.asc\"", &format!("grid = {:?}", grid.display().to_string()));
    let e = format!("{:#}", case(&text, &[]).unwrap_err());
    assert!(e.contains("inf.asc) row 0 from the south, column 1: height inf m"), "{e}");
    let twice = format!("{TANK_2D}\n[[fluid]]\nlo = [0.1, 0.1]\nhi = [0.2, 0.2]\n");
    let e = format!("{:#}", case(&twice, &[]).unwrap_err());
    assert!(e.contains("`fluid[0]` and `fluid[1]` overlap"), "{e}");
    let side = format!("{TANK_2D}\n[[fluid]]\nlo = [0.0, 0.3]\nhi = [0.4, 0.35]\n");
    case(&side, &[]).unwrap();
    rule(
        &["output.render.interval=0.1", "output.render.width=100000"],
        &["output.render.width", "larger than this GPU's textures"],
    );
}

/// Runs that once "completed" on garbage say what went wrong: a Courant
/// number past 1 is refused (ISPH took one 0.5 s step through the floor),
/// water that falls out of the domain fails the run, and the last step is
/// not a sliver (an ISPH tank's pressure error was 1e14 % after a 2e-11 s
/// final step).
#[test]
fn a_run_that_goes_wrong_says_so() {
    rule(&["scheme.cfl=10"], &["`scheme.cfl` = 10", "(0, 1]"]);
    let start = TANK_2D.find("[[wall]]").unwrap();
    let end = TANK_2D.find("[output]").unwrap();
    let no_walls = format!("{}{}", &TANK_2D[..start], &TANK_2D[end..]);
    let c = case(&no_walls, &["time.end=0.3"]).unwrap();
    let out = out_dir("no_walls");
    let e = format!("{:#}", wgsph::run::run(gpu(), &c, "no walls", &out, false).unwrap_err());
    assert!(e.contains("fluid particles left the domain by t = 0.3"), "{e}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"failed\""), "{summary}");
    let c = config("hydrostatic_constriction_isph_2d.toml", &["time.end=0.002"]);
    let s = wgsph::run::run(gpu(), &c, "sliver", &out_dir("sliver"), false).unwrap();
    assert_eq!(s.steps, 2, "{s:?}");
    assert!(s.dt_min > 0.99e-3, "{s:?}");
}

/// A used output folder is refused, and `--overwrite` replaces the run in it.
#[test]
fn a_used_output_folder_is_refused_unless_overwritten() {
    let c = case(TANK_2D, &["time.end=0.02"]).unwrap();
    let out = out_dir("used");
    wgsph::run::run(gpu(), &c, "first", &out, false).unwrap();
    let e = format!("{:#}", wgsph::run::run(gpu(), &c, "second", &out, false).unwrap_err());
    assert!(e.contains("holds another run (summary.json, probes.csv, vtk)") && e.contains("--overwrite"), "{e}");
    let opts = wgsph::run::RunOptions { overwrite: true, ..Default::default() };
    wgsph::run::run_with(gpu(), &c, "second", &out, opts).unwrap();
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"case\": \"second\""), "{summary}");
}

/// Runs killed (SIGKILL) at 50 random moments leave every file whole:
/// summary.json parses and says how far the run got, probes.csv holds
/// whole rows, each snapshot and the series parse (naming files that
/// exist), each frame decodes.
#[test]
fn runs_killed_at_any_moment_leave_whole_files() {
    let dir = out_dir("killed");
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("tank.toml");
    std::fs::write(&case, format!("{TANK_2D}[output.render]\ninterval = 0.05\nwidth = 320\nheight = 200\n")).unwrap();
    let mut rng = common::Rng::fresh("kills");
    let mut stages = std::collections::BTreeMap::new();
    for k in 0..50 {
        let out = dir.join(format!("k{k}"));
        let sets = ["--set", "output.vtk_interval=0.02", "--set", "time.end=0.3"];
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wgsph"))
            .args(["run", case.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()])
            .args(sets)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(rng.range(0.05, 2.5)));
        let _ = child.kill();
        child.wait().unwrap();
        *stages.entry(whole_files(&out)).or_insert(0) += 1;
    }
    assert!(stages.len() >= 3, "the kills should land at several stages: {stages:?}");
}

/// Checks every file of a run folder (hidden temporary files aside) and
/// returns how far the run got: its status and snapshot count.
fn whole_files(out: &Path) -> (String, usize) {
    let Ok(text) = std::fs::read_to_string(out.join("summary.json")) else { return ("none".into(), 0) };
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
    let status = summary["status"].as_str().unwrap().to_string();
    assert!(["running", "completed"].contains(&status.as_str()), "{status}");
    if let Ok(csv) = std::fs::read_to_string(out.join("probes.csv")) {
        assert!(csv.ends_with('\n'), "a torn row in {}", out.display());
        let mut lines = csv.lines();
        let columns = lines.next().unwrap().split(',').count();
        for l in lines {
            assert_eq!(l.split(',').count(), columns, "a torn row `{l}` in {}", out.display());
            assert!(l.split(',').all(|v| v.parse::<f64>().is_ok()), "{l}");
        }
    }
    let visible = |d: &Path| -> Vec<PathBuf> {
        let Ok(entries) = std::fs::read_dir(d) else { return Vec::new() };
        entries
            .map(|e| e.unwrap().path())
            .filter(|p| !p.file_name().unwrap().to_str().unwrap().starts_with('.'))
            .collect()
    };
    let mut snapshots = 0;
    for f in visible(&out.join("vtk")) {
        if f.extension().is_some_and(|e| e == "vtu") {
            read_vtu(&f);
            snapshots += 1;
        } else {
            let text = std::fs::read_to_string(&f).unwrap();
            let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            for d in doc.descendants().filter(|n| n.has_tag_name("DataSet")) {
                assert!(out.join("vtk").join(d.attribute("file").unwrap()).exists(), "{}", f.display());
            }
        }
    }
    for f in visible(&out.join("frames")) {
        let mut reader =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&f).unwrap())).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    (status, snapshots)
}

/// The bowl's ground as an `x y z` point file builds the same particles as
/// the ESRI grid it was written from.
#[test]
fn terrain_from_a_point_file_builds_the_grids_particles() {
    let asc = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain/bowl.asc"));
    let d = wgsph::case::terrain::Dem::load(asc).unwrap();
    let dir = out_dir("terrain_points");
    std::fs::create_dir_all(&dir).unwrap();
    let xyz = dir.join("bowl.xyz");
    let mut text = String::from("# the bowl, as points\n");
    for (k, z) in d.z.iter().enumerate() {
        let (x, y) = (d.x0 + (k % d.ncols) as f64 * d.cellsize, d.y0 + (k / d.ncols) as f64 * d.cellsize);
        text += &format!("{x:.6} {y:.6} {z}\n");
    }
    std::fs::write(&xyz, text).unwrap();
    let case_text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_bowl_3d.toml")).unwrap();
    let from_points = case(&case_text.replace("terrain/bowl.asc", &xyz.display().to_string()), &[]).unwrap();
    let from_grid = config("terrain_bowl_3d.toml", &[]);
    let (a, b) = (
        wgsph::case::build_particles(&from_grid, u64::MAX, 0).unwrap(),
        wgsph::case::build_particles(&from_points, u64::MAX, 0).unwrap(),
    );
    assert_eq!(a.len(), b.len());
    assert!(a.kind.iter().filter(|&&k| k != 0).count() > 1000, "no terrain walls");
    assert_eq!(a.kind, b.kind);
    let worst = a
        .pos
        .iter()
        .zip(&b.pos)
        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "positions differ by {worst}");
}

/// A building from an STL file standing in a tank of water at rest (3D,
/// WCSPH): its wall particles are the shell `layers` thick inside the
/// box the mesh describes (counted from the box itself: 5 x 5 x 7 lattice
/// points, a core of 1 x 1 x 3 deeper than 2 dx), the water fills around
/// it half a spacing clear, and after 0.1 s none has got into it.
#[test]
fn stl_building_is_a_wall_shell_that_keeps_the_water_out() {
    let dir = out_dir("stl_building");
    std::fs::create_dir_all(&dir).unwrap();
    let (lo, hi) = ([0.2, 0.2, 0.0], [0.4, 0.4, 0.28]);
    let stl = dir.join("building.stl");
    std::fs::write(&stl, wgsph::case::stl::box_stl(lo, hi)).unwrap();
    let text = format!(
        "dim = 3\ndx = 0.04\n[domain]\nlo = [-0.2, -0.2, -0.2]\nhi = [0.8, 0.8, 0.6]\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
         gravity = [0.0, 0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 0.1\n[[fluid]]\nlo = [0.0, 0.0, 0.0]\n\
         hi = [0.6, 0.6, 0.2]\n[[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.6, 0.6, 0.4]\n[[wall]]\ntype = \"stl\"\n\
         path = {:?}\nlayers = 2\n[output]\nvtk_interval = 0.1\n",
        stl.display().to_string()
    );
    let c = case(&text, &[]).unwrap();
    let inside = |p: &[f64; 3], pad: f64| (0..3).all(|a| p[a] > lo[a] - pad && p[a] < hi[a] + pad);
    let host = wgsph::case::build_particles(&c, u64::MAX, 0).unwrap();
    let walls = (0..host.len()).filter(|&i| host.kind[i] != 0 && inside(&host.pos[i], 0.0)).count();
    assert_eq!(walls, 5 * 5 * 7 - 3);
    let near = (0..host.len()).filter(|&i| host.kind[i] == 0 && inside(&host.pos[i], 0.5 * c.dx - 1e-9)).count();
    assert_eq!(near, 0, "fluid within dx/2 of the building");
    assert!((0..host.len()).filter(|&i| host.kind[i] == 0).count() > 15 * 15 * 5 - 5 * 5 * 5 - 100);
    let out = dir.join("run");
    let s = wgsph::run::run(gpu(), &c, "stl", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let v = read_vtu(&out.join("vtk/00001.vtu"));
    let got_in = (0..v.points.len()).filter(|&i| v.kind[i] == 0 && inside(&v.points[i], 0.0)).count();
    assert_eq!(got_in, 0, "water inside the building");
}

/// The BP4 case is laid out as the benchmark says: the shoreline at x = 0
/// (no water on the dry beach), the crest H = 0.3 d above the still water
/// at X1 = X0 + L/2 = 7.333 m (L from eta = 5 % of H to 5 % of H), the
/// non-breaking wave selectable by its height alone (the crest moves with
/// it: 11.503 m).
#[test]
fn bp4_case_is_laid_out_as_the_benchmark() {
    for (height, crest) in [(0.09, 7.333), (0.00555, 11.503)] {
        let c = config("nthmp_bp4_runup_2d.toml", &[&format!("fluid.0.solitary.height={height}")]);
        let s = c.fluid[0].solitary.clone().unwrap();
        assert!((s.crest(0.3) - crest).abs() < 1e-3, "crest at {}", s.crest(0.3));
        let host = wgsph::case::build_particles(&c, u64::MAX, 0).unwrap();
        let fluid: Vec<[f64; 3]> = (0..host.len()).filter(|&i| host.kind[i] == 0).map(|i| host.pos[i]).collect();
        assert!(fluid.iter().all(|p| p[0] > 0.0), "water on the dry beach");
        let top = fluid.iter().filter(|p| (p[0] - crest).abs() < 0.02).map(|p| p[1]).fold(f64::MIN, f64::max);
        assert!((0.3 + height - top).abs() <= c.dx + 1e-9, "crest column tops at {top}");
    }
}

/// NTHMP BP4, breaking wave (H/d = 0.3), at a coarse resolution (dx = d/7.5,
/// 5 862 particles, to t sqrt(g/d) = 40): no particle leaves the domain,
/// the free surface at the lab's four measured times, and the shoreline's
/// runup in a band around the lab's. Measured here (VALIDATION.md): profile
/// RMS of eta/d 0.050, 0.056, 0.022, 0.022 at t sqrt(g/d) = 15, 20, 25, 30
/// (the first two are the breaking front, which the coarse run breaks about
/// 1 d early, hence their looser bound); the runup (the highest ground the
/// connected film wets) R/d = 0.457 at t sqrt(g/d) = 37.1, under the lab
/// scatter for 0.26 <= H/d <= 0.34 (0.487-0.591): at this resolution the
/// film breaks into particles more than 2h apart near its tip (the highest
/// lone or cut-off particles went on to 0.70 at t sqrt(g/d) = 40, still
/// rising). The band asserted, R/d within 15 % of the lab's scatter
/// ([0.414, 0.680]), says the film climbs about as high as the lab's and
/// that the runup does not follow the lone tip; the target itself is a
/// finer run's (at d/20 the connected swash reached 0.49-0.53,
/// VALIDATION.md).
#[test]
fn bp4_breaking_runup_at_a_coarse_resolution() {
    let c = config("nthmp_bp4_runup_2d.toml", &["dx=0.04", "time.end=7.0", "output.vtk_interval=10.0"]);
    let out = out_dir("bp4_coarse");
    let s = wgsph::run::run(gpu(), &c, "bp4", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0, "{} of {} fluid particles left", s.out_of_domain, s.particles.fluid);
    // summary.json's runup maximum is the runup column's, with its time.
    let (header, rows) = read_csv(&out.join("probes.csv"));
    let col = header.iter().position(|h| h == "runup").unwrap();
    let best = rows.iter().filter(|r| r[col].is_finite()).max_by(|a, b| a[col].total_cmp(&b[col])).unwrap();
    let [m] = &s.runup[..] else { panic!("{:?}", s.runup) };
    assert_eq!((m.probe.as_str(), m.max, m.time), ("runup", Some(best[col]), Some(best[0])));
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/nthmp_bp4");
    let f = wgsph::validate::validate_bp4(&out, &data, 0.3, 0.3).unwrap();
    let [lo, hi] = f.target;
    assert!((lo - 0.487).abs() < 1e-9 && (hi - 0.591).abs() < 1e-9, "lab scatter {lo}..{hi}");
    assert!(f.runup_over_d >= 0.85 * lo && f.runup_over_d <= 1.15 * hi, "{}", f.report());
    let times: Vec<f64> = f.profiles.iter().map(|p| p.time).collect();
    assert_eq!(times, [15.0, 20.0, 25.0, 30.0]);
    for p in &f.profiles {
        let bound = if p.time < 22.0 { 0.08 } else { 0.04 };
        assert!(p.rms_eta_over_d < bound, "{}", f.report());
    }
}

/// A runup probe's `film` is a depth: a negative one is refused, naming the
/// key; zero is taken.
#[test]
fn a_negative_runup_film_is_refused() {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/nthmp_bp4_runup_2d.toml")).unwrap();
    let e = format!("{:#}", case(&text, &["probe.0.film=-0.01"]).unwrap_err());
    assert!(e.contains("`probe[0].film`") && e.contains("zero or positive"), "{e}");
    assert!(case(&text, &["probe.0.film=0.0"]).is_ok());
}

/// The absorbing layer measured: a solitary wave (H/d = 0.3, d = 0.1 m)
/// runs down a 2.5 m channel past a gauge at x = 0.9 m towards its end
/// wall; with `[[damping]]` over the last metre the wave that comes back
/// to the gauge is a small fraction of the one a bare wall returns. The
/// reflection coefficient R = (highest level after the incident wave has
/// passed − still level) / (incident crest − still level). On the software
/// driver the bare wall gives R = 0.85 (numerical dissipation on the way),
/// the layer R = 0.29 (a long low set-up it sends back, as it damps
/// velocity, not elevation), and an inflow paddle fed with still water in
/// place of the end wall R = 0.10 (it lets the wave out); asserted
/// R_layer < 0.45, R_paddle < 0.2, each below half the wall's.
#[test]
fn absorbing_layer_takes_out_most_of_a_long_wave() {
    let text = r#"
dim = 2
dx = 0.02
[domain]
lo = [-0.1, -0.1]
hi = [2.6, 0.4]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [0.0, -9.81]
[scheme]
type = "wcsph"
c0 = 5.0
[time]
end = 3.6
[[fluid]]
lo = [0.0, 0.0]
hi = [2.5, 0.1]
solitary = { height = 0.03, crest = 0.5, toward = "+x" }
[[wall]]
type = "tank"
lo = [0.0, 0.0]
hi = [2.5, 0.3]
[[damping]]
x0 = 1.5
x1 = 2.5
[output]
probe_interval = 0.02
[[probe]]
type = "level"
name = "gauge"
at = [0.9]
"#;
    let reflection = |text: &str, sets: &[&str], name: &str| {
        let c = case(text, sets).unwrap();
        let out = out_dir(name);
        wgsph::run::run(gpu(), &c, name, &out, false).unwrap();
        let (_, rows) = read_csv(&out.join("probes.csv"));
        let still = 0.1;
        let crest = rows.iter().filter(|r| r[0] < 1.0).map(|r| r[1]).fold(0.0, f64::max);
        let back = rows.iter().filter(|r| r[0] > 1.3).map(|r| r[1]).fold(0.0, f64::max);
        assert!(crest - still > 0.02, "{name}: incident crest {crest}");
        (back - still) / (crest - still)
    };
    let wall = reflection(text, &["damping=[]"], "reflection_wall");
    let layer = reflection(text, &[], "reflection_layer");
    assert!(wall > 0.6, "the bare wall reflects R = {wall:.2}: the gauge does not see reflections");
    assert!(layer < 0.45 && layer < 0.5 * wall, "absorbing layer R = {layer:.2}, bare wall R = {wall:.2}");
    // The end wall an inflow paddle fed with still water instead: it lets
    // the wave out (long-wave active absorption, no damping zone).
    let dir = out_dir("reflection_inflow_input");
    std::fs::create_dir_all(&dir).unwrap();
    let still = dir.join("still.csv");
    std::fs::write(&still, "t eta u\n0 0 0\n10 0 0\n").unwrap();
    let paddle =
        text.replace("hi = [2.6, 0.4]", "hi = [2.9, 0.4]").replace("[[damping]]\nx0 = 1.5\nx1 = 2.5\n", "").replace(
            "[[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0]\nhi = [2.5, 0.3]\n",
            &format!(
                "[[wall]]\ntype = \"box\"\nlo = [-0.06, -0.06]\nhi = [2.86, 0.0]\n\
             [[wall]]\ntype = \"box\"\nlo = [-0.06, 0.0]\nhi = [0.0, 0.3]\n\
             [[wall]]\ntype = \"piston\"\nlo = [2.5, 0.0]\nhi = [2.56, 0.3]\ninflow = {:?}\n",
                still.display().to_string()
            ),
        );
    assert!(paddle.contains("inflow") && !paddle.contains("damping"));
    let open = reflection(&paddle, &[], "reflection_inflow");
    assert!(open < 0.2 && open < 0.5 * wall, "inflow paddle R = {open:.2}, bare wall R = {wall:.2}");
}

/// A piston wave maker in a flume (d = 0.1 m): the paddle moves as Goring's
/// method says, so when its motion is over every paddle particle has moved
/// by the analytic stroke √(16 H d / 3); and the wave it made reaches a
/// gauge 0.8 m downstream with the height asked for (within 30 %: the gauge
/// reads in dx/4 = 5 mm steps, a sixth of H, and five particles across the
/// depth let the crest decay a little on the way).
#[test]
fn piston_wave_maker_moves_as_goring_and_makes_the_wave() {
    piston_flume("piston", "height = 0.03", GORING_STROKE, 0.01);
}

/// The same paddle driven by a time series of its displacement: Goring's
/// path sampled every 10 ms into a file, as a lab's paddle log would give.
#[test]
fn piston_from_a_paddle_series_moves_and_makes_the_wave() {
    let dir = out_dir("piston_series_input");
    std::fs::create_dir_all(&dir).unwrap();
    let goring = wgsph::sph::Goring::new(0.03, 0.1, 9.81);
    let mut text = String::from("t, X\n");
    let (mut x, mut t) = (0.0, 0.0);
    while t < 1.9 + 1e-9 {
        text += &format!("{t:.3}, {x:.9}\n");
        x = goring.advance(x, t, t + 0.01);
        t += 0.01;
    }
    let file = dir.join("paddle.csv");
    std::fs::write(&file, text).unwrap();
    let drive = format!("series = {:?}\nvalues = \"displacement\"", file.display().to_string());
    piston_flume("piston_series", &drive, GORING_STROKE, 0.01);
}

/// The same flume fed through an inflow boundary: offshore series of the
/// solitary wave's surface and depth-averaged velocity at the paddle,
/// η = H sech²(k (c t − x₀)), u = c η / (d + η) (Goring's kinematics), as a
/// propagation model would hand them over. The paddle carries that
/// discharge in: it travels ∫ u dt of the series (within 5 %: it also
/// answers the surface it measures; Goring's stroke is longer, his paddle
/// meets the wave where it stands, not at x = 0), and the gauge sees the
/// wave.
#[test]
fn inflow_boundary_feeds_the_offshore_wave_in() {
    let dir = out_dir("inflow_input");
    std::fs::create_dir_all(&dir).unwrap();
    let g = wgsph::sph::Goring::new(0.03, 0.1, 9.81);
    let mut text = String::from("t eta u\n");
    let mut travel = 0.0;
    for k in 0..=190 {
        let t = 0.01 * k as f64;
        let eta = 0.03 / (g.k * (g.c * t - g.x0)).cosh().powi(2);
        let u = g.c * eta / (0.1 + eta);
        travel += if k == 0 || k == 190 { 0.005 } else { 0.01 } * u;
        text += &format!("{t:.3} {eta:.9} {u:.9}\n");
    }
    let file = dir.join("offshore.txt");
    std::fs::write(&file, text).unwrap();
    assert!(travel < 0.95 * GORING_STROKE && travel > 0.7 * GORING_STROKE, "{travel}");
    piston_flume("inflow", &format!("inflow = {:?}", file.display().to_string()), travel, 0.05);
}

/// A piston is driven by exactly one of `height` and `series`; a bad series
/// is named with its file and line.
#[test]
fn piston_drive_rules_name_the_fix() {
    for drive in ["", "height = 0.03\nseries = \"p.csv\"", "series = \"p.csv\"\ninflow = \"q.csv\""] {
        let e = format!("{:#}", case(&FLUME.replace("DRIVE", drive), &[]).unwrap_err());
        assert!(e.contains("one of `height`") && e.contains("`series`") && e.contains("`inflow`"), "{drive}: {e}");
    }
    let dir = out_dir("piston_bad_series");
    std::fs::create_dir_all(&dir).unwrap();
    // The refusal of a flume whose paddle `key` names a file holding `text`.
    let refusal = |key: &str, name: &str, text: &str| {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let drive = format!("{key} = {:?}", file.display().to_string());
        format!("{:#}", case(&FLUME.replace("DRIVE", &drive), &[]).unwrap_err())
    };
    let e = refusal("values = \"displacement\"\nseries", "bad.csv", "0 0\n0.5 0.1\n0.4 0.2\n");
    assert!(e.contains("bad.csv:3") && e.contains("times must increase"), "{e}");
    // A series must say what it holds: an η record given as one is not
    // taken for the paddle's path.
    let e = refusal("series", "eta.csv", "t eta\n0 0\n0.5 0.01\n");
    assert!(e.contains(".series`") && e.contains("values = \"displacement\"") && e.contains("`inflow`"), "{e}");
    let e = refusal("values = \"velocity\"\ninflow", "q.csv", "t eta\n0 0\n0.5 0.01\n");
    assert!(e.contains(".values` says what a `series` holds"), "{e}");
    // An inflow series needs t, eta and u on every row, times increasing.
    let e = refusal("inflow", "bad_inflow.csv", "t eta u\n0 0 0\n0.5 0.01\n");
    assert!(e.contains("bad_inflow.csv:3") && e.contains("inflow"), "{e}");
    let e = refusal("inflow", "late_inflow.csv", "t eta u\n0 0 0\n0 0.01 0.1\n");
    assert!(e.contains("late_inflow.csv:3") && e.contains("times must increase"), "{e}");
}

/// A paddle thinner than the kernel's reach is refused, naming the key and
/// the thickness it needs: the flume's 0.06 m paddle is three layers at its
/// dx = 0.02 and one at 0.06 (water went past such a paddle in BP7).
#[test]
fn a_paddle_thinner_than_the_kernel_is_refused() {
    let flume = FLUME.replace("DRIVE", "height = 0.03");
    assert!(case(&flume, &[]).is_ok());
    let e = format!("{:#}", case(&flume, &["dx=0.06"]).unwrap_err());
    assert!(e.contains("`wall[0]`") && e.contains("1 particle layer") && e.contains("at least 0.1800 m"), "{e}");
    assert!(e.contains("wall[0].hi[0] - lo[0]") && e.contains("3 layers"), "{e}");
}

/// An inflow paddle reaching into the floor, fed with still water, stays
/// where it is: its gauge measures η from the still water in front, not
/// from the paddle's lowest point (which read +6 cm here and drove the
/// paddle back out of the domain).
#[test]
fn an_inflow_paddle_reaching_into_the_floor_rests_in_still_water() {
    let dir = out_dir("inflow_into_floor_input");
    std::fs::create_dir_all(&dir).unwrap();
    let still = dir.join("still.csv");
    std::fs::write(&still, "t eta\n0 0\n10 0\n").unwrap();
    let text = FLUME
        .replace("DRIVE", &format!("inflow = {:?}", still.display().to_string()))
        .replace("lo = [-0.06, 0.0]\nhi = [0.0, 0.3]", "lo = [-0.06, -0.06]\nhi = [0.0, 0.3]");
    let c = case(&text, &["time.end=0.5", "output.vtk_interval=0.5"]).unwrap();
    let out = out_dir("inflow_into_floor");
    let s = wgsph::run::run(gpu(), &c, "inflow_into_floor", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let (first, last) = (read_vtu(&out.join("vtk/00000.vtu")), read_vtu(&out.join("vtk/00001.vtu")));
    let paddle = |v: &Vtu| -> Vec<(u32, f64)> {
        let mut p: Vec<_> = (0..v.id.len())
            .filter(|&i| v.kind[i] == 1 && v.points[i][0] < 0.0 && v.points[i][1] > 0.0)
            .map(|i| (v.id[i], v.points[i][0]))
            .collect();
        p.sort_by_key(|&(id, _)| id);
        p
    };
    let (p0, p1) = (paddle(&first), paddle(&last));
    assert!(!p0.is_empty() && p0.len() == p1.len(), "{} paddle particles, then {}", p0.len(), p1.len());
    for ((id, x0), (_, x1)) in p0.iter().zip(&p1) {
        assert!((x1 - x0).abs() < 0.005, "paddle particle {id} moved {} m in still water", x1 - x0);
    }
}

/// Goring's stroke √(16 H d / 3) for the flume's wave, H = 0.03 m, d = 0.1 m.
const GORING_STROKE: f64 = 0.126_491_106_406_735_17;

/// A flume 1.5 m long, d = 0.1 m, a piston at its left end (`DRIVE`: what
/// moves it) and a gauge at x = 0.8 m.
const FLUME: &str = r#"
dim = 2
dx = 0.02
[domain]
lo = [-0.2, -0.1]
hi = [1.7, 0.4]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [0.0, -9.81]
[scheme]
type = "wcsph"
c0 = 5.0
[time]
end = 1.9
[[fluid]]
lo = [0.0, 0.0]
hi = [1.5, 0.1]
[[wall]]
type = "piston"
lo = [-0.06, 0.0]
hi = [0.0, 0.3]
DRIVE
[[wall]]
type = "box"
lo = [-0.2, -0.06]
hi = [1.56, 0.0]
[[wall]]
type = "box"
lo = [1.5, 0.0]
hi = [1.56, 0.3]
[output]
probe_interval = 0.02
vtk_interval = 1.9
[[probe]]
type = "level"
name = "gauge"
at = [0.8]
"#;

/// The flume of the piston tests, its paddle moved as `drive` says (a
/// solitary wave H = 0.03 m in d = 0.1 m either way); the paddle travels
/// `stroke` within `stroke_tol` of it.
fn piston_flume(name: &str, drive: &str, stroke: f64, stroke_tol: f64) {
    let text = FLUME;
    let c = case(&text.replace("DRIVE", drive), &[]).unwrap();
    let out = out_dir(name);
    let s = wgsph::run::run(gpu(), &c, name, &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let h = 0.03;
    let first = read_vtu(&out.join("vtk/00000.vtu"));
    let last = read_vtu(&out.join("vtk/00001.vtu"));
    let start: std::collections::HashMap<u32, f64> = (0..first.id.len())
        .filter(|&i| first.kind[i] == 1 && first.points[i][0] < 0.0 && first.points[i][1] > 0.0)
        .map(|i| (first.id[i], first.points[i][0]))
        .collect();
    assert_eq!(start.len(), 45);
    for i in 0..last.id.len() {
        if let Some(x0) = start.get(&last.id[i]) {
            let moved = last.points[i][0] - x0;
            assert!((moved - stroke).abs() < stroke_tol * stroke, "paddle particle moved {moved} m, stroke {stroke} m");
        }
    }
    let (_, rows) = read_csv(&out.join("probes.csv"));
    let still = rows[0][1];
    let crest = rows.iter().map(|r| r[1]).fold(0.0, f64::max) - still;
    assert!((crest - h).abs() < 0.3 * h, "wave at the gauge {crest} m high, asked for {h} m");
}

/// Host memory stays level over a run: an ISPH dam break (sort, rates, the
/// multigrid-preconditioned solve: every kind of kernel, a few thousand
/// dispatches over 120 steps) in its own process. Before kernels read their
/// parameters from storage buffers, lavapipe leaked a recompiled shader at
/// every dispatch (~200 KB each: this run would grow by gigabytes). Measured
/// now: 15.6 MB between the first step and the end (the driver's and the
/// allocator's warm-up: 16.6 MB over twice the steps); the bound, 40 MB,
/// catches any leak of 250 KB a step or more.
#[test]
fn host_memory_stays_level_over_a_run() {
    let out = out_dir("host_memory");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/dam_break_lobovsky_isph_2d.toml");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_wgsph"))
        .arg("run")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .args(["--set", "dx=0.03", "--set", "time.end=0.5"])
        .args(["--set", "output.vtk_interval=1.0", "--set", "output.render.interval=1.0"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mem = &summary["host_memory"];
    let (first, end) = (mem["after_first_step"].as_u64().unwrap(), mem["end"].as_u64().unwrap());
    let steps = summary["steps"].as_u64().unwrap();
    assert!(steps >= 100, "{steps} steps");
    let growth = end.saturating_sub(first) as f64 / (1 << 20) as f64;
    assert!(growth < 40.0, "host memory grew by {growth:.1} MB over {steps} steps: {mem}");
}

/// `--neighbours` from the command line: the ISPH dam break (whose solves
/// walk neighbours in every operator apply) writes the same probes, bit
/// for bit, with neighbour lists as with the cell strips.
#[test]
fn neighbour_strategies_give_the_same_bits_from_the_command_line() {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/dam_break_lobovsky_isph_2d.toml");
    let run = |strategy: &str| {
        let out = out_dir(&format!("neighbours_{strategy}"));
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_wgsph"))
            .args(["--neighbours", strategy, "run"])
            .arg(&config)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .args(["--set", "dx=0.02", "--set", "time.end=0.15", "--set", "output.vtk_interval=1.0"])
            .args(["--set", "output.probe_interval=0.002"])
            .output()
            .unwrap();
        assert!(run.status.success(), "{strategy}: {}", String::from_utf8_lossy(&run.stderr));
        std::fs::read_to_string(out.join("probes.csv")).unwrap()
    };
    let cells = run("cells");
    assert!(cells.lines().count() > 10, "{cells}");
    assert!(cells == run("lists"), "probes differ between the strategies");
}

/// `wgsph render` takes the comma forms the docs show, negative numbers
/// included (`--camera X,Y,Z,TX,TY,TZ,FOV`, `--range MIN,MAX`), and refuses
/// a camera of the wrong length with what it needs.
#[test]
fn render_takes_the_documented_comma_forms() {
    let c = config("dam_break_obstacle_3d.toml", &["dx=0.05"]);
    let host = wgsph::case::build_particles(&c, u64::MAX, 0).unwrap();
    let out = out_dir("render_cli");
    std::fs::create_dir_all(&out).unwrap();
    let vtu = out.join("s.vtu");
    wgsph::io::write_vtu(&vtu, &host, &["velocity".to_string(), "pressure".to_string()], 0.0).unwrap();
    let png = out.join("s.png");
    let render = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_wgsph"))
            .args(["render", vtu.to_str().unwrap(), "--out", png.to_str().unwrap(), "--size", "320x200"])
            .args(extra)
            .output()
            .unwrap()
    };
    let ok = render(&["--camera", "-1.5,-2,1.2,0.8,0.3,0.2,40", "--range", "-1,2", "--field", "pressure"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let bad = render(&["--camera", "1,2,3"]);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && stderr.contains("seven comma-separated numbers"), "{stderr}");
}

/// Every key the case schema accepts is in the case-file reference
/// (docs/cases.md): serde's own refusal of an unknown key lists each
/// table's fields, for every table and every `type` of scheme, wall and
/// probe, so a field added to the schema without its row fails here.
#[test]
fn every_case_key_is_in_the_reference() {
    let reference = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cases.md")).unwrap();
    let base = "dim = 2\ndx = 0.1\n[domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
                gravity = [0.0, -9.81]\n[time]\nend = 1.0\n[[fluid]]\nlo = [0.0, 0.0]\nhi = [0.5, 0.5]\n";
    let wcsph = "[scheme]\ntype = \"wcsph\"\n";
    let mut probes: Vec<String> =
        ["", "[domain]\n", "[physics]\n", "[time]\n", "[[fluid]]\n"].iter().map(|t| format!("{t}__x = 1\n")).collect();
    probes.extend(["wcsph", "isph", "vms"].map(|s| format!("[scheme]\ntype = \"{s}\"\n__x = 1\n")));
    probes.push("[scheme]\ntype = \"isph\"\n[scheme.solver]\n__x = 1\n".into());
    for w in ["tank", "box", "polygon", "line", "piston", "stl", "terrain"] {
        probes.push(format!("{wcsph}[[wall]]\ntype = \"{w}\"\n__x = 1\n"));
    }
    for p in ["pressure", "velocity", "discharge", "level", "levels", "runup", "front"] {
        probes.push(format!("{wcsph}[[probe]]\ntype = \"{p}\"\n__x = 1\n"));
    }
    for t in
        ["[output]", "[output.render]", "[output.render.camera]", "[output.inundation]", "[parallel]", "[[damping]]"]
    {
        probes.push(format!("{wcsph}{t}\n__x = 1\n"));
    }
    probes.push(format!("{wcsph}[physics.wall_friction]\n__x = 1\n"));
    let mut keys = std::collections::BTreeSet::new();
    for probe in &probes {
        let text = if probe.starts_with("[scheme]") || probe.contains("type = \"wcsph\"") {
            format!("{base}{probe}")
        } else {
            format!("{base}{wcsph}{probe}")
        };
        // A table given twice ([domain], [physics], …) merges in TOML terms
        // only through a rewrite: put the probe key in the existing table.
        let text = merge_tables(&text);
        let e = format!("{:#}", parse::<Case>(&text, &[]).unwrap_err());
        let listed = e.split("expected").nth(1).unwrap_or_else(|| panic!("no field list for {probe:?}: {e}"));
        let found: Vec<&str> = listed.split('`').skip(1).step_by(2).collect();
        assert!(!found.is_empty(), "{probe:?}: {e}");
        keys.extend(found.into_iter().map(String::from));
    }
    // The reference names keys in code spans, alone or in a path
    // (`physics.nu`, `[output.render]` `interval`, `width`).
    let named: std::collections::HashSet<&str> = reference
        .split('`')
        .skip(1)
        .step_by(2)
        .flat_map(|span| span.split(|c: char| !(c.is_alphanumeric() || c == '_')))
        .collect();
    let missing: Vec<&String> = keys.iter().filter(|k| !named.contains(k.as_str())).collect();
    assert!(missing.is_empty(), "keys the schema accepts but docs/cases.md does not name: {missing:?}");
    assert!(keys.len() > 60, "only {} keys found: {keys:?}", keys.len());
}

/// Folds a table header that appears twice (`[domain]` in the base and in
/// a probe) into its first appearance.
fn merge_tables(text: &str) -> String {
    let mut tables: Vec<(String, Vec<String>)> = vec![(String::new(), Vec::new())];
    for line in text.lines() {
        if line.starts_with('[') && !line.starts_with("[[") {
            match tables.iter().position(|(h, _)| h == line) {
                Some(k) => {
                    let t = tables.remove(k);
                    tables.push(t);
                }
                None => tables.push((line.to_string(), Vec::new())),
            }
        } else if line.starts_with("[[") {
            tables.push((line.to_string(), Vec::new()));
        } else {
            tables.last_mut().unwrap().1.push(line.to_string());
        }
    }
    tables.into_iter().map(|(h, body)| format!("{h}\n{}\n", body.join("\n"))).collect()
}

/// `wgsph check` on every shipped case (`demo_*` are the demo's own
/// format) at its own spacing: it builds, counts every particle by kind,
/// places every point probe and level gauge, and (cases of at most 10^5
/// particles, to keep CI short) times a two-step trial whose estimate
/// reaches the case's end; the trial leaves nothing behind and a case that
/// does not build is an error.
#[test]
fn check_builds_and_times_every_shipped_case() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.retain(|p| {
        p.extension().is_some_and(|e| e == "toml") && !p.file_stem().unwrap().to_str().unwrap().starts_with("demo_")
    });
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for path in names {
        let c = wgsph::case::load_case(&path, &[]).unwrap();
        let name = path.file_stem().unwrap().to_str().unwrap();
        assert!(c.thin_walls().is_empty(), "{name}: {:?}", c.thin_walls());
        let steps = if c.estimate_particles() <= 1e5 { 2 } else { 0 };
        let r = wgsph::run::check::check(gpu(), &c, name, steps).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let host = wgsph::case::build_particles(&c, u64::MAX, 0).unwrap();
        assert_eq!(r.fluid + r.wall, host.len(), "{name}");
        assert!(r.fluid > 0 && r.bytes_on_device > 0, "{name}: {r:?}");
        let gauges: usize = c
            .probe
            .iter()
            .flat_map(|p| p.expand())
            .filter(|p| {
                use wgsph::case::Probe;
                matches!(p, Probe::Pressure { .. } | Probe::Velocity { .. } | Probe::Level { .. })
            })
            .count();
        assert_eq!(r.probes.len(), gauges, "{name}");
        let Some(t) = r.trial.as_ref() else {
            assert_eq!(steps, 0, "{name}: no trial");
            continue;
        };
        assert_eq!(t.steps, 2, "{name}");
        assert!(t.dt_mean > 0.0 && t.wall_per_step_s > 0.0, "{name}: {t:?}");
        assert!((t.steps_to_end * t.dt_mean - c.time.end).abs() < 1e-9 * c.time.end, "{name}: {t:?}");
        assert!(r.to_string().contains("estimate"), "{name}: {r}");
    }
    let scratch = std::env::temp_dir().join(format!("wgsph-check-{}", std::process::id()));
    assert!(!scratch.exists(), "the trial left {}", scratch.display());
    let huge = config("hydrostatic_2d.toml", &["dx=1e-6"]);
    let e = format!("{:#}", wgsph::run::check::check(gpu(), &huge, "huge", 0).unwrap_err());
    assert!(e.contains("use a larger spacing"), "{e}");
}

/// Side walls that follow the terrain (`sides` on the terrain wall): water
/// at rest on uneven ground up to both ends of the domain, held by
/// vertical walls standing on the ground there (no gaps to jet through, no
/// overlap with the ground's layers), stays at rest: after 0.5 s no fluid
/// particle moves faster than 1 % of √(g d), and none has left.
#[test]
fn side_walls_on_the_terrain_hold_water_at_rest() {
    let text = r#"
dim = 2
dx = 0.02
[domain]
lo = [0.0, -0.15]
hi = [1.0, 0.45]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [0.0, -9.81]
[scheme]
type = "wcsph"
[time]
end = 0.5
[[fluid]]
lo = [0.0, -0.1]
hi = [1.0, 0.2]
[[wall]]
type = "terrain"
profile = [[0.0, 0.05], [0.3, 0.0], [0.6, 0.08], [1.0, 0.02]]
sides = ["-x", "+x"]
side_top = 0.35
[output]
vtk_interval = 0.5
"#;
    let c = case(text, &[]).unwrap();
    let host = wgsph::case::build_particles(&c, u64::MAX, 0).unwrap();
    // The side walls' columns stand on the ground's layers, a spacing apart
    // from the bottom layer to the top: no gap, no overlap.
    let wall_at = |x: f64| {
        let mut z: Vec<f64> = (0..host.len())
            .filter(|&j| host.kind[j] == wgsph::particles::Kind::Wall as u32 && (host.pos[j][0] - x).abs() < 1e-9)
            .map(|j| host.pos[j][1])
            .collect();
        z.sort_by(f64::total_cmp);
        z
    };
    for x in [0.01, 0.05, 0.95, 0.99] {
        let z = wall_at(x);
        assert!(z.windows(2).all(|w| (w[1] - w[0] - c.dx).abs() < 1e-9), "column at {x}: {z:?}");
        assert!(*z.last().unwrap() > 0.33, "column at {x} ends at {:?}", z.last());
    }
    let out = out_dir("terrain_sides");
    let s = wgsph::run::run(gpu(), &c, "sides", &out, false).unwrap();
    assert_eq!(s.out_of_domain, 0);
    let v = read_vtu(&out.join("vtk/00001.vtu"));
    let fastest = (0..v.points.len())
        .filter(|&j| v.kind[j] == 0)
        .map(|j| (v.velocity[3 * j].powi(2) + v.velocity[3 * j + 1].powi(2)).sqrt() as f64)
        .fold(0.0, f64::max);
    let limit = 0.01 * (9.81f64 * 0.2).sqrt();
    assert!(fastest < limit, "the fastest fluid particle moves at {fastest:.4} m/s after 0.5 s (limit {limit:.4})");
}
