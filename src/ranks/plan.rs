//! The decomposition a case gets on R ranks, before running it: particles
//! per cell layer along the grid's slowest key axis, balanced slices with
//! the alignment the cell multigrid's levels ask for (`wgsph ranks --case`).
use anyhow::Result;

use super::slices::{alignment, balanced, Slices};
use crate::case::{build_particles, Case};
use crate::grid::Grid;
use crate::linalg::multigrid::level_layouts;
use crate::linalg::CellLayout;
use crate::particles::{HostParticles, FLAG_OUT};

pub struct Plan {
    /// The decomposition axis (0 = x).
    pub axis: usize,
    pub align: u32,
    pub per_layer: Vec<u64>,
    pub slices: Slices,
    lo: f64,
    edge: f64,
}

pub fn plan(case: &Case, ranks: usize) -> Result<Plan> {
    plan_for(case, &build_particles(case, u64::MAX, 0)?, ranks)
}

/// The plan for the particles `host` built for `case`.
pub fn plan_for(case: &Case, host: &HostParticles, ranks: usize) -> Result<Plan> {
    let dim = case.dimension();
    let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
    lo[..case.dim].copy_from_slice(&case.domain.lo);
    hi[..case.dim].copy_from_slice(&case.domain.hi);
    let edge = 2.0 * case.h();
    let (layout, _) = Grid::layout(dim, lo, hi, edge)?;
    let axis = layout.axis_order[0];
    let layers = layout.dims[axis];
    let layer = |x: f64| ((x - lo[axis]) / edge).floor().clamp(0.0, (layers - 1) as f64) as usize;
    let mut per_layer = vec![0u64; layers as usize];
    for (p, &k) in host.pos.iter().zip(&host.kind) {
        if k & FLAG_OUT == 0 {
            per_layer[layer(p[axis])] += 1;
        }
    }
    let mut strides = [0u32; 3];
    let mut s = 1;
    for &a in layout.axis_order.iter().rev() {
        strides[a] = s;
        s *= layout.dims[a];
    }
    let levels = level_layouts(CellLayout { dim, dims: layout.dims, strides }).len();
    let align = alignment(&per_layer, ranks, levels);
    let slices = balanced(&per_layer, ranks, align)?;
    Ok(Plan { axis, align, per_layer, slices, lo: lo[axis], edge })
}

/// Room per rank over its share: migrants, halo copies and the drift of
/// the load between rebalancings.
const CAPACITY_MARGIN: f64 = 1.5;

impl Plan {
    /// The layer (along the decomposition axis) of position `x`.
    pub fn layer_of(&self, x: f64) -> u32 {
        ((x - self.lo) / self.edge).floor().clamp(0.0, (self.per_layer.len() - 1) as f64) as u32
    }

    /// The particles of `host` rank `rank` starts with.
    pub fn particles_of(&self, host: &HostParticles, rank: usize) -> HostParticles {
        let mine: Vec<usize> =
            (0..host.len()).filter(|&i| self.slices.owner(self.layer_of(host.pos[i][self.axis])) == rank).collect();
        host.select(&mine)
    }

    /// The particles each rank's arrays hold room for: the largest share
    /// with a margin, plus four of the fullest layers (two halo layers and
    /// the migrants), never more than every particle and both halos.
    pub fn capacity(&self) -> usize {
        let loads = self.slices.loads(&self.per_layer);
        let largest = *loads.iter().max().unwrap_or(&0) as f64;
        let layer = *self.per_layer.iter().max().unwrap_or(&0) as f64;
        let total: u64 = self.per_layer.iter().sum();
        let all = total as f64 + 2.0 * layer;
        (CAPACITY_MARGIN * largest + 4.0 * layer + 256.0).min(all + 256.0) as usize
    }
    pub fn report(&self) -> String {
        let total: u64 = self.per_layer.iter().sum();
        let loads = self.slices.loads(&self.per_layer);
        let mut s = format!(
            "{} particles over {} rank(s): slices of cell layers along axis {} ({} layers, boundaries on \
             multiples of {}), largest load / mean = {:.3}\n",
            total,
            self.slices.ranks(),
            ["x", "y", "z"][self.axis],
            self.per_layer.len(),
            self.align,
            self.slices.imbalance(&self.per_layer)
        );
        for (r, load) in loads.iter().enumerate() {
            let l = self.slices.layers(r);
            s.push_str(&format!(
                "  rank {r}: layers {}..{} ({}), {load} particles ({:.1} %)\n",
                l.start,
                l.end,
                l.end - l.start,
                100.0 * *load as f64 / total.max(1) as f64
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Lobovský dam break on 2 ranks: split along x (the long axis),
    /// every particle counted once, the water column's half of the load on
    /// each side within one aligned block.
    #[test]
    fn dam_break_splits_along_x_by_particles() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/dam_break_lobovsky_2d.toml");
        let case = crate::case::load_case(&path, &["dx=0.02".into()]).unwrap();
        let p = plan(&case, 2).unwrap();
        assert_eq!(p.axis, 0);
        let total: u64 = p.per_layer.iter().sum();
        assert_eq!(total as usize, build_particles(&case, u64::MAX, 0).unwrap().len());
        let loads = p.slices.loads(&p.per_layer);
        let block: u64 = p.per_layer.chunks(p.align as usize).map(|c| c.iter().sum::<u64>()).max().unwrap();
        assert!(loads[0].abs_diff(loads[1]) <= block, "{loads:?}, block {block}");
        assert!(p.slices.bounds[1] % p.align == 0, "{:?} align {}", p.slices, p.align);
        assert!(p.report().contains("rank 1: layers"));
    }
}
