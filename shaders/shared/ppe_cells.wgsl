// The PPE row i against the background cells (K P for piecewise-constant
// P): its 3^d couplings to the cells around its own cell c, index as in
// stencil.wgsl. The centre takes K_ij of every active neighbour j and the
// vacuum term, entry o takes -K_ij for the free j in cell c + o; K_ij is
// Shao-Lo's, or the corrected Laplacian's c_ij from the row's
// coefficients `a` where `corrected`. `ppe_galerkin` sums Shao-Lo's over a
// cell's free rows, `ppe_couplings` keeps the operator's per row. Reads
// the importer's grid, prm, cell_start, pos_hi, pos_lo, mass, row_class
// and vacuum.

fn row_cell_couplings(i: u32, c: ivecd, len: u32, corrected: bool, a: array<f32, 9>) -> array<f32, 27> {
    var acc: array<f32, 27>;
    for (var k = 0u; k < 27u; k++) {
        acc[k] = 0.0;
    }
    let centre = len / 2u;
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let m_i = mass[i];
    acc[centre] = vacuum[i];
    let dims = ivecd_of(grid.dims);
    for (var k = 0u; k < len; k++) {
        let nb = c + stencil_offset(k);
        if !(all(nb >= ivecd(0)) && all(nb < dims)) {
            continue;
        }
        let nk = key_of(nb);
        for (var j = cell_start[nk]; j < cell_start[nk + 1u]; j++) {
            let cls = row_class[j];
            if cls == ROW_INACTIVE {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            var kij = 0.0;
            if corrected {
                kij = ls_coupling(a, d, mass[j]);
            } else {
                kij = ppe_coupling(dot(d, d), m_i, mass[j]);
            }
            acc[centre] += kij;
            if cls >= ROW_FLUID {
                acc[k] -= kij;
            }
        }
    }
    return acc;
}
