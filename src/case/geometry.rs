//! The particles a case builds: fluid blocks on a lattice of spacing dx,
//! wall particles for boxes, tanks and polygons, hydrostatic initial
//! pressure in each fluid block. Sizes are estimated first, so a case too
//! big for the device is refused before anything is allocated.
use anyhow::{bail, Result};

use super::terrain::{profile_height, Dem};
use super::{Case, Wall};
use crate::particles::{HostParticles, Kind};

/// Tait exponent.
pub const GAMMA: f64 = 7.0;

/// Lattice points lo + (i + 1/2) dx filling lo..hi.
fn lattice(n: usize, lo: &[f64], hi: &[f64], dx: f64, mut f: impl FnMut([f64; 3])) {
    let mut counts = [1usize; 3];
    // Half-way counts round down: a block of 502.5 spacings holds 502, so
    // no particle lands on (or past) its face, next to a wall behind it.
    for a in 0..n {
        counts[a] = ((hi[a] - lo[a]) / dx + 0.5 - 1e-6).floor().max(1.0) as usize;
    }
    for i in 0..counts[0] {
        for j in 0..counts[1] {
            for k in 0..counts[2] {
                let mut p = [0.0; 3];
                for (a, idx) in [i, j, k].into_iter().enumerate().take(n) {
                    p[a] = lo[a] + (idx as f64 + 0.5) * dx;
                }
                f(p);
            }
        }
    }
}

fn in_box(n: usize, p: &[f64; 3], lo: &[f64], hi: &[f64]) -> bool {
    (0..n).all(|a| p[a] > lo[a] && p[a] < hi[a])
}

/// Even-odd rule.
fn in_polygon(p: &[f64; 3], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let mut j = poly.len() - 1;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Inside or on the outline: the wall's and the fluid's lattices may hold
/// the same point on an edge in coordinates a rounding apart, and it must be
/// one or the other.
fn on_or_in_polygon(p: &[f64; 3], poly: &[[f64; 2]], dx: f64) -> bool {
    in_polygon(p, poly) || segments(poly, true).any(|(a, b)| segment_distance(p, a, b) < 1e-6 * dx)
}

/// The segments of a polyline (closed: back to its first point).
fn segments(points: &[[f64; 2]], closed: bool) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    let n = points.len();
    let count = if closed { n } else { n - 1 };
    (0..count).map(move |k| (points[k], points[(k + 1) % n]))
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// Distance from p to the segment a..b.
fn segment_distance(p: &[f64; 3], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let t = (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
    dist([p[0], p[1]], [a[0] + t * ex, a[1] + t * ey])
}

/// One layer of points along a polyline, at most dx apart, vertices
/// included.
fn line_points(points: &[[f64; 2]], closed: bool, dx: f64, mut push: impl FnMut([f64; 3])) {
    for (a, b) in segments(points, closed) {
        let k = (dist(a, b) / dx * (1.0 - 1e-9)).ceil().max(1.0) as usize;
        for m in 0..k {
            let t = m as f64 / k as f64;
            push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), 0.0]);
        }
    }
    if !closed {
        let last = points[points.len() - 1];
        push([last[0], last[1], 0.0]);
    }
}

/// The outer box of a tank's wall band.
fn tank_outer(case: &Case, lo: &[f64], hi: &[f64], layers: Option<u32>, open_top: bool) -> (Vec<f64>, Vec<f64>) {
    let n = case.dim;
    let band = case.tank_layers(layers) as f64 * case.dx;
    let mut olo = lo.to_vec();
    let mut ohi = hi.to_vec();
    for a in 0..n {
        olo[a] -= band;
        if a + 1 < n || !open_top {
            ohi[a] += band;
        }
    }
    (olo, ohi)
}

fn volume(n: usize, lo: &[f64], hi: &[f64]) -> f64 {
    (0..n).map(|a| hi[a] - lo[a]).product()
}

impl Case {
    /// Upper estimate of the particle count, before building anything.
    pub fn estimate_particles(&self) -> f64 {
        let n = self.dim;
        let cell = self.dx.powi(n as i32);
        let mut v: f64 = self
            .fluid
            .iter()
            .map(|b| {
                let mut hi = b.hi.clone();
                hi[n - 1] += b.solitary.as_ref().map_or(0.0, |s| s.height);
                volume(n, &b.lo, &hi)
            })
            .sum();
        for w in &self.wall {
            v += match w {
                Wall::Box { lo, hi } | Wall::Piston { lo, hi, .. } => volume(n, lo, hi),
                Wall::Tank { lo, hi, layers, open_top } => {
                    let (olo, ohi) = tank_outer(self, lo, hi, *layers, *open_top);
                    volume(n, &olo, &ohi) - volume(n, lo, hi)
                }
                Wall::Terrain { layers, .. } => {
                    // Up to 3x deeper on steep slopes (see build_particles).
                    let d = &self.domain;
                    let mut v = 3.0 * self.tank_layers(*layers) as f64 * self.dx;
                    for a in 0..n - 1 {
                        v *= d.hi[a] - d.lo[a];
                    }
                    v
                }
                Wall::Line { points, closed } => {
                    let length: f64 = segments(points, *closed).map(|(a, b)| dist(a, b)).sum();
                    (length / self.dx + points.len() as f64) * cell
                }
                Wall::Stl { path, .. } => match super::stl::Mesh::load(path) {
                    Ok(m) => volume(3, &m.lo, &m.hi),
                    Err(_) => 0.0,
                },
                Wall::Polygon { points } => {
                    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
                    for p in points {
                        for a in 0..2 {
                            lo[a] = lo[a].min(p[a]);
                            hi[a] = hi[a].max(p[a]);
                        }
                    }
                    volume(2, &lo, &hi)
                }
            };
        }
        v / cell * 1.05 + 16.0
    }
}

/// Membership test of one wall's region.
type Region<'a> = Box<dyn Fn(&[f64; 3]) -> bool + 'a>;

/// Ground height under a point.
type Height<'a> = Box<dyn Fn(&[f64; 3]) -> f64 + 'a>;

/// Builds the case's particles, refusing more than `max_particles` with the
/// estimate in bytes (`bytes_per_particle` on the device) and the fix.
pub fn build_particles(case: &Case, max_particles: u64, bytes_per_particle: u64) -> Result<HostParticles> {
    Ok(build_with_pistons(case, max_particles, bytes_per_particle)?.0)
}

/// As `build_particles`, with the particle ids of each piston wall (in
/// wall order): its particles are built one after another.
pub fn build_with_pistons(
    case: &Case,
    max_particles: u64,
    bytes_per_particle: u64,
) -> Result<(HostParticles, Vec<std::ops::Range<u32>>)> {
    let estimate = case.estimate_particles();
    if estimate > max_particles as f64 {
        let dx = case.dx * (estimate / max_particles as f64).powf(1.0 / case.dim as f64) * 1.05;
        bail!(
            "the case needs about {:.3e} particles ({:.3e} bytes on the device at {bytes_per_particle} bytes each), \
             but this device holds at most {max_particles}: use a larger spacing (e.g. --set dx={dx:.3e}), \
             a smaller domain, or more ranks",
            estimate,
            estimate * bytes_per_particle as f64,
        );
    }
    let n = case.dim;
    let dx = case.dx;
    let rho0 = case.physics.rho0;
    let mass = (rho0 * dx.powi(n as i32)) as f32;
    // WCSPH starts from the Tait density of the hydrostatic pressure; the
    // incompressible schemes at rho0.
    let tait = case.wcsph().map(|_| case.c0().powi(2) * rho0 / GAMMA);
    let v = n - 1;
    let gv = -case.physics.gravity[v];
    let mut host = HostParticles::default();
    let mut pistons = Vec::new();
    let mut inside_wall: Vec<Region> = Vec::new();
    // Ground heights at a point's (x[, y]) (NaN: no data), one per terrain.
    let mut ground: Vec<(usize, Height)> = Vec::new();
    // Line and polygon walls clip the fluid instead: true where a fluid
    // point is kept.
    let mut clear_of_lines: Vec<Region> = Vec::new();
    for (wi, w) in case.wall.iter().enumerate() {
        match w {
            Wall::Box { lo, hi } => {
                lattice(n, lo, hi, dx, |p| host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall));
                inside_wall.push(Box::new(move |p| in_box(n, p, lo, hi)));
            }
            Wall::Piston { lo, hi, .. } => {
                let first = host.len() as u32;
                lattice(n, lo, hi, dx, |p| host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall));
                pistons.push(first..host.len() as u32);
                inside_wall.push(Box::new(move |p| in_box(n, p, lo, hi)));
            }
            Wall::Tank { lo, hi, layers, open_top } => {
                let (olo, ohi) = tank_outer(case, lo, hi, *layers, *open_top);
                lattice(n, &olo, &ohi, dx, |p| {
                    if !in_box(n, &p, lo, hi) {
                        host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall)
                    }
                });
                inside_wall.push(Box::new(move |p| in_box(n, p, &olo, &ohi) && !in_box(n, p, lo, hi)));
            }
            Wall::Line { points, closed } => {
                line_points(points, *closed, dx, |p| host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall));
                let closed = *closed;
                clear_of_lines.push(Box::new(move |p| {
                    segments(points, closed).all(|(a, b)| segment_distance(p, a, b) >= 0.5 * dx * (1.0 - 1e-9))
                        && (!closed || in_polygon(p, points))
                }));
            }
            Wall::Stl { path, layers } => {
                let mesh = super::stl::Mesh::load(path)?;
                let depth = case.tank_layers(*layers) as f64 * dx;
                lattice(n, &mesh.lo, &mesh.hi, dx, |p| {
                    if mesh.contains(p) && mesh.distance(p) < depth {
                        host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall)
                    }
                });
                clear_of_lines
                    .push(Box::new(move |p| !mesh.contains(*p) && mesh.distance(*p) >= 0.5 * dx * (1.0 - 1e-9)));
            }
            Wall::Polygon { points } => {
                let lo = &case.domain.lo;
                lattice(n, lo, &case.domain.hi, dx, |p| {
                    if on_or_in_polygon(&p, points, dx) {
                        host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall)
                    }
                });
                // Fluid blocks fill around polygons (a vessel's outline).
                clear_of_lines.push(Box::new(move |p| !on_or_in_polygon(p, points, dx)));
            }
            Wall::Terrain { profile, grid, layers } => {
                let height: Height = match (profile, grid) {
                    (Some(points), _) => Box::new(move |p| profile_height(points, p[0])),
                    (_, Some(path)) => {
                        let dem = Dem::load(path)?;
                        Box::new(move |p| dem.height(p[0], p[1]))
                    }
                    _ => bail!("a terrain wall needs a `profile` or a `grid`"),
                };
                // The band is `layers` thick across the ground, not just
                // downwards: on a slope s that is sqrt(1 + s^2) times deeper,
                // or steep banks would be too thin for the kernel's support.
                let depth = case.tank_layers(*layers) as f64 * dx;
                // Columns follow the ground: dx apart straight down from dx/2
                // under it, so the water above sits one spacing off every
                // wall particle (a lattice cut by a slope leaves gaps the
                // water settles into). The band is `layers` thick across the
                // ground, not just downwards: on a slope s that is
                // sqrt(1 + s^2) times deeper, or steep banks would be too thin
                // for the kernel's support.
                let (lo, hi) = (&case.domain.lo, &case.domain.hi);
                let mut floor = hi.clone();
                floor[v] = lo[v] + dx;
                let mut cut = None;
                lattice(n, lo, &floor, dx, |mut p| {
                    let z = height(&p);
                    if z.is_nan() {
                        return;
                    }
                    let mut slope2 = 0.0;
                    for a in 0..v {
                        let (mut lo, mut hi) = (p, p);
                        lo[a] -= 0.5 * dx;
                        hi[a] += 0.5 * dx;
                        slope2 += ((height(&hi) - height(&lo)) / dx).powi(2);
                    }
                    let count = (depth * (1.0 + slope2).sqrt() / dx - 1e-9).ceil() as usize;
                    for k in 0..count {
                        p[v] = z - (k as f64 + 0.5) * dx;
                        // The domain's lattice may end on its upper faces.
                        if in_box(n, &p, lo, hi) {
                            host.push(p, [0.0; 3], rho0 as f32, mass, Kind::Wall)
                        } else if p[v] <= lo[v] {
                            cut.get_or_insert(p[v]);
                        }
                    }
                });
                // Water leaks through a band thinner than the kernel support.
                if let Some(z) = cut {
                    bail!(
                        "the domain's lower face (domain.lo[{v}] = {}) cuts the wall layers under `wall[{wi}]`'s \
                         terrain (a layer at {z:.4} m): lower domain.lo[{v}] below {:.4}",
                        lo[v],
                        z - 0.5 * dx
                    );
                }
                ground.push((wi, height));
            }
        }
    }
    let g = case.g();
    for (k, block) in case.fluid.iter().enumerate() {
        let mut overlap = None;
        let mut no_data = None;
        let depth = block.hi[v] - block.lo[v];
        let surface = |p: &[f64; 3]| block.hi[v] + block.solitary.as_ref().map_or(0.0, |s| s.eta(p[0], depth));
        // One fluid particle at p standing for `volume` lattice cells.
        let mut place = |p: [f64; 3], volume: f64| {
            if !clear_of_lines.iter().all(|clear| clear(&p)) {
                return;
            }
            if let Some(w) = inside_wall.iter().position(|inside| inside(&p)) {
                overlap.get_or_insert((w, p));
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
        if let Some((w, p)) = overlap {
            bail!(
                "`fluid[{k}]` overlaps `wall[{w}]` (fluid particle at {:?} lies inside the wall): \
                 shrink the fluid block or move the wall",
                &p[..n]
            );
        }
    }
    Ok((host, pistons))
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn polygon_even_odd() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(in_polygon(&[0.5, 0.5, 0.0], &sq));
        assert!(!in_polygon(&[1.5, 0.5, 0.0], &sq));
        let tri = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]];
        assert!(in_polygon(&[0.4, 0.4, 0.0], &tri));
        assert!(!in_polygon(&[1.5, 1.5, 0.0], &tri));
    }
}
