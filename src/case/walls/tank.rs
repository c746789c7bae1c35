//! `type = "tank"`: walls `layers` thick around an inner box, open at the
//! top unless `open_top = false`.
use anyhow::{ensure, Result};

use super::WallParticles;
use crate::case::checks::check_box;
use crate::case::shapes::{cells, in_box, lattice};
use crate::case::{Aabb, Case};

/// The outer box of a tank's wall band at spacing dx.
fn outer(case: &Case, lo: &[f64], hi: &[f64], layers: Option<u32>, open_top: bool, dx: f64) -> (Vec<f64>, Vec<f64>) {
    let n = case.dim;
    let band = case.tank_layers(layers) as f64 * dx;
    let mut olo = lo.to_vec();
    let mut ohi = hi.to_vec();
    for a in 0..n {
        olo[a] -= band;
        if a + 1 < n || !open_top {
            ohi[a] += band;
        }
    }
    (olo, ohi)
}

pub(super) fn check(
    case: &Case,
    field: &str,
    lo: &[f64],
    hi: &[f64],
    layers: Option<u32>,
    open_top: bool,
) -> Result<()> {
    check_box(field, &Aabb { lo: lo.to_vec(), hi: hi.to_vec() }, case.dim)?;
    ensure!(layers.is_none_or(|l| l > 0), "`{field}.layers` must be at least 1");
    let band = case.tank_layers(layers) as f64 * case.dx;
    let (olo, ohi) = outer(case, lo, hi, layers, open_top, case.dx);
    case.inside_domain(&format!("{field} (with its {band} m of wall layers)"), &olo, &ohi)
}

pub(super) fn estimate(case: &Case, lo: &[f64], hi: &[f64], layers: Option<u32>, open_top: bool, dx: f64) -> f64 {
    let (olo, ohi) = outer(case, lo, hi, layers, open_top, dx);
    cells(case.dim, &olo, &ohi, dx) - cells(case.dim, lo, hi, dx)
}

pub(super) fn build<'a>(
    case: &Case,
    lo: &'a [f64],
    hi: &'a [f64],
    layers: Option<u32>,
    open_top: bool,
    index: usize,
    out: &mut WallParticles<'a>,
) {
    let n = case.dim;
    let (olo, ohi) = outer(case, lo, hi, layers, open_top, case.dx);
    lattice(n, &olo, &ohi, case.dx, |p| {
        if !in_box(n, &p, lo, hi) {
            out.push(p)
        }
    });
    out.solid.push((index, Box::new(move |p| in_box(n, p, &olo, &ohi) && !in_box(n, p, lo, hi))));
}
