//! `type = "piston"`: a wave maker's box (built as `boxes`) and its drive:
//! Goring's solitary wave, a displacement series or an inflow boundary
//! (moved by `sph::piston`).
use anyhow::{bail, ensure, Context as _, Result};

use crate::case::checks::positive;
use crate::case::drive::{Offshore, Series};
use crate::case::{Case, Wall};

/// What drives a piston, loaded from its files.
pub enum Drive {
    /// Goring's solitary wave of this height.
    Goring(f64),
    Series(Series),
    Inflow(Offshore),
}

impl Wall {
    /// A piston's drive (its series shifted by `start`); None for other walls.
    pub fn drive(&self) -> Option<Result<Drive>> {
        let Wall::Piston { height, series, values, inflow, start, .. } = self else { return None };
        let start = start.unwrap_or(0.0);
        Some(match (height, series, inflow) {
            (Some(h), None, None) => Ok(Drive::Goring(*h)),
            (None, Some(path), None) => match values {
                Some(v) => Series::load(path, *v).map(|s| Drive::Series(s.starting_at(start))),
                None => Err(anyhow::anyhow!(
                    "say what `series` holds: `values = \"displacement\"` (t X rows, the paddle's position in m) \
                     or `values = \"velocity\"` (t U rows, m/s); a record of the water level η(t) is an `inflow` \
                     series instead"
                )),
            },
            (None, None, Some(path)) => Offshore::load(path).map(|o| Drive::Inflow(o.starting_at(start))),
            _ => Err(anyhow::anyhow!(
                "give the piston one of `height` (Goring's solitary wave), `series` (a file of t X or t U rows) or \
                 `inflow` (a file of t eta u or t eta rows)"
            )),
        })
    }
}

/// A paddle thinner than the kernel's reach lets water through it (and its
/// wall pressure has too few particles behind the face to hold the water).
fn thick_enough(case: &Case, field: &str, thickness: f64) -> Result<()> {
    let layers = super::boxes::layers(thickness, case.dx);
    let needed = case.tank_layers(None);
    ensure!(
        layers >= needed,
        "`{field}`: the paddle is {thickness:.4} m thick along x, {layers} particle layer(s) at dx = {}, and water \
         passes walls thinner than the kernel's reach (2h = {:.4} m): make `{field}.hi[0] - lo[0]` at least {:.4} m \
         ({needed} layers) or refine dx",
        case.dx,
        2.0 * case.h(),
        needed as f64 * case.dx
    );
    Ok(())
}

/// A piston's drive: exactly one of Goring's wave (`height`), a displacement
/// or velocity `series` or an `inflow` boundary's offshore series.
pub(super) fn check(case: &Case, field: &str, wall: &Wall) -> Result<()> {
    let Wall::Piston { lo, hi, height, depth, series, values, inflow, start } = wall else {
        bail!("`{field}` is not a piston")
    };
    thick_enough(case, field, hi[0] - lo[0])?;
    if let Some(d) = depth {
        positive(&format!("{field}.depth"), *d)?;
    }
    ensure!(values.is_none() || series.is_some(), "`{field}.values` says what a `series` holds; this piston has none");
    if let Some(s) = start {
        ensure!(s.is_finite(), "`{field}.start` must be a finite time (s)");
        ensure!(series.is_some() || inflow.is_some(), "`{field}.start` shifts a `series` or `inflow` file");
    }
    let drive = wall.drive().expect("a piston").with_context(|| match (height, series, inflow) {
        (None, Some(_), None) => format!("`{field}.series`"),
        (None, None, Some(_)) => format!("`{field}.inflow`"),
        _ => format!("`{field}`"),
    })?;
    if let Drive::Goring(height) = drive {
        positive(&format!("{field}.height"), height)?;
        let d = depth.unwrap_or_else(|| case.fluid_height());
        positive(&format!("{field}.depth"), d)?;
        ensure!(height / d <= 0.78, "`{field}`: H/d = {:.3} is past the highest solitary wave (0.78)", height / d);
    }
    Ok(())
}
