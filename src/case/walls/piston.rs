//! `type = "piston"`: a wave maker's box (built as `boxes`) and its drive:
//! Goring's solitary wave, a displacement series or an inflow boundary
//! (moved by `sph::piston`).
use std::path::Path;

use anyhow::{bail, ensure, Context as _, Result};

use crate::case::checks::positive;
use crate::case::drive::{Offshore, Series};
use crate::case::Case;

/// A piston's drive: exactly one of Goring's wave (`height`), a displacement
/// `series` or an `inflow` boundary's offshore series.
pub(super) fn check(
    case: &Case,
    field: &str,
    height: Option<f64>,
    depth: Option<f64>,
    series: Option<&Path>,
    inflow: Option<&Path>,
) -> Result<()> {
    if let Some(d) = depth {
        positive(&format!("{field}.depth"), d)?;
    }
    match (height, series, inflow) {
        (Some(height), None, None) => {
            positive(&format!("{field}.height"), height)?;
            let d = depth.unwrap_or_else(|| case.fluid_height());
            positive(&format!("{field}.depth"), d)?;
            ensure!(height / d <= 0.78, "`{field}`: H/d = {:.3} is past the highest solitary wave (0.78)", height / d);
        }
        (None, Some(path), None) => {
            Series::load(path).with_context(|| format!("`{field}.series`"))?;
        }
        (None, None, Some(path)) => {
            Offshore::load(path).with_context(|| format!("`{field}.inflow`"))?;
        }
        _ => bail!(
            "`{field}`: give the piston one of `height` (Goring's solitary wave), `series` (a file \
             of t X rows) or `inflow` (a file of t eta u rows)"
        ),
    }
    Ok(())
}
