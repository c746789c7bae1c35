//! Comparisons of a finished run with experiments (the data in the
//! repository's `validation/data/`): what a case's `validation = …` asks
//! for after `wgsph run`, and `wgsph validate`, both through `compare`.
//! The engine never calls in here; the hydrostatic figure, which needs the
//! particles on the device, is the run's own (`run::hydrostatic`).
mod bp4;
mod bp7;
mod lobovsky;

pub use bp4::{runup_law, validate_bp4, Bp4Figures};
pub use bp7::{validate_bp7, Bp7Figures};
pub use lobovsky::{validate_lobovsky, LobovskyFigures};

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};

use crate::case::Case;

/// The experiments a finished run can be compared with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// The Lobovský et al. (2014) dam break, H = 300 mm.
    Lobovsky,
    /// NTHMP BP4: solitary-wave runup on a 1:19.85 beach.
    Bp4,
    /// NTHMP BP7: the Monai valley (gauges ch5, ch7, ch9 and the runup).
    Bp7,
}

impl Experiment {
    /// The experiment a case's `validation = …` names, if any
    /// ("hydrostatic" is the run's own figure).
    pub fn of_case(case: &Case) -> Option<Self> {
        match case.validation.as_deref() {
            Some("lobovsky2014") => Some(Self::Lobovsky),
            Some("nthmp_bp4") => Some(Self::Bp4),
            Some("nthmp_bp7") => Some(Self::Bp7),
            _ => None,
        }
    }

    /// Its folder under the data root.
    fn folder(self) -> &'static str {
        match self {
            Self::Lobovsky => "lobovsky2014",
            Self::Bp4 => "nthmp_bp4",
            Self::Bp7 => "nthmp_bp7",
        }
    }
}

/// Compares the finished run in `run` with `experiment`'s data (`data`, else
/// its folder under `data_root`), writes `validation.json` and `plots/`
/// into `run` and returns the report. `case` is the case the run was made
/// from, with its file: BP4 reads the wave from it.
pub fn compare(
    experiment: Experiment,
    run: &Path,
    data: Option<&Path>,
    case: Option<(&Case, &Path)>,
) -> Result<String> {
    let data = match data {
        Some(d) => d.to_path_buf(),
        None => data_root(case.map(|c| c.1)).join(experiment.folder()),
    };
    match experiment {
        Experiment::Lobovsky => Ok(validate_lobovsky(run, &data)?.report()),
        Experiment::Bp4 => {
            let (case, _) = case.context("bp4 needs the run's case: --case CASE.toml [--set …]")?;
            let (h, d) = case.solitary_wave().context("the case has no solitary wave")?;
            Ok(validate_bp4(run, &data, h, d)?.report())
        }
        Experiment::Bp7 => Ok(validate_bp7(run, &data)?.report()),
    }
}

/// The first time at which `v` exceeds `level` (NaN if it never does).
fn first_above(t: &[f64], v: &[f64], level: f64) -> f64 {
    t.iter().zip(v).find(|(_, &x)| x > level).map(|(&t, _)| t).unwrap_or(f64::NAN)
}

/// Two-column data (`#` comments skipped).
pub fn read_columns(path: &Path) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_whitespace().map(str::parse::<f64>);
        match (it.next(), it.next()) {
            (Some(Ok(a)), Some(Ok(b))) => out.push((a, b)),
            _ => anyhow::bail!("{}:{}: expected two numbers", path.display(), k + 1),
        }
    }
    Ok(out)
}

/// A probes.csv: the time column and the named probe columns.
pub struct ProbeTable {
    pub time: Vec<f64>,
    pub columns: Vec<(String, Vec<f64>)>,
}

pub fn read_probes(path: &Path) -> Result<ProbeTable> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().context("probes.csv is empty")?.split(',').map(String::from).collect();
    let mut cols = vec![Vec::new(); header.len()];
    for (k, line) in lines.enumerate() {
        for (c, v) in line.split(',').enumerate() {
            let v: f64 = v.parse().with_context(|| format!("{}:{}: bad number `{v}`", path.display(), k + 2))?;
            cols.get_mut(c).context("row longer than the header")?.push(v);
        }
    }
    let time = cols.remove(0);
    Ok(ProbeTable { time, columns: header.into_iter().skip(1).zip(cols).collect() })
}

/// The experiments' data folder inside a checkout.
const DATA: &str = "validation/data";

/// Where the experiments' data folders live: `WGSPH_VALIDATION_DATA`, else
/// the first `validation/data` above the case file, the running binary (a
/// checkout's `target/release/wgsph`) or the working directory, else the
/// one in the source tree this binary was built from.
pub fn data_root(case_file: Option<&Path>) -> PathBuf {
    if let Some(dir) = std::env::var_os("WGSPH_VALIDATION_DATA") {
        return PathBuf::from(dir);
    }
    let case_dir = case_file.and_then(|c| c.canonicalize().ok()).and_then(|c| c.parent().map(Path::to_path_buf));
    let exe_dir = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_path_buf));
    let starts = [case_dir, exe_dir, std::env::current_dir().ok()];
    starts
        .iter()
        .flatten()
        .flat_map(|s| s.ancestors())
        .map(|a| a.join(DATA))
        .find(|d| d.is_dir())
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(DATA))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_is_found_beside_the_case_files_checkout() {
        let root = std::env::temp_dir().join(format!("wgsph-data-root-{}", std::process::id()));
        let data = root.join(DATA);
        std::fs::create_dir_all(&data).unwrap();
        std::fs::create_dir_all(root.join("configs")).unwrap();
        let case = root.join("configs/case.toml");
        std::fs::write(&case, "").unwrap();
        if std::env::var_os("WGSPH_VALIDATION_DATA").is_none() {
            assert_eq!(data_root(Some(&case)), data.canonicalize().unwrap());
            assert!(data_root(None).join("lobovsky2014/pressure").is_dir(), "the checkout carries its data");
        }
        std::fs::remove_dir_all(&root).unwrap();
    }
}
