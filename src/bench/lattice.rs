//! A block of fluid on a jittered lattice with realistic cell occupancy,
//! sized to a requested particle count (benches and the demo's default).
use crate::particles::{HostParticles, Kind};
use crate::Dim;

pub struct Block {
    pub particles: HostParticles,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub dx: f64,
    pub h: f64,
}

/// About `n` particles with spacing dx = 1 mm on a lattice of aspect 2:1(:1),
/// jittered by 10 % (deterministically), h = `h_ratio` * dx, rho0 = 1000.
pub fn block_lattice(dim: Dim, n: usize, h_ratio: f64) -> Block {
    let dx: f64 = 1e-3;
    let d = dim.n();
    // Cells per axis with the first axis twice as long.
    let base = ((n as f64) / 2.0).powf(1.0 / d as f64);
    let counts: Vec<usize> = (0..3)
        .map(|a| {
            if a >= d {
                1
            } else if a == 0 {
                (2.0 * base).round() as usize
            } else {
                base.round() as usize
            }
        })
        .collect();
    let mut particles = HostParticles::default();
    let mass = (1000.0 * dx.powi(d as i32)) as f32;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut jitter = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2 * dx
    };
    for i in 0..counts[0] {
        for j in 0..counts[1] {
            for k in 0..counts[2] {
                let mut p = [0.0; 3];
                for (a, idx) in [i, j, k].into_iter().enumerate().take(d) {
                    p[a] = (idx as f64 + 0.5) * dx + jitter();
                }
                particles.push(p, [0.0; 3], 1000.0, mass, Kind::Fluid);
            }
        }
    }
    let mut hi = [0.0; 3];
    for a in 0..d {
        hi[a] = counts[a] as f64 * dx;
    }
    Block { particles, lo: [0.0; 3], hi, dx, h: h_ratio * dx }
}
