// A particle's candidate neighbours under the run's neighbour strategy
// (`grid::Neighbours`), walked as runs of candidate slots:
//   cells: the 3^(d-1) strips of `neighbours.wgsl`, slot = particle index;
//   lists: one run over the particle's row of `nb_list`, the candidates of
//          its strips within the list's cutoff in strip order (the same
//          pairs in the same order: the same sums to the bit), or the
//          strips when its row overflowed.
// The including kernel declares `grid: Grid`, `cell_start: array<u32>` and
// `nb_list: array<u32>` (rows of NB_STRIDE: count, then candidates).
//
// Use:
//   let nbr = walk_of(i, p_i);
//   for (var s = 0u; s < walk_runs(nbr); s++) {
//       let r = walk_run(nbr, s);
//       for (var k = r.x; k < r.y; k++) { let j = walk_at(nbr, k); ... }
//   }

#import neighbours

override NB_LISTS: bool = false;
override NB_STRIDE: u32 = 1u;

struct Walk {
    c: ivecd,
    first: u32,
    len: u32,
    listed: bool,
}

fn walk_of(i: u32, p: vecd) -> Walk {
    var w = Walk(cell_of(p), 0u, 0u, false);
    if NB_LISTS {
        let base = i * NB_STRIDE;
        w.first = base + 1u;
        w.len = nb_list[base];
        w.listed = w.len < NB_STRIDE;
    }
    return w;
}

fn walk_runs(w: Walk) -> u32 {
    return select(grid.n_strips, 1u, w.listed);
}

fn walk_run(w: Walk, s: u32) -> vec2<u32> {
    if w.listed {
        return vec2<u32>(w.first, w.first + w.len);
    }
    return strip_range(w.c, s);
}

fn walk_at(w: Walk, k: u32) -> u32 {
    if w.listed {
        return nb_list[k];
    }
    return k;
}
