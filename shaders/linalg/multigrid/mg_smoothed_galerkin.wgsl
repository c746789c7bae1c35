// The finest cell level's operator for the smoothed transfers,
// L = P_s^T (A P_s) (see mg_smoothed.wgsl for P_s): per cell c its 7^d
// couplings to the cells within 3, index `index_of(o, 3)`, from the
// operator's smoothed rows S = A P_s (per free row its 5^d couplings to
// the cells within 2 of its own, e.g. `ppe_smoothed`):
//   L[c][o] = sum over the free rows i around c of P_s[i][c] S[i][c + o - c(i)]
// `lv` is the operator's cells with omega = w. One thread per cell and
// slab of offsets with the same last component (7 a cell), the rows of the
// 3^d neighbour cells in sorted order: deterministic, and within the
// 65 535 loop iterations lavapipe allows an invocation.

#import dispatch
#import stencil
#import transfer
#import smoothed_transfer

@group(0) @binding(0) var<storage, read> tr: Transfer;
@group(0) @binding(1) var<storage, read> lv: Level;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> row_class: array<u32>;
@group(0) @binding(4) var<storage, read> couplings: array<f32>;
@group(0) @binding(5) var<storage, read> inv_diag: array<f32>;
@group(0) @binding(6) var<storage, read> rows: array<f32>;
@group(0) @binding(7) var<storage, read_write> stencils: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let t = flat_index(wid, nwg, lid);
    let c = t / 7u;
    if c >= tr.n_cells {
        return;
    }
    // This thread's entries: the offsets o with o[last] = slab.
    let slab = i32(t % 7u) - 3;
    let last = DIM - 1u;
    let plane = select(7u, 49u, DIM == 3u);
    let plane_rows = select(5u, 25u, DIM == 3u);
    let row_len = plane_rows * 5u;
    var acc: array<f32, 49>;
    for (var m = 0u; m < plane; m++) {
        acc[m] = 0.0;
    }
    let first = u32(slab + 3) * plane;
    let cc = level_cell(lv, c);
    for (var k = 0u; k < lv.stencil; k++) {
        let o = stencil_offset(k);
        let nb = cc + o;
        let q_last = slab - o[last];
        if !level_inside(lv, nb) || abs(q_last) > 2 {
            continue;
        }
        let nk = level_key(lv, nb);
        let back = stencil_index(-o);
        for (var i = cell_start[nk]; i < cell_start[nk + 1u]; i++) {
            if row_class[i] < tr.free_row {
                continue;
            }
            let p = smoothed_entry(i, back);
            for (var m = 0u; m < plane_rows; m++) {
                var q = offset_of(m, 2u);
                q[last] = q_last;
                acc[index_of(o + q, 3u) - first] += p * rows[i * row_len + index_of(q, 2u)];
            }
        }
    }
    let wide = plane * 7u;
    for (var m = 0u; m < plane; m++) {
        stencils[c * wide + first + m] = acc[m];
    }
}
