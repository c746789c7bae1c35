// Rows sorted by background cell: the cell of a row. Reads the importer's
// grid and cell_start (rows of cell k are cell_start[k]..cell_start[k + 1]).

// The cell of sorted row i (below cell_start[grid.n_cells]): the last k
// with cell_start[k] <= i.
fn row_cell(i: u32) -> u32 {
    var lo = 0u;
    var hi = grid.n_cells;
    for (var step = 0u; step < 32u && hi - lo > 1u; step++) {
        let mid = (lo + hi) / 2u;
        if cell_start[mid] <= i {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}
