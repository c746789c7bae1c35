//! The VMS block system on the GPU against the exact hydrostatic state and
//! the f64 host twin `sph::vms::host`.
use wgsph::case::{build_particles, parse, Case};
use wgsph::linalg::Operator;
use wgsph::sph::isph::host as ppe_host;
use wgsph::sph::vms::{stride, Vms};
use wgsph::sph::SphState;
use wgsph::Dim;

use crate::common::gpu;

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
/// hydrostatic field exactly, next to walls and under the surface.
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
    let mut worst = Vec::new();
    for i in 0..n {
        for k in 0..s {
            let r = (ax[i * s + k] - b[i * s + k]).abs();
            worst.push((r, i, k));
        }
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(r, i, k) in worst.iter().take(12) {
        eprintln!(
            "row {i}.{k} class {} kind {} at {:?}: Ax {} b {} |r| {r}",
            class[i],
            down.kind[i],
            &down.pos[i][..2],
            ax[i * s + k],
            b[i * s + k]
        );
    }
    let ls: Vec<f32> = gpu.read(&vms.system.ppe.ls, n * 10).unwrap();
    let walls = (0..n).filter(|&i| class[i] == ppe_host::ROW_WALL).count();
    let built = (0..n).filter(|&i| class[i] == ppe_host::ROW_WALL && ls[i * 10 + 9] > 0.5).count();
    eprintln!("wall rows {walls}, corrected {built}");
    let scale = 9.81e-3; // dt g
    assert!(worst[0].0 < 1e-3 * scale, "largest residual {} of dt g", worst[0].0 / scale);
}
