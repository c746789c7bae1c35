//! Pressure points, water-level gauges, runup and fronts against an f64 twin
//! (brute-force neighbours), on a water layer with a wavy surface over a
//! wall.
use wgsph::case::{parse, Case};
use wgsph::particles::{HostParticles, Kind};
use wgsph::sph::{wendland, Probes, SphState};
use wgsph::Dim;

use crate::common::{gpu, Rng};

fn surface(x: f64, y: f64) -> f64 {
    0.2 + 0.05 * (12.0 * x).sin() + 0.02 * (9.0 * y).cos()
}

/// A level gauge's reading (brute force, f64) at horizontal position `at`
/// from `bottom`: the first sample above it, in dx/4 steps, where
/// sum m W / rho0 drops below 1/2 from at least 1/2, interpolated linearly
/// between the two; also the fraction at the bottom.
fn twin_level(dim: Dim, host: &HostParticles, h: f64, dx: f64, at: [f64; 2], bottom: f64) -> (f64, f64) {
    let v = dim.n() - 1;
    let step = 0.25 * dx;
    let fraction = |z: f64| {
        let mut q = [at[0], at[1], 0.0];
        q[v] = bottom + z;
        let dist = |p: &[f64; 3]| (0..dim.n()).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>().sqrt();
        // Rest volumes m / rho0.
        (0..host.len()).map(|j| wendland(dim, dist(&host.pos[j]), h) * host.mass[j] as f64 / 1000.0).sum::<f64>()
    };
    let s = (1..).find(|&s| fraction(s as f64 * step) < 0.5 && fraction((s - 1) as f64 * step) >= 0.5).unwrap() as f64;
    let (inside, outside) = (fraction((s - 1.0) * step), fraction(s * step));
    ((s - 1.0 + (inside - 0.5) / (inside - outside)) * step, fraction(0.0))
}

#[test]
fn probes_match_the_twin() {
    let mut rng = Rng::fresh("probes");
    for dim in [Dim::Two, Dim::Three] {
        let d = dim.n();
        let dx = 0.02;
        let (lo, hi, n) = match dim {
            Dim::Two => ("[0.0, -0.1]", "[0.6, 0.5]", [30usize, 20, 1]),
            Dim::Three => ("[0.0, 0.0, -0.1]", "[0.3, 0.3, 0.5]", [15, 15, 20]),
        };
        let mut probes = String::new();
        let mut at = Vec::new();
        for k in 0..6 {
            let x = rng.range(0.05, 0.25);
            let y = rng.range(0.05, 0.25);
            let z = rng.range(0.0, 0.25);
            let (pa, la) = if d == 2 {
                (format!("[{x}, {z}]"), format!("[{x}]"))
            } else {
                (format!("[{x}, {y}, {z}]"), format!("[{x}, {y}]"))
            };
            probes.push_str(&format!("[[probe]]\ntype = \"pressure\"\nname = \"p{k}\"\nat = {pa}\n"));
            // Every other gauge's bottom lies under the wall layers, in empty ground.
            let bottom = if k % 2 == 1 { -0.1 } else { 0.0 };
            probes.push_str(&format!("[[probe]]\ntype = \"level\"\nname = \"h{k}\"\nat = {la}\nbottom = {bottom}\n"));
            at.push((x, y, z));
        }
        // Runup over a strip of the surface, and over a region with no water.
        let (rlo, rhi, dry_lo, dry_hi) = if d == 2 {
            ("[0.1]", "[0.17]", "[0.7]", "[0.8]")
        } else {
            ("[0.1, 0.05]", "[0.17, 0.2]", "[0.7, 0.0]", "[0.8, 0.1]")
        };
        probes.push_str(&format!("[[probe]]\ntype = \"runup\"\nname = \"r\"\nlo = {rlo}\nhi = {rhi}\n"));
        probes.push_str(&format!("[[probe]]\ntype = \"runup\"\nname = \"dry\"\nlo = {dry_lo}\nhi = {dry_hi}\n"));
        for toward in ["-x", "+x"] {
            probes.push_str(&format!(
                "[[probe]]\ntype = \"front\"\nname = \"f{toward}\"\nlo = {rlo}\nhi = {rhi}\ntoward = \"{toward}\"\n"
            ));
        }
        // A velocity component at each pressure point, and a discharge.
        for (k, &(x, y, z)) in at.iter().enumerate() {
            let pa = if d == 2 { format!("[{x}, {z}]") } else { format!("[{x}, {y}, {z}]") };
            probes.push_str(&format!("[[probe]]\ntype = \"velocity\"\nname = \"u{k}\"\nat = {pa}\naxis = {}\n", k % d));
        }
        let span = if d == 3 { "lo = 0.05\nhi = 0.25\n" } else { "" };
        probes.push_str(&format!("[[probe]]\ntype = \"discharge\"\nname = \"q\"\nx = 0.15\n{span}"));
        let text = format!(
            "dim = {d}\ndx = {dx}\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
             gravity = {}\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\nlo = {lo}\nhi = {hi}\n{probes}",
            if d == 2 { "[0.0, -9.81]" } else { "[0.0, 0.0, -9.81]" }
        );
        let c: Case = parse(&text, &[]).unwrap();
        c.validate().unwrap();
        let mut host = HostParticles::default();
        let v = d - 1;
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    let idx = [i, j, k];
                    let mut p = [0.0; 3];
                    for a in 0..d {
                        p[a] = (idx[a] as f64 + 0.5) * dx + if a == v { -0.06 } else { 0.0 };
                    }
                    let kind = if p[v] < 0.0 { Kind::Wall } else { Kind::Fluid };
                    if kind == Kind::Fluid {
                        if p[v] > surface(p[0], if d == 3 { p[1] } else { 0.0 }) {
                            continue;
                        }
                        for x in p.iter_mut().take(d) {
                            *x += rng.range(-0.1, 0.1) * dx;
                        }
                    }
                    let mass = (1000.0 * dx.powi(d as i32)) as f32;
                    let u = [0, 1, 2].map(|a| if a < d { rng.range(-1.0, 1.0) as f32 } else { 0.0 });
                    host.push(p, u, rng.range(990.0, 1010.0) as f32, mass, kind);
                    *host.pressure.last_mut().unwrap() = rng.range(0.0, 3000.0) as f32;
                }
            }
        }
        // Over the runup strip's highest water, a wall particle one spacing
        // up (wet: the runup's top) and one 3.5 spacings up with a lone drop
        // a spacing over it, 4.5 spacings (past 2h) over the water (wet by a
        // lone particle only: not it).
        let (rlo, rhi) = if d == 2 { ([0.1, 0.0], [0.17, 0.0]) } else { ([0.1, 0.05], [0.17, 0.2]) };
        let in_strip = |p: &[f64; 3]| (0..v).all(|a| p[a] >= rlo[a] && p[a] <= rhi[a]);
        let top = (0..host.len())
            .filter(|&j| host.kind[j] == Kind::Fluid as u32 && in_strip(&host.pos[j]))
            .max_by(|&a, &b| host.pos[a][v].total_cmp(&host.pos[b][v]))
            .unwrap();
        for up in [1.0, 3.5] {
            let mut p = host.pos[top];
            p[v] += up * dx;
            host.push(p, [0.0; 3], 1000.0, (1000.0 * dx.powi(d as i32)) as f32, Kind::Wall);
        }
        let mut drop = host.pos[top];
        drop[v] += 4.5 * dx;
        host.push(drop, [0.0; 3], 1000.0, (1000.0 * dx.powi(d as i32)) as f32, Kind::Fluid);
        let state = SphState::new(gpu(), &c, &host).unwrap();
        let probes = Probes::new(gpu(), &c, &state).unwrap();
        let got = probes.sample(gpu(), &state).unwrap();
        let h = c.h();
        let dist = |p: &[f64; 3], q: &[f64; 3]| (0..d).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>().sqrt();
        let weight = |q: &[f64; 3], j: usize| {
            wendland(dim, dist(q, &host.pos[j]), h) * host.mass[j] as f64 / host.density[j] as f64
        };
        for (k, &(x, y, z)) in at.iter().enumerate() {
            let q = if d == 2 { [x, z, 0.0] } else { [x, y, z] };
            let (mut num, mut den) = (0.0, 0.0);
            for j in (0..host.len()).filter(|&j| host.kind[j] == Kind::Fluid as u32) {
                let w = weight(&q, j);
                num += host.pressure[j] as f64 * w;
                den += w;
            }
            let want = if den > 0.0 { num / den } else { 0.0 };
            assert!(
                (got[2 * k] as f64 - want).abs() < 1e-3 * want.abs() + 1e-2,
                "{dim:?} p{k}: {} vs {want}",
                got[2 * k]
            );
            let bottom = if k % 2 == 1 { -0.1 } else { 0.0 };
            let (want, fraction) = twin_level(dim, &host, h, dx, [x, y], bottom);
            assert!(k % 2 == 0 || fraction < 0.5, "h{k}: the bottom is not in empty ground");
            // The interpolated crossing is continuous where f32 rounding
            // moves the sample it starts from.
            let err = got[2 * k + 1] as f64 - want;
            assert!(err.abs() <= 2e-3 * dx, "{dim:?} h{k}: {} vs {want}", got[2 * k + 1]);
            // The lattice was cut at surface(x, 0) in 2D (no y there).
            let exact = surface(x, if d == 3 { y } else { 0.0 });
            assert!(
                (bottom + got[2 * k + 1] as f64 - exact).abs() < 1.5 * dx,
                "{dim:?} h{k}: {} vs surface {exact}",
                got[2 * k + 1]
            );
        }
        let host = &host;
        let of_kind = |kind: Kind| {
            (0..host.len()).filter(|&j| host.kind[j] == kind as u32 && in_strip(&host.pos[j])).collect::<Vec<_>>()
        };
        let inside = of_kind(Kind::Fluid);
        // The ground (dx/2 up) of the highest wall particle with water within
        // 1.2 dx that has other water within the support 2h.
        let fluid: Vec<usize> = (0..host.len()).filter(|&j| host.kind[j] == Kind::Fluid as u32).collect();
        let not_alone = |j: usize| fluid.iter().any(|&k| k != j && dist(&host.pos[k], &host.pos[j]) < 2.0 * h);
        let wet = |w: usize| fluid.iter().any(|&j| dist(&host.pos[w], &host.pos[j]) < 1.2 * dx && not_alone(j));
        let want = of_kind(Kind::Wall).into_iter().filter(|&w| wet(w)).map(|w| host.pos[w][v]).fold(f64::MIN, f64::max)
            + 0.5 * dx;
        let r = got[2 * at.len()] as f64;
        assert!((r - want).abs() < 1e-5, "{dim:?} runup: {r} vs {want}");
        assert!((want - (host.pos[top][v] + 1.5 * dx)).abs() < 1e-9, "{dim:?}: the wet wall over the water is the top");
        assert!(got[2 * at.len() + 1].is_nan(), "{dim:?}: a dry region reads {}", got[2 * at.len() + 1]);
        let xs = inside.iter().map(|&j| host.pos[j][0]);
        let (west, east) = (xs.clone().fold(f64::MAX, f64::min), xs.fold(f64::MIN, f64::max));
        let (fw, fe) = (got[2 * at.len() + 2] as f64, got[2 * at.len() + 3] as f64);
        assert!((fw - west).abs() < 1e-5 && (fe - east).abs() < 1e-5, "{dim:?} fronts {fw}, {fe} vs {west}, {east}");
        let base = 2 * at.len() + 4;
        for (k, &(x, y, z)) in at.iter().enumerate() {
            let q = if d == 2 { [x, z, 0.0] } else { [x, y, z] };
            let (mut num, mut den) = (0.0, 0.0);
            for j in (0..host.len()).filter(|&j| host.kind[j] == Kind::Fluid as u32) {
                let w = weight(&q, j);
                num += host.vel[j][k % d] as f64 * w;
                den += w;
            }
            let want = if den > 0.0 { num / den } else { 0.0 };
            let u = got[base + k] as f64;
            assert!((u - want).abs() < 1e-4 * (1.0 + want.abs()), "{dim:?} u{k}: {u} vs {want}");
        }
        let want: f64 = (0..host.len())
            .filter(|&j| host.kind[j] == Kind::Fluid as u32 && (host.pos[j][0] - 0.15).abs() < 0.5 * dx)
            .filter(|&j| d == 2 || (host.pos[j][1] >= 0.05 && host.pos[j][1] <= 0.25))
            .map(|j| host.mass[j] as f64 / host.density[j] as f64 * host.vel[j][0] as f64)
            .sum::<f64>()
            / dx;
        let q = got[base + at.len()] as f64;
        let scale: f64 = (0..host.len()).map(|j| host.mass[j] as f64 / host.density[j] as f64).sum::<f64>() / dx;
        assert!((q - want).abs() < 1e-5 * scale, "{dim:?} discharge: {q} vs {want}");
    }
}

/// A gauge in a column of water 6 m deep at dx = 0.02 (1 200 samples, past
/// the first window of runs the kernel scans) reads the twin's level.
#[test]
fn a_level_gauge_reads_a_deep_column() {
    let (dx, depth) = (0.02, 6.0);
    let text = format!(
        "dim = 2\ndx = {dx}\n[domain]\nlo = [0.0, -0.1]\nhi = [0.2, 6.5]\n[physics]\nrho0 = 1000.0\n\
         nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\n\
         lo = [0.0, 0.0]\nhi = [0.2, {depth}]\n[[probe]]\ntype = \"level\"\nname = \"h\"\nat = [0.1]\n"
    );
    let c: Case = parse(&text, &[]).unwrap();
    c.validate().unwrap();
    let mut host = HostParticles::default();
    let mass = (1000.0 * dx * dx) as f32;
    for i in 0..10 {
        for j in -3..(depth / dx) as i32 {
            let kind = if j < 0 { Kind::Wall } else { Kind::Fluid };
            host.push([(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx, 0.0], [0.0; 3], 1000.0, mass, kind);
        }
    }
    let state = SphState::new(gpu(), &c, &host).unwrap();
    let got = Probes::new(gpu(), &c, &state).unwrap().sample(gpu(), &state).unwrap()[0] as f64;
    let (want, _) = twin_level(Dim::Two, &host, c.h(), dx, [0.1, 0.0], 0.0);
    assert!((got - want).abs() <= 2e-3 * dx, "level {got} vs twin {want}");
    assert!((got - depth).abs() < dx, "level {got} in a column {depth} m deep");
}
