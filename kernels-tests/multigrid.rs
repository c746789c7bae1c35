//! The cell multigrid preconditioner (particle restriction, Galerkin
//! coarsening, Jacobi smoothing, dense bottom solve, prolongation, both
//! forms, V- and W-cycles) against a plain-Rust cycle on the same level-0 stencils, and a
//! singular system reported rather than looped on.
#![allow(clippy::needless_range_loop)] // index loops mirror the kernels
use wgsph::linalg::multigrid::{level_layouts, level_radii, FREE_ROW, SMOOTHING};
use wgsph::linalg::Transfer;
use wgsph::linalg::{CellLayout, CellMultigrid, CellOperator, Cg, CsrMatrix, Cycle, Form, Jacobi, MgOptions, Operator};
use wgsph::linalg::{Preconditioner, SolveOptions};
use wgsph::Dim;

use crate::common::{gpu, Rng};
use crate::isph::{assembled, disturbed, tank, Assembled};
use wgsph::sph::pressure::host::HostPpe;

struct Levels {
    layouts: Vec<CellLayout>,
    stencils: Vec<Vec<f64>>,
    radii: Vec<u32>,
}

fn cell(l: &CellLayout, key: usize) -> [i64; 3] {
    let mut c = [0i64; 3];
    for a in 0..l.dim.n() {
        c[a] = ((key as u32 / l.strides[a]) % l.dims[a]) as i64;
    }
    c
}

fn key(l: &CellLayout, c: [i64; 3]) -> Option<usize> {
    let mut k = 0;
    for a in 0..l.dim.n() {
        if c[a] < 0 || c[a] >= l.dims[a] as i64 {
            return None;
        }
        k += c[a] as usize * l.strides[a] as usize;
    }
    Some(k)
}

/// Stencil entries of radius r in d dimensions.
fn width(d: usize, r: u32) -> usize {
    (2 * r as usize + 1).pow(d as u32)
}

/// The offset of stencil index k at radius r (as stencil.wgsl's `offset_of`).
fn offset(d: usize, k: usize, r: u32) -> [i64; 3] {
    let w = 2 * r as usize + 1;
    let mut o = [0i64; 3];
    let mut rem = k;
    for item in o.iter_mut().take(d) {
        *item = (rem % w) as i64 - r as i64;
        rem /= w;
    }
    o
}

fn index(d: usize, o: [i64; 3], r: u32) -> usize {
    let w = 2 * r as usize + 1;
    (0..d).map(|a| (o[a] + r as i64) as usize * w.pow(a as u32)).sum()
}

fn apply(l: &CellLayout, st: &[f64], r: u32, x: &[f64]) -> Vec<f64> {
    let d = l.dim.n();
    let s = width(d, r);
    (0..x.len())
        .map(|i| {
            let c = cell(l, i);
            (0..s)
                .filter_map(|k| {
                    let o = offset(d, k, r);
                    key(l, [c[0] + o[0], c[1] + o[1], c[2] + o[2]]).map(|j| st[i * s + k] * x[j])
                })
                .sum()
        })
        .collect()
}

fn parent(fine: &CellLayout, coarse: &CellLayout, i: usize) -> usize {
    let c = cell(fine, i);
    key(coarse, [c[0] >> 1, c[1] >> 1, c[2] >> 1]).unwrap()
}

impl Levels {
    /// The hierarchy over `base` from its level-0 stencils of radius `r0`.
    fn new(base: CellLayout, st0: Vec<f64>, r0: u32) -> Self {
        let d = base.dim.n();
        let layouts = level_layouts(base);
        let radii = level_radii(r0, layouts.len());
        let mut stencils = vec![st0];
        for (l, w) in layouts.windows(2).enumerate() {
            let (f, c) = (&w[0], &w[1]);
            let (rf, rc) = (radii[l], radii[l + 1]);
            let fs = stencils.last().unwrap();
            let mut cs = vec![0.0; c.cells() as usize * width(d, rc)];
            for i in 0..f.cells() as usize {
                let fc = cell(f, i);
                let pi = parent(f, c, i);
                let pc = cell(c, pi);
                for k in 0..width(d, rf) {
                    let o = offset(d, k, rf);
                    let nb = [fc[0] + o[0], fc[1] + o[1], fc[2] + o[2]];
                    if key(f, nb).is_none() {
                        continue;
                    }
                    let po = [(nb[0] >> 1) - pc[0], (nb[1] >> 1) - pc[1], (nb[2] >> 1) - pc[2]];
                    cs[pi * width(d, rc) + index(d, po, rc)] += fs[i * width(d, rf) + k];
                }
            }
            stencils.push(cs);
        }
        Self { layouts, stencils, radii }
    }

    fn cycle(&self, l: usize, b: &[f64], opts: &MgOptions) -> Vec<f64> {
        let lay = &self.layouts[l];
        let st = &self.stencils[l];
        let r = self.radii[l];
        let s = width(lay.dim.n(), r);
        let n = b.len();
        if l + 1 == self.layouts.len() {
            return dense_solve(lay, st, r, b);
        }
        let diag: Vec<f64> = (0..n).map(|i| st[i * s + s / 2]).collect();
        let mut x = vec![0.0; n];
        let smooth = |x: &mut Vec<f64>| {
            for _ in 0..opts.sweeps {
                let ax = apply(lay, st, r, x);
                for i in 0..n {
                    x[i] = if diag[i] > 0.0 { x[i] + opts.omega as f64 * (b[i] - ax[i]) / diag[i] } else { 0.0 };
                }
            }
        };
        smooth(&mut x);
        let next = &self.layouts[l + 1];
        let visits = if l + 2 == self.layouts.len() { 1 } else { opts.cycle.visits() };
        for _ in 0..visits {
            let ax = apply(lay, st, r, &x);
            let mut bc = vec![0.0; next.cells() as usize];
            for i in 0..n {
                bc[parent(lay, next, i)] += b[i] - ax[i];
            }
            let xc = self.cycle(l + 1, &bc, opts);
            for i in 0..n {
                x[i] += opts.scale as f64 * xc[parent(lay, next, i)];
            }
        }
        smooth(&mut x);
        x
    }
}

/// Row i of the particle-to-cell prolongator: (cell, weight) pairs.
fn prolongator(
    ps: &[Vec<(usize, f64)>],
    transfer: Transfer,
    class: &[u32],
    cell_start: &[u32],
    i: usize,
) -> Vec<(usize, f64)> {
    match transfer {
        Transfer::Smoothed => ps[i].clone(),
        Transfer::Constant if class[i] >= FREE_ROW => vec![(cell_start.partition_point(|&c| c as usize <= i) - 1, 1.0)],
        Transfer::Constant => Vec::new(),
    }
}

/// P_s = (I - w D^-1 K) P over the free rows of the host twin's K, P
/// piecewise constant over each cell's free rows: per row its (cell,
/// weight) pairs.
fn smoothed_prolongator(k: &HostPpe, class: &[u32], cell_start: &[u32]) -> Vec<Vec<(usize, f64)>> {
    let cell_of = |r: usize| cell_start.partition_point(|&c| c as usize <= r) - 1;
    let free = |r: usize| class[r] >= FREE_ROW;
    (0..class.len())
        .map(|i| {
            let mut row = std::collections::BTreeMap::new();
            if !free(i) {
                return Vec::new();
            }
            let range = k.row_start[i] as usize..k.row_start[i + 1] as usize;
            let diag: f64 = range.clone().filter(|&e| k.col[e] as usize == i).map(|e| k.val[e]).sum();
            row.insert(cell_of(i), 1.0);
            for e in range {
                let j = k.col[e] as usize;
                if free(j) {
                    *row.entry(cell_of(j)).or_insert(0.0) -= SMOOTHING as f64 * k.val[e] / diag;
                }
            }
            row.into_iter().collect()
        })
        .collect()
}

/// P_s^T K P_s on the cells: per cell its 7^d couplings (radius 3).
fn smoothed_galerkin(k: &HostPpe, class: &[u32], ps: &[Vec<(usize, f64)>], layout: &CellLayout) -> Vec<f64> {
    let d = layout.dim.n();
    let s = width(d, 3);
    let mut out = vec![0.0; layout.cells() as usize * s];
    for i in 0..class.len() {
        if class[i] < FREE_ROW {
            continue;
        }
        // Row i of K P_s.
        let mut kp = std::collections::BTreeMap::new();
        for e in k.row_start[i] as usize..k.row_start[i + 1] as usize {
            let j = k.col[e] as usize;
            if class[j] >= FREE_ROW {
                for &(c, p) in &ps[j] {
                    *kp.entry(c).or_insert(0.0) += k.val[e] * p;
                }
            }
        }
        for &(c, p) in &ps[i] {
            let cc = cell(layout, c);
            for (&c2, &v) in &kp {
                let c2c = cell(layout, c2);
                let o = [c2c[0] - cc[0], c2c[1] - cc[1], c2c[2] - cc[2]];
                out[c * s + index(d, o, 3)] += p * v;
            }
        }
    }
    out
}

/// Exact solve on the coarsest level, dropping empty or null rows as the
/// GPU's Gauss-Jordan does.
fn dense_solve(l: &CellLayout, st: &[f64], r: u32, b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let d = l.dim.n();
    let s = width(d, r);
    let mut a = vec![vec![0.0; n]; n];
    for i in 0..n {
        let c = cell(l, i);
        for k in 0..s {
            let o = offset(d, k, r);
            if let Some(j) = key(l, [c[0] + o[0], c[1] + o[1], c[2] + o[2]]) {
                a[i][j] += st[i * s + k];
            }
        }
    }
    let orig: Vec<f64> = (0..n).map(|i| st[i * s + s / 2]).collect();
    let mut inv = a.clone();
    for k in 0..n {
        let p = inv[k][k];
        if !(orig[k] > 0.0 && p > 1e-6 * orig[k]) {
            for j in 0..n {
                inv[k][j] = 0.0;
                inv[j][k] = 0.0;
            }
            continue;
        }
        inv[k][k] = 1.0;
        for j in 0..n {
            inv[k][j] /= p;
        }
        for i in 0..n {
            if i != k {
                let f = inv[i][k];
                inv[i][k] = 0.0;
                for j in 0..n {
                    inv[i][j] -= f * inv[k][j];
                }
            }
        }
    }
    (0..n).map(|i| (0..n).map(|j| inv[i][j] * b[j]).sum()).collect()
}

#[test]
fn cell_multigrid_matches_a_plain_rust_cycle() {
    let gpu = gpu();
    let cfg =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/hydrostatic_isph_2d.toml")).unwrap();
    let two_levels: wgsph::case::Case = wgsph::case::parse(&cfg, &["dx=0.025".into()]).unwrap();
    for (dim, case) in
        [(Dim::Two, tank(Dim::Two, 0.01, "")), (Dim::Two, two_levels), (Dim::Three, tank(Dim::Three, 0.025, ""))]
    {
        let mut rng = Rng::fresh(&format!("multigrid {dim:?}"));
        let parts = disturbed(&mut rng, &case);
        let Assembled { state, isph, class, host: k, .. } = assembled(&case, &parts);
        let n = state.set.n as usize;
        let op = isph.ppe.operator(&state, &isph.uniform);
        let layout = op.layout();
        let dinv: Vec<f64> = gpu.read::<f32>(&isph.ppe.inv_diag, n).unwrap().iter().map(|&v| v as f64).collect();
        let cells = layout.cells() as usize;
        let cell_start: Vec<u32> = gpu.read(state.sort.cell_start(), cells + 1).unwrap();
        let r: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let rb = gpu.storage_init("r", &r).unwrap();
        let zb = gpu.storage("z", n as u64 * 4).unwrap();
        let r64: Vec<f64> = r.iter().map(|&v| v as f64).collect();
        let ps = smoothed_prolongator(&k, &class, &cell_start);
        for (form, cycle, transfer) in [
            (Form::Additive, Cycle::V, Transfer::Constant),
            (Form::Multiplicative, Cycle::V, Transfer::Constant),
            (Form::Multiplicative, Cycle::W, Transfer::Constant),
            (Form::Additive, Cycle::V, Transfer::Smoothed),
            (Form::Multiplicative, Cycle::W, Transfer::Smoothed),
        ] {
            let opts = MgOptions { form, cycle, transfer, sweeps: 2, omega: 0.7, scale: 1.3 };
            let mg = CellMultigrid::new(gpu, n as u32, layout, opts).unwrap();
            assert!(mg.levels() >= 2, "{dim:?}: a single level tests no coarsening");
            mg.setup(gpu, &op).unwrap();
            let mut enc = gpu.encoder("mg apply");
            mg.apply(gpu, &mut enc, &op, &rb, &zb).unwrap();
            gpu.submit(enc);
            let z: Vec<f64> = gpu.read::<f32>(&zb, n).unwrap().iter().map(|&v| v as f64).collect();
            let st0: Vec<f64> = gpu
                .read::<f32>(mg.stencils(0), cells * mg.stencil_len() as usize)
                .unwrap()
                .iter()
                .map(|&v| v as f64)
                .collect();
            let radius = transfer.cell_radius();
            if transfer == Transfer::Smoothed {
                let want = smoothed_galerkin(&k, &class, &ps, &layout);
                let top = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let err = st0.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / top;
                assert!(err < 1e-4, "{dim:?}: the smoothed cell operator differs from P_s^T K P_s by {err:e}");
            }
            let lv = Levels::new(layout, st0, radius);
            // The particle operator, on the host, through the GPU (tested
            // against its own twin elsewhere).
            let apply_a = |x: &[f64]| -> Vec<f64> {
                let xb = gpu.storage_init("x", &x.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
                let yb = gpu.storage("y", n as u64 * 4).unwrap();
                let mut enc = gpu.encoder("A x");
                op.apply(gpu, &mut enc, &xb, &yb).unwrap();
                gpu.submit(enc);
                gpu.read::<f32>(&yb, n).unwrap().iter().map(|&v| v as f64).collect()
            };
            let coarse = |v: &[f64], z: &mut [f64]| {
                let mut b = vec![0.0; cells];
                for i in 0..n {
                    for &(c, p) in prolongator(&ps, transfer, &class, &cell_start, i).iter() {
                        b[c] += p * v[i];
                    }
                }
                let e = lv.cycle(0, &b, &opts);
                let scale = if transfer == Transfer::Smoothed { 1.0 } else { opts.scale as f64 };
                for i in 0..n {
                    for &(c, p) in prolongator(&ps, transfer, &class, &cell_start, i).iter() {
                        z[i] += scale * p * e[c];
                    }
                }
            };
            let w = if form == Form::Additive { 1.0 } else { transfer.particle_omega(opts.omega) as f64 };
            let mut want: Vec<f64> = (0..n).map(|i| w * dinv[i] * r64[i]).collect();
            match form {
                Form::Additive => coarse(&r64, &mut want),
                Form::Multiplicative => {
                    for _ in 0..transfer.particle_visits() {
                        let az = apply_a(&want);
                        let t: Vec<f64> = (0..n).map(|i| r64[i] - az[i]).collect();
                        coarse(&t, &mut want);
                    }
                    let az = apply_a(&want);
                    for i in 0..n {
                        want[i] += w * dinv[i] * (r64[i] - az[i]);
                    }
                }
            }
            let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = z.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / scale;
            assert!(
                err < 2e-3,
                "{dim:?} {form:?} {cycle:?}: M^-1 r differs from the twin by {err:e} (levels {})",
                mg.levels()
            );
        }
    }
}

/// The 1D Neumann Laplacian is singular; with a right-hand side outside its
/// range no x solves it. CG stops on stagnation well before max_iter and
/// reports failure, with a finite residual.
#[test]
fn a_singular_inconsistent_system_is_reported_not_looped_on() {
    let gpu = gpu();
    let n = 400usize;
    let (mut rs, mut col, mut val) = (vec![0u32], Vec::new(), Vec::new());
    for i in 0..n {
        let mut row = vec![(i, 0.0f32)];
        for j in [i.wrapping_sub(1), i + 1] {
            if j < n {
                row.push((j, -1.0));
                row[0].1 += 1.0;
            }
        }
        row.sort_by_key(|e| e.0);
        for (j, v) in row {
            col.push(j as u32);
            val.push(v);
        }
        rs.push(col.len() as u32);
    }
    let a = CsrMatrix::new(gpu, &rs, &col, &val).unwrap();
    let b = gpu.storage_init("b", &vec![1.0f32; n]).unwrap();
    let x = gpu.storage("x", n as u64 * 4).unwrap();
    let jacobi = Jacobi::new(gpu, n as u32).unwrap();
    let stats =
        Cg::new(gpu, n as u32).unwrap().solve(gpu, &a, &jacobi, &b, &x, SolveOptions::new(1e-6, 20_000)).unwrap();
    assert!(!stats.converged && stats.iterations < 20_000 && stats.true_residual.is_finite(), "{stats:?}");
    assert!(stats.true_residual > 0.5, "a residual below |b| would mean a solution exists: {stats:?}");
}
