// ISPH predictor rates for each fluid particle: Morris laminar viscosity
// (walls no-slip, at rest), the wall function's friction (when the case has
// one) and gravity,
//   a_i = sum_j 2 nu V_j F_ij r^2 / (r^2 + eta^2) (v_i - v_j) + a_wall + g,
// and the time-step bound min(h / |v|, sqrt(h / |a|)), or -1 (non-finite
// state) / -2 (faster than max_speed) to flag divergence through the min
// reduction. No sound speed: the pressure comes from the Poisson solve.

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import isph
#import wall_function

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> vel: array<vecd>;
@group(0) @binding(7) var<storage, read> mass: array<f32>;
@group(0) @binding(8) var<storage, read> kind: array<u32>;
@group(0) @binding(9) var<storage, read_write> acc: array<vecd>;
@group(0) @binding(10) var<storage, read_write> dt_bound: array<f32>;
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
    // Halo copies: their owner computes them (and bounds dt).
    if kind[i] != KIND_FLUID || is_halo(count, i) {
        acc[i] = vecd(0.0);
        dt_bound[i] = 3.0e38;
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let v_i = vel[i];
    let c = cell_of(hi + lo);
    var a = vecd(0.0);
    var walls = wall_sum_empty();
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let f = wendland_grad(sqrt(r2), prm.inv_h, prm.norm);
            var v_j = vel[j];
            if kind[j] != KIND_FLUID {
                v_j = vecd(0.0);
                wall_sum_add(&walls, r2, mass[j] * f * d, wendland(sqrt(r2), prm.inv_h, prm.norm), v_j);
            }
            a += 2.0 * prm.nu * mass[j] / prm.rho0 * f * r2 / (r2 + prm.eta2) * (v_i - v_j);
        }
    }
    a += wall_friction(walls, v_i, prm.dx, prm.wall_ks, prm.nu) + vecd_of(prm.gravity);
    acc[i] = a;
    let speed = length(v_i);
    let am = length(a);
    var bound = min(prm.h / max(speed, 1e-30), sqrt(prm.h / max(am, 1e-30)));
    if !(finite(am) && finite(speed)) {
        bound = -1.0;
    } else if speed > prm.max_speed {
        bound = -2.0;
    }
    dt_bound[i] = bound;
}
