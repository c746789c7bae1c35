// Neighbour lists (`grid::NeighbourList`): row i of `nb_list` (NB_STRIDE
// words) holds the number of particle i's candidates within the cutoff, then
// as many of them as fit, in strip order. A count of NB_STRIDE or more marks
// an overflowed row: its readers walk the strips instead (`walk.wgsl`).
// Particles out of the domain get none. Under WALL_ROWS_FLUID a plain wall
// particle's row lists fluid candidates only: its one reader (WCSPH's wall
// pressure) skips the rest, and most wall particles of a terrain have no
// fluid near, so their rows skip every strip whose cells hold no fluid
// (`fluid_strips.wgsl`) and read as empty. Distances are taken from the
// positions' high words alone, the cutoff widened on the host by what the
// low words can add: the rows may hold a few candidates past the cutoff,
// which readers test anyway, and loads fall by half.

#import dispatch
#import particle
#import neighbours
#import fluid_strips

override NB_STRIDE: u32 = 1u;
override WALL_ROWS_FLUID: bool = false;

struct ListParams {
    cutoff2: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: ListParams;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> kind: array<u32>;
@group(0) @binding(7) var<storage, read_write> nb_list: array<u32>;
@group(0) @binding(8) var<storage, read> cell_fluid: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    let cutoff2 = prm_in.cutoff2;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    let base = i * NB_STRIDE;
    if (kind[i] & FLAG_OUT) != 0u {
        nb_list[base] = 0u;
        return;
    }
    let hi = pos_hi[i];
    let c = cell_of(hi + pos_lo[i]);
    let fluid_only = WALL_ROWS_FLUID && kind[i] == KIND_WALL;
    var n = 0u;
    for (var s = 0u; s < grid.n_strips; s++) {
        if fluid_only && !strip_has_fluid(c, s) {
            continue;
        }
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            if fluid_only && kind[j] != KIND_FLUID {
                continue;
            }
            let d = hi - pos_hi[j];
            if dot(d, d) < cutoff2 {
                if n + 1u < NB_STRIDE {
                    nb_list[base + 1u + n] = j;
                }
                n++;
            }
        }
    }
    nb_list[base] = n;
}
