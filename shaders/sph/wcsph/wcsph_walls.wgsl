// Wall pressure extrapolated from the fluid (Adami et al. 2012), for fixed
// walls (a_w = 0):
//   p_w = [sum_f p_f W_wf + g . sum_f rho_f r_wf W_wf] / sum_f W_wf,
// r_wf = x_w - x_f; rho_w from the inverse Tait EOS. A wall particle with
// no fluid in reach gets p = 0, rho = rho0. Walking the cells, strips with
// no fluid are skipped (neighbour-list rows of walls list fluid only).

#import dispatch
#import particle
#import ds
#import walk
#import fluid_strips
#import wendland
#import wcsph

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Wcsph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> kind: array<u32>;
@group(0) @binding(7) var<storage, read_write> density: array<f32>;
@group(0) @binding(8) var<storage, read_write> pressure: array<f32>;
@group(0) @binding(9) var<storage, read> nb_list: array<u32>;
@group(0) @binding(10) var<storage, read> cell_fluid: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Wcsph;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_WALL {
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let nbr = walk_of(i, hi + lo);
    let g = vecd_of(prm.gravity);
    var sum_pw = 0.0;
    var sum_rw = 0.0;
    var sum_w = 0.0;
    for (var s = 0u; s < walk_runs(nbr); s++) {
        if !nbr.listed && !strip_has_fluid(nbr.c, s) {
            continue;
        }
        let r = walk_run(nbr, s);
        for (var k = r.x; k < r.y; k++) {
            let j = walk_at(nbr, k);
            if kind[j] != KIND_FLUID {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 < prm.support2 {
                let w = wendland(sqrt(r2), prm.inv_h, prm.norm);
                sum_pw += pressure[j] * w;
                sum_rw += density[j] * dot(g, d) * w;
                sum_w += w;
            }
        }
    }
    var p = 0.0;
    if sum_w > 0.0 {
        p = (sum_pw + sum_rw) / sum_w;
    }
    pressure[i] = p;
    density[i] = tait_density(p);
}
