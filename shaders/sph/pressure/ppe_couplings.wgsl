// The PPE operator's rows against piecewise-constant cell vectors, K P:
// per free row i its 3^d couplings C[i][o] to the cells around its own
// (shared/ppe_cells.wgsl; Shao-Lo's K_ij, or the corrected Laplacian's
// c_ij on the rows `ppe_corrected` built), so that (K P x)_i =
// sum_o C[i][o] x[cell(i) + o]. Fixed and halo rows are zero.
// The cell multigrid updates its residual after the coarse correction with
// them (`mg_coupled`), an operator apply's worth of neighbour walking saved
// per application. One thread per row: a thread per cell over its rows
// passes lavapipe's 65 535 loop iterations an invocation in 3D.

#import dispatch
#import particle
#import ds
#import cells
#import wendland
#import isph
#import stencil
#import sorted_rows
#import ppe_cells

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read> row_class: array<u32>;
@group(0) @binding(8) var<storage, read> vacuum: array<f32>;
@group(0) @binding(9) var<storage, read> ls: array<f32>;
@group(0) @binding(10) var<storage, read_write> couplings: array<f32>;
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
    let len = select(9u, 27u, DIM == 3u);
    var row: array<f32, 27>;
    if i < cell_start[grid.n_cells] && row_class[i] >= ROW_FLUID && !is_halo(count, i) {
        var lv: Level;
        lv.dims = grid.dims;
        lv.strides = grid.strides;
        let corrected = prm.corrected != 0u && ls[i * LS_STRIDE + LS_FLAG] > 0.5;
        var a: array<f32, 9>;
        if corrected {
            for (var k = 0u; k < LS_LEN; k++) {
                a[k] = ls[i * LS_STRIDE + k];
            }
        }
        row = row_cell_couplings(i, level_cell(lv, row_cell(i)), len, corrected, a);
    }
    for (var k = 0u; k < len; k++) {
        couplings[i * len + k] = row[k];
    }
}
