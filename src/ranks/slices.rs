//! The slice decomposition: each rank owns a contiguous run of whole cell
//! layers along the grid's slowest key axis (the longest one), so its
//! particles, its halo and its migrants are contiguous ranges of the sorted
//! arrays. Boundaries sit on multiples of `align` layers, so the cell
//! multigrid's coarse levels (each halving the layers) split along the same
//! planes for as many levels as `align` allows.
use anyhow::{ensure, Result};

/// The geometry the slices cut: the whole domain's grid.
#[derive(Debug, Clone, Copy)]
pub struct Domain {
    pub dim: crate::Dim,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub edge: f64,
}

/// Layer bounds per rank: rank r owns layers `bounds[r]..bounds[r + 1]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slices {
    pub bounds: Vec<u32>,
}

impl Slices {
    pub fn ranks(&self) -> usize {
        self.bounds.len() - 1
    }

    pub fn layers(&self, rank: usize) -> std::ops::Range<u32> {
        self.bounds[rank]..self.bounds[rank + 1]
    }

    /// The rank owning `layer`.
    pub fn owner(&self, layer: u32) -> usize {
        let r = self.bounds.partition_point(|&b| b <= layer);
        r.saturating_sub(1).min(self.ranks() - 1)
    }

    /// Particles per rank for `per_layer` particle counts.
    pub fn loads(&self, per_layer: &[u64]) -> Vec<u64> {
        (0..self.ranks())
            .map(|r| per_layer[self.layers(r).start as usize..self.layers(r).end as usize].iter().sum())
            .collect()
    }

    /// Largest load over the mean (1: perfect balance).
    pub fn imbalance(&self, per_layer: &[u64]) -> f64 {
        let loads = self.loads(per_layer);
        let total: u64 = loads.iter().sum();
        if total == 0 {
            return 1.0;
        }
        let mean = total as f64 / loads.len() as f64;
        *loads.iter().max().unwrap() as f64 / mean
    }
}

/// Layers every slice keeps on several ranks: a particle then enters a
/// slice's last layer from one side only, which keeps the halo copies and
/// their owners' arrays alike.
pub const MIN_LAYERS: u32 = 2;

/// Slices of `per_layer.len()` layers over `ranks` ranks with boundaries on
/// multiples of `align` where `MIN_LAYERS` allows (the last boundary is the
/// layer count), each rank as close to an equal share of the particles as
/// whole aligned blocks allow. A slice may hold no particles (correct, just
/// idle) but has at least `MIN_LAYERS` layers. Deterministic: a pure
/// function of its inputs.
pub fn balanced(per_layer: &[u64], ranks: usize, align: u32) -> Result<Slices> {
    ensure!(ranks >= 1, "a decomposition needs at least one rank");
    ensure!(align >= 1, "slice alignment must be at least one layer");
    let layers = per_layer.len() as u32;
    ensure!(layers >= 1, "a decomposition needs at least one cell layer");
    ensure!(
        ranks == 1 || layers >= MIN_LAYERS * ranks as u32,
        "{ranks} ranks need at least {} cell layers along the slice axis but the grid has {layers}: \
         run on at most {} ranks, or use a smaller dx",
        MIN_LAYERS * ranks as u32,
        layers / MIN_LAYERS
    );
    let blocks = layers.div_ceil(align);
    let block_load: Vec<u64> = (0..blocks)
        .map(|b| {
            let lo = (b * align) as usize;
            let hi = ((b + 1) * align).min(layers) as usize;
            per_layer[lo..hi].iter().sum()
        })
        .collect();
    let total: u64 = block_load.iter().sum();
    let mut bounds = vec![0u32];
    let mut acc = 0u64;
    let mut b = 0u32;
    for r in 1..ranks {
        // Rank r starts at the block where the running load first reaches
        // r / ranks of the total, or at the nearer side of it.
        let target = total as f64 * r as f64 / ranks as f64;
        while b < blocks && ((acc + block_load[b as usize]) as f64) <= target {
            acc += block_load[b as usize];
            b += 1;
        }
        if b < blocks {
            let over = (acc + block_load[b as usize]) as f64 - target;
            let under = target - acc as f64;
            if over < under {
                acc += block_load[b as usize];
                b += 1;
            }
        }
        bounds.push((b * align).min(layers));
    }
    bounds.push(layers);
    if ranks > 1 {
        for r in 1..ranks {
            bounds[r] = bounds[r].max(bounds[r - 1] + MIN_LAYERS);
        }
        for r in (1..ranks).rev() {
            bounds[r] = bounds[r].min(bounds[r + 1] - MIN_LAYERS);
        }
    }
    Ok(Slices { bounds })
}

/// A step from `old` towards the balanced slices for `per_layer`: each
/// boundary moves at most a quarter of the way into either neighbouring
/// slice, so every layer a rank gains comes from its neighbour (one swap
/// moves it) and every slice keeps `MIN_LAYERS`. Repeated calls converge.
pub fn rebalanced(old: &Slices, per_layer: &[u64], align: u32) -> Result<Slices> {
    let target = balanced(per_layer, old.ranks(), align)?;
    let b = &old.bounds;
    let mut bounds = b.clone();
    for r in 1..old.ranks() {
        let lo = b[r] - (b[r] - b[r - 1]) / 4;
        let hi = b[r] + (b[r + 1] - b[r]) / 4;
        bounds[r] = target.bounds[r].clamp(lo, hi);
    }
    Ok(Slices { bounds })
}

/// No aligned block may hold more than 1/(this × ranks) of the particles,
/// so a slice can land within about 1/8 of its share.
const BLOCKS_PER_RANK: u64 = 8;

/// The alignment that keeps `levels` multigrid levels (the finest cell
/// level included) split along slice boundaries: 2^(levels - 1) layers,
/// halved while a block of that many layers would hold more than
/// 1/(`BLOCKS_PER_RANK` ranks) of the particles (the levels it no longer
/// aligns are the coarse ones, small enough to gather).
pub fn alignment(per_layer: &[u64], ranks: usize, levels: usize) -> u32 {
    let total: u64 = per_layer.iter().sum();
    let limit = total.div_ceil(BLOCKS_PER_RANK * ranks as u64);
    let mut align = 1u32 << levels.saturating_sub(1).min(16);
    while align > 1 && per_layer.chunks(align as usize).any(|c| c.iter().sum::<u64>() > limit) {
        align /= 2;
    }
    align
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rank_owns_everything() {
        let s = balanced(&[3, 0, 5], 1, 1).unwrap();
        assert_eq!(s.bounds, [0, 3]);
        assert_eq!(s.owner(2), 0);
    }

    #[test]
    fn uniform_layers_split_evenly() {
        let s = balanced(&[10; 12], 4, 1).unwrap();
        assert_eq!(s.bounds, [0, 3, 6, 9, 12]);
        assert_eq!(s.loads(&[10; 12]), [30; 4]);
        assert_eq!((s.owner(0), s.owner(3), s.owner(11)), (0, 1, 3));
    }

    #[test]
    fn skewed_layers_balance_by_particles() {
        // A dam break: all water in the first third.
        let mut per = vec![100u64; 4];
        per.extend([0u64; 8]);
        let s = balanced(&per, 2, 1).unwrap();
        assert_eq!(s.bounds, [0, 2, 12]);
        assert!(s.imbalance(&per) <= 1.0 + 1e-12);
    }

    #[test]
    fn boundaries_are_aligned() {
        let per: Vec<u64> = (0..37).map(|k| (k * 7 % 11) as u64).collect();
        let s = balanced(&per, 3, 4).unwrap();
        assert!(s.bounds[1..3].iter().all(|b| b % 4 == 0), "{s:?}");
        assert_eq!(*s.bounds.last().unwrap(), 37);
        assert!(s.bounds.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn every_slice_keeps_two_layers() {
        // All particles in one layer: the other ranks still get two layers.
        let mut per = vec![0u64; 12];
        per[5] = 100;
        let s = balanced(&per, 4, 1).unwrap();
        assert!(s.bounds.windows(2).all(|w| w[1] - w[0] >= MIN_LAYERS), "{s:?}");
        let err = balanced(&[1, 1, 1], 2, 1).unwrap_err().to_string();
        assert!(err.contains("at most 1 ranks"), "{err}");
    }

    #[test]
    fn rebalancing_moves_towards_the_balance_within_the_neighbours() {
        let mut per = vec![1u64; 40];
        per[30..].fill(50);
        let mut s = Slices { bounds: vec![0, 10, 20, 40] };
        let start = s.imbalance(&per);
        for _ in 0..12 {
            let next = rebalanced(&s, &per, 1).unwrap();
            for r in 1..s.ranks() {
                assert!(next.bounds[r] > s.bounds[r - 1] && next.bounds[r] < s.bounds[r + 1], "{next:?}");
            }
            assert!(next.bounds.windows(2).all(|w| w[1] - w[0] >= MIN_LAYERS), "{next:?}");
            s = next;
        }
        assert!(s.imbalance(&per) < 0.5 * start, "{start} -> {} ({s:?})", s.imbalance(&per));
    }

    #[test]
    fn empty_domain_still_decomposes() {
        let s = balanced(&[0; 8], 2, 2).unwrap();
        assert!(s.bounds.windows(2).all(|w| w[1] - w[0] >= MIN_LAYERS), "{s:?}");
        assert_eq!(s.bounds.first(), Some(&0));
        assert_eq!(s.bounds.last(), Some(&8));
        assert_eq!(s.imbalance(&[0; 8]), 1.0);
    }

    #[test]
    fn alignment_follows_levels_ranks_and_loads() {
        // 1024 even layers: 8 levels want 128; 2 ranks allow blocks of 1/16.
        assert_eq!(alignment(&[1; 1024], 2, 8), 64);
        assert_eq!(alignment(&[1; 1024], 2, 4), 8);
        assert_eq!(alignment(&[1; 64], 16, 4), 1);
        assert_eq!(alignment(&[1; 100], 1, 1), 1);
        // Load in a few layers: the blocks must split it.
        let mut per = vec![0u64; 256];
        per[..16].fill(100);
        assert_eq!(alignment(&per, 2, 8), 1);
    }
}
