//! The bench harness end to end at a tiny size: every row is there, with
//! finite figures (timing values themselves are not asserted).
use wgsph::bench::{run, table, BenchOptions};

use crate::common::gpu;

#[test]
fn bench_reports_every_kernel() {
    let opts = BenchOptions {
        sizes: vec![3000],
        repeats: 1,
        solver_sizes: vec![400],
        solver_sizes_3d: vec![],
        ..Default::default()
    };
    let report = run(gpu(), &opts).unwrap();
    let names: Vec<&str> = report.rows.iter().map(|r| r.name.trim()).collect();
    for want in [
        "copy",
        "copy kernel",
        "sort+reorder",
        "sort: keys",
        "sort: scan",
        "sort: scatter",
        "sort: rank",
        "sort: reorder",
        "drift",
        "reduce (sum)",
        "render 1280x720",
        "density",
        "wcsph: walls",
        "wcsph: forces",
        "wcsph: predict",
        "wcsph: correct",
        "wcsph: probes (2)",
        "wcsph step",
    ] {
        assert!(names.contains(&want), "no `{want}` row in {names:?}");
    }
    for r in &report.rows {
        assert!(r.gb_per_s.is_finite() || r.bytes == 0, "{}: {}", r.name, r.gb_per_s);
        assert!(r.n == 0 || (r.median_ms > 0.0 && r.particles_per_s > 0.0), "{}", r.name);
    }
    // Both dimensions for particle kernels.
    assert!(report.rows.iter().any(|r| r.dim == 3 && r.name == "wcsph step"));
    // The solver table: every (method, preconditioner, check interval) row.
    assert_eq!(report.solvers.len(), wgsph::bench::COMBOS.len());
    assert!(report.solvers.iter().all(|s| s.converged && s.iterations > 0 && s.ms > 0.0), "{:?}", report.solvers);
    let t = table(&report);
    assert!(t.contains("% of copy") && t.contains(&report.device.name));
}
