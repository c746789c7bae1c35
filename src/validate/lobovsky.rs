//! The Lobovský et al. (2014) dam break, H = 300 mm: front arrival at the
//! gauges H2-H4, impact time, peak and post-impact level at sensor 1, RMS
//! difference of every gauge over t sqrt(g/H) <= 6, and a PNG per sensor
//! and gauge against the measurements.
use std::path::Path;

use anyhow::{bail, Context as _, Result};
use serde::Serialize;

use super::{first_above, read_columns, read_probes};
use crate::case::table::interpolate;
use crate::io::plot::{LinePlot, Series};

const H: f64 = 0.3;
const RHO_G_H: f64 = 1000.0 * 9.81 * H;
/// Front arrival: first h/H above this (the experiment's definition).
const FRONT: f64 = 0.02;
/// Impact: first p/(rho g H) above this at sensor 1.
const IMPACT: f64 = 0.2;
/// Window of the post-impact (quasi-static) level at sensor 1, t sqrt(g/H).
const POST: (f64, f64) = (3.0, 5.0);
const GAUGES: [(&str, &[u32]); 4] = [("H1", &[2]), ("H2", &[3, 4]), ("H3", &[3, 4]), ("H4", &[4, 5])];

#[derive(Debug, Serialize)]
pub struct Arrival {
    pub gauge: String,
    pub sim: f64,
    pub experiment: f64,
    pub rel_error: f64,
}

#[derive(Debug, Serialize)]
pub struct GaugeRms {
    pub gauge: String,
    /// RMS of (h_sim - h_exp)/H over t sqrt(g/H) <= 6 (or the run's end),
    /// mean over the runs.
    pub rms: f64,
}

#[derive(Debug, Serialize)]
pub struct LobovskyFigures {
    pub front_arrival: Vec<Arrival>,
    pub impact_sim: f64,
    pub impact_experiment: f64,
    pub impact_rel_error: f64,
    pub sensor1_peak_sim: f64,
    pub sensor1_peak_experiment: f64,
    /// Mean p/(rho g H) at sensor 1 over t sqrt(g/H) in [3, 5]; NaN (null)
    /// where the run ended before the window did.
    pub sensor1_post_sim: f64,
    pub sensor1_post_experiment: f64,
    /// Experiment mean ± 2 standard deviations over the same window.
    pub sensor1_post_band: [f64; 2],
    pub sensor1_post_within_band: bool,
    pub gauge_rms: Vec<GaugeRms>,
    /// The run's last sample, t sqrt(g/H): a run that stopped early
    /// (diverged) has no figures past it.
    pub sim_end: f64,
}

fn mean_std(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = v.collect();
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64;
    (m, var.sqrt())
}

fn unzip(d: &[(f64, f64)]) -> (Vec<f64>, Vec<f64>) {
    d.iter().copied().unzip()
}

/// Compares `run/probes.csv` with the data in `data` (the lobovsky2014
/// folder); writes `run/validation.json` and `run/plots/*.png`.
pub fn validate_lobovsky(run: &Path, data: &Path) -> Result<LobovskyFigures> {
    if !data.join("pressure").is_dir() {
        bail!(
            "no Lobovský data at {}: the checkout's validation/data/lobovsky2014 is missing; \
             point WGSPH_VALIDATION_DATA at a folder holding lobovsky2014/ (or pass --data)",
            data.display()
        );
    }
    let table = read_probes(&run.join("probes.csv"))?;
    let (time, cols) = (&table.time, &table.columns);
    let col = |name: &str| -> Result<&Vec<f64>> {
        cols.iter().find(|(n, _)| n == name).map(|(_, v)| v).with_context(|| {
            format!("probes.csv has no column `{name}`: the case needs probes P1-P4 and H1-H4 (configs/dam_break_lobovsky_2d.toml)")
        })
    };
    let scale = (9.81 / H).sqrt();
    let tau: Vec<f64> = time.iter().map(|t| t * scale).collect();
    let plots = run.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("cannot create {}", plots.display()))?;
    let sim_rgb = [31, 119, 180];
    let exp_rgb = [[90, 90, 90], [214, 39, 40]];

    // Sensors P1-P4 against sensor_1..4.
    let mut sensor1 = ((Vec::new(), Vec::new()), Vec::new());
    for k in 1..=4 {
        let exp = read_columns(&data.join(format!("pressure/sensor_{k}.dat")))?;
        let sim: Vec<f64> = col(&format!("P{k}"))?.iter().map(|p| p / RHO_G_H).collect();
        let t_end = exp.last().map(|p| p.0).unwrap_or(0.0);
        LinePlot {
            title: format!("LOBOVSKY 2014 SENSOR {k} (P{k})"),
            x_label: "T SQRT(G/H)".into(),
            y_label: "P / (RHO G H)".into(),
            series: vec![
                Series { name: "EXPERIMENT".into(), rgb: exp_rgb[0], points: exp.clone() },
                Series {
                    name: "WGSPH".into(),
                    rgb: sim_rgb,
                    points: tau.iter().copied().zip(sim.iter().copied()).filter(|(t, _)| *t <= t_end).collect(),
                },
            ],
        }
        .save(&plots.join(format!("P{k}.png")))?;
        if k == 1 {
            sensor1 = (unzip(&exp), sim);
        }
    }
    let ((exp_t, exp_p), sim_p) = sensor1;
    let impact_sim = first_above(&tau, &sim_p, IMPACT);
    let impact_exp = first_above(&exp_t, &exp_p, IMPACT);
    let near = |t: &[f64], v: &[f64], at: f64| {
        t.iter().zip(v).filter(|(&t, _)| t >= at - 0.1 && t <= at + 0.5).map(|(_, &v)| v).fold(f64::NAN, f64::max)
    };
    let post =
        |t: &[f64], v: &[f64]| mean_std(t.iter().zip(v).filter(|(&t, _)| t >= POST.0 && t <= POST.1).map(|(_, &v)| v));
    let sim_end = tau.last().copied().unwrap_or(0.0);
    let post_sim = if sim_end >= POST.1 { post(&tau, &sim_p).0 } else { f64::NAN };
    let (post_exp, post_std) = post(&exp_t, &exp_p);
    let band = [post_exp - 2.0 * post_std, post_exp + 2.0 * post_std];

    // Gauges H1-H4 against every run.
    let mut arrivals = Vec::new();
    let mut rms = Vec::new();
    for (gauge, runs) in GAUGES {
        let sim: Vec<f64> = col(gauge)?.iter().map(|h| h / H).collect();
        let mut series = Vec::new();
        let (mut arrive, mut err) = (Vec::new(), Vec::new());
        for (r, run_no) in runs.iter().enumerate() {
            let exp = read_columns(&data.join(format!("waterLevel/Fig16_WaterLevels_{gauge}_{run_no}.dat")))?;
            let (et, eh) = unzip(&exp);
            arrive.push(first_above(&et, &eh, FRONT));
            let d: Vec<f64> = exp
                .iter()
                .filter(|(t, _)| *t <= 6.0 && *t <= *tau.last().unwrap_or(&0.0))
                .map(|&(t, h)| interpolate(&tau, &sim, t) - h)
                .collect();
            err.push((d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt());
            series.push(Series { name: format!("EXPERIMENT RUN {run_no}"), rgb: exp_rgb[r % 2], points: exp });
        }
        let t_end = series.iter().flat_map(|s| s.points.last()).map(|p| p.0).fold(0.0, f64::max);
        series.push(Series {
            name: "WGSPH".into(),
            rgb: sim_rgb,
            points: tau.iter().copied().zip(sim.iter().copied()).filter(|(t, _)| *t <= t_end).collect(),
        });
        LinePlot {
            title: format!("LOBOVSKY 2014 GAUGE {gauge}"),
            x_label: "T SQRT(G/H)".into(),
            y_label: "H / H0".into(),
            series,
        }
        .save(&plots.join(format!("{gauge}.png")))?;
        rms.push(GaugeRms { gauge: gauge.into(), rms: err.iter().sum::<f64>() / err.len() as f64 });
        if gauge != "H1" {
            let exp = arrive.iter().sum::<f64>() / arrive.len() as f64;
            let sim_t = first_above(&tau, &sim, FRONT);
            arrivals.push(Arrival { gauge: gauge.into(), sim: sim_t, experiment: exp, rel_error: (sim_t - exp) / exp });
        }
    }
    let figures = LobovskyFigures {
        front_arrival: arrivals,
        impact_sim,
        impact_experiment: impact_exp,
        impact_rel_error: (impact_sim - impact_exp) / impact_exp,
        sensor1_peak_sim: near(&tau, &sim_p, impact_sim),
        sensor1_peak_experiment: near(&exp_t, &exp_p, impact_exp),
        sensor1_post_sim: post_sim,
        sensor1_post_experiment: post_exp,
        sensor1_post_band: band,
        sensor1_post_within_band: post_sim >= band[0] && post_sim <= band[1],
        gauge_rms: rms,
        sim_end,
    };
    crate::io::atomic::write(&run.join("validation.json"), serde_json::to_string_pretty(&figures)?.as_bytes())?;
    Ok(figures)
}

impl LobovskyFigures {
    /// The figures as lines of text.
    pub fn report(&self) -> String {
        let mut s = String::from("Lobovský 2014 dam break (times as t·sqrt(g/H))\n");
        if self.sim_end < 6.0 {
            s.push_str(&format!("  the run ends at {:.3}: no figures past it\n", self.sim_end));
        }
        // NaN: the event did not happen before the run ended.
        let time = |sim: f64, exp: f64, rel: f64| {
            if sim.is_nan() {
                format!("not reached (experiment {exp:.3})")
            } else {
                format!("{sim:.3} (experiment {exp:.3}, {:+.1} %)", 100.0 * rel)
            }
        };
        for a in &self.front_arrival {
            s.push_str(&format!("  front at {}: {}\n", a.gauge, time(a.sim, a.experiment, a.rel_error)));
        }
        s.push_str(&format!(
            "  impact at sensor 1: {}\n",
            time(self.impact_sim, self.impact_experiment, self.impact_rel_error)
        ));
        let peak = if self.sensor1_peak_sim.is_nan() {
            "not reached".to_string()
        } else {
            format!("{:.2}", self.sensor1_peak_sim)
        };
        s.push_str(&format!(
            "  sensor 1 peak p/(rho g H): {peak} (experiment {:.2}; peaks scatter by tens of % between events)\n",
            self.sensor1_peak_experiment
        ));
        if self.sensor1_post_sim.is_nan() {
            s.push_str(&format!(
                "  sensor 1 after impact (mean over [3, 5]): not reached (experiment {:.3})\n",
                self.sensor1_post_experiment
            ));
        } else {
            s.push_str(&format!(
                "  sensor 1 after impact (mean over [3, 5]): {:.3} (experiment {:.3}, band {:.3}..{:.3}: {})\n",
                self.sensor1_post_sim,
                self.sensor1_post_experiment,
                self.sensor1_post_band[0],
                self.sensor1_post_band[1],
                if self.sensor1_post_within_band { "within" } else { "outside" }
            ));
        }
        let upto = self.sim_end.min(6.0);
        for g in &self.gauge_rms {
            s.push_str(&format!("  RMS of h/H at {} over t·sqrt(g/H) <= {upto:.2}: {:.4}\n", g.gauge, g.rms));
        }
        s
    }
}
