// After `vms_unknowns::unpack`, the velocity and the step's displacement
// of each fluid particle in the system (`displace.wgsl`), from the
// solution x (halo copies refreshed), so the pass is order-free:
// - collisions: two fluid particles closer than half a spacing lose their
//   approach (restitution 0.2). The kernel's gradient vanishes as they
//   meet, so neither the pressure nor the divergence constraint resists
//   it: under the dam break's thinning front particles paired up at
//   0.05 dx, and the pressure that parted them threw them ahead of it.
// - no penetration: closer than dx to wall particles it loses the velocity
//   component into them. A one-layer wall's pressure stops a thin, fast
//   film only once it is inside the kernel's near field.
// - Lind's shifting on fluid rows off the free surface (summation density
//   of the second lattice row or more), less its part towards surface
//   particles in the support: without it particles clump under the front;
//   with that part, it pushed the row behind the tip into the tip.
// - kept WALL_GAP dx off the walls' line.

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import vms
#import displace

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> count_in: Count;
@group(0) @binding(2) var<storage, read> prm_in: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read> kind: array<u32>;
@group(0) @binding(8) var<storage, read> row_class: array<u32>;
@group(0) @binding(9) var<storage, read> density: array<f32>;
@group(0) @binding(10) var<storage, read> x: array<f32>;
@group(0) @binding(11) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(12) var<storage, read_write> disp: array<vecd>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Isph;

fn v_of(j: u32) -> vecd {
    var v = vecd(0.0);
    for (var a = 0u; a < DIM; a++) {
        v[a] = x[j * STRIDE + 1u + a];
    }
    return v;
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || is_halo(count, i) || !has_v(kind[i], row_class[i]) {
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let c = cell_of(hi + lo);
    var normal = vecd(0.0);
    var grad_c = vecd(0.0);
    let v_i = v_of(i);
    var v = v_i;
    var to_surface = vecd(0.0);
    var d_near = vecd(0.0);
    var r_near = 3.0e38;
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.support2 || r2 == 0.0 {
                continue;
            }
            let rr = sqrt(r2);
            if row_class[j] == ROW_SURFACE {
                to_surface -= d / rr;
            }
            grad_c += mass[j] / prm.rho0 * wendland_grad(rr, prm.inv_h, prm.norm) * d;
            if kind[j] != KIND_FLUID {
                normal += wall_normal_term(d, rr);
                if rr < r_near {
                    r_near = rr;
                    d_near = d;
                }
            } else if has_v(kind[j], row_class[j]) {
                v += collision_term(d, rr, v_i - v_of(j));
            }
        }
    }
    v = no_penetration(v, normal);
    vel[i] = v;
    var shift = vecd(0.0);
    if row_class[i] == ROW_FLUID && prm.shift > 0.0 && density[i] >= prm.c_second * prm.rho_ref {
        shift = lind_shift(v, grad_c);
        let len = length(to_surface);
        if len > 0.0 {
            let n = to_surface / len;
            shift -= max(dot(shift, n), 0.0) * n;
        }
    }
    disp[i] = keep_off_walls(prm.dt * v + shift, normal, d_near);
}
