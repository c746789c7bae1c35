// ISPH corrector for each fluid particle, at x^n:
//   v^{n+1} = v* - dt/rho0 grad p,  x^{n+1} = x^n + dt v^{n+1} + dr,
// grad p_i = B_i^-1 sum_j V_j (p_j - p_i) grad W_ij with the kernel-gradient
// correction B_i = sum_j V_j grad W_ij (x) (x_j - x_i), exact for a linear
// pressure even where the support is cut (free surface), with fluid
// pressures taken as max(p, 0) (a free-surface flow cannot pull; wall
// pressures keep their sign, as above the water line they are the
// hydrostatic extension); and Lind's shifting
// dr = -A h |v| dt grad C (C = sum_j V_j W_ij), capped at 0.2 dx, and
// none in the free-surface band: there grad C points out of the fluid and
// its tangential part vanishes, so shifting would only inflate the surface.
// Last, no penetration: a particle closer than dx to wall particles (on a
// lattice it is never closer) loses the velocity component into them, along
// their weighted normal. The pressure alone does not stop a thin, fast
// film, whose Neumann wall rows only balance gravity. The displacement goes
// to `disp` (positions are read by neighbours in this pass).

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import isph
#import correction
#import displace

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> pressure: array<f32>;
@group(0) @binding(7) var<storage, read> mass: array<f32>;
@group(0) @binding(8) var<storage, read> row_class: array<u32>;
@group(0) @binding(9) var<storage, read> density: array<f32>;
@group(0) @binding(10) var<storage, read> kind: array<u32>;
@group(0) @binding(11) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(12) var<storage, read_write> disp: array<vecd>;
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
    let cls_i = row_class[i];
    if cls_i != ROW_FLUID && cls_i != ROW_SURFACE {
        disp[i] = vecd(0.0);
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let p_i = max(pressure[i], 0.0);
    let c = cell_of(hi + lo);
    var b0 = vec3<f32>(0.0);
    var b1 = vec3<f32>(0.0);
    var b2 = vec3<f32>(0.0, 0.0, select(0.0, 1.0, DIM == 2u));
    var g = vec3<f32>(0.0);
    var grad_c = vecd(0.0);
    var wall_normal = vecd(0.0);
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let cls = row_class[j];
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let f = wendland_grad(sqrt(r2), prm.inv_h, prm.norm);
            let vj = mass[j] / prm.rho0;
            let gw = vec3_of(f * d);
            grad_c += vj * f * d;
            if kind[j] != KIND_FLUID {
                wall_normal += wall_normal_term(d, sqrt(r2));
            }
            if cls == ROW_INACTIVE {
                continue;
            }
            // x_j - x_i = -d
            let xji = -vec3_of(d);
            b0 += vj * gw.x * xji;
            b1 += vj * gw.y * xji;
            b2 += vj * gw.z * xji;
            var p_j = pressure[j];
            if kind[j] == KIND_FLUID {
                p_j = max(p_j, 0.0);
            }
            g += vj * (p_j - p_i) * gw;
        }
    }
    let grad_p = correction_inverse(b0, b1, b2, 0.0) * g;
    var gp: vecd;
    for (var a = 0u; a < DIM; a++) {
        gp[a] = grad_p[a];
    }
    let dt = prm.dt;
    let v_star = vel[i];
    let v_new = no_penetration(v_star - dt / prm.rho0 * gp, wall_normal);
    vel[i] = v_new;
    var shift = vecd(0.0);
    if cls_i == ROW_FLUID && prm.shift > 0.0 && !in_surface_band(density[i] / prm.rho_ref) {
        shift = lind_shift(v_new, grad_c);
    }
    disp[i] = dt * v_new + shift;
}
