// Background cells: geometry and keys. The including kernel declares a
// `grid: Grid`. Mirrors `grid::GridUniform`.
//
// Kernels bind read-only structs (grid, count, parameters) as `<name>_in`
// and copy them into a `var<private> <name>` when they start: a CPU driver
// (lavapipe) turns every storage load into a loop over the SIMD lanes with a
// bounds check per lane, also a uniform load inside a neighbour loop, which
// the copy makes a register read (twice as fast force passes there; the
// same bits everywhere).

struct Grid {
    // Cells per axis (unused axes 1).
    dims: vec4<i32>,
    // Key stride per axis: key = sum(c[a] * strides[a]); the fast axis has
    // stride 1 and the slowest axis is the longest one, so a slice of cell
    // layers along it is a contiguous key range.
    strides: vec4<u32>,
    // Domain size per axis: positions outside [0, extent) are out, also
    // inside the last, partly outside, cell layer.
    extent: vec4<f32>,
    // Number of cells; also the key of the out-of-domain bucket.
    n_cells: u32,
    fast_axis: u32,
    n_strips: u32,
    inv_edge: f32,
    // Offsets of the neighbour strips' middle cells (fast-axis component 0).
    strips: array<vec4<i32>, 9>,
    // The global cell of local cell 0: a rank's grid is a slice of whole
    // layers (its own and one halo layer each side) of the domain's grid.
    offset: vec4<i32>,
}

fn key_of(c: ivecd) -> u32 {
    let s = uvecd_of(grid.strides);
    var k = 0u;
    for (var a = 0u; a < DIM; a++) {
        k += u32(c[a]) * s[a];
    }
    return k;
}

// Local cell coordinates (those of the rank's slice) of a position.
fn cell_of(p: vecd) -> ivecd {
    return ivecd(floor(p * grid.inv_edge)) - ivecd_of(grid.offset);
}

// Key of a position, or `grid.n_cells` when it is outside the domain or
// the rank's slice (NaN and infinities included: every comparison with
// them is false).
fn position_key(p: vecd) -> u32 {
    let f = floor(p * grid.inv_edge) - vecd(ivecd_of(grid.offset));
    let d = vecd(ivecd_of(grid.dims));
    if all(p >= vecd(0.0)) && all(p < vecd_of(grid.extent)) && all(f >= vecd(0.0)) && all(f < d) {
        return key_of(ivecd(f));
    }
    return grid.n_cells;
}
