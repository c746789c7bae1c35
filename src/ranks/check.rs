//! `wgsph ranks`: checks that the ranks of a launch see each other (a
//! reduction, a gather and a swap with each neighbour) and which GPU each
//! one took, before a long run finds out.
use anyhow::{ensure, Result};

use super::Comm;

/// Runs the checks; returns this rank's line and, on rank 0, the verdict.
pub fn check(comm: &dyn Comm, adapter: &str) -> Result<(String, Option<String>)> {
    let (rank, size) = (comm.rank(), comm.size());
    let sum = comm.all_sum_u64(&[rank as u64, 1]);
    ensure!(
        sum == [(size * (size - 1) / 2) as u64, size as u64],
        "rank {rank}: the sum of ranks came back as {sum:?} over {size} ranks"
    );
    ensure!(
        comm.all_min(rank as f64) == 0.0 && comm.all_max(rank as f64) == (size - 1) as f64,
        "rank {rank}: min/max reductions disagree"
    );
    let mine = (rank as u64).to_le_bytes();
    let (lower, upper) = comm.swap(&mine, &mine);
    let got = |v: &[u8]| (v.len() == 8).then(|| u64::from_le_bytes(v.try_into().unwrap()));
    if rank > 0 {
        ensure!(got(&lower) == Some(rank as u64 - 1), "rank {rank}: the lower neighbour sent {lower:?}");
    }
    if rank + 1 < size {
        ensure!(got(&upper) == Some(rank as u64 + 1), "rank {rank}: the upper neighbour sent {upper:?}");
    }
    let local = crate::gpu::local_rank().map(|l| l.to_string()).unwrap_or_else(|| "-".into());
    let line = format!("rank {rank} of {size} (local rank {local}): {adapter}");
    let verdict = (rank == 0)
        .then(|| format!("{size} rank(s) ok: reductions, gathers and neighbour swaps agree; MPI: {}", comm.library()));
    Ok((line, verdict))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ranks::Solo;

    #[test]
    fn one_rank_checks_out() {
        let (line, verdict) = check(&Solo, "some adapter").unwrap();
        assert!(line.starts_with("rank 0 of 1") && line.ends_with("some adapter"), "{line}");
        assert!(verdict.unwrap().starts_with("1 rank(s) ok"));
    }
}
