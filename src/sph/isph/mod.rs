//! Projection ISPH (Cummins & Rudman / Shao & Lo, stabilised): a viscous
//! predictor without pressure, a pressure Poisson equation at x^n with the
//! source relaxed towards density invariance, solved on the GPU by CG or BiCGStab with the cell multigrid, and a corrector with
//! a kernel-gradient-corrected pressure gradient and Lind's shifting. Walls
//! are dummy particles whose pressures are unknowns of the same system
//! (their rows are an implicit Adami extrapolation, see `ppe_rhs.wgsl`);
//! the free surface is Dirichlet p = 0. The time step follows the flow
//! (CFL), not a sound speed.

use anyhow::{bail, Context as _, Result};

use super::pressure::{
    host, mg_options, preconditioner, solve_reported, HostState, Krylov, Params, Ppe, SolverReport, LS_STRIDE,
};
use super::{Diverged, Scheme, SphState};
use crate::case::{self, Case};
use crate::gpu::{Gpu, Kernel};
use crate::linalg::{MgOptions, Preconditioner, Reducer, Reduction, SolveOptions, SolveStats};
use crate::particles::{Drift, Field};
use crate::Dim;

const WG: u32 = 64;

pub struct Isph {
    viscous: Kernel,
    advance: Kernel,
    correct: Kernel,
    drift: Drift,
    pub ppe: Ppe,
    params: Params,
    pub uniform: wgpu::Buffer,
    acc: wgpu::Buffer,
    dt_bound: wgpu::Buffer,
    reducer: Reducer,
    krylov: Krylov,
    pre: Box<dyn Preconditioner>,
    /// What `pre` was built from: its name, options and the state's grid.
    pre_spec: (String, MgOptions, u64),
    opts: SolveOptions,
    cfl: f64,
    dt_cap: f64,
    report: SolverReport,
    last: Option<SolveStats>,
    steps: u64,
    dump: Option<(u64, std::path::PathBuf)>,
}

impl Isph {
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState) -> Result<Self> {
        let case::Scheme::Isph(cfg) = &case.scheme else {
            bail!("the ISPH scheme needs `scheme.type = \"isph\"`");
        };
        let mut params = Params::for_case(case, cfg.surface, cfg.max_speed);
        params.alpha = cfg.alpha as f32;
        params.shift = cfg.shifting as f32;
        params.corrected = (cfg.laplacian == case::Laplacian::Corrected) as u32;
        let dim = case.dimension();
        let h = case.h();
        let n = state.set.capacity as u64;
        let vec_bytes = n * dim.vec_words() as u64 * 4;
        let k = |file: &str| Kernel::new(gpu, file, "main", dim, WG, &[]);
        let s = &cfg.solver;
        let mg = mg_options(s);
        let drift = Drift::new(gpu, dim)?;
        drift.set_dt(gpu, 1.0);
        let viscous = if case.physics.nu > 0.0 { 0.125 * h * h / case.physics.nu } else { f64::INFINITY };
        Ok(Self {
            viscous: k("isph_viscous")?,
            advance: k("isph_advance")?,
            correct: k("isph_correct")?,
            drift,
            ppe: Ppe::new(gpu, state, params.corrected != 0, case.dx)?,
            params,
            uniform: gpu.params("isph params", &params),
            acc: gpu.storage("isph acceleration / displacement", vec_bytes)?,
            dt_bound: gpu.storage("isph dt bound", n * 4)?,
            reducer: Reducer::new(gpu, state.set.capacity)?,
            krylov: Krylov::new(gpu, &s.method, state.set.capacity)?,
            pre: preconditioner(gpu, &s.preconditioner, state, mg).context("the pressure preconditioner")?,
            pre_spec: (s.preconditioner.clone(), mg, state.grid_version),
            opts: SolveOptions { tol: s.tol as f32, max_iter: s.max_iter, check_every: s.check_every },
            cfl: cfg.cfl,
            dt_cap: viscous.min(case.time.dt_max.unwrap_or(f64::INFINITY)),
            report: SolverReport {
                system: "pressure".into(),
                method: s.method.clone(),
                preconditioner: s.preconditioner.clone(),
                tol: s.tol,
                ..Default::default()
            },
            last: None,
            steps: 0,
            dump: None,
        })
    }

    /// Transient bytes per particle this scheme adds on the device (the
    /// Krylov and multigrid vectors included).
    pub fn bytes_per_particle(dim: Dim, cfg: &case::Isph) -> u64 {
        // The method's vectors and the workspace's (A x, residual, the
        // increment, the low words, the best iterate in two words).
        let krylov = if cfg.solver.method == "bicgstab" { 8 } else { 4 } + 6;
        let corrected = if cfg.laplacian == case::Laplacian::Corrected { LS_STRIDE } else { 0 };
        // The multiplicative multigrid's row couplings, and the smoothed
        // transfer's rows K P_s (5^d).
        let multigrid = cfg.solver.preconditioner.starts_with("mg");
        let smoothed = multigrid && cfg.solver.mg_transfer == case::MgTransfer::Smoothed;
        let coupled = smoothed || (multigrid && cfg.solver.preconditioner == "mg");
        let couplings = if coupled { 3u64.pow(dim.n() as u32) } else { 0 };
        let rows = if smoothed { 5u64.pow(dim.n() as u32) } else { 0 };
        (dim.vec_words() as u64 + 4 + krylov + 4 + corrected + couplings + rows) * 4
    }

    /// The last pressure solve's statistics.
    pub fn last_solve(&self) -> Option<SolveStats> {
        self.last
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Records the sort, the predictor rates and the time-step bound, and
    /// returns dt (the step's only read-back besides the solver's checks).
    pub fn time_step(&mut self, gpu: &Gpu, state: &mut SphState, dt_limit: f64) -> Result<f64> {
        state.bin(gpu)?;
        self.reducer.set_len(gpu, state.set.n);
        let mut enc = gpu.encoder("isph: predictor rates");
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        self.viscous.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", &self.uniform),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("acc", &self.acc),
                ("dt_bound", &self.dt_bound),
            ],
            s.n,
        );
        self.reducer.record(gpu, &mut enc, Reduction::Min, &self.dt_bound, None);
        gpu.submit(enc);
        let bound = gpu.read::<f32>(self.reducer.result(), 1)?[0] as f64;
        let bound = state.all_min(bound);
        if bound == -1.0 {
            return Err(Diverged("a particle has a non-finite velocity or acceleration".into()).into());
        }
        if bound == -2.0 {
            return Err(Diverged(format!(
                "a particle is faster than scheme.max_speed = {} m/s (raise it, lower dt, or check the case)",
                self.params.max_speed
            ))
            .into());
        }
        let flow = (self.cfl * bound).min(self.dt_cap);
        if flow.is_nan() || flow <= 0.0 {
            return Err(Diverged(format!("time step collapsed to {flow:e} s")).into());
        }
        self.params.dt_flow = flow as f32;
        Ok(super::step_within(flow, dt_limit))
    }

    /// The predictor v* with step dt and the PPE at x^n (what the solver
    /// bench and `--dump-ppe` take).
    pub fn predict_and_assemble(&mut self, gpu: &Gpu, state: &mut SphState, dt: f64) -> Result<()> {
        self.params.dt = dt as f32;
        gpu.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&self.params));
        let mut enc = gpu.encoder("isph: predictor and PPE");
        {
            let s = &state.set;
            let b = &s.bufs;
            self.advance.run(
                gpu,
                &mut enc,
                &[
                    ("count_in", &s.count),
                    ("prm_in", &self.uniform),
                    ("kind", &b.kind),
                    ("acc", &self.acc),
                    ("vel", &b.vel),
                ],
                s.n,
            );
        }
        let enc = state.sync(gpu, enc, &[Field::Vel])?;
        let enc = self.ppe.assemble(gpu, enc, state, &self.uniform)?;
        gpu.submit(enc);
        Ok(())
    }

    /// Assembles this scheme's PPE for the step `other` has predicted (its
    /// dt and flow time scale, the state's v*): the solver bench poses one
    /// system with both Laplacians.
    pub fn assemble_as(&mut self, gpu: &Gpu, state: &SphState, other: &Params) -> Result<()> {
        self.params = Params { corrected: self.params.corrected, ..*other };
        gpu.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&self.params));
        let enc = self.ppe.assemble(gpu, gpu.encoder("isph: PPE"), state, &self.uniform)?;
        gpu.submit(enc);
        Ok(())
    }

    /// Solves the assembled PPE into the pressure array (warm start: the
    /// previous pressures, carried along by the sort).
    fn solve(&mut self, gpu: &Gpu, state: &SphState) -> Result<SolveStats> {
        if self.pre_spec.2 != state.grid_version {
            let (name, mg, _) = self.pre_spec.clone();
            self.pre = preconditioner(gpu, &name, state, mg).context("rebuilding the pressure preconditioner")?;
            self.pre_spec.2 = state.grid_version;
        }
        let op = self.ppe.operator(state, &self.uniform);
        let p = &state.set.bufs.pressure;
        let stats =
            solve_reported(gpu, &self.krylov, &op, self.pre.as_ref(), &self.ppe.rhs, p, self.opts, &mut self.report)?;
        self.last = Some(stats);
        Ok(stats)
    }

    /// Writes the assembled PPE (the host twin of the matrix the GPU applied,
    /// with the GPU's row classes), its right-hand side and the pressures
    /// as Matrix Market files `<stem>.A.mtx`, `.b.mtx`, `.x.mtx`, `.class.mtx`,
    /// `.cell.mtx` (each row's background cell);
    /// `what` says which system it is.
    pub fn write_system(&self, gpu: &Gpu, state: &SphState, stem: &std::path::Path, what: &str) -> Result<()> {
        use crate::io::matrix_market::{write_matrix, write_vector};
        let n = state.set.n as usize;
        let parts = state.set.download(gpu)?;
        let class: Vec<u32> = gpu.read(&self.ppe.row_class, n)?;
        let rho: Vec<f64> = parts.density.iter().map(|&x| x as f64).collect();
        let m = host::assemble(&parts, state.set.dim, &self.params, &rho, &class);
        let rhs: Vec<f64> = gpu.read::<f32>(&self.ppe.rhs, n)?.iter().map(|&x| x as f64).collect();
        let x: Vec<f64> = parts.pressure.iter().map(|&x| x as f64).collect();
        let note = format!(
            "wgsph ISPH pressure Poisson equation K p = b, {what}, t-step dt = {:e} s, {n} rows (particles in \
             sorted order; fixed rows are identities)\nrow classes: 0 inactive, 1 spray (p = 0), 2 fluid, 3 wall",
            self.params.dt
        );
        let file = |ext: &str| stem.with_extension(ext);
        write_matrix(&file("A.mtx"), &m.row_start, &m.col, &m.val, &note)?;
        write_vector(&file("b.mtx"), &rhs, &note)?;
        write_vector(&file("x.mtx"), &x, "the pressures")?;
        let classes: Vec<f64> = class.iter().map(|&c| c as f64).collect();
        write_vector(&file("class.mtx"), &classes, "row classes")?;
        let layout = crate::sph::pressure::cell_layout(state);
        let starts: Vec<u32> = gpu.read(state.sort.cell_start(), layout.cells() as usize + 1)?;
        let mut cell = vec![0.0; n];
        for (k, w) in starts.windows(2).enumerate() {
            cell[(w[0] as usize).min(n)..(w[1] as usize).min(n)].fill(k as f64);
        }
        let how = format!(
            "background cell per row: key = sum c[a] strides[a], dims {:?}, strides {:?}",
            layout.dims, layout.strides
        );
        write_vector(&file("cell.mtx"), &cell, &how)?;
        Ok(())
    }

    /// The corrector with the solved pressures: v^{n+1} and the drift to
    /// x^{n+1} (what a step records after the solve).
    pub fn correct(&self, gpu: &Gpu, state: &SphState) {
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        let mut enc = gpu.encoder("isph: corrector");
        self.correct.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", &self.uniform),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("pressure", &b.pressure),
                ("mass", &b.mass),
                ("row_class", &self.ppe.row_class),
                ("density", &b.density),
                ("kind", &b.kind),
                ("vel", &b.vel),
                ("disp", &self.acc),
            ],
            s.n,
        );
        self.drift.record_by(gpu, &mut enc, s, &self.acc, 1);
        gpu.submit(enc);
    }
}

impl Scheme for Isph {
    fn name(&self) -> &'static str {
        "isph"
    }

    fn step(&mut self, gpu: &Gpu, state: &mut SphState, dt_limit: f64) -> Result<f64> {
        self.steps += 1;
        let dt = self.time_step(gpu, state, dt_limit)?;
        self.predict_and_assemble(gpu, state, dt)?;
        if self.steps == 1 {
            self.ppe.check_free_surface(gpu, state)?;
        }
        self.solve(gpu, state)?;
        if let Some((step, dir)) = self.dump.clone().filter(|(s, _)| *s == self.steps) {
            anyhow::ensure!(state.halo.is_none(), "--dump-ppe writes one rank's system: run without mpirun");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let stem = dir.join(format!("ppe_step{step:06}"));
            self.write_system(gpu, state, &stem, &format!("step {step}"))?;
            tracing::info!(step, dir = %dir.display(), "wrote the PPE in Matrix Market format");
        }
        state.refresh(gpu, &[Field::Pressure])?;
        self.correct(gpu, state);
        Ok(self.params.dt as f64)
    }

    fn dump_system_at(&mut self, step: u64, dir: &std::path::Path) -> Result<()> {
        anyhow::ensure!(step >= 1, "--dump-ppe counts steps from 1");
        self.dump = Some((step, dir.to_path_buf()));
        Ok(())
    }

    fn solver_report(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.report).ok()
    }

    fn save_state(&self) -> serde_json::Value {
        HostState::save(self.steps, &self.report)
    }

    fn restore_state(&mut self, state: serde_json::Value) -> Result<()> {
        HostState { steps: self.steps, report: self.report } = HostState::restore(state)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<Params>("shared/isph.wgsl", "Isph");
    }
}
