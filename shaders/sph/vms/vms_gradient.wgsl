// First pass of the VMS operator: g = G q, the corrected gradient of q
// (B^-1 from `vms_prepare`) at every particle of the system, fluid and
// wall alike; fixed q (spray, inactive) count as 0. The second pass
// (`vms_apply`) reads it at the neighbours.

#import dispatch
#import particle
#import ds
#import walk
#import wendland
#import vms
#import stored_correction

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read> row_class: array<u32>;
@group(0) @binding(8) var<storage, read> corr: array<f32>;
@group(0) @binding(9) var<storage, read> x: array<f32>;
@group(0) @binding(10) var<storage, read_write> g: array<vecd>;
@group(0) @binding(11) var<storage, read> nb_list: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

fn q_of(j: u32) -> f32 {
    return select(0.0, x[j * STRIDE], has_q(row_class[j]));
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
    if is_halo(count, i) || row_class[i] == ROW_INACTIVE {
        g[i] = vecd(0.0);
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let q_i = q_of(i);
    let nbr = walk_of(i, hi + lo);
    var sum = vec3<f32>(0.0);
    for (var s = 0u; s < walk_runs(nbr); s++) {
        let r = walk_run(nbr, s);
        for (var kk = r.x; kk < r.y; kk++) {
            let j = walk_at(nbr, kk);
            if row_class[j] == ROW_INACTIVE {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let gw = mass[j] / prm.rho0 * wendland_grad(sqrt(r2), prm.inv_h, prm.norm) * d;
            sum += (q_of(j) - q_i) * vec3_of(gw);
        }
    }
    let v = load_correction(i) * sum;
    var out = vecd(0.0);
    for (var a = 0u; a < DIM; a++) {
        out[a] = v[a];
    }
    g[i] = out;
}
