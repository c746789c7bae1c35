// First VMS pass at x^n (after the PPE's row classes): per particle the
// stabilisation beta (halo copies included: the operator reads it at
// neighbours), the gradient correction B^-1 (`correction.wgsl`), the
// right-hand side of the block system (scaled as in `sph::vms`)
//   q row:        -D_m[beta (v^n + dt g)]
//   velocity row: v^n + beta dt nu L v^n + dt g
// with D_m the corrected divergence of a field that vanishes on the walls
// (see `vms_apply`: the subgrid velocity's v^n and gravity terms, whose
// divergence is zero inside the fluid but not where it meets a wall),
// L v_i = -sum_j K_ij (v_i - v_j) the Morris Laplacian (walls at rest),
// and the velocity rows' inverse diagonal (`vms_diagonal` the q rows').

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import correction
#import vms

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> vms_in: Vms;
@group(0) @binding(4) var<storage, read> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(6) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(7) var<storage, read> vel: array<vecd>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> kind: array<u32>;
@group(0) @binding(10) var<storage, read> row_class: array<u32>;
@group(0) @binding(11) var<storage, read_write> beta: array<f32>;
@group(0) @binding(12) var<storage, read_write> corr: array<f32>;
@group(0) @binding(13) var<storage, read_write> rhs: array<f32>;
@group(0) @binding(14) var<storage, read_write> inv_diag: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;
var<private> vms: Vms;

// beta = tau rho0 / dt, tau = (1/rho0) (tau_dyn/dt + c2 |v|/h# + c1 nu/h#^2)^-1.
fn beta_of(v: vecd) -> f32 {
    let h = vms.h_sharp;
    let rate = vms.tau_dyn / prm.dt + vms.c2 * length(v) / h + vms.c1 * prm.nu / (h * h);
    return vms.tau_scale / (prm.dt * rate);
}

fn v_of(j: u32) -> vecd {
    return select(vecd(0.0), vel[j], kind[j] == KIND_FLUID);
}

// beta (v^n + dt g) where the velocity is free, 0 on walls.
fn source_of(j: u32) -> vecd {
    if !has_v(kind[j], row_class[j]) {
        return vecd(0.0);
    }
    let v = v_of(j);
    return beta_of(v) * (v + prm.dt * vecd_of(prm.gravity));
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
    beta[i] = beta_of(v_of(i));
    // Halo rows are their owners': no right-hand side, a diagonal that
    // keeps Jacobi's z at zero.
    if is_halo(count, i) {
        for (var k = 0u; k < STRIDE; k++) {
            rhs[o + k] = 0.0;
            inv_diag[o + k] = 3.0e38;
        }
        return;
    }
    let cls = row_class[i];
    let v_i = v_of(i);
    let b = beta_of(v_i);
    let h_i = source_of(i);
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let c = cell_of(hi + lo);
    var b0 = vec3<f32>(0.0);
    var b1 = vec3<f32>(0.0);
    var b2 = vec3<f32>(0.0, 0.0, select(0.0, 1.0, DIM == 2u));
    // Rows of sum_j V_j grad W_ij (h_j - h_i)^T, h = `source_of`.
    var n0 = vec3<f32>(0.0);
    var n1 = vec3<f32>(0.0);
    var n2 = vec3<f32>(0.0);
    var k_sum = 0.0;
    var lap = vecd(0.0);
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
            let vj = mass[j] / prm.rho0;
            let gw = vec3_of(vj * wendland_grad(sqrt(r2), prm.inv_h, prm.norm) * d);
            let xji = -vec3_of(d);
            b0 += gw.x * xji;
            b1 += gw.y * xji;
            b2 += gw.z * xji;
            let dh = vec3_of(source_of(j) - h_i);
            n0 += gw.x * dh;
            n1 += gw.y * dh;
            n2 += gw.z * dh;
            let k = ppe_coupling(r2, m_i, mass[j]);
            k_sum += k;
            lap -= k * (v_i - v_of(j));
        }
    }
    let binv = correction_inverse(b0, b1, b2, CORRECTION_FLOOR);
    for (var k = 0u; k < 9u; k++) {
        corr[i * 9u + k] = binv[k / 3u][k % 3u];
    }
    let div = dot(binv[0], n0) + dot(binv[1], n1) + dot(binv[2], n2);
    rhs[o] = select(0.0, -div, has_q(cls));
    inv_diag[o] = 1.0;
    let dt = prm.dt;
    let moving = has_v(kind[i], cls);
    let f = v_i + b * dt * prm.nu * lap + dt * vecd_of(prm.gravity);
    let d_v = 1.0 + (1.0 - b) * dt * prm.nu * k_sum;
    for (var a = 0u; a < DIM; a++) {
        rhs[o + 1u + a] = select(0.0, f[a], moving);
        inv_diag[o + 1u + a] = select(1.0, 1.0 / d_v, moving);
    }
}
