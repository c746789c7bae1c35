//! Checkpoint and restart from the command line: a run restarted from a
//! checkpoint (taken on its cadence, on SIGTERM, or the newest one left by
//! a run killed with SIGKILL) ends with the same bytes in probes.csv and in
//! every snapshot as the run left alone, for WCSPH, ISPH and VMS; and a
//! checkpoint that does not fit the run is refused with the reason.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// (case, --set overrides) per scheme: small, yet dozens of steps.
const WCSPH: (&str, &[&str]) = (
    "dam_break_lobovsky_2d.toml",
    &[
        "dx=0.03",
        "time.end=0.12",
        "output.vtk_interval=0.03",
        "output.fields=[\"velocity\",\"pressure\",\"density\",\"kind\",\"id\"]",
    ],
);
const ISPH: (&str, &[&str]) =
    ("dam_break_lobovsky_isph_2d.toml", &["dx=0.03", "time.end=0.2", "output.vtk_interval=0.05"]);
const VMS: (&str, &[&str]) =
    ("dam_break_lobovsky_vms_2d.toml", &["dx=0.04", "time.end=0.008", "output.vtk_interval=0.002"]);

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("restart").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.parent().unwrap()).unwrap();
    d
}

fn command(case: (&str, &[&str]), out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wgsph"));
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(case.0);
    c.args(["run", file.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]);
    for s in case.1 {
        c.args(["--set", s]);
    }
    c.args(extra).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

fn run(case: (&str, &[&str]), out: &Path, extra: &[&str]) -> Output {
    command(case, out, extra).output().unwrap()
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    o
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The checkpoints a run left, oldest first.
fn checkpoints(out: &Path) -> Vec<PathBuf> {
    let mut all: Vec<PathBuf> = std::fs::read_dir(out.join("checkpoints"))
        .map(|d| d.map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "ckpt")).collect())
        .unwrap_or_default();
    all.sort();
    all
}

/// probes.csv, the snapshots and the series are the same bytes in both.
fn assert_same_outputs(a: &Path, b: &Path) {
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap_or_else(|e| panic!("{}/{f}: {e}", d.display()));
    assert!(read(a, "probes.csv") == read(b, "probes.csv"), "probes.csv differs: {} vs {}", a.display(), b.display());
    let names = |d: &Path| {
        let mut v: Vec<String> =
            std::fs::read_dir(d.join("vtk")).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b), "the snapshot files differ");
    for f in names(a) {
        let f = format!("vtk/{f}");
        assert!(read(a, &f) == read(b, &f), "{f} differs between {} and {}", a.display(), b.display());
    }
    let summary = |d: &Path| -> serde_json::Value { serde_json::from_slice(&read(d, "summary.json")).unwrap() };
    let (sa, sb) = (summary(a), summary(b));
    for key in
        ["status", "steps", "sim_time", "dt_min", "dt_max", "snapshots", "probe_samples", "out_of_domain", "solver"]
    {
        assert_eq!(sa[key], sb[key], "summary.json `{key}`");
    }
}

/// A run with checkpoints every few steps, restarted from an early one in
/// a copy of its folder, ends as the run left alone did.
fn restart_from_an_early_checkpoint(case: (&str, &[&str]), name: &str) {
    let whole = scratch(&format!("{name}-whole"));
    ok(run(case, &whole, &[]));
    let stopped = scratch(&format!("{name}-checkpointed"));
    let every = ["--set", "output.checkpoint.steps=5", "--set", "output.checkpoint.keep=1000"];
    ok(run(case, &stopped, &every));
    assert_same_outputs(&whole, &stopped);
    let all = checkpoints(&stopped);
    assert!(all.len() >= 3, "{name}: {} checkpoints", all.len());
    let from = &all[1];
    // What the restart must cut back or remove: the rows and snapshots after it.
    let o = ok(run(case, &stopped, &[&every[..], &["--restart", from.to_str().unwrap()]].concat()));
    assert!(!stderr(&o).contains("error"), "{}", stderr(&o));
    assert_same_outputs(&whole, &stopped);
}

#[test]
fn wcsph_restarts_bit_for_bit() {
    restart_from_an_early_checkpoint(WCSPH, "wcsph");
}

#[test]
fn isph_restarts_bit_for_bit() {
    restart_from_an_early_checkpoint(ISPH, "isph");
}

#[test]
fn vms_restarts_bit_for_bit() {
    restart_from_an_early_checkpoint(VMS, "vms");
}

/// Waits until `out/probes.csv` has `rows` rows (the run is well under way).
fn wait_for_rows(child: &mut Child, out: &Path, rows: usize) {
    let started = Instant::now();
    loop {
        let n = std::fs::read_to_string(out.join("probes.csv")).map(|t| t.lines().count()).unwrap_or(0);
        if n > rows {
            return;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before {rows} probe rows");
        assert!(started.elapsed() < Duration::from_secs(120), "no {rows} probe rows in 120 s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGTERM (what a scheduler sends before the kill) writes a checkpoint
/// and stops with 143 and status "interrupted"; `--restart` goes on from it
/// to the bytes of the uninterrupted run.
#[test]
fn sigterm_checkpoints_and_the_restart_ends_bit_for_bit() {
    let whole = scratch("term-whole");
    ok(run(WCSPH, &whole, &[]));
    let out = scratch("term");
    let mut child = command(WCSPH, &out, &[]).spawn().unwrap();
    wait_for_rows(&mut child, &out, 30);
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(stderr(&o).contains("stopped by SIGTERM at step"), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted");
    assert_eq!(checkpoints(&out).len(), 1);
    ok(run(WCSPH, &out, &["--restart"]));
    assert_same_outputs(&whole, &out);
}

/// A run killed outright (SIGKILL) after a checkpoint resumes from the
/// newest one; the rows and snapshots it wrote after it are replaced.
#[test]
fn a_run_killed_after_a_checkpoint_resumes_from_the_newest() {
    let whole = scratch("kill-whole");
    ok(run(ISPH, &whole, &[]));
    let out = scratch("kill");
    let every = ["--set", "output.checkpoint.steps=3"];
    let mut child = command(ISPH, &out, &every).spawn().unwrap();
    let started = Instant::now();
    while checkpoints(&out).len() < 2 {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its second checkpoint");
        assert!(started.elapsed() < Duration::from_secs(120), "no checkpoint in 120 s");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    ok(run(ISPH, &out, &[&every[..], &["--restart"]].concat()));
    assert_same_outputs(&whole, &out);
}

/// Another case, another resolution, another rank count, another build or
/// a damaged file: each refused with its reason, nothing of the run lost.
#[test]
fn a_checkpoint_that_does_not_fit_is_refused_with_the_reason() {
    let out = scratch("refusals");
    let none = run(WCSPH, &out, &["--restart"]);
    assert!(stderr(&none).contains("no checkpoint in"), "{}", stderr(&none));
    ok(run(WCSPH, &out, &["--set", "output.checkpoint.steps=20"]));
    let probes = std::fs::read(out.join("probes.csv")).unwrap();
    let file = checkpoints(&out).pop().unwrap();
    let refused = |extra: &[&str], why: &str| {
        let o = run(WCSPH, &out, &[extra, &["--restart", file.to_str().unwrap()]].concat());
        assert!(!o.status.success() && stderr(&o).contains(why), "expected `{why}`:\n{}", stderr(&o));
        assert_eq!(std::fs::read(out.join("probes.csv")).unwrap(), probes, "probes.csv was touched");
    };
    refused(&["--set", "dx=0.025"], "is of another case: `dx: 0.03` there, `dx: 0.025` here");
    refused(&["--set", "physics.nu=2e-6"], "is of another case");
    refused(&["--overwrite"], "cannot be used with");

    let other_ranks = out.join("checkpoints").join("step-0000000020-rank-0-of-2.ckpt");
    std::fs::copy(&file, &other_ranks).unwrap();
    let o = run(WCSPH, &out, &["--restart", other_ranks.to_str().unwrap()]);
    assert!(stderr(&o).contains("written by 2 ranks and this run has 1"), "{}", stderr(&o));
    std::fs::remove_file(&other_ranks).unwrap();

    let bytes = std::fs::read(&file).unwrap();
    let text = String::from_utf8_lossy(&bytes[..4096.min(bytes.len())]).into_owned();
    let version = format!("wgsph {}", env!("CARGO_PKG_VERSION"));
    assert!(text.contains(&version), "the header names the engine");
    let older = replace(&bytes, version.as_bytes(), b"wgsph 0.0.0");
    std::fs::write(&file, &older).unwrap();
    refused(&[], "was written by wgsph 0.0.0");
    std::fs::write(&file, &bytes[..bytes.len() - 100]).unwrap();
    refused(&[], "is cut short");
}

/// `bytes` with the first `from` replaced by `to` (the same length).
fn replace(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    assert_eq!(from.len(), to.len());
    let at = bytes.windows(from.len()).position(|w| w == from).unwrap();
    let mut out = bytes.to_vec();
    out[at..at + from.len()].copy_from_slice(to);
    out
}
