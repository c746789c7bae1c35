//! A fluid at rest against the analytic hydrostatic pressure
//! p = rho0 g (H - y), H the still-water level (the fluid blocks' top): the
//! relative squared error RSE = Σ (p - p_exact)² / Σ p_exact² over the fluid
//! particles, the figure docs/vms.md reports for the constriction tank;
//! and what a long run at rest must not drift in: the kinetic energy, the
//! fluid's centre of mass (its potential energy) and its volume Σ m/ρ.
use serde::Serialize;

use crate::case::Case;
use crate::particles::{HostParticles, Kind, FLAG_OUT};

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct HydrostaticFigures {
    /// Σ (p - p_exact)² / Σ p_exact² over the fluid particles.
    pub rse: f64,
    /// Largest |p - p_exact| / (rho0 g H).
    pub max_error: f64,
    /// The still-water level H [m].
    pub level: f64,
    pub fluid_particles: u64,
    /// Σ m |v|²/2 over M g H: what is left of the start's settling.
    pub kinetic: f64,
    /// How far the fluid's centre of mass has sunk since the start, over H
    /// (potential energy lost, negative when it rose).
    pub centre_drop: f64,
    /// Σ m/ρ over Σ m/ρ0, less 1 (compression of the column).
    pub volume_change: f64,
}

/// Each rank's sums: Σ err², Σ exact², max |err|, count, Σ m, Σ m |v|²/2,
/// Σ m z, Σ m/ρ.
pub type Sums = [f64; 8];

/// The fluid's centre of mass along the vertical axis.
pub fn fluid_centre(dim: usize, parts: &HostParticles) -> f64 {
    let (mut m, mut mz) = (0.0, 0.0);
    for i in (0..parts.len()).filter(|&i| parts.kind[i] == Kind::Fluid as u32) {
        m += parts.mass[i] as f64;
        mz += parts.mass[i] as f64 * parts.pos[i][dim - 1];
    }
    mz / m.max(f64::MIN_POSITIVE)
}

/// Partial sums of one rank's particles (`Sums`).
pub fn partial_sums(case: &Case, parts: &HostParticles) -> Sums {
    let v = case.dim - 1;
    let level = still_level(case);
    let rho_g = case.physics.rho0 * case.g();
    let mut s = [0.0; 8];
    for i in 0..parts.len() {
        if parts.kind[i] & FLAG_OUT != 0 || parts.kind[i] != Kind::Fluid as u32 {
            continue;
        }
        let exact = rho_g * (level - parts.pos[i][v]);
        let err = parts.pressure[i] as f64 - exact;
        s[0] += err * err;
        s[1] += exact * exact;
        s[2] = s[2].max(err.abs());
        s[3] += 1.0;
        let m = parts.mass[i] as f64;
        let v2: f64 = parts.vel[i].iter().map(|&u| (u as f64).powi(2)).sum();
        s[4] += m;
        s[5] += 0.5 * m * v2;
        s[6] += m * parts.pos[i][v];
        s[7] += m / parts.density[i] as f64;
    }
    s
}

/// The figures from the sums of every rank (`partial_sums`, the maxima
/// taken over the ranks in the third entry); `centre0` is the fluid's
/// centre of mass at the start.
pub fn figures(case: &Case, sums: Sums, centre0: f64) -> HydrostaticFigures {
    let level = still_level(case);
    let m = sums[4].max(f64::MIN_POSITIVE);
    HydrostaticFigures {
        rse: sums[0] / sums[1].max(f64::MIN_POSITIVE),
        max_error: sums[2] / (case.physics.rho0 * case.g() * level),
        level,
        fluid_particles: sums[3] as u64,
        kinetic: sums[5] / (m * case.g() * level),
        centre_drop: (centre0 - sums[6] / m) / level,
        volume_change: sums[7] * case.physics.rho0 / m - 1.0,
    }
}

impl HydrostaticFigures {
    pub fn report(&self) -> String {
        format!(
            "hydrostatic pressure rho g (H - y), H = {} m, over {} fluid particles: RSE = {:.4} %, largest error {:.3} % of rho g H\n",
            self.level,
            self.fluid_particles,
            100.0 * self.rse,
            100.0 * self.max_error
        ) + &format!(
            "drift: kinetic energy {:.2e} M g H, centre of mass sunk {:.2e} H, volume {:+.2e}\n",
            self.kinetic, self.centre_drop, self.volume_change
        )
    }
}

fn still_level(case: &Case) -> f64 {
    let v = case.dim - 1;
    case.fluid.iter().map(|b| b.hi[v]).fold(f64::MIN, f64::max)
}
