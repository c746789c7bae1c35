// Sort stage 1: each particle's cell key, the cell histogram, and the
// particle's provisional slot in its cell (atomic, so unordered; the rank
// stage makes the order deterministic). The last step's halo copies go to
// the discard bucket behind the out-of-domain one.

#import dispatch
#import particle
#import cells

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(4) var<storage, read_write> kind: array<u32>;
@group(0) @binding(5) var<storage, read_write> keys: array<u32>;
@group(0) @binding(6) var<storage, read_write> slots: array<u32>;
@group(0) @binding(7) var<storage, read_write> counts: array<atomic<u32>>;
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
    var k = grid.n_cells;
    let kd = kind[i];
    if is_halo(count, i) {
        k = grid.n_cells + 1u;
    } else if (kd & FLAG_OUT) == 0u {
        k = position_key(pos_hi[i] + pos_lo[i]);
        if k == grid.n_cells {
            kind[i] = kd | FLAG_OUT;
        }
    }
    keys[i] = k;
    slots[i] = atomicAdd(&counts[k], 1u);
}
