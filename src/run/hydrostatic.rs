//! A fluid at rest against the analytic hydrostatic pressure
//! p = rho0 g (H - y), H the still-water level (the fluid blocks' top): the
//! relative squared error RSE = Σ (p - p_exact)² / Σ p_exact² over the fluid
//! particles, the figure docs/vms.md reports for the constriction tank.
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
}

/// Partial sums of one rank's particles: [Σ err², Σ exact², max |err|, count].
pub fn partial_sums(case: &Case, parts: &HostParticles) -> [f64; 4] {
    let v = case.dim - 1;
    let level = still_level(case);
    let rho_g = case.physics.rho0 * case.g();
    let mut s = [0.0; 4];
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
    }
    s
}

/// The figures from the sums of every rank (`partial_sums`, the maxima
/// taken over the ranks in the third entry).
pub fn figures(case: &Case, sums: [f64; 4]) -> HydrostaticFigures {
    let level = still_level(case);
    HydrostaticFigures {
        rse: sums[0] / sums[1].max(f64::MIN_POSITIVE),
        max_error: sums[2] / (case.physics.rho0 * case.g() * level),
        level,
        fluid_particles: sums[3] as u64,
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
        )
    }
}

fn still_level(case: &Case) -> f64 {
    let v = case.dim - 1;
    case.fluid.iter().map(|b| b.hi[v]).fold(f64::MIN, f64::max)
}
