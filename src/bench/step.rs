//! Whole-step throughput of a scheme: a water column in a tank (the dam
//! break's layout) sized to about N particles, timed over batches of steps
//! recorded in one submission (wall clock, the clock read back after each).
use std::time::Instant;

use anyhow::Result;

use crate::case::{build_particles, parse, Case};
use crate::gpu::{Gpu, Profiler};
use crate::sph::wcsph::Wcsph;
use crate::sph::{Probes, Scheme, SphState, Stop};
use crate::Dim;

/// Probes of the whole-step case: a pressure point and a level gauge.
const PROBES: &str = "[[probe]]\ntype = \"pressure\"\nname = \"p\"\nat = AT_P\n\
                      [[probe]]\ntype = \"level\"\nname = \"h\"\nat = AT_H\n";

/// The `[scheme]` table of the WCSPH whole-step bench.
pub const WCSPH: &str = "type = \"wcsph\"\nalpha = 0.02";

/// A dam-break case with about `n` particles in all and `scheme` as the
/// body of its `[scheme]` table.
pub fn dam_break_case(dim: Dim, n: usize, scheme: &str) -> Result<Case> {
    anyhow::ensure!(n >= 100, "a bench dam break of {n} particles is too small: ask for at least 100");
    // Fluid 2 x 1 (x 1) of the spacing's units plus walls: solve for dx.
    let d = dim.n() as f64;
    let dx = (2.0 * 0.3f64.powf(d) / n as f64 * 1.6).powf(1.0 / d);
    let text = match dim {
        Dim::Two => format!(
            "dim = 2\ndx = {dx}\n[domain]\nlo = [-0.2, -0.2]\nhi = [1.4, 0.8]\n\
             [physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = [0.0, -9.81]\n\
             [scheme]\n{scheme}\n[time]\nend = 1.0\n\
             [[fluid]]\nlo = [0.0, 0.0]\nhi = [0.6, 0.3]\n\
             [[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0]\nhi = [1.2, 0.6]\n"
        ),
        Dim::Three => format!(
            "dim = 3\ndx = {dx}\n[domain]\nlo = [-0.2, -0.2, -0.2]\nhi = [1.4, 0.5, 0.8]\n\
             [physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = [0.0, 0.0, -9.81]\n\
             [scheme]\n{scheme}\n[time]\nend = 1.0\n\
             [[fluid]]\nlo = [0.0, 0.0, 0.0]\nhi = [0.6, 0.3, 0.3]\n\
             [[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0, 0.0]\nhi = [1.2, 0.3, 0.6]\n"
        ),
    };
    let probes = match dim {
        Dim::Two => PROBES.replace("AT_P", "[1.2, 0.01]").replace("AT_H", "[0.3]"),
        Dim::Three => PROBES.replace("AT_P", "[1.2, 0.15, 0.01]").replace("AT_H", "[0.3, 0.15]"),
    };
    let case: Case = parse(&(text + &probes), &[])?;
    case.validate()?;
    Ok(case)
}

/// Steps recorded per submission by the whole-step bench, as a run does.
const BATCH: usize = 10;

/// (particles, median seconds per step, compute dispatches per step) of
/// WCSPH on `dam_break_case`: batches of `BATCH` steps in one submission,
/// the clock read back after each (wall clock).
pub fn wcsph_step(gpu: &Gpu, dim: Dim, n: usize, repeats: usize) -> Result<(u32, f64, f64)> {
    let case = dam_break_case(dim, n, WCSPH)?;
    let host = build_particles(&case, u32::MAX as u64 / 4, 0)?;
    let mut state = SphState::new(gpu, &case, &host)?;
    let mut scheme = Wcsph::new(gpu, &case, &state)?;
    let mut batch = |state: &mut SphState| -> Result<()> {
        let mut enc = gpu.encoder("bench steps");
        for _ in 0..BATCH {
            enc = scheme.record_step(gpu, enc, state, 1.0)?;
        }
        gpu.submit(enc);
        match Stop::of(&state.clock.now(gpu)?) {
            Some(stop) => anyhow::bail!("the bench dam break stopped: {stop}"),
            None => Ok(()),
        }
    };
    batch(&mut state)?;
    let before = gpu.dispatches();
    let mut samples = Vec::new();
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        batch(&mut state)?;
        samples.push(t0.elapsed().as_secs_f64() / BATCH as f64);
    }
    let dispatches = (gpu.dispatches() - before) as f64 / (samples.len() * BATCH) as f64;
    samples.sort_by(|a, b| a.total_cmp(b));
    Ok((state.set.n, samples[samples.len() / 2], dispatches))
}

/// (particles, median seconds of each WCSPH kernel) on `dam_break_case`:
/// wall pressure and rates, predictor and corrector (dt = 0, so the state
/// stays as it is).
pub fn wcsph_kernels(
    gpu: &Gpu,
    prof: &Profiler,
    dim: Dim,
    n: usize,
    repeats: usize,
) -> Result<(u32, Vec<(&'static str, f64)>)> {
    let case = dam_break_case(dim, n, WCSPH)?;
    let host = build_particles(&case, u32::MAX as u64 / 4, 0)?;
    let state = SphState::new(gpu, &case, &host)?;
    let scheme = Wcsph::new(gpu, &case, &state)?;
    let (_, mut stages) =
        super::time_stages(gpu, prof, repeats, &mut |enc, mark| scheme.rates_marked(gpu, enc, &state, mark))?;
    let (_, update) =
        super::time_stages(gpu, prof, repeats, &mut |enc, mark| scheme.update_marked(gpu, enc, &state, mark))?;
    stages.extend(update);
    let grounds = crate::run::sites::grounds(&crate::run::sites::sites(&case, &host, &[]));
    let probes = Probes::new(gpu, &case, &state, &grounds)?;
    let (t, _) = super::time_stages(gpu, prof, repeats, &mut |enc, _| probes.record(gpu, enc, &state))?;
    stages.push(("probes (2)", t));
    Ok((state.set.n, stages))
}
