// The bottom of the cell multigrid: the coarsest level (at most 16 cells)
// as a dense matrix, inverted in place by Gauss-Jordan without pivoting (it
// is symmetric positive semi-definite). A pivot that has vanished
// (an empty cell, or a cell group with no Dirichlet row below it) drops
// its row and column, so the inverse acts on the rest. One thread: the
// matrix is tiny, and it is built once per solve.

#import stencil

@group(0) @binding(0) var<storage, read> lv: Level;
@group(0) @binding(1) var<storage, read> stencil: array<f32>;
@group(0) @binding(2) var<storage, read_write> inv: array<f32>;

@compute @workgroup_size(1)
fn main() {
    let m = lv.n;
    for (var i = 0u; i < m * m; i++) {
        inv[i] = 0.0;
    }
    for (var i = 0u; i < m; i++) {
        let c = level_cell(lv, i);
        for (var k = 0u; k < lv.stencil; k++) {
            let nb = c + offset_of(k, lv.radius);
            if level_inside(lv, nb) {
                inv[i * m + level_key(lv, nb)] += stencil[i * lv.stencil + k];
            }
        }
    }
    for (var k = 0u; k < m; k++) {
        let orig = stencil[k * lv.stencil + lv.stencil / 2u];
        let p = inv[k * m + k];
        if !(orig > 0.0) || !(p > 1e-6 * orig) {
            for (var j = 0u; j < m; j++) {
                inv[k * m + j] = 0.0;
                inv[j * m + k] = 0.0;
            }
            continue;
        }
        inv[k * m + k] = 1.0;
        for (var j = 0u; j < m; j++) {
            inv[k * m + j] /= p;
        }
        for (var i = 0u; i < m; i++) {
            if i == k {
                continue;
            }
            let f = inv[i * m + k];
            inv[i * m + k] = 0.0;
            for (var j = 0u; j < m; j++) {
                inv[i * m + j] -= f * inv[k * m + j];
            }
        }
    }
}
