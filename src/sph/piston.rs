//! Piston wave makers (`[[wall]] type = "piston"`): the paddle's path X(t)
//! by Goring's method for a solitary wave (Goring 1978): the paddle moves
//! with the water under the wave it makes, dX/dt = c η(X, t) / (d + η(X, t)),
//! η(x, t) = H sech²(k (c t − x − x₀)), k = √(3H / 4d³), c = √(g (d + H)),
//! x₀ = 3.8 / k so it starts at rest (η/H < 1e-3 at the paddle). The host
//! integrates X (RK4, substeps of at most 1 ms) and the GPU moves the
//! paddle's particles (`shaders/piston.wgsl`) after every step.
use std::ops::Range;

use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::SphState;
use crate::case::{Case, Wall};
use crate::gpu::{Gpu, Kernel};

/// Goring's solitary-wave paddle path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goring {
    pub height: f64,
    pub depth: f64,
    pub c: f64,
    pub k: f64,
    pub x0: f64,
}

impl Goring {
    pub fn new(height: f64, depth: f64, g: f64) -> Self {
        let k = (3.0 * height / (4.0 * depth.powi(3))).sqrt();
        Self { height, depth, c: (g * (depth + height)).sqrt(), k, x0: 3.8 / k }
    }

    /// The paddle's velocity at displacement `x`, time `t`.
    pub fn speed(&self, x: f64, t: f64) -> f64 {
        let s = 1.0 / (self.k * (self.c * t - x - self.x0)).cosh();
        let eta = self.height * s * s;
        self.c * eta / (self.depth + eta)
    }

    /// The whole stroke, X(∞) = √(16 H d / 3).
    pub fn stroke(&self) -> f64 {
        (16.0 * self.height * self.depth / 3.0).sqrt()
    }

    /// X at `t1` from X = `x` at `t0` (RK4, substeps ≤ 1 ms).
    pub fn advance(&self, x: f64, t0: f64, t1: f64) -> f64 {
        let steps = ((t1 - t0) / 1e-3).ceil().max(1.0) as usize;
        let h = (t1 - t0) / steps as f64;
        let mut x = x;
        for s in 0..steps {
            let t = t0 + s as f64 * h;
            let a = self.speed(x, t);
            let b = self.speed(x + 0.5 * h * a, t + 0.5 * h);
            let c = self.speed(x + 0.5 * h * b, t + 0.5 * h);
            let d = self.speed(x + h * c, t + h);
            x += h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
        }
        x
    }
}

/// Matches `Piston` in `shaders/piston.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct PistonUniform {
    ids: [u32; 2],
    shift: f32,
    speed: f32,
}

/// The case's pistons on the GPU and their paths so far.
pub struct Pistons {
    kernel: Kernel,
    paddles: Vec<(Goring, Range<u32>, wgpu::Buffer)>,
    /// Displacement of each paddle now, and the time.
    x: Vec<f64>,
    t: f64,
}

impl Pistons {
    /// `ids`: each piston wall's particle ids, in wall order (from
    /// `build_with_pistons`). None without pistons.
    pub fn new(gpu: &Gpu, case: &Case, ids: &[Range<u32>]) -> Result<Option<Self>> {
        let walls: Vec<_> = case
            .wall
            .iter()
            .filter_map(|w| match w {
                Wall::Piston { height, depth, .. } => Some((*height, depth.unwrap_or_else(|| case.fluid_height()))),
                _ => None,
            })
            .collect();
        if walls.is_empty() {
            return Ok(None);
        }
        anyhow::ensure!(walls.len() == ids.len(), "{} pistons but {} id ranges", walls.len(), ids.len());
        let paddles = walls
            .iter()
            .zip(ids)
            .map(|(&(h, d), r)| {
                let u = PistonUniform { ids: [r.start, r.end], shift: 0.0, speed: 0.0 };
                (Goring::new(h, d, case.g()), r.clone(), gpu.uniform("piston", &u))
            })
            .collect();
        Ok(Some(Self {
            kernel: Kernel::new(gpu, "piston", "main", case.dimension(), 64, &[])?,
            x: vec![0.0; walls.len()],
            paddles,
            t: 0.0,
        }))
    }

    /// Moves every paddle to time `t` (records into `enc`).
    pub fn advance(&mut self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, t: f64) {
        let s = &state.set;
        let b = &s.bufs;
        for (k, (path, ids, uniform)) in self.paddles.iter().enumerate() {
            let x = path.advance(self.x[k], self.t, t);
            let u = PistonUniform {
                ids: [ids.start, ids.end],
                shift: (x - self.x[k]) as f32,
                speed: path.speed(x, t) as f32,
            };
            self.x[k] = x;
            gpu.queue.write_buffer(uniform, 0, bytemuck::bytes_of(&u));
            self.kernel.run(gpu, enc, &[&s.count, uniform, &b.id, &b.pos_hi, &b.pos_lo, &b.vel], s.n);
        }
        self.t = t;
    }

    /// Each paddle's displacement now.
    pub fn displacement(&self) -> &[f64] {
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path starts at rest and ends at the stroke √(16 H d / 3), and
    /// halfway (when the crest leaves the paddle) it is at half the stroke.
    #[test]
    fn goring_path_runs_the_stroke() {
        let p = Goring::new(0.03, 0.1, 9.81);
        assert!(p.speed(0.0, 0.0) < 2e-3 * p.c);
        let end = p.advance(0.0, 0.0, 20.0 * p.x0 / p.c);
        assert!((end - p.stroke()).abs() < 1e-3 * p.stroke(), "{end} vs {}", p.stroke());
        // By symmetry of sech², the crest passes the paddle at half the stroke.
        let t_half = (p.x0 + 0.5 * p.stroke()) / p.c;
        let half = p.advance(0.0, 0.0, t_half);
        assert!((half - 0.5 * p.stroke()).abs() < 2e-2 * p.stroke(), "{half} vs {}", 0.5 * p.stroke());
    }
}
