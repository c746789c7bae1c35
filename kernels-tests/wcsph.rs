//! The WCSPH kernels (Adami wall pressure, rates, the wall function) against
//! an f64 twin that finds neighbours by brute force, on a jittered, moving,
//! compressed block of fluid over a wall.
use wgsph::case::{parse, Case, GAMMA};
use wgsph::grid::Neighbours;
use wgsph::particles::{HostParticles, Kind};
use wgsph::sph::wcsph::Wcsph;
use wgsph::sph::{wendland, wendland_grad, SphState};
use wgsph::Dim;

use crate::common::{gpu, Rng, STRATEGIES};

/// `friction`: the wall function's roughness, if any.
fn case(dim: Dim, nu: f64, friction: Option<f64>) -> Case {
    let (lo, hi, g) = match dim {
        Dim::Two => ("[-0.1, -0.1]", "[0.4, 0.4]", "[0.0, -9.81]"),
        Dim::Three => ("[-0.1, -0.1, -0.1]", "[0.3, 0.3, 0.3]", "[0.0, 0.0, -9.81]"),
    };
    let wall = friction.map(|ks| format!("wall_friction = {{ roughness = {ks} }}\n")).unwrap_or_default();
    let text = format!(
        "dim = {}\ndx = 0.02\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = {nu}\ngravity = {g}\n{wall}\
         [scheme]\ntype = \"wcsph\"\nc0 = 20.0\nalpha = 0.05\n[time]\nend = 1.0\n[[fluid]]\nlo = {lo}\nhi = {hi}\n",
        dim.n()
    );
    let c: Case = parse(&text, &[]).unwrap();
    c.validate().unwrap();
    c
}

/// Fluid block on a jittered lattice over a three-layer wall slab.
fn particles(rng: &mut Rng, dim: Dim, c: &Case) -> HostParticles {
    let d = dim.n();
    let dx = c.dx;
    let n = if d == 2 { [14, 10, 1] } else { [8, 8, 6] };
    let b = c.c0().powi(2) * 1000.0 / GAMMA;
    let mut host = HostParticles::default();
    let mass = (1000.0 * dx.powi(d as i32)) as f32;
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let idx = [i, j, k];
                let mut p = [0.0; 3];
                let mut v = [0.0f32; 3];
                for a in 0..d {
                    p[a] = (idx[a] as f64 + 0.5) * dx;
                    v[a] = rng.range(-0.5, 0.5) as f32;
                }
                let wall = idx[d - 1] < 3;
                if wall {
                    host.push(p, [0.0; 3], 1000.0, mass, Kind::Wall);
                } else {
                    for x in p.iter_mut().take(d) {
                        *x += rng.range(-0.15, 0.15) * dx;
                    }
                    let rho = rng.range(995.0, 1010.0);
                    host.push(p, v, rho as f32, mass, Kind::Fluid);
                    *host.pressure.last_mut().unwrap() = (b * ((rho / 1000.0).powi(7) - 1.0)) as f32;
                }
            }
        }
    }
    host
}

type WallNeighbour = (Vec<f64>, f64, Vec<f64>, f64);

/// The log-law wall function (`shaders/shared/wall_function.wgsl`) from its
/// definition: u* of the viscous sublayer or of the log law at the particle's
/// distance from the wall, acting on the first layer against the slip.
/// `walls`: each wall neighbour's m grad W, W, velocity and distance.
fn wall_friction(walls: &[WallNeighbour], v_i: &[f64], dx: f64, ks: f64, nu: f64) -> Vec<f64> {
    let d = v_i.len();
    let (mut grad, mut wv, mut w, mut r) = (vec![0.0; d], vec![0.0; d], 0.0, f64::INFINITY);
    for (m_grad, wij, v_w, r_w) in walls {
        for a in 0..d {
            grad[a] += m_grad[a];
            wv[a] += wij * v_w[a];
        }
        w += wij;
        r = r.min(*r_w);
    }
    let fade = ((1.75 * dx - r) / (0.5 * dx)).clamp(0.0, 1.0);
    let gl = grad.iter().map(|x| x * x).sum::<f64>().sqrt();
    if w == 0.0 || fade == 0.0 {
        return vec![0.0; d];
    }
    let v: Vec<f64> = (0..d).map(|a| v_i[a] - wv[a] / w).collect();
    let vn: f64 = (0..d).map(|a| v[a] * grad[a] / gl).sum();
    let vt: Vec<f64> = (0..d).map(|a| v[a] - vn * grad[a] / gl).collect();
    let u = vt.iter().map(|x| x * x).sum::<f64>().sqrt();
    let y = (r - 0.5 * dx).max(0.25 * dx);
    let mut us = (nu * u / y).sqrt();
    if y * us / nu >= 11.0 {
        // Solve u/u* = ln(y u* / (nu + 0.3 ks u*)) / 0.41 + 5.2 by bisection.
        let law = |us: f64| (y * us / (nu + 0.3 * ks * us)).max(1.0).ln() / 0.41 + 5.2 - u / us;
        let (mut lo, mut hi) = (1e-9, u);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if law(mid) > 0.0 {
                hi = mid
            } else {
                lo = mid
            }
        }
        us = 0.5 * (lo + hi);
    }
    vt.iter().map(|x| -fade * us * us / (dx * u) * x).collect()
}

#[test]
fn wall_pressure_and_rates_match_the_twin() {
    let mut rng = Rng::fresh("wcsph");
    for dim in [Dim::Two, Dim::Three] {
        let c = case(dim, 0.001, None);
        let mut host = particles(&mut rng, dim, &c);
        // A row of walls leading away from the block at its mid height: the
        // nearer ones reach fluid through some strips only, the farther
        // none (the lists skip the strips whose cells hold no fluid).
        let n0 = if dim == Dim::Two { 14.0 } else { 8.0 };
        for k in 0..6 {
            let p = [(n0 + k as f64 + 0.5) * c.dx, 0.07, 0.07];
            host.push(p, [0.0; 3], 1000.0, host.mass[0], Kind::Wall);
        }
        let under = |neighbours: Neighbours| {
            let mut state = SphState::new(gpu(), &c, &host).unwrap();
            state.neighbours = neighbours;
            let scheme = Wcsph::new(gpu(), &c, &state).unwrap();
            let rates = scheme.rates_now(gpu(), &mut state).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let p = state.set.download(gpu()).unwrap();
            let all = [bits(&rates.acc), bits(&rates.drho), bits(&rates.dt_bound), bits(&p.pressure)].concat();
            (rates, p, all)
        };
        // Every strategy visits the same pairs in the same order.
        let [(rates, p, cells), (_, _, lists)] = STRATEGIES.map(under);
        assert!(cells == lists, "{dim:?}: the neighbour lists' rates differ from the cells' in their bits");
        let (d, w) = (dim.n(), dim.vec_words() as usize);
        let h = c.h();
        let (c0, rho0, nu, alpha, delta) =
            (c.c0(), 1000.0, c.physics.nu, c.wcsph().unwrap().alpha, c.wcsph().unwrap().delta);
        let g = &c.physics.gravity;
        let eta2 = 0.01 * h * h;
        let r_of = |i: usize, j: usize| -> Vec<f64> { (0..d).map(|a| p.pos[i][a] - p.pos[j][a]).collect() };
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let b_tait = c0 * c0 * rho0 / GAMMA;
        let fluid = |j: usize| p.kind[j] == Kind::Fluid as u32;
        let mut walls_checked = 0;
        for i in 0..p.len() {
            if fluid(i) {
                continue;
            }
            // Adami: p_w = (sum p_f W + g . sum rho_f r_wf W) / sum W.
            let (mut num, mut den) = (0.0, 0.0);
            for j in (0..p.len()).filter(|&j| fluid(j)) {
                let r = r_of(i, j);
                let wv = wendland(dim, dot(&r, &r).sqrt(), h);
                num += (p.pressure[j] as f64 + p.density[j] as f64 * dot(g, &r)) * wv;
                den += wv;
            }
            let want = if den > 0.0 { num / den } else { 0.0 };
            let scale = 1000.0 * 9.81 * 0.1 + want.abs();
            assert!(
                (p.pressure[i] as f64 - want).abs() < 1e-4 * scale,
                "{dim:?} wall {i}: {} vs {want}",
                p.pressure[i]
            );
            let rho_w = rho0 * (want / b_tait + 1.0).max(1e-3).powf(1.0 / GAMMA);
            assert!((p.density[i] as f64 - rho_w).abs() < 1e-3, "{dim:?} wall {i} density");
            walls_checked += usize::from(den > 0.0);
        }
        assert!(walls_checked > 10);
        for i in (0..p.len()).filter(|&i| fluid(i)) {
            let (rho_i, p_i) = (p.density[i] as f64, p.pressure[i] as f64);
            let v_i: Vec<f64> = (0..d).map(|a| p.vel[i][a] as f64).collect();
            let mut acc: Vec<f64> = g.clone();
            let mut scale = vec![9.81; d];
            let (mut dr, mut dr_scale) = (0.0, 0.0);
            for j in 0..p.len() {
                let r = r_of(i, j);
                let r2 = dot(&r, &r);
                if j == i || r2 >= 4.0 * h * h {
                    continue;
                }
                let f = wendland_grad(dim, r2.sqrt(), h);
                let (m, rho_j) = (p.mass[j] as f64, p.density[j] as f64);
                let v_ij: Vec<f64> = (0..d).map(|a| v_i[a] - p.vel[j][a] as f64).collect();
                let pres = -m * (p_i / (rho_i * rho_i) + p.pressure[j] as f64 / (rho_j * rho_j)) * f;
                let visc = m * (rho_i + rho_j) * nu * f * r2 / (rho_i * rho_j * (r2 + eta2));
                let vr = dot(&v_ij, &r);
                let art =
                    if vr < 0.0 { m * alpha * c0 * h * vr / (r2 + eta2) / (0.5 * (rho_i + rho_j)) * f } else { 0.0 };
                for a in 0..d {
                    let t = [pres * r[a], visc * v_ij[a], art * r[a]];
                    acc[a] += t.iter().sum::<f64>();
                    scale[a] += t.iter().map(|x| x.abs()).sum::<f64>();
                }
                let cont = m * f * vr;
                let mut diff = 0.0;
                if fluid(j) {
                    let rho_h = -rho0 * dot(g, &r) / (c0 * c0);
                    diff = delta * h * c0 * (-2.0) * (rho_j - rho_i - rho_h) * f * m / rho_j;
                }
                dr += cont + diff;
                dr_scale += cont.abs() + diff.abs();
            }
            for a in 0..d {
                let got = rates.acc[i * w + a] as f64;
                assert!((got - acc[a]).abs() < 1e-4 * scale[a], "{dim:?} particle {i} acc[{a}]: {got} vs {}", acc[a]);
            }
            let got = rates.drho[i] as f64;
            assert!((got - dr).abs() < 1e-4 * dr_scale + 1e-6, "{dim:?} particle {i} drho: {got} vs {dr}");
            let speed = dot(&v_i, &v_i).sqrt();
            let am = dot(&acc, &acc).sqrt();
            let bound = (h / am).sqrt().min(h / (c0 + speed));
            assert!((rates.dt_bound[i] as f64 - bound).abs() < 1e-3 * bound, "{dim:?} particle {i} dt bound");
        }
    }
}

/// The wall function's part of the rates (with it on less with it off, same
/// particles) against its twin: water's viscosity, a smooth and a rough
/// wall, slips of up to 0.7 m/s near the wall (the log law; the sublayer
/// where the slip is slow); the fluid near the wall lifted by 0.1 to 0.6 dx so
/// that some particles sit where the friction fades (1.25..1.75 dx from the
/// nearest wall particle).
#[test]
fn wall_function_matches_the_twin() {
    let mut rng = Rng::fresh("wall function");
    let nu = 1e-6;
    for dim in [Dim::Two, Dim::Three] {
        let mut host = particles(&mut rng, dim, &case(dim, nu, None));
        let (v, dx) = (dim.n() - 1, 0.02);
        // Spread evenly over the range (a golden-ratio sequence), so that
        // every seed puts particles in the fade band.
        let low = (0..host.len()).filter(|&i| host.kind[i] == Kind::Fluid as u32 && host.pos[i][v] < 4.0 * dx);
        for (k, i) in low.collect::<Vec<_>>().into_iter().enumerate() {
            host.pos[i][v] += (0.1 + 0.5 * (0.618_034 * k as f64).fract()) * dx;
        }
        let rates = |friction| {
            let c = case(dim, nu, friction);
            let mut state = SphState::new(gpu(), &c, &host).unwrap();
            let scheme = Wcsph::new(gpu(), &c, &state).unwrap();
            let rates = scheme.rates_now(gpu(), &mut state).unwrap();
            (rates.acc, state.set.download(gpu()).unwrap())
        };
        let (plain, p) = rates(None);
        let (d, w, h) = (dim.n(), dim.vec_words() as usize, case(dim, nu, None).h());
        for ks in [0.0, 0.002] {
            let (with, q) = rates(Some(ks));
            assert_eq!(p.pos, q.pos, "both runs sort the particles alike");
            let (mut felt, mut faded) = (0, 0);
            for i in (0..p.len()).filter(|&i| p.kind[i] == Kind::Fluid as u32) {
                let mut walls = Vec::new();
                for j in (0..p.len()).filter(|&j| p.kind[j] != Kind::Fluid as u32) {
                    let r: Vec<f64> = (0..d).map(|a| p.pos[i][a] - p.pos[j][a]).collect();
                    let dist = r.iter().map(|x| x * x).sum::<f64>().sqrt();
                    if dist < 2.0 * h {
                        let f = wendland_grad(dim, dist, h) * p.mass[j] as f64;
                        let v_w = (0..d).map(|a| p.vel[j][a] as f64).collect();
                        walls.push((r.iter().map(|x| f * x).collect(), wendland(dim, dist, h), v_w, dist));
                    }
                }
                let v_i: Vec<f64> = (0..d).map(|a| p.vel[i][a] as f64).collect();
                let want = wall_friction(&walls, &v_i, dx, ks, nu);
                let size = want.iter().map(|x| x * x).sum::<f64>().sqrt();
                for a in 0..d {
                    let got = (with[i * w + a] - plain[i * w + a]) as f64;
                    assert!(
                        (got - want[a]).abs() < 1e-3 * size + 2e-5,
                        "{dim:?} ks {ks} particle {i} friction[{a}]: {got} vs {}",
                        want[a]
                    );
                }
                felt += usize::from(size > 1e-3);
                let nearest = walls.iter().map(|w| w.3).fold(f64::INFINITY, f64::min);
                faded += usize::from(size > 1e-4 && nearest > 1.3 * dx && nearest < 1.7 * dx);
            }
            assert!(felt >= 5, "{dim:?} ks {ks}: only {felt} particles felt the wall function");
            assert!(faded >= 3, "{dim:?} ks {ks}: only {faded} particles where the friction fades");
        }
    }
}

/// The symplectic update (`wcsph_update.wgsl`: predict, then correct, both
/// with the same rates here) against its formulas in f64: fluid
/// v = vⁿ + dt a, x = xⁿ + dt/2 vⁿ + dt/2 v, ρ = ρⁿ + dt dρ/dt, p from the
/// Tait EOS; walls untouched.
#[test]
fn update_matches_the_twin() {
    let mut rng = Rng::fresh("wcsph update");
    for dim in [Dim::Two, Dim::Three] {
        let c = case(dim, 0.001, None);
        let host = particles(&mut rng, dim, &c);
        let mut state = SphState::new(gpu(), &c, &host).unwrap();
        let scheme = Wcsph::new(gpu(), &c, &state).unwrap();
        let rates = scheme.rates_now(gpu(), &mut state).unwrap();
        let before = state.set.download(gpu()).unwrap();
        let dt = 2.0e-4f32;
        state.clock.write_dt(gpu(), dt);
        let mut enc = gpu().encoder("update twin");
        scheme.update_marked(gpu(), &mut enc, &state, &mut |_, _| {});
        gpu().submit(enc);
        let after = state.set.download(gpu()).unwrap();
        let (d, w, dt) = (dim.n(), dim.vec_words() as usize, dt as f64);
        let b_tait = c.c0().powi(2) * 1000.0 / GAMMA;
        for i in 0..before.len() {
            if before.kind[i] != Kind::Fluid as u32 {
                assert_eq!(
                    (after.pos[i], after.vel[i], after.density[i]),
                    (before.pos[i], before.vel[i], before.density[i])
                );
                continue;
            }
            for a in 0..d {
                let (v0, acc) = (before.vel[i][a] as f64, rates.acc[i * w + a] as f64);
                let v = v0 + dt * acc;
                let x = before.pos[i][a] + 0.5 * dt * (v0 + v);
                assert!((after.vel[i][a] as f64 - v).abs() <= 1e-6 * (1.0 + v.abs()), "{dim:?} {i} v[{a}]");
                assert!((after.pos[i][a] - x).abs() <= 1e-9, "{dim:?} {i} x[{a}]: {} vs {x}", after.pos[i][a]);
            }
            let rho = before.density[i] as f64 + dt * rates.drho[i] as f64;
            let p = b_tait * ((rho / 1000.0).powi(7) - 1.0);
            assert!((after.density[i] as f64 - rho).abs() <= 1e-6 * rho, "{dim:?} {i} rho");
            assert!((after.pressure[i] as f64 - p).abs() <= 1e-4 * b_tait * 1e-2 + 1e-4 * p.abs(), "{dim:?} {i} p");
        }
    }
}
