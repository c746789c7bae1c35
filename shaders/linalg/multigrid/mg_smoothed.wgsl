// Smoothed transfers between the particle unknowns and the finest cell
// level (smoothed aggregation): P_s = (I - w D^-1 A) P, P piecewise
// constant over a cell's free rows, built from the operator's row
// couplings C = A P (3^d per row, zero for fixed rows) and 1 / diag(A):
//   P_s[i][c(i) + o] = [o = 0] - w C[i][o] / a_ii
//   restrict: cells[c] = sum of P_s[i][c] v_i over the free rows i of the
//             cells around c
//   prolong:  z_i += scale sum_o P_s[i][c(i) + o] cells[c(i) + o]
// `lv` is the operator's cells with omega = w. One thread per cell over
// contiguous sorted rows: no atomics, a fixed summation order.

#import dispatch
#import stencil
#import transfer
#import smoothed_transfer

@group(0) @binding(0) var<storage, read> tr: Transfer;
@group(0) @binding(1) var<storage, read> lv: Level;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> row_class: array<u32>;
@group(0) @binding(4) var<storage, read> couplings: array<f32>;
@group(0) @binding(5) var<storage, read> inv_diag: array<f32>;
@group(0) @binding(6) var<storage, read> from_vec: array<f32>;
@group(0) @binding(7) var<storage, read_write> to_vec: array<f32>;

@compute @workgroup_size(WG)
fn restrict_smoothed(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                     @builtin(local_invocation_index) lid: u32) {
    let c = flat_index(wid, nwg, lid);
    if c >= tr.n_cells {
        return;
    }
    let cc = level_cell(lv, c);
    var sum = 0.0;
    for (var k = 0u; k < lv.stencil; k++) {
        let o = stencil_offset(k);
        let nb = cc + o;
        if !level_inside(lv, nb) {
            continue;
        }
        let nk = level_key(lv, nb);
        // Rows of cell c + o reach c at offset -o.
        let back = stencil_index(-o);
        for (var i = cell_start[nk]; i < cell_start[nk + 1u]; i++) {
            if row_class[i] >= tr.free_row {
                sum += smoothed_entry(i, back) * from_vec[i];
            }
        }
    }
    to_vec[c] = sum;
}

@compute @workgroup_size(WG)
fn prolong_smoothed(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                    @builtin(local_invocation_index) lid: u32) {
    let c = flat_index(wid, nwg, lid);
    if c >= tr.n_cells {
        return;
    }
    let cc = level_cell(lv, c);
    var xs: array<f32, 27>;
    for (var k = 0u; k < lv.stencil; k++) {
        let nb = cc + stencil_offset(k);
        xs[k] = 0.0;
        if level_inside(lv, nb) {
            xs[k] = from_vec[level_key(lv, nb)];
        }
    }
    for (var i = cell_start[c]; i < cell_start[c + 1u]; i++) {
        if row_class[i] < tr.free_row {
            continue;
        }
        var sum = 0.0;
        for (var k = 0u; k < lv.stencil; k++) {
            sum += smoothed_entry(i, k) * xs[k];
        }
        to_vec[i] += tr.scale * sum;
    }
}
