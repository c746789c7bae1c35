//! NTHMP benchmark BP4 (Synolakis 1987): the maximum runup R/d of a
//! solitary wave on a 1:19.85 beach from the run's `runup` probe (highest
//! water elevation over the dry beach, R = its maximum over time minus d),
//! against the laboratory scatter for breaking waves (H/d > 0.045: the lab
//! points within ±12 % of the run's H/d) or the runup law
//! R/d = 2.831 sqrt(cot beta) (H/d)^(5/4) within 5 % for non-breaking ones;
//! a PNG of R/d against H/d with the lab points and the run.
use std::path::Path;

use anyhow::{Context as _, Result};
use serde::Serialize;

use super::{read_columns, read_probes};
use crate::io::plot::{LinePlot, Series};

const COT_BETA: f64 = 19.85;
/// Waves above this H/d break on the beach (Synolakis).
const BREAKING: f64 = 0.045;
/// The lab points a breaking run is compared with: H/d within this share.
const WINDOW: f64 = 0.12;
/// Tolerance against the runup law (non-breaking).
const LAW_TOL: f64 = 0.05;

#[derive(Debug, Serialize)]
pub struct Bp4Figures {
    pub h_over_d: f64,
    pub runup_over_d: f64,
    /// t sqrt(g/d) of the maximum.
    pub at_time: f64,
    pub breaking: bool,
    /// [lo, hi] of R/d the run must fall in.
    pub target: [f64; 2],
    pub within: bool,
}

/// The runup law for non-breaking solitary waves.
pub fn runup_law(h_over_d: f64) -> f64 {
    2.831 * COT_BETA.sqrt() * h_over_d.powf(1.25)
}

/// Figures for the run in `run` (probes.csv with a `runup` column) of a
/// wave of H/d `h_over_d` on depth `d`, with the lab data in `data`.
pub fn validate_bp4(run: &Path, data: &Path, h_over_d: f64, d: f64) -> Result<Bp4Figures> {
    let probes = read_probes(&run.join("probes.csv"))?;
    let runup = probes
        .columns
        .iter()
        .find(|(n, _)| n == "runup")
        .map(|(_, v)| v)
        .context("probes.csv has no `runup` column: add a runup probe over the dry beach (see the BP4 case)")?;
    let lab = read_columns(&data.join("lab_runup.txt"))?;
    let scale = (9.81 / d).sqrt();
    let (mut best, mut at) = (0.0f64, f64::NAN);
    for (t, z) in probes.time.iter().zip(runup) {
        if z.is_finite() && z - d > best {
            (best, at) = (z - d, t * scale);
        }
    }
    let r = best / d;
    let breaking = h_over_d > BREAKING;
    let target = if breaking {
        let near: Vec<f64> =
            lab.iter().filter(|(h, _)| (h - h_over_d).abs() <= WINDOW * h_over_d).map(|p| p.1).collect();
        anyhow::ensure!(!near.is_empty(), "no laboratory runup within {:.0} % of H/d = {h_over_d}", 100.0 * WINDOW);
        [near.iter().copied().fold(f64::MAX, f64::min), near.iter().copied().fold(f64::MIN, f64::max)]
    } else {
        let law = runup_law(h_over_d);
        [law * (1.0 - LAW_TOL), law * (1.0 + LAW_TOL)]
    };
    let figures = Bp4Figures {
        h_over_d,
        runup_over_d: r,
        at_time: at,
        breaking,
        target,
        within: r >= target[0] && r <= target[1],
    };
    std::fs::write(run.join("validation.json"), serde_json::to_string_pretty(&figures)?)
        .with_context(|| format!("writing {}", run.join("validation.json").display()))?;
    let plots = run.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("cannot create {}", plots.display()))?;
    let law: Vec<(f64, f64)> = (1..=60).map(|k| k as f64 * 0.0008).map(|h| (h, runup_law(h))).collect();
    LinePlot {
        title: "NTHMP BP4 MAXIMUM RUNUP".into(),
        x_label: "H / D".into(),
        y_label: "R / D".into(),
        series: vec![
            Series { name: "LAB".into(), rgb: [120, 120, 120], points: lab },
            Series { name: "RUNUP LAW".into(), rgb: [60, 120, 220], points: law },
            Series { name: "WGSPH".into(), rgb: [220, 60, 40], points: vec![(h_over_d, r), (h_over_d, r)] },
        ],
    }
    .save(&plots.join("runup.png"))?;
    Ok(figures)
}

impl Bp4Figures {
    pub fn report(&self) -> String {
        format!(
            "NTHMP BP4 solitary-wave runup, H/d = {} ({})\n  maximum runup R/d = {:.4} at t·sqrt(g/d) = {:.1} \
             (target {:.4}..{:.4}: {})\n",
            self.h_over_d,
            if self.breaking { "breaking; lab scatter" } else { "non-breaking; runup law ±5 %" },
            self.runup_over_d,
            self.at_time,
            self.target[0],
            self.target[1],
            if self.within { "within" } else { "outside" }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/validation/nthmp_bp4")
    }

    fn run_with(runup: &[(f64, f64)]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("wgsph-bp4-{}", runup.len()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = String::from("time,runup,front\n");
        for (t, z) in runup {
            csv.push_str(&format!("{t},{z},NaN\n"));
        }
        std::fs::write(dir.join("probes.csv"), csv).unwrap();
        dir
    }

    #[test]
    fn law_gives_the_benchmark_figure() {
        assert!((runup_law(0.0185) - 0.0861).abs() < 5e-4, "{}", runup_law(0.0185));
    }

    #[test]
    fn breaking_runs_are_held_to_the_lab_scatter() {
        // Dry, then water up to 0.3 m + 0.15 m on a d = 0.3 m beach: R/d = 0.5.
        let dir = run_with(&[(0.0, f64::NAN), (1.0, 0.35), (2.0, 0.45), (3.0, 0.4)]);
        let f = validate_bp4(&dir, &data(), 0.3, 0.3).unwrap();
        assert!((f.runup_over_d - 0.5).abs() < 1e-9 && f.breaking);
        assert!((f.at_time - 2.0 * (9.81f64 / 0.3).sqrt()).abs() < 1e-9);
        // The lab's R/d for 0.264 <= H/d <= 0.336.
        let lab = read_columns(&data().join("lab_runup.txt")).unwrap();
        let near: Vec<f64> = lab.iter().filter(|p| (p.0 - 0.3).abs() <= 0.036).map(|p| p.1).collect();
        assert!(!near.is_empty());
        assert_eq!(f.target[0], near.iter().copied().fold(f64::MAX, f64::min));
        assert_eq!(f.within, f.target[0] <= 0.5 && 0.5 <= f.target[1]);
        assert!(dir.join("plots/runup.png").exists() && dir.join("validation.json").exists());
    }

    #[test]
    fn non_breaking_runs_are_held_to_the_law() {
        let d = 0.3;
        let z = d * (1.0 + 0.0861);
        let f = validate_bp4(&run_with(&[(0.0, f64::NAN), (1.0, z)]), &data(), 0.0185, d).unwrap();
        assert!(!f.breaking && f.within, "{f:?}");
        let f = validate_bp4(&run_with(&[(0.0, d * 1.05)]), &data(), 0.0185, d).unwrap();
        assert!(!f.within, "R/d = 0.05 passed the law: {f:?}");
    }
}
