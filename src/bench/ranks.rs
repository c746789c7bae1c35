//! Step time over rank counts: each count runs the same short dam break as
//! its own launch (`mpirun -n R`, this executable; one rank runs it
//! directly) and the bench reads the run's summary: wall time per step
//! split into the halo exchange (staging copies, swaps and cell gathers),
//! the global reductions (time step, dot products, probes) and the rest
//! (GPU work and host scheduling), each the slowest rank's; the bytes all
//! ranks send per step; the pressure solves' mean iterations and, per
//! preconditioner application, the cell multigrid's halo exchanges and
//! gathers and the bytes the busiest rank sent and received in them (the
//! ISPH case twice: level 0 gathered, as the default does at this size, and
//! every level split that can be, `parallel.mg_gather_cells = 0`). Ranks beyond
//! the cores share them (oversubscribed): the split then says what the
//! exchange costs, not what a rank per GPU would gain.
use std::path::Path;
use std::process::Command;

use anyhow::{bail, Context as _, Result};
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct RankRow {
    pub case: String,
    pub scheme: String,
    pub ranks: usize,
    pub particles: u64,
    pub steps: u64,
    pub step_ms: f64,
    pub halo_ms: f64,
    pub reduce_ms: f64,
    pub compute_ms: f64,
    pub bytes_per_step: f64,
    pub iterations_mean: Option<f64>,
    pub cells: Option<CellTraffic>,
    pub oversubscribed: bool,
}

/// The cell multigrid's traffic per preconditioner application (an
/// application per iteration and one per solve), the busiest rank's.
#[derive(Debug, Clone, Serialize)]
pub struct CellTraffic {
    pub exchanges: f64,
    pub bytes_sent: f64,
    pub bytes_received: f64,
}

impl CellTraffic {
    fn of(summary: &serde_json::Value) -> Option<Self> {
        let solver = &summary["solver"];
        let applications = solver["iterations"]["total"].as_u64()? + solver["solves"].as_u64()?;
        let ranks = summary["ranks"].as_array()?;
        let busiest = |key: &str| {
            ranks.iter().map(|r| r["halo"][key].as_f64().unwrap_or(0.0)).fold(0.0, f64::max)
                / applications.max(1) as f64
        };
        Some(Self {
            exchanges: busiest("cell_exchanges"),
            bytes_sent: busiest("cell_bytes_sent"),
            bytes_received: busiest("cell_bytes_received"),
        })
    }
}

/// The cases the table runs: (label, config, settings).
const CASES: [(&str, &str, &[&str]); 3] = [
    ("dam break WCSPH", "dam_break_lobovsky_2d.toml", &["dx=0.01", "time.end=0.05"]),
    ("dam break ISPH (MG-PCG)", "dam_break_lobovsky_isph_2d.toml", &["dx=0.01", "time.end=0.1"]),
    (
        "dam break ISPH (MG-PCG, levels split)",
        "dam_break_lobovsky_isph_2d.toml",
        &["dx=0.01", "time.end=0.1", "parallel.mg_gather_cells=0"],
    ),
];

pub fn ranks_table(ranks: &[usize], scratch: &Path) -> Result<Vec<RankRow>> {
    let exe = std::env::current_exe().context("finding the wgsph executable")?;
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let mut rows = Vec::new();
    for (label, file, sets) in CASES {
        for &r in ranks {
            let out = scratch.join(format!("{}-{}-{r}", file.trim_end_matches(".toml"), sets.len()));
            let mut cmd = if r == 1 {
                Command::new(&exe)
            } else {
                if !cfg!(feature = "mpi") {
                    bail!("the rank table needs a build with MPI: `cargo build --release --features mpi`");
                }
                let mut c = Command::new("mpirun");
                c.args(["-n", &r.to_string()]).arg(&exe);
                // OpenMPI refuses more ranks than cores without it.
                c.env("OMPI_MCA_rmaps_base_oversubscribe", "1");
                c
            };
            cmd.arg("run").arg(configs.join(file)).arg("--out").arg(&out).arg("--quiet").arg("--overwrite");
            for s in sets {
                cmd.args(["--set", s]);
            }
            tracing::info!(case = label, ranks = r, "rank bench run");
            let done = cmd.output().with_context(|| format!("launching {cmd:?} (is mpirun installed?)"))?;
            if !done.status.success() {
                bail!("{label} on {r} ranks failed:\n{}", String::from_utf8_lossy(&done.stderr));
            }
            let text = std::fs::read_to_string(out.join("summary.json"))?;
            let s: serde_json::Value = serde_json::from_str(&text)?;
            let steps = s["steps"].as_u64().unwrap_or(0).max(1);
            let per_step = |x: f64| 1e3 * x / steps as f64;
            let step_ms = per_step(s["wall_time_s"].as_f64().unwrap_or(0.0));
            let per_rank = s["ranks"].as_array().cloned().unwrap_or_default();
            let slowest =
                |key: &str| per_rank.iter().map(|x| x["halo"][key].as_f64().unwrap_or(0.0)).fold(0.0, f64::max);
            let (halo_ms, reduce_ms) = (per_step(slowest("comm_s")), per_step(slowest("reduce_s")));
            rows.push(RankRow {
                case: label.into(),
                scheme: s["scheme"].as_str().unwrap_or("").into(),
                ranks: r,
                particles: s["particles"]["total"].as_u64().unwrap_or(0),
                steps,
                step_ms,
                halo_ms,
                reduce_ms,
                compute_ms: (step_ms - halo_ms - reduce_ms).max(0.0),
                bytes_per_step: per_rank
                    .iter()
                    .map(|x| x["bytes_per_step"].as_f64().unwrap_or(0.0))
                    .fold(0.0, |a, b| a + b),
                iterations_mean: s["solver"]["iterations"]["mean"].as_f64(),
                cells: CellTraffic::of(&s),
                oversubscribed: r > cores,
            });
        }
    }
    Ok(rows)
}
