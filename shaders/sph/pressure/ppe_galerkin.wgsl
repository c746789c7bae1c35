// The PPE operator on the background cells, R K P with piecewise-constant
// P over the free rows: per cell c, 3^d couplings L[c][o], the sum over the
// free rows i of c of their couplings to the cells (shared/ppe_cells.wgsl).
// One thread per cell over its sorted rows, neighbour cells one by one:
// deterministic, no atomics.

#import dispatch
#import particle
#import ds
#import cells
#import wendland
#import isph
#import stencil
#import ppe_cells

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> prm_in: Isph;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(4) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(5) var<storage, read> mass: array<f32>;
@group(0) @binding(6) var<storage, read> row_class: array<u32>;
@group(0) @binding(7) var<storage, read> vacuum: array<f32>;
@group(0) @binding(8) var<storage, read_write> stencils: array<f32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> prm: Isph;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    prm = prm_in;
    let key = flat_index(wid, nwg, lid);
    if key >= grid.n_cells {
        return;
    }
    let len = select(9u, 27u, DIM == 3u);
    var acc: array<f32, 27>;
    for (var k = 0u; k < 27u; k++) {
        acc[k] = 0.0;
    }
    var lv: Level;
    lv.dims = grid.dims;
    lv.strides = grid.strides;
    let c = level_cell(lv, key);
    for (var i = cell_start[key]; i < cell_start[key + 1u]; i++) {
        if row_class[i] < ROW_FLUID {
            continue;
        }
        var shao_lo: array<f32, 9>;
        let row = row_cell_couplings(i, c, len, false, shao_lo);
        for (var k = 0u; k < len; k++) {
            acc[k] += row[k];
        }
    }
    for (var k = 0u; k < len; k++) {
        stencils[key * len + k] = acc[k];
    }
}
