//! The VMS block system on the GPU against the exact hydrostatic state and
//! the f64 host twin `sph::vms::host`.
use wgsph::case::{build_particles, parse, Case};
use wgsph::grid::Neighbours;
use wgsph::linalg::Operator;
use wgsph::sph::pressure::host as ppe_host;
use wgsph::sph::vms::host::{HostVms, Inputs};
use wgsph::sph::vms::{stride, Vms};
use wgsph::sph::SphState;
use wgsph::Dim;

use crate::common::{gpu, Rng, STRATEGIES};

/// A tank of one wall layer (a U-shaped line), water at rest 0.3 m deep.
pub fn line_tank(dx: f64, extra: &str) -> Case {
    let text = format!(
        "dim = 2\ndx = {dx}\n[domain]\nlo = [-0.05, -0.05]\nhi = [0.45, 0.5]\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
         gravity = [0.0, -9.81]\n[scheme]\ntype = \"vms\"\n{extra}\n[time]\nend = 1.0\ndt_max = 1e-3\n\
         [[fluid]]\nlo = [0.0, 0.0]\nhi = [0.4, 0.3]\n[[wall]]\ntype = \"line\"\nclosed = false\n\
         points = [[0.0, 0.45], [0.0, 0.0], [0.4, 0.0], [0.4, 0.45]]\n"
    );
    let c: Case = parse(&text, &[]).unwrap();
    c.validate().unwrap();
    c
}

/// At rest with p = rho g (H' - y), H' the top row (the Dirichlet free
/// surface), A x - b vanishes row by row: the corrected operators hold the
/// hydrostatic field exactly, next to walls and under the surface. Only
/// rows that reach (through G at their neighbours: two supports) a dry
/// wall above the water, which holds q = 0 rather than the field's
/// negative extension, are left out: that is the top of the side walls.
#[test]
fn hydrostatic_state_solves_the_block_system() {
    let gpu = gpu();
    let case = line_tank(0.02, "");
    let mut parts = build_particles(&case, u64::MAX, 0).unwrap();
    // Walls carry the linear field too (negative above the surface).
    let top = 0.3 - 0.5 * case.dx;
    for i in 0..parts.len() {
        parts.pressure[i] = (1000.0 * 9.81 * (top - parts.pos[i][1])) as f32;
    }
    let mut state = SphState::new(gpu, &case, &parts).unwrap();
    let mut vms = Vms::new(gpu, &case, &state).unwrap();
    vms.assemble(gpu, &mut state, 1.0).unwrap();
    let n = state.set.n as usize;
    let s = stride(Dim::Two) as usize;
    let y = gpu.storage("y", (n * s) as u64 * 4).unwrap();
    let op = vms.system.operator(&state, vms.uniforms());
    let mut enc = gpu.encoder("apply");
    op.apply(gpu, &mut enc, &vms.system.x, &y).unwrap();
    gpu.submit(enc);
    let ax: Vec<f32> = gpu.read(&y, n * s).unwrap();
    let b: Vec<f32> = gpu.read(&vms.system.rhs, n * s).unwrap();
    let class: Vec<u32> = gpu.read(&vms.system.ppe.row_class, n).unwrap();
    let down = state.set.download(gpu).unwrap();
    let dry: Vec<usize> = (0..n).filter(|&i| down.kind[i] != 0 && class[i] == ppe_host::ROW_SURFACE).collect();
    let reach = 2.0 * 2.0 * case.h();
    let near_dry = |i: usize| {
        dry.iter().any(|&j| (0..2).map(|a| (down.pos[i][a] - down.pos[j][a]).powi(2)).sum::<f64>() < reach * reach)
    };
    // The dry walls are the side walls' tops, so the rest of the tank, the
    // floor and the walls under water, is all held to the exact field.
    assert!(!dry.is_empty() && dry.iter().all(|&j| down.pos[j][1] > top), "dry walls below the water");
    let mut worst = Vec::new();
    let mut checked = 0;
    for i in (0..n).filter(|&i| !near_dry(i)) {
        checked += 1;
        for k in 0..s {
            let r = (ax[i * s + k] - b[i * s + k]).abs();
            worst.push((r, i, k));
        }
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (r, i, k) = worst[0];
    let scale = 9.81e-3; // dt g
    assert!(
        r < 1e-3 * scale,
        "row {i}.{k} (class {}, kind {}, at {:?}): A x = {}, b = {}",
        class[i],
        down.kind[i],
        &down.pos[i][..2],
        ax[i * s + k],
        b[i * s + k]
    );
    assert!(checked > n / 2, "only {checked} of {n} rows checked");
    // Every kind of row took part.
    for c in [ppe_host::ROW_SURFACE, ppe_host::ROW_FLUID, ppe_host::ROW_WALL] {
        assert!(class.contains(&c), "no row of class {c}");
    }
}

/// A jittered, moving tank for the twin: one-layer line walls in 2D, a
/// tank's wall band in 3D; viscous enough that the viscous terms count.
fn moving_case(dim: Dim, rng: &mut Rng) -> (Case, wgsph::particles::HostParticles) {
    let mut case = match dim {
        Dim::Two => line_tank(0.02, ""),
        Dim::Three => {
            let text = "dim = 3\ndx = 0.025\n[domain]\nlo = [-0.1, -0.1, -0.1]\nhi = [0.3, 0.3, 0.3]\n\
                        [physics]\nrho0 = 1000.0\nnu = 1e-6\ngravity = [0.0, 0.0, -9.81]\n[scheme]\ntype = \"vms\"\n\
                        [time]\nend = 1.0\ndt_max = 1e-3\n[[fluid]]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.12]\n\
                        [[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n";
            let c: Case = parse(text, &[]).unwrap();
            c.validate().unwrap();
            c
        }
    };
    case.physics.nu = 0.01;
    let mut host = build_particles(&case, u64::MAX, 0).unwrap();
    for i in 0..host.len() {
        if host.kind[i] == 0 {
            for a in 0..case.dim {
                host.pos[i][a] += rng.range(-0.1, 0.1) * case.dx;
                host.vel[i][a] = rng.range(-0.5, 0.5) as f32;
            }
        }
    }
    (case, host)
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-30);
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

/// max_rel over each field of a block vector: q rows weighed by 1/10,
/// since a corrected K fitted at a sparsely supported wall particle has
/// large coefficients whose f32 sums carry ~1e-3 of rounding on a random
/// vector; the velocity rows are held to f32 sums of a few terms.
fn max_rel_fields(a: &[f64], b: &[f64], s: usize) -> f64 {
    let field = |v: &[f64], q: bool| -> Vec<f64> {
        v.iter().enumerate().filter(|(k, _)| (k % s == 0) == q).map(|(_, &x)| x).collect()
    };
    (0.1 * max_rel(&field(a, true), &field(b, true))).max(max_rel(&field(a, false), &field(b, false)))
}

fn read64(buf: &wgpu::Buffer, n: usize) -> Vec<f64> {
    gpu().read::<f32>(buf, n).unwrap().iter().map(|&v| v as f64).collect()
}

/// beta, the right-hand side and A x on a random vector against the f64
/// twin; with tau -> 0 the operator is the unstabilised saddle-point one.
fn check_block_system(dim: Dim) {
    for neighbours in STRATEGIES {
        check_block_system_under(dim, neighbours);
    }
}

fn check_block_system_under(dim: Dim, neighbours: Neighbours) {
    let gpu = gpu();
    let mut rng = Rng::fresh(&format!("vms block system {dim:?} ({neighbours})"));
    let (case, parts) = moving_case(dim, &mut rng);
    let mut state = SphState::new(gpu, &case, &parts).unwrap();
    state.neighbours = neighbours;
    let mut vms = Vms::new(gpu, &case, &state).unwrap();
    for tau_scale in [1.0, 0.0] {
        vms.set_tau_scale(gpu, tau_scale);
        vms.assemble(gpu, &mut state, 1.0).unwrap();
        let n = state.set.n as usize;
        let s = stride(dim) as usize;
        let down = state.set.download(gpu).unwrap();
        let class: Vec<u32> = gpu.read(&vms.system.ppe.row_class, n).unwrap();
        let ls: Vec<f32> = gpu.read(&vms.system.ppe.ls, n * 10).unwrap();
        let (isph, prm) = vms.params();
        let twin = HostVms::new(Inputs { parts: &down, dim, isph, vms: prm, class: &class, ls: &ls });
        let beta = read64(&vms.system.beta, n);
        assert!(max_rel(&beta, &twin.beta) < 1e-5, "{dim:?}: beta differs by {}", max_rel(&beta, &twin.beta));
        let x: Vec<f32> = (0..n * s).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let xb = gpu.storage_init("x", &x).unwrap();
        let yb = gpu.storage("y", (n * s) as u64 * 4).unwrap();
        let op = vms.system.operator(&state, vms.uniforms());
        let mut enc = gpu.encoder("apply");
        op.apply(gpu, &mut enc, &xb, &yb).unwrap();
        gpu.submit(enc);
        let y = read64(&yb, n * s);
        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        if tau_scale == 1.0 {
            assert!(beta.iter().all(|&b| b > 0.9 && b <= 1.0), "{dim:?}: beta outside (0.9, 1]");
            let rhs = read64(&vms.system.rhs, n * s);
            let e = max_rel_fields(&rhs, &twin.rhs(), s);
            assert!(e < 1e-4, "{dim:?}: rhs differs by {e}");
            // Each q row's stabilisation form is the twin's choice, and the
            // tank has rows of the corrected and (the 2D line walls, whose
            // edge rows miss the corrected K) of the linear form, and dry
            // walls (q = 0, out of the rows checked here).
            let form: Vec<u32> = gpu.read(&vms.system.form, n).unwrap();
            let q_rows: Vec<usize> = (0..n).filter(|&i| class[i] >= ppe_host::ROW_FLUID).collect();
            let wrong: Vec<_> = q_rows.iter().filter(|&&i| form[i] != twin.form_code(i)).collect();
            assert!(wrong.is_empty(), "{dim:?}: stabilisation forms differ at rows {wrong:?}");
            let codes: &[u32] = if dim == Dim::Two { &[1, 2] } else { &[1] };
            for &code in codes {
                assert!(q_rows.iter().any(|&i| form[i] == code), "{dim:?}: no q row of form {code}");
            }
            assert!((0..n).any(|i| down.kind[i] != 0 && class[i] == ppe_host::ROW_SURFACE), "{dim:?}: no dry wall");
            let want = twin.apply(&x64);
            let e = max_rel_fields(&y, &want, s);
            assert!(e < 1e-3, "{dim:?}: A x differs by {e}");
            // Jacobi's q entries are the true diagonal of A; rows whose
            // diagonal is nearly nil (a wall in the kernel's tail: its
            // terms cancel) may stay unscaled.
            let inv: Vec<f64> = read64(&vms.system.inv_diag, n * s);
            let want = twin.q_diagonal();
            let scale = want.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            let (mut worst, mut rows) = (0.0f64, 0);
            for k in (0..n * s).step_by(s).filter(|&k| want[k] != 0.0) {
                let e = if want[k] < 1e-2 * scale && inv[k] == 1.0 { 0.0 } else { inv[k] * want[k] - 1.0 };
                worst = worst.max(e.abs());
                rows += 1;
            }
            // The GPU keeps a diagonal down to 1e-3 of its terms' sizes, so
            // f32 inputs (B^-1, ~1e-6) may leave it ~1e-3 off there.
            assert!(rows > 0 && worst < 1e-2, "{dim:?}: q diagonal differs by {worst} (of {rows} rows)");
            continue;
        }
        // tau = 0: [I + dt nu K_nu, G; D_m, 0], written out here.
        assert!(beta.iter().all(|&b| b == 0.0));
        let want = unstabilised(&twin, &down, dim, isph, &class, &x64);
        let e = max_rel_fields(&y, &want, s);
        assert!(e < 1e-3, "{dim:?}: tau -> 0 differs by {e}");
    }
}

/// The implicit-Euler saddle-point operator without stabilisation.
fn unstabilised(
    twin: &HostVms,
    p: &wgsph::particles::HostParticles,
    dim: Dim,
    prm: &wgsph::sph::pressure::Params,
    class: &[u32],
    x: &[f64],
) -> Vec<f64> {
    let s = dim.n() + 1;
    let h = prm.h as f64;
    let n = p.len();
    let active = |j: usize| class[j] != ppe_host::ROW_INACTIVE;
    let moving = |j: usize| p.kind[j] == 0 && active(j);
    let q = |j: usize| if class[j] >= ppe_host::ROW_FLUID { x[j * s] } else { 0.0 };
    let v = |j: usize, a: usize| if moving(j) { x[j * s + 1 + a] } else { 0.0 };
    let nb = ppe_host::neighbours(p, dim, 2.0 * h);
    let mut y = x.to_vec();
    for i in 0..n {
        let (q_row, v_row) = (class[i] >= ppe_host::ROW_FLUID, moving(i));
        let (mut div, mut grad, mut kv) = (0.0, [0.0; 3], [0.0; 3]);
        for &(j, d, r2) in &nb[i] {
            if !active(j) || r2 == 0.0 {
                continue;
            }
            let f = p.mass[j] as f64 / prm.rho0 as f64 * wgsph::sph::wendland_grad(dim, r2.sqrt(), h);
            let m = twin.binv[i];
            let w: Vec<f64> = (0..3).map(|r| (0..3).map(|c| m[r][c] * f * d[c]).sum()).collect();
            let k = ppe_host::coupling(dim, prm, r2, p.mass[i] as f64, p.mass[j] as f64);
            for a in 0..dim.n() {
                div += (v(j, a) - v(i, a)) * w[a];
                grad[a] += (q(j) - q(i)) * w[a];
                kv[a] += k * (v(i, a) - v(j, a));
            }
        }
        if q_row {
            y[i * s] = div;
        }
        if v_row {
            for a in 0..dim.n() {
                y[i * s + 1 + a] = v(i, a) + prm.dt as f64 * prm.nu as f64 * kv[a] + grad[a];
            }
        }
    }
    y
}

#[test]
fn block_system_matches_the_twin_2d() {
    check_block_system(Dim::Two);
}

#[test]
fn block_system_matches_the_twin_3d() {
    check_block_system(Dim::Three);
}

/// `vms_displace` after the unpack: a fluid particle closer than dx to wall
/// particles loses its velocity into them along their weighted normal
/// (worked out here from the positions) and keeps it moving away; fluid
/// rows off the free surface are shifted by -A h |v| dt grad C (capped at
/// 0.2 dx), and the displacement is dt v plus the shift.
#[test]
fn displacement_stops_at_the_walls_and_shifts_off_the_surface() {
    let gpu = gpu();
    let case = line_tank(0.02, "");
    let mut parts = build_particles(&case, u64::MAX, 0).unwrap();
    let mut rng = Rng::fresh("vms displacement");
    let fluid: Vec<usize> = (0..parts.len()).filter(|&i| parts.kind[i] == 0).collect();
    for &i in &fluid {
        for a in 0..2 {
            parts.pos[i][a] += rng.range(-0.1, 0.1) * case.dx;
        }
    }
    // A pair 0.3 dx apart in the middle of the tank, for the collisions.
    let mid = |i: usize| (parts.pos[i][0] - 0.2).hypot(parts.pos[i][1] - 0.1);
    let (pa, pb) = {
        let a = *fluid.iter().min_by(|&&i, &&j| mid(i).total_cmp(&mid(j))).unwrap();
        let b = fluid.iter().filter(|&&j| j != a).min_by(|&&i, &&j| {
            let d = |k: usize| (parts.pos[k][0] - parts.pos[a][0]).hypot(parts.pos[k][1] - parts.pos[a][1]);
            d(i).total_cmp(&d(j))
        });
        (a, *b.unwrap())
    };
    for a in 0..2 {
        parts.pos[pb][a] = parts.pos[pa][a] + 0.3 * (parts.pos[pb][a] - parts.pos[pa][a]);
    }
    let mut state = SphState::new(gpu, &case, &parts).unwrap();
    let mut vms = Vms::new(gpu, &case, &state).unwrap();
    let dt = vms.assemble(gpu, &mut state, 1.0).unwrap();
    let n = state.set.n as usize;
    let s = stride(Dim::Two) as usize;
    let down = state.set.download(gpu).unwrap();
    let class: Vec<u32> = gpu.read(&vms.system.ppe.row_class, n).unwrap();
    let density: Vec<f32> = gpu.read(&state.set.bufs.density, n).unwrap();
    let (isph, _) = vms.params();
    let (a_shift, c_second, rho_ref) = (isph.shift as f64, isph.c_second as f64, isph.rho_ref as f64);
    assert!(a_shift > 0.0, "shifting is on by default");
    let (dx, h) = (case.dx, case.h());
    let moving = |j: usize| down.kind[j] == 0 && class[j] != ppe_host::ROW_INACTIVE;
    let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
    let (mut shifted, mut collided, mut lifted, mut tangential) = (0, 0, 0, 0);
    let close =
        |i: usize, j: usize| (down.pos[i][0] - down.pos[j][0]).hypot(down.pos[i][1] - down.pos[j][1]) < 0.5 * dx;
    let (ia, ib) = (0..n)
        .flat_map(|i| (0..i).map(move |j| (i, j)))
        .find(|&(i, j)| moving(i) && moving(j) && close(i, j))
        .expect("the close pair");
    // Into the floor, away from it, and a random field (the collisions).
    for scenario in 0..3 {
        let mut v0: Vec<[f64; 2]> = (0..n)
            .map(|_| match scenario {
                0 => [1.0, -2.0],
                1 => [0.0, 2.0],
                _ => [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)],
            })
            .collect();
        if scenario == 2 {
            // The pair closes at 1 m/s.
            let d = [0, 1].map(|a| down.pos[ia][a] - down.pos[ib][a]);
            let r = d[0].hypot(d[1]);
            v0[ia] = [0, 1].map(|a| -0.5 * d[a] / r);
            v0[ib] = [0, 1].map(|a| 0.5 * d[a] / r);
        }
        let mut x: Vec<f32> = gpu.read(&vms.system.x, n * s).unwrap();
        for i in 0..n {
            let v = if moving(i) { v0[i] } else { [0.0; 2] };
            x[i * s + 1] = v[0] as f32;
            x[i * s + 2] = v[1] as f32;
        }
        gpu.queue.write_buffer(&vms.system.x, 0, bytemuck::cast_slice(&x));
        let mut enc = gpu.encoder("unpack");
        vms.system.unpack(gpu, &mut enc, &state, vms.uniforms()).unwrap();
        gpu.submit(enc);
        let vel: Vec<[f32; 2]> = gpu.read(&state.set.bufs.vel, n).unwrap();
        let disp: Vec<[f32; 2]> = gpu.read(&vms.system.disp, n).unwrap();
        let mut projected = 0;
        for i in (0..n).filter(|&i| moving(i)) {
            let (mut normal, mut grad_c, mut to_surface) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2]);
            let (mut d_near, mut r_near) = ([0.0f64; 2], f64::INFINITY);
            let mut want = v0[i];
            for j in 0..n {
                let d = [down.pos[i][0] - down.pos[j][0], down.pos[i][1] - down.pos[j][1]];
                let r = d[0].hypot(d[1]);
                if r == 0.0 || r >= 2.0 * h {
                    continue;
                }
                let f = down.mass[j] as f64 / 1000.0 * wgsph::sph::wendland_grad(Dim::Two, r, h);
                if class[j] == ppe_host::ROW_SURFACE {
                    to_surface = [to_surface[0] - d[0] / r, to_surface[1] - d[1] / r];
                }
                if down.kind[j] != 0 {
                    if r < dx {
                        normal = [0, 1].map(|a| normal[a] + (1.0 - r / dx) / r * d[a]);
                    }
                    if r < r_near {
                        (d_near, r_near) = (d, r);
                    }
                } else if moving(j) && r < 0.5 * dx {
                    // Approaching: each takes half the reversal, restitution 0.2.
                    let nn = [d[0] / r, d[1] / r];
                    let approach = dot([v0[i][0] - v0[j][0], v0[i][1] - v0[j][1]], nn).min(0.0);
                    want = [0, 1].map(|a| want[a] - 0.6 * approach * nn[a]);
                    collided += (approach < 0.0) as usize;
                }
                grad_c = [0, 1].map(|a| grad_c[a] + f * d[a]);
            }
            let len = normal[0].hypot(normal[1]);
            let nn = normal.map(|c| c / len);
            if len > 0.0 {
                let vn = dot(want, nn).min(0.0);
                let floor_row = down.pos[i][1] < dx && (dx..0.4 - dx).contains(&down.pos[i][0]);
                projected += (floor_row && vn < -1e-6) as usize;
                want = [want[0] - vn * nn[0], want[1] - vn * nn[1]];
            }
            let mut shift = [0.0; 2];
            if class[i] == ppe_host::ROW_FLUID && density[i] as f64 >= c_second * rho_ref {
                let speed = want[0].hypot(want[1]);
                shift = grad_c.map(|g| -a_shift * h * speed * dt * g);
                let l = shift[0].hypot(shift[1]);
                if l > 0.2 * dx {
                    shift = shift.map(|c| c * 0.2 * dx / l);
                }
                shifted += (l > 1e-3 * dx) as usize;
                // Along the free surface only, where it is near.
                let ls = to_surface[0].hypot(to_surface[1]);
                if ls > 0.0 {
                    let u = to_surface.map(|c| c / ls);
                    let out = dot(shift, u).max(0.0);
                    tangential += (out > 1e-3 * l) as usize;
                    shift = [0, 1].map(|a| shift[a] - out * u[a]);
                }
            }
            let mut want_d = [0, 1].map(|a| dt * want[a] + shift[a]);
            if len > 0.0 {
                let lift = (0.4 * dx - dot([d_near[0] + want_d[0], d_near[1] + want_d[1]], nn)).clamp(0.0, 0.2 * dx);
                lifted += (lift > 0.0) as usize;
                want_d = [0, 1].map(|a| want_d[a] + lift * nn[a]);
            }
            for a in 0..2 {
                let (v, d) = (vel[i][a] as f64, disp[i][a] as f64);
                assert!(
                    (v - want[a]).abs() < 1e-5,
                    "particle {i} at {:?}: v = {:?}, want {want:?}",
                    down.pos[i],
                    vel[i]
                );
                assert!(
                    (d - want_d[a]).abs() < 1e-3 * dt.max(want_d[a].abs()) + 1e-9,
                    "particle {i}: disp {d}, want {want_d:?}"
                );
            }
        }
        // Into the floor its row is projected; away from it none is.
        if scenario < 2 {
            assert_eq!(projected > 0, scenario == 0, "{projected} particles of the bottom row projected");
        }
    }
    assert!(shifted > 0 && tangential > 0, "no particle shifted ({shifted}), or none along the surface ({tangential})");
    assert!(collided > 0, "the close pair did not collide");
    assert!(lifted > 0, "no particle kept off the walls");
}

/// The time-step bound min(h / |v|, sqrt(h / |g|)) per fluid particle, -1 for a non-finite
/// velocity, -2 past `scheme.max_speed`, none for walls.
#[test]
fn time_step_bound_matches_the_twin() {
    let gpu = gpu();
    let case = line_tank(0.02, "max_speed = 5.0");
    let parts = build_particles(&case, u64::MAX, 0).unwrap();
    let state = SphState::new(gpu, &case, &parts).unwrap();
    let vms = Vms::new(gpu, &case, &state).unwrap();
    let n = state.set.n as usize;
    let down = state.set.download(gpu).unwrap();
    let mut rng = Rng::fresh("vms bound");
    let mut vel: Vec<[f32; 2]> = (0..n).map(|_| [rng.range(-3.0, 3.0) as f32, rng.range(-3.0, 3.0) as f32]).collect();
    let fluid: Vec<usize> = (0..n).filter(|&i| down.kind[i] == 0).collect();
    vel[fluid[3]] = [f32::NAN, 0.0];
    vel[fluid[7]] = [0.0, f32::INFINITY];
    vel[fluid[11]] = [4.0, -3.5];
    vel[fluid[13]] = [0.0, 0.0];
    gpu.queue.write_buffer(&state.set.bufs.vel, 0, bytemuck::cast_slice(&vel));
    let mut enc = gpu.encoder("bound");
    vms.system.bound(gpu, &mut enc, &state, vms.uniforms());
    gpu.submit(enc);
    let got: Vec<f32> = gpu.read(&vms.system.dt_bound, n).unwrap();
    let (isph, prm) = vms.params();
    assert_eq!(prm.max_speed, 5.0);
    for i in 0..n {
        let speed = (vel[i][0] as f64).hypot(vel[i][1] as f64);
        let want = match () {
            _ if down.kind[i] != 0 => 3.0e38,
            _ if !speed.is_finite() => -1.0,
            _ if speed > 5.0 => -2.0,
            _ => (isph.h as f64 / speed.max(1e-30)).min((isph.h as f64 / 9.81).sqrt()),
        };
        assert!(
            (got[i] as f64 - want).abs() <= 1e-6 * want.abs(),
            "particle {i} at {vel:?}: {} vs {want}",
            got[i],
            vel = vel[i]
        );
    }
}
