//! `type = "polygon"` (2D): a filled polygon of wall particles; fluid
//! blocks fill around it (a vessel's outline).
use anyhow::{ensure, Result};

use super::WallParticles;
use crate::case::shapes::{cells, lattice_within, on_or_in_polygon};
use crate::case::Case;

/// The polygon's bounding box.
fn bounds(points: &[[f64; 2]]) -> (Vec<f64>, Vec<f64>) {
    let (mut lo, mut hi) = (vec![f64::MAX; 2], vec![f64::MIN; 2]);
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

pub(super) fn check(case: &Case, field: &str, points: &[[f64; 2]]) -> Result<()> {
    ensure!(case.dim == 2, "`{field}`: polygons are 2D only; use boxes in 3D");
    ensure!(points.len() >= 3, "`{field}.points` needs at least 3 vertices");
    let (lo, hi) = bounds(points);
    case.inside_domain(field, &lo, &hi)
}

pub(super) fn estimate(points: &[[f64; 2]], dx: f64) -> f64 {
    let (lo, hi) = bounds(points);
    cells(2, &lo, &hi, dx)
}

pub(super) fn build<'a>(case: &Case, points: &'a [[f64; 2]], out: &mut WallParticles<'a>) {
    let dx = case.dx;
    let (lo, hi) = bounds(points);
    lattice_within(case.dim, &case.domain.lo, &case.domain.hi, dx, (&lo, &hi), |p| {
        if on_or_in_polygon(&p, points, dx) {
            out.push(p)
        }
    });
    out.clear.push(Box::new(move |p| !on_or_in_polygon(p, points, dx)));
}
