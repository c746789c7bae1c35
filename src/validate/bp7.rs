//! NTHMP BP7, the Monai valley (1:400 laboratory model of the 1993
//! Okushiri tsunami): at gauges ch5, ch7 and ch9 the arrival of the first
//! wave (the first time η passes half the record's highest), the highest η
//! and when, and the RMS of η − η_lab over the time both cover; the run's
//! highest runup against the observed 0.08–0.10 m near (5.1575, 1.88); a
//! PNG per gauge against the record. The run's gauges must give η (level
//! probes with `datum` at the still water, as configs/nthmp_bp7_monai_3d.toml
//! has them) and its runup probe the shoreline's elevation.
use std::path::Path;

use anyhow::{bail, Context as _, Result};
use serde::Serialize;

use super::{first_above, read_probes};
use crate::case::table::interpolate;
use crate::io::plot::{LinePlot, Series};

const GAUGES: [&str; 3] = ["ch5", "ch7", "ch9"];
/// The observed runup point the benchmark asks for.
const RUNUP_AT: [f64; 2] = [5.1575, 1.88];

#[derive(Debug, Serialize)]
pub struct GaugeFigures {
    pub gauge: String,
    /// Arrival of the first wave (s): η first above half its record's
    /// maximum; NaN (null) where the run's never gets there.
    pub arrival_sim: f64,
    pub arrival_lab: f64,
    /// Highest η (m) and when (s), over the time the run covers.
    pub max_sim: f64,
    pub max_lab: f64,
    pub max_time_sim: f64,
    pub max_time_lab: f64,
    /// RMS of η − η_lab (m) at the run's samples within the record.
    pub rms: f64,
}

#[derive(Debug, Serialize)]
pub struct Bp7Figures {
    pub gauges: Vec<GaugeFigures>,
    /// The run's highest runup (m above the still water); NaN where its
    /// region stayed dry.
    pub runup_sim: f64,
    /// The six observed runs at the benchmark's point (min, max).
    pub runup_lab: [f64; 2],
    pub runup_within: bool,
    pub sim_end: f64,
}

/// The lab gauges (`gauges_ch5_ch7_ch9.csv`: time in s, η in cm), η in m.
fn read_gauges(path: &Path) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (mut t, mut eta) = (Vec::new(), vec![Vec::new(); 3]);
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("time") {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|w| w.trim().parse())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("{}:{}: expected `time,ch5,ch7,ch9` numbers", path.display(), k + 1))?;
        anyhow::ensure!(v.len() == 4, "{}:{}: {} values, expected 4", path.display(), k + 1, v.len());
        t.push(v[0]);
        for g in 0..3 {
            eta[g].push(0.01 * v[g + 1]);
        }
    }
    Ok((t, eta))
}

/// The observed runups (m) at the point nearest `RUNUP_AT` in OBS_RUNUP.txt
/// (rows `x y` and six runs).
fn read_runup(path: &Path) -> Result<[f64; 2]> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter_map(|l| l.split_whitespace().map(|w| w.parse::<f64>().ok()).collect::<Option<Vec<f64>>>())
        .filter(|r| r.len() >= 3)
        .collect();
    let near = |r: &Vec<f64>| (r[0] - RUNUP_AT[0]).hypot(r[1] - RUNUP_AT[1]);
    let row = rows.iter().min_by(|a, b| near(a).total_cmp(&near(b))).context("no runup rows in OBS_RUNUP.txt")?;
    let runs = &row[2..];
    Ok([runs.iter().copied().fold(f64::INFINITY, f64::min), runs.iter().copied().fold(f64::NEG_INFINITY, f64::max)])
}

/// (time, value) of the largest finite value.
fn highest(t: &[f64], v: &[f64]) -> (f64, f64) {
    t.iter().zip(v).filter(|(_, v)| v.is_finite()).fold((f64::NAN, f64::NAN), |best, (&t, &v)| {
        if best.1.is_nan() || v > best.1 {
            (t, v)
        } else {
            best
        }
    })
}

/// Compares `run/probes.csv` with the data in `data` (the nthmp_bp7
/// folder); writes `run/validation.json` and `run/plots/ch*.png`.
pub fn validate_bp7(run: &Path, data: &Path) -> Result<Bp7Figures> {
    let gauges_file = data.join("gauges_ch5_ch7_ch9.csv");
    if !gauges_file.is_file() {
        bail!(
            "no BP7 data at {}: the checkout's validation/data/nthmp_bp7 is missing; point \
             WGSPH_VALIDATION_DATA at a folder holding nthmp_bp7/ (or pass --data)",
            data.display()
        );
    }
    let (lab_t, lab) = read_gauges(&gauges_file)?;
    let runup_lab = read_runup(&data.join("OBS_RUNUP.txt"))?;
    let table = read_probes(&run.join("probes.csv"))?;
    let col = |name: &str| -> Result<&Vec<f64>> {
        table.columns.iter().find(|(n, _)| n == name).map(|(_, v)| v).with_context(|| {
            format!("probes.csv has no column `{name}`: the case needs gauges ch5, ch7, ch9 and a `runup` probe (configs/nthmp_bp7_monai_3d.toml)")
        })
    };
    let t = &table.time;
    let sim_end = t.last().copied().unwrap_or(0.0);
    let plots = run.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("cannot create {}", plots.display()))?;
    let mut gauges = Vec::new();
    for (g, name) in GAUGES.iter().enumerate() {
        let sim = col(name)?;
        // The record over the time the run covers.
        let covered: Vec<usize> = (0..lab_t.len()).filter(|&k| lab_t[k] <= sim_end).collect();
        let (lt, lv): (Vec<f64>, Vec<f64>) = covered.iter().map(|&k| (lab_t[k], lab[g][k])).unzip();
        let (max_time_lab, max_lab) = highest(&lt, &lv);
        let (max_time_sim, max_sim) = highest(t, sim);
        let (_, record_max) = highest(&lab_t, &lab[g]);
        let d: Vec<f64> = t
            .iter()
            .zip(sim)
            .filter(|(&s, v)| v.is_finite() && s >= lab_t[0] && s <= *lab_t.last().unwrap_or(&0.0))
            .map(|(&s, &v)| v - interpolate(&lab_t, &lab[g], s))
            .collect();
        gauges.push(GaugeFigures {
            gauge: name.to_string(),
            arrival_sim: first_above(t, sim, 0.5 * record_max),
            arrival_lab: first_above(&lab_t, &lab[g], 0.5 * record_max),
            max_sim,
            max_lab,
            max_time_sim,
            max_time_lab,
            rms: (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt(),
        });
        LinePlot {
            title: format!("NTHMP BP7 GAUGE {}", name.to_uppercase()),
            x_label: "T (S)".into(),
            y_label: "ETA (M)".into(),
            series: vec![
                Series { name: "LABORATORY".into(), rgb: [90, 90, 90], points: lt.into_iter().zip(lv).collect() },
                Series {
                    name: "WGSPH".into(),
                    rgb: [31, 119, 180],
                    points: t.iter().copied().zip(sim.iter().copied()).filter(|(_, v)| v.is_finite()).collect(),
                },
            ],
        }
        .save(&plots.join(format!("{name}.png")))?;
    }
    let (_, runup_sim) = highest(t, col("runup")?);
    let figures = Bp7Figures {
        gauges,
        runup_sim,
        runup_lab,
        runup_within: runup_sim >= runup_lab[0] && runup_sim <= runup_lab[1],
        sim_end,
    };
    crate::io::atomic::write(&run.join("validation.json"), serde_json::to_string_pretty(&figures)?.as_bytes())?;
    Ok(figures)
}

impl Bp7Figures {
    /// The figures as lines of text.
    pub fn report(&self) -> String {
        let mut s = format!("NTHMP BP7 Monai valley (the run to t = {:.2} s)\n", self.sim_end);
        let num = |x: f64, unit: &str| if x.is_nan() { "not reached".to_string() } else { format!("{x:.4} {unit}") };
        for g in &self.gauges {
            s.push_str(&format!(
                "  {}: first wave at {} (lab {}); highest {} at {} (lab {} at {}); RMS {}\n",
                g.gauge,
                num(g.arrival_sim, "s"),
                num(g.arrival_lab, "s"),
                num(g.max_sim, "m"),
                num(g.max_time_sim, "s"),
                num(g.max_lab, "m"),
                num(g.max_time_lab, "s"),
                num(g.rms, "m")
            ));
        }
        s.push_str(&format!(
            "  highest runup {} (observed {:.3}..{:.3} m near ({}, {}): {})\n",
            num(self.runup_sim, "m"),
            self.runup_lab[0],
            self.runup_lab[1],
            RUNUP_AT[0],
            RUNUP_AT[1],
            if self.runup_within { "within" } else { "outside" }
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/data/nthmp_bp7")
    }

    /// A run whose gauges read the laboratory record itself, 0.4 s late,
    /// to 25 s, and whose runup reaches 0.09 m: the arrivals and the
    /// highest η's times come out 0.4 s late against the record's own, the
    /// highest values equal, the RMS that of the shift, the runup within
    /// the observed 0.08..0.10 m.
    #[test]
    fn figures_of_a_run_that_is_the_record_shifted() {
        let (lab_t, lab) = read_gauges(&data().join("gauges_ch5_ch7_ch9.csv")).unwrap();
        assert_eq!(lab_t.len(), 3992);
        assert_eq!(read_runup(&data().join("OBS_RUNUP.txt")).unwrap(), [0.08, 0.1]);
        let run = std::env::temp_dir().join(format!("wgsph-bp7-{}", std::process::id()));
        std::fs::create_dir_all(&run).unwrap();
        let shift = 0.4;
        let mut csv = String::from("time,ch5,ch7,ch9,runup\n");
        let times: Vec<f64> = (0..=500).map(|k| 0.05 * k as f64).collect();
        for &t in &times {
            let at = |g: usize| interpolate(&lab_t, &lab[g], t - shift);
            csv.push_str(&format!("{t},{},{},{},{}\n", at(0), at(1), at(2), if t > 15.0 { 0.09 } else { f64::NAN }));
        }
        std::fs::write(run.join("probes.csv"), csv).unwrap();
        let f = validate_bp7(&run, &data()).unwrap();
        for (g, fig) in f.gauges.iter().enumerate() {
            assert!((fig.arrival_sim - fig.arrival_lab - shift).abs() < 0.051, "{}", f.report());
            let (lt, lv): (Vec<f64>, Vec<f64>) =
                (0..lab_t.len()).filter(|&k| lab_t[k] <= 25.0 - shift).map(|k| (lab_t[k], lab[g][k])).unzip();
            let (tmax, vmax) = highest(&lt, &lv);
            assert!(
                (fig.max_sim - vmax).abs() < 1e-12 && (fig.max_time_sim - tmax - shift).abs() < 0.051,
                "{}",
                f.report()
            );
            let want: f64 = {
                let d: Vec<f64> = times
                    .iter()
                    .map(|&t| interpolate(&lab_t, &lab[g], t - shift) - interpolate(&lab_t, &lab[g], t))
                    .collect();
                (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
            };
            assert!((fig.rms - want).abs() < 1e-12 && fig.rms > 0.0, "{}: {} vs {want}", fig.gauge, fig.rms);
        }
        assert!(f.runup_within && (f.runup_sim - 0.09).abs() < 1e-12, "{}", f.report());
        assert!(run.join("plots/ch7.png").is_file() && run.join("validation.json").is_file());
        std::fs::remove_dir_all(&run).unwrap();
    }
}
