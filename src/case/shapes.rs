//! Point sets and tests the case's walls and fluid blocks are built from:
//! the lattice, boxes, polygons, polylines and their distances.

/// Lattice points lo + (i + 1/2) dx filling lo..hi.
pub(super) fn lattice(n: usize, lo: &[f64], hi: &[f64], dx: f64, f: impl FnMut([f64; 3])) {
    lattice_within(n, lo, hi, dx, (lo, hi), f)
}

/// The points of `lattice(n, lo, hi, dx)` whose cells reach into the box
/// `near` (in the same order): a small shape in a large domain visits only
/// its own part of the domain's lattice.
pub(super) fn lattice_within(
    n: usize,
    lo: &[f64],
    hi: &[f64],
    dx: f64,
    near: (&[f64], &[f64]),
    mut f: impl FnMut([f64; 3]),
) {
    let (mut first, mut counts) = ([0usize; 3], [1usize; 3]);
    // Half-way counts round down: a block of 502.5 spacings holds 502, so
    // no particle lands on (or past) its face, next to a wall behind it.
    for a in 0..n {
        counts[a] = ((hi[a] - lo[a]) / dx + 0.5 - 1e-6).floor().max(1.0) as usize;
        let below = ((near.0[a] - lo[a]) / dx - 1.0).floor().max(0.0);
        let above = ((near.1[a] - lo[a]) / dx + 1.0).ceil().max(0.0);
        first[a] = (below as usize).min(counts[a]);
        counts[a] = counts[a].min(above as usize);
    }
    for i in first[0]..counts[0] {
        for j in first[1]..counts[1] {
            for k in first[2]..counts[2] {
                let mut p = [0.0; 3];
                for (a, idx) in [i, j, k].into_iter().enumerate().take(n) {
                    p[a] = lo[a] + (idx as f64 + 0.5) * dx;
                }
                f(p);
            }
        }
    }
}

pub(super) fn in_box(n: usize, p: &[f64; 3], lo: &[f64], hi: &[f64]) -> bool {
    (0..n).all(|a| p[a] > lo[a] && p[a] < hi[a])
}

/// Even-odd rule.
pub(super) fn in_polygon(p: &[f64; 3], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let mut j = poly.len() - 1;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Inside or on the outline: the wall's and the fluid's lattices may hold
/// the same point on an edge in coordinates a rounding apart, and it must be
/// one or the other.
pub(super) fn on_or_in_polygon(p: &[f64; 3], poly: &[[f64; 2]], dx: f64) -> bool {
    in_polygon(p, poly) || segments(poly, true).any(|(a, b)| segment_distance(p, a, b) < 1e-6 * dx)
}

/// The segments of a polyline (closed: back to its first point).
pub(super) fn segments(points: &[[f64; 2]], closed: bool) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    let n = points.len();
    let count = if closed { n } else { n - 1 };
    (0..count).map(move |k| (points[k], points[(k + 1) % n]))
}

pub(super) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// Distance from p to the segment a..b.
pub(super) fn segment_distance(p: &[f64; 3], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let t = (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
    dist([p[0], p[1]], [a[0] + t * ex, a[1] + t * ey])
}

/// One layer of points along a polyline, at most dx apart, vertices
/// included.
pub(super) fn line_points(points: &[[f64; 2]], closed: bool, dx: f64, mut push: impl FnMut([f64; 3])) {
    for (a, b) in segments(points, closed) {
        let k = (dist(a, b) / dx * (1.0 - 1e-9)).ceil().max(1.0) as usize;
        for m in 0..k {
            let t = m as f64 / k as f64;
            push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), 0.0]);
        }
    }
    if !closed {
        let last = points[points.len() - 1];
        push([last[0], last[1], 0.0]);
    }
}

/// Lattice cells of spacing dx in lo..hi, axis by axis (no underflow of
/// dx^n for a tiny dx: the count overflows to infinity instead).
pub(super) fn cells(n: usize, lo: &[f64], hi: &[f64], dx: f64) -> f64 {
    (0..n).map(|a| (hi[a] - lo[a]) / dx).product()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_even_odd() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(in_polygon(&[0.5, 0.5, 0.0], &sq));
        assert!(!in_polygon(&[1.5, 0.5, 0.0], &sq));
        let tri = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]];
        assert!(in_polygon(&[0.4, 0.4, 0.0], &tri));
        assert!(!in_polygon(&[1.5, 1.5, 0.0], &tri));
    }
}
