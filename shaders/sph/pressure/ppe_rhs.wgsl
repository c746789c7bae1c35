// Second PPE pass: right-hand side and inverse diagonal of each row of
// K p = b, K = -grad^2 (see `ppe_coupling`):
//   fluid: b = -(rho0/dt) div v~ - alpha (rho_ref - rho*)/(dt dt_flow), with
//          div v~_i = sum_j V_j (v~_j - v~_i) . grad W_ij and v~ = v* - dt g
//          for fluid, the wall's velocity (0) for walls. Gravity leaves the
//          divergence: the wall rows carry it.
//   wall:  b = sum_j K_ij rho0 g . (x_i - x_j), so the row reads
//          p_i = sum_j K_ij (p_j + rho0 g . x_ij) / sum_j K_ij: an implicit
//          Adami extrapolation, i.e. dp/dn = rho0 g . n at the wall (Neumann)
//          with no wall normals.
//   fixed rows (surface, inactive): b = 0, diagonal 1.
// Fluid rows in the surface band also couple to the vacuum (see
// `surface_distance`): `vacuum` holds that diagonal term.
// The diagonal sums K_ij over all active neighbours (surface rows
// included: their p = 0 is eliminated into it).

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import isph

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> vel: array<vecd>;
@group(0) @binding(7) var<storage, read> density: array<f32>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> kind: array<u32>;
@group(0) @binding(10) var<storage, read> row_class: array<u32>;
@group(0) @binding(11) var<storage, read_write> rhs: array<f32>;
@group(0) @binding(12) var<storage, read_write> inv_diag: array<f32>;
@group(0) @binding(13) var<storage, read_write> vacuum: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

fn v_tilde(j: u32) -> vecd {
    if kind[j] == KIND_FLUID {
        return vel[j] - prm.dt * vecd_of(prm.gravity);
    }
    return vecd(0.0);
}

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
    // Halo rows: no right-hand side, and a diagonal that keeps Jacobi's
    // z = r / diag at zero and out of the minimum the solvers' floor takes.
    if is_halo(count, i) {
        rhs[i] = 0.0;
        inv_diag[i] = 3.0e38;
        vacuum[i] = 0.0;
        return;
    }
    let cls = row_class[i];
    if cls < ROW_FLUID {
        rhs[i] = 0.0;
        inv_diag[i] = 1.0;
        vacuum[i] = 0.0;
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let vt_i = v_tilde(i);
    let g = vecd_of(prm.gravity);
    let c = cell_of(hi + lo);
    var diag = 0.0;
    var div = 0.0;
    var neumann = 0.0;
    var m1 = vecd(0.0);
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            if row_class[j] == ROW_INACTIVE {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let k = ppe_coupling(r2, m_i, mass[j]);
            diag += k;
            m1 += k * d;
            neumann += k * prm.rho0 * dot(g, d);
            let f = wendland_grad(sqrt(r2), prm.inv_h, prm.norm);
            div += mass[j] / prm.rho0 * dot(v_tilde(j) - vt_i, f * d);
        }
    }
    var vac = 0.0;
    if cls == ROW_WALL {
        rhs[i] = neumann;
    } else {
        let ci = density[i] / prm.rho_ref;
        if in_surface_band(ci) {
            vac = length(m1) / surface_distance(ci);
        }
        let dt = prm.dt;
        rhs[i] = -prm.rho0 / dt * div - prm.alpha * (prm.rho_ref - density[i]) / (dt * prm.dt_flow);
    }
    vacuum[i] = vac;
    diag += vac;
    inv_diag[i] = select(1.0, 1.0 / diag, diag > 0.0);
}
