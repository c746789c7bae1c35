// Whether a neighbour strip holds plain fluid, from the per-cell counts of
// `grid/cell_fluid.wgsl`: loops that sum fluid neighbours only (WCSPH's
// wall pressure, its neighbour-list rows) skip the strips of walls far from
// the water, most of a terrain's. The including kernel declares
// `cell_fluid: array<u32>` besides what `neighbours.wgsl` needs.

#import neighbours

fn strip_has_fluid(c: ivecd, s: u32) -> bool {
    let k = strip_keys(c, s);
    var n = 0u;
    for (var key = k.x; key < k.y; key++) {
        n += cell_fluid[key];
    }
    return n > 0u;
}
