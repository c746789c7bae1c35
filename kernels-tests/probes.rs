//! Pressure points, water-level gauges, runup and fronts against an f64 twin
//! (brute-force neighbours), on a water layer with a wavy surface over a
//! wall.
use wgsph::case::{parse, Case};
use wgsph::particles::{HostParticles, Kind};
use wgsph::run::sites;
use wgsph::sph::{wendland, Probes, SphState};
use wgsph::Dim;

use crate::common::{gpu, Rng};

fn surface(x: f64, y: f64) -> f64 {
    0.2 + 0.05 * (12.0 * x).sin() + 0.02 * (9.0 * y).cos()
}

/// A level gauge's reading (brute force, f64) at horizontal position `at`
/// from `bottom`: the first sample above it, in dx/4 steps, where the
/// water's share (f_fluid + f_ground) / max(1 - f_beside, 1/4) drops below
/// 1/2 from at least 1/2, interpolated linearly between the two; f = sum
/// m W / rho0, ground the wall particles at most dx/2 above the top of the
/// nearest static wall column within dx of the gauge (`moving` walls left
/// out; `bottom` where there is none), beside the other walls. Also the
/// share at the bottom.
fn twin_level(
    dim: Dim,
    host: &HostParticles,
    (h, dx): (f64, f64),
    at: [f64; 2],
    bottom: f64,
    moving: &dyn Fn(usize) -> bool,
) -> (f64, f64) {
    let v = dim.n() - 1;
    let step = 0.25 * dx;
    let across = |p: &[f64; 3]| (0..v).map(|a| (p[a] - at[a]).powi(2)).sum::<f64>().sqrt();
    let statics: Vec<usize> = (0..host.len())
        .filter(|&j| host.kind[j] == Kind::Wall as u32 && !moving(j) && across(&host.pos[j]) < dx)
        .collect();
    let nearest = statics.iter().map(|&j| across(&host.pos[j])).fold(f64::MAX, f64::min);
    let top = statics
        .iter()
        .filter(|&&j| across(&host.pos[j]) <= nearest + 0.01 * dx)
        .map(|&j| host.pos[j][v])
        .reduce(f64::max)
        .unwrap_or(bottom);
    let ground = top + 0.5 * dx;
    let share = |z: f64| {
        let mut q = [at[0], at[1], 0.0];
        q[v] = bottom + z;
        let dist = |p: &[f64; 3]| (0..dim.n()).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>().sqrt();
        let (mut water, mut beside) = (0.0, 0.0);
        for j in 0..host.len() {
            // Rest volumes m / rho0.
            let f = wendland(dim, dist(&host.pos[j]), h) * host.mass[j] as f64 / 1000.0;
            if host.kind[j] == Kind::Wall as u32 && host.pos[j][v] > ground {
                beside += f;
            } else {
                water += f;
            }
        }
        water / (1.0 - beside).max(0.25)
    };
    let s = (1..).find(|&s| share(s as f64 * step) < 0.5 && share((s - 1) as f64 * step) >= 0.5).unwrap() as f64;
    let (inside, outside) = (share((s - 1.0) * step), share(s * step));
    ((s - 1.0 + (inside - 0.5) / (inside - outside)) * step, share(0.0))
}

/// The kernel's probes on `host`, grounds found by `run::sites` with the
/// particles of ids `moving` as moving walls.
fn sampled(c: &Case, host: &HostParticles, moving: &[std::ops::Range<u32>]) -> Vec<f32> {
    let state = SphState::new(gpu(), c, host).unwrap();
    let grounds = sites::grounds(&sites::sites(c, host, moving));
    Probes::new(gpu(), c, &state, &grounds).unwrap().sample(gpu(), &state).unwrap()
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
        // At the runup strip's highest water: a wall particle half a spacing
        // under it (wet: the runup's top), one a spacing beside it (water
        // level with it, not on it: dry), one 3.5 spacings up with a lone
        // drop a spacing over it (wet by a lone particle only: dry), one 6.5
        // up with a pair of drops over it (not alone, but cut off from the
        // water: dry).
        let (rlo, rhi) = if d == 2 { ([0.1, 0.0], [0.17, 0.0]) } else { ([0.1, 0.05], [0.17, 0.2]) };
        let in_strip = |p: &[f64; 3]| (0..v).all(|a| p[a] >= rlo[a] && p[a] <= rhi[a]);
        let top = (0..host.len())
            .filter(|&j| host.kind[j] == Kind::Fluid as u32 && in_strip(&host.pos[j]))
            .max_by(|&a, &b| host.pos[a][v].total_cmp(&host.pos[b][v]))
            .unwrap();
        let mass = (1000.0 * dx.powi(d as i32)) as f32;
        let mut put = |across: f64, up: f64, kind: Kind| {
            let mut p = host.pos[top];
            p[0] += across * dx;
            p[v] += up * dx;
            host.push(p, [0.0; 3], 1000.0, mass, kind);
        };
        for (across, up) in [(0.0, -0.5), (1.0, 0.0), (0.0, 3.5), (0.0, 6.5)] {
            put(across, up, Kind::Wall);
        }
        for (across, up) in [(0.0, 4.5), (0.0, 7.5), (1.0, 7.5)] {
            put(across, up, Kind::Fluid);
        }
        let got = sampled(&c, &host, &[]);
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
            let (want, fraction) = twin_level(dim, &host, (h, dx), [x, y], bottom, &|_| false);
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
        // 1.2 dx, dx/4 or more above it, that has other water within the
        // support 2h and is joined to the strip's lowest water (within 2h of
        // its height) through the strip's water, 2h a step.
        let fluid: Vec<usize> = (0..host.len()).filter(|&j| host.kind[j] == Kind::Fluid as u32).collect();
        let not_alone = |j: usize| fluid.iter().any(|&k| k != j && dist(&host.pos[k], &host.pos[j]) < 2.0 * h);
        let low = inside.iter().map(|&j| host.pos[j][v]).fold(f64::MAX, f64::min);
        let mut joined: Vec<bool> = inside.iter().map(|&j| host.pos[j][v] < low + 2.0 * h).collect();
        let mut grew = true;
        while grew {
            grew = false;
            for a in 0..inside.len() {
                if !joined[a]
                    && (0..inside.len())
                        .any(|b| joined[b] && dist(&host.pos[inside[a]], &host.pos[inside[b]]) < 2.0 * h)
                {
                    (joined[a], grew) = (true, true);
                }
            }
        }
        let wet = |w: usize| {
            inside.iter().zip(&joined).any(|(&j, &on)| {
                on && dist(&host.pos[w], &host.pos[j]) < 1.2 * dx
                    && host.pos[j][v] - host.pos[w][v] >= 0.25 * dx
                    && not_alone(j)
            })
        };
        let want = of_kind(Kind::Wall).into_iter().filter(|&w| wet(w)).map(|w| host.pos[w][v]).fold(f64::MIN, f64::max)
            + 0.5 * dx;
        let r = got[2 * at.len()] as f64;
        assert!((r - want).abs() < 1e-5, "{dim:?} runup: {r} vs {want}");
        assert!(want < host.pos[top][v] + 0.5 * dx, "{dim:?}: a wall particle over the water or beside it is wet");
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
    let got = sampled(&c, &host, &[])[0] as f64;
    let (want, _) = twin_level(Dim::Two, &host, (c.h(), dx), [0.1, 0.0], 0.0, &|_| false);
    assert!((got - want).abs() <= 2e-3 * dx, "level {got} vs twin {want}");
    assert!((got - depth).abs() < dx, "level {got} in a column {depth} m deep");
}

/// Water 0.2 m deep between a paddle (moving wall particles standing in it,
/// 0.10..0.16) and a static wall (0.3..0.4, both 0.3 m tall over three bed
/// layers). Gauges 0.25 to 2 dx off either face read the water's surface
/// as the twin does (counting the walls' particles as water read up to
/// 0.62 dx high); one inside the paddle reads no water (its ground, not the
/// paddle's top), one inside the static wall that wall's top.
#[test]
fn level_gauges_beside_walls_read_the_water() {
    let (dx, depth, paddle, face) = (0.02, 0.2, (0.1, 0.16), 0.3);
    let offs = [0.25, 0.5, 1.0, 2.0];
    let mut gauges: Vec<f64> = offs.iter().map(|s| face - s * dx).collect();
    gauges.extend(offs.iter().map(|s| paddle.1 + s * dx));
    gauges.extend([0.5 * (paddle.0 + paddle.1), face + 0.03]);
    let mut probes = String::new();
    for (k, x) in gauges.iter().enumerate() {
        probes.push_str(&format!("[[probe]]\ntype = \"level\"\nname = \"h{k}\"\nat = [{x}]\n"));
    }
    let text = format!(
        "dim = 2\ndx = {dx}\n[domain]\nlo = [0.0, -0.1]\nhi = [0.4, 0.5]\n[physics]\nrho0 = 1000.0\n\
         nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n[[fluid]]\n\
         lo = [0.0, 0.0]\nhi = [{face}, {depth}]\n{probes}"
    );
    let c: Case = parse(&text, &[]).unwrap();
    c.validate().unwrap();
    let mut host = HostParticles::default();
    let mass = (1000.0 * dx * dx) as f32;
    let in_paddle = |x: f64| x > paddle.0 && x < paddle.1;
    // The paddle's particles last: one run of ids, as the case builder gives.
    for up in [false, true] {
        for i in 0..20 {
            let x = (i as f64 + 0.5) * dx;
            let top = if x > face || in_paddle(x) { 0.3 } else { depth };
            for j in -3..(top / dx).round() as i32 {
                let kind = if j < 0 || x > face || in_paddle(x) { Kind::Wall } else { Kind::Fluid };
                if up == (j >= 0 && in_paddle(x)) {
                    host.push([x, (j as f64 + 0.5) * dx, 0.0], [0.0; 3], 1000.0, mass, kind);
                }
            }
        }
    }
    let paddle_ids = (0..host.len()).filter(|&j| in_paddle(host.pos[j][0]) && host.pos[j][1] > 0.0);
    let ids = paddle_ids.map(|j| host.id[j]).min().unwrap()..host.len() as u32;
    let got = sampled(&c, &host, std::slice::from_ref(&ids));
    let is_moving = |j: usize| ids.contains(&host.id[j]);
    for (k, &x) in gauges.iter().enumerate() {
        let (want, _) = twin_level(Dim::Two, &host, (c.h(), dx), [x, 0.0], 0.0, &is_moving);
        let level = got[k] as f64;
        assert!((level - want).abs() <= 2e-3 * dx, "gauge at {x}: {level} vs twin {want}");
        if k < 2 * offs.len() {
            assert!((level - depth).abs() < 0.25 * dx, "gauge at {x} beside a wall reads {level}");
        }
    }
    let (in_paddle, in_wall) = (got[2 * offs.len()] as f64, got[2 * offs.len() + 1] as f64);
    assert!(in_paddle < 1.5 * dx, "a gauge under the paddle reads {in_paddle}");
    assert!((in_wall - 0.3).abs() < 0.5 * dx, "inside the static wall: {in_wall}");
}
