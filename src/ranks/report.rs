//! What each rank of a run reports in `summary.json`, gathered onto every
//! rank.
use serde::{Deserialize, Serialize};

use super::halo::{Halo, HaloStats};
use super::Comm;

/// One rank's share of a run on several ranks.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RankReport {
    pub rank: usize,
    /// Cell layers (along the slice axis) at the end.
    pub layers: [u32; 2],
    /// Own particles at the end (halo copies not counted).
    pub particles: u64,
    pub capacity: u64,
    pub halo: HaloStats,
    /// Bytes sent per step (exchange and refreshes).
    pub bytes_per_step: f64,
}

/// Every rank's report (collective: every rank calls it), from this rank's
/// halo, own particle count, capacity and the run's steps.
pub fn gather_reports(comm: &dyn Comm, halo: &Halo, particles: u64, capacity: u64, steps: u64) -> Vec<RankReport> {
    let layers = halo.slices.layers(comm.rank());
    let stats = halo.stats();
    let mine = RankReport {
        rank: comm.rank(),
        layers: [layers.start, layers.end],
        particles,
        capacity,
        bytes_per_step: stats.bytes_sent as f64 / steps.max(1) as f64,
        halo: stats,
    };
    let bytes = serde_json::to_vec(&mine).expect("a rank report serialises");
    comm.all_gather_bytes(&bytes)
        .iter()
        .map(|b| serde_json::from_slice(b).expect("every rank sends a rank report"))
        .collect()
}
