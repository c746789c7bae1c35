//! The particle exchange of a run on several ranks. Every step starts with
//! `exchange`: a sort drops last step's halo copies and bins this rank's
//! particles into its slice plus one layer each side; the lower prefix of
//! the sorted arrays (particles that left downwards, and this rank's first
//! layer as the neighbour's halo) goes to rank - 1 and the upper suffix to
//! rank + 1, one copy each way; what arrives is appended and a second sort
//! gives the arrays [lower halo | own cells | upper halo | own out]. Between
//! kernels `refresh` copies the owners' new values of some fields over the
//! halo copies, which match their owners' particles one for one and in the
//! same order (both sides sort by cell, then by id).
//!
//! Load balance rides on the same exchange: on a rebalancing step the
//! boundaries move first, and the prefix and suffix are cut at the new
//! ones (`slices::rebalanced` keeps every move within one neighbour).
use std::cell::RefCell;
use std::ops::Range;
use std::time::Instant;

use anyhow::{bail, ensure, Result};
use serde::Serialize;

use super::slices::{rebalanced, Domain, Slices};
use super::Comm;
use crate::gpu::{Gpu, Staging};
use crate::grid::{CellSort, Grid};
use crate::linalg::multigrid::HaloRanges;
use crate::linalg::Ranks;
use crate::particles::{CountUniform, Field, ParticleSet};

/// What a run's exchanges cost, for summary.json.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct HaloStats {
    /// Exchanges with migration (one a step) and halo refreshes.
    pub exchanges: u64,
    pub refreshes: u64,
    /// Bytes this rank sent, all exchanges and refreshes together.
    pub bytes_sent: u64,
    /// Wall time in staging copies, neighbour swaps and gathers.
    pub comm_s: f64,
    /// Wall time in global reductions (time step, dot products, probes).
    pub reduce_s: f64,
    pub reductions: u64,
    /// Particles this rank sent to a neighbour as theirs (not halo copies).
    pub migrated_out: u64,
    pub rebalances: u64,
    /// The cell multigrid's halo swaps and gathers of cell arrays, and the
    /// bytes this rank sent and received in them (also in `bytes_sent`).
    #[serde(default)]
    pub cell_exchanges: u64,
    #[serde(default)]
    pub cell_bytes_sent: u64,
    #[serde(default)]
    pub cell_bytes_received: u64,
}

pub struct Halo<'c> {
    pub comm: &'c dyn Comm,
    pub slices: Slices,
    domain: Domain,
    /// Boundaries on multiples of this where rebalancing allows.
    align: u32,
    every: u64,
    threshold: f64,
    /// `parallel.mg_gather_cells`.
    pub mg_gather_cells: u64,
    steps: u64,
    /// After the last exchange: own first/last layer (sent as halo) and the
    /// halo layers (received), as particle index ranges.
    send_lo: Range<u32>,
    send_hi: Range<u32>,
    recv_lo: Range<u32>,
    recv_hi: Range<u32>,
    /// Interior: refreshes happen while the state is borrowed by a solve.
    stats: RefCell<HaloStats>,
    staging: Staging,
}

/// What a checkpoint keeps of the exchange: the slices, the step count
/// that paces rebalancing, the last exchange's ranges and the stats.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct HaloResume {
    pub bounds: Vec<u32>,
    steps: u64,
    ranges: [Range<u32>; 4],
    stats: HaloStats,
}

/// A run of particle arrays: (buffer, 32-bit words per particle).
pub type Arrays<'a> = [(&'a wgpu::Buffer, u32)];

impl<'c> Halo<'c> {
    pub fn new(
        comm: &'c dyn Comm,
        slices: Slices,
        domain: Domain,
        align: u32,
        parallel: &crate::case::Parallel,
    ) -> Self {
        Self {
            comm,
            slices,
            domain,
            align,
            every: parallel.rebalance_every,
            threshold: parallel.rebalance_threshold,
            mg_gather_cells: parallel.mg_gather_cells,
            steps: 0,
            send_lo: 0..0,
            send_hi: 0..0,
            recv_lo: 0..0,
            recv_hi: 0..0,
            stats: RefCell::new(HaloStats::default()),
            staging: Staging::default(),
        }
    }

    pub fn save(&self) -> HaloResume {
        HaloResume {
            bounds: self.slices.bounds.clone(),
            steps: self.steps,
            ranges: [self.send_lo.clone(), self.send_hi.clone(), self.recv_lo.clone(), self.recv_hi.clone()],
            stats: self.stats(),
        }
    }

    /// What `save` kept, into a halo made on the same slices.
    pub fn restore(&mut self, r: HaloResume) -> Result<()> {
        ensure!(r.bounds == self.slices.bounds, "the checkpoint's slices {:?} are not this run's", r.bounds);
        self.steps = r.steps;
        [self.send_lo, self.send_hi, self.recv_lo, self.recv_hi] = r.ranges;
        *self.stats.borrow_mut() = r.stats;
        Ok(())
    }

    pub fn stats(&self) -> HaloStats {
        self.stats.borrow().clone()
    }

    /// `f` (a global reduction), timed into the stats.
    pub fn reduce<T>(&self, f: impl FnOnce(&dyn Comm) -> T) -> T {
        let started = Instant::now();
        let out = f(self.comm);
        let mut st = self.stats.borrow_mut();
        st.reduce_s += started.elapsed().as_secs_f64();
        st.reductions += 1;
        out
    }

    fn rank(&self) -> usize {
        self.comm.rank()
    }

    pub fn domain(&self) -> Domain {
        self.domain
    }

    fn has_lower(&self) -> bool {
        self.rank() > 0
    }

    fn has_upper(&self) -> bool {
        self.rank() + 1 < self.comm.size()
    }

    /// The local grid of `slices` on this rank: its layers and one halo
    /// layer towards each neighbour.
    pub fn grid(&self, gpu: &Gpu, slices: &Slices) -> Result<Grid> {
        let own = slices.layers(self.rank());
        let layers = own.start - self.has_lower() as u32..own.end + self.has_upper() as u32;
        let d = &self.domain;
        Grid::slice(gpu, d.dim, d.lo, d.hi, d.edge, Some(layers))
    }

    /// Sort, migration and halo: see the module text. Rebalances first on
    /// every `rebalance_every`-th call when the load asks for it; true when
    /// it did (the grid is then another slice).
    pub fn exchange(&mut self, gpu: &Gpu, grid: &mut Grid, sort: &mut CellSort, set: &mut ParticleSet) -> Result<bool> {
        self.steps += 1;
        self.stats.borrow_mut().exchanges += 1;
        let mut enc = gpu.encoder("sort: drop halo copies");
        sort.record(gpu, &mut enc, grid, set);
        gpu.submit(enc);

        let next = if self.steps % self.every == 0 { self.rebalance(gpu, grid, sort)? } else { None };
        let new = next.as_ref().unwrap_or(&self.slices);
        let (lo, hi) = (new.bounds[self.rank()], new.bounds[self.rank() + 1]);
        let nc = grid.n_cells;
        let key = |layer: i64| -> u32 {
            let local = (layer - grid.layers.start as i64).clamp(0, (grid.layers.end - grid.layers.start) as i64);
            local as u32 * grid.layer_cells()
        };
        let (lo, hi) = (lo as i64, hi as i64);
        let s = sort.starts(
            gpu,
            &[key(lo - 1), key(lo), key(lo + 1), key(hi - 1), key(hi), key(hi + 1), nc, nc + 1],
            &self.staging,
        )?;
        let (out_start, kept) = (s[6], s[7]);
        let prefix = if self.has_lower() { 0..s[2] } else { 0..0 };
        let suffix = if self.has_upper() { s[3]..out_start } else { 0..0 };
        let keep = if self.has_lower() { s[0] } else { 0 }..if self.has_upper() { s[5] } else { out_start };
        // Sent for good: below the (new) first layer, from the (new) end up.
        self.stats.borrow_mut().migrated_out += (prefix.end.min(s[1]) - prefix.start.min(s[1])) as u64
            + (suffix.end.saturating_sub(s[4].max(suffix.start))) as u64;

        let all: Vec<_> = Field::ALL.iter().map(|&f| set.bufs.field(set.dim, f)).collect();
        let (from_lower, from_upper) = self.swap(gpu, &all, &prefix, &suffix)?;
        let bpp = bytes_per_particle(&all) as usize;
        ensure!(
            from_lower.len() % bpp == 0 && from_upper.len() % bpp == 0,
            "a neighbour sent a partial particle (rank {}): the ranks run different builds or cases",
            self.rank()
        );
        let (m_lo, m_hi) = ((from_lower.len() / bpp) as u32, (from_upper.len() / bpp) as u32);
        let total = kept + m_lo + m_hi;
        if total > set.capacity {
            bail!(
                "rank {} of {} needs room for {total} particles but was sized for {}: the load moved faster \
                 than rebalancing followed; lower `parallel.rebalance_every` or `parallel.rebalance_threshold`, \
                 or run on more ranks",
                self.rank(),
                self.comm.size(),
                set.capacity
            );
        }
        write(gpu, &all, &from_lower, kept);
        write(gpu, &all, &from_upper, kept + m_lo);
        drop(all);

        let rebalanced = next.is_some();
        if let Some(slices) = next {
            *grid = self.grid(gpu, &slices)?;
            *sort = CellSort::new(gpu, set.dim, grid, set.capacity)?;
            self.slices = slices;
        }
        set.set_ranges(gpu, CountUniform::with_halo(total, keep, out_start));
        let mut enc = gpu.encoder("sort: own particles and halo");
        sort.record(gpu, &mut enc, grid, set);
        gpu.submit(enc);

        let own = self.slices.layers(self.rank());
        let nc = grid.n_cells;
        let key = |layer: u32| (layer + self.has_lower() as u32 - own.start) * grid.layer_cells();
        let s = sort.starts(
            gpu,
            &[key(own.start), key(own.start + 1), key(own.end - 1), key(own.end), nc, nc + 1],
            &self.staging,
        )?;
        set.set_ranges(gpu, CountUniform::with_halo(s[5], s[0]..s[3], s[4]));
        self.recv_lo = 0..s[0];
        self.send_lo = s[0]..s[1];
        self.send_hi = s[2]..s[3];
        self.recv_hi = s[3]..s[4];
        Ok(rebalanced)
    }

    /// Copies the owners' `fields` over this rank's halo copies.
    pub fn refresh(&self, gpu: &Gpu, set: &ParticleSet, fields: &[Field]) -> Result<()> {
        let arrays: Vec<_> = fields.iter().map(|&f| set.bufs.field(set.dim, f)).collect();
        self.refresh_arrays(gpu, &arrays)
    }

    /// As `refresh`, for any per-particle arrays (a scheme's, a solver's).
    pub fn refresh_arrays(&self, gpu: &Gpu, arrays: &Arrays) -> Result<()> {
        self.stats.borrow_mut().refreshes += 1;
        let (from_lower, from_upper) = self.swap(gpu, arrays, &self.send_lo, &self.send_hi)?;
        let bpp = bytes_per_particle(arrays) as usize;
        for (got, want, side) in [(&from_lower, &self.recv_lo, "lower"), (&from_upper, &self.recv_hi, "upper")] {
            ensure!(
                got.len() == want.len() * bpp,
                "halo mismatch on rank {}: the {side} neighbour sent {} particles for {} halo copies",
                self.rank(),
                got.len() / bpp,
                want.len()
            );
        }
        write(gpu, arrays, &from_lower, self.recv_lo.start);
        write(gpu, arrays, &from_upper, self.recv_hi.start);
        Ok(())
    }

    /// Stages `arrays` of `to_lower` and `to_upper` through the host and
    /// swaps them with the neighbours.
    fn swap(
        &self,
        gpu: &Gpu,
        arrays: &Arrays,
        to_lower: &Range<u32>,
        to_upper: &Range<u32>,
    ) -> Result<(Vec<u8>, Vec<u8>)> {
        let started = Instant::now();
        let mut ranges = Vec::new();
        for range in [to_lower, to_upper] {
            for &(buf, words) in arrays {
                let per = words as u64 * 4;
                ranges.push((buf, range.start as u64 * per, range.len() as u64 * per));
            }
        }
        let bytes = gpu.read_ranges_via(&ranges, &self.staging)?;
        let split = to_lower.len() * bytes_per_particle(arrays) as usize;
        let (lower, upper) = bytes.split_at(split);
        let got = self.comm.swap(lower, upper);
        let mut st = self.stats.borrow_mut();
        st.bytes_sent += bytes.len() as u64;
        st.comm_s += started.elapsed().as_secs_f64();
        Ok(got)
    }

    /// The multigrid's halo swap of cell layers (`Ranks::swap_cells`).
    pub fn swap_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, h: &HaloRanges) -> Result<()> {
        let started = Instant::now();
        let ranges: Vec<_> = h.send.iter().map(|r| (buf, r.start, r.end - r.start)).collect();
        let bytes = gpu.read_ranges_via(&ranges, &self.staging)?;
        let (lower, upper) = bytes.split_at((h.send[0].end - h.send[0].start) as usize);
        let got = self.comm.swap(lower, upper);
        for (got, want, side) in [(&got.0, &h.recv[0], "lower"), (&got.1, &h.recv[1], "upper")] {
            ensure!(
                got.len() as u64 == want.end - want.start,
                "cell halo mismatch on rank {}: the {side} neighbour sent {} bytes for {}",
                self.rank(),
                got.len(),
                want.end - want.start
            );
            if !got.is_empty() {
                gpu.queue.write_buffer(buf, want.start, got);
            }
        }
        self.count_cells(started, bytes.len(), got.0.len() + got.1.len());
        Ok(())
    }

    /// The multigrid's gather of a cell level (`Ranks::gather_cells`).
    pub fn gather_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, parts: &[Range<u64>]) -> Result<()> {
        let started = Instant::now();
        let me = &parts[self.rank()];
        let mine = gpu.read_ranges_via(&[(buf, me.start, me.end - me.start)], &self.staging)?;
        let all = self.comm.all_gather_bytes(&mine);
        let mut received = 0;
        for (r, (bytes, at)) in all.iter().zip(parts).enumerate() {
            ensure!(bytes.len() as u64 == at.end - at.start, "rank {r} sent a wrong cell count");
            if r != self.rank() && !bytes.is_empty() {
                gpu.queue.write_buffer(buf, at.start, bytes);
                received += bytes.len();
            }
        }
        self.count_cells(started, mine.len(), received);
        Ok(())
    }

    fn count_cells(&self, started: Instant, sent: usize, received: usize) {
        let mut st = self.stats.borrow_mut();
        st.cell_exchanges += 1;
        st.cell_bytes_sent += sent as u64;
        st.cell_bytes_received += received as u64;
        st.bytes_sent += sent as u64;
        st.comm_s += started.elapsed().as_secs_f64();
    }

    /// New slices when the load has drifted past the threshold: particles
    /// per layer counted after the first sort (no halo copies then, so every
    /// particle is counted once), summed over the ranks.
    fn rebalance(&mut self, gpu: &Gpu, grid: &Grid, sort: &CellSort) -> Result<Option<Slices>> {
        let layers = *self.slices.bounds.last().unwrap();
        let local = grid.layers.end - grid.layers.start;
        let keys: Vec<u32> = (0..=local).map(|l| l * grid.layer_cells()).collect();
        let starts = sort.starts(gpu, &keys, &self.staging)?;
        let mut per_layer = vec![0u64; layers as usize];
        for l in 0..local as usize {
            per_layer[grid.layers.start as usize + l] = (starts[l + 1] - starts[l]) as u64;
        }
        let per_layer = self.comm.all_sum_u64(&per_layer);
        let before = self.slices.imbalance(&per_layer);
        if before <= self.threshold {
            return Ok(None);
        }
        let next = rebalanced(&self.slices, &per_layer, self.align)?;
        if next == self.slices {
            return Ok(None);
        }
        self.stats.borrow_mut().rebalances += 1;
        if self.rank() == 0 {
            tracing::info!(
                step = self.steps,
                before,
                after = next.imbalance(&per_layer),
                bounds = ?next.bounds,
                "rebalanced the slices"
            );
        }
        Ok(Some(next))
    }
}

fn bytes_per_particle(arrays: &Arrays) -> u64 {
    arrays.iter().map(|&(_, w)| w as u64 * 4).sum()
}

/// Writes particles packed array by array (as `swap` stages them) into
/// the arrays from particle `first` on.
fn write(gpu: &Gpu, arrays: &Arrays, bytes: &[u8], first: u32) {
    if bytes.is_empty() {
        return;
    }
    let n = bytes.len() as u64 / bytes_per_particle(arrays);
    let mut at = 0usize;
    for &(buf, words) in arrays {
        let per = words as u64 * 4;
        let len = (n * per) as usize;
        gpu.queue.write_buffer(buf, first as u64 * per, &bytes[at..at + len]);
        at += len;
    }
}

/// The ranks as a solve on one rank's slice needs them (`linalg::Ranks`).
pub struct SliceRanks<'a> {
    pub halo: &'a Halo<'a>,
    /// The solver's unknowns per particle (a block system's several).
    pub words: u32,
}

impl Ranks for SliceRanks<'_> {
    fn sum(&self, x: f32) -> f32 {
        self.halo.reduce(|c| c.all_sum(&[x as f64])[0] as f32)
    }

    fn min(&self, x: f32) -> f32 {
        self.halo.reduce(|c| c.all_min(x as f64) as f32)
    }

    fn refresh(&self, gpu: &Gpu, v: &wgpu::Buffer) -> Result<()> {
        self.halo.refresh_arrays(gpu, &[(v, self.words)])
    }

    fn swap_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, h: &HaloRanges) -> Result<()> {
        self.halo.swap_cells(gpu, buf, h)
    }

    fn gather_cells(&self, gpu: &Gpu, buf: &wgpu::Buffer, parts: &[Range<u64>]) -> Result<()> {
        self.halo.gather_cells(gpu, buf, parts)
    }
}
