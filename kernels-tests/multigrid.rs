//! The cell multigrid preconditioner (particle restriction, Galerkin
//! coarsening, Jacobi smoothing, dense bottom solve, prolongation, both
//! forms, V- and W-cycles) against a plain-Rust cycle on the same level-0 stencils, and a
//! singular system reported rather than looped on.
#![allow(clippy::needless_range_loop)] // index loops mirror the kernels
use wgsph::linalg::multigrid::{level_layouts, FREE_ROW};
use wgsph::linalg::{CellLayout, CellMultigrid, CellOperator, Cg, CsrMatrix, Cycle, Form, Jacobi, MgOptions, Operator};
use wgsph::linalg::{Preconditioner, SolveOptions};
use wgsph::Dim;

use crate::common::{gpu, Rng};
use crate::isph::{assembled, disturbed, tank, Assembled};

struct Levels {
    layouts: Vec<CellLayout>,
    stencils: Vec<Vec<f64>>,
    s: usize,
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

fn offset(d: usize, k: usize) -> [i64; 3] {
    let mut o = [0i64; 3];
    let mut rem = k;
    for item in o.iter_mut().take(d) {
        *item = (rem % 3) as i64 - 1;
        rem /= 3;
    }
    o
}

fn apply(l: &CellLayout, st: &[f64], s: usize, x: &[f64]) -> Vec<f64> {
    let d = l.dim.n();
    (0..x.len())
        .map(|i| {
            let c = cell(l, i);
            (0..s)
                .filter_map(|k| {
                    let o = offset(d, k);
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
    fn new(base: CellLayout, st0: Vec<f64>) -> Self {
        let d = base.dim.n();
        let s = 3usize.pow(d as u32);
        let layouts = level_layouts(base);
        let mut stencils = vec![st0];
        for w in layouts.windows(2) {
            let (f, c) = (&w[0], &w[1]);
            let fs = stencils.last().unwrap();
            let mut cs = vec![0.0; c.cells() as usize * s];
            for i in 0..f.cells() as usize {
                let fc = cell(f, i);
                let pi = parent(f, c, i);
                let pc = cell(c, pi);
                for k in 0..s {
                    let o = offset(d, k);
                    let nb = [fc[0] + o[0], fc[1] + o[1], fc[2] + o[2]];
                    if key(f, nb).is_none() {
                        continue;
                    }
                    let po = [(nb[0] >> 1) - pc[0], (nb[1] >> 1) - pc[1], (nb[2] >> 1) - pc[2]];
                    let idx: usize = (0..d).map(|a| (po[a] + 1) as usize * 3usize.pow(a as u32)).sum();
                    cs[pi * s + idx] += fs[i * s + k];
                }
            }
            stencils.push(cs);
        }
        Self { layouts, stencils, s }
    }

    fn cycle(&self, l: usize, b: &[f64], opts: &MgOptions) -> Vec<f64> {
        let lay = &self.layouts[l];
        let st = &self.stencils[l];
        let s = self.s;
        let n = b.len();
        if l + 1 == self.layouts.len() {
            return dense_solve(lay, st, s, b);
        }
        let diag: Vec<f64> = (0..n).map(|i| st[i * s + s / 2]).collect();
        let mut x = vec![0.0; n];
        let smooth = |x: &mut Vec<f64>| {
            for _ in 0..opts.sweeps {
                let ax = apply(lay, st, s, x);
                for i in 0..n {
                    x[i] = if diag[i] > 0.0 { x[i] + opts.omega as f64 * (b[i] - ax[i]) / diag[i] } else { 0.0 };
                }
            }
        };
        smooth(&mut x);
        let next = &self.layouts[l + 1];
        let visits = if l + 2 == self.layouts.len() { 1 } else { opts.cycle.visits() };
        for _ in 0..visits {
            let ax = apply(lay, st, s, &x);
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

/// Exact solve on the coarsest level, dropping empty or null rows as the
/// GPU's Gauss-Jordan does.
fn dense_solve(l: &CellLayout, st: &[f64], s: usize, b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let d = l.dim.n();
    let mut a = vec![vec![0.0; n]; n];
    for i in 0..n {
        let c = cell(l, i);
        for k in 0..s {
            let o = offset(d, k);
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
        let Assembled { state, isph, class, .. } = assembled(&case, &parts);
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
        for (form, cycle) in
            [(Form::Additive, Cycle::V), (Form::Multiplicative, Cycle::V), (Form::Multiplicative, Cycle::W)]
        {
            let opts = MgOptions { form, cycle, sweeps: 2, omega: 0.7, scale: 1.3 };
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
            let lv = Levels::new(layout, st0);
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
                for c in 0..cells {
                    for i in cell_start[c] as usize..cell_start[c + 1] as usize {
                        if class[i] >= FREE_ROW {
                            b[c] += v[i];
                        }
                    }
                }
                let e = lv.cycle(0, &b, &opts);
                for c in 0..cells {
                    for i in cell_start[c] as usize..cell_start[c + 1] as usize {
                        if class[i] >= FREE_ROW {
                            z[i] += opts.scale as f64 * e[c];
                        }
                    }
                }
            };
            let w = if form == Form::Additive { 1.0 } else { opts.omega as f64 };
            let mut want: Vec<f64> = (0..n).map(|i| w * dinv[i] * r64[i]).collect();
            match form {
                Form::Additive => coarse(&r64, &mut want),
                Form::Multiplicative => {
                    let az = apply_a(&want);
                    let t: Vec<f64> = (0..n).map(|i| r64[i] - az[i]).collect();
                    coarse(&t, &mut want);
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
