// The multiplicative cycle's residual after its coarse correction, without
// an operator apply: with z += scale P x (P piecewise constant over the
// free rows), r - A z changes by -scale A P x, and A P is the operator's
// per-row couplings to the 3^d cells around the row's own (the operator
// records them once per solve, e.g. `ppe_couplings`):
//   t_i -= scale * sum_o C[i][o] x[cell(i) + o]
// With the smoothed transfer, z += P_s x and C is A P_s, the 5^d
// couplings of `ppe_smoothed` (lv.radius 2, scale 1).
// One thread per cell over its sorted rows; rows with zero couplings
// (fixed, halo) are left as they are.

#import dispatch
#import stencil

@group(0) @binding(0) var<storage, read> lv: Level;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> couplings: array<f32>;
@group(0) @binding(3) var<storage, read> from_level: array<f32>;
@group(0) @binding(4) var<storage, read_write> to_vec: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let key = flat_index(wid, nwg, lid);
    if key >= lv.n {
        return;
    }
    let c = level_cell(lv, key);
    // Radius 1 (A P) or 2 (A P_s, the smoothed transfer's rows).
    var xs: array<f32, 125>;
    for (var k = 0u; k < lv.stencil; k++) {
        let nb = c + offset_of(k, lv.radius);
        xs[k] = 0.0;
        if level_inside(lv, nb) {
            xs[k] = from_level[level_key(lv, nb)];
        }
    }
    for (var i = cell_start[key]; i < cell_start[key + 1u]; i++) {
        var sum = 0.0;
        for (var k = 0u; k < lv.stencil; k++) {
            sum += couplings[i * lv.stencil + k] * xs[k];
        }
        to_vec[i] -= lv.scale * sum;
    }
}
