//! The VMS solve over resolutions and preconditioners: the constriction
//! tank (configs/hydrostatic_constriction_2d.toml) run for a number of
//! steps at each spacing with Jacobi and with the field split (cell
//! multigrid on the pressure block); per run the wall time per step, the
//! BiCGStab iterations per solve (mean, max), unconverged solves and the
//! hydrostatic RSE at the end.
use std::path::Path;

use anyhow::{Context as _, Result};
use serde::Serialize;

use crate::gpu::Gpu;

#[derive(Debug, Clone, Serialize)]
pub struct VmsRow {
    pub dx: f64,
    pub particles: u64,
    pub preconditioner: String,
    pub steps: u64,
    pub step_ms: f64,
    pub iterations_mean: f64,
    pub iterations_max: u64,
    pub unconverged: u64,
    pub rse: f64,
    /// Why the run stopped early (it diverged), if it did.
    pub failed: Option<String>,
}

pub const PRECONDITIONERS: [&str; 2] = ["jacobi", "mg"];

pub fn vms_table(gpu: &Gpu, spacings: &[f64], steps: u32, scratch: &Path) -> Result<Vec<VmsRow>> {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hydrostatic_constriction_2d.toml");
    let mut rows = Vec::new();
    for &dx in spacings {
        for pre in PRECONDITIONERS {
            let sets = [
                format!("dx={dx}"),
                format!("time.end={}", steps as f64 * 1e-3),
                format!("scheme.solver.preconditioner=\"{pre}\""),
                "output.vtk_interval=1e9".into(),
            ];
            let case = crate::case::load_case(&file, &sets)?;
            let out = scratch.join(format!("dx{dx}-{pre}"));
            tracing::info!(dx, preconditioner = pre, "vms bench run");
            let opts = crate::run::RunOptions { overwrite: true, ..Default::default() };
            let s = match crate::run::run_with(gpu, &case, "vms bench", &out, opts) {
                Ok(s) => s,
                Err(e) => {
                    let text = std::fs::read_to_string(out.join("summary.json")).context("a failed run's summary")?;
                    let s: serde_json::Value = serde_json::from_str(&text)?;
                    rows.push(VmsRow {
                        dx,
                        particles: s["particles"]["total"].as_u64().unwrap_or(0),
                        preconditioner: pre.into(),
                        steps: s["steps"].as_u64().unwrap_or(0),
                        step_ms: 1e3 * s["wall_time_s"].as_f64().unwrap_or(f64::NAN)
                            / s["steps"].as_f64().unwrap_or(1.0).max(1.0),
                        iterations_mean: s["solver"]["iterations"]["mean"].as_f64().unwrap_or(f64::NAN),
                        iterations_max: s["solver"]["iterations"]["max"].as_u64().unwrap_or(0),
                        unconverged: s["solver"]["unconverged"].as_u64().unwrap_or(0),
                        rse: f64::NAN,
                        failed: Some(format!("{e:#}")),
                    });
                    continue;
                }
            };
            let solver = s.solver.clone().unwrap_or_default();
            rows.push(VmsRow {
                dx,
                particles: s.particles.total as u64,
                preconditioner: pre.into(),
                steps: s.steps,
                step_ms: 1e3 * s.wall_time_s / s.steps.max(1) as f64,
                iterations_mean: solver["iterations"]["mean"].as_f64().unwrap_or(f64::NAN),
                iterations_max: solver["iterations"]["max"].as_u64().unwrap_or(0),
                unconverged: solver["unconverged"].as_u64().unwrap_or(0),
                rse: s.hydrostatic.map_or(f64::NAN, |h| h.rse),
                failed: None,
            });
        }
    }
    Ok(rows)
}
