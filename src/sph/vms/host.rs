//! The VMS block system in f64 on the host from downloaded particles: the
//! plain-Rust twin the GPU's stabilisation, right-hand side and operator
//! are tested against (with the GPU's row classes and corrected-Laplacian
//! coefficients, which the ISPH twin tests check on their own).
use super::Params;
use crate::particles::HostParticles;
use crate::sph::pressure::host::{coupling, ls_basis, ls_len, neighbours, ROW_FLUID, ROW_INACTIVE};
use crate::sph::pressure::Params as IsphParams;
use crate::sph::{wendland, wendland_grad};
use crate::Dim;

type Mat3 = [[f64; 3]; 3];

/// The forms of a q row's stabilisation, coded as `FORM_*` in `vms.wgsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    ShaoLo = 0,
    Corrected = 1,
    Linear = 2,
}

/// As `FORM_DIAG_MIN`.
const FORM_DIAG_MIN: f64 = 0.25;

/// What the twin reads besides the particles.
pub struct Inputs<'a> {
    pub parts: &'a HostParticles,
    pub dim: Dim,
    pub isph: &'a IsphParams,
    pub vms: &'a Params,
    pub class: &'a [u32],
    /// The PPE's per-row coefficients (`ppe::LS_STRIDE` each, flag last).
    pub ls: &'a [f32],
}

/// The twin: neighbour lists, beta and B^-1 per particle.
pub struct HostVms<'a> {
    inp: Inputs<'a>,
    nbrs: Vec<Vec<(usize, [f64; 3], f64)>>,
    pub beta: Vec<f64>,
    pub binv: Vec<Mat3>,
}

fn has_q(cls: u32) -> bool {
    cls >= ROW_FLUID
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// As `CORRECTION_FLOOR`.
const CORRECTION_FLOOR: f64 = 0.1;

/// The eigenvalues of the symmetric B, ascending.
fn eigenvalues(b: &Mat3) -> [f64; 3] {
    let m = (b[0][0] + b[1][1] + b[2][2]) / 3.0;
    let off = b[0][1].powi(2) + b[0][2].powi(2) + b[1][2].powi(2);
    let p = (((b[0][0] - m).powi(2) + (b[1][1] - m).powi(2) + (b[2][2] - m).powi(2) + 2.0 * off) / 6.0).sqrt();
    if p == 0.0 {
        return [m; 3];
    }
    let c = [0, 1, 2].map(|r| [0, 1, 2].map(|k| (b[r][k] - if r == k { m } else { 0.0 }) / p));
    let r = (0.5 * dot(c[0], cross(c[1], c[2]))).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let third = 2.0 * std::f64::consts::PI / 3.0;
    [m + 2.0 * p * (phi + third).cos(), m + 2.0 * p * (phi - third).cos(), m + 2.0 * p * phi.cos()]
}

/// (B + s I)^-1 with s lifting B's smallest eigenvalue to
/// `CORRECTION_FLOOR`, or the identity where that is near singular (as
/// `correction_inverse`).
fn inverse_or_identity(b_in: &Mat3) -> Mat3 {
    let s = (CORRECTION_FLOOR - eigenvalues(b_in)[0]).max(0.0);
    let b = [0, 1, 2].map(|r| [0, 1, 2].map(|k| b_in[r][k] + if r == k { s } else { 0.0 }));
    let c = [cross(b[1], b[2]), cross(b[2], b[0]), cross(b[0], b[1])];
    let det = dot(b[0], c[0]);
    let tr = (b[0][0] + b[1][1] + b[2][2]) / 3.0;
    // NaN counts as singular, as on the GPU.
    let regular = det.abs() > 1e-3 * tr * tr * tr;
    if !regular {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    // Column k of the inverse is c_k / det.
    [0, 1, 2].map(|r| [0, 1, 2].map(|k| c[k][r] / det))
}

fn mul(m: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl<'a> HostVms<'a> {
    pub fn new(inp: Inputs<'a>) -> Self {
        let p = inp.parts;
        let h = inp.isph.h as f64;
        let nbrs = neighbours(p, inp.dim, 2.0 * h);
        let speed = |i: usize| {
            if p.kind[i] != 0 {
                return 0.0;
            }
            p.vel[i].iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt()
        };
        let dt = inp.isph.dt as f64;
        let nu = inp.isph.nu as f64;
        let beta = (0..p.len()).map(|i| super::beta(inp.vms, dt, nu, speed(i))).collect();
        let mut twin = Self { inp, nbrs, beta, binv: Vec::new() };
        twin.binv = (0..p.len()).map(|i| twin.correction(i)).collect();
        twin
    }

    fn active(&self, j: usize) -> bool {
        self.inp.class[j] != ROW_INACTIVE
    }

    fn has_v(&self, j: usize) -> bool {
        self.inp.parts.kind[j] == 0 && self.active(j)
    }

    /// (j, d = x_i - x_j, r^2, V_j grad W_ij) over the active neighbours.
    fn pairs(&self, i: usize) -> impl Iterator<Item = (usize, [f64; 3], f64, [f64; 3])> + '_ {
        let h = self.inp.isph.h as f64;
        let rho0 = self.inp.isph.rho0 as f64;
        self.nbrs[i].iter().filter(move |(j, _, r2)| *r2 > 0.0 && self.active(*j)).map(move |&(j, d, r2)| {
            let f = self.inp.parts.mass[j] as f64 / rho0 * wendland_grad(self.inp.dim, r2.sqrt(), h);
            (j, d, r2, [f * d[0], f * d[1], f * d[2]])
        })
    }

    fn correction(&self, i: usize) -> Mat3 {
        let mut b = [[0.0; 3]; 3];
        if self.inp.dim == Dim::Two {
            b[2][2] = 1.0;
        }
        for (_, d, _, gw) in self.pairs(i) {
            for (r, row) in b.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v -= gw[r] * d[c];
                }
            }
        }
        inverse_or_identity(&b)
    }

    /// sum_j (f_j - f_i) . B_i^-1 V_j grad W_ij.
    fn div(&self, i: usize, f: &dyn Fn(usize) -> [f64; 3]) -> f64 {
        let c = &self.binv[i];
        let fi = f(i);
        self.pairs(i)
            .map(|(j, _, _, gw)| {
                let fj = f(j);
                dot([fj[0] - fi[0], fj[1] - fi[1], fj[2] - fi[2]], mul(c, gw))
            })
            .sum()
    }

    fn vel(&self, x: &[f64], j: usize) -> [f64; 3] {
        let s = self.inp.dim.n() + 1;
        let mut v = [0.0; 3];
        if self.has_v(j) {
            for (a, e) in v.iter_mut().enumerate().take(s - 1) {
                *e = x[j * s + 1 + a];
            }
        }
        v
    }

    fn q(&self, x: &[f64], j: usize) -> f64 {
        let s = self.inp.dim.n() + 1;
        if has_q(self.inp.class[j]) {
            x[j * s]
        } else {
            0.0
        }
    }

    /// c_ij of row i's Laplacian K, and whether it is the corrected one.
    fn k_row(&self, i: usize) -> (Vec<(usize, [f64; 3], f64)>, bool) {
        let prm = self.inp.isph;
        let p = self.inp.parts;
        let dim = self.inp.dim;
        let h = prm.h as f64;
        let stride = crate::sph::pressure::LS_STRIDE as usize;
        let flag = self.inp.ls[i * stride + stride - 1] > 0.5 && prm.corrected != 0;
        let row = self.nbrs[i]
            .iter()
            .filter(|(j, _, _)| self.active(*j))
            .map(|&(j, d, r2)| {
                let c = if flag {
                    let a: Vec<f64> = (0..ls_len(dim)).map(|k| self.inp.ls[i * stride + k] as f64).collect();
                    let q = ls_basis(dim, [-d[0], -d[1], -d[2]], 1.0 / h);
                    let w = p.mass[j] as f64 / prm.rho0 as f64 * wendland(dim, r2.sqrt(), h);
                    w * (0..a.len()).map(|k| a[k] * q[k]).sum::<f64>()
                } else {
                    coupling(dim, prm, r2, p.mass[i] as f64, p.mass[j] as f64)
                };
                (j, d, c)
            })
            .collect();
        (row, flag)
    }

    /// Row i's Laplacian K and the form of its stabilisation, chosen as
    /// `vms_diagonal` does: the corrected K where the PPE built it, else the
    /// linear form where its diagonal keeps `FORM_DIAG_MIN` of sum_j c_ij,
    /// else the Shao-Lo K.
    fn stabilisation(&self, i: usize) -> (Vec<(usize, [f64; 3], f64)>, Form) {
        let (row, corrected) = self.k_row(i);
        if corrected {
            return (row, Form::Corrected);
        }
        let rho0 = self.inp.isph.rho0 as f64;
        let vol = |j: usize| self.inp.parts.mass[j] as f64 / rho0;
        // d g_i / d q_i = -B_i^-1 s_i, d g_j / d q_i = -V_i B_j^-1 e_ij.
        let mut s_i = [0.0; 3];
        let mut from_j: std::collections::HashMap<usize, [f64; 3]> = Default::default();
        for (j, _, _, gw) in self.pairs(i) {
            let e = gw.map(|c| c / vol(j));
            for a in 0..3 {
                s_i[a] += gw[a];
            }
            from_j.insert(j, mul(&self.binv[j], e.map(|c| c * vol(i))));
        }
        let gi = mul(&self.binv[i], s_i);
        let k_sum: f64 = row.iter().map(|&(_, _, c)| c).sum();
        let lin: f64 = row
            .iter()
            .map(|&(j, d, c)| {
                let gj = from_j.get(&j).copied().unwrap_or([0.0; 3]);
                0.5 * c * dot(d, [0, 1, 2].map(|a| gi[a] + gj[a]))
            })
            .sum();
        let form = if k_sum + lin > FORM_DIAG_MIN * k_sum { Form::Linear } else { Form::ShaoLo };
        (row, form)
    }

    /// Row i's stabilisation form as `vms_diagonal` codes it (`FORM_*`).
    pub fn form_code(&self, i: usize) -> u32 {
        self.stabilisation(i).1 as u32
    }

    /// G q at every particle of the system.
    fn gradient(&self, x: &[f64]) -> Vec<[f64; 3]> {
        (0..self.inp.parts.len())
            .map(|i| {
                if !self.active(i) {
                    return [0.0; 3];
                }
                let qi = self.q(x, i);
                let mut s = [0.0; 3];
                for (j, _, _, gw) in self.pairs(i) {
                    for a in 0..3 {
                        s[a] += (self.q(x, j) - qi) * gw[a];
                    }
                }
                mul(&self.binv[i], s)
            })
            .collect()
    }

    /// A x (`vms_gradient` + `vms_apply`).
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let prm = self.inp.isph;
        let p = self.inp.parts;
        let dim = self.inp.dim;
        let s = dim.n() + 1;
        let g = self.gradient(x);
        let visc = (1.0, prm.dt as f64 * prm.nu as f64);
        let mut y = vec![0.0; x.len()];
        for i in 0..p.len() {
            let (q_row, v_row) = (has_q(self.inp.class[i]), self.has_v(i));
            if !q_row && !v_row {
                y[i * s..i * s + s].copy_from_slice(&x[i * s..i * s + s]);
                continue;
            }
            let b = self.beta[i];
            let flux = |j: usize| {
                if !self.has_v(j) {
                    return [0.0; 3];
                }
                let (bj, v) = (self.beta[j], self.vel(x, j));
                [0, 1, 2].map(|a| (1.0 - bj) * v[a] - bj * g[j][a])
            };
            y[i * s] = if q_row {
                let (row, form) = self.stabilisation(i);
                let qi = self.q(x, i);
                let kq = |j: usize, d: [f64; 3]| match form {
                    Form::Linear => qi - self.q(x, j) - dot(d, [0, 1, 2].map(|a| 0.5 * (g[i][a] + g[j][a]))),
                    Form::Corrected | Form::ShaoLo => qi - self.q(x, j),
                };
                let mut s_q: f64 = row.iter().map(|&(j, d, c)| c * kq(j, d)).sum();
                if form == Form::Corrected {
                    s_q += self.div(i, &|j| g[j]);
                }
                self.div(i, &flux) + self.inp.vms.stab as f64 * b * s_q
            } else {
                x[i * s]
            };
            let vi = self.vel(x, i);
            let mut kv = [0.0; 3];
            for &(j, _, r2) in &self.nbrs[i] {
                if self.active(j) {
                    let k = coupling(dim, prm, r2, p.mass[i] as f64, p.mass[j] as f64);
                    let vj = self.vel(x, j);
                    for a in 0..3 {
                        kv[a] += k * (vi[a] - vj[a]);
                    }
                }
            }
            for a in 0..s - 1 {
                y[i * s + 1 + a] =
                    if v_row { visc.0 * vi[a] + (1.0 - b) * visc.1 * kv[a] + g[i][a] } else { x[i * s + 1 + a] };
            }
        }
        y
    }

    /// The q rows' diagonal of A by its definition, (A e_k)_k, row by row
    /// (what `vms_diagonal` computes in closed form); 0 off the q rows.
    pub fn q_diagonal(&self) -> Vec<f64> {
        let s = self.inp.dim.n() + 1;
        let rows = self.inp.parts.len() * s;
        let mut d = vec![0.0; rows];
        let mut e = vec![0.0; rows];
        for i in (0..self.inp.parts.len()).filter(|&i| has_q(self.inp.class[i])) {
            e[i * s] = 1.0;
            d[i * s] = self.apply(&e)[i * s];
            e[i * s] = 0.0;
        }
        d
    }

    /// The right-hand side (`vms_prepare`).
    pub fn rhs(&self) -> Vec<f64> {
        let prm = self.inp.isph;
        let p = self.inp.parts;
        let dim = self.inp.dim;
        let s = dim.n() + 1;
        let dt = prm.dt as f64;
        let grav = [0, 1, 2].map(|a| prm.gravity[a] as f64);
        let v = |j: usize| if p.kind[j] == 0 { p.vel[j].map(|c| c as f64) } else { [0.0; 3] };
        let source = |j: usize| {
            if !self.has_v(j) {
                return [0.0; 3];
            }
            let vj = v(j);
            [0, 1, 2].map(|a| self.beta[j] * (vj[a] + dt * grav[a]))
        };
        let mut b = vec![0.0; p.len() * s];
        for i in 0..p.len() {
            if has_q(self.inp.class[i]) {
                b[i * s] = -self.div(i, &source);
            }
            if self.has_v(i) {
                let vi = v(i);
                let mut lap = [0.0; 3];
                for &(j, _, r2) in &self.nbrs[i] {
                    if self.active(j) {
                        let k = coupling(dim, prm, r2, p.mass[i] as f64, p.mass[j] as f64);
                        let vj = v(j);
                        for a in 0..3 {
                            lap[a] -= k * (vi[a] - vj[a]);
                        }
                    }
                }
                for a in 0..s - 1 {
                    b[i * s + 1 + a] = vi[a] + self.beta[i] * dt * prm.nu as f64 * lap[a] + dt * grav[a];
                }
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotated(diag: [f64; 3]) -> Mat3 {
        // R diag R^T with R a rotation about (1, 1, 1) by 0.7 rad.
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        let u = [1.0 / 3f64.sqrt(); 3];
        let r = [0, 1, 2].map(|i| {
            [0, 1, 2].map(|j| {
                let cross = [[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]];
                (if i == j { c } else { 0.0 }) + (1.0 - c) * u[i] * u[j] + s * cross[i][j]
            })
        });
        [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| r[i][k] * diag[k] * r[j][k]).sum()))
    }

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let e = eigenvalues(&rotated([0.9, 0.2, 0.5]));
        for (got, want) in e.iter().zip([0.2, 0.5, 0.9]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn the_floor_bounds_a_sliver_support_and_leaves_a_full_one() {
        // A wall particle reached by the fluid through the kernel's tail.
        let sliver = [[0.49, 0.0, 0.0], [0.0, 6e-4, 0.0], [0.0, 0.0, 1.0]];
        let s = CORRECTION_FLOOR - 6e-4;
        let inv = inverse_or_identity(&sliver);
        for a in 0..3 {
            assert!((inv[a][a] * (sliver[a][a] + s) - 1.0).abs() < 1e-12, "{inv:?}");
        }
        let full = rotated([0.9, 0.35, 1.0]);
        let inv = inverse_or_identity(&full);
        for (r, row) in inv.iter().enumerate() {
            let id = [0, 1, 2].map(|c| (0..3).map(|k| row[k] * full[k][c]).sum::<f64>());
            for (c, v) in id.iter().enumerate() {
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12, "{id:?}");
            }
        }
    }
}
