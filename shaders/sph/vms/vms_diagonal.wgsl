// The q rows' diagonal of the VMS block operator, exactly as `vms_gradient`
// + `vms_apply` build those rows (after `vms_prepare`: it reads B^-1 and
// beta at the neighbours). With e_ij = W'(r) (x_i - x_j) / r, V = m / rho0
// and s_i = sum_j V_j e_ij, q_i enters
//   g_i = G q at i    as  -B_i^-1 s_i,
//   g_j at neighbour  as  -V_i B_j^-1 e_ij,
// so, with w_ij = B_i^-1 V_j e_ij the row's divergence weights,
//   d(D_m flux)/dq_i = sum_j [v at j] beta_j V_i B_j^-1 e_ij . w_ij
//                      - [v at i] beta_i B_i^-1 s_i . B_i^-1 s_i
//   d(D g)/dq_i      = -sum_j V_i B_j^-1 e_ij . w_ij + |B_i^-1 s_i|^2
// and the stabilisation adds beta_i (K_ii + d(D g)/dq_i) on corrected rows;
// on the others (see `vms_apply`), with d_ij = x_i - x_j and Shao-Lo c_ij,
//   d/dq_i sum_j c_ij (q_i - q_j - d_ij . (g_i + g_j) / 2)
//     = sum_j c_ij (1 + d_ij . (B_i^-1 s_i + V_i B_j^-1 e_ij) / 2),
// the linear form, or sum_j c_ij for the plain Shao-Lo K where that falls
// below FORM_DIAG_MIN of it: the choice is this kernel's (`form`).
// Near a wall or the free surface this is far from beta K_ii (a wall
// particle at the edge of the wet zone couples to the fluid through the
// kernel's tail alone), which is what Jacobi needs to see.

#import dispatch
#import particle
#import ds
#import neighbours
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
@group(0) @binding(14) var<storage, read_write> inv_diag: array<f32>;
@group(0) @binding(15) var<storage, read_write> form: array<u32>;
@group(0) @binding(16) var<storage, read_write> rhs: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;
var<private> vms: Vms;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    vms = vms_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || is_halo(count, i) || !has_q(row_class[i]) {
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let v_i = m_i / prm.rho0;
    let c = cell_of(hi + lo);
    let binv = load_correction(i);
    let corrected = prm.corrected != 0u && ls[i * LS_STRIDE + LS_FLAG] > 0.5;
    var a: array<f32, 9>;
    if corrected {
        for (var k = 0u; k < LS_LEN; k++) {
            a[k] = ls[i * LS_STRIDE + k];
        }
    }
    var s_i = vec3<f32>(0.0);
    var d_flux = 0.0;
    var d_g = 0.0;
    var k_ii = vacuum[i];
    // The sizes of the terms, against which the sum is judged.
    var mag_flux = 0.0;
    var mag_g = 0.0;
    // The linear form's terms beyond sum_j c_ij, and sum_j c_ij d_ij (rows
    // without the corrected K).
    var lin_ii = 0.0;
    var k_d = vec3<f32>(0.0);
    var cover = 0.0;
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
            if kind[j] == KIND_FLUID && row_class[j] == ROW_FLUID {
                cover += mass[j] * wendland(sqrt(r2), prm.inv_h, prm.norm);
            }
            let e = vec3_of(wendland_grad(sqrt(r2), prm.inv_h, prm.norm) * d);
            let v_j = mass[j] / prm.rho0;
            s_i += v_j * e;
            let w = binv * (v_j * e);
            let from_j = dot(load_correction(j) * (v_i * e), w);
            if has_v(kind[j], row_class[j]) {
                d_flux += beta[j] * from_j;
                mag_flux += abs(beta[j] * from_j);
            }
            d_g -= from_j;
            let k = select(ppe_coupling(r2, m_i, mass[j]), ls_coupling(a, d, mass[j]), corrected);
            k_ii += k;
            mag_g += abs(from_j) + abs(k);
            if !corrected {
                let gj = 0.5 * k * dot(vec3_of(d), load_correction(j) * (v_i * e));
                lin_ii += gj;
                mag_g += abs(gj);
                k_d += k * vec3_of(d);
            }
        }
    }
    let own = dot(binv * s_i, binv * s_i);
    if has_v(kind[i], row_class[i]) {
        d_flux -= beta[i] * own;
        mag_flux += beta[i] * own;
    }
    d_g += own;
    var s_ii = k_ii + d_g;
    var f = FORM_CORRECTED;
    if !corrected {
        let gi = 0.5 * dot(k_d, binv * s_i);
        lin_ii += gi;
        mag_g += abs(gi);
        let linear = k_ii + lin_ii > FORM_DIAG_MIN * k_ii;
        f = select(FORM_SHAO_LO, FORM_LINEAR, linear);
        s_ii = select(k_ii, k_ii + lin_ii, linear);
    }
    let diag = d_flux + vms.stab * beta[i] * s_ii;
    // A fluid row whose flux terms take most of the stabilisation's diagonal
    // or more (a particle just behind a thin front: its one-sided support
    // makes -beta |B^-1 s_i|^2 large) cannot hold a pressure: it joins the
    // free surface, p = 0 (moved there by `vms_unknowns::pack`).
    // A wall row holds a pressure only under the fluid: where the summation
    // density of the fluid rows (not the free surface) at it reaches
    // WALL_COVER of the lattice's. Ahead of a front (the fluid in the
    // kernel's tail alone) or under a film of surface particles, with one
    // fluid row two spacings up, its row is all but empty, and the solves
    // gave such walls tens to hundreds of kPa, alternating in sign from
    // step to step, that threw the film off; with q = 0 there the film
    // meets the wall as it meets the air, and `vms_displace` keeps it out
    // of the wall.
    let dry = kind[i] != KIND_FLUID && cover < WALL_COVER * prm.rho_ref;
    if dry || (kind[i] == KIND_FLUID && !(diag > FORM_DIAG_MIN * vms.stab * beta[i] * s_ii)) {
        form[i] = FORM_FREE;
        rhs[i * STRIDE] = 0.0;
        inv_diag[i * STRIDE] = 1.0;
        return;
    }
    form[i] = f;
    let mag = mag_flux + vms.stab * beta[i] * (abs(vacuum[i]) + mag_g + own);
    // A diagonal lost in the f32 sum of its terms, or negative, is no
    // guide: that row stays unscaled.
    inv_diag[i * STRIDE] = select(1.0, 1.0 / diag, diag > 1e-3 * mag);
}
