//! The communicator between ranks: what the engine needs of MPI and no
//! more (global reductions, neighbour swaps of byte buffers, gathers to
//! rank 0). `Solo` is the one-rank communicator every run without mpirun
//! uses; `Mpi` (cargo feature `mpi`) wraps the world communicator.
//!
//! Reductions of floating-point sums gather every rank's value and add them
//! in rank order, so a sum is the same bits on every rank and every run.
use anyhow::Result;

pub trait Comm {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Every rank's `x`, in rank order, on every rank.
    fn all_gather_f64(&self, x: &[f64]) -> Vec<Vec<f64>>;
    fn all_gather_u64(&self, x: &[u64]) -> Vec<Vec<u64>>;
    /// Sends `to_lower` to rank - 1 and `to_upper` to rank + 1 (nothing past
    /// the ends) and returns what they sent this rank: (from lower, from upper).
    fn swap(&self, to_lower: &[u8], to_upper: &[u8]) -> (Vec<u8>, Vec<u8>);
    /// Every rank's bytes on rank 0, in rank order (empty elsewhere).
    fn gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>>;
    /// Every rank's bytes on every rank, in rank order.
    fn all_gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>>;
    /// Stops every rank with `code` (a rank that fails must not leave the
    /// others waiting in a collective).
    fn abort(&self, code: i32) -> !;
    /// The MPI library's version line, or "none".
    fn library(&self) -> String;
    /// How long a call may wait for the other ranks before this rank takes
    /// one for lost and ends (`watchdog`); one rank waits for none.
    fn set_timeout(&self, timeout: std::time::Duration) {
        let _ = timeout;
    }

    fn all_min(&self, x: f64) -> f64 {
        self.all_gather_f64(&[x]).iter().map(|v| v[0]).fold(f64::INFINITY, f64::min)
    }

    fn all_max(&self, x: f64) -> f64 {
        self.all_gather_f64(&[x]).iter().map(|v| v[0]).fold(f64::NEG_INFINITY, f64::max)
    }

    /// Element-wise sums, added in rank order.
    fn all_sum(&self, x: &[f64]) -> Vec<f64> {
        let all = self.all_gather_f64(x);
        (0..x.len()).map(|k| all.iter().map(|v| v[k]).sum()).collect()
    }

    fn all_sum_u64(&self, x: &[u64]) -> Vec<u64> {
        let all = self.all_gather_u64(x);
        (0..x.len()).map(|k| all.iter().map(|v| v[k]).sum()).collect()
    }
}

/// One rank: every collective is the identity.
#[derive(Debug, Default, Clone, Copy)]
pub struct Solo;

impl Comm for Solo {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn all_gather_f64(&self, x: &[f64]) -> Vec<Vec<f64>> {
        vec![x.to_vec()]
    }

    fn all_gather_u64(&self, x: &[u64]) -> Vec<Vec<u64>> {
        vec![x.to_vec()]
    }

    fn swap(&self, _to_lower: &[u8], _to_upper: &[u8]) -> (Vec<u8>, Vec<u8>) {
        (Vec::new(), Vec::new())
    }

    fn gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>> {
        vec![x.to_vec()]
    }

    fn all_gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>> {
        vec![x.to_vec()]
    }

    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }

    fn library(&self) -> String {
        "none".into()
    }
}

/// True when this process was started by an MPI launcher with more than
/// one rank (OpenMPI, MPICH/Hydra, PMI-based launchers).
pub fn launched_with_ranks() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse::<usize>().ok())
        .filter(|&n| n > 1)
}

/// The communicator of this process: `Solo` unless a launcher started
/// several ranks, then MPI's world (with the `mpi` feature; without it,
/// refused with the fix).
pub fn world() -> Result<Box<dyn Comm>> {
    let Some(n) = launched_with_ranks() else {
        return Ok(Box::new(Solo));
    };
    #[cfg(feature = "mpi")]
    {
        let _ = n;
        Ok(Box::new(mpi_comm::Mpi::init()?))
    }
    #[cfg(not(feature = "mpi"))]
    {
        anyhow::bail!(
            "started as {n} MPI ranks, but this wgsph was built without MPI: \
             rebuild with `cargo build --release --features mpi` (needs an MPI library, see README)"
        )
    }
}

/// Runs `f` on this process's communicator; an error on one of several
/// ranks is printed and aborts them all (the others would wait forever in
/// their next collective), but for a stop by signal, which every rank
/// agreed on.
pub fn on_world(f: impl FnOnce(&dyn Comm) -> Result<()>) -> Result<()> {
    let comm = world()?;
    match f(comm.as_ref()) {
        Err(e) if comm.size() > 1 && e.downcast_ref::<crate::run::Interrupted>().is_none() => {
            eprintln!("error on rank {} of {}: {e:#}", comm.rank(), comm.size());
            comm.abort(1)
        }
        other => other,
    }
}

#[cfg(feature = "mpi")]
mod mpi_comm {
    use anyhow::{Context as _, Result};
    use mpi::datatype::PartitionMut;
    use mpi::point_to_point::{Destination, Source};
    use mpi::topology::{Communicator, SimpleCommunicator};
    use mpi::traits::{CommunicatorCollectives, Equivalence};

    use super::Comm;
    use crate::ranks::watchdog::Watchdog;

    pub struct Mpi {
        // Finalizes MPI when dropped.
        _universe: mpi::environment::Universe,
        world: SimpleCommunicator,
        watchdog: Watchdog,
    }

    impl Mpi {
        pub fn init() -> Result<Self> {
            let universe = mpi::initialize().context("MPI could not be initialised (or was already)")?;
            let world = universe.world();
            let (rank, size) = (world.rank() as usize, world.size() as usize);
            let watchdog = Watchdog::start(rank, size, |message| {
                eprintln!("{message}");
                std::process::exit(1)
            });
            Ok(Self { _universe: universe, world, watchdog })
        }

        /// Every rank's `x` (the same length on all ranks), in rank order.
        fn gather<T: Equivalence + Default + Clone>(&self, x: &[T]) -> Vec<Vec<T>> {
            if x.is_empty() {
                return vec![Vec::new(); self.size()];
            }
            let mut all = vec![T::default(); x.len() * self.size()];
            self.watchdog.guard("all_gather", || self.world.all_gather_into(x, &mut all[..]));
            all.chunks(x.len()).map(|c| c.to_vec()).collect()
        }
    }

    const TAG_TO_UPPER: i32 = 11;
    const TAG_TO_LOWER: i32 = 12;
    const TAG_GATHER: i32 = 13;

    impl Comm for Mpi {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }

        fn size(&self) -> usize {
            self.world.size() as usize
        }

        fn all_gather_f64(&self, x: &[f64]) -> Vec<Vec<f64>> {
            self.gather(x)
        }

        fn all_gather_u64(&self, x: &[u64]) -> Vec<Vec<u64>> {
            self.gather(x)
        }

        fn swap(&self, to_lower: &[u8], to_upper: &[u8]) -> (Vec<u8>, Vec<u8>) {
            let (rank, size) = (self.rank(), self.size());
            let mut from_lower = Vec::new();
            let mut from_upper = Vec::new();
            // Non-blocking sends, then blocking receives: no ordering
            // between neighbours can deadlock.
            self.watchdog.guard("neighbour swap", || {
                mpi::request::scope(|scope| {
                    let mut reqs = Vec::new();
                    if rank > 0 {
                        let p = self.world.process_at_rank(rank as i32 - 1);
                        reqs.push(p.immediate_send_with_tag(scope, to_lower, TAG_TO_LOWER));
                    }
                    if rank + 1 < size {
                        let p = self.world.process_at_rank(rank as i32 + 1);
                        reqs.push(p.immediate_send_with_tag(scope, to_upper, TAG_TO_UPPER));
                    }
                    if rank > 0 {
                        let p = self.world.process_at_rank(rank as i32 - 1);
                        from_lower = p.receive_vec_with_tag::<u8>(TAG_TO_UPPER).0;
                    }
                    if rank + 1 < size {
                        let p = self.world.process_at_rank(rank as i32 + 1);
                        from_upper = p.receive_vec_with_tag::<u8>(TAG_TO_LOWER).0;
                    }
                    for r in reqs {
                        r.wait();
                    }
                })
            });
            (from_lower, from_upper)
        }

        fn gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>> {
            let root = self.world.process_at_rank(0);
            if self.rank() != 0 {
                self.watchdog.guard("gather to rank 0", || root.send_with_tag(x, TAG_GATHER));
                return Vec::new();
            }
            let mut all = vec![x.to_vec()];
            for r in 1..self.size() {
                let from = self.world.process_at_rank(r as i32);
                all.push(self.watchdog.guard("gather to rank 0", || from.receive_vec_with_tag::<u8>(TAG_GATHER).0));
            }
            all
        }

        fn all_gather_bytes(&self, x: &[u8]) -> Vec<Vec<u8>> {
            let counts: Vec<i32> = self.gather(&[x.len() as u64]).iter().map(|c| c[0] as i32).collect();
            let displs: Vec<i32> = counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))).collect();
            let mut all = vec![0u8; counts.iter().map(|&c| c as usize).sum()];
            {
                let mut part = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
                self.watchdog.guard("all_gather", || self.world.all_gather_varcount_into(x, &mut part));
            }
            counts.iter().zip(&displs).map(|(&c, &d)| all[d as usize..(d + c) as usize].to_vec()).collect()
        }

        fn abort(&self, code: i32) -> ! {
            self.world.abort(code)
        }

        fn set_timeout(&self, timeout: std::time::Duration) {
            self.watchdog.set_timeout(timeout);
        }

        fn library(&self) -> String {
            mpi::environment::library_version().unwrap_or_default().trim_end_matches('\0').trim().to_string()
        }
    }
}
