// Third PPE pass when the case asks for the corrected Laplacian (see
// `ls_basis` in shared/isph.wgsl): per fluid row (and wall row, where the
// VMS scheme's walls carry Laplacian rows: `CORRECTED_WALLS`), the weighted moment
// matrix M_i of the quadratic basis over its active neighbours, solved for
// a_i = M_i^-1 e / h^2 by a scaled Cholesky factorisation, then the row's
// diagonal sum_j c_ij (+ the free surface's term) replaces the one
// `ppe_rhs` wrote.
//
// Free surface: a row in the surface band fits one more point, p = 0 at
// distance delta (`surface_distance`) along m1 = sum_j K_ij (x_i - x_j),
// the side its support is missing, weighted as all its neighbours together
// so the fit honours the Dirichlet value; its coefficient is the row's
// `vacuum` term.
//
// A row whose M_i is near singular (too few or collinear neighbours) or
// whose corrected diagonal is not clearly positive keeps the Shao-Lo row:
// flag 0.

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
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read> density: array<f32>;
@group(0) @binding(8) var<storage, read> row_class: array<u32>;
@group(0) @binding(9) var<storage, read_write> ls: array<f32>;
@group(0) @binding(10) var<storage, read_write> inv_diag: array<f32>;
@group(0) @binding(11) var<storage, read_write> vacuum: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

// Scaled Cholesky pivots below this (the scaled matrix has a unit
// diagonal) mark M_i as singular in f32.
const PIVOT_MIN: f32 = 1e-5;
// The corrected diagonal must keep this share of the Shao-Lo one.
const DIAG_MIN: f32 = 0.25;

fn add_point(m: ptr<function, array<f32, 81>>, q: array<f32, 9>, w: f32) {
    for (var a = 0u; a < LS_LEN; a++) {
        for (var b = 0u; b <= a; b++) {
            (*m)[a * 9u + b] += w * q[a] * q[b];
        }
    }
}

fn keep_shao_lo(i: u32) {
    ls[i * LS_STRIDE + LS_FLAG] = 0.0;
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
    if is_halo(count, i) {
        return;
    }
    let wall = row_class[i] == ROW_WALL;
    if !(row_class[i] == ROW_FLUID || (wall && (prm.corrected & CORRECTED_WALLS) != 0u)) {
        keep_shao_lo(i);
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let c = cell_of(hi + lo);
    var m: array<f32, 81>;
    for (var k = 0u; k < 81u; k++) {
        m[k] = 0.0;
    }
    var m1 = vecd(0.0);
    var w_sum = 0.0;
    var shao_lo = 0.0;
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
            let w = ls_weight(r2, mass[j]);
            add_point(&m, ls_basis(-d), w);
            w_sum += w;
            let k = ppe_coupling(r2, m_i, mass[j]);
            m1 += k * d;
            shao_lo += k;
        }
    }
    let ci = density[i] / prm.rho_ref;
    let surface = !wall && in_surface_band(ci) && dot(m1, m1) > 0.0;
    var q_v: array<f32, 9>;
    if surface {
        q_v = ls_basis(surface_distance(ci) * normalize(m1));
        add_point(&m, q_v, w_sum);
    }
    // Cholesky of S M S, S = diag(M)^-1/2, in place (lower triangle).
    var sc: array<f32, 9>;
    for (var a = 0u; a < LS_LEN; a++) {
        let d = m[a * 9u + a];
        if !(d > 0.0) {
            keep_shao_lo(i);
            return;
        }
        sc[a] = inverseSqrt(d);
    }
    for (var a = 0u; a < LS_LEN; a++) {
        for (var b = 0u; b <= a; b++) {
            m[a * 9u + b] *= sc[a] * sc[b];
        }
    }
    for (var a = 0u; a < LS_LEN; a++) {
        var d = m[a * 9u + a];
        for (var k = 0u; k < a; k++) {
            d -= m[a * 9u + k] * m[a * 9u + k];
        }
        if !(d > PIVOT_MIN) {
            keep_shao_lo(i);
            return;
        }
        let l = sqrt(d);
        m[a * 9u + a] = l;
        for (var b = a + 1u; b < LS_LEN; b++) {
            var v = m[b * 9u + a];
            for (var k = 0u; k < a; k++) {
                v -= m[b * 9u + k] * m[a * 9u + k];
            }
            m[b * 9u + a] = v / l;
        }
    }
    // Solve (L L^T) u = S e, a = S u / h^2; e picks the squares.
    var u: array<f32, 9>;
    for (var a = 0u; a < LS_LEN; a++) {
        var v = select(0.0, sc[a], a >= DIM && a < 2u * DIM);
        for (var k = 0u; k < a; k++) {
            v -= m[a * 9u + k] * u[k];
        }
        u[a] = v / m[a * 9u + a];
    }
    for (var a = LS_LEN; a > 0u; a--) {
        let r = a - 1u;
        var v = u[r];
        for (var k = r + 1u; k < LS_LEN; k++) {
            v -= m[k * 9u + r] * u[k];
        }
        u[r] = v / m[r * 9u + r];
    }
    let inv_h2 = prm.inv_h * prm.inv_h;
    var coef: array<f32, 9>;
    for (var a = 0u; a < 9u; a++) {
        coef[a] = select(0.0, sc[a] * u[a] * inv_h2, a < LS_LEN);
    }
    for (var a = 0u; a < LS_LEN; a++) {
        ls[i * LS_STRIDE + a] = coef[a];
    }
    // The row: sum_j c_ij (p_i - p_j) + c_v p_i.
    var vac = 0.0;
    if surface {
        vac = w_sum * ls_dot(coef, q_v);
    }
    var diag = vac;
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            if row_class[j] == ROW_INACTIVE {
                continue;
            }
            diag += ls_coupling(coef, ds_diff(hi, lo, pos_hi[j], pos_lo[j]), mass[j]);
        }
    }
    if !(diag > DIAG_MIN * (shao_lo + vacuum[i])) {
        keep_shao_lo(i);
        return;
    }
    ls[i * LS_STRIDE + LS_FLAG] = 1.0;
    vacuum[i] = vac;
    inv_diag[i] = 1.0 / diag;
}
