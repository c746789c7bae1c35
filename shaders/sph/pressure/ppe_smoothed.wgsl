// The Shao-Lo PPE operator's rows against the smoothed transfer's cell
// vectors, S = K P_s with P_s = (I - w D^-1 K) P (shared/ppe_cells.wgsl
// gives C = K P): per free row i its 5^d couplings to the cells within 2
// of its own, index `index_of(o, 2)`. With K_ii = a_ii and K_ij = -k_ij
// between free rows,
//   S[i] = (1 - w) C[i] + w sum over free j != i of k_ij C[j] / a_jj,
// C[j] shifted by the offset of j's cell from i's. Fixed and halo rows
// are zero. `mg_smoothed_galerkin` makes the cell operator from them.
// One thread per row (lavapipe ends every loop of an invocation past 65 535
// iterations in all, which a thread per cell passes in 3D).

#import dispatch
#import particle
#import ds
#import cells
#import wendland
#import isph
#import stencil
#import sorted_rows

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> lv: Level;
@group(0) @binding(4) var<storage, read> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(6) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(7) var<storage, read> mass: array<f32>;
@group(0) @binding(8) var<storage, read> row_class: array<u32>;
@group(0) @binding(9) var<storage, read> couplings: array<f32>;
@group(0) @binding(10) var<storage, read> inv_diag: array<f32>;
@group(0) @binding(11) var<storage, read_write> rows: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

// Writes S[i] for the free row i of cell c into `rows`.
fn smoothed_row(i: u32, c: ivecd, row_len: u32) {
    let len = lv.stencil;
    let w = lv.omega;
    var acc: array<f32, 125>;
    for (var q = 0u; q < 125u; q++) {
        acc[q] = 0.0;
    }
    for (var k = 0u; k < len; k++) {
        acc[index_of(stencil_offset(k), 2u)] = (1.0 - w) * couplings[i * len + k];
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    let dims = ivecd_of(grid.dims);
    for (var kc = 0u; kc < len; kc++) {
        let oc = stencil_offset(kc);
        let nb = c + oc;
        if !(all(nb >= ivecd(0)) && all(nb < dims)) {
            continue;
        }
        let nk = key_of(nb);
        for (var j = cell_start[nk]; j < cell_start[nk + 1u]; j++) {
            if j == i || row_class[j] < ROW_FLUID {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let f = w * ppe_coupling(dot(d, d), m_i, mass[j]) * inv_diag[j];
            if f == 0.0 {
                continue;
            }
            for (var kj = 0u; kj < len; kj++) {
                acc[index_of(oc + stencil_offset(kj), 2u)] += f * couplings[j * len + kj];
            }
        }
    }
    for (var q = 0u; q < row_len; q++) {
        rows[i * row_len + q] = acc[q];
    }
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
    let row_len = select(25u, 125u, DIM == 3u);
    if i < cell_start[grid.n_cells] && row_class[i] >= ROW_FLUID && !is_halo(count, i) {
        smoothed_row(i, level_cell(lv, row_cell(i)), row_len);
    } else {
        for (var q = 0u; q < row_len; q++) {
            rows[i * row_len + q] = 0.0;
        }
    }
}
