//! GPU CG, BiCGStab and the CSR operator against plain-Rust twins (f64
//! matrix-vector product, CG, BiCGStab) on a badly scaled 2D Poisson matrix
//! and a non-symmetric convection-diffusion matrix.
use wgsph::gpu::Gpu;
use wgsph::linalg::{Cg, CsrMatrix, FieldSplit, Identity, Jacobi, Operator, Preconditioner, ScalarBlock, SolveOptions};

use crate::common::{gpu, Rng};

struct Csr {
    row_start: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
}

/// D (5-point Dirichlet Laplacian + shift) D with a random diagonal D:
/// symmetric positive definite, and Jacobi has something to fix.
fn poisson(m: usize, rng: &mut Rng) -> Csr {
    let d: Vec<f64> = (0..m * m).map(|_| 10f64.powf(rng.range(-0.5, 0.5))).collect();
    let (mut row_start, mut col, mut val) = (vec![0u32], Vec::new(), Vec::new());
    for i in 0..m {
        for j in 0..m {
            let r = i * m + j;
            let mut push = |c: usize, v: f64| {
                col.push(c as u32);
                val.push(d[r] * v * d[c]);
            };
            if i > 0 {
                push(r - m, -1.0);
            }
            if j > 0 {
                push(r - 1, -1.0);
            }
            push(r, 4.01);
            if j + 1 < m {
                push(r + 1, -1.0);
            }
            if i + 1 < m {
                push(r + m, -1.0);
            }
            row_start.push(col.len() as u32);
        }
    }
    Csr { row_start, col, val }
}

fn mul(a: &Csr, x: &[f64]) -> Vec<f64> {
    (0..a.row_start.len() - 1)
        .map(|i| (a.row_start[i] as usize..a.row_start[i + 1] as usize).map(|k| a.val[k] * x[a.col[k] as usize]).sum())
        .collect()
}

/// Plain CG in f64; returns (x, iterations) at |r|/|b| < tol.
fn cg_twin(a: &Csr, b: &[f64], tol: f64, jacobi: bool) -> (Vec<f64>, u32) {
    let n = b.len();
    let dinv: Vec<f64> = (0..n)
        .map(|i| {
            let k = (a.row_start[i]..a.row_start[i + 1]).find(|&k| a.col[k as usize] as usize == i).unwrap();
            if jacobi {
                1.0 / a.val[k as usize]
            } else {
                1.0
            }
        })
        .collect();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let mut x = vec![0.0; n];
    let mut r = b.to_vec();
    let mut z: Vec<f64> = r.iter().zip(&dinv).map(|(r, d)| r * d).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let bn = dot(b, b).sqrt();
    let mut it = 0;
    while dot(&r, &r).sqrt() / bn >= tol {
        let ap = mul(a, &p);
        let alpha = rz / dot(&p, &ap);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        z = r.iter().zip(&dinv).map(|(r, d)| r * d).collect();
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        it += 1;
    }
    (x, it)
}

#[test]
fn spmv_matches_the_twin() {
    let gpu = gpu();
    let mut rng = Rng::fresh("spmv");
    let a = poisson(37, &mut rng);
    let x: Vec<f32> = (0..37 * 37).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let m = CsrMatrix::new(gpu, &a.row_start, &a.col, &a.val.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let bx = gpu.storage_init("x", &x).unwrap();
    let by = gpu.storage("y", 4 * x.len() as u64).unwrap();
    let mut enc = gpu.encoder("spmv");
    m.apply(gpu, &mut enc, &bx, &by).unwrap();
    gpu.submit(enc);
    let got: Vec<f32> = gpu.read(&by, x.len()).unwrap();
    let want = mul(
        &Csr { val: a.val.iter().map(|&v| v as f32 as f64).collect(), ..a },
        &x.iter().map(|&v| v as f64).collect::<Vec<_>>(),
    );
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!((*g as f64 - w).abs() <= 1e-5 * (1.0 + w.abs()), "row {i}: {g} vs {w}");
    }
}

#[test]
fn cg_converges_like_the_twin_and_reports_failure_honestly() {
    let gpu = gpu();
    let mut rng = Rng::fresh("cg");
    let m = 30;
    let a = poisson(m, &mut rng);
    let n = m * m;
    let b: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let mat = CsrMatrix::new(gpu, &a.row_start, &a.col, &a.val.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let bb = gpu.storage_init("b", &b.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let x = gpu.storage("x", 4 * n as u64).unwrap();
    let cg = Cg::new(gpu, n as u32).unwrap();
    // Above the f32 floor of the true residual for this scaling (~1e-5).
    let tol = 5e-5;
    let mut iterations = Vec::new();
    let pres: [(Box<dyn Preconditioner>, bool); 2] =
        [(Box::new(Identity::new(n as u32)), false), (Box::new(Jacobi::new(gpu, n as u32).unwrap()), true)];
    for (pre, jacobi) in &pres {
        let (pre, jacobi) = (pre.as_ref(), *jacobi);
        let mut enc = gpu.encoder("x0");
        enc.clear_buffer(&x, 0, None);
        gpu.submit(enc);
        let stats = cg.solve(gpu, &mat, pre, &bb, &x, SolveOptions::new(tol as f32, 5000)).unwrap();
        let (x_ref, it_ref) = cg_twin(&a, &b, tol, jacobi);
        // The recurrence stops below tol; the true residual parts from it by
        // f32 rounding, whose order the driver's threads may change.
        assert!(stats.converged && stats.true_residual < 2.0 * tol as f32, "{}: {stats:?}", pre.name());
        // Same algorithm: iteration counts agree up to f32 rounding and the
        // check interval.
        let slack = 5 + it_ref / 10;
        assert!(stats.iterations.abs_diff(it_ref) <= slack, "{}: {} vs twin {it_ref}", pre.name(), stats.iterations);
        let got: Vec<f32> = gpu.read(&x, n).unwrap();
        // |A x - b| / |b| recomputed in f64 on the host.
        let ax = mul(&a, &got.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let res = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt()
            / b.iter().map(|v| v * v).sum::<f64>().sqrt();
        // The reported residual is the true one (f32 rounding aside).
        assert!(
            res < 1.5 * tol && (res - stats.true_residual as f64).abs() < 0.2 * tol,
            "{}: true residual {res}, reported {}",
            pre.name(),
            stats.true_residual
        );
        let err = got.iter().zip(&x_ref).map(|(g, w)| (*g as f64 - w).powi(2)).sum::<f64>().sqrt()
            / x_ref.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(err < 1e-2, "{}: solution differs from the twin by {err}", pre.name());
        iterations.push(stats.iterations);
    }
    assert!(iterations[1] < iterations[0], "Jacobi does not help: {iterations:?}");
    // Too few iterations: an honest "not converged".
    let mut enc = gpu.encoder("x0");
    enc.clear_buffer(&x, 0, None);
    gpu.submit(enc);
    let opts = SolveOptions::new(1e-6, 3);
    let stats = cg.solve(gpu, &mat, pres[1].0.as_ref(), &bb, &x, opts).unwrap();
    assert!(!stats.converged && stats.iterations == 3 && stats.residual > 1e-6, "{stats:?}");
}

/// Convection-diffusion (5-point Laplacian + upwind convection), rows
/// scaled by a random D: non-symmetric, and badly scaled for Jacobi.
fn convection_diffusion(m: usize, rng: &mut Rng) -> Csr {
    let (cx, cy) = (8.0, -5.0);
    let (mut row_start, mut col, mut val) = (vec![0u32], Vec::new(), Vec::new());
    for i in 0..m {
        for j in 0..m {
            let r = i * m + j;
            let d = 10f64.powf(rng.range(-0.5, 0.5));
            let mut push = |c: usize, v: f64| {
                col.push(c as u32);
                val.push(d * v);
            };
            // Upwind: cx > 0 takes the left neighbour, cy < 0 the upper one.
            if i > 0 {
                push(r - m, -1.0);
            }
            if j > 0 {
                push(r - 1, -1.0 - cx / m as f64);
            }
            push(r, 4.0 + cx / m as f64 - cy / m as f64);
            if j + 1 < m {
                push(r + 1, -1.0);
            }
            if i + 1 < m {
                push(r + m, -1.0 + cy / m as f64);
            }
            row_start.push(col.len() as u32);
        }
    }
    Csr { row_start, col, val }
}

/// Plain BiCGStab in f64 with optional Jacobi; returns (x, iterations).
fn bicgstab_twin(a: &Csr, b: &[f64], tol: f64, jacobi: bool) -> (Vec<f64>, u32) {
    let n = b.len();
    let dinv: Vec<f64> = (0..n)
        .map(|i| {
            let k = (a.row_start[i]..a.row_start[i + 1]).find(|&k| a.col[k as usize] as usize == i).unwrap();
            if jacobi {
                1.0 / a.val[k as usize]
            } else {
                1.0
            }
        })
        .collect();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let pre = |v: &[f64]| v.iter().zip(&dinv).map(|(v, d)| v * d).collect::<Vec<f64>>();
    let mut x = vec![0.0; n];
    let mut r = b.to_vec();
    let rhat = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let (mut p, mut v) = (vec![0.0; n], vec![0.0; n]);
    let bn = dot(b, b).sqrt();
    let mut it = 0;
    while dot(&r, &r).sqrt() / bn >= tol && it < 10_000 {
        let rho_new = dot(&rhat, &r);
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        for i in 0..n {
            p[i] = r[i] + beta * (p[i] - omega * v[i]);
        }
        let ph = pre(&p);
        v = mul(a, &ph);
        alpha = rho / dot(&rhat, &v);
        let s: Vec<f64> = (0..n).map(|i| r[i] - alpha * v[i]).collect();
        let sh = pre(&s);
        let t = mul(a, &sh);
        omega = dot(&t, &s) / dot(&t, &t);
        for i in 0..n {
            x[i] += alpha * ph[i] + omega * sh[i];
            r[i] = s[i] - omega * t[i];
        }
        it += 1;
    }
    (x, it)
}

#[test]
fn bicgstab_solves_a_non_symmetric_system_like_the_twin() {
    use wgsph::linalg::BiCgStab;
    let gpu = gpu();
    let mut rng = Rng::fresh("bicgstab");
    let m = 30;
    let n = m * m;
    let a = convection_diffusion(m, &mut rng);
    let b: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let mat = CsrMatrix::new(gpu, &a.row_start, &a.col, &a.val.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let bb = gpu.storage_init("b", &b.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let x = gpu.storage("x", 4 * n as u64).unwrap();
    let solver = BiCgStab::new(gpu, n as u32).unwrap();
    // Row scaling lifts BiCGStab's f32 floor to about 1e-4; ask for a
    // little less than that.
    let tol = 3e-4;
    let mut iterations = Vec::new();
    let pres: [(Box<dyn Preconditioner>, bool); 2] =
        [(Box::new(Identity::new(n as u32)), false), (Box::new(Jacobi::new(gpu, n as u32).unwrap()), true)];
    for (pre, jacobi) in &pres {
        let (pre, jacobi) = (pre.as_ref(), *jacobi);
        let mut enc = gpu.encoder("x0");
        enc.clear_buffer(&x, 0, None);
        gpu.submit(enc);
        let stats = solver.solve(gpu, &mat, pre, &bb, &x, SolveOptions::new(tol as f32, 5000)).unwrap();
        let (x_ref, it_ref) = bicgstab_twin(&a, &b, tol, jacobi);
        assert!(stats.converged, "{}: {stats:?}", pre.name());
        // BiCGStab's path is sensitive to rounding: counts agree loosely,
        // and without the preconditioner the row scaling costs f32 more.
        let slack = if jacobi { 10 + it_ref / 3 } else { 10 + it_ref };
        assert!(stats.iterations.abs_diff(it_ref) <= slack, "{}: {} vs twin {it_ref}", pre.name(), stats.iterations);
        let got: Vec<f32> = gpu.read(&x, n).unwrap();
        let ax = mul(&a, &got.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let bn = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        let res = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt() / bn;
        assert!(res < 1.5 * tol, "{}: true residual {res}, reported {}", pre.name(), stats.residual);
        let err = got.iter().zip(&x_ref).map(|(g, w)| (*g as f64 - w).powi(2)).sum::<f64>().sqrt()
            / x_ref.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(err < 1e-2, "{}: solution differs from the twin by {err}", pre.name());
        iterations.push(stats.iterations);
    }
    assert!(iterations[1] < iterations[0], "Jacobi does not help: {iterations:?}");
    let mut enc = gpu.encoder("x0");
    enc.clear_buffer(&x, 0, None);
    gpu.submit(enc);
    let stats = solver.solve(gpu, &mat, pres[0].0.as_ref(), &bb, &x, SolveOptions::new(1e-6, 2)).unwrap();
    assert!(!stats.converged && stats.iterations == 2, "{stats:?}");
}

/// Asked for more than f32 gives (1e-9 on a plain Poisson matrix applied
/// in product form, whose f32 rounding floors even the double-single
/// iterate's residual), both solvers stop on the floor, not at max_iter,
/// claim no convergence, and report the true residual of the iterate they
/// return (high and low words), which the host confirms in f64.
#[test]
fn solvers_stop_on_the_floor_and_report_its_true_residual() {
    use wgsph::linalg::BiCgStab;
    let gpu = gpu();
    let m = 32;
    let n = m * m;
    let mut rng = Rng::fresh("stall");
    let mut a = poisson(m, &mut rng);
    // Undo the random scaling: plain 5-point Laplacian.
    let (mut k, mut rows) = (0, a.row_start.windows(2).map(|w| w[0]..w[1]).collect::<Vec<_>>().into_iter());
    for (i, range) in rows.by_ref().enumerate() {
        for kk in range {
            a.val[kk as usize] = if a.col[kk as usize] as usize == i { 4.0 } else { -1.0 };
            k += 1;
        }
    }
    assert_eq!(k, a.val.len());
    let mat = CsrMatrix::new(gpu, &a.row_start, &a.col, &a.val.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap();
    let b: Vec<f32> = (0..n).map(|k| (((k / m) as f32 + 0.5) / m as f32 * 3.0).sin()).collect();
    let bb = gpu.storage_init("b", &b).unwrap();
    let x = gpu.storage("x", 4 * n as u64).unwrap();
    let opts = SolveOptions::new(1e-9, 5000);
    let jacobi = Jacobi::new(gpu, n as u32).unwrap();
    let confirmed = |lo: &wgpu::Buffer| {
        let hi: Vec<f32> = gpu.read(&x, n).unwrap();
        let lo: Vec<f32> = gpu.read(lo, n).unwrap();
        let whole: Vec<f64> = hi.iter().zip(&lo).map(|(&h, &l)| h as f64 + l as f64).collect();
        let ax = mul(&a, &whole);
        let r: f64 = ax.iter().zip(&b).map(|(p, &q)| (p - q as f64).powi(2)).sum();
        (r / b.iter().map(|&q| (q as f64).powi(2)).sum::<f64>()).sqrt()
    };
    let cg = Cg::new(gpu, n as u32).unwrap();
    let s_cg = cg.solve(gpu, &mat, &jacobi, &bb, &x, opts).unwrap();
    let host_cg = confirmed(cg.low_words());
    let mut enc = gpu.encoder("x0");
    enc.clear_buffer(&x, 0, None);
    gpu.submit(enc);
    let bi = BiCgStab::new(gpu, n as u32).unwrap();
    let s_bi = bi.solve(gpu, &mat, &jacobi, &bb, &x, opts).unwrap();
    let host_bi = confirmed(bi.low_words());
    for (s, host) in [(s_cg, host_cg), (s_bi, host_bi)] {
        println!("{s:?}, host {host:.3e}");
        assert!(s.on_floor && !s.converged && s.iterations < 5000, "{s:?}");
        assert!(s.true_residual > 1e-9 && s.true_residual < 1e-4, "{s:?}");
        let ratio = host / s.true_residual as f64;
        assert!((0.5..2.0).contains(&ratio), "reported {} but the host finds {host:e}", s.true_residual);
    }
}

/// A block operator of `stride` unknowns per particle whose unknown
/// `component` is the field the scalar `block` couples, rows scaled.
struct Blocks {
    whole: CsrMatrix,
    block: CsrMatrix,
    scale: wgpu::Buffer,
    stride: u32,
    component: u32,
}

impl Operator for Blocks {
    fn rows(&self) -> u32 {
        self.whole.rows()
    }
    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) -> anyhow::Result<()> {
        self.whole.apply(gpu, enc, x, y)
    }
    fn inverse_diagonal(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        self.whole.inverse_diagonal(gpu, enc, out)
    }
    fn scalar_block(&self) -> Option<ScalarBlock<'_>> {
        Some(ScalarBlock { op: &self.block, stride: self.stride, component: self.component, scale: &self.scale })
    }
}

/// The field split's z = D^-1 r, with the block's field replaced by
/// M^-1 (r's field / scale), against the twin (M: Jacobi on the block).
#[test]
fn field_split_matches_the_twin() {
    let gpu = gpu();
    let mut rng = Rng::fresh("field split");
    for (m, stride, component) in [(7, 3, 2), (5, 4, 0), (1, 3, 1)] {
        let block = poisson(m, &mut rng);
        let particles = m * m;
        let n = particles * stride;
        let diag: Vec<f64> = (0..n).map(|_| rng.range(0.5, 4.0)).collect();
        let whole = Csr { row_start: (0..=n as u32).collect(), col: (0..n as u32).collect(), val: diag.clone() };
        let scale: Vec<f32> = (0..particles).map(|_| rng.range(0.5, 2.0) as f32).collect();
        let r: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let gpu_csr = |a: &Csr| {
            CsrMatrix::new(gpu, &a.row_start, &a.col, &a.val.iter().map(|&v| v as f32).collect::<Vec<_>>()).unwrap()
        };
        let op = Blocks {
            whole: gpu_csr(&whole),
            block: gpu_csr(&block),
            scale: gpu.storage_init("scale", &scale).unwrap(),
            stride: stride as u32,
            component: component as u32,
        };
        let inner = Box::new(Jacobi::new(gpu, particles as u32).unwrap());
        let split = FieldSplit::new(gpu, "field split", n as u32, particles as u32, inner).unwrap();
        split.setup(gpu, &op).unwrap();
        let (rb, z) = (gpu.storage_init("r", &r).unwrap(), gpu.storage("z", 4 * n as u64).unwrap());
        let mut enc = gpu.encoder("field split");
        split.apply(gpu, &mut enc, &op, &rb, &z).unwrap();
        gpu.submit(enc);
        let got: Vec<f32> = gpu.read(&z, n).unwrap();
        let block_diag = |k: usize| {
            (block.row_start[k]..block.row_start[k + 1])
                .map(|e| e as usize)
                .find(|&e| block.col[e] as usize == k)
                .map(|e| block.val[e])
                .unwrap()
        };
        for i in 0..n {
            let (k, c) = (i / stride, i % stride);
            let want =
                if c == component { r[i] as f64 / scale[k] as f64 / block_diag(k) } else { r[i] as f64 / diag[i] };
            assert!((got[i] as f64 - want).abs() <= 1e-6 * want.abs().max(1e-3), "m {m} row {i}: {} vs {want}", got[i]);
        }
    }
}
