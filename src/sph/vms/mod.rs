//! Velocity–pressure monolithic implicit SPH stabilised by variational
//! multiscale subgrid scales (docs/vms.md). Each step solves, for every
//! particle at x^n, the velocity v = v̄^{n+1} and q = dt p^{n+1} / rho0 of
//!
//! ```text
//! [ I + (1 - β) dt ν K_ν             G ] [v]   [ v^n + β dt ν L v^n + dt g ]
//! [ D_m(1 - β)·   -D_m(β G·) + β S     ] [q] = [ -D_m(β (v^n + dt g))      ]
//! ```
//!
//! — the stabilised system (7) with its continuity rows divided by rho0 and
//! p scaled to q, so that both kinds of rows weigh alike in the solver —
//! where β = τ rho0 / dt ∈ (0, 1] from (6) at v^n, then x^{n+1} = x^n + dt v.
//! The SPH forms, and why:
//! - G, D: kernel-gradient-corrected gradient and divergence (B^-1, see
//!   `correction.wgsl`), exact for linear fields on any support, so the
//!   hydrostatic field needs no wall normals or ghost particles, however
//!   many walls a support cuts.
//! - The continuity row is ∇·(v̄ + v′) = 0 with the subgrid velocity
//!   v′ = τ(−ρ (v̄ − v̄^n)/dt − ∇p + ρ g) per particle, both zero on the
//!   walls (Dirichlet): D_m is D of such a field. So −τρ∇²p is
//!   −D_m(β G q), consistent with the momentum rows' G, and the gravity
//!   term stays: its divergence is zero inside the fluid but not at a wall,
//!   and it is what holds the pressure up there — no Neumann condition. (Its
//!   viscous term, a third derivative, is dropped as in (7).)
//! - S = K + D G, the narrow Laplacian (the ISPH PPE's corrected,
//!   second-order consistent K) minus the wide one: zero for every linear
//!   field, it pins the odd-even pressure modes the wide form leaves free
//!   (`scheme.stabilisation` weighs it). Rows where the corrected K cannot
//!   be built (a wall particle at the edge of the wet zone, reached by the
//!   fluid through the kernel's tail alone) take the Shao–Lo K less its
//!   linear part instead, Σ_j K_ij (q_i − q_j − (x_i − x_j)·(g_i + g_j)/2)
//!   with g = G q: zero for linear fields too, and without it those rows are
//!   all but empty (a dam break's solves took 150–500 iterations, 20 with it).
//!   Where that form's diagonal falls below a quarter of the Shao–Lo one, the
//!   Shao–Lo K itself (`vms_diagonal` picks the form per row).
//! - A fluid row whose flux terms take three quarters of the stabilisation's
//!   diagonal or more (just behind a thin front, where the one-sided support
//!   makes −β|B⁻¹ Σ_j V_j ∇W_ij|² large) cannot hold a pressure: it joins the
//!   free surface for the step (p = 0), as a negative diagonal there made
//!   the system indefinite and the dam break's front blow up.
//! - B⁻¹ sees B's smallest eigenvalue lifted to 0.1 (`CORRECTION_FLOOR`;
//!   about 0.35 on a half support): where the fluid reaches a wall particle
//!   through the kernel's tail alone, B⁻¹ would amplify that direction a
//!   thousandfold.
//! - A wall row holds a pressure only under the fluid (fluid within 1.5 dx,
//!   not all of it free surface); other walls are dry, q = 0, as the air:
//!   ahead of a front or under a film of surface particles their rows are
//!   all but empty and the dam break's solves gave them ramps of tens of
//!   kPa along the floor. The top of a tank's side walls is dry too, so the
//!   hydrostatic field is exact everywhere but within two supports of it.
//! - K_ν, L = −K_ν: the Morris viscous Laplacian (symmetric; walls no-slip).
//! - Free surface: Dirichlet p = 0 on the surface particles (summation
//!   density below `scheme.surface`; by default the top row of a flat
//!   surface), so a tank at rest holds ρ g (H′ − y) with H′ the top row,
//!   dx/2 below the fill level: that offset is the whole hydrostatic error.
//!
//! Walls are one layer of wall particles at rest: each carries a pressure
//! unknown with a continuity row and no momentum row. After the solve
//! (`vms_displace`, as ISPH's corrector) a fluid particle closer than dx to
//! walls loses its velocity into them (a one-layer wall's pressure stops a
//! thin, fast film only once it is inside the kernel's near field), and
//! Lind's shifting off the free surface (`scheme.shifting`) keeps the
//! particles from pairing up under a thinning front. So
//! x^{n+1} = x^n + dt v + δr. BiCGStab solves the
//! system, preconditioned by Jacobi or by a field split: Jacobi on the
//! velocity rows, the cell multigrid of K on the pressure block.
pub mod host;
mod system;

use anyhow::{bail, Context as _, Result};
use bytemuck::{Pod, Zeroable};

pub use system::{stride, BlockOperator, BlockSystem, Uniforms};

use super::pressure::{self, mg_options, solve_reported, HostState, Krylov, SolverReport};
use super::{Diverged, Scheme, SphState};
use crate::case::{self, Case};
use crate::gpu::Gpu;
use crate::linalg::{FieldSplit, Identity, Jacobi, MgOptions, Preconditioner, Reducer, Reduction, SolveOptions};
use crate::particles::Drift;
use crate::Dim;

/// Matches `Vms` in `shaders/shared/vms.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Params {
    pub c1: f32,
    pub c2: f32,
    pub tau_dyn: f32,
    pub h_sharp: f32,
    pub tau_scale: f32,
    pub max_speed: f32,
    pub stab: f32,
    pub _pad: f32,
}

/// h#: the diameter of the circle (2D) or sphere (3D) with the area or
/// volume of one background cell of edge `edge`.
pub fn h_sharp(dim: Dim, edge: f64) -> f64 {
    use std::f64::consts::PI;
    match dim {
        Dim::Two => 2.0 * edge / PI.sqrt(),
        Dim::Three => 2.0 * edge * (3.0 / (4.0 * PI)).cbrt(),
    }
}

/// β = τ rho0 / dt of (6) for speed |v|.
pub fn beta(p: &Params, dt: f64, nu: f64, speed: f64) -> f64 {
    let h = p.h_sharp as f64;
    let rate = p.tau_dyn as f64 / dt + p.c2 as f64 * speed / h + p.c1 as f64 * nu / (h * h);
    p.tau_scale as f64 / (dt * rate)
}

/// A preconditioner of the block system by its case-file name.
fn preconditioner(gpu: &Gpu, name: &str, state: &SphState, mg: MgOptions) -> Result<Box<dyn Preconditioner>> {
    let rows = state.set.capacity * stride(state.set.dim);
    Ok(match name {
        "none" => Box::new(Identity::new(rows)),
        "jacobi" => Box::new(Jacobi::new(gpu, rows)?),
        "mg" | "mg-additive" => {
            let inner = pressure::preconditioner(gpu, name, state, mg)?;
            let label = if name == "mg" { "mg" } else { "mg-additive" };
            Box::new(FieldSplit::new(gpu, label, rows, state.set.capacity, inner)?)
        }
        other => bail!("unknown preconditioner {other:?}: use one of {:?}", case::PRECONDITIONERS),
    })
}

/// Where between a flat surface's first and second lattice rows' summation
/// densities the free surface's threshold lies (`scheme.surface`).
const SURFACE_SHARE: f32 = 0.7;

pub struct Vms {
    pub system: BlockSystem,
    drift: Drift,
    isph: pressure::Params,
    params: Params,
    pub isph_uniform: wgpu::Buffer,
    pub uniform: wgpu::Buffer,
    reducer: Reducer,
    krylov: Krylov,
    pre: Box<dyn Preconditioner>,
    /// What `pre` was built from: its name, options and the state's grid.
    pre_spec: (String, MgOptions, u64),
    opts: SolveOptions,
    cfl: f64,
    dt_max: f64,
    report: SolverReport,
    steps: u64,
    /// The step whose system `--dump-ppe` writes, and where.
    dump: Option<(u64, std::path::PathBuf)>,
}

impl Vms {
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState) -> Result<Self> {
        let case::Scheme::Vms(cfg) = &case.scheme else {
            bail!("the VMS scheme needs `scheme.type = \"vms\"`");
        };
        let dim = case.dimension();
        let mut isph = pressure::Params::for_case(case, 0.5, cfg.max_speed);
        // The free surface is Dirichlet on its particles (the top row of a
        // flat one), with no vacuum coupling below it. A fluid row needs
        // SURFACE_SHARE of the way from the top row's summation density to
        // the second row's: midway, the dam break's thinning front kept
        // particles a hair inside the fluid whose Dirichlet neighbours made
        // their rows stiff, and their pressure spikes (2.5 rho g H) threw
        // the front's particles ahead of it. At 0.8 a tank's top-row corner
        // particle (0.925 at h = 1.5 dx) joins the surface, the side wall
        // beside it dries and the tank at rest no longer is.
        isph.surface = cfg.surface.map_or(isph.c_top + SURFACE_SHARE * (isph.c_second - isph.c_top), |s| s as f32);
        isph.band = 0.0;
        isph.shift = cfg.shifting as f32;
        let corrected = cfg.laplacian == case::Laplacian::Corrected;
        if corrected {
            isph.corrected = 1 | 2;
        }
        let params = Params {
            c1: cfg.c1 as f32,
            c2: cfg.c2 as f32,
            tau_dyn: cfg.tau_dyn as f32,
            h_sharp: h_sharp(dim, 2.0 * case.h()) as f32,
            tau_scale: 1.0,
            max_speed: isph.max_speed,
            stab: cfg.stabilisation as f32,
            _pad: 0.0,
        };
        let s = &cfg.solver;
        let mg = mg_options(s);
        let drift = Drift::new(gpu, dim)?;
        drift.set_dt(gpu, 1.0);
        let rows = state.set.capacity * stride(dim);
        Ok(Self {
            system: BlockSystem::new(gpu, state, corrected, case.dx)?,
            drift,
            isph,
            params,
            isph_uniform: gpu.params("vms isph params", &isph),
            uniform: gpu.params("vms params", &params),
            reducer: Reducer::new(gpu, state.set.capacity)?,
            krylov: Krylov::new(gpu, &s.method, rows)?,
            pre: preconditioner(gpu, &s.preconditioner, state, mg).context("the VMS preconditioner")?,
            pre_spec: (s.preconditioner.clone(), mg, state.grid_version),
            opts: SolveOptions { tol: s.tol as f32, max_iter: s.max_iter, check_every: s.check_every },
            cfl: cfg.cfl,
            dt_max: case.time.dt_max.unwrap_or(f64::INFINITY),
            report: SolverReport {
                system: "velocity-pressure".into(),
                method: s.method.clone(),
                preconditioner: s.preconditioner.clone(),
                tol: s.tol,
                ..Default::default()
            },
            steps: 0,
            dump: None,
        })
    }

    /// Transient bytes per particle this scheme adds on the device.
    pub fn bytes_per_particle(dim: Dim) -> u64 {
        let s = stride(dim) as u64;
        // rhs, diagonal, x, BiCGStab's 8 and its workspace's 6 block
        // vectors, the field split's diagonal; beta, B^-1, the PPE's
        // arrays, the displacement, the bound, the stabilisation form, the
        // multigrid's vectors.
        (s * 17 + 1 + 9 + 4 + pressure::LS_STRIDE + dim.vec_words() as u64 + 1 + 1 + 8) * 4
    }

    pub fn uniforms(&self) -> Uniforms<'_> {
        Uniforms { isph: &self.isph_uniform, vms: &self.uniform }
    }

    /// Multiplies τ (1: the scheme; 0: the unstabilised system, for tests).
    pub fn set_tau_scale(&mut self, gpu: &Gpu, scale: f32) {
        self.params.tau_scale = scale;
        gpu.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&self.params));
    }

    pub fn params(&self) -> (&pressure::Params, &Params) {
        (&self.isph, &self.params)
    }

    /// Sorts, takes dt from the flow (one read-back) and assembles the
    /// block system at x^n (what the bench and the twin tests take).
    pub fn assemble(&mut self, gpu: &Gpu, state: &mut SphState, dt_limit: f64) -> Result<f64> {
        state.bin(gpu)?;
        self.reducer.set_len(gpu, state.set.n);
        let mut enc = gpu.encoder("vms: bound");
        self.system.bound(gpu, &mut enc, state, self.uniforms());
        self.reducer.record(gpu, &mut enc, Reduction::Min, &self.system.dt_bound, None);
        gpu.submit(enc);
        let bound = state.all_min(gpu.read::<f32>(self.reducer.result(), 1)?[0] as f64);
        if bound == -1.0 {
            return Err(Diverged("a particle has a non-finite velocity".into()).into());
        }
        if bound == -2.0 {
            return Err(Diverged(format!(
                "a particle is faster than scheme.max_speed = {} m/s (lower time.dt_max or scheme.cfl, or check the case)",
                self.isph.max_speed
            ))
            .into());
        }
        let dt = super::step_within((self.cfl * bound).min(self.dt_max), dt_limit);
        if dt.is_nan() || dt <= 0.0 {
            return Err(Diverged(format!("time step collapsed to {dt:e} s")).into());
        }
        self.isph.dt = dt as f32;
        self.isph.dt_flow = dt as f32;
        gpu.queue.write_buffer(&self.isph_uniform, 0, bytemuck::bytes_of(&self.isph));
        let enc = self.system.assemble(gpu, gpu.encoder("vms: system"), state, self.uniforms())?;
        gpu.submit(enc);
        Ok(dt)
    }

    fn solve(&mut self, gpu: &Gpu, state: &SphState) -> Result<()> {
        if self.pre_spec.2 != state.grid_version {
            let (name, mg, _) = self.pre_spec.clone();
            self.pre = preconditioner(gpu, &name, state, mg).context("rebuilding the VMS preconditioner")?;
            self.pre_spec.2 = state.grid_version;
        }
        let u = Uniforms { isph: &self.isph_uniform, vms: &self.uniform };
        let op = self.system.operator(state, u);
        let sys = &self.system;
        solve_reported(gpu, &self.krylov, &op, self.pre.as_ref(), &sys.rhs, &sys.x, self.opts, &mut self.report)?;
        Ok(())
    }

    /// Writes the step's block system (the host twin of the operator the
    /// GPU applied, with the GPU's row classes), its right-hand side and the
    /// GPU's solution as Matrix Market files.
    fn write_system(&self, gpu: &Gpu, state: &SphState, step: u64, dir: &std::path::Path) -> Result<()> {
        use crate::io::matrix_market::{write_matrix, write_vector};
        let n = state.set.n as usize;
        let s = stride(state.set.dim) as usize;
        let parts = state.set.download(gpu)?;
        let class: Vec<u32> = gpu.read(&self.system.ppe.row_class, n)?;
        let ls: Vec<f32> = gpu.read(&self.system.ppe.ls, n * pressure::LS_STRIDE as usize)?;
        let twin = host::HostVms::new(host::Inputs {
            parts: &parts,
            dim: state.set.dim,
            isph: &self.isph,
            vms: &self.params,
            class: &class,
            ls: &ls,
        });
        // Column by column: A e_k (the twin is matrix-free too).
        let rows = n * s;
        let mut cols: Vec<Vec<(u32, f64)>> = vec![Vec::new(); rows];
        let mut e = vec![0.0; rows];
        for k in 0..rows {
            e[k] = 1.0;
            for (r, &v) in twin.apply(&e).iter().enumerate() {
                if v != 0.0 {
                    cols[r].push((k as u32, v));
                }
            }
            e[k] = 0.0;
        }
        let mut row_start = vec![0u32];
        let (mut col, mut val) = (Vec::new(), Vec::new());
        for row in cols {
            for (c, v) in row {
                col.push(c);
                val.push(v);
            }
            row_start.push(col.len() as u32);
        }
        let rhs: Vec<f64> = gpu.read::<f32>(&self.system.rhs, rows)?.iter().map(|&x| x as f64).collect();
        let x: Vec<f64> = gpu.read::<f32>(&self.system.x, rows)?.iter().map(|&x| x as f64).collect();
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let note = format!(
            "wgsph VMS block system A x = b, step {step}, dt = {:e} s, {n} particles x {s} unknowns [q = dt p / rho0, v] \
             (sorted order; fixed rows are identities)\nrow classes: 0 inactive, 1 surface (p = 0), 2 fluid, 3 wall",
            self.isph.dt
        );
        let stem = dir.join(format!("vms_step{step:06}"));
        write_matrix(&stem.with_extension("A.mtx"), &row_start, &col, &val, &note)?;
        write_vector(&stem.with_extension("b.mtx"), &rhs, &note)?;
        write_vector(&stem.with_extension("x.mtx"), &x, "the GPU solver's solution")?;
        let inv_diag: Vec<f64> = gpu.read::<f32>(&self.system.inv_diag, rows)?.iter().map(|&x| x as f64).collect();
        write_vector(&stem.with_extension("inv_diag.mtx"), &inv_diag, "the GPU's inverse diagonal (Jacobi)")?;
        let classes: Vec<f64> = class.iter().map(|&c| c as f64).collect();
        write_vector(&stem.with_extension("class.mtx"), &classes, "row classes")?;
        let pos: Vec<f64> = (0..n).flat_map(|i| [parts.pos[i][0], parts.pos[i][1]]).collect();
        write_vector(&stem.with_extension("pos.mtx"), &pos, "positions x0 y0 x1 y1 ... (first two axes)")?;
        let stride = pressure::LS_STRIDE as usize;
        let flags: Vec<f64> = (0..n).map(|i| ls[i * stride + stride - 1] as f64).collect();
        write_vector(&stem.with_extension("corrected.mtx"), &flags, "1: the row's corrected Laplacian was built")?;
        let kinds: Vec<f64> = parts.kind.iter().map(|&k| k as f64).collect();
        write_vector(&stem.with_extension("kind.mtx"), &kinds, "particle kinds")?;
        tracing::info!(step, dir = %dir.display(), "wrote the VMS block system in Matrix Market format");
        Ok(())
    }
}

impl Scheme for Vms {
    fn name(&self) -> &'static str {
        "vms"
    }

    fn step(&mut self, gpu: &Gpu, state: &mut SphState, dt_limit: f64) -> Result<f64> {
        self.steps += 1;
        let dt = self.assemble(gpu, state, dt_limit)?;
        if self.steps == 1 {
            self.system.ppe.check_free_surface(gpu, state)?;
        }
        self.solve(gpu, state)?;
        if let Some((step, dir)) = self.dump.clone().filter(|(s, _)| *s == self.steps) {
            anyhow::ensure!(state.halo.is_none(), "--dump-ppe writes one rank's system: run without mpirun");
            self.write_system(gpu, state, step, &dir)?;
        }
        let mut enc = gpu.encoder("vms: advance");
        self.system.unpack(gpu, &mut enc, state, self.uniforms())?;
        self.drift.record_by(gpu, &mut enc, &state.set, &self.system.disp, 1);
        gpu.submit(enc);
        Ok(dt)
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

    fn dump_system_at(&mut self, step: u64, dir: &std::path::Path) -> Result<()> {
        anyhow::ensure!(step >= 1, "--dump-ppe counts steps from 1");
        self.dump = Some((step, dir.to_path_buf()));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<Params>("shared/vms.wgsl", "Vms");
    }

    /// h# is the diameter of the circle (sphere) with one cell's area
    /// (volume); beta is 1 at rest without viscosity and falls with speed.
    #[test]
    fn h_sharp_and_beta_follow_the_definitions() {
        use std::f64::consts::PI;
        let edge = 0.03;
        let h2 = h_sharp(Dim::Two, edge);
        assert!((PI * (h2 / 2.0).powi(2) - edge * edge).abs() < 1e-15);
        let h3 = h_sharp(Dim::Three, edge);
        assert!((4.0 / 3.0 * PI * (h3 / 2.0).powi(3) - edge.powi(3)).abs() < 1e-15);
        let p = Params {
            c1: 4.0,
            c2: 2.0,
            tau_dyn: 1.0,
            h_sharp: h2 as f32,
            tau_scale: 1.0,
            max_speed: 1.0,
            stab: 1.0,
            _pad: 0.0,
        };
        let dt = 1e-4;
        assert!((beta(&p, dt, 0.0, 0.0) - 1.0).abs() < 1e-12);
        let (nu, v) = (1e-6, 2.0);
        let want = 1.0 / (1.0 + dt * (2.0 * v / h2 + 4.0 * nu / (h2 * h2)));
        assert!((beta(&p, dt, nu, v) - want).abs() < 1e-6);
        assert!(beta(&p, dt, nu, 2.0 * v) < beta(&p, dt, nu, v));
    }
}
