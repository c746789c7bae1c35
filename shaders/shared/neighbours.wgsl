// Neighbour loops over the 3^d cells around a particle, walked as 3^(d-1)
// strips of three consecutive cells along the key's fast axis: each strip is
// one contiguous range of the sorted arrays. The including kernel declares
// `grid: Grid` and `cell_start: array<u32>` (length n_cells + 2).
//
// Use:
//   let c = cell_of(p_i);
//   for (var s = 0u; s < grid.n_strips; s++) {
//       let r = strip_range(c, s);
//       for (var j = r.x; j < r.y; j++) { ... }
//   }

#import cells

// The keys [x, y) of strip s's cells around cell c (consecutive along the
// fast axis), or (0, 0) where the strip lies outside the grid.
fn strip_keys(c: ivecd, s: u32) -> vec2<u32> {
    let dims = ivecd_of(grid.dims);
    let f = grid.fast_axis;
    let b = c + ivecd_of(grid.strips[s]);
    for (var a = 0u; a < DIM; a++) {
        if a != f && (b[a] < 0 || b[a] >= dims[a]) {
            return vec2<u32>(0u, 0u);
        }
    }
    var lo = b;
    var hi = b;
    lo[f] = max(c[f] - 1, 0);
    hi[f] = min(c[f] + 1, dims[f] - 1);
    if lo[f] > hi[f] {
        return vec2<u32>(0u, 0u);
    }
    return vec2<u32>(key_of(lo), key_of(hi) + 1u);
}

fn strip_range(c: ivecd, s: u32) -> vec2<u32> {
    let k = strip_keys(c, s);
    return vec2<u32>(cell_start[k.x], cell_start[k.y]);
}
