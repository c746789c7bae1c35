//! The cell sort against a CPU twin: keys computed with the same f32
//! operations, then a plain sort by (key, id).
use wgsph::grid::{CellSort, Grid, GridUniform};
use wgsph::particles::{split_ds, HostParticles, ParticleSet, FLAG_OUT};
use wgsph::Dim;

use crate::common::{gpu, random_particles, shuffled, Rng};

pub struct Sorted {
    pub host: HostParticles,
    pub cell_start: Vec<u32>,
    pub out: u32,
}

pub fn gpu_sort(dim: Dim, host: &HostParticles, lo: [f64; 3], hi: [f64; 3], edge: f64) -> Sorted {
    let gpu = gpu();
    let grid = Grid::new(gpu, dim, lo, hi, edge).unwrap();
    let mut set = ParticleSet::upload(gpu, dim, lo, host).unwrap();
    let sort = CellSort::new(gpu, dim, &grid, set.n).unwrap();
    let mut enc = gpu.encoder("sort test");
    sort.record(gpu, &mut enc, &grid, &mut set);
    gpu.submit(enc);
    Sorted {
        host: set.download(gpu).unwrap(),
        cell_start: gpu.read(sort.cell_start(), grid.cell_start_len()).unwrap(),
        out: sort.out_count(gpu).unwrap(),
    }
}

/// The shader's key: floor((hi + lo) * inv_edge) in f32 less the slice's
/// offset, out of the domain or the slice -> n_cells.
pub fn cpu_key(u: &GridUniform, dim: Dim, origin: [f64; 3], p: [f64; 3]) -> u32 {
    let mut k = 0u32;
    for a in 0..dim.n() {
        let (h, l) = split_ds(p[a] - origin[a]);
        let x = h + l;
        let f = (x * u.inv_edge).floor() - u.offset[a] as f32;
        if !(x >= 0.0 && x < u.extent[a] && f >= 0.0 && f < u.dims[a] as f32) {
            return u.n_cells;
        }
        k += f as u32 * u.strides[a];
    }
    k
}

fn check(dim: Dim, host: &HostParticles, lo: [f64; 3], hi: [f64; 3], edge: f64) -> Sorted {
    let (_, u) = Grid::layout(dim, lo, hi, edge).unwrap();
    let keys: Vec<u32> = (0..host.len())
        .map(|i| if host.kind[i] & FLAG_OUT != 0 { u.n_cells } else { cpu_key(&u, dim, lo, host.pos[i]) })
        .collect();
    let mut order: Vec<usize> = (0..host.len()).collect();
    order.sort_by_key(|&i| (keys[i], host.id[i]));

    let got = gpu_sort(dim, host, lo, hi, edge);
    let n = host.len();
    assert_eq!(got.host.len(), n);
    // Every particle carries all of its fields to its new place.
    let ds = |p: [f64; 3]| -> [f64; 3] {
        let mut q = [0.0; 3];
        for a in 0..dim.n() {
            let (h, l) = split_ds(p[a] - lo[a]);
            q[a] = lo[a] + h as f64 + l as f64;
        }
        q
    };
    for (d, &s) in order.iter().enumerate() {
        let g = &got.host;
        assert_eq!(g.id[d], host.id[s], "place {d}: wrong particle");
        let same_pos = ds(host.pos[s])
            .iter()
            .zip(&g.pos[d])
            .all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        assert!(same_pos, "place {d}: position {:?} vs {:?}", g.pos[d], host.pos[s]);
        assert_eq!(g.vel[d], host.vel[s]);
        assert_eq!(g.density[d], host.density[s]);
        assert_eq!(g.pressure[d], host.pressure[s]);
        assert_eq!(g.mass[d], host.mass[s]);
        let flag = if keys[s] == u.n_cells { FLAG_OUT } else { 0 };
        assert_eq!(g.kind[d], host.kind[s] | flag, "place {d}: kind");
    }
    // Cell ranges: start of each cell is the number of particles in lower cells.
    // (The discard bucket behind the out-of-domain one stays empty.)
    let mut want = vec![0u32; u.n_cells as usize + 3];
    for &k in &keys {
        want[k as usize + 1] += 1;
    }
    for c in 1..want.len() {
        want[c] += want[c - 1];
    }
    assert_eq!(got.cell_start, want, "cell starts");
    let out = keys.iter().filter(|&&k| k == u.n_cells).count() as u32;
    assert_eq!(got.out, out, "out-of-domain count");
    got
}

const BOX: [f64; 3] = [1.0, 0.6, 0.4];

#[test]
fn sort_matches_twin_for_small_and_odd_sizes() {
    let mut rng = Rng::fresh("sort sizes");
    for dim in [Dim::Two, Dim::Three] {
        for n in [0, 1, 2, 63, 64, 65, 1000, 5003] {
            let host = random_particles(&mut rng, dim, n, [0.0; 3], BOX);
            check(dim, &host, [0.0; 3], BOX, 0.05);
        }
    }
}

#[test]
fn sort_is_stable_by_id_and_independent_of_input_order() {
    let mut rng = Rng::fresh("sort determinism");
    for dim in [Dim::Two, Dim::Three] {
        let host = random_particles(&mut rng, dim, 20_000, [0.0; 3], BOX);
        let a = check(dim, &host, [0.0; 3], BOX, 0.04);
        let b = check(dim, &shuffled(&mut rng, &host), [0.0; 3], BOX, 0.04);
        let c = check(dim, &host, [0.0; 3], BOX, 0.04);
        for other in [&b, &c] {
            assert_eq!(a.host, other.host, "{dim:?}: sorted sets differ");
            assert_eq!(a.cell_start, other.cell_start);
        }
        // Sorting a sorted set changes nothing.
        let again = check(dim, &a.host, [0.0; 3], BOX, 0.04);
        assert_eq!(again.host, a.host);
    }
}

#[test]
fn sort_handles_empty_cells_one_cell_and_faces() {
    let mut rng = Rng::fresh("sort layouts");
    for dim in [Dim::Two, Dim::Three] {
        // Particles in a corner: most cells empty.
        let host = random_particles(&mut rng, dim, 3000, [0.0; 3], [0.2, 0.1, 0.1]);
        check(dim, &host, [0.0; 3], BOX, 0.05);
        // Every particle in one cell.
        let host = random_particles(&mut rng, dim, 2000, [0.3; 3], [0.349; 3]);
        let s = check(dim, &host, [0.0; 3], BOX, 0.05);
        assert_eq!(s.cell_start.windows(2).filter(|w| w[1] > w[0]).count(), 1);
        // Exactly on cell faces, for an edge that is and one that is not a binary fraction.
        for edge in [0.125, 0.1] {
            let mut host = random_particles(&mut rng, dim, 4000, [0.0; 3], BOX);
            for p in host.pos.iter_mut() {
                for x in p.iter_mut().take(dim.n()) {
                    *x = (*x / edge).round() * edge;
                }
            }
            check(dim, &host, [0.0; 3], BOX, edge);
        }
    }
}

#[test]
fn particles_leaving_the_domain_are_flagged_counted_and_last() {
    let mut rng = Rng::fresh("sort out of domain");
    for dim in [Dim::Two, Dim::Three] {
        let mut host = random_particles(&mut rng, dim, 5000, [-0.2; 3], [1.2, 0.8, 0.6]);
        host.pos[7][0] = f64::NAN;
        host.pos[11][1] = f64::INFINITY;
        host.pos[13][0] = -1e-12;
        // Already flagged stays out, even back inside.
        host.pos[17] = [0.5, 0.3, 0.2];
        host.kind[17] |= FLAG_OUT;
        let s = check(dim, &host, [0.0; 3], BOX, 0.05);
        assert!(s.out > 100, "{dim:?}: only {} out", s.out);
        let n = host.len();
        for i in n - s.out as usize..n {
            assert_ne!(s.host.kind[i] & FLAG_OUT, 0);
        }
        for i in 0..n - s.out as usize {
            assert_eq!(s.host.kind[i] & FLAG_OUT, 0);
        }
        // No wrap-around: a particle just below zero is out, not in the last cell.
        let p = s.host.id.iter().position(|&id| id == 13).unwrap();
        assert!(p >= n - s.out as usize);
    }
}

/// 65535 * 64 + 100 particles: every sort stage dispatches more than 65535
/// workgroups.
#[test]
fn sort_above_65535_workgroups() {
    let mut rng = Rng::fresh("sort big");
    let n = 65_535 * 64 + 100;
    let host = random_particles(&mut rng, Dim::Two, n, [0.0; 3], [10.0, 4.0, 0.0]);
    check(Dim::Two, &host, [0.0; 3], [10.0, 4.0, 0.0], 0.01);
}

/// A rank's sort: its grid is a slice of the domain's layers (keys from
/// the slice's first layer, particles beyond it out), and the particles
/// the count marks as halo copies go to the discard bucket behind the
/// out-of-domain one, whatever their position.
#[test]
fn a_slice_sort_keys_from_its_offset_and_discards_halo_copies() {
    use wgsph::particles::CountUniform;
    let mut rng = Rng::fresh("slice sort");
    let gpu = gpu();
    for dim in [Dim::Two, Dim::Three] {
        let (lo, hi, edge) = ([0.0; 3], BOX, 0.05);
        let host = random_particles(&mut rng, dim, 3000, lo, hi);
        let (full, _) = Grid::layout(dim, lo, hi, edge).unwrap();
        let slow = full.axis_order[0];
        let layers = 5..13;
        let (_, u) = Grid::layout_slice(dim, lo, hi, edge, Some(layers.clone())).unwrap();
        assert_eq!(u.offset[slow], 5);
        assert_eq!(u.dims[slow], 8);
        let grid = Grid::slice(gpu, dim, lo, hi, edge, Some(layers)).unwrap();
        let mut set = ParticleSet::upload(gpu, dim, lo, &host).unwrap();
        let n = host.len() as u32;
        let (own, out_start) = (400..2500, 2800);
        set.set_ranges(gpu, CountUniform::with_halo(n, own.clone(), out_start));
        let sort = CellSort::new(gpu, dim, &grid, n).unwrap();
        let mut enc = gpu.encoder("slice sort test");
        sort.record(gpu, &mut enc, &grid, &mut set);
        gpu.submit(enc);

        let halo = |i: u32| i < own.start || (own.end..out_start).contains(&i);
        let discard = u.n_cells + 1;
        let keys: Vec<u32> =
            (0..n).map(|i| if halo(i) { discard } else { cpu_key(&u, dim, lo, host.pos[i as usize]) }).collect();
        let mut want = vec![0u32; u.n_cells as usize + 3];
        for &k in &keys {
            want[k as usize + 1] += 1;
        }
        for c in 1..want.len() {
            want[c] += want[c - 1];
        }
        let got: Vec<u32> = gpu.read(sort.cell_start(), grid.cell_start_len()).unwrap();
        assert_eq!(got, want, "{dim:?}: cell starts");
        assert!(want[u.n_cells as usize + 1] - want[u.n_cells as usize] > 0, "some particles outside the slice");
        // Cells hold their particles in id order, and the discarded are the halo.
        let sorted = set.download(gpu).unwrap();
        let mut order: Vec<u32> = (0..n).filter(|&i| keys[i as usize] < discard).collect();
        order.sort_by_key(|&i| (keys[i as usize], host.id[i as usize]));
        for (d, &s) in order.iter().enumerate() {
            assert_eq!(sorted.id[d], host.id[s as usize], "{dim:?}: place {d}");
        }
        let mut dropped: Vec<u32> = sorted.id[order.len()..].to_vec();
        dropped.sort();
        let mut want_dropped: Vec<u32> = (0..n).filter(|&i| halo(i)).map(|i| host.id[i as usize]).collect();
        want_dropped.sort();
        assert_eq!(dropped, want_dropped, "{dim:?}: the discard bucket");
    }
}
