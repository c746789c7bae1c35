//! The WCSPH kernels (Adami wall pressure, rates) against an f64 twin that
//! finds neighbours by brute force, on a jittered, moving, compressed block
//! of fluid over a wall.
use wgsph::case::{parse, Case, GAMMA};
use wgsph::particles::{HostParticles, Kind};
use wgsph::sph::wcsph::Wcsph;
use wgsph::sph::{wendland, wendland_grad, SphState};
use wgsph::Dim;

use crate::common::{gpu, Rng};

fn case(dim: Dim) -> Case {
    let (lo, hi, g) = match dim {
        Dim::Two => ("[-0.1, -0.1]", "[0.4, 0.4]", "[0.0, -9.81]"),
        Dim::Three => ("[-0.1, -0.1, -0.1]", "[0.3, 0.3, 0.3]", "[0.0, 0.0, -9.81]"),
    };
    let text = format!(
        "dim = {}\ndx = 0.02\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = 0.001\ngravity = {g}\n\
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

#[test]
fn wall_pressure_and_rates_match_the_twin() {
    let mut rng = Rng::fresh("wcsph");
    for dim in [Dim::Two, Dim::Three] {
        let c = case(dim);
        let host = particles(&mut rng, dim, &c);
        let mut state = SphState::new(gpu(), &c, &host).unwrap();
        let scheme = Wcsph::new(gpu(), &c, &state).unwrap();
        let rates = scheme.rates_now(gpu(), &mut state).unwrap();
        let p = state.set.download(gpu()).unwrap();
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
