//! Hostile input never panics, hangs or passes as garbage. proptest
//! mutates every shipped case file (values replaced by hostile literals,
//! lines dropped or repeated, the text cut short), `--set` overrides,
//! terrain grids, STL solids (ASCII and binary) and piston series. Each
//! input must, within a time limit, give a case that validates and builds
//! (at most `CAP` particles) or a named, non-empty error. Inputs that once
//! failed are kept by proptest in `tests/fuzz.proptest-regressions` and
//! replayed first.
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use wgsph::case::{build_particles, load_case};

/// The most particles an accepted input may build here.
const CAP: u64 = 20_000;
/// An input taking longer than this has hung.
const LIMIT: Duration = Duration::from_secs(20);

const HOSTILE: &[&str] = &[
    "0",
    "-1",
    "1e-300",
    "1e300",
    "inf",
    "-inf",
    "nan",
    "1e-308",
    "18446744073709551616",
    "-0.0",
    "\"x\"",
    "\"\"",
    "[]",
    "[1e300, -1e300]",
    "[nan, 0.0]",
    "[0.0]",
    "[[0.0, 0.0]]",
    "{}",
    "true",
    "0.5",
    "3",
    "1e-9",
    "-1e9",
    "[-1e308, 1e308, 0.0]",
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped case files (the demo's own format aside).
fn configs() -> Vec<PathBuf> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(root().join("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .filter(|p| !p.file_name().unwrap().to_str().unwrap().starts_with("demo_"))
        .collect();
    names.sort();
    names
}

/// The scratch folder of test `name` with the configs' data files, where
/// its mutated cases are written (their relative paths resolve as in
/// configs/).
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{}-{name}", std::process::id()));
    if !dir.join("terrain").exists() {
        std::fs::create_dir_all(dir.join("terrain")).unwrap();
        for e in std::fs::read_dir(root().join("configs/terrain")).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, dir.join("terrain").join(p.file_name().unwrap())).unwrap();
        }
    }
    dir
}

/// What an input came to: accepted (particles built) or its error.
fn outcome(case: &Path, sets: &[String]) -> Result<usize, String> {
    let c = load_case(case, sets).map_err(|e| format!("{e:#}"))?;
    let host = build_particles(&c, CAP, 400).map_err(|e| format!("{e:#}"))?;
    Ok(host.len())
}

/// Runs `f` on a thread of its own: a panic or a run past `LIMIT` fails.
fn guarded<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    });
    match rx.recv_timeout(LIMIT) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(_)) => Err(TestCaseError::fail(format!("panicked on {what}"))),
        Err(_) => Err(TestCaseError::fail(format!("took over {LIMIT:?} (a hang) on {what}"))),
    }
}

/// A refusal names what is wrong: not empty, not "a wgsph bug".
fn named(result: &Result<usize, String>, what: &str) -> Result<(), TestCaseError> {
    if let Err(e) = result {
        let last = e.rsplit(": ").next().unwrap_or("");
        prop_assert!(!last.trim().is_empty(), "an empty error on {what}: `{e}`");
        prop_assert!(!e.contains("please report"), "a bug report asked for on {what}: `{e}`");
    }
    Ok(())
}

/// One edit of a case file's lines.
#[derive(Debug, Clone)]
enum Edit {
    /// The value of the `line`-th `key = value` line.
    Value {
        line: usize,
        hostile: usize,
    },
    /// The `nth` number anywhere in the line.
    Number {
        line: usize,
        nth: usize,
        hostile: usize,
    },
    Drop {
        line: usize,
    },
    Repeat {
        line: usize,
    },
}

fn edit() -> impl Strategy<Value = Edit> {
    let h = 0..HOSTILE.len();
    prop_oneof![
        4 => (any::<usize>(), h.clone()).prop_map(|(line, hostile)| Edit::Value { line, hostile }),
        4 => (any::<usize>(), 0..4usize, h).prop_map(|(line, nth, hostile)| Edit::Number { line, nth, hostile }),
        1 => any::<usize>().prop_map(|line| Edit::Drop { line }),
        1 => any::<usize>().prop_map(|line| Edit::Repeat { line }),
    ]
}

fn apply(text: &str, edits: &[Edit], cut: Option<usize>) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for e in edits {
        let n = lines.len().max(1);
        match *e {
            Edit::Value { line, hostile } => {
                let values: Vec<usize> = (0..lines.len()).filter(|&k| lines[k].contains(" = ")).collect();
                if let Some(&k) = values.get(line % values.len().max(1)) {
                    let key = lines[k].split(" = ").next().unwrap().to_string();
                    lines[k] = format!("{key} = {}", HOSTILE[hostile]);
                }
            }
            Edit::Number { line, nth, hostile } => {
                if let Some(l) = lines.get_mut(line % n) {
                    *l = replace_number(l, nth, HOSTILE[hostile]);
                }
            }
            Edit::Drop { line } => {
                if !lines.is_empty() {
                    lines.remove(line % n);
                }
            }
            Edit::Repeat { line } => {
                if let Some(l) = lines.get(line % n).cloned() {
                    lines.insert(line % n, l);
                }
            }
        }
    }
    let mut text = lines.join("\n") + "\n";
    if let Some(c) = cut {
        let at = c % (text.len() + 1);
        let at = (0..=at).rev().find(|&k| text.is_char_boundary(k)).unwrap_or(0);
        text.truncate(at);
    }
    text
}

/// `line` with its `nth` number (of those it has, cyclically) replaced.
fn replace_number(line: &str, nth: usize, by: &str) -> String {
    let bytes = line.as_bytes();
    let mut spans = Vec::new();
    let mut k = 0;
    while k < bytes.len() {
        let starts =
            bytes[k].is_ascii_digit() && (k == 0 || !bytes[k - 1].is_ascii_alphabetic() && bytes[k - 1] != b'_');
        if starts {
            let begin = if k > 0 && bytes[k - 1] == b'-' { k - 1 } else { k };
            let mut end = k;
            while end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || b".+-".contains(&bytes[end])) {
                end += 1;
            }
            spans.push((begin, end));
            k = end;
        } else {
            k += 1;
        }
    }
    match spans.get(nth % spans.len().max(1)) {
        Some(&(a, b)) => format!("{}{by}{}", &line[..a], &line[b..]),
        None => line.to_string(),
    }
}

/// The `table.key` paths of a case file's values (array tables by index),
/// for `--set` overrides.
fn keys(text: &str) -> Vec<String> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&key, v, out);
                }
            }
            toml::Value::Array(items) if items.iter().all(|i| i.is_table()) && !items.is_empty() => {
                for (k, v) in items.iter().enumerate() {
                    walk(&format!("{prefix}.{k}"), v, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    let mut out = Vec::new();
    walk("", &toml::Value::Table(text.parse().unwrap()), &mut out);
    out
}

/// An ASCII STL of the unit cube's twelve triangles at `at`.
fn cube_stl(at: [f64; 3]) -> String {
    let v = |i: usize| [at[0] + (i & 1) as f64, at[1] + (i >> 1 & 1) as f64, at[2] + (i >> 2 & 1) as f64];
    let faces = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let mut s = String::from("solid cube\n");
    for f in faces {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for i in f {
            let p = v(i);
            s.push_str(&format!("vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str("endloop\nendfacet\n");
    }
    s + "endsolid cube\n"
}

fn binary_stl(ascii: &str) -> Vec<u8> {
    let numbers: Vec<f32> = ascii
        .lines()
        .filter_map(|l| l.strip_prefix("vertex "))
        .flat_map(|l| l.split(' ').map(|x| x.parse().unwrap()))
        .collect();
    let mut b = vec![0u8; 80];
    b.extend(((numbers.len() / 9) as u32).to_le_bytes());
    for tri in numbers.chunks(9) {
        b.extend([0u8; 12]);
        tri.iter().for_each(|x| b.extend(x.to_le_bytes()));
        b.extend([0u8; 2]);
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6000, failure_persistence: Some(Box::new(
        proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"))), ..ProptestConfig::default() })]

    #[test]
    fn mutated_case_files_are_built_or_refused_by_name(
        which in any::<usize>(),
        edits in prop::collection::vec(edit(), 1..4),
        cut in prop::option::weighted(0.1, any::<usize>()),
    ) {
        let files = configs();
        let file = &files[which % files.len()];
        let text = apply(&std::fs::read_to_string(file).unwrap(), &edits, cut);
        let dir = scratch("cases");
        let case = dir.join(file.file_name().unwrap());
        std::fs::write(&case, &text).unwrap();
        let what = format!("{} edited by {edits:?} cut at {cut:?}:\n{text}", file.display());
        let result = guarded(&what, move || outcome(&case, &[]))?;
        named(&result, &what)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: Some(Box::new(
        proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"))), ..ProptestConfig::default() })]

    #[test]
    fn hostile_overrides_are_applied_or_refused_by_name(
        which in any::<usize>(),
        key in any::<usize>(),
        hostile in 0..HOSTILE.len(),
        novel in prop::bool::weighted(0.1),
    ) {
        let files = configs();
        let file = files[which % files.len()].clone();
        let text = std::fs::read_to_string(&file).unwrap();
        let keys = keys(&text);
        let key = if novel { "output.no_such_key".to_string() } else { keys[key % keys.len()].clone() };
        let sets = vec![format!("{key}={}", HOSTILE[hostile])];
        let what = format!("{} --set {}", file.display(), sets[0]);
        let result = guarded(&what, move || outcome(&file, &sets))?;
        named(&result, &what)?;
    }

    #[test]
    fn mutated_terrain_grids_are_read_or_refused_by_name(
        which in 0..2usize,
        edits in prop::collection::vec((any::<usize>(), 0..4usize, 0..HOSTILE.len()), 1..4),
        cut in prop::option::weighted(0.1, any::<usize>()),
    ) {
        let grid = ["bowl.asc", "conical_island.asc"][which];
        let text = std::fs::read_to_string(root().join("configs/terrain").join(grid)).unwrap();
        let edits: Vec<Edit> = edits.into_iter().map(|(line, nth, hostile)| Edit::Number { line: line % 8, nth, hostile }).collect();
        let text = apply(&text, &edits, cut);
        let dir = scratch("grids");
        std::fs::write(dir.join("terrain").join(grid), &text).unwrap();
        let case = ["terrain_bowl_3d.toml", "tsunami_island_3d.toml"][which];
        std::fs::copy(root().join("configs").join(case), dir.join(case)).unwrap();
        let path = dir.join(case);
        let what = format!("{grid} edited by {edits:?} cut at {cut:?}");
        let sets = vec!["dx=0.1".to_string()];
        let result = guarded(&what, move || outcome(&path, &sets))?;
        named(&result, &what)?;
    }

    #[test]
    fn mutated_stl_and_series_files_are_read_or_refused_by_name(
        at in prop::array::uniform3(-1.0f64..1.0),
        edits in prop::collection::vec((any::<usize>(), 0..4usize, 0..HOSTILE.len()), 1..4),
        flips in prop::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        cut in prop::option::weighted(0.2, any::<usize>()),
    ) {
        let edits: Vec<Edit> = edits.into_iter().map(|(line, nth, hostile)| Edit::Number { line, nth, hostile }).collect();
        let ascii = apply(&cube_stl(at), &edits, cut);
        let mut binary = binary_stl(&cube_stl(at));
        for (k, b) in &flips {
            let n = binary.len();
            binary[k % n] ^= b;
        }
        if let Some(c) = cut {
            binary.truncate(c % (binary.len() + 1));
        }
        let series = apply("t X\n0 0\n0.5 0.1\n1.0 0.2\n1.5 0.25\n", &edits, cut);
        let offshore = apply("t eta u\n0 0 0\n1 0.02 0.2\n2 0 0\n", &edits, cut);
        let eta_only = apply("t eta\n0 0\n1 0.02\n2 0\n", &edits, cut);
        let what = format!("the cube at {at:?} edited by {edits:?}, {flips:?}, cut at {cut:?}");
        let errors = guarded(&what, move || {
            let p = Path::new("fuzz");
            [
                wgsph::case::stl::Mesh::parse(p, ascii.as_bytes()).err(),
                wgsph::case::stl::Mesh::parse(p, &binary).err(),
                wgsph::case::drive::Series::parse(p, &series, wgsph::case::drive::SeriesValues::Displacement).err(),
                wgsph::case::drive::Series::parse(p, &series, wgsph::case::drive::SeriesValues::Velocity).err(),
                wgsph::case::drive::Offshore::parse(p, &offshore).err(),
                wgsph::case::drive::Offshore::parse(p, &eta_only).err(),
            ]
            .map(|e| e.map(|e| format!("{e:#}")))
        })?;
        for e in errors.into_iter().flatten() {
            named(&Err(e), &what)?;
        }
    }
}
