// The plain fluid particles in each cell of the sorted set (halo copies
// too), for loops that sum fluid only (`shared/fluid_strips.wgsl`): a wall
// particle skips the strips whose cells hold none.

#import dispatch
#import particle
#import cells

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> kind: array<u32>;
@group(0) @binding(3) var<storage, read_write> cell_fluid: array<u32>;
// Private copy of the read-only struct (see shared/cells.wgsl).
var<private> grid: Grid;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    let c = flat_index(wid, nwg, lid);
    if c >= grid.n_cells {
        return;
    }
    var n = 0u;
    for (var j = cell_start[c]; j < cell_start[c + 1u]; j++) {
        n += u32(kind[j] == KIND_FLUID);
    }
    cell_fluid[c] = n;
}
