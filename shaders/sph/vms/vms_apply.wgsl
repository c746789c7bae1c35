// Second pass of the matrix-free VMS block operator y = A x, with g = G q
// from `vms_gradient` (rows as in `vms_prepare`):
//   q row:        D_m[(1 - beta) v - beta g] + stab beta S q,  S q = K q + D g
//   velocity row: v + (1 - beta) dt nu sum_j K_ij (v_i - v_j) + g
// D is the corrected divergence; D_m takes it of a field that vanishes on
// the walls (the resolved and the subgrid velocity are both Dirichlet
// there), so -D_m(beta G q) is the stabilisation's -tau rho lap p, wide and
// consistent with the momentum rows' G. It leaves odd-even pressure modes
// free; K q + D g, the narrow Laplacian (the PPE's K: corrected
// coefficients, free-surface vacuum term) minus the wide one, pins them
// and vanishes for every linear field, the hydrostatic one included. Rows
// whose corrected K could not be built (a wall particle at the edge of the
// wet zone, whose other terms reach the fluid through the kernel's tail
// alone) take sum_j K_ij (q_i - q_j - d_ij . (g_i + g_j) / 2) instead,
// d_ij = x_i - x_j: the Shao-Lo K less its linear part, zero for every
// linear field too, and what keeps such a row well posed; the few where
// that loses its diagonal (a fluid particle at a thin front) take the
// Shao-Lo K q (`FORM_*`, chosen by `vms_diagonal`).
// Fixed entries (spray and inactive q, wall velocities) are zeros; fixed
// rows are identities.

#import dispatch
#import particle
#import ds
#import walk
#import wendland
#import vms
#import stored_correction

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> vms_in: Vms;
@group(0) @binding(4) var<storage, read> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(6) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(7) var<storage, read> mass: array<f32>;
@group(0) @binding(8) var<storage, read> kind: array<u32>;
@group(0) @binding(9) var<storage, read> row_class: array<u32>;
@group(0) @binding(10) var<storage, read> vacuum: array<f32>;
@group(0) @binding(11) var<storage, read> ls: array<f32>;
@group(0) @binding(12) var<storage, read> beta: array<f32>;
@group(0) @binding(13) var<storage, read> corr: array<f32>;
@group(0) @binding(14) var<storage, read> g: array<vecd>;
@group(0) @binding(15) var<storage, read> form: array<u32>;
@group(0) @binding(16) var<storage, read> x: array<f32>;
@group(0) @binding(17) var<storage, read_write> y: array<f32>;
@group(0) @binding(18) var<storage, read> nb_list: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;
var<private> vms: Vms;

fn q_of(j: u32) -> f32 {
    return select(0.0, x[j * STRIDE], has_q(row_class[j]));
}

fn v_of(j: u32) -> vecd {
    var v = vecd(0.0);
    if has_v(kind[j], row_class[j]) {
        for (var a = 0u; a < DIM; a++) {
            v[a] = x[j * STRIDE + 1u + a];
        }
    }
    return v;
}

// (1 - beta) v - beta g where the velocity is free, 0 on walls.
fn flux_of(j: u32) -> vecd {
    if !has_v(kind[j], row_class[j]) {
        return vecd(0.0);
    }
    let b = beta[j];
    return (1.0 - b) * v_of(j) - b * g[j];
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    vms = vms_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    let o = i * STRIDE;
    // Halo rows are their owners': zero here, so dot products sum own rows.
    if is_halo(count, i) {
        for (var k = 0u; k < STRIDE; k++) {
            y[o + k] = 0.0;
        }
        return;
    }
    let cls = row_class[i];
    let q_row = has_q(cls);
    let v_row = has_v(kind[i], cls);
    if !q_row && !v_row {
        for (var k = 0u; k < STRIDE; k++) {
            y[o + k] = x[o + k];
        }
        return;
    }
    let q_i = q_of(i);
    let v_i = v_of(i);
    let g_i = g[i];
    let f_i = flux_of(i);
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let nbr = walk_of(i, hi + lo);
    let binv = load_correction(i);
    let f = form[i];
    let corrected = f == FORM_CORRECTED;
    var a: array<f32, 9>;
    if corrected {
        for (var k = 0u; k < LS_LEN; k++) {
            a[k] = ls[i * LS_STRIDE + k];
        }
    }
    var div_f = 0.0;
    var div_g = 0.0;
    var kq = vacuum[i] * q_i;
    var kv = vecd(0.0);
    for (var s = 0u; s < walk_runs(nbr); s++) {
        let r = walk_run(nbr, s);
        for (var kk = r.x; kk < r.y; kk++) {
            let j = walk_at(nbr, kk);
            if row_class[j] == ROW_INACTIVE {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let w = binv * vec3_of(mass[j] / prm.rho0 * wendland_grad(sqrt(r2), prm.inv_h, prm.norm) * d);
            div_f += dot(vec3_of(flux_of(j) - f_i), w);
            div_g += dot(vec3_of(g[j] - g_i), w);
            let k = ppe_coupling(r2, m_i, mass[j]);
            kv += k * (v_i - v_of(j));
            let q_j = q_of(j);
            if corrected {
                kq += ls_coupling(a, d, mass[j]) * (q_i - q_j);
            } else if f == FORM_LINEAR {
                kq += k * (q_i - q_j - 0.5 * dot(d, g_i + g[j]));
            } else {
                kq += k * (q_i - q_j);
            }
        }
    }
    let b = beta[i];
    let s_q = select(kq, kq + div_g, corrected);
    y[o] = select(x[o], div_f + vms.stab * b * s_q, q_row);
    let mom = v_i + (1.0 - b) * prm.dt * prm.nu * kv + g_i;
    for (var k = 0u; k < DIM; k++) {
        y[o + 1u + k] = select(x[o + 1u + k], mom[k], v_row);
    }
}
