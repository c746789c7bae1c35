// Particle kinds and flags, shared with `particles::Kind` on the host.
const KIND_FLUID: u32 = 0u;
const KIND_WALL: u32 = 1u;
// Set once a particle leaves the background grid; it is then sorted into the
// out-of-domain bucket behind every cell and never seen by neighbour loops.
const FLAG_OUT: u32 = 0x80000000u;
const KIND_MASK: u32 = 0x0000ffffu;

// The particle count of a set (or any array length), as a uniform.
struct Count {
    n: u32,
    // Runtime 1.0: see `ds.wgsl`.
    one: f32,
    // On one of several ranks, the sorted arrays hold [lower halo | own
    // cells | upper halo | own out-of-domain]: owned are [own_lo, own_hi)
    // and [out_start, n). One rank owns everything (0, n, n).
    own_lo: u32,
    own_hi: u32,
    out_start: u32,
}

// A copy of a neighbour rank's particle: read by neighbour loops, never
// advanced, reduced or reported here.
fn is_halo(c: Count, i: u32) -> bool {
    return i < c.own_lo || (i >= c.own_hi && i < c.out_start);
}

// Neither NaN nor infinite: the divergence test of the time-step bounds.
fn finite(x: f32) -> bool {
    return x == x && abs(x) <= 3.0e38;
}
