// Sort stage 4: the final place of each particle is its cell's start plus the
// number of particles in the cell with a smaller id. The order within a cell
// is then by particle id, whatever the order of the atomics, of the input, or
// of the rank count: reruns and restarts give the same bits. Cost per
// particle is one read of its cell's ids, less than a neighbour loop.

#import dispatch
#import particle
#import cells

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> keys: array<u32>;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> id: array<u32>;
@group(0) @binding(4) var<storage, read> cell_ids: array<u32>;
@group(0) @binding(5) var<storage, read_write> perm: array<u32>;
@group(0) @binding(6) var<storage, read> grid_in: Grid;
@group(0) @binding(7) var<storage, read> slots: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    let k = keys[i];
    let start = cell_start[k];
    // Discarded copies are dropped after the sort: their order is moot
    // (and ranking a whole halo layer by id would be quadratic).
    if k == grid.n_cells + 1u {
        perm[start + slots[i]] = i;
        return;
    }
    let end = cell_start[k + 1u];
    let me = id[i];
    var rank = 0u;
    for (var j = start; j < end; j++) {
        rank += u32(cell_ids[j] < me);
    }
    perm[start + rank] = i;
}
