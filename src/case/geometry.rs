//! The particles a case builds: fluid blocks on a lattice of spacing dx,
//! wall particles for boxes, tanks and polygons, hydrostatic initial
//! pressure in each fluid block. Sizes are estimated first, so a case too
//! big for the device is refused before anything is allocated.
use anyhow::{bail, Result};

use super::shapes::{cells, lattice};
use super::walls::WallParticles;
use super::{Case, Wall};
use crate::particles::{HostParticles, Kind};

/// Tait exponent.
pub const GAMMA: f64 = 7.0;

impl Case {
    /// Upper estimate of the particle count, before building anything.
    pub fn estimate_particles(&self) -> f64 {
        self.estimate_at(self.dx)
    }

    /// The estimate at spacing dx (the smoothing length scaling with it).
    fn estimate_at(&self, dx: f64) -> f64 {
        let n = self.dim;
        let fluid: f64 = self
            .fluid
            .iter()
            .map(|b| {
                let mut hi = b.hi.clone();
                hi[n - 1] += b.solitary.as_ref().map_or(0.0, |s| s.height);
                cells(n, &b.lo, &hi, dx)
            })
            .sum();
        let walls: f64 = self.wall.iter().map(|w| w.estimate(self, dx)).sum();
        (fluid + walls) * 1.05 + 16.0
    }

    /// The smallest spacing (within 1 %) whose estimate is at most `max`
    /// particles: doubling from the case's, then bisecting in log dx.
    fn spacing_within(&self, max: f64) -> f64 {
        let fits = |dx: f64| self.estimate_at(dx) <= max;
        let (mut lo, mut hi) = (self.dx, self.dx);
        while !fits(hi) && hi < f64::MAX / 4.0 {
            (lo, hi) = (hi, hi * 2.0);
        }
        while hi > 1.01 * lo {
            let mid = ((lo.ln() + hi.ln()) / 2.0).exp();
            if fits(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }
}

/// Refuses a case whose estimate passes what the device (`max_particles`
/// at `bytes_per_particle` each) or the host can hold, with a spacing that
/// fits.
fn refuse_too_large(case: &Case, max_particles: u64, bytes_per_particle: u64) -> Result<()> {
    let estimate = case.estimate_particles();
    if estimate.is_nan() || estimate > max_particles as f64 {
        let bytes = estimate * bytes_per_particle as f64;
        let needs = if estimate.is_finite() {
            format!(
                "about {estimate:.3e} particles ({bytes:.3e} bytes on the device at {bytes_per_particle} bytes each)"
            )
        } else {
            "more particles than a f64 counts".into()
        };
        bail!(
            "the case needs {needs}, but this device holds at most {max_particles}: use a larger spacing \
             (e.g. --set dx={:.3e}), a smaller domain, or more ranks",
            case.spacing_within(max_particles as f64),
        );
    }
    // Building grows the arrays by doubling: up to twice their size.
    let per = 2 * HostParticles::BYTES_PER_PARTICLE;
    if let Some(available) = crate::host_memory::available() {
        let max = (available / per) as f64;
        if estimate > max {
            bail!(
                "the case needs about {estimate:.3e} particles, {:.3e} bytes of host memory to build, but {available:.3e} \
                 bytes are available: use a larger spacing (e.g. --set dx={:.3e}), a smaller domain, or more ranks",
                estimate * per as f64,
                case.spacing_within(max),
            );
        }
    }
    Ok(())
}

/// Builds the case's particles, refusing more than `max_particles` with the
/// estimate in bytes (`bytes_per_particle` on the device) and the fix.
pub fn build_particles(case: &Case, max_particles: u64, bytes_per_particle: u64) -> Result<HostParticles> {
    Ok(build_with_pistons(case, max_particles, bytes_per_particle)?.host)
}

/// A case's particles and what building them left out.
pub struct Built {
    pub host: HostParticles,
    /// Each piston wall's particle ids (in wall order): its particles are
    /// built one after another.
    pub pistons: Vec<std::ops::Range<u32>>,
    /// Per fluid block over terrain that lost water to the rule below.
    pub dropped: Vec<Dropped>,
}

/// Water a fluid block over terrain leaves out: columns of water (ground
/// to surface) shallower than dx/2 round to no particle.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Dropped {
    pub fluid: usize,
    pub columns: u64,
    /// Their wet area (m²; m in 2D) and water volume (m³; m² in 2D).
    pub area: f64,
    pub volume: f64,
    /// Of the block's water over the terrain, kept and left out.
    pub fraction: f64,
}

impl Dropped {
    /// The log line of a case in `dim` dimensions at spacing `dx`.
    pub fn message(&self, dim: usize, dx: f64) -> String {
        let (area, volume) = if dim == 2 { ("m", "m²") } else { ("m²", "m³") };
        format!(
            "`fluid[{}]`: water shallower than dx/2 = {} m is left out over {} columns ({:.4} {area} wet, {:.3e} \
             {volume} of water, {:.2} % of the block's): refine dx to resolve the shallows",
            self.fluid,
            0.5 * dx,
            self.columns,
            self.area,
            self.volume,
            100.0 * self.fraction
        )
    }
}

/// A fluid block over terrain whose `values` are not given, keeping less
/// of its box than this, is refused: a terrain read upside down (depths as
/// elevations) leaves its water mostly under the ground.
const MIN_KEPT: f64 = 0.25;

/// As `build_particles`, with the pistons' ids and what was left out.
pub fn build_with_pistons(case: &Case, max_particles: u64, bytes_per_particle: u64) -> Result<Built> {
    refuse_too_large(case, max_particles, bytes_per_particle)?;
    let n = case.dim;
    let dx = case.dx;
    let rho0 = case.physics.rho0;
    let mass = (rho0 * dx.powi(n as i32)) as f32;
    // WCSPH starts from the Tait density of the hydrostatic pressure; the
    // incompressible schemes at rho0.
    let tait = case.wcsph().map(|_| case.c0().powi(2) * rho0 / GAMMA);
    let v = n - 1;
    let gv = -case.physics.gravity[v];
    let WallParticles { mut host, pistons, solid, ground, clear, .. } = case.build_walls()?;
    let g = case.g();
    let mut dropped = Vec::new();
    let column_area = dx.powi(n as i32 - 1);
    for (k, block) in case.fluid.iter().enumerate() {
        let mut overlap = None;
        let mut no_data = None;
        // Over terrain: water kept and left out, by volume; the block's box.
        let (mut kept, mut cut) = (0.0, Dropped { fluid: k, columns: 0, area: 0.0, volume: 0.0, fraction: 0.0 });
        let boxed: f64 = (0..n).map(|a| block.hi[a] - block.lo[a]).product();
        let depth = block.hi[v] - block.lo[v];
        let surface = |p: &[f64; 3]| block.hi[v] + block.solitary.as_ref().map_or(0.0, |s| s.eta(p[0], depth));
        // One fluid particle at p standing for `volume` lattice cells.
        let mut place = |p: [f64; 3], volume: f64| {
            if !clear.iter().all(|keep| keep(&p)) {
                return;
            }
            if let Some((w, _)) = solid.iter().find(|(_, inside)| inside(&p)) {
                overlap.get_or_insert((*w, p));
            }
            // Hydrostatic start under the surface: p = rho0 g (surface - z),
            // rho from the Tait EOS.
            let pressure = (rho0 * gv * (surface(&p) - p[v])).max(0.0);
            let rho = tait.map_or(rho0, |b| rho0 * (pressure / b + 1.0).powf(1.0 / GAMMA));
            let mut vel = [0.0f32; 3];
            if let Some(s) = &block.solitary {
                vel[0] = s.velocity(p[0], depth, g) as f32;
            }
            host.push(p, vel, rho as f32, (mass as f64 * volume) as f32, Kind::Fluid);
            *host.pressure.last_mut().unwrap() = pressure as f32;
        };
        if ground.is_empty() && block.solitary.is_none() {
            lattice(n, &block.lo, &block.hi, dx, |p| place(p, 1.0));
        } else {
            // Columns from the ground (or the block's floor) to the surface,
            // a whole number of particles each, spaced and weighted to fill
            // it: the water meets the ground's wall columns one spacing off,
            // and a wave lower than a spacing is resolved, not rounded to
            // whole layers.
            let mut floor = block.hi.clone();
            floor[v] = block.lo[v] + dx;
            lattice(n, &block.lo, &floor, dx, |mut p| {
                let mut bottom = block.lo[v];
                for (w, height) in &ground {
                    let z = height(&p);
                    if z.is_nan() {
                        no_data.get_or_insert((*w, p));
                        return;
                    }
                    bottom = bottom.max(z);
                }
                let column = surface(&p) - bottom;
                let count = (column / dx).round();
                if count >= 1.0 {
                    kept += column * column_area;
                } else if column > 0.0 {
                    cut.columns += 1;
                    cut.area += column_area;
                    cut.volume += column * column_area;
                }
                let spacing = column / count;
                for k in 0..count as usize {
                    p[v] = bottom + (k as f64 + 0.5) * spacing;
                    place(p, spacing / dx);
                }
            });
        }
        if let Some((w, p)) = no_data {
            bail!(
                "`fluid[{k}]` lies over NODATA cells of `wall[{w}]`'s terrain grid (at {:?}): \
                 fill the grid there or keep the water off it",
                &p[..n - 1]
            );
        }
        if !ground.is_empty() {
            let over = ground.iter().map(|(w, _)| format!("`wall[{w}]`")).collect::<Vec<_>>().join(", ");
            let unsaid = ground.iter().any(|(w, _)| matches!(case.wall[*w], Wall::Terrain { values: None, .. }));
            if unsaid && kept < MIN_KEPT * boxed {
                bail!(
                    "`fluid[{k}]` keeps {:.1} % of its box as water above the terrain of {over}: the ground lies \
                     above most of the block. If the terrain's numbers are depths (positive down, as bathymetry \
                     files give), set `values = \"depth\"` on the terrain wall (and `offset` to the still-water \
                     level); if the ground is right, set `values = \"elevation\"` there to say so, or move the \
                     block's `lo`/`hi` to where the water is",
                    100.0 * kept / boxed
                );
            }
            if cut.columns > 0 {
                cut.fraction = cut.volume / (kept + cut.volume);
                dropped.push(cut);
            }
        }
        if let Some((w, p)) = overlap {
            bail!(
                "`fluid[{k}]` overlaps `wall[{w}]` (fluid particle at {:?} lies inside the wall): \
                 shrink the fluid block or move the wall",
                &p[..n]
            );
        }
    }
    Ok(Built { host, pistons, dropped })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Wall;

    /// Every shipped case (`demo_*` are the demo's own format) loads and
    /// builds, at its spacing and at twice it (the coarse runs of the tests
    /// and the README): no refusal, and the water a spacing off layered walls
    /// (they start half a spacing inside the wall's face, the water half a
    /// spacing outside; slanted faces bring pairs to 0.7 spacings, the
    /// terrain's columns on steep banks to 0.56, a particle on a face is at
    /// 0.5) and half a spacing off line walls (on the face).
    #[test]
    fn shipped_cases_build_clear_of_their_walls() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        names.retain(|p| {
            p.extension().is_some_and(|e| e == "toml") && !p.file_name().unwrap().to_str().unwrap().starts_with("demo_")
        });
        names.sort();
        assert!(names.len() >= 10, "{names:?}");
        for path in names {
            let case = crate::case::load_case(&path, &[]).unwrap();
            for scale in [1.0, 2.0] {
                let sets = [format!("dx={}", case.dx * scale)];
                let c = crate::case::load_case(&path, &sets).unwrap();
                if c.estimate_particles() > 3e5 {
                    continue;
                }
                let host = build_particles(&c, u64::MAX, 1)
                    .unwrap_or_else(|e| panic!("{} at dx {}: {e:#}", path.display(), c.dx));
                let n = c.dim;
                let gap = if c.wall.iter().any(|w| matches!(w, Wall::Line { .. })) { 0.5 - 1e-6 } else { 0.55 };
                let cell = |p: &[f64; 3]| -> [i64; 3] { std::array::from_fn(|a| (p[a] / c.dx).floor() as i64) };
                let mut walls: std::collections::HashMap<[i64; 3], Vec<usize>> = Default::default();
                for i in (0..host.len()).filter(|&i| host.kind[i] == Kind::Wall as u32) {
                    walls.entry(cell(&host.pos[i])).or_default().push(i);
                }
                for i in (0..host.len()).filter(|&i| host.kind[i] == Kind::Fluid as u32) {
                    let c0 = cell(&host.pos[i]);
                    for off in 0..27 {
                        let k = [off % 3 - 1, off / 3 % 3 - 1, off / 9 - 1];
                        let key: [i64; 3] = std::array::from_fn(|a| c0[a] + k[a]);
                        for &j in walls.get(&key).into_iter().flatten() {
                            let r: f64 = (0..n).map(|a| (host.pos[i][a] - host.pos[j][a]).powi(2)).sum::<f64>().sqrt();
                            assert!(
                                r > gap * c.dx,
                                "{} at dx {}: fluid at {:?} {r} from a wall particle",
                                path.display(),
                                c.dx,
                                &host.pos[i][..n]
                            );
                        }
                    }
                }
            }
        }
    }

    /// A solitary wave's particles sit under eta(x) with the long-wave
    /// velocity and the hydrostatic pressure of the displaced surface, and
    /// carry its water's mass (analytic reference: the formulas of the NTHMP
    /// BP4 set-up).
    #[test]
    fn solitary_wave_block_follows_the_analytic_wave() {
        let text = "dim = 2\ndx = 0.01\n[domain]\nlo = [0.0, -0.1]\nhi = [4.0, 0.5]\n\
                    [physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = [0.0, -9.81]\n\
                    [scheme]\ntype = \"isph\"\n[time]\nend = 1.0\n\
                    [[fluid]]\nlo = [0.0, 0.0]\nhi = [4.0, 0.3]\nsolitary = { height = 0.06, toe = 0.31272 }\n";
        let case: Case = crate::case::parse(text, &[]).unwrap();
        case.validate().unwrap();
        let s = case.fluid[0].solitary.clone().unwrap();
        let host = build_particles(&case, u64::MAX, 0).unwrap();
        let d = 0.3;
        let mut top: std::collections::BTreeMap<i64, f64> = Default::default();
        for i in 0..host.len() {
            let [x, z, _] = host.pos[i];
            let surface = d + s.eta(x, d);
            assert!(z < surface, "a particle at ({x}, {z}) above the wave's surface {surface}");
            let u = host.vel[i][0] as f64;
            assert!((u - s.velocity(x, d, 9.81)).abs() < 1e-6, "u = {u} at x = {x}");
            assert!(u <= 0.0, "the wave runs towards -x");
            let p = 1000.0 * 9.81 * (surface - z);
            assert!((host.pressure[i] as f64 - p).abs() < 1e-3 * p.max(1.0), "p at ({x}, {z})");
            let e = top.entry((x / 0.01) as i64).or_insert(f64::MIN);
            *e = e.max(z);
        }
        // The columns hold the wave's water: rho0 times the area under
        // d + eta (trapezoids on a fine grid), to 0.1 %.
        let mass: f64 = host.mass.iter().map(|&m| m as f64).sum();
        let area: f64 = (0..40_000).map(|k| 1e-4 * (d + s.eta((k as f64 + 0.5) * 1e-4, d))).sum();
        assert!((mass / (1000.0 * area) - 1.0).abs() < 1e-3, "mass {mass} vs {}", 1000.0 * area);
        // Each column reaches its surface to within one spacing.
        for (k, z) in top {
            let x = (k as f64 + 0.5) * 0.01;
            let surface = d + s.eta(x, d);
            assert!(surface - z <= 0.01 + 1e-12, "column at x = {x}: top {z}, surface {surface}");
        }
        // The crest half a wavelength off the toe: L/2 = (d / gamma)
        // arccosh(sqrt 20) = 1.6873 m for H/d = 0.2; it carries H above the
        // still water, 2 m off about 2 % of it.
        assert!((s.crest(d) - 2.0).abs() < 1e-3, "crest at {}", s.crest(d));
        assert!((s.eta(s.crest(d), d) - 0.06).abs() < 1e-12 && s.eta(0.0, d) < 0.03 * 0.06);
    }

    /// A domain whose lower face cuts the terrain's wall band is refused
    /// (water leaks through a band thinner than the support), naming the
    /// face and the depth that fits.
    #[test]
    fn a_domain_cutting_the_terrain_layers_is_refused() {
        let text = |lo: f64| {
            format!(
                "dim = 2\ndx = 0.02\n[domain]\nlo = [0.0, {lo}]\nhi = [1.0, 0.5]\n[physics]\nrho0 = 1000.0\n\
                 nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n\
                 [[fluid]]\nlo = [0.0, 0.0]\nhi = [1.0, 0.2]\n\
                 [[wall]]\ntype = \"terrain\"\nprofile = [[0.0, 0.0], [1.0, 0.0]]\n"
            )
        };
        let build = |lo| build_particles(&crate::case::parse::<Case>(&text(lo), &[]).unwrap(), u64::MAX, 0);
        let err = format!("{:#}", build(-0.04).unwrap_err());
        assert!(err.contains("cuts the wall layers") && err.contains("below -0.0600"), "{err}");
        build(-0.08).unwrap();
    }

    /// A 3D case over a point-file terrain `file` (its `values` line if any).
    fn over_points(file: &std::path::Path, values: &str) -> String {
        format!(
            "dim = 3\ndx = 0.05\n[domain]\nlo = [0.0, 0.0, -0.4]\nhi = [1.0, 0.5, 0.3]\n[physics]\nrho0 = 1000.0\n\
             nu = 1e-6\ngravity = [0.0, 0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n\
             [[fluid]]\nlo = [0.0, 0.0, -0.1]\nhi = [1.0, 0.5, 0.0]\n\
             [[wall]]\ntype = \"terrain\"\ngrid = {:?}\n{values}\n",
            file.display().to_string()
        )
    }

    /// A bathymetry file of depths (positive down, 0.1 m offshore rising to
    /// 0.05 m above the water) builds with `values = "depth"` the particles
    /// the same ground as elevations builds; read as elevations (no
    /// `values`) it keeps 5.8 % of the block and is refused, naming the key.
    #[test]
    fn depths_build_the_ground_their_elevations_do() {
        let dir = std::env::temp_dir().join("wgsph-geometry-depths");
        std::fs::create_dir_all(&dir).unwrap();
        let (depth, elevation) = (dir.join("depth.xyz"), dir.join("elevation.xyz"));
        let (mut d, mut e) = (String::from("x y depth\n"), String::from("x y z\n"));
        for j in 0..=5 {
            for i in 0..=10 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                let h = (1000 - 150 * i) as f64 / 10000.0;
                d.push_str(&format!("{x} {y} {h}\n"));
                e.push_str(&format!("{x} {y} {}\n", -h));
            }
        }
        std::fs::write(&depth, d).unwrap();
        std::fs::write(&elevation, e).unwrap();
        let build = |file: &std::path::Path, values: &str| {
            let case = crate::case::parse::<Case>(&over_points(file, values), &[]).unwrap();
            case.validate().unwrap();
            build_particles(&case, u64::MAX, 0)
        };
        let from_depths = build(&depth, "values = \"depth\"\noffset = 0.0").unwrap();
        let from_heights = build(&elevation, "").unwrap();
        assert!(from_depths.len() > 500, "{} particles", from_depths.len());
        assert_eq!(from_depths.pos, from_heights.pos);
        assert_eq!(from_depths.kind, from_heights.kind);
        let err = format!("{:#}", build(&depth, "").unwrap_err());
        assert!(err.contains("`fluid[0]` keeps 5.8 %") && err.contains("values = \"depth\""), "{err}");
        // Said to be elevations, it builds (the block is the user's to fix).
        build(&depth, "values = \"elevation\"").unwrap();
    }

    /// A terrain's `top` leaves out the wall layers under ground higher
    /// than it (a bank no water reaches): the same particles where the
    /// ground is below it, none under higher ground; a `top` under the
    /// water is refused.
    #[test]
    fn terrain_top_leaves_out_unreachable_ground() {
        let text = |top: &str| {
            format!(
                "dim = 2\ndx = 0.02\n[domain]\nlo = [0.0, -0.2]\nhi = [1.0, 0.6]\n[physics]\nrho0 = 1000.0\n\
                 nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n\
                 [[fluid]]\nlo = [0.0, -0.1]\nhi = [1.0, 0.1]\n\
                 [[wall]]\ntype = \"terrain\"\nprofile = [[0.0, -0.1], [0.5, -0.1], [1.0, 0.5]]\n{top}\n"
            )
        };
        let build = |top: &str| {
            let case = crate::case::parse::<Case>(&text(top), &[]).unwrap();
            case.validate().map(|()| build_particles(&case, u64::MAX, 0).unwrap())
        };
        let (all, cut) = (build("").unwrap(), build("top = 0.2").unwrap());
        let ground = |x: f64| if x < 0.5 { -0.1 } else { -0.1 + 1.2 * (x - 0.5) };
        let walls = |h: &HostParticles| -> Vec<[f64; 3]> {
            (0..h.len()).filter(|&j| h.kind[j] == Kind::Wall as u32).map(|j| h.pos[j]).collect()
        };
        let (all_w, cut_w) = (walls(&all), walls(&cut));
        assert!(cut_w.len() < all_w.len() * 3 / 4, "{} of {} wall particles", cut_w.len(), all_w.len());
        assert!(cut_w.iter().all(|p| ground(p[0]) <= 0.2 + 0.02), "a wall particle under ground above top");
        let kept: Vec<[f64; 3]> = all_w.into_iter().filter(|p| ground(p[0]) <= 0.2 - 0.02).collect();
        assert!(kept.iter().all(|p| cut_w.contains(p)), "the layers under reachable ground changed");
        assert_eq!(all.len() - walls(&all).len(), cut.len() - cut_w.len(), "the water changed");
        let e = format!("{:#}", build("top = 0.05").unwrap_err());
        assert!(e.contains(".top` = 0.05 m lies below `fluid[0]`'s surface"), "{e}");
    }

    /// Water columns shallower than dx/2 on a beach z = -0.1 + 0.1 x are
    /// left out and reported: x in (0.9, 1) at dx = 0.02, 0.1 m wet and
    /// 0.1 · 0.1² / 2 = 5e-4 m² of water.
    #[test]
    fn shallows_left_out_are_reported() {
        let text = "dim = 2\ndx = 0.02\n[domain]\nlo = [0.0, -0.3]\nhi = [1.2, 0.3]\n[physics]\nrho0 = 1000.0\n\
                    nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n\
                    [[fluid]]\nlo = [0.0, -0.1]\nhi = [1.2, 0.0]\n\
                    [[wall]]\ntype = \"terrain\"\nprofile = [[0.0, -0.1], [1.2, 0.02]]\n";
        let case = crate::case::parse::<Case>(text, &[]).unwrap();
        let built = build_with_pistons(&case, u64::MAX, 0).unwrap();
        let [d] = &built.dropped[..] else { panic!("{:?}", built.dropped) };
        assert_eq!((d.fluid, d.columns), (0, 5));
        assert!((d.area - 0.1).abs() < 1e-9 && (d.volume - 5e-4).abs() < 1e-6, "{d:?}");
        assert!((d.fraction - 5e-4 / 0.05).abs() < 1e-3, "{d:?}");
        assert!(d.message(2, case.dx).contains("over 5 columns (0.1000 m wet"), "{}", d.message(2, case.dx));
    }
}
