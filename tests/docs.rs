//! Every `wgsph` command line shown in README.md, CONTRIBUTING.md,
//! VALIDATION.md, benches/RESULTS.md and docs/ runs against the binary, in
//! document order, with small settings: runs at twice the case's spacing
//! for a few steps into a scratch folder, benches at a few thousand
//! particles. A `validate` or `render` reads the run before it. Synopses
//! (`[options]`, `a|b`, `…`, placeholders) are checked flag by flag against
//! the subcommand's `--help`.
use std::path::{Path, PathBuf};
use std::process::Command;

const DOCS: [&str; 4] = ["README.md", "CONTRIBUTING.md", "VALIDATION.md", "benches/RESULTS.md"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The documents, in order: the top-level ones, then docs/ by name.
fn documents() -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = DOCS.iter().map(|d| root().join(d)).collect();
    let mut more: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    more.sort();
    docs.extend(more);
    docs
}

/// Inline code spans (joined across line breaks) and the lines of fenced
/// or indented code blocks.
fn code_spans(text: &str) -> Vec<String> {
    let mut spans = Vec::new();
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced || line.starts_with("    ") && !line.trim_start().starts_with(['-', '|']) {
            spans.push(line.split(" #").next().unwrap().trim().to_string());
        } else {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    spans.extend(prose.split('`').skip(1).step_by(2).map(|s| s.split_whitespace().collect::<Vec<_>>().join(" ")));
    spans
}

/// The arguments after `wgsph` of a command span, or None for other code.
fn wgsph_args(span: &str) -> Option<Vec<String>> {
    let span = span.trim_start_matches("bash .ci/install-deps && ");
    let mut words = split(span);
    if words.first().is_some_and(|w| w == "mpirun") {
        words.drain(..3.min(words.len()));
    }
    let skip = match words.first()?.as_str() {
        "wgsph" | "target/release/wgsph" => 1,
        "cargo" if words.get(1).is_some_and(|w| w == "run") => words.iter().position(|w| w == "--")? + 1,
        _ => return None,
    };
    // A bare `wgsph` names the program, not a command.
    Some(words.split_off(skip)).filter(|args| !args.is_empty())
}

/// Shell words, with double quotes.
fn split(s: &str) -> Vec<String> {
    let (mut words, mut word, mut quoted, mut any) = (Vec::new(), String::new(), false, false);
    for c in s.chars() {
        match c {
            '"' => (quoted, any) = (!quoted, true),
            c if c.is_whitespace() && !quoted => {
                if any {
                    words.push(std::mem::take(&mut word));
                }
                any = false;
            }
            c => (word.push(c), any = true).1,
        }
    }
    if any {
        words.push(word);
    }
    words
}

/// The subcommand's index in `args` (global flags may come first).
fn subcommand(args: &[String]) -> Option<usize> {
    let mut k = 0;
    while k < args.len() {
        match args[k].as_str() {
            "--neighbours" => k += 2,
            a if a.starts_with('-') => k += 1,
            _ => return Some(k),
        }
    }
    None
}

fn wgsph(args: &[String], dir: &Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wgsph"))
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()))
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

/// A synopsis: every flag it shows is one the subcommand (or wgsph) takes.
fn check_synopsis(args: &[String], shown: &str, scratch: &Path) {
    let sub = subcommand(args).unwrap_or_else(|| panic!("`{shown}`: no subcommand"));
    let name = args[sub].trim_matches(|c: char| !c.is_alphanumeric()).to_string();
    let (ok, help) = wgsph(&[name.clone(), "--help".into()], scratch);
    assert!(ok, "`{shown}`: no subcommand `{name}`:\n{help}");
    for flag in args.iter().filter_map(|a| a.trim_start_matches('[').strip_prefix("--")) {
        let flag: String = flag.chars().take_while(|c| c.is_alphanumeric() || *c == '-').collect();
        assert!(help.contains(&format!("--{flag}")), "`{shown}`: `wgsph {name}` takes no --{flag}");
    }
}

/// Placeholders `Runs::small` fills in: the run's folder and spacing, a
/// JSON file.
const FILLED: [&str; 4] = ["DIR", "RUN_DIR", "dx=DX", "FILE"];

/// Optional parts, alternatives, ellipses or a placeholder left.
fn is_synopsis(args: &[String]) -> bool {
    args.iter()
        .filter(|a| !FILLED.contains(&a.as_str()))
        .any(|a| a.contains(['[', '|', '…']) || a.chars().all(|c| c.is_ascii_uppercase() || "_.,".contains(c)))
}

/// A subcommand named in prose (`wgsph run`, `wgsph validate bp4`).
fn is_mention(args: &[String]) -> bool {
    args.len() == 1 || args.len() == 2 && !args[1].contains(['/', '.', '-'])
}

/// Removes `flag` and the values after it (up to the next flag).
fn drop_flag(args: &mut Vec<String>, flag: &str) {
    while let Some(k) = args.iter().position(|a| a == flag) {
        let end = (k + 1..args.len()).find(|&j| args[j].starts_with("--")).unwrap_or(args.len());
        args.drain(k..end);
    }
}

/// Removes `--set key=…`.
fn drop_set(args: &mut Vec<String>, key: &str) {
    while let Some(k) = args.windows(2).position(|w| w[0] == "--set" && w[1].starts_with(&format!("{key}="))) {
        args.drain(k..k + 2);
    }
}

/// The previous run's folder, for `DIR` after a run.
struct Runs {
    scratch: PathBuf,
    count: usize,
    /// The last run's folder and spacing.
    last: Option<(PathBuf, f64)>,
}

impl Runs {
    fn last(&self, shown: &str) -> (PathBuf, f64) {
        self.last.clone().unwrap_or_else(|| panic!("`{shown}` reads a run, but no run is shown before it"))
    }

    /// `args` with placeholders filled in and small settings.
    fn small(&mut self, mut args: Vec<String>, shown: &str) -> Vec<String> {
        let sub = subcommand(&args).unwrap();
        let out = self.scratch.join(format!("run{}", self.count));
        match args[sub].as_str() {
            "run" => {
                self.count += 1;
                drop_flag(&mut args, "--out");
                let case = wgsph::case::load_case(&root().join(&args[sub + 1]), &[]).unwrap();
                let dx = args.iter().find_map(|a| a.strip_prefix("dx=")).map_or(2.0 * case.dx, |d| {
                    if d == "DX" {
                        2.0 * case.dx
                    } else {
                        d.parse().unwrap()
                    }
                });
                drop_set(&mut args, "dx");
                for set in [format!("dx={dx}"), "time.end=0.003".into()] {
                    args.extend(["--set".into(), set]);
                }
                args.extend(["--quiet".into(), "--out".into(), out.display().to_string()]);
                self.last = Some((out, dx));
            }
            "validate" | "render" => {
                let (run, dx) = self.last(shown);
                for a in args.iter_mut() {
                    if a == "DIR" || a == "RUN_DIR" {
                        *a = run.display().to_string();
                    }
                    if a == "dx=DX" {
                        *a = format!("dx={dx}");
                    }
                }
                if args[sub] == "render" {
                    let snap = std::fs::read_dir(run.join("vtk"))
                        .unwrap()
                        .map(|e| e.unwrap().path())
                        .find(|p| p.extension().is_some_and(|e| e == "vtu"));
                    args[sub + 1] = snap.unwrap().display().to_string();
                    drop_flag(&mut args, "--out");
                    args.extend(["--out".into(), self.scratch.join("frame.png").display().to_string()]);
                }
            }
            "bench" => {
                let set = [
                    "--sizes",
                    "--repeats",
                    "--solver-sizes",
                    "--solver-sizes-3d",
                    "--ranks",
                    "--vms-dx",
                    "--vms-steps",
                ];
                for flag in set {
                    drop_flag(&mut args, flag);
                }
                if let Some(k) = args.iter().position(|a| a == "--json") {
                    args[k + 1] = self.scratch.join("bench.json").display().to_string();
                }
                let small = "--sizes 3000 --repeats 1 --solver-sizes 600 --solver-sizes-3d --ranks 1 --vms-dx 0.02 --vms-steps 2";
                args.extend(small.split(' ').map(String::from));
            }
            "demo" => {
                drop_flag(&mut args, "--out");
                args.extend(["--out".into(), out.display().to_string()]);
            }
            _ => {}
        }
        args
    }
}

#[test]
fn every_documented_command_runs() {
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("docs-commands");
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch).unwrap();
    let mut runs = Runs { scratch: scratch.clone(), count: 0, last: None };
    let (mut ran, mut synopses) = (0, 0);
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let name = doc.strip_prefix(root()).unwrap().display().to_string();
        for span in code_spans(&text) {
            let Some(args) = wgsph_args(&span) else { continue };
            let shown = format!("{name}: {span}");
            if is_mention(&args) || is_synopsis(&args) {
                println!("{shown} (synopsis)");
                check_synopsis(&args, &shown, &scratch);
                synopses += 1;
                continue;
            }
            let args = runs.small(args, &shown);
            println!("{shown}\n  as wgsph {}", args.join(" "));
            let (ok, out) = wgsph(&args, root());
            assert!(ok, "`{shown}` failed as `wgsph {}`:\n{out}", args.join(" "));
            ran += 1;
        }
    }
    assert!(ran >= 10 && synopses >= 10, "{ran} commands ran, {synopses} synopses checked");
}
