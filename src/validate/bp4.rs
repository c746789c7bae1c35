//! NTHMP benchmark BP4 (Synolakis 1987): the maximum runup R/d of a
//! solitary wave on a 1:19.85 beach from the run's `runup` probe (highest
//! water elevation over the dry beach, R = its maximum over time minus d),
//! against the laboratory scatter for breaking waves (H/d > 0.045: the lab
//! points within ±12 % of the run's H/d) or the runup law
//! R/d = 2.831 sqrt(cot beta) (H/d)^(5/4) within 5 % for non-breaking ones;
//! a PNG of R/d against H/d with the lab points and the run. With a `levels`
//! transect named `eta` over the beach, also the free surface at the times
//! the lab measured it (`profiles/Case<H/d>.t=N`, t sqrt(g/d) = N): RMS of
//! eta/d over the lab points, and a PNG a time.
use std::path::Path;

use anyhow::{Context as _, Result};
use serde::Serialize;

use super::{read_columns, read_probes, ProbeTable};
use crate::case::table::interpolate;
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
    /// The measured free-surface profiles of this wave height the run reached.
    pub profiles: Vec<ProfileFigure>,
}

#[derive(Debug, Serialize)]
pub struct ProfileFigure {
    /// t sqrt(g/d).
    pub time: f64,
    /// Lab points inside the run's transect.
    pub points: usize,
    /// RMS over them of (eta_run - eta_lab) / d.
    pub rms_eta_over_d: f64,
}

/// The transect gauges `eta@x` of a run: (x, column index) sorted by x.
fn transect(probes: &ProbeTable) -> Vec<(f64, usize)> {
    let mut gauges: Vec<(f64, usize)> = probes
        .columns
        .iter()
        .enumerate()
        .filter_map(|(k, (name, _))| Some((name.strip_prefix("eta@")?.parse::<f64>().ok()?, k)))
        .collect();
    gauges.sort_by(|a, b| a.0.total_cmp(&b.0));
    gauges
}

/// A measured profile: t sqrt(g/d) and its points (x/d, eta/d).
type Profile = (f64, Vec<(f64, f64)>);

/// The lab profiles for waves within WINDOW of `h_over_d`, in time order.
fn lab_profiles(data: &Path, h_over_d: f64) -> Result<Vec<Profile>> {
    let dir = data.join("profiles");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        // Case0_3.t=15: H/d = 0.3 at t sqrt(g/d) = 15.
        let Some((case, time)) = name.strip_prefix("Case").and_then(|r| r.split_once(".t=")) else {
            continue;
        };
        let (Ok(h), Ok(t)) = (case.replace('_', ".").parse::<f64>(), time.parse::<f64>()) else {
            continue;
        };
        if (h - h_over_d).abs() <= WINDOW * h_over_d {
            out.push((t, read_columns(&path)?));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// The run's surface eta/d at the lab's points at each lab time it reached,
/// with a PNG each in `plots`.
fn profile_figures(
    probes: &ProbeTable,
    data: &Path,
    h_over_d: f64,
    d: f64,
    plots: &Path,
) -> Result<Vec<ProfileFigure>> {
    let gauges = transect(probes);
    if gauges.len() < 2 {
        return Ok(Vec::new());
    }
    let scale = (9.81 / d).sqrt();
    let times: Vec<f64> = probes.time.iter().map(|t| t * scale).collect();
    let xs: Vec<f64> = gauges.iter().map(|g| g.0 / d).collect();
    let mut figures = Vec::new();
    for (time, lab) in lab_profiles(data, h_over_d)? {
        if times.last().is_none_or(|&end| end < time) {
            continue;
        }
        // The surface over the transect at this time, eta/d.
        let run: Vec<f64> =
            gauges.iter().map(|&(_, k)| interpolate(&times, &probes.columns[k].1, time) / d - 1.0).collect();
        let inside: Vec<(f64, f64)> = lab.iter().copied().filter(|p| p.0 >= xs[0] && p.0 <= xs[xs.len() - 1]).collect();
        if inside.is_empty() {
            continue;
        }
        let sq: f64 = inside.iter().map(|&(x, eta)| (interpolate(&xs, &run, x) - eta).powi(2)).sum();
        figures.push(ProfileFigure { time, points: inside.len(), rms_eta_over_d: (sq / inside.len() as f64).sqrt() });
        LinePlot {
            title: format!("BP4 SURFACE AT T SQRT(G/D) = {time}"),
            x_label: "X / D".into(),
            y_label: "ETA / D".into(),
            series: vec![
                Series { name: "LAB".into(), rgb: [120, 120, 120], points: inside },
                Series { name: "WGSPH".into(), rgb: [220, 60, 40], points: xs.iter().copied().zip(run).collect() },
            ],
        }
        .save(&plots.join(format!("profile_t{time}.png")))?;
    }
    Ok(figures)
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
    let plots = run.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("cannot create {}", plots.display()))?;
    let figures = Bp4Figures {
        h_over_d,
        runup_over_d: r,
        at_time: at,
        breaking,
        target,
        within: r >= target[0] && r <= target[1],
        profiles: profile_figures(&probes, data, h_over_d, d, &plots)?,
    };
    crate::io::atomic::write(&run.join("validation.json"), serde_json::to_string_pretty(&figures)?.as_bytes())?;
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
        let mut text = format!(
            "NTHMP BP4 solitary-wave runup, H/d = {} ({})\n  maximum runup R/d = {:.4} at t·sqrt(g/d) = {:.1} \
             (target {:.4}..{:.4}: {})\n",
            self.h_over_d,
            if self.breaking { "breaking; lab scatter" } else { "non-breaking; runup law ±5 %" },
            self.runup_over_d,
            self.at_time,
            self.target[0],
            self.target[1],
            if self.within { "within" } else { "outside" }
        );
        if self.profiles.is_empty() {
            text.push_str(
                "  free-surface profiles: none (no `eta` transect, or the run ended before the lab's times)\n",
            );
        }
        for p in &self.profiles {
            text.push_str(&format!(
                "  surface at t·sqrt(g/d) = {}: RMS of eta/d {:.4} over {} lab points\n",
                p.time, p.rms_eta_over_d, p.points
            ));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/nthmp_bp4")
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

    /// A transect whose surface rises uniformly in time, against the lab
    /// points of each profile of the wave computed independently here.
    #[test]
    fn profiles_are_compared_at_the_lab_times() {
        let (d, scale) = (0.3, (9.81f64 / 0.3).sqrt());
        let dir = std::env::temp_dir().join("wgsph-bp4-profiles");
        std::fs::create_dir_all(&dir).unwrap();
        let xs: Vec<f64> = (0..=100).map(|k| -3.0 + 0.06 * k as f64).collect();
        let mut csv = String::from("time,runup");
        for x in &xs {
            csv.push_str(&format!(",eta@{x:.4}"));
        }
        // eta/d = 0.001 t sqrt(g/d), from t = 0 to t sqrt(g/d) = 25.
        let surface = |t: f64| 0.001 * t * scale;
        for t in [0.0, 25.0 / scale] {
            csv.push_str(&format!("\n{t},NaN"));
            for _ in &xs {
                csv.push_str(&format!(",{}", d * (1.0 + surface(t))));
            }
        }
        std::fs::write(dir.join("probes.csv"), csv).unwrap();
        let f = validate_bp4(&dir, &data(), 0.3, d).unwrap();
        // Case0_3 has t = 15, 20, 25 within the run, t = 30 after its end.
        let times: Vec<f64> = f.profiles.iter().map(|p| p.time).collect();
        assert_eq!(times, [15.0, 20.0, 25.0]);
        for p in &f.profiles {
            let lab = read_columns(&data().join(format!("profiles/Case0_3.t={}", p.time))).unwrap();
            let inside: Vec<f64> = lab.iter().filter(|q| q.0 >= -10.0 && q.0 <= 10.0).map(|q| q.1).collect();
            let rms =
                (inside.iter().map(|eta| (0.001 * p.time - eta).powi(2)).sum::<f64>() / inside.len() as f64).sqrt();
            assert_eq!(p.points, inside.len());
            assert!((p.rms_eta_over_d - rms).abs() < 1e-9, "t = {}: {} vs {rms}", p.time, p.rms_eta_over_d);
            assert!(dir.join(format!("plots/profile_t{}.png", p.time)).exists());
        }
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
