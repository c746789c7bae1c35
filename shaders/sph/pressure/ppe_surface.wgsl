// First PPE pass at the predicted positions: summation density rho* over
// every neighbour (walls included) and each row's class:
//   fluid with rho*/rho_ref < surface   -> ROW_SURFACE (Dirichlet p = 0: spray)
//   other fluid                          -> ROW_FLUID
//   wall with a fluid neighbour          -> ROW_WALL (pressure unknown)
//   walls without one, out-of-domain     -> ROW_INACTIVE (not in the system)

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
@group(0) @binding(7) var<storage, read> kind: array<u32>;
@group(0) @binding(8) var<storage, read_write> density: array<f32>;
@group(0) @binding(9) var<storage, read_write> row_class: array<u32>;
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
    let k = kind[i];
    if (k & FLAG_OUT) != 0u {
        row_class[i] = ROW_INACTIVE;
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let c = cell_of(hi + lo);
    var rho = 0.0;
    var fluid_near = false;
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 < prm.support2 {
                rho += mass[j] * wendland(sqrt(r2), prm.inv_h, prm.norm);
                fluid_near = fluid_near || (j != i && kind[j] == KIND_FLUID);
            }
        }
    }
    density[i] = rho;
    if k == KIND_FLUID {
        row_class[i] = select(ROW_FLUID, ROW_SURFACE, rho < prm.surface * prm.rho_ref);
    } else {
        row_class[i] = select(ROW_INACTIVE, ROW_WALL, fluid_near);
    }
}
