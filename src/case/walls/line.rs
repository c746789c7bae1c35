//! `type = "line"` (2D, VMS): one layer of wall particles along a polyline,
//! at most dx apart, closed unless `closed = false`. Fluid blocks stay dx/2
//! clear of it and, when closed, inside it.
use anyhow::{ensure, Result};

use super::WallParticles;
use crate::case::shapes::{dist, in_polygon, line_points, segment_distance, segments};
use crate::case::Case;

pub(super) fn check(case: &Case, field: &str, points: &[[f64; 2]], closed: bool) -> Result<()> {
    ensure!(case.dim == 2, "`{field}`: line walls are 2D only");
    let least = if closed { 3 } else { 2 };
    ensure!(points.len() >= least, "`{field}.points` needs at least {least} points");
    for (k, w) in points.windows(2).enumerate() {
        ensure!(w[0] != w[1], "`{field}.points`: points {k} and {} coincide", k + 1);
    }
    for p in points {
        case.inside_domain(field, &p[..], &p[..])?;
    }
    Ok(())
}

pub(super) fn estimate(points: &[[f64; 2]], closed: bool, dx: f64) -> f64 {
    let length: f64 = segments(points, closed).map(|(a, b)| dist(a, b)).sum();
    length / dx + points.len() as f64
}

pub(super) fn build<'a>(case: &Case, points: &'a [[f64; 2]], closed: bool, out: &mut WallParticles<'a>) {
    let dx = case.dx;
    line_points(points, closed, dx, |p| out.push(p));
    out.clear.push(Box::new(move |p| {
        segments(points, closed).all(|(a, b)| segment_distance(p, a, b) >= 0.5 * dx * (1.0 - 1e-9))
            && (!closed || in_polygon(p, points))
    }));
}
