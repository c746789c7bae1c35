//! Several ranks under `mpirun` (built with `--features mpi`; `.ci/run`
//! installs OpenMPI and runs these with 2 ranks).
use std::process::Command;

/// `mpirun -n RANKS wgsph ARGS…` with OpenMPI's root and oversubscription
/// switches (CI runs as root on two cores).
fn mpirun(ranks: usize, args: &[&str]) -> std::process::Output {
    mpirun_command(ranks, args).output().expect("mpirun not found: install OpenMPI (`bash .ci/install-deps`)")
}

fn mpirun_command<S: AsRef<std::ffi::OsStr>>(ranks: usize, args: &[S]) -> Command {
    let xdg = std::env::temp_dir().join("wgsph-mpi-xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let mut c = Command::new("mpirun");
    c.args(["-n", &ranks.to_string(), env!("CARGO_BIN_EXE_wgsph")])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .env("XDG_RUNTIME_DIR", &xdg);
    c
}

/// `mpirun` in the background, its output kept.
fn mpirun_spawn<S: AsRef<std::ffi::OsStr>>(ranks: usize, args: &[S]) -> std::process::Child {
    let mut c = mpirun_command(ranks, args);
    c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap()
}

#[test]
fn two_ranks_see_each_other_and_a_gpu_each() {
    let out = mpirun(2, &["ranks"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    for r in 0..2 {
        assert!(stdout.contains(&format!("rank {r} of 2 (local rank {r}): ")), "{stdout}");
    }
    assert_eq!(stdout.matches("2 rank(s) ok").count(), 1, "{stdout}");
    assert!(stdout.contains("Open MPI") || stdout.contains("MPICH"), "{stdout}");
}

/// With a case, rank 0 prints how it splits over the launch's ranks.
#[test]
fn two_ranks_plan_a_case() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let out = mpirun(2, &["ranks", "--case", case, "--set", "dx=0.02"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("over 2 rank(s): slices of cell layers along axis x"), "{stdout}");
    assert!(stdout.contains("rank 0: layers 0..") && stdout.contains("rank 1: layers "), "{stdout}");
}

/// A fresh scratch folder for one test's runs (a used one is refused).
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("wgsph-mpi-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn wgsph(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wgsph")).args(args).output().unwrap()
}

fn ok(out: &std::process::Output) {
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

/// Polls `done` while the launch `child` runs, until it holds (at most 200 s).
fn wait_until(child: &mut std::process::Child, what: &str, done: impl Fn() -> bool) {
    let started = std::time::Instant::now();
    while !done() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before {what}");
        assert!(started.elapsed().as_secs() < 200, "no {what} in 200 s");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// The lines probes.csv holds so far (0 before it exists).
fn probe_lines(dir: &std::path::Path) -> usize {
    std::fs::read_to_string(dir.join("probes.csv")).map_or(0, |t| t.lines().count())
}

/// The `pgrep -f` pattern of the ranks of a run writing to `dir`.
fn ranks_of(dir: &std::path::Path) -> String {
    format!("^{} run .*{}", env!("CARGO_BIN_EXE_wgsph"), dir.display())
}

/// The rows of a run's probes.csv (time first).
fn probe_rows(dir: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join("probes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.trim().parse().unwrap()).collect())
        .collect()
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Every particle of snapshot `stem` (one `.vtu`, or the pieces its
/// `.pvtu` names), keyed by id: (position, velocity, pressure) bits.
fn snapshot(dir: &std::path::Path, stem: &str) -> std::collections::BTreeMap<u32, [u64; 7]> {
    let vtk = dir.join("vtk");
    let files: Vec<_> = if vtk.join(format!("{stem}.vtu")).exists() {
        vec![vtk.join(format!("{stem}.vtu"))]
    } else {
        let pvtu = std::fs::read_to_string(vtk.join(format!("{stem}.pvtu"))).unwrap();
        pvtu.split("Source=\"").skip(1).map(|s| vtk.join(&s[..s.find('"').unwrap()])).collect()
    };
    let mut all = std::collections::BTreeMap::new();
    for f in files {
        let p = wgsph::io::read_vtu(&f).unwrap().particles;
        for i in 0..p.len() {
            let v = p.vel[i];
            let q = p.pos[i];
            let bits = [
                q[0].to_bits(),
                q[1].to_bits(),
                q[2].to_bits(),
                v[0].to_bits() as u64,
                v[1].to_bits() as u64,
                v[2].to_bits() as u64,
                p.pressure[i].to_bits() as u64,
            ];
            assert!(all.insert(p.id[i], bits).is_none(), "particle {} in two pieces", p.id[i]);
        }
    }
    all
}

/// The WCSPH dam break on 1 and 2 ranks: the same bits. Each particle's
/// neighbour sum runs over the same cells in the same order (halo copies
/// sorted like their owners), dt is a minimum (exact in any order) and each
/// probe is read by the rank whose halo completes its neighbourhood, so the
/// probe series and the final snapshot must be identical, not merely close.
/// Rebalancing every 10 steps moves the boundary as the surge runs right,
/// so particles cross it both ways (the flow carries them up, the moving
/// boundary hands layers down).
#[test]
fn wcsph_dam_break_on_two_ranks_is_bitwise_the_one_rank_run() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let tmp = scratch("dam");
    let (one, two) = (tmp.join("one"), tmp.join("two"));
    let sets = [
        "--set",
        "dx=0.02",
        "--set",
        "time.end=0.4",
        "--set",
        "output.vtk_interval=0.2",
        "--set",
        "parallel.rebalance_every=10",
        "--quiet",
    ];
    let args = |dir: &std::path::Path| {
        let mut a = vec!["run", case, "--out", dir.to_str().unwrap()];
        a.extend(sets);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let a1 = args(&one);
    ok(&wgsph(&a1.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let a2 = args(&two);
    ok(&mpirun(2, &a2.iter().map(|s| s.as_str()).collect::<Vec<_>>()));

    let p1 = std::fs::read_to_string(one.join("probes.csv")).unwrap();
    let p2 = std::fs::read_to_string(two.join("probes.csv")).unwrap();
    assert!(p1.lines().count() > 30);
    assert_eq!(p1, p2, "probe series differ between 1 and 2 ranks");
    let (s1, s2) = (summary(&one), summary(&two));
    assert_eq!(s1["steps"], s2["steps"]);
    assert_eq!(s1["particles"], s2["particles"]);
    let ranks = s2["ranks"].as_array().unwrap();
    let own: u64 = ranks.iter().map(|r| r["particles"].as_u64().unwrap()).sum();
    assert_eq!(own, s1["particles"]["total"].as_u64().unwrap(), "particles lost or doubled: {ranks:?}");
    for r in ranks {
        assert!(r["halo"]["migrated_out"].as_u64().unwrap() > 0, "rank sent no migrants: {r}");
        assert!(r["halo"]["rebalances"].as_u64().unwrap() > 0, "never rebalanced: {r}");
        assert!(r["bytes_per_step"].as_f64().unwrap() > 0.0);
    }
    let last = format!("{:05}", s1["snapshots"].as_u64().unwrap() - 1);
    let (v1, v2) = (snapshot(&one, &last), snapshot(&two, &last));
    assert_eq!(v1.len(), v2.len());
    assert!(v1 == v2, "the final snapshots differ");
    assert!(two.join("vtk/series.pvd").exists());
}

/// A block falling through a long empty domain (gravity along x, the
/// domain cut along it) leaves the upper slice: that rank ends with no
/// particle and runs on idle. The block's trailing row follows
/// x0 - g t^2 / 2 (it falls freely; a front probe reads it), and both ranks
/// give the one-rank series.
#[test]
fn a_slice_that_empties_keeps_running() {
    let tmp = scratch("fall");
    std::fs::create_dir_all(&tmp).unwrap();
    let case = tmp.join("fall.toml");
    std::fs::write(
        &case,
        r#"
dim = 2
dx = 0.02
[domain]
lo = [0.0, 0.0]
hi = [1.2, 0.24]
[physics]
rho0 = 1000.0
nu = 1e-6
gravity = [-9.81, 0.0]
[scheme]
type = "wcsph"
[time]
end = 0.3
[[fluid]]
lo = [0.8, 0.06]
hi = [1.0, 0.18]
[output]
probe_interval = 0.01
[[probe]]
type = "front"
name = "top"
lo = [0.0]
hi = [1.2]
toward = "+x"
[parallel]
rebalance_threshold = 1000.0
"#,
    )
    .unwrap();
    let (one, two) = (tmp.join("one"), tmp.join("two"));
    let c = case.to_str().unwrap();
    ok(&wgsph(&["run", c, "--out", one.to_str().unwrap(), "--quiet"]));
    ok(&mpirun(2, &["run", c, "--out", two.to_str().unwrap(), "--quiet"]));
    let p1 = std::fs::read_to_string(one.join("probes.csv")).unwrap();
    assert_eq!(p1, std::fs::read_to_string(two.join("probes.csv")).unwrap());
    let ranks = summary(&two)["ranks"].as_array().unwrap().clone();
    assert_eq!(ranks[1]["particles"].as_u64(), Some(0), "{ranks:?}");
    assert_eq!(ranks[0]["particles"].as_u64(), Some(60), "{ranks:?}");
    // The trailing row's centres start dx/2 inside the block.
    let y0 = 1.0 - 0.01;
    for line in p1.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
        let exact = y0 - 0.5 * 9.81 * v[0] * v[0];
        assert!((v[1] - exact).abs() < 0.25 * 0.02, "t = {}: top at {} m, free fall {exact} m", v[0], v[1]);
    }
}

/// The ISPH tank at rest on 1 and 2 ranks, solved by MG-preconditioned CG:
/// both hold rho g (H - y) within 1 %, the probes agree to 1e-4 rho g H (the
/// dot products add the ranks' partial sums in another order than one
/// rank's tree, so the solves differ by rounding: a few ulps per iteration,
/// far below the solver's 1e-6 tolerance), and every solve takes the same
/// iterations within one (the multigrid is the one-rank multigrid on every
/// rank).
#[test]
fn isph_tank_on_two_ranks_matches_one_rank() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/hydrostatic_isph_2d.toml");
    let tmp = scratch("isph");
    let (one, two) = (tmp.join("one"), tmp.join("two"));
    let sets = ["--set", "dx=0.02", "--set", "time.end=0.5", "--set", "output.probe_interval=0.02", "--quiet"];
    let args = |dir: &std::path::Path| {
        let mut a = vec!["run".to_string(), case.to_string(), "--out".into(), dir.to_str().unwrap().into()];
        a.extend(sets.iter().map(|s| s.to_string()));
        a
    };
    let a1 = args(&one);
    ok(&wgsph(&a1.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let a2 = args(&two);
    ok(&mpirun(2, &a2.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let (r1, r2) = (probe_rows(&one), probe_rows(&two));
    assert_eq!(r1.len(), r2.len());
    let rho_g_h = 1000.0 * 9.81 * 0.5;
    for (a, b) in r1.iter().zip(&r2) {
        assert_eq!(a[0], b[0]);
        for k in 1..3 {
            assert!((a[k] - b[k]).abs() < 1e-4 * rho_g_h, "t = {}: {} vs {} Pa", a[0], a[k], b[k]);
        }
        for (k, y) in [(1, 0.05), (2, 0.25)] {
            let want = 1000.0 * 9.81 * (0.5 - y);
            assert!((b[k] - want).abs() < 0.01 * want, "t = {}: {} Pa, want {want:.1}", b[0], b[k]);
        }
    }
    let (s1, s2) = (summary(&one), summary(&two));
    assert_eq!(s1["steps"], s2["steps"]);
    let (i1, i2) = (&s1["solver"]["iterations"], &s2["solver"]["iterations"]);
    assert_eq!(s2["solver"]["unconverged"].as_u64(), Some(0), "{}", s2["solver"]);
    assert!((i1["mean"].as_f64().unwrap() - i2["mean"].as_f64().unwrap()).abs() <= 1.0, "{i1} vs {i2}");
    assert!(i1["max"].as_u64().unwrap().abs_diff(i2["max"].as_u64().unwrap()) <= 1, "{i1} vs {i2}");
    let ranks = s2["ranks"].as_array().unwrap();
    assert!(ranks.iter().all(|r| r["particles"].as_u64().unwrap() > 0), "{ranks:?}");
}

/// The ISPH dam break's pressure solves take the same iterations, solve by
/// solve in count, on 1, 2, 4 and 8 ranks (oversubscribed): with the cell
/// multigrid's levels split over the ranks as far as they go
/// (`parallel.mg_gather_cells = 0`: each rank smooths, restricts and
/// prolongs its own cells of every level it owns a layer of, one halo layer
/// exchanged with each neighbour) and, on 2 ranks, with the default, which
/// gathers level 0 of a grid this small. Every solve meets the tolerance.
#[test]
fn mg_iteration_counts_are_the_same_on_1_2_4_and_8_ranks() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_isph_2d.toml");
    let tmp = scratch("mg-ranks");
    let run = |ranks: usize, gather: Option<u64>| {
        let dir = tmp.join(format!("r{ranks}-{gather:?}"));
        let mut a = ["run", case, "--out", dir.to_str().unwrap(), "--quiet"].map(String::from).to_vec();
        for set in ["dx=0.02".to_string(), "time.end=0.05".into()]
            .into_iter()
            .chain(gather.map(|g| format!("parallel.mg_gather_cells={g}")))
        {
            a.extend(["--set".to_string(), set]);
        }
        let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        ok(&if ranks == 1 { wgsph(&a) } else { mpirun(ranks, &a) });
        summary(&dir)
    };
    let one = run(1, None);
    let counts = |s: &serde_json::Value| s["solver"]["iterations"]["histogram"].clone();
    assert!(one["solver"]["solves"].as_u64().unwrap() >= 5, "{}", one["solver"]);
    for (ranks, gather) in [(2, Some(0)), (4, Some(0)), (8, Some(0)), (2, None)] {
        let s = run(ranks, gather);
        assert_eq!(s["steps"], one["steps"], "{ranks} ranks");
        assert_eq!(counts(&s), counts(&one), "{ranks} ranks, mg_gather_cells {gather:?}");
        let tol = s["solver"]["tol"].as_f64().unwrap();
        assert!(s["solver"]["residual"]["true_max"].as_f64().unwrap() <= tol, "{}", s["solver"]);
        let applications =
            s["solver"]["iterations"]["total"].as_u64().unwrap() + s["solver"]["solves"].as_u64().unwrap();
        for r in s["ranks"].as_array().unwrap() {
            // Split levels: halo exchanges on each level visit; gathered
            // level 0: one gather an application (and the setup's).
            let per_application = r["halo"]["cell_exchanges"].as_u64().unwrap() as f64 / applications as f64;
            let split = gather == Some(0);
            assert!(if split { per_application > 4.0 } else { per_application < 1.5 }, "{ranks} ranks: {r}");
        }
    }
}

/// The VMS constriction tank on 2 ranks (slices along y, through the
/// neck): the same pressures and pressure error as on one rank, each solve
/// within a few iterations of the one-rank count.
#[test]
fn vms_constriction_on_two_ranks_matches_one_rank() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/hydrostatic_constriction_2d.toml");
    let tmp = scratch("vms");
    let (one, two) = (tmp.join("one"), tmp.join("two"));
    let args = |dir: &std::path::Path| {
        let d = dir.to_str().unwrap().to_string();
        ["run", case, "--out", &d, "--set", "time.end=0.03", "--quiet"].map(String::from).to_vec()
    };
    let a1 = args(&one);
    ok(&wgsph(&a1.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let a2 = args(&two);
    ok(&mpirun(2, &a2.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let (r1, r2) = (probe_rows(&one), probe_rows(&two));
    assert_eq!(r1.len(), r2.len());
    let rho_g_h = 1000.0 * 9.81 * 0.36;
    for (a, b) in r1.iter().zip(&r2) {
        for k in 1..a.len() {
            assert!((a[k] - b[k]).abs() < 1e-4 * rho_g_h, "t = {}: {} vs {} Pa", a[0], a[k], b[k]);
        }
    }
    let (s1, s2) = (summary(&one), summary(&two));
    assert_eq!(s1["steps"], s2["steps"]);
    let (e1, e2) = (s1["hydrostatic"]["rse"].as_f64().unwrap(), s2["hydrostatic"]["rse"].as_f64().unwrap());
    assert!(e2 < 0.0047 && (e1 - e2).abs() < 0.05 * e1, "RSE {e1} on one rank, {e2} on two");
    assert_eq!(s2["solver"]["unconverged"].as_u64(), Some(0), "{}", s2["solver"]);
    let (i1, i2) = (&s1["solver"]["iterations"], &s2["solver"]["iterations"]);
    assert!((i1["mean"].as_f64().unwrap() - i2["mean"].as_f64().unwrap()).abs() <= 2.0, "{i1} vs {i2}");
    let ranks = s2["ranks"].as_array().unwrap();
    assert!(ranks.iter().all(|r| r["particles"].as_u64().unwrap() > 0), "{ranks:?}");
}

/// A run that diverges on 2 ranks: every rank sees the global time-step
/// bound's divergence flag at once, rank 0 writes the failed summary, and
/// the launch ends with a non-zero exit and a message naming the rank, the
/// step and the cause (no rank is left waiting).
#[test]
fn a_diverging_run_on_two_ranks_stops_all_of_them_with_the_cause() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/hydrostatic_2d.toml");
    let out = std::env::temp_dir().join("wgsph-mpi-diverged");
    let _ = std::fs::remove_dir_all(&out);
    let run = mpirun(
        2,
        &[
            "run",
            case,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "dx=0.02",
            "--set",
            "scheme.c0=0.5",
            "--set",
            "scheme.max_speed=0.2",
            "--set",
            "fluid.0.hi=[0.2, 0.3]",
        ],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(
        stderr.contains("error on rank") && stderr.contains("diverged at step") && stderr.contains("max_speed"),
        "{stderr}"
    );
    assert_eq!(summary(&out)["status"], "failed");
    assert!(out.join("probes.csv").exists() && out.join("vtk/00000.pvtu").exists());
}

/// The bowl's inundation maps (a GIS grid of ground, WCSPH) on 2 ranks:
/// maxima over the ranks of bitwise-equal runs, so the same files.
#[test]
fn inundation_maps_on_two_ranks_are_the_one_rank_maps() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain_bowl_3d.toml");
    let tmp = scratch("bowl");
    let (one, two) = (tmp.join("one"), tmp.join("two"));
    let sets = ["--set", "time.end=0.05", "--set", "output.inundation.cell=0.05", "--quiet"];
    let mut a1 = vec!["run", case, "--out", one.to_str().unwrap()];
    a1.extend(sets);
    ok(&wgsph(&a1));
    let mut a2 = vec!["run", case, "--out", two.to_str().unwrap()];
    a2.extend(sets);
    ok(&mpirun(2, &a2));
    for f in ["max_depth.asc", "max_speed.asc"] {
        let (m1, m2) = (
            std::fs::read_to_string(one.join("inundation").join(f)).unwrap(),
            std::fs::read_to_string(two.join("inundation").join(f)).unwrap(),
        );
        assert_eq!(m1, m2, "{f} differs between 1 and 2 ranks");
    }
    assert!(two.join("inundation/max_depth.png").exists());
}

/// The files of a run folder's `vtk/` and its probes.csv, by name.
fn output_bytes(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut files: std::collections::BTreeMap<String, Vec<u8>> = std::fs::read_dir(dir.join("vtk"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_str().unwrap().starts_with('.'))
        .map(|p| (format!("vtk/{}", p.file_name().unwrap().to_str().unwrap()), std::fs::read(&p).unwrap()))
        .collect();
    files.insert("probes.csv".into(), std::fs::read(dir.join("probes.csv")).unwrap());
    files
}

fn assert_same_outputs(a: &std::path::Path, b: &std::path::Path) {
    let (fa, fb) = (output_bytes(a), output_bytes(b));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>(), "{} vs {}", a.display(), b.display());
    for (name, bytes) in &fa {
        assert!(bytes == &fb[name], "{name} differs between {} and {}", a.display(), b.display());
    }
    for key in ["steps", "sim_time", "snapshots", "probe_samples", "solver"] {
        assert_eq!(summary(a)[key], summary(b)[key], "summary.json `{key}`");
    }
}

/// On 2 ranks, a run restarted from an early checkpoint (each rank its own
/// file, the slices as rebalancing left them) ends with the bytes of the
/// run left alone: probes.csv, every .pvtu and every rank's piece.
fn two_ranks_restart(name: &str, case: &str, sets: &[&str], every: u64) -> bool {
    let case = format!("{}/configs/{case}", env!("CARGO_MANIFEST_DIR"));
    let tmp = scratch(name);
    let (whole, stopped) = (tmp.join("whole"), tmp.join("stopped"));
    let args = |dir: &std::path::Path, extra: &[&str]| {
        let mut a = vec!["run".to_string(), case.clone(), "--out".into(), dir.display().to_string(), "--quiet".into()];
        for s in sets {
            a.extend(["--set".to_string(), s.to_string()]);
        }
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| mpirun(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    ok(&run(args(&whole, &[])));
    let rebalanced = summary(&whole)["ranks"].as_array().unwrap().iter().any(|r| r["halo"]["rebalances"] != 0);
    let steps = format!("output.checkpoint.steps={every}");
    let every = ["--set", &steps, "--set", "output.checkpoint.keep=1000"];
    ok(&run(args(&stopped, &every)));
    let mut files: Vec<_> =
        std::fs::read_dir(stopped.join("checkpoints")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 6, "{files:?}");
    // The third from last: on the dam break rebalancing has moved the
    // slices by then.
    let from = &files[files.len() - 6];
    assert!(from.to_str().unwrap().ends_with("-rank-0-of-2.ckpt"), "{files:?}");
    let from = from.display().to_string();
    ok(&run(args(&stopped, &[&every[..], &["--restart", &from]].concat())));
    assert_same_outputs(&whole, &stopped);
    rebalanced
}

#[test]
fn wcsph_restarts_on_two_ranks_bit_for_bit() {
    let sets = [
        "dx=0.03",
        "time.end=0.4",
        "output.vtk_interval=0.1",
        "parallel.rebalance_every=5",
        "parallel.rebalance_threshold=1.01",
    ];
    assert!(two_ranks_restart("restart-wcsph", "dam_break_lobovsky_2d.toml", &sets, 40), "never rebalanced");
}

#[test]
fn isph_restarts_on_two_ranks_bit_for_bit() {
    let sets = ["dx=0.03", "time.end=0.15", "output.vtk_interval=0.05"];
    two_ranks_restart("restart-isph", "dam_break_lobovsky_isph_2d.toml", &sets, 4);
}

#[test]
fn vms_restarts_on_two_ranks_bit_for_bit() {
    let sets = ["time.end=0.012", "output.vtk_interval=0.004"];
    two_ranks_restart("restart-vms", "hydrostatic_constriction_2d.toml", &sets, 4);
}

/// SIGTERM to one rank: both checkpoint at the same step and stop (143);
/// `--restart` on 2 ranks ends with the uninterrupted run's bytes.
#[test]
fn sigterm_to_one_rank_stops_both_and_the_restart_ends_bit_for_bit() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let tmp = scratch("restart-term");
    let (whole, stopped) = (tmp.join("whole"), tmp.join("stopped"));
    let args = |dir: &std::path::Path| {
        let d = dir.display().to_string();
        ["run", case, "--out", &d, "--quiet", "--set", "dx=0.03", "--set", "time.end=0.15"].map(String::from).to_vec()
    };
    let a = args(&whole);
    ok(&mpirun(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let mut child = mpirun_spawn(2, &args(&stopped));
    wait_until(&mut child, "40 probe rows", || probe_lines(&stopped) >= 40);
    let ranks = Command::new("pgrep").args(["-f", &ranks_of(&stopped)]).output().unwrap();
    let pids = String::from_utf8_lossy(&ranks.stdout).into_owned();
    let one = pids.split_whitespace().next().unwrap_or_else(|| panic!("no rank found: {pids:?}"));
    Command::new("kill").args(["-TERM", one]).status().unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("stopped by SIGTERM at step"), "{stderr}");
    assert_eq!(summary(&stopped)["status"], "interrupted");
    let files = std::fs::read_dir(stopped.join("checkpoints")).unwrap().count();
    assert_eq!(files, 2, "one checkpoint per rank");
    let a = [args(&stopped), vec!["--restart".into()]].concat();
    ok(&mpirun(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    assert_same_outputs(&whole, &stopped);
}

/// A rank that stops answering (SIGSTOP: a lost node, a stuck driver)
/// does not hang the other: its next collective waits out
/// `parallel.collective_timeout`, then it ends with a message naming the
/// call and the wait, and the launch ends.
#[test]
fn a_stuck_rank_ends_the_run_with_a_message_not_a_hang() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let out = scratch("stuck");
    let d = out.display().to_string();
    let mut child = mpirun_spawn(
        2,
        &[
            "run",
            case,
            "--out",
            &d,
            "--quiet",
            "--set",
            "dx=0.03",
            "--set",
            "time.end=5",
            "--set",
            // Long enough that a loaded machine's slow steps do not end
            // the run before the rank is stopped.
            "parallel.collective_timeout=10",
        ],
    );
    wait_until(&mut child, "10 probe rows", || probe_lines(&out) >= 10);
    let pattern = ranks_of(&out);
    let pids = Command::new("pgrep").args(["-f", &pattern]).output().unwrap();
    let pids: Vec<String> = String::from_utf8_lossy(&pids.stdout).split_whitespace().map(String::from).collect();
    assert_eq!(pids.len(), 2, "{pids:?}");
    Command::new("kill").args(["-STOP", &pids[1]]).status().unwrap();
    let stopped = std::time::Instant::now();
    let done = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if stopped.elapsed().as_secs() > 90 {
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    // Whatever happened, leave no rank behind.
    let _ = Command::new("pkill").args(["-KILL", "-f", &pattern]).status();
    let status = done.expect("the launch still hangs 90 s after a rank stopped");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("for the other ranks, past parallel.collective_timeout = 10 s"), "{stderr}");
}

/// Both ranks killed outright (SIGKILL) after their second checkpoint: a
/// 2-rank `--restart` resumes from the newest complete pair and ends with
/// the bytes of the run left alone.
#[test]
fn two_ranks_killed_after_a_checkpoint_resume_bit_for_bit() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let tmp = scratch("restart-kill");
    let (whole, killed) = (tmp.join("whole"), tmp.join("killed"));
    let args = |dir: &std::path::Path| {
        let d = dir.display().to_string();
        ["run", case, "--out", &d, "--quiet", "--set", "dx=0.03", "--set", "time.end=0.15"]
            .into_iter()
            .chain(["--set", "output.vtk_interval=0.05", "--set", "output.checkpoint.steps=30"])
            .map(String::from)
            .collect::<Vec<_>>()
    };
    ok(&mpirun(2, &args(&whole).iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    let mut child = mpirun_spawn(2, &args(&killed));
    let count = || std::fs::read_dir(killed.join("checkpoints")).map_or(0, |d| d.count());
    wait_until(&mut child, "a second checkpoint", || count() >= 4);
    std::thread::sleep(std::time::Duration::from_millis(300));
    let pattern = ranks_of(&killed);
    Command::new("pkill").args(["-KILL", "-f", &pattern]).status().unwrap();
    let _ = child.kill();
    child.wait().unwrap();
    assert_eq!(summary(&killed)["status"], "running", "the kill came after the run's end");
    let a = [args(&killed), vec!["--restart".into()]].concat();
    ok(&mpirun(2, &a.iter().map(|s| s.as_str()).collect::<Vec<_>>()));
    assert_same_outputs(&whole, &killed);
}
