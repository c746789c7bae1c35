//! Summation density against an f64 reference that finds neighbours by
//! brute force (small sets) or by its own f64 binning (the large set).
use std::collections::HashMap;

use wgsph::grid::{CellSort, Grid};
use wgsph::particles::{HostParticles, ParticleSet, FLAG_OUT};
use wgsph::sph::{wendland, SummationDensity};
use wgsph::Dim;

use crate::common::{gpu, random_particles, Rng};

fn dist(dim: Dim, a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..dim.n()).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// rho_i = sum_j m_j W(r_ij) over all in-domain j, by brute force.
fn brute_force(dim: Dim, host: &HostParticles, inside: &[bool], h: f64) -> Vec<f64> {
    (0..host.len())
        .map(|i| {
            (0..host.len())
                .filter(|&j| inside[j])
                .map(|j| host.mass[j] as f64 * wendland(dim, dist(dim, &host.pos[i], &host.pos[j]), h))
                .sum()
        })
        .collect()
}

/// The same sum with neighbours found through an f64 hash grid of edge 2h.
fn binned(dim: Dim, host: &HostParticles, h: f64) -> Vec<f64> {
    let e = 2.0 * h;
    let cell = |p: &[f64; 3]| -> [i64; 3] {
        let mut c = [0i64; 3];
        for a in 0..dim.n() {
            c[a] = (p[a] / e).floor() as i64;
        }
        c
    };
    let mut bins: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in host.pos.iter().enumerate() {
        bins.entry(cell(p)).or_default().push(i);
    }
    let span = |a: usize| if a < dim.n() { -1..=1 } else { 0..=0 };
    (0..host.len())
        .map(|i| {
            let c = cell(&host.pos[i]);
            let mut rho = 0.0;
            for dx in span(0) {
                for dy in span(1) {
                    for dz in span(2) {
                        if let Some(js) = bins.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                            for &j in js {
                                rho += host.mass[j] as f64 * wendland(dim, dist(dim, &host.pos[i], &host.pos[j]), h);
                            }
                        }
                    }
                }
            }
            rho
        })
        .collect()
}

/// Sorts, computes density on the GPU, and returns rho by particle id.
fn gpu_density(dim: Dim, host: &HostParticles, lo: [f64; 3], hi: [f64; 3], edge: f64, h: f64) -> Vec<f32> {
    let gpu = gpu();
    let grid = Grid::new(gpu, dim, lo, hi, edge).unwrap();
    let mut set = ParticleSet::upload(gpu, dim, lo, host).unwrap();
    let sort = CellSort::new(gpu, dim, &grid, set.n).unwrap();
    let density = SummationDensity::new(gpu, dim, &grid, h).unwrap();
    let mut enc = gpu.encoder("density test");
    sort.record(gpu, &mut enc, &grid, &mut set);
    density.record(gpu, &mut enc, &grid, sort.cell_start(), &set);
    gpu.submit(enc);
    let out = set.download(gpu).unwrap();
    let mut by_id = vec![0f32; host.len()];
    for (k, &id) in out.id.iter().enumerate() {
        by_id[id as usize] = out.density[k];
    }
    by_id
}

fn assert_close(got: &[f32], want: &[f64], tag: &str) {
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        assert!((g as f64 - w).abs() <= 3e-5 * w.abs() + 1e-3, "{tag}: particle {i}: {g} vs {w}");
    }
}

/// A jittered lattice of spacing dx filling lo..hi, with some particles
/// moved exactly onto cell faces of the given edge.
fn lattice(rng: &mut Rng, dim: Dim, lo: [f64; 3], hi: [f64; 3], dx: f64, edge: f64) -> HostParticles {
    let mut host = HostParticles::default();
    let n: Vec<usize> = (0..3).map(|a| if a < dim.n() { ((hi[a] - lo[a]) / dx) as usize } else { 1 }).collect();
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let mut p = [0.0; 3];
                for (a, idx) in [i, j, k].into_iter().enumerate().take(dim.n()) {
                    p[a] = lo[a] + (idx as f64 + 0.5 + rng.range(-0.2, 0.2)) * dx;
                    let face = (p[a] / edge).round() * edge;
                    if rng.below(10) == 0 && face < hi[a] {
                        p[a] = face;
                    }
                }
                host.push(
                    p,
                    [0.0; 3],
                    1000.0,
                    (1000.0 * dx.powi(dim.n() as i32) * rng.range(0.9, 1.1)) as f32,
                    wgsph::particles::Kind::Fluid,
                );
            }
        }
    }
    host
}

#[test]
fn density_matches_brute_force() {
    let mut rng = Rng::fresh("density");
    for dim in [Dim::Two, Dim::Three] {
        let (dx, boxhi) = match dim {
            Dim::Two => (0.01, [0.5, 0.3, 0.0]),
            Dim::Three => (0.02, [0.3, 0.2, 0.16]),
        };
        let h = 1.3 * dx;
        // Edge exactly the support, and one larger than it.
        for edge in [2.0 * h, 2.5 * h] {
            let host = lattice(&mut rng, dim, [0.0; 3], boxhi, dx, edge);
            assert!(host.len() % 64 != 0);
            let inside = vec![true; host.len()];
            let want = brute_force(dim, &host, &inside, h);
            let got = gpu_density(dim, &host, [0.0; 3], boxhi, edge, h);
            assert_close(&got, &want, &format!("{dim:?} edge {edge}"));
            // Same input, same bits.
            let again = gpu_density(dim, &host, [0.0; 3], boxhi, edge, h);
            assert!(got.iter().zip(&again).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}

#[test]
fn density_of_tiny_sets_and_one_cell() {
    let mut rng = Rng::fresh("density tiny");
    let h = 0.05;
    for dim in [Dim::Two, Dim::Three] {
        assert!(gpu_density(dim, &HostParticles::default(), [0.0; 3], [1.0; 3], 2.0 * h, h).is_empty());
        let one = random_particles(&mut rng, dim, 1, [0.0; 3], [1.0; 3]);
        let got = gpu_density(dim, &one, [0.0; 3], [1.0; 3], 2.0 * h, h);
        assert_close(&got, &brute_force(dim, &one, &[true], h), "one particle");
        let packed = random_particles(&mut rng, dim, 500, [0.41; 3], [0.49; 3]);
        let got = gpu_density(dim, &packed, [0.0; 3], [1.0; 3], 2.0 * h, h);
        assert_close(&got, &brute_force(dim, &packed, &vec![true; 500], h), "one cell");
    }
}

#[test]
fn out_of_domain_particles_are_neither_neighbours_nor_updated() {
    let mut rng = Rng::fresh("density out");
    let h = 0.03;
    let dim = Dim::Two;
    let mut host = random_particles(&mut rng, dim, 2000, [-0.05; 3], [0.55; 3]);
    // In or out as the GPU sees it: in f32.
    let inside: Vec<bool> =
        host.pos.iter().map(|p| (0..2).all(|a| p[a] as f32 >= 0.0 && (p[a] as f32) < 0.5)).collect();
    host.density.iter_mut().for_each(|d| *d = -7.0);
    let want = brute_force(dim, &host, &inside, h);
    let got = gpu_density(dim, &host, [0.0; 3], [0.5; 3], 2.0 * h, h);
    for i in 0..host.len() {
        if inside[i] {
            assert!((got[i] as f64 - want[i]).abs() <= 3e-5 * want[i] + 1e-3, "particle {i}");
        } else {
            assert_eq!(got[i], -7.0, "particle {i} is out but was updated");
        }
    }
    assert!(inside.iter().any(|&x| !x) && host.kind.iter().all(|k| k & FLAG_OUT == 0));
}

/// 65535 * 64 + 100 particles: the density pass dispatches more than 65535
/// workgroups; reference by an independent f64 binning.
#[test]
fn density_above_65535_workgroups() {
    let mut rng = Rng::fresh("density big");
    let dim = Dim::Two;
    let n = 65_535 * 64 + 100;
    let (lx, ly) = (8.0, 2.0);
    let host = random_particles(&mut rng, dim, n, [0.0; 3], [lx, ly, 0.0]);
    let dx = (lx * ly / n as f64).sqrt();
    let h = 1.3 * dx;
    let want = binned(dim, &host, h);
    let got = gpu_density(dim, &host, [0.0; 3], [lx, ly, 0.0], 2.0 * h, h);
    assert_close(&got, &want, "big");
}
