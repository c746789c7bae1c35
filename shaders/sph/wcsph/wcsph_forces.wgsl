// WCSPH rates for each fluid particle, gathered over its neighbours (fluid
// and wall):
//   dv/dt = -sum m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij          pressure
//           + sum m_j (mu_i + mu_j) r.gradW / (rho_i rho_j (r^2 + eta^2)) v_ij   Morris
//           - sum m_j Pi_ij grad W_ij                              Monaghan (alpha)
//           + wall friction (`wall_function`, when the case has one)
//           + g
//   drho/dt = sum m_j v_ij . grad W_ij
//           + delta h c0 sum (m_j/rho_j) psi_ij . grad W_ij        delta-SPH, fluid pairs
// with psi_ij = 2 (rho_j - rho_i - rho^H_ji) r_ji / r^2 and the hydrostatic
// part rho^H_ji = rho0 g . r_ji / c0^2 removed (Fourtakas et al. 2019), so a
// fluid at rest stays at rest. Also writes each particle's time-step bound
// min(sqrt(h/|a|), h/(c0 + |v|)), or -1 (non-finite state) / -2 (faster
// than max_speed) to flag divergence through the min reduction.

#import dispatch
#import particle
#import ds
#import walk
#import wendland
#import wcsph
#import wall_function

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Wcsph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> vel: array<vecd>;
@group(0) @binding(7) var<storage, read> density: array<f32>;
@group(0) @binding(8) var<storage, read> pressure: array<f32>;
@group(0) @binding(9) var<storage, read> mass: array<f32>;
@group(0) @binding(10) var<storage, read> kind: array<u32>;
@group(0) @binding(11) var<storage, read_write> acc: array<vecd>;
@group(0) @binding(12) var<storage, read_write> drho: array<f32>;
@group(0) @binding(13) var<storage, read_write> dt_bound: array<f32>;
@group(0) @binding(14) var<storage, read> nb_list: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Wcsph;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    // Halo copies: their owner computes them (and bounds dt).
    if kind[i] != KIND_FLUID || is_halo(count, i) {
        acc[i] = vecd(0.0);
        drho[i] = 0.0;
        dt_bound[i] = 3.0e38;
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let v_i = vel[i];
    let rho_i = density[i];
    let p_i = pressure[i];
    let pr_i = p_i / (rho_i * rho_i);
    let g = vecd_of(prm.gravity);
    let nbr = walk_of(i, hi + lo);
    var a = vecd(0.0);
    var dr = 0.0;
    var walls = wall_sum_empty();
    for (var s = 0u; s < walk_runs(nbr); s++) {
        let r = walk_run(nbr, s);
        for (var k = r.x; k < r.y; k++) {
            let j = walk_at(nbr, k);
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let f = wendland_grad(sqrt(r2), prm.inv_h, prm.norm);
            let grad = f * d;
            let m_j = mass[j];
            let rho_j = density[j];
            let v_ij = v_i - vel[j];
            a -= m_j * (pr_i + pressure[j] / (rho_j * rho_j)) * grad;
            a += m_j * (rho_i + rho_j) * prm.nu * f * r2 / (rho_i * rho_j * (r2 + prm.eta2)) * v_ij;
            let vr = dot(v_ij, d);
            if prm.alpha > 0.0 && vr < 0.0 {
                let mu = prm.h * vr / (r2 + prm.eta2);
                let pi = -prm.alpha * prm.c0 * mu / (0.5 * (rho_i + rho_j));
                a -= m_j * pi * grad;
            }
            dr += m_j * dot(v_ij, grad);
            if kind[j] == KIND_FLUID {
                // psi . gradW = -2 (rho_ji^D) f, since r_ji . r_ij = -r^2.
                let rho_h = -prm.rho0 * dot(g, d) / (prm.c0 * prm.c0);
                dr += prm.delta * prm.h * prm.c0 * (-2.0) * (rho_j - rho_i - rho_h) * f * m_j / rho_j;
            } else {
                wall_sum_add(&walls, r2, m_j * grad, wendland(sqrt(r2), prm.inv_h, prm.norm), vel[j]);
            }
        }
    }
    a += wall_friction(walls, v_i, prm.dx, prm.wall_ks, prm.nu) + g;
    acc[i] = a;
    drho[i] = dr;
    let speed = length(v_i);
    let am = length(a);
    var bound = min(sqrt(prm.h / max(am, 1e-30)), prm.h / (prm.c0 + speed));
    if !(finite(am) && finite(speed) && finite(dr) && finite(rho_i) && finite(p_i)) {
        bound = -1.0;
    } else if speed > prm.max_speed {
        bound = -2.0;
    }
    dt_bound[i] = bound;
}
