//! The PPE assembled on the host in f64 from downloaded particles: the
//! plain-Rust twin the GPU assembly and operator are tested against, and
//! the matrix `wgsph run --dump-ppe` writes (with the GPU's row classes, so
//! the file is the system the GPU solved).
#![allow(clippy::needless_range_loop)] // index loops mirror the kernels
use std::collections::HashMap;

use super::Params;
use crate::particles::{HostParticles, Kind, FLAG_OUT};
use crate::sph::{wendland, wendland_grad};
use crate::Dim;

/// Row classes, as in `shaders/shared/isph.wgsl`.
pub const ROW_INACTIVE: u32 = 0;
pub const ROW_SURFACE: u32 = 1;
pub const ROW_FLUID: u32 = 2;
pub const ROW_WALL: u32 = 3;

/// K p = rhs in compressed sparse rows (fixed rows are identities).
#[derive(Debug, Clone, Default)]
pub struct HostPpe {
    pub density: Vec<f64>,
    pub class: Vec<u32>,
    pub rhs: Vec<f64>,
    pub row_start: Vec<u32>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
}

impl HostPpe {
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        (0..self.class.len())
            .map(|i| {
                let r = self.row_start[i] as usize..self.row_start[i + 1] as usize;
                r.map(|k| self.val[k] * x[self.col[k] as usize]).sum()
            })
            .collect()
    }

    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.class.len())
            .map(|i| {
                let r = self.row_start[i] as usize..self.row_start[i + 1] as usize;
                r.filter(|&k| self.col[k] as usize == i).map(|k| self.val[k]).sum()
            })
            .collect()
    }
}

/// Neighbour lists within the support, by a hash grid of cell edge 2h.
pub fn neighbours(p: &HostParticles, dim: Dim, support: f64) -> Vec<Vec<(usize, [f64; 3], f64)>> {
    let d = dim.n();
    let key = |x: &[f64; 3]| {
        let mut k = [0i64; 3];
        for a in 0..d {
            k[a] = (x[a] / support).floor() as i64;
        }
        k
    };
    let mut bins: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, x) in p.pos.iter().enumerate() {
        if p.kind[i] & FLAG_OUT == 0 {
            bins.entry(key(x)).or_default().push(i);
        }
    }
    let offsets: Vec<[i64; 3]> = (0..3i64.pow(d as u32))
        .map(|k| {
            let mut o = [0i64; 3];
            let mut rem = k;
            for item in o.iter_mut().take(d) {
                *item = rem % 3 - 1;
                rem /= 3;
            }
            o
        })
        .collect();
    (0..p.len())
        .map(|i| {
            if p.kind[i] & FLAG_OUT != 0 {
                return Vec::new();
            }
            let c = key(&p.pos[i]);
            let mut out = Vec::new();
            for o in &offsets {
                let nb = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
                for &j in bins.get(&nb).map(|v| v.as_slice()).unwrap_or(&[]) {
                    let mut dv = [0.0; 3];
                    for (a, v) in dv.iter_mut().enumerate().take(d) {
                        *v = p.pos[i][a] - p.pos[j][a];
                    }
                    let r2 = dv.iter().map(|x| x * x).sum::<f64>();
                    if r2 < support * support {
                        out.push((j, dv, r2));
                    }
                }
            }
            out.sort_by_key(|e| e.0);
            out
        })
        .collect()
}

/// K_ij of `ppe_coupling`.
pub fn coupling(dim: Dim, prm: &Params, r2: f64, m_i: f64, m_j: f64) -> f64 {
    let h = prm.h as f64;
    if r2 >= 4.0 * h * h {
        return 0.0;
    }
    let f = wendland_grad(dim, r2.sqrt(), h);
    -(m_i + m_j) / prm.rho0 as f64 * f * r2 / (r2 + prm.eta2 as f64)
}

/// `surface_distance` of `shared/isph.wgsl`.
pub fn surface_distance(prm: &Params, c: f64) -> f64 {
    let t = ((c - prm.c_top as f64) / (prm.c_second as f64 - prm.c_top as f64)).clamp(0.0, 1.0);
    prm.dx as f64 * (0.5 + t)
}

/// Row classes from the densities, as `ppe_surface` decides them.
pub fn classes(p: &HostParticles, dim: Dim, prm: &Params) -> (Vec<f64>, Vec<u32>) {
    let h = prm.h as f64;
    let nb = neighbours(p, dim, 2.0 * h);
    let mut density = vec![0.0; p.len()];
    let mut class = vec![ROW_INACTIVE; p.len()];
    for i in 0..p.len() {
        if p.kind[i] & FLAG_OUT != 0 {
            continue;
        }
        let rho: f64 = nb[i].iter().map(|&(j, _, r2)| p.mass[j] as f64 * wendland(dim, r2.sqrt(), h)).sum();
        let fluid_near = nb[i].iter().any(|&(j, _, _)| j != i && p.kind[j] == Kind::Fluid as u32);
        density[i] = rho;
        class[i] = if p.kind[i] == Kind::Fluid as u32 {
            if rho < prm.surface as f64 * prm.rho_ref as f64 {
                ROW_SURFACE
            } else {
                ROW_FLUID
            }
        } else if fluid_near {
            ROW_WALL
        } else {
            ROW_INACTIVE
        };
    }
    (density, class)
}

/// The PPE of `ppe_rhs` / `ppe_apply` for the given row classes (from the
/// GPU, or from `classes`).
pub fn assemble(p: &HostParticles, dim: Dim, prm: &Params, density: &[f64], class: &[u32]) -> HostPpe {
    let d = dim.n();
    let h = prm.h as f64;
    let rho0 = prm.rho0 as f64;
    let dt = prm.dt as f64;
    let g: Vec<f64> = prm.gravity[..d].iter().map(|&x| x as f64).collect();
    let nb = neighbours(p, dim, 2.0 * h);
    let v_tilde = |j: usize| -> [f64; 3] {
        let mut v = [0.0; 3];
        if p.kind[j] == Kind::Fluid as u32 {
            for a in 0..d {
                v[a] = p.vel[j][a] as f64 - dt * g[a];
            }
        }
        v
    };
    let mut m = HostPpe { density: density.to_vec(), class: class.to_vec(), row_start: vec![0], ..Default::default() };
    for i in 0..p.len() {
        if class[i] < ROW_FLUID {
            m.rhs.push(0.0);
            m.col.push(i as u32);
            m.val.push(1.0);
            m.row_start.push(m.col.len() as u32);
            continue;
        }
        let (mut diag, mut div, mut neumann) = (0.0, 0.0, 0.0);
        let mut m1 = [0.0f64; 3];
        let vi = v_tilde(i);
        let mut offdiag = Vec::new();
        for &(j, dv, r2) in &nb[i] {
            if class[j] == ROW_INACTIVE || r2 == 0.0 {
                continue;
            }
            let k = coupling(dim, prm, r2, p.mass[i] as f64, p.mass[j] as f64);
            diag += k;
            for a in 0..d {
                m1[a] += k * dv[a];
            }
            neumann += k * rho0 * (0..d).map(|a| g[a] * dv[a]).sum::<f64>();
            let f = wendland_grad(dim, r2.sqrt(), h);
            let vj = v_tilde(j);
            div += p.mass[j] as f64 / rho0 * (0..d).map(|a| (vj[a] - vi[a]) * f * dv[a]).sum::<f64>();
            if class[j] >= ROW_FLUID {
                offdiag.push((j, -k));
            }
        }
        m.rhs.push(if class[i] == ROW_WALL {
            neumann
        } else {
            -rho0 / dt * div - prm.alpha as f64 * (prm.rho_ref as f64 - density[i]) / (dt * prm.dt_flow as f64)
        });
        let c = density[i] / prm.rho_ref as f64;
        let band = class[i] == ROW_FLUID && c < prm.band as f64;
        if band {
            diag += m1.iter().map(|x| x * x).sum::<f64>().sqrt() / surface_distance(prm, c);
        }
        if class[i] == ROW_FLUID && prm.corrected != 0 {
            let normal = if band { Some((m1, surface_distance(prm, c))) } else { None };
            if let Some((cij, vac)) = corrected_row(p, dim, prm, &nb[i], class, normal, diag) {
                diag = vac + cij.iter().map(|&(_, c)| c).sum::<f64>();
                offdiag = cij.into_iter().filter(|&(j, _)| class[j] >= ROW_FLUID).map(|(j, c)| (j, -c)).collect();
            }
        }
        offdiag.push((i, diag));
        offdiag.sort_by_key(|e| e.0);
        for (j, v) in offdiag {
            m.col.push(j as u32);
            m.val.push(v);
        }
        m.row_start.push(m.col.len() as u32);
    }
    m
}

/// `ls_basis` of `shared/isph.wgsl`: q(y / h), `ls_len(dim)` entries.
pub fn ls_basis(dim: Dim, y: [f64; 3], inv_h: f64) -> [f64; 9] {
    let d = dim.n();
    let s: Vec<f64> = (0..d).map(|a| y[a] * inv_h).collect();
    let mut q = [0.0; 9];
    let mut k = 0;
    for a in 0..d {
        q[k] = s[a];
        k += 1;
    }
    for a in 0..d {
        q[k] = 0.5 * s[a] * s[a];
        k += 1;
    }
    for a in 0..d {
        for b in a + 1..d {
            q[k] = s[a] * s[b];
            k += 1;
        }
    }
    q
}

pub fn ls_len(dim: Dim) -> usize {
    let d = dim.n();
    d + d * (d + 1) / 2
}

/// `ppe_corrected` for one fluid row: its c_ij over the active neighbours
/// and its surface term (`normal`: m1 and delta for rows in the surface
/// band), or None where the GPU keeps the Shao-Lo row (`shao_lo`: that
/// row's diagonal).
fn corrected_row(
    p: &HostParticles,
    dim: Dim,
    prm: &Params,
    nb: &[(usize, [f64; 3], f64)],
    class: &[u32],
    normal: Option<([f64; 3], f64)>,
    shao_lo: f64,
) -> Option<(Vec<(usize, f64)>, f64)> {
    const PIVOT_MIN: f64 = 1e-5;
    const DIAG_MIN: f64 = 0.25;
    let n = ls_len(dim);
    let d = dim.n();
    let h = prm.h as f64;
    let inv_h = 1.0 / h;
    let weight = |j: usize, r2: f64| p.mass[j] as f64 / prm.rho0 as f64 * wendland(dim, r2.sqrt(), h);
    let pts: Vec<(usize, [f64; 9], f64)> = nb
        .iter()
        .filter(|&&(j, _, r2)| class[j] != ROW_INACTIVE && r2 > 0.0 && r2 < 4.0 * h * h)
        .map(|&(j, dv, r2)| (j, ls_basis(dim, [-dv[0], -dv[1], -dv[2]], inv_h), weight(j, r2)))
        .collect();
    let w_sum: f64 = pts.iter().map(|e| e.2).sum();
    let mut m = vec![vec![0.0; n]; n];
    let mut add = |q: &[f64; 9], w: f64| {
        for a in 0..n {
            for b in 0..n {
                m[a][b] += w * q[a] * q[b];
            }
        }
    };
    for (_, q, w) in &pts {
        add(q, *w);
    }
    let virt = normal.and_then(|(m1, delta)| {
        let len = m1.iter().map(|x| x * x).sum::<f64>().sqrt();
        (len > 0.0).then(|| {
            let mut y = [0.0; 3];
            for a in 0..d {
                y[a] = delta * m1[a] / len;
            }
            ls_basis(dim, y, inv_h)
        })
    });
    if let Some(q) = &virt {
        add(q, w_sum);
    }
    // Scaled Cholesky, as on the GPU.
    let sc: Vec<f64> = (0..n).map(|a| if m[a][a] > 0.0 { 1.0 / m[a][a].sqrt() } else { f64::NAN }).collect();
    if sc.iter().any(|s| s.is_nan()) {
        return None;
    }
    let mut l = vec![vec![0.0; n]; n];
    for a in 0..n {
        for b in 0..=a {
            let mut v = m[a][b] * sc[a] * sc[b];
            for k in 0..b {
                v -= l[a][k] * l[b][k];
            }
            if a == b {
                if v <= PIVOT_MIN {
                    return None;
                }
                l[a][a] = v.sqrt();
            } else {
                l[a][b] = v / l[b][b];
            }
        }
    }
    let mut u = vec![0.0; n];
    for a in 0..n {
        let mut v = if a >= d && a < 2 * d { sc[a] } else { 0.0 };
        for k in 0..a {
            v -= l[a][k] * u[k];
        }
        u[a] = v / l[a][a];
    }
    for r in (0..n).rev() {
        let mut v = u[r];
        for k in r + 1..n {
            v -= l[k][r] * u[k];
        }
        u[r] = v / l[r][r];
    }
    let coef: Vec<f64> = (0..n).map(|a| sc[a] * u[a] * inv_h * inv_h).collect();
    let dot = |q: &[f64; 9]| (0..n).map(|a| coef[a] * q[a]).sum::<f64>();
    let vac = virt.map(|q| w_sum * dot(&q)).unwrap_or(0.0);
    let cij: Vec<(usize, f64)> = pts.iter().map(|(j, q, w)| (*j, w * dot(q))).collect();
    let diag = vac + cij.iter().map(|e| e.1).sum::<f64>();
    (diag > DIAG_MIN * shao_lo).then_some((cij, vac))
}

/// Conjugate gradients in f64 on the host (the twin tests' reference
/// solution).
pub fn cg(a: &HostPpe, b: &[f64], tol: f64, max_iter: usize) -> (Vec<f64>, usize) {
    let n = b.len();
    let dinv: Vec<f64> = a.diagonal().iter().map(|&d| if d > 0.0 { 1.0 / d } else { 1.0 }).collect();
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let mut x = vec![0.0; n];
    let mut r = b.to_vec();
    let mut z: Vec<f64> = r.iter().zip(&dinv).map(|(r, d)| r * d).collect();
    let mut pv = z.clone();
    let mut rz = dot(&r, &z);
    let bn = dot(b, b).sqrt().max(1e-300);
    for it in 0..max_iter {
        if dot(&r, &r).sqrt() / bn < tol {
            return (x, it);
        }
        let ap = a.apply(&pv);
        let alpha = rz / dot(&pv, &ap);
        for k in 0..n {
            x[k] += alpha * pv[k];
            r[k] -= alpha * ap[k];
        }
        z = r.iter().zip(&dinv).map(|(r, d)| r * d).collect();
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for k in 0..n {
            pv[k] = z[k] + beta * pv[k];
        }
    }
    (x, max_iter)
}
