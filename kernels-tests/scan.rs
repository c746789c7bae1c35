//! Multi-level exclusive scan against a sequential prefix sum.
use wgsph::grid::Scan;

use crate::common::{gpu, Rng};

fn check(n: usize, rng: &mut Rng) {
    let gpu = gpu();
    let data: Vec<u32> = (0..n).map(|_| (rng.next_u64() % 1000) as u32).collect();
    let buf = gpu.storage_init("scan input", &data).unwrap();
    let scan = Scan::new(gpu, n as u32).unwrap();
    let mut enc = gpu.encoder("scan test");
    scan.record(gpu, &mut enc, &buf);
    gpu.submit(enc);
    let got: Vec<u32> = gpu.read(&buf, n).unwrap();
    let mut acc = 0u32;
    for (i, (&g, &d)) in got.iter().zip(&data).enumerate() {
        assert_eq!(g, acc, "n={n}: element {i}");
        acc = acc.wrapping_add(d);
    }
    assert_eq!(gpu.read::<u32>(scan.total(), 1).unwrap()[0], acc, "n={n}: total");
}

#[test]
fn scan_matches_prefix_sum_for_any_length() {
    let mut rng = Rng::fresh("scan");
    for n in [0, 1, 2, 255, 256, 257, 1000, 65_536, 65_537, 300_001] {
        check(n, &mut rng);
    }
}

/// 65535 * 256 + 1000 elements: the first level needs more than 65535
/// workgroups, so the dispatch is split into rows.
#[test]
fn scan_above_65535_workgroups() {
    let mut rng = Rng::fresh("scan big");
    check(65_535 * 256 + 1000, &mut rng);
}
