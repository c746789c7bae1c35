//! Explicit weakly-compressible SPH: Tait EOS, δ-SPH continuity, Morris
//! laminar (+ optional Monaghan artificial) viscosity, Adami wall pressure,
//! symplectic position Verlet with a variable time step. All on the GPU,
//! the step's dt too (`clock_dt` from the reduced bound, which also carries
//! the divergence flags): on one rank a step needs nothing from the host.
use anyhow::{Context as _, Result};
use bytemuck::{Pod, Zeroable};

use super::clock::DtRule;
use super::{Diverged, Scheme, SphState, Stop};
use crate::case::{Case, GAMMA};
use crate::gpu::{Gpu, Kernel};
use crate::grid::{NeighbourList, WallRows};
use crate::linalg::{Reducer, Reduction};
use crate::particles::Field;

const WG: u32 = 64;

/// What the predictor changes (and the halo copies then need).
const MOVED: [Field; 5] = [Field::PosHi, Field::PosLo, Field::Vel, Field::Density, Field::Pressure];

/// Matches `Wcsph` in `shaders/shared/wcsph.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Params {
    gravity: [f32; 4],
    inv_h: f32,
    norm: f32,
    support2: f32,
    h: f32,
    c0: f32,
    rho0: f32,
    b: f32,
    nu: f32,
    delta: f32,
    alpha: f32,
    eta2: f32,
    max_speed: f32,
    dx: f32,
    wall_ks: f32,
    _pad: [f32; 2],
}

pub struct Wcsph {
    neighbours: NeighbourList,
    walls: Kernel,
    forces: Kernel,
    predict: Kernel,
    correct: Kernel,
    params: Params,
    uniform: wgpu::Buffer,
    acc: wgpu::Buffer,
    drho: wgpu::Buffer,
    dt_bound: wgpu::Buffer,
    vel_n: wgpu::Buffer,
    rho_n: wgpu::Buffer,
    reducer: Reducer,
    dt_rule: DtRule,
    /// cfl h / c0: no step is longer (the bound is at most h / c0).
    dt_ceiling: f64,
}

impl Wcsph {
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState) -> Result<Self> {
        let dim = case.dimension();
        let w = case.wcsph().context("the WCSPH scheme needs `scheme.type = \"wcsph\"`")?;
        let h = case.h();
        let c0 = case.c0();
        let rho0 = case.physics.rho0;
        let mut gravity = [0f32; 4];
        for (a, g) in case.physics.gravity.iter().enumerate() {
            gravity[a] = *g as f32;
        }
        let params = Params {
            gravity,
            inv_h: (1.0 / h) as f32,
            norm: super::kernel_norm(dim, h) as f32,
            support2: (4.0 * h * h) as f32,
            h: h as f32,
            c0: c0 as f32,
            rho0: rho0 as f32,
            b: (c0 * c0 * rho0 / GAMMA) as f32,
            nu: case.physics.nu as f32,
            delta: w.delta as f32,
            alpha: w.alpha as f32,
            eta2: (0.01 * h * h) as f32,
            max_speed: w.max_speed.unwrap_or(c0) as f32,
            dx: case.dx as f32,
            wall_ks: case.wall_ks(),
            _pad: [0.0; 2],
        };
        let n = state.set.capacity as u64;
        let vec_bytes = n * dim.vec_words() as u64 * 4;
        // The predictor moves a particle (dt/2)|v| < cfl h / 2 (dt <= cfl h / (c0 + |v|)):
        // no pair of the step's second rates comes closer than cfl h more.
        let cutoff = (2.0 + 1.01 * w.cfl) * h;
        // Four passes a build: walls and rates, at n and at n+1/2.
        let strategy = state.neighbours.resolve(&gpu.info, dim, 4);
        // Wall rows are read by the wall pressure alone, which sums fluid only.
        let neighbours = NeighbourList::new(gpu, &state.grid, n as usize, case.dx, cutoff, strategy, WallRows::Fluid)?;
        let walking = neighbours.constants();
        let k = |file: &str, entry: &str| Kernel::new(gpu, file, entry, dim, WG, &[]);
        let kw = |file: &str| Kernel::new(gpu, file, "main", dim, WG, &walking);
        let viscous = if case.physics.nu > 0.0 { 0.125 * h * h / case.physics.nu } else { f64::INFINITY };
        // The viscous limit 0.125 h²/ν, the case's dt_max, and the sound's
        // cfl h / c0 (plus rounding): every fluid particle bounds dt below
        // it, so it binds only when no fluid is left (then no step may leap
        // past the end of a batch).
        let cap = viscous.min(case.time.dt_max.unwrap_or(f64::INFINITY)).min(1.001 * w.cfl * h / c0);
        Ok(Self {
            walls: kw("wcsph_walls")?,
            forces: kw("wcsph_forces")?,
            predict: k("wcsph_update", "predict")?,
            correct: k("wcsph_update", "correct")?,
            neighbours,
            params,
            uniform: gpu.params("wcsph params", &params),
            acc: gpu.storage("acceleration", vec_bytes)?,
            drho: gpu.storage("density rate", n * 4)?,
            dt_bound: gpu.storage("dt bound", n * 4)?,
            vel_n: gpu.storage("velocity at n", vec_bytes)?,
            rho_n: gpu.storage("density at n", n * 4)?,
            reducer: Reducer::new(gpu, state.set.capacity)?,
            dt_rule: DtRule::new(gpu, w.cfl, cap)?,
            dt_ceiling: cap,
        })
    }

    /// Transient bytes per particle this scheme adds on the device.
    pub fn bytes_per_particle(dim: crate::Dim) -> u64 {
        (2 * dim.vec_words() as u64 + 3) * 4
    }

    /// Wall pressure, then the rates (the owners' wall values copied over
    /// the halo in between, on several ranks).
    fn rates(&self, gpu: &Gpu, encoder: wgpu::CommandEncoder, state: &mut SphState) -> Result<wgpu::CommandEncoder> {
        let mut enc = encoder;
        self.record_walls(gpu, &mut enc, state);
        let mut enc = state.sync(gpu, enc, &[Field::Density, Field::Pressure])?;
        self.record_forces(gpu, &mut enc, state);
        Ok(enc)
    }

    /// Records wall pressure and the rates, calling `mark` after each (for
    /// the profiler; one rank).
    pub fn rates_marked(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        state: &SphState,
        mark: &mut dyn FnMut(&mut wgpu::CommandEncoder, &'static str),
    ) {
        self.record_lists(gpu, encoder, state);
        mark(encoder, "lists");
        self.record_walls(gpu, encoder, state);
        mark(encoder, "walls");
        self.record_forces(gpu, encoder, state);
        mark(encoder, "forces");
    }

    /// The step's per-cell fluid counts and neighbour lists, from the
    /// sorted set (the counts only under `cells`).
    fn record_lists(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState) {
        self.neighbours.record(gpu, encoder, &state.grid, &state.sort, &state.set);
    }

    fn record_walls(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState) {
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        let cs = state.sort.cell_start();
        self.walls.run(
            gpu,
            encoder,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", &self.uniform),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("kind", &b.kind),
                ("density", &b.density),
                ("pressure", &b.pressure),
                ("nb_list", self.neighbours.rows()),
                ("cell_fluid", self.neighbours.cell_fluid()),
            ],
            s.n,
        );
    }

    fn record_forces(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState) {
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        let cs = state.sort.cell_start();
        self.forces.run(
            gpu,
            encoder,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", &self.uniform),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("density", &b.density),
                ("pressure", &b.pressure),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("acc", &self.acc),
                ("drho", &self.drho),
                ("dt_bound", &self.dt_bound),
                ("nb_list", self.neighbours.rows()),
            ],
            s.n,
        );
    }

    fn update(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, state: &SphState, kernel: &Kernel) {
        let s = &state.set;
        let b = &s.bufs;
        kernel.run(
            gpu,
            encoder,
            &[
                ("count", &s.count),
                ("prm", &self.uniform),
                ("kind", &b.kind),
                ("acc", &self.acc),
                ("drho", &self.drho),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("density", &b.density),
                ("pressure", &b.pressure),
                ("vel_n", &self.vel_n),
                ("rho_n", &self.rho_n),
                ("clock", &state.clock.state),
            ],
            s.n,
        );
    }
}

impl Wcsph {
    /// Records the predictor and the corrector with the clock's dt (the
    /// bench's per-kernel timing), calling `mark` after each.
    pub fn update_marked(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        state: &SphState,
        mark: &mut dyn FnMut(&mut wgpu::CommandEncoder, &'static str),
    ) {
        self.update(gpu, encoder, state, &self.predict);
        mark(encoder, "predict");
        self.update(gpu, encoder, state, &self.correct);
        mark(encoder, "correct");
    }
}

/// The rates of the current state, read back (sorted order), for tests and
/// diagnostics.
pub struct Rates {
    pub acc: Vec<f32>,
    pub drho: Vec<f32>,
    pub dt_bound: Vec<f32>,
}

impl Wcsph {
    /// Wall pressure and rates for the state as it is (after a sort), read
    /// back; the state's wall pressures and densities are updated.
    pub fn rates_now(&self, gpu: &Gpu, state: &mut SphState) -> Result<Rates> {
        let mut enc = gpu.encoder("wcsph rates");
        self.record_lists(gpu, &mut enc, state);
        let enc = self.rates(gpu, enc, state)?;
        gpu.submit(enc);
        let n = state.set.n as usize;
        let w = state.set.dim.vec_words() as usize;
        Ok(Rates {
            acc: gpu.read(&self.acc, n * w)?,
            drho: gpu.read(&self.drho, n)?,
            dt_bound: gpu.read(&self.dt_bound, n)?,
        })
    }
}

impl Scheme for Wcsph {
    fn name(&self) -> &'static str {
        "wcsph"
    }

    fn step(&mut self, gpu: &Gpu, state: &mut SphState<'_>, dt_limit: f64) -> Result<f64> {
        let enc = self.record_step(gpu, gpu.encoder("wcsph step"), state, dt_limit)?;
        gpu.submit(enc);
        let now = state.clock.now(gpu)?;
        match super::clock::Stop::of(&now) {
            Some(stop) => Err(Diverged(self.stop_cause(stop)).into()),
            None => Ok(now.dt as f64),
        }
    }

    fn record_step(
        &mut self,
        gpu: &Gpu,
        enc: wgpu::CommandEncoder,
        state: &mut SphState<'_>,
        dt_limit: f64,
    ) -> Result<wgpu::CommandEncoder> {
        // Sort (and exchange), wall pressure, rates at n and the time-step
        // bound (the divergence flags are negative, so they win the minimum).
        let mut enc = state.bin_into(gpu, enc)?;
        self.neighbours.fit(gpu, &state.grid)?;
        self.record_lists(gpu, &mut enc, state);
        self.reducer.set_len(gpu, state.set.n);
        let mut enc = self.rates(gpu, enc, state)?;
        self.dt_rule.set_limit(gpu, dt_limit);
        if state.halo.is_some() {
            self.reducer.record(gpu, &mut enc, Reduction::Min, &self.dt_bound, None);
            gpu.submit(enc);
            let bound = gpu.read::<f32>(self.reducer.result(), 1)?[0] as f64;
            let bound = state.all_min(bound) as f32;
            gpu.queue.write_buffer(self.reducer.result(), 0, bytemuck::bytes_of(&bound));
            enc = gpu.encoder("wcsph step: after the global bound");
            self.dt_rule.record_one(gpu, &mut enc, &state.clock, self.reducer.result());
        } else {
            let bound = self.reducer.record_but_last(gpu, &mut enc, Reduction::Min, &self.dt_bound);
            self.dt_rule.record(gpu, &mut enc, &state.clock, bound);
        }
        // Predictor, rates at n+1/2, corrector.
        self.update(gpu, &mut enc, state, &self.predict);
        let enc = state.sync(gpu, enc, &MOVED)?;
        let mut enc = self.rates(gpu, enc, state)?;
        self.update(gpu, &mut enc, state, &self.correct);
        Ok(enc)
    }

    fn dt_ceiling(&self) -> Option<f64> {
        Some(self.dt_ceiling)
    }

    fn stop_cause(&self, stop: Stop) -> String {
        match stop {
            Stop::TooFast => format!(
                "a particle is faster than scheme.max_speed = {} m/s (raise it, lower dt, or check the case)",
                self.params.max_speed
            ),
            _ => stop.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<Params>("shared/wcsph.wgsl", "Wcsph");
    }
}
