//! Comparisons of a run's probes with experiments (`../shared/validation/`),
//! and of a fluid at rest with the hydrostatic pressure.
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

/// Where validation data lives: `WGSPH_VALIDATION_DATA`, else
/// `../shared/validation` from the working directory.
pub fn data_root() -> PathBuf {
    std::env::var_os("WGSPH_VALIDATION_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/validation"))
}
