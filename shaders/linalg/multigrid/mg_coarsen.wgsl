// Galerkin coarsening of the cell hierarchy with piecewise-constant
// transfers: A_coarse = R A_fine P, where a coarse cell aggregates the 2^d
// fine cells under it. A coarse stencil entry sums the fine couplings from
// the children to the fine cells under the neighbouring coarse cell; the
// sums run in a fixed order (deterministic). One thread per coarse cell;
// on a window, the coarse cells whose children all lie in the fine window
// (a rank's own cells) are exact, the others are the halo's to overwrite.

#import dispatch
#import stencil

@group(0) @binding(0) var<storage, read> fine: Level;
@group(0) @binding(1) var<storage, read> coarse: Level;
@group(0) @binding(2) var<storage, read> fine_stencil: array<f32>;
@group(0) @binding(3) var<storage, read_write> coarse_stencil: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= coarse.n {
        return;
    }
    let cc = level_cell(coarse, i);
    // Coarse radius at most 2 (fine 3, see `hierarchy.rs`): 5^3 entries.
    var acc: array<f32, 125>;
    for (var k = 0u; k < 125u; k++) {
        acc[k] = 0.0;
    }
    let children = 1u << DIM;
    for (var ch = 0u; ch < children; ch++) {
        var f = 2 * cc;
        for (var a = 0u; a < DIM; a++) {
            f[a] += i32((ch >> a) & 1u);
        }
        if !level_inside(fine, f) {
            continue;
        }
        let fk = level_key(fine, f);
        for (var k = 0u; k < fine.stencil; k++) {
            // A child in the window's halo may couple to cells past it.
            let nb = f + offset_of(k, fine.radius);
            if !level_in_whole(fine, nb) {
                continue;
            }
            // Floor division of a non-negative cell index by 2.
            let o = (nb >> uvecd(1u)) - cc;
            acc[index_of(o, coarse.radius)] += fine_stencil[fk * fine.stencil + k];
        }
    }
    for (var k = 0u; k < coarse.stencil; k++) {
        coarse_stencil[i * coarse.stencil + k] = acc[k];
    }
}
