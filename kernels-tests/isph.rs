//! The ISPH pressure Poisson equation on the GPU (row classes, right-hand
//! side, diagonal, matrix-free operator, cell Galerkin product) against the
//! f64 host twin `sph::pressure::host`, on a jittered, moving tank of water.
#![allow(clippy::needless_range_loop)] // index loops mirror the kernels
use wgsph::case::{build_particles, parse, Case};
use wgsph::gpu::Gpu;
use wgsph::grid::Neighbours;
use wgsph::linalg::{CellOperator, Operator};
use wgsph::particles::HostParticles;
use wgsph::sph::isph::Isph;
use wgsph::sph::pressure::host;
use wgsph::sph::SphState;
use wgsph::Dim;

use crate::common::{gpu, Rng, STRATEGIES};

pub fn tank(dim: Dim, dx: f64, extra: &str) -> Case {
    let (lo, hi, g, flo, fhi, tlo, thi) = match dim {
        Dim::Two => {
            ("[-0.1, -0.1]", "[0.5, 0.4]", "[0.0, -9.81]", "[0.0, 0.0]", "[0.4, 0.2]", "[0.0, 0.0]", "[0.4, 0.3]")
        }
        Dim::Three => (
            "[-0.1, -0.1, -0.1]",
            "[0.3, 0.3, 0.3]",
            "[0.0, 0.0, -9.81]",
            "[0.0, 0.0, 0.0]",
            "[0.2, 0.2, 0.12]",
            "[0.0, 0.0, 0.0]",
            "[0.2, 0.2, 0.2]",
        ),
    };
    let text = format!(
        "dim = {}\ndx = {dx}\n[domain]\nlo = {lo}\nhi = {hi}\n[physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = {g}\n\
         [scheme]\ntype = \"isph\"\n{extra}\n[time]\nend = 1.0\n[[fluid]]\nlo = {flo}\nhi = {fhi}\n\
         [[wall]]\ntype = \"tank\"\nlo = {tlo}\nhi = {thi}\n",
        dim.n()
    );
    let c: Case = parse(&text, &[]).unwrap();
    c.validate().unwrap();
    c
}

/// Fluid positions jittered by up to 10 % of dx and random velocities, and
/// two drops of spray above the surface.
pub fn disturbed(rng: &mut Rng, case: &Case) -> HostParticles {
    let mut host = build_particles(case, u64::MAX, 0).unwrap();
    let top = case.fluid[0].hi[case.dim - 1];
    for k in 0..2 {
        let mut p = [0.05 + 0.1 * k as f64, 0.05, 0.0];
        p[case.dim - 1] = top + 0.05;
        host.push(p, [0.0; 3], 1000.0, host.mass[0], wgsph::particles::Kind::Fluid);
    }
    for i in 0..host.len() {
        if host.kind[i] == 0 {
            for a in 0..case.dim {
                host.pos[i][a] += rng.range(-0.1, 0.1) * case.dx;
                host.vel[i][a] = rng.range(-0.2, 0.2) as f32;
            }
        }
    }
    host
}

/// A case's first PPE, assembled on the GPU, with its f64 host twin built
/// from the downloaded particles and the GPU's row classes.
pub struct Assembled {
    pub state: SphState<'static>,
    pub isph: Isph,
    pub down: HostParticles,
    pub class: Vec<u32>,
    pub host: host::HostPpe,
}

pub fn assembled(case: &Case, parts: &HostParticles) -> Assembled {
    assembled_under(case, parts, Neighbours::chosen())
}

/// As `assembled`, walking neighbours with `neighbours`.
pub fn assembled_under(case: &Case, parts: &HostParticles, neighbours: Neighbours) -> Assembled {
    let gpu = gpu();
    let mut state = SphState::new(gpu, case, parts).unwrap();
    state.neighbours = neighbours;
    let mut isph = Isph::new(gpu, case, &state).unwrap();
    let dt = isph.time_step(gpu, &mut state, 1.0).unwrap();
    isph.predict_and_assemble(gpu, &mut state, dt).unwrap();
    let (down, class, host) = host_twin(&state, &isph);
    Assembled { state, isph, down, class, host }
}

/// The assembled system's particles, row classes and f64 host twin.
fn host_twin(state: &SphState, isph: &Isph) -> (HostParticles, Vec<u32>, host::HostPpe) {
    let gpu = gpu();
    let n = state.set.n as usize;
    let down = state.set.download(gpu).unwrap();
    let class: Vec<u32> = gpu.read(&isph.ppe.row_class, n).unwrap();
    let rho: Vec<f64> = down.density.iter().map(|&x| x as f64).collect();
    let host = host::assemble(&down, state.set.dim, isph.params(), &rho, &class);
    (down, class, host)
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-30);
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

const CORRECTED: &str = "laplacian = \"corrected\"\n[scheme.solver]\nmethod = \"bicgstab\"";

fn check_assembly(dim: Dim, corrected: bool) {
    for neighbours in STRATEGIES {
        check_assembly_under(dim, corrected, neighbours);
    }
}

fn check_assembly_under(dim: Dim, corrected: bool, neighbours: Neighbours) {
    let gpu = gpu();
    let case = tank(dim, if dim == Dim::Two { 0.02 } else { 0.025 }, if corrected { CORRECTED } else { "" });
    let mut rng = Rng::fresh(&format!("isph assembly {dim:?} ({neighbours})"));
    let parts = disturbed(&mut rng, &case);
    let Assembled { state, isph, down, class, host: m } = assembled_under(&case, &parts, neighbours);
    let n = state.set.n as usize;
    let rhs: Vec<f32> = gpu.read(&isph.ppe.rhs, n).unwrap();
    let dinv: Vec<f32> = gpu.read(&isph.ppe.inv_diag, n).unwrap();
    let prm = *isph.params();
    let (density, host_class) = host::classes(&down, dim, &prm);
    let gpu_rho: Vec<f64> = down.density.iter().map(|&x| x as f64).collect();
    assert!(max_rel(&gpu_rho, &density) < 1e-5, "{dim:?}: densities differ");
    // A density within rounding of the threshold may classify either way.
    let differ = class.iter().zip(&host_class).filter(|(a, b)| a != b).count();
    assert!(differ <= 1, "{dim:?}: {differ} row classes differ");
    for c in [host::ROW_SURFACE, host::ROW_FLUID, host::ROW_WALL, host::ROW_INACTIVE] {
        assert!(class.contains(&c), "{dim:?}: no row of class {c}");
    }
    let rhs: Vec<f64> = rhs.iter().map(|&x| x as f64).collect();
    assert!(max_rel(&rhs, &m.rhs) < 1e-4, "{dim:?}: rhs differs by {}", max_rel(&rhs, &m.rhs));
    let diag: Vec<f64> = dinv.iter().map(|&x| 1.0 / x as f64).collect();
    assert!(max_rel(&diag, &m.diagonal()) < 1e-5, "{dim:?}: diagonal differs");

    // Operator apply on a random vector.
    let x: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let xb = gpu.storage_init("x", &x).unwrap();
    let yb = gpu.storage("y", n as u64 * 4).unwrap();
    let op = isph.ppe.operator(&state, &isph.uniform);
    let mut enc = gpu.encoder("apply");
    op.apply(gpu, &mut enc, &xb, &yb).unwrap();
    gpu.submit(enc);
    let y: Vec<f64> = gpu.read::<f32>(&yb, n).unwrap().iter().map(|&v| v as f64).collect();
    let want = m.apply(&x.iter().map(|&v| v as f64).collect::<Vec<_>>());
    assert!(max_rel(&y, &want) < 1e-4, "{dim:?}: apply differs by {}", max_rel(&y, &want));
    if corrected {
        let ls: Vec<f32> = gpu.read(&isph.ppe.ls, n * 10).unwrap();
        let rows = (0..n).filter(|&i| class[i] == host::ROW_FLUID).count();
        let built = (0..n).filter(|&i| ls[i * 10 + 9] > 0.5).count();
        assert!(built * 10 >= rows * 9, "{dim:?}: only {built} of {rows} fluid rows are corrected");
    }

    // The twin's rows by the background cells: per free row its couplings
    // to the 3^d cells around its own (K P), and their sums over each
    // cell's free rows (R K P, the Galerkin stencils).
    let layout = op.layout();
    let s = 3usize.pow(dim.n() as u32);
    let cells = layout.cells() as usize;
    let cell_start: Vec<u32> = gpu.read(state.sort.cell_start(), cells + 1).unwrap();
    let cell_of_row = |r: usize| cell_start.partition_point(|&c| c as usize <= r) - 1;
    let (mut want_rows, mut want_cells) = (vec![0.0f64; n * s], vec![0.0f64; cells * s]);
    let d = dim.n();
    for i in 0..n {
        if class[i] < host::ROW_FLUID {
            continue;
        }
        let ci = cell_of_row(i);
        for k in m.row_start[i] as usize..m.row_start[i + 1] as usize {
            let cj = cell_of_row(m.col[k] as usize);
            // Offset index from the keys' decomposition.
            let mut idx = 0;
            let mut mul = 1;
            for a in 0..d {
                let coord = |c: usize| (c as u32 / layout.strides[a]) % layout.dims[a];
                let o = coord(cj) as i64 - coord(ci) as i64;
                assert!(o.abs() <= 1);
                idx += ((o + 1) as usize) * mul;
                mul *= 3;
            }
            want_rows[i * s + idx] += m.val[k];
            want_cells[ci * s + idx] += m.val[k];
        }
    }
    let read = |b: &wgpu::Buffer, len: usize| -> Vec<f64> {
        gpu.read::<f32>(b, len).unwrap().iter().map(|&v| v as f64).collect()
    };
    let rows_out = gpu.storage("couplings", (n * s) as u64 * 4).unwrap();
    let mut enc = gpu.encoder("couplings");
    assert!(op.has_particle_couplings());
    op.particle_couplings(gpu, &mut enc, &rows_out);
    gpu.submit(enc);
    let got = read(&rows_out, n * s);
    assert!(max_rel(&got, &want_rows) < 1e-4, "{dim:?}: row couplings differ by {}", max_rel(&got, &want_rows));
    if corrected {
        // The cell operator stays Shao-Lo's (symmetric, for the hierarchy).
        return;
    }
    let out = gpu.storage("stencils", (cells * s) as u64 * 4).unwrap();
    let mut enc = gpu.encoder("galerkin");
    op.galerkin(gpu, &mut enc, &out);
    gpu.submit(enc);
    let got = read(&out, cells * s);
    assert!(max_rel(&got, &want_cells) < 1e-4, "{dim:?}: Galerkin stencils differ by {}", max_rel(&got, &want_cells));
}

#[test]
fn ppe_assembly_apply_and_galerkin_match_the_twin_2d() {
    check_assembly(Dim::Two, false);
}

#[test]
fn ppe_assembly_apply_and_galerkin_match_the_twin_3d() {
    check_assembly(Dim::Three, false);
}

#[test]
fn corrected_ppe_assembly_and_apply_match_the_twin_2d() {
    check_assembly(Dim::Two, true);
}

#[test]
fn corrected_ppe_assembly_and_apply_match_the_twin_3d() {
    check_assembly(Dim::Three, true);
}

/// The corrected Laplacian is exact for quadratic fields on the jittered
/// tank (analytic reference: -grad^2 phi = -2 tr C for phi = x^T C x + b.x)
/// at every fluid row away from the free surface, where the Shao-Lo one
/// misses by tens of per cent.
fn check_quadratic(dim: Dim) {
    let gpu = gpu();
    let d = dim.n();
    let mut errors = Vec::new();
    for corrected in [false, true] {
        let case = tank(dim, if dim == Dim::Two { 0.02 } else { 0.025 }, if corrected { CORRECTED } else { "" });
        let mut rng = Rng::fresh(&format!("isph quadratic {dim:?}"));
        let parts = disturbed(&mut rng, &case);
        let Assembled { state, isph, down, class, .. } = assembled(&case, &parts);
        let n = state.set.n as usize;
        let c = [[3.0, -0.5, 0.25], [-0.5, 2.0, 0.75], [0.25, 0.75, 1.5]];
        let trace: f64 = (0..d).map(|a| c[a][a]).sum();
        let phi = |x: &[f64; 3]| -> f64 {
            (0..d).map(|a| (0..d).map(|b| x[a] * c[a][b] * x[b]).sum::<f64>() + (a as f64 + 1.0) * x[a]).sum()
        };
        let x: Vec<f32> = (0..n).map(|i| phi(&down.pos[i]) as f32).collect();
        let xb = gpu.storage_init("x", &x).unwrap();
        let yb = gpu.storage("y", n as u64 * 4).unwrap();
        let op = isph.ppe.operator(&state, &isph.uniform);
        let mut enc = gpu.encoder("apply");
        op.apply(gpu, &mut enc, &xb, &yb).unwrap();
        gpu.submit(enc);
        let y: Vec<f32> = gpu.read(&yb, n).unwrap();
        // Interior rows: every fluid row whose support holds no surface or
        // spray row and no vacuum term.
        let vacuum: Vec<f32> = gpu.read(&isph.ppe.vacuum, n).unwrap();
        let h = case.h();
        let interior: Vec<usize> = (0..n)
            .filter(|&i| {
                class[i] == host::ROW_FLUID
                    && vacuum[i] == 0.0
                    && (0..n).all(|j| {
                        let r2: f64 = (0..d).map(|a| (down.pos[i][a] - down.pos[j][a]).powi(2)).sum();
                        r2 >= 4.0 * h * h || class[j] >= host::ROW_FLUID
                    })
            })
            .collect();
        let fluid = class.iter().filter(|&&c| c == host::ROW_FLUID).count();
        assert!(interior.len() > fluid / 4, "{dim:?}: only {} of {fluid} fluid rows are interior", interior.len());
        let worst = interior.iter().map(|&i| (y[i] as f64 + 2.0 * trace).abs() / (2.0 * trace)).fold(0.0, f64::max);
        errors.push(worst);
    }
    println!("{dim:?}: worst relative error of -grad^2 phi: Shao-Lo {:.3e}, corrected {:.3e}", errors[0], errors[1]);
    assert!(errors[1] < 2e-3, "{dim:?}: the corrected Laplacian misses a quadratic by {:.2e}", errors[1]);
    assert!(errors[0] > 10.0 * errors[1], "{dim:?}: Shao-Lo is as exact as the correction ({errors:?})");
}

#[test]
fn corrected_laplacian_is_exact_for_quadratics_2d() {
    check_quadratic(Dim::Two);
}

#[test]
fn corrected_laplacian_is_exact_for_quadratics_3d() {
    check_quadratic(Dim::Three);
}

/// The f64 solution of the hydrostatic tank's first PPE is rho0 g (H - y)
/// within a few per cent (the discrete Laplacian is not exact next to the
/// surface); a diagnostic that the system itself, not the solver, is right.
#[test]
fn hydrostatic_ppe_solution_is_hydrostatic() {
    let case = tank(Dim::Two, 0.02, "alpha = 0.0");
    let parts = build_particles(&case, u64::MAX, 0).unwrap();
    let Assembled { state, down, class, host: m, .. } = assembled(&case, &parts);
    let n = state.set.n as usize;
    let (p, it) = host::cg(&m, &m.rhs, 1e-10, 10_000);
    let mut worst: f64 = 0.0;
    let mut rows = std::collections::BTreeMap::new();
    for i in 0..n {
        if class[i] != host::ROW_INACTIVE {
            let e = rows.entry(((down.pos[i][1] + 0.5) / 0.02) as i64).or_insert((0.0, 0.0, 0, 0));
            e.0 += p[i];
            e.1 += 1000.0 * 9.81 * (0.2 - down.pos[i][1]);
            e.2 += 1;
            e.3 = class[i];
        }
    }
    for (k, (p, e, c, cls)) in rows {
        println!("row {k}: p {:.1} exact {:.1} ({c} particles, class {cls})", p / c as f64, e / c as f64);
    }
    for i in 0..n {
        if class[i] == host::ROW_FLUID && down.pos[i][1] < 0.12 {
            let exact = 1000.0 * 9.81 * (0.2 - down.pos[i][1]);
            worst = worst.max((p[i] - exact).abs() / exact);
        }
    }
    println!("f64 CG: {it} iterations, worst relative error below y = 0.12: {worst:.4}");
    assert!(worst < 0.015, "{worst}");
}

/// On a real PPE (jittered, moving tank with spray), CG with Jacobi and
/// with both forms of the cell multigrid, and BiCGStab with the multigrid,
/// reach the f64 twin's solution; the multigrid needs fewer iterations.
#[test]
fn multigrid_pcg_beats_jacobi_and_reaches_the_twin_solution() {
    use wgsph::linalg::{BiCgStab, CellMultigrid, Cg, Form, Jacobi, MgOptions, Preconditioner, SolveOptions};
    let gpu = gpu();
    let case = tank(Dim::Two, 0.01, "");
    let mut rng = Rng::fresh("isph solve");
    let parts = disturbed(&mut rng, &case);
    let Assembled { state, isph, host: m, .. } = assembled(&case, &parts);
    let n = state.set.n as usize;
    let (want, _) = host::cg(&m, &m.rhs, 1e-12, 20_000);
    let op = isph.ppe.operator(&state, &isph.uniform);
    let layout = op.layout();
    let mg = |form| CellMultigrid::new(gpu, n as u32, layout, MgOptions { form, ..MgOptions::default() }).unwrap();
    let pres: Vec<Box<dyn Preconditioner>> = vec![
        Box::new(Jacobi::new(gpu, n as u32).unwrap()),
        Box::new(mg(Form::Multiplicative)),
        Box::new(mg(Form::Additive)),
    ];
    let cg = Cg::new(gpu, n as u32).unwrap();
    let bicg = BiCgStab::new(gpu, n as u32).unwrap();
    let x = gpu.storage("x", n as u64 * 4).unwrap();
    let opts = SolveOptions::new(1e-6, 3000);
    let mut iterations = Vec::new();
    for (k, pre) in pres.iter().enumerate() {
        for bi in [false, true] {
            if bi && k != 1 {
                continue;
            }
            let mut enc = gpu.encoder("x0");
            enc.clear_buffer(&x, 0, None);
            gpu.submit(enc);
            let stats = if bi {
                bicg.solve(gpu, &op, pre.as_ref(), &isph.ppe.rhs, &x, opts)
            } else {
                cg.solve(gpu, &op, pre.as_ref(), &isph.ppe.rhs, &x, opts)
            }
            .unwrap();
            let got: Vec<f64> = gpu.read::<f32>(&x, n).unwrap().iter().map(|&v| v as f64).collect();
            let err = max_rel(&got, &want);
            println!("{} (bicgstab {bi}): {stats:?}, max error {err:.3e}", pre.name());
            assert!(stats.converged, "{}: {stats:?}", pre.name());
            assert!(err < 1e-4, "{}: solution differs from the f64 twin by {err:e}", pre.name());
            if !bi {
                iterations.push(stats.iterations);
            }
        }
    }
    assert!(iterations[1] * 2 <= iterations[0] && iterations[2] * 2 <= iterations[0], "{iterations:?}");
}

/// The true residual a solve reports is that of its double-single iterate
/// (the pressure plus the solver's low words): on the bench's dam break
/// five steps after release (7 600 rows), below tol = 1e-6 by the f64
/// twin's matrix too, where the f32 pressure alone sits well above it.
#[test]
fn the_reported_true_residual_is_the_twins_and_meets_the_tolerance() {
    use wgsph::linalg::{CellMultigrid, Cg, MgOptions, SolveOptions};
    use wgsph::sph::Scheme;
    let gpu = gpu();
    let case = wgsph::bench::dam_break_case(Dim::Two, 7_000, "type = \"isph\"").unwrap();
    let parts = wgsph::case::build_particles(&case, u32::MAX as u64 / 4, 0).unwrap();
    let mut state = SphState::new(gpu, &case, &parts).unwrap();
    let mut isph = Isph::new(gpu, &case, &state).unwrap();
    for _ in 0..5 {
        isph.step(gpu, &mut state, 1.0).unwrap();
    }
    let dt = isph.time_step(gpu, &mut state, 1.0).unwrap();
    isph.predict_and_assemble(gpu, &mut state, dt).unwrap();
    let n = state.set.n as usize;
    let (_, _, m) = host_twin(&state, &isph);
    let op = isph.ppe.operator(&state, &isph.uniform);
    let pre = CellMultigrid::new(gpu, n as u32, op.layout(), MgOptions::default()).unwrap();
    let cg = Cg::new(gpu, n as u32).unwrap();
    let x = gpu.storage("x", n as u64 * 4).unwrap();
    let tol = 1e-6;
    let stats = cg.solve(gpu, &op, &pre, &isph.ppe.rhs, &x, SolveOptions::new(tol, 500)).unwrap();
    let read = |b: &wgpu::Buffer| -> Vec<f64> { gpu.read::<f32>(b, n).unwrap().iter().map(|&v| v as f64).collect() };
    let (hi, lo, b) = (read(&x), read(cg.low_words()), read(&isph.ppe.rhs));
    let relative = |x: &[f64]| {
        let kx = m.apply(x);
        let r: f64 = kx.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum();
        (r / b.iter().map(|q| q * q).sum::<f64>()).sqrt()
    };
    let whole: Vec<f64> = hi.iter().zip(&lo).map(|(h, l)| h + l).collect();
    let (twin, f32_alone) = (relative(&whole), relative(&hi));
    println!("{n} rows: {stats:?}; twin: {twin:.3e}, f32 pressure alone {f32_alone:.3e}");
    assert!(stats.converged && stats.true_residual < tol, "{stats:?}");
    // The twin assembles K in f64 where the GPU does in f32: they differ by a few 1e-7.
    assert!(twin < 1.5 * tol as f64, "the twin's true residual {twin:e} is above tol");
    assert!(f32_alone > 5.0 * tol as f64, "the f32 pressure alone reaches tol: pick a harder system ({f32_alone:e})");
}

/// The PPE operator with its row couplings hidden: the multigrid then
/// applies the operator for the residual after its coarse correction.
struct Uncoupled<'a>(&'a wgsph::sph::pressure::PpeOperator<'a>);

impl Operator for Uncoupled<'_> {
    fn rows(&self) -> u32 {
        self.0.rows()
    }
    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
    ) -> anyhow::Result<()> {
        self.0.apply(gpu, enc, x, y)
    }
    fn inverse_diagonal(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        self.0.inverse_diagonal(gpu, enc, out)
    }
    fn cells(&self) -> Option<&dyn CellOperator> {
        Some(self)
    }
}

impl CellOperator for Uncoupled<'_> {
    fn layout(&self) -> wgsph::linalg::CellLayout {
        self.0.layout()
    }
    fn cell_start(&self) -> &wgpu::Buffer {
        self.0.cell_start()
    }
    fn row_class(&self) -> &wgpu::Buffer {
        self.0.row_class()
    }
    fn galerkin(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        self.0.galerkin(gpu, enc, out)
    }
}

/// `mg_coupled`: the multiplicative multigrid's residual after the coarse
/// correction from the stored row couplings (t -= scale K P x) gives the
/// preconditioned vector the operator apply gives (r - K z), in 2D and 3D,
/// for both Laplacians.
#[test]
fn multigrid_residual_from_row_couplings_is_the_applied_one() {
    use wgsph::linalg::{CellMultigrid, MgOptions, Preconditioner};
    let gpu = gpu();
    for (dim, extra) in [(Dim::Two, ""), (Dim::Three, ""), (Dim::Two, CORRECTED), (Dim::Three, CORRECTED)] {
        let case = tank(dim, if dim == Dim::Two { 0.01 } else { 0.025 }, extra);
        let mut rng = Rng::fresh(&format!("mg couplings {dim:?} {extra}"));
        let parts = disturbed(&mut rng, &case);
        let Assembled { state, isph, .. } = assembled(&case, &parts);
        let n = state.set.n as usize;
        let op = isph.ppe.operator(&state, &isph.uniform);
        let plain = Uncoupled(&op);
        let r: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let rb = gpu.storage_init("r", &r).unwrap();
        let mut z = Vec::new();
        for a in [&op as &dyn Operator, &plain] {
            let mg = CellMultigrid::new(gpu, n as u32, op.layout(), MgOptions::default()).unwrap();
            mg.setup(gpu, a).unwrap();
            let zb = gpu.storage("z", n as u64 * 4).unwrap();
            let mut enc = gpu.encoder("mg apply");
            mg.apply(gpu, &mut enc, a, &rb, &zb).unwrap();
            gpu.submit(enc);
            z.push(gpu.read::<f32>(&zb, n).unwrap().iter().map(|&v| v as f64).collect::<Vec<_>>());
        }
        let diff = max_rel(&z[0], &z[1]);
        assert!(diff < 1e-4, "{dim:?} {extra}: the coupled residual's z differs by {diff:e}");
    }
}

/// A tank closed on every side and full to the lid has no free surface:
/// the pressure is fixed only up to a constant, and the run says so.
#[test]
fn a_pressure_system_without_free_surface_is_refused() {
    use wgsph::sph::Scheme;
    let gpu = gpu();
    let text =
        "dim = 2\ndx = 0.02\n[domain]\nlo = [-0.1, -0.1]\nhi = [0.5, 0.4]\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
                gravity = [0.0, -9.81]\n[scheme]\ntype = \"isph\"\n[time]\nend = 1.0\n[[fluid]]\nlo = [0.0, 0.0]\n\
                hi = [0.4, 0.2]\n[[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\nopen_top = false\n";
    let case: Case = parse(text, &[]).unwrap();
    case.validate().unwrap();
    let parts = build_particles(&case, u64::MAX, 0).unwrap();
    let mut state = SphState::new(gpu, &case, &parts).unwrap();
    let mut isph = Isph::new(gpu, &case, &state).unwrap();
    let err = isph.step(gpu, &mut state, 1.0).unwrap_err().to_string();
    assert!(err.contains("no free surface") && err.contains("open_top"), "{err}");
}

/// The ISPH predictor (`isph_viscous.wgsl` rates, `isph_advance.wgsl`
/// v* = vⁿ + dt a) against its formula in f64 with neighbours by brute
/// force: a_i = Σ_j 2ν m_j/ρ0 F_ij r²/(r² + η²)(v_i − v_j) + g, walls no-slip
/// at rest.
#[test]
fn predictor_matches_the_twin() {
    let mut rng = Rng::fresh("isph predictor");
    for dim in [Dim::Two, Dim::Three] {
        let mut c = tank(dim, 0.02, "");
        c.physics.nu = 5e-3;
        let host = disturbed(&mut rng, &c);
        let mut state = SphState::new(gpu(), &c, &host).unwrap();
        let mut isph = Isph::new(gpu(), &c, &state).unwrap();
        isph.time_step(gpu(), &mut state, f64::INFINITY).unwrap();
        let before = state.set.download(gpu()).unwrap();
        let dt = 1e-3;
        isph.predict_and_assemble(gpu(), &mut state, dt).unwrap();
        let after = state.set.download(gpu()).unwrap();
        let (d, h, nu) = (dim.n(), c.h(), c.physics.nu);
        let eta2 = 0.01 * h * h;
        let fluid = |j: usize| before.kind[j] == 0;
        let mut moved = 0;
        for i in (0..before.len()).filter(|&i| fluid(i)) {
            let mut a: Vec<f64> = (0..d).map(|k| c.physics.gravity[k]).collect();
            for j in 0..before.len() {
                let r: Vec<f64> = (0..d).map(|k| before.pos[i][k] - before.pos[j][k]).collect();
                let r2: f64 = r.iter().map(|x| x * x).sum();
                if j == i || r2 >= 4.0 * h * h {
                    continue;
                }
                let f = wgsph::sph::wendland_grad(dim, r2.sqrt(), h);
                let w = 2.0 * nu * before.mass[j] as f64 / 1000.0 * f * r2 / (r2 + eta2);
                for k in 0..d {
                    let v_j = if fluid(j) { before.vel[j][k] as f64 } else { 0.0 };
                    a[k] += w * (before.vel[i][k] as f64 - v_j);
                }
            }
            for k in 0..d {
                let want = before.vel[i][k] as f64 + dt * a[k];
                let got = after.vel[i][k] as f64;
                assert!((got - want).abs() <= 2e-6 * (1.0 + want.abs()), "{dim:?} {i} v*[{k}]: {got} vs {want}");
            }
            moved += usize::from((a[d - 1] - c.physics.gravity[d - 1]).abs() > 0.1);
        }
        assert!(moved > 10, "{dim:?}: viscosity changed only {moved} particles' rates");
    }
}

/// The corrector's v^{n+1} = no_penetration(v* - dt/rho0 B^-1 grad p) and
/// drift dt v^{n+1} + Lind's shift against an f64 twin, on a disturbed
/// tank under a hydrostatic pressure with noise.
#[test]
fn corrector_matches_the_twin() {
    let mut rng = Rng::fresh("isph corrector");
    for dim in [Dim::Two, Dim::Three] {
        let c = tank(dim, 0.02, "shifting = 0.5");
        let host_parts = disturbed(&mut rng, &c);
        let mut state = SphState::new(gpu(), &c, &host_parts).unwrap();
        let mut isph = Isph::new(gpu(), &c, &state).unwrap();
        isph.time_step(gpu(), &mut state, f64::INFINITY).unwrap();
        isph.predict_and_assemble(gpu(), &mut state, 1e-3).unwrap();
        let n = state.set.n as usize;
        let mut before = state.set.download(gpu()).unwrap();
        let top = c.fluid[0].hi[c.dim - 1];
        before.pressure = (0..n)
            .map(|i| (1000.0 * 9.81 * (top - before.pos[i][c.dim - 1]) + rng.range(-50.0, 50.0)) as f32)
            .collect();
        gpu().queue.write_buffer(&state.set.bufs.pressure, 0, bytemuck::cast_slice(&before.pressure));
        let class: Vec<u32> = gpu().read(&isph.ppe.row_class, n).unwrap();
        isph.correct(gpu(), &state);
        let after = state.set.download(gpu()).unwrap();
        let prm = *isph.params();
        let (mut shifted, mut checked) = (0, 0);
        for i in (0..n).filter(|&i| class[i] == host::ROW_FLUID || class[i] == host::ROW_SURFACE) {
            let (v, disp, shift) = corrector_twin(dim, &prm, &before, &class, i);
            for k in 0..dim.n() {
                let got_v = after.vel[i][k] as f64;
                assert!((got_v - v[k]).abs() <= 1e-5 * (1.0 + v[k].abs()), "{dim:?} {i} v[{k}]: {got_v} vs {}", v[k]);
                let got_d = after.pos[i][k] - before.pos[i][k];
                assert!(
                    (got_d - disp[k]).abs() <= 1e-8 + 1e-4 * disp[k].abs(),
                    "{dim:?} {i} dx[{k}]: {got_d} vs {}",
                    disp[k]
                );
            }
            shifted += usize::from(shift > 1e-9);
            checked += 1;
        }
        assert!(checked > 100 && shifted > 10, "{dim:?}: {checked} rows checked, {shifted} shifted");
    }
}

/// Particle i's (v^{n+1}, x^{n+1} - x^n, |shift|) as `isph_correct.wgsl`
/// computes them, in f64.
fn corrector_twin(
    dim: Dim,
    prm: &wgsph::sph::pressure::Params,
    p: &HostParticles,
    class: &[u32],
    i: usize,
) -> ([f64; 3], [f64; 3], f64) {
    let (d, h, dx, rho0) = (dim.n(), prm.h as f64, prm.dx as f64, prm.rho0 as f64);
    let p_i = (p.pressure[i] as f64).max(0.0);
    let mut b = [[0.0f64; 3]; 3];
    if d == 2 {
        b[2][2] = 1.0;
    }
    let (mut g, mut grad_c, mut normal) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    for j in 0..p.len() {
        let r: Vec<f64> = (0..d).map(|k| p.pos[i][k] - p.pos[j][k]).collect();
        let r2: f64 = r.iter().map(|x| x * x).sum();
        if j == i || r2 >= 4.0 * h * h {
            continue;
        }
        let f = wgsph::sph::wendland_grad(dim, r2.sqrt(), h);
        let vj = p.mass[j] as f64 / rho0;
        for k in 0..d {
            grad_c[k] += vj * f * r[k];
            if p.kind[j] != 0 {
                normal[k] += (1.0 - r2.sqrt() / dx).max(0.0) / r2.sqrt() * r[k];
            }
        }
        if class[j] == host::ROW_INACTIVE {
            continue;
        }
        let p_j = if p.kind[j] == 0 { (p.pressure[j] as f64).max(0.0) } else { p.pressure[j] as f64 };
        for a in 0..d {
            for k in 0..d {
                b[a][k] -= vj * f * r[a] * r[k];
            }
            g[a] += vj * (p_j - p_i) * f * r[a];
        }
    }
    let grad_p = solve3(b, g);
    let mut v = [0.0f64; 3];
    for k in 0..d {
        v[k] = p.vel[i][k] as f64 - prm.dt as f64 / rho0 * grad_p[k];
    }
    let len = normal.iter().map(|x| x * x).sum::<f64>().sqrt();
    if len > 0.0 {
        let into = (0..3).map(|k| v[k] * normal[k] / len).sum::<f64>().min(0.0);
        (0..3).for_each(|k| v[k] -= into * normal[k] / len);
    }
    let mut shift = [0.0f64; 3];
    if class[i] == host::ROW_FLUID && p.density[i] / prm.rho_ref >= prm.band {
        let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        shift = grad_c.map(|x| -prm.shift as f64 * h * speed * prm.dt as f64 * x);
        let s = shift.iter().map(|x| x * x).sum::<f64>().sqrt();
        if s > 0.2 * dx {
            shift = shift.map(|x| x * 0.2 * dx / s);
        }
    }
    let disp = std::array::from_fn(|k| prm.dt as f64 * v[k] + shift[k]);
    (v, disp, shift.iter().map(|x| x * x).sum::<f64>().sqrt())
}

/// x with m x = g (Cramer's rule), or g where m is near singular (an
/// isolated particle), as `correction_inverse` falls back.
fn solve3(m: [[f64; 3]; 3], g: [f64; 3]) -> [f64; 3] {
    let det3 = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let det = det3(m);
    let tr = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    if det.abs() <= 1e-3 * tr.powi(3) {
        return g;
    }
    std::array::from_fn(|c| {
        let mut a = m;
        (0..3).for_each(|r| a[r][c] = g[r]);
        det3(a) / det
    })
}
