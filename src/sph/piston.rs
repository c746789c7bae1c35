//! Piston wave makers (`[[wall]] type = "piston"`): the paddle's path X(t)
//! by Goring's method for a solitary wave (Goring 1978): the paddle moves
//! with the water under the wave it makes, dX/dt = c η(X, t) / (d + η(X, t)),
//! η(x, t) = H sech²(k (c t − x − x₀)), k = √(3H / 4d³), c = √(g (d + H)),
//! x₀ = 3.8 / k so it starts at rest (η/H < 1e-3 at the paddle); or from a
//! time series of X (`case::drive::Series`); or as an inflow boundary fed
//! by offshore series of η and u (`Inflow`), absorbing what comes back. The host
//! integrates X (RK4, substeps of at most 1 ms), interpolates it, or steps
//! it from the inflow's velocity, and the GPU moves the paddle's particles
//! (`shaders/sph/piston.wgsl`) after every step.
use std::ops::Range;

use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::{Probes, SphState};
#[cfg(test)]
use crate::case::drive::SeriesValues;
use crate::case::drive::{Offshore, Series};
use crate::case::{Case, Drive, Probe, Wall};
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

/// An inflow boundary as a paddle (long-wave active absorption): it moves
/// so that the discharge through its face is the offshore one, u_I (d + η_I),
/// plus that of the wave coming back to it, η_R = η_m − η_I (η_m measured in
/// front of it), which a long wave carries at the speed c = √(g d) towards
/// the paddle: U (d + η_m) = u_I (d + η_I) − s c η_R, s = +1 with the water
/// on the paddle's +x side, −1 on its −x side. So the paddle feeds the
/// offshore wave in and lets the reflected one out, as an open boundary
/// would; it travels by the volume that comes in over the depth.
#[derive(Debug, Clone, PartialEq)]
pub struct Inflow {
    pub offshore: Offshore,
    /// u at the offshore series' rows (`Offshore::velocities`).
    pub u: Vec<f64>,
    pub depth: f64,
    pub celerity: f64,
    pub facing: f64,
}

impl Inflow {
    pub fn new(offshore: Offshore, depth: f64, celerity: f64, facing: f64) -> Self {
        Self { u: offshore.velocities(depth, celerity), offshore, depth, celerity, facing }
    }

    /// The paddle's velocity at `t` with `eta_m` measured in front of it.
    pub fn speed(&self, t: f64, eta_m: f64) -> f64 {
        let d = self.depth;
        let (eta, u) = self.offshore.at(&self.u, t);
        (u * (d + eta) - self.facing * self.celerity * (eta_m - eta)) / (d + eta_m).max(0.1 * d)
    }
}

/// What a paddle follows.
#[derive(Debug, Clone)]
pub enum PaddlePath {
    Goring(Goring),
    Series(Series),
    Inflow(Inflow),
}

impl PaddlePath {
    /// X at `t1` from X = `x` at `t0`; `eta_m`: the surface in front of
    /// the paddle at `t0` (read by inflow paddles only).
    pub fn advance(&self, x: f64, t0: f64, t1: f64, eta_m: f64) -> f64 {
        match self {
            PaddlePath::Goring(g) => g.advance(x, t0, t1),
            PaddlePath::Series(s) => s.displacement(t1),
            PaddlePath::Inflow(i) => x + (t1 - t0) * i.speed(0.5 * (t0 + t1), eta_m),
        }
    }

    /// dX/dt at displacement `x`, time `t`.
    pub fn speed(&self, x: f64, t: f64, eta_m: f64) -> f64 {
        match self {
            PaddlePath::Goring(g) => g.speed(x, t),
            PaddlePath::Series(s) => s.speed(t),
            PaddlePath::Inflow(i) => i.speed(t, eta_m),
        }
    }
}

/// Matches `Piston` in `shaders/sph/piston.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct PistonUniform {
    ids: [u32; 2],
    shift: f32,
    speed: f32,
}

/// An inflow paddle's gauge: level probe `probe`, `offset` off the
/// paddle's face at x = `face` + X.
struct Gauge {
    paddle: usize,
    probe: usize,
    face: f64,
    offset: f64,
    at: Vec<f64>,
    /// The paddle's foot, which the level is read from, and the still water.
    bottom: f64,
    depth: f64,
}

/// The still-water level at `at` (horizontal coordinates): the top of the
/// highest fluid block over it, if any.
fn still_water(case: &Case, at: &[f64]) -> Option<f64> {
    let n = case.dim;
    let over = |b: &&crate::case::Fluid| (0..n - 1).all(|a| b.lo[a] <= at[a] && at[a] <= b.hi[a]);
    case.fluid.iter().filter(over).map(|b| b.hi[n - 1]).reduce(f64::max)
}

/// The case's pistons on the GPU and their paths so far.
pub struct Pistons {
    kernel: Kernel,
    paddles: Vec<(PaddlePath, Range<u32>, wgpu::Buffer)>,
    /// Displacement of each paddle now, and the time.
    x: Vec<f64>,
    t: f64,
    /// Level gauges in front of the inflow paddles.
    gauges: Vec<Gauge>,
    levels: Option<Probes>,
}

impl Pistons {
    /// `ids`: each piston wall's particle ids, in wall order (from
    /// `build_with_pistons`). None without pistons.
    pub fn new(gpu: &Gpu, case: &Case, state: &SphState, ids: &[Range<u32>]) -> Result<Option<Self>> {
        let mut walls = Vec::new();
        let mut gauges = Vec::new();
        // The water's side: where the fluid blocks' centre lies.
        let centre = case.fluid.iter().map(|b| 0.5 * (b.lo[0] + b.hi[0])).sum::<f64>() / case.fluid.len().max(1) as f64;
        for w in &case.wall {
            if let (Wall::Piston { lo, hi, depth, .. }, Some(drive)) = (w, w.drive()) {
                let d = depth.unwrap_or_else(|| case.fluid_height());
                walls.push(match drive? {
                    Drive::Series(s) => PaddlePath::Series(s),
                    Drive::Inflow(offshore) => {
                        let facing = if centre > 0.5 * (lo[0] + hi[0]) { 1.0 } else { -1.0 };
                        // The gauge stands a support off the face: the paddle's
                        // own particles do not reach it.
                        let n = case.dim;
                        let mut at: Vec<f64> =
                            lo[..n - 1].iter().zip(&hi[..n - 1]).map(|(a, b)| 0.5 * (a + b)).collect();
                        let face = if facing > 0.0 { hi[0] } else { lo[0] };
                        let offset = facing * (2.0 * case.h() + 0.5 * case.dx);
                        at[0] = face + offset;
                        // η_m = the height over `bottom` less the depth: the
                        // bottom lies `d` under the still water in front (the
                        // paddle itself may reach into the ground).
                        let bottom = still_water(case, &at).unwrap_or(lo[n - 1] + d) - d;
                        gauges.push(Gauge {
                            paddle: walls.len(),
                            probe: gauges.len(),
                            face,
                            offset,
                            at,
                            bottom,
                            depth: d,
                        });
                        PaddlePath::Inflow(Inflow::new(offshore, d, (case.g() * d).sqrt(), facing))
                    }
                    Drive::Goring(h) => PaddlePath::Goring(Goring::new(h, d, case.g())),
                });
            }
        }
        if walls.is_empty() {
            return Ok(None);
        }
        let levels = if gauges.is_empty() {
            None
        } else {
            let probes = gauges
                .iter()
                .map(|g| Probe::Level {
                    name: format!("inflow{}", g.paddle),
                    at: g.at.clone(),
                    bottom: g.bottom,
                    datum: None,
                })
                .collect();
            Some(Probes::of(gpu, case, state, probes, &Default::default())?)
        };
        anyhow::ensure!(walls.len() == ids.len(), "{} pistons but {} id ranges", walls.len(), ids.len());
        let paddles = walls
            .iter()
            .zip(ids)
            .map(|(path, r)| {
                let u = PistonUniform { ids: [r.start, r.end], shift: 0.0, speed: 0.0 };
                (path.clone(), r.clone(), gpu.params("piston", &u))
            })
            .collect();
        Ok(Some(Self {
            kernel: Kernel::new(gpu, "piston", "main", case.dimension(), 64, &[])?,
            x: vec![0.0; walls.len()],
            paddles,
            t: 0.0,
            gauges,
            levels,
        }))
    }

    /// Moves every paddle to time `t` (records into `enc`); inflow paddles
    /// first read the surface in front of them (a blocking read).
    pub fn advance(&mut self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, t: f64) -> Result<()> {
        let mut eta = vec![0.0; self.paddles.len()];
        if let Some(levels) = &self.levels {
            let read = levels.sample(gpu, state)?;
            for g in &self.gauges {
                eta[g.paddle] = read[g.probe] as f64 - g.depth;
            }
        }
        let s = &state.set;
        let b = &s.bufs;
        for (k, (path, ids, uniform)) in self.paddles.iter().enumerate() {
            let x = path.advance(self.x[k], self.t, t, eta[k]);
            let u = PistonUniform {
                ids: [ids.start, ids.end],
                shift: (x - self.x[k]) as f32,
                speed: path.speed(x, t, eta[k]) as f32,
            };
            self.x[k] = x;
            gpu.queue.write_buffer(uniform, 0, bytemuck::bytes_of(&u));
            self.kernel.run(
                gpu,
                enc,
                &[
                    ("count_in", &s.count),
                    ("piston", uniform),
                    ("id", &b.id),
                    ("pos_hi", &b.pos_hi),
                    ("pos_lo", &b.pos_lo),
                    ("vel", &b.vel),
                ],
                s.n,
            );
        }
        self.t = t;
        self.place_gauges(gpu);
        Ok(())
    }

    /// The inflow gauges in front of their paddles.
    fn place_gauges(&mut self, gpu: &Gpu) {
        if let Some(levels) = &mut self.levels {
            for g in &mut self.gauges {
                g.at[0] = g.face + self.x[g.paddle] + g.offset;
                levels.move_level(gpu, g.probe, &g.at);
            }
        }
    }

    /// Each paddle's displacement and the time, for a checkpoint.
    pub fn save(&self) -> (Vec<f64>, f64) {
        (self.x.clone(), self.t)
    }

    /// The paddles where `save` found them (their particles come back with
    /// the particle arrays).
    pub fn restore(&mut self, gpu: &Gpu, (x, t): (Vec<f64>, f64)) -> Result<()> {
        anyhow::ensure!(x.len() == self.x.len(), "the checkpoint has {} paddles, this case {}", x.len(), self.x.len());
        (self.x, self.t) = (x, t);
        self.place_gauges(gpu);
        Ok(())
    }

    /// Each paddle's displacement now.
    pub fn displacement(&self) -> &[f64] {
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// The Rust mirrors have the layout naga gives the WGSL structs.
    #[test]
    fn mirrors_match_the_wgsl_layout() {
        crate::gpu::assert_mirrors::<PistonUniform>("piston.wgsl", "Piston");
    }

    /// The path starts at rest and ends at the stroke √(16 H d / 3), and
    /// halfway (when the crest leaves the paddle) it is at half the stroke.
    /// A series interpolates linearly, rests outside its times, and is
    /// measured from its first row.
    /// The offshore series interpolates and holds its ends; the paddle
    /// moves with the offshore water when nothing comes back, and with a
    /// returning long wave's water (u = ∓ c η / (d + η), the discharge
    /// c η it carries towards the paddle) when the offshore is still.
    #[test]
    fn inflow_feeds_the_offshore_flow_and_follows_returning_waves() {
        let offshore = Offshore::parse(Path::new("o.txt"), "t eta u\n0 0 0\n1 0.02 0.2\n2 0 0\n").unwrap();
        let (d, c) = (0.1, (9.81f64 * 0.1).sqrt());
        let u = offshore.velocities(d, c);
        assert_eq!(offshore.at(&u, -1.0), (0.0, 0.0));
        let (eta, u_half) = offshore.at(&u, 0.5);
        assert!((eta - 0.01).abs() < 1e-12 && (u_half - 0.1).abs() < 1e-12);
        assert_eq!(offshore.at(&u, 5.0), (0.0, 0.0));
        for facing in [1.0, -1.0] {
            let inflow = Inflow::new(offshore.clone(), d, c, facing);
            assert!((inflow.speed(1.0, 0.02) - 0.2).abs() < 1e-12, "nothing comes back: U = u");
            // Offshore still, a wave 5 mm high at the gauge running towards
            // the paddle (towards -x when the water is on its +x side).
            let u = inflow.speed(3.0, 0.005);
            assert!((u + facing * c * 0.005 / (d + 0.005)).abs() < 1e-12, "facing {facing}: U = {u}");
        }
        let e = Offshore::parse(Path::new("o.txt"), "t eta u\n0 0 0\n").unwrap_err();
        assert!(format!("{e:#}").contains("at least two"), "{e:#}");
    }

    /// An η-only offshore record moves the paddle as the `t eta u` file
    /// built from it with the long-wave u = √(g d) η / (d + η) does, at
    /// every time and whatever the gauge measures; rows of three after rows
    /// of two are refused.
    #[test]
    fn eta_only_inflow_moves_as_its_long_wave_velocity_file() {
        let (d, c) = (0.13535, (9.81f64 * 0.13535).sqrt());
        let rows: Vec<(f64, f64)> = (0..50).map(|k| (0.05 * k as f64, 0.01 * (0.3 * k as f64).sin())).collect();
        let eta_only: String = rows.iter().map(|(t, e)| format!("{t} {e}\n")).collect();
        let with_u: String = rows.iter().map(|(t, e)| format!("{t} {e} {}\n", c * e / (d + e))).collect();
        let inflow = |text: &str| Inflow::new(Offshore::parse(Path::new("o.txt"), text).unwrap(), d, c, 1.0);
        let (a, b) = (inflow(&eta_only), inflow(&with_u));
        assert!(a.offshore.u.is_none() && b.offshore.u.is_some());
        for k in 0..100 {
            let t = 0.0247 * k as f64;
            for eta_m in [-0.004, 0.0, 0.007] {
                let (ua, ub) = (a.speed(t, eta_m), b.speed(t, eta_m));
                assert!((ua - ub).abs() < 1e-12 * c, "t = {t}, eta_m = {eta_m}: {ua} vs {ub}");
            }
        }
        let e = format!("{:#}", Offshore::parse(Path::new("o.txt"), "0 0\n1 0.01 0.1\n").unwrap_err());
        assert!(e.contains("o.txt:2") && e.contains("3 values") && e.contains("`t eta`"), "{e}");
    }

    /// A velocity series moves the paddle by the integral of U (a trapezoid
    /// a segment, exact for U linear in t): U = 0.2 t for 1 s is X = 0.1 t²;
    /// `start` plays the file's time 0.5 at t = 0, X measured from there.
    #[test]
    fn velocity_series_integrate_and_start_shifts() {
        let text: String = (0..=10).map(|k| format!("{} {}\n", 0.1 * k as f64, 0.02 * k as f64)).collect();
        let s = Series::parse(Path::new("u.txt"), &text, SeriesValues::Velocity).unwrap();
        // Exact at the rows; between them X is linear, off the parabola by
        // at most U' dt² / 8 = 2.5e-4.
        for t in [0.3f64, 0.55, 1.0, 4.0] {
            let exact = 0.1 * t.min(1.0).powi(2);
            let tol = if (10.0 * t).fract().abs() < 1e-9 { 1e-12 } else { 2.5e-4 + 1e-12 };
            assert!((s.displacement(t) - exact).abs() < tol, "t = {t}: {}", s.displacement(t));
        }
        let late = s.clone().starting_at(0.5);
        assert!(late.displacement(0.0).abs() < 1e-15);
        assert!((late.displacement(0.5) - (s.displacement(1.0) - s.displacement(0.5))).abs() < 1e-12);
        assert!((late.speed(0.25) - s.speed(0.75)).abs() < 1e-12);
    }

    #[test]
    fn series_interpolates_and_rests_outside() {
        let text = "# paddle\nt, X\n0.5, 0.1\n1.5, 0.3\n2.5, 0.2\n";
        let s = Series::parse(Path::new("p.csv"), text, SeriesValues::Displacement).unwrap();
        assert_eq!(s.displacement(0.0), 0.0);
        assert!((s.displacement(1.0) - 0.1).abs() < 1e-12);
        assert!((s.displacement(2.0) - 0.15).abs() < 1e-12);
        assert!((s.displacement(9.0) - 0.1).abs() < 1e-12);
        assert!((s.speed(1.0) - 0.2).abs() < 1e-12 && (s.speed(2.0) + 0.1).abs() < 1e-12);
        assert_eq!((s.speed(0.1), s.speed(3.0)), (0.0, 0.0));
        let p = PaddlePath::Series(s);
        assert!((p.advance(123.0, 0.0, 2.0, 0.0) - 0.15).abs() < 1e-12);
    }

    #[test]
    fn bad_series_are_refused_with_line_and_fix() {
        let err = |text: &str| {
            format!("{:#}", Series::parse(Path::new("p.txt"), text, SeriesValues::Displacement).unwrap_err())
        };
        let e = err("0 0\n1 0.1\n1 0.2\n");
        assert!(e.contains("p.txt:3") && e.contains("times must increase"), "{e}");
        let e = err("0 0\n1 x\n");
        assert!(e.contains("p.txt:2") && e.contains("value 2 is `x`"), "{e}");
        let e = err("0 0 0\n");
        assert!(e.contains("p.txt:1") && e.contains("3 values"), "{e}");
        assert!(err("0 0\n").contains("at least two"));
    }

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
