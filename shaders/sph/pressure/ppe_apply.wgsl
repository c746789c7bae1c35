// Matrix-free PPE operator y = K x (see `ppe_rhs`): free rows
//   y_i = sum_j K_ij (x_i - x^_j), x^_j = x_j for free j, 0 for surface j,
// summed over active neighbours in difference form (no cancellation of
// large diagonal and off-diagonal products in f32); fixed rows y_i = x_i.
// plus the vacuum coupling of surface-band rows (`vacuum`, from `ppe_rhs`).
// K_ij is recomputed from the positions: no matrix is stored. Rows that
// `ppe_corrected` built use its c_ij in place of K_ij.

#import dispatch
#import particle
#import ds
#import walk
#import wendland
#import isph

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read> row_class: array<u32>;
@group(0) @binding(8) var<storage, read> x: array<f32>;
@group(0) @binding(9) var<storage, read> vacuum: array<f32>;
@group(0) @binding(10) var<storage, read> ls: array<f32>;
@group(0) @binding(11) var<storage, read_write> y: array<f32>;
@group(0) @binding(12) var<storage, read> nb_list: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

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
    // Halo rows are their owners': zero here, so dot products sum own rows.
    if is_halo(count, i) {
        y[i] = 0.0;
        return;
    }
    let x_i = x[i];
    if row_class[i] < ROW_FLUID {
        y[i] = x_i;
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let nbr = walk_of(i, hi + lo);
    var sum = vacuum[i] * x_i;
    let corrected = prm.corrected != 0u && ls[i * LS_STRIDE + LS_FLAG] > 0.5;
    var a: array<f32, 9>;
    if corrected {
        for (var k = 0u; k < LS_LEN; k++) {
            a[k] = ls[i * LS_STRIDE + k];
        }
    }
    for (var s = 0u; s < walk_runs(nbr); s++) {
        let r = walk_run(nbr, s);
        for (var kk = r.x; kk < r.y; kk++) {
            let j = walk_at(nbr, kk);
            let cls = row_class[j];
            if cls == ROW_INACTIVE {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            var k = 0.0;
            if corrected {
                k = ls_coupling(a, d, mass[j]);
            } else {
                k = ppe_coupling(dot(d, d), m_i, mass[j]);
            }
            let x_j = select(0.0, x[j], cls >= ROW_FLUID);
            sum += k * (x_i - x_j);
        }
    }
    y[i] = sum;
}
