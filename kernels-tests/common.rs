//! Shared by the twin tests: one device for the whole binary, a seeded RNG
//! (fresh seed per run, printed so a failure can be replayed), particle sets.
use std::sync::OnceLock;

use wgsph::gpu::Gpu;
use wgsph::grid::Neighbours;
use wgsph::particles::{HostParticles, Kind};
use wgsph::Dim;

pub fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::new().expect("a GPU adapter (or the software Vulkan driver)"))
}

/// The neighbour-loop strategies every walking kernel's twin test runs under.
pub const STRATEGIES: [Neighbours; 2] = [Neighbours::Cells, Neighbours::Lists];

/// SplitMix64: small, fast, good enough for test inputs.
pub struct Rng(u64);

impl Rng {
    /// Seeded from `WGSPH_TEST_SEED` or the clock; the seed is printed.
    pub fn fresh(tag: &str) -> Self {
        let seed = std::env::var("WGSPH_TEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
        });
        eprintln!("{tag}: WGSPH_TEST_SEED={seed}");
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// `n` particles uniformly in the box lo..hi, random masses and kinds. They
/// stay a hair below hi, so that no coordinate rounds up to hi in f32 and
/// leaves the domain on the GPU while a reference counts it in.
pub fn random_particles(rng: &mut Rng, dim: Dim, n: usize, lo: [f64; 3], hi: [f64; 3]) -> HostParticles {
    let mut host = HostParticles::default();
    for _ in 0..n {
        let mut p = [0.0; 3];
        let mut v = [0.0f32; 3];
        for a in 0..dim.n() {
            p[a] = rng.range(lo[a], hi[a] - 1e-6 * (hi[a] - lo[a]));
            v[a] = rng.range(-1.0, 1.0) as f32;
        }
        let kind = if rng.below(4) == 0 { Kind::Wall } else { Kind::Fluid };
        host.push(p, v, rng.range(990.0, 1010.0) as f32, rng.range(0.5, 1.5) as f32, kind);
    }
    host
}

/// The same particles (ids included) in a random input order.
pub fn shuffled(rng: &mut Rng, host: &HostParticles) -> HostParticles {
    let mut order: Vec<usize> = (0..host.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let pick = |v: &Vec<_>| order.iter().map(|&i| v[i]).collect();
    HostParticles {
        pos: order.iter().map(|&i| host.pos[i]).collect(),
        vel: order.iter().map(|&i| host.vel[i]).collect(),
        density: pick(&host.density),
        pressure: pick(&host.pressure),
        mass: pick(&host.mass),
        kind: order.iter().map(|&i| host.kind[i]).collect(),
        id: order.iter().map(|&i| host.id[i]).collect(),
    }
}
