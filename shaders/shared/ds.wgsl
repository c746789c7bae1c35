// Double-single positions: a coordinate is hi + lo, both f32, relative to
// the domain origin, giving ~48 bits of mantissa. A 10 km domain keeps
// sub-nanometre resolution, and neighbour vectors stay exact-ish because
// hi_i - hi_j is exact for nearby particles (Sterbenz).
//
// `one` is a runtime 1.0 read from a uniform: multiplying by it hides the
// algebraic identities ((a + b) - a == b) that an optimising driver may
// use on non-exact float operations to fold the error terms to zero.

struct Ds {
    hi: vecd,
    lo: vecd,
}

// Error-free sum for |a| >= |b|.
fn quick_two_sum(a: vecd, b: vecd, one: f32) -> Ds {
    let s = a + b;
    let e = b - (s * one - a);
    return Ds(s, e);
}

// Error-free sum for any a, b (Knuth).
fn two_sum(a: vecd, b: vecd, one: f32) -> Ds {
    let s = a + b;
    let bb = s * one - a;
    let e = (a - (s - bb) * one) + (b - bb);
    return Ds(s, e);
}

// (hi, lo) + d for an f32 increment d (a displacement).
fn ds_add(hi: vecd, lo: vecd, d: vecd, one: f32) -> Ds {
    let t = two_sum(hi, d, one);
    return quick_two_sum(t.hi, t.lo + lo, one);
}

// a - b as an f32 vector: accurate for neighbours, whatever their distance
// from the origin.
fn ds_diff(a_hi: vecd, a_lo: vecd, b_hi: vecd, b_lo: vecd) -> vecd {
    return (a_hi - b_hi) + (a_lo - b_lo);
}
