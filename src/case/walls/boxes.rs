//! `type = "box"`: a filled box of wall particles (a piston's paddle too).
use anyhow::Result;

use super::WallParticles;
use crate::case::checks::check_box;
use crate::case::shapes::{cells, in_box, lattice};
use crate::case::{Aabb, Case};

pub(super) fn check(case: &Case, field: &str, lo: &[f64], hi: &[f64]) -> Result<()> {
    check_box(field, &Aabb { lo: lo.to_vec(), hi: hi.to_vec() }, case.dim)?;
    case.inside_domain(field, lo, hi)
}

pub(super) fn estimate(case: &Case, lo: &[f64], hi: &[f64], dx: f64) -> f64 {
    cells(case.dim, lo, hi, dx)
}

pub(super) fn build<'a>(case: &Case, lo: &'a [f64], hi: &'a [f64], index: usize, out: &mut WallParticles<'a>) {
    let n = case.dim;
    lattice(n, lo, hi, case.dx, |p| out.push(p));
    out.solid.push((index, Box::new(move |p| in_box(n, p, lo, hi))));
}
