//! Comparisons of a run's probes with experiments (the data in the
//! repository's `validation/data/`), and of a fluid at rest with the
//! hydrostatic pressure.
mod bp4;
mod hydrostatic;
mod lobovsky;

pub use bp4::{runup_law, validate_bp4, Bp4Figures};
pub use hydrostatic::{figures as hydrostatic_figures, partial_sums as hydrostatic_sums, HydrostaticFigures};
pub use lobovsky::{validate_lobovsky, LobovskyFigures};

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};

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

/// Linear interpolation of sorted samples at x (clamped at the ends).
pub fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.partition_point(|&v| v < x) {
        0 => ys[0],
        k if k >= xs.len() => ys[xs.len() - 1],
        k => {
            let t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
            ys[k - 1] + t * (ys[k] - ys[k - 1])
        }
    }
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
