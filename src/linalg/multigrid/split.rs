//! The cell levels split over the ranks. The ranks own slices of the finest
//! cells' layers along the slowest key axis (bounds b); on level l rank r
//! owns the layers whose first finest layer it owns, ceil(b_r / 2^l) ..
//! ceil(b_{r+1} / 2^l), and holds them with one halo layer towards each
//! neighbour: a window of the level. A rank's own coarse cell then finds
//! its children in its fine window (the last one may be the upper halo
//! layer) and a fine cell its parent in the coarse window (the first may be
//! the lower halo layer), so one layer of halo is all a level exchanges.
//!
//! The levels stay split while they have more than `gather_cells` cells
//! and every rank owns at least one layer of them (a halo layer must belong
//! to the next rank). The first level that has not, or the bottom level, is
//! gathered whole onto every rank, and from there the cycle runs
//! redundantly, the same on every rank. Level 0 itself may be the gathered
//! one: the operator's window of it is then apart from the whole level.
use std::ops::Range;

use anyhow::{ensure, Result};

use super::CellLayout;

pub struct Split {
    rank: usize,
    /// Levels 0..=gathered: every rank's own layers.
    owners: Vec<Vec<Range<u32>>>,
    /// Cells of a layer of levels 0..=gathered.
    layer_cells: Vec<u64>,
}

impl Split {
    /// The split of the levels `layouts` (finest first, whole domain) for
    /// `rank` of the ranks with slice `bounds` on level 0.
    pub fn new(layouts: &[CellLayout], rank: usize, bounds: &[u32], gather_cells: u64) -> Result<Self> {
        let layers = layouts[0].dims[layouts[0].slowest()];
        ensure!(
            bounds.len() >= 2 && rank + 1 < bounds.len() && bounds.last() == Some(&layers) && bounds[0] == 0,
            "the slices {bounds:?} do not cover the {layers} cell layers of the multigrid"
        );
        let mut owners = Vec::new();
        let mut layer_cells = Vec::new();
        for (l, layout) in layouts.iter().enumerate() {
            let up = |b: u32| b.div_ceil(1 << l).min(layout.dims[layout.slowest()]);
            let own: Vec<Range<u32>> = bounds.windows(2).map(|w| up(w[0])..up(w[1])).collect();
            let every_rank = own.iter().all(|r| !r.is_empty());
            ensure!(l > 0 || every_rank, "a slice of the cells {bounds:?} is empty");
            owners.push(own);
            layer_cells.push(layout.layer_cells());
            if !every_rank || layout.cells() <= gather_cells || l + 1 == layouts.len() {
                break;
            }
        }
        Ok(Self { rank, owners, layer_cells })
    }

    /// Levels below this one are windows; it and the coarser are whole.
    pub fn gathered(&self) -> usize {
        self.owners.len() - 1
    }

    pub fn is_split(&self, l: usize) -> bool {
        l < self.gathered()
    }

    fn ranks(&self) -> usize {
        self.owners[0].len()
    }

    /// This rank's own layers of level `l` (split or the gathered one).
    pub fn own(&self, l: usize) -> Range<u32> {
        self.owners[l][self.rank].clone()
    }

    /// Cells of a layer of level `l` (split or the gathered one).
    pub fn layer_cells(&self, l: usize) -> u64 {
        self.layer_cells[l]
    }

    /// This rank's layers of level `l` (split, or the gathered level 0) and their halo.
    pub fn window(&self, l: usize) -> Range<u32> {
        let own = &self.owners[l][self.rank];
        let lower = (self.rank > 0) as u32;
        let upper = (self.rank + 1 < self.ranks()) as u32;
        own.start - lower..own.end + upper
    }

    /// Bytes of a layer of level `l` with `words` f32 a cell.
    fn layer_bytes(&self, l: usize, words: u32) -> u64 {
        self.layer_cells[l] * words as u64 * 4
    }

    /// The halo exchange of split level `l`'s window arrays (`words` f32 a
    /// cell), as byte ranges: what goes to the lower and the upper
    /// neighbour (the own first and last layer) and where what they send
    /// goes (the halo layers); empty towards no neighbour.
    pub fn halo(&self, l: usize, words: u32) -> HaloRanges {
        let per = self.layer_bytes(l, words);
        let window = self.window(l);
        let own = &self.owners[l][self.rank];
        let at = |layer: u32| (layer - window.start) as u64 * per;
        let layer = |layer: u32| at(layer)..at(layer) + per;
        let none = 0..0;
        let lower = self.rank > 0;
        let upper = self.rank + 1 < self.ranks();
        HaloRanges {
            send: [
                if lower { layer(own.start) } else { none.clone() },
                if upper { layer(own.end - 1) } else { none.clone() },
            ],
            recv: [
                if lower { layer(window.start) } else { none.clone() },
                if upper { layer(window.end - 1) } else { none },
            ],
        }
    }

    /// Every rank's own cells of the gathered level's whole arrays
    /// (`words` f32 a cell), as byte ranges in rank order.
    pub fn parts(&self, words: u32) -> Vec<Range<u64>> {
        let l = self.gathered();
        let per = self.layer_bytes(l, words);
        self.owners[l].iter().map(|r| r.start as u64 * per..r.end as u64 * per).collect()
    }
}

/// Byte ranges of a halo exchange: [to or from the lower neighbour, the upper].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HaloRanges {
    pub send: [Range<u64>; 2],
    pub recv: [Range<u64>; 2],
}

#[cfg(test)]
mod tests {
    use super::super::level_layouts;
    use super::*;
    use crate::Dim;

    fn layouts(nx: u32, ny: u32) -> Vec<CellLayout> {
        level_layouts(CellLayout { dim: Dim::Two, dims: [nx, ny, 1], strides: [ny, 1, 0] })
    }

    /// Own layers partition every level; each window's halo layers are
    /// the neighbours' own; own coarse cells find their children and fine
    /// cells their parents within the windows.
    #[test]
    fn windows_hold_what_the_transfers_read() {
        let levels = layouts(37, 8);
        for bounds in [vec![0, 2, 4, 6, 8, 10, 12, 14, 37], vec![0, 3, 7, 20, 37], vec![0, 19, 37]] {
            let splits: Vec<Split> =
                (0..bounds.len() - 1).map(|r| Split::new(&levels, r, &bounds, 0).unwrap()).collect();
            let g = splits[0].gathered();
            for (l, layout) in levels.iter().enumerate().take(g + 1) {
                let layers = layout.dims[0];
                let own: Vec<_> = splits.iter().map(|s| s.owners[l][s.rank].clone()).collect();
                assert_eq!(own.iter().map(|r| r.len() as u32).sum::<u32>(), layers, "{bounds:?} level {l}");
                assert!(own.windows(2).all(|w| w[0].end == w[1].start));
                if l == g {
                    break;
                }
                for (r, s) in splits.iter().enumerate() {
                    let w = s.window(l);
                    assert!(w.start == own[r].start || w.start + 1 == own[r].start && own[r - 1].end == own[r].start);
                    let next = if l + 1 < g { s.window(l + 1) } else { 0..levels[l + 1].dims[0] };
                    for c in s.owners[l + 1][r].clone() {
                        assert!(w.contains(&(2 * c)) && (2 * c + 1 >= layers || w.contains(&(2 * c + 1))));
                    }
                    for f in own[r].clone() {
                        assert!(next.contains(&(f / 2)), "{bounds:?} level {l} rank {r} layer {f}");
                    }
                }
            }
        }
    }

    /// Eight ranks of two layers: split while each owns a layer.
    #[test]
    fn the_gathered_level_is_the_first_a_rank_would_not_own() {
        let levels = layouts(16, 16);
        let bounds: Vec<u32> = (0..=8).map(|r| 2 * r).collect();
        let s = Split::new(&levels, 3, &bounds, 0).unwrap();
        assert_eq!(s.gathered(), 2);
        assert_eq!(s.window(0), 5..9);
        assert_eq!(s.window(1), 2..5);
        let h = s.halo(1, 1);
        assert_eq!(h.send, [4 * 8..8 * 8, 4 * 8..8 * 8]);
        assert_eq!(h.recv, [0..4 * 8, 8 * 8..12 * 8]);
        let parts = s.parts(1);
        assert_eq!(parts.len(), 8);
        assert_eq!(parts[0], 0..4 * 4);
        assert!(parts[1].is_empty() && parts[7].is_empty());
        let two = Split::new(&levels, 0, &[0, 8, 16], 0).unwrap();
        assert_eq!(two.gathered(), levels.len() - 1);
        assert_eq!(Split::new(&levels, 0, &[0, 8, 16], 64).unwrap().gathered(), 1);
        let whole = Split::new(&levels, 1, &[0, 8, 16], 256).unwrap();
        assert_eq!((whole.gathered(), whole.window(0), whole.own(0)), (0, 7..16, 8..16));
    }
}
