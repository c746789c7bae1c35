//! `type = "terrain"`: ground `layers` thick below a surface, a 2D
//! `profile` or a 3D ESRI ASCII `grid` (the surfaces are `case::terrain`'s),
//! left out under ground above `top`; vertical side walls on chosen domain
//! faces, standing on it. Fluid blocks fill down to it.
use std::path::Path;

use anyhow::{bail, ensure, Context as _, Result};

use super::{Height, WallParticles};
use crate::case::shapes::{cells, in_box, lattice};
use crate::case::terrain::{Ground, Values};
use crate::case::Case;

/// A terrain wall's settings.
pub(super) struct Spec<'a> {
    pub profile: Option<&'a [[f64; 2]]>,
    pub grid: Option<&'a Path>,
    pub layers: Option<u32>,
    pub values: Values,
    pub offset: f64,
    pub top: Option<f64>,
    pub sides: &'a [String],
    pub side_top: Option<f64>,
}

impl Spec<'_> {
    fn ground(&self) -> Result<Ground> {
        Ground::load(self.profile, self.grid, self.values, self.offset)
    }

    /// The chosen faces as (axis, upper face?).
    fn faces(&self) -> Vec<(usize, bool)> {
        self.sides.iter().filter_map(|s| face(s)).collect()
    }
}

/// A side name's face: "-x" is (0, false), "+y" (1, true).
fn face(side: &str) -> Option<(usize, bool)> {
    let axis = match side.get(1..) {
        Some("x") => 0,
        Some("y") => 1,
        _ => return None,
    };
    match side.get(..1) {
        Some("-") => Some((axis, false)),
        Some("+") => Some((axis, true)),
        _ => None,
    }
}

pub(super) fn check(case: &Case, field: &str, spec: &Spec) -> Result<()> {
    ensure!(spec.layers.is_none_or(|l| l > 0), "`{field}.layers` must be at least 1");
    ensure!(spec.offset.is_finite(), "`{field}.offset` must be a finite height (m)");
    for (key, z) in [("top", spec.top), ("side_top", spec.side_top)] {
        ensure!(z.is_none_or(f64::is_finite), "`{field}.{key}` must be a finite elevation (m)");
    }
    for side in spec.sides {
        let known = face(side).is_some_and(|(axis, _)| axis + 1 < case.dim);
        let faces = if case.dim == 2 { "\"-x\" or \"+x\"" } else { "\"-x\", \"+x\", \"-y\" or \"+y\"" };
        ensure!(known, "`{field}.sides`: {side:?} is not a side face of the domain: use {faces}");
    }
    ensure!(
        spec.side_top.is_none() || !spec.sides.is_empty(),
        "`{field}.side_top` is the height of side walls; give `sides` too"
    );
    if let Some(top) = spec.top {
        let v = case.dim - 1;
        if let Some((k, b)) = case.fluid.iter().enumerate().find(|(_, b)| b.hi[v] > top) {
            bail!(
                "`{field}.top` = {top} m lies below `fluid[{k}]`'s surface ({} m): the ground under water must \
                 have its wall layers; raise `top` above the highest the water reaches",
                b.hi[v]
            );
        }
    }
    match (spec.profile, spec.grid) {
        (Some(points), None) => {
            ensure!(case.dim == 2, "`{field}.profile` is a 2D ground line; in 3D give a `grid` (.asc)");
            ensure!(points.len() >= 2, "`{field}.profile` needs at least 2 points");
            if let Some(k) = points.windows(2).position(|w| w[1][0] <= w[0][0] || w[1][0].is_nan()) {
                bail!("`{field}.profile`: x must increase from point to point (points {k} and {})", k + 1);
            }
            for (k, p) in points.iter().enumerate() {
                ensure!(p[0].is_finite(), "`{field}.profile`: point {k} has x = {}", p[0]);
                let z = spec.values.elevation(p[1], spec.offset);
                check_height(case, &format!("`{field}.profile` point {k}"), z)?;
            }
        }
        (None, Some(path)) => {
            ensure!(case.dim == 3, "`{field}.grid` is a 3D terrain; in 2D give a `profile`");
            let Ground::Grid(dem) = spec.ground().with_context(|| format!("`{field}.grid`"))? else {
                unreachable!("a grid's ground")
            };
            for (k, z) in dem.z.iter().enumerate().filter(|(_, z)| !z.is_nan()) {
                let (row, col) = (k / dem.ncols, k % dem.ncols);
                check_height(
                    case,
                    &format!("`{field}.grid` ({}) row {row} from the south, column {col}", path.display()),
                    *z,
                )?;
            }
        }
        _ => bail!("`{field}` needs exactly one of `profile` (2D) or `grid` (3D, an .asc file)"),
    }
    Ok(())
}

/// A ground height finite and within one domain height of the domain's
/// vertical extent (what a wrong unit or NODATA value is not).
fn check_height(case: &Case, what: &str, z: f64) -> Result<()> {
    let v = case.dim - 1;
    let (lo, hi) = (case.domain.lo[v], case.domain.hi[v]);
    let span = hi - lo;
    let shown = if z.abs() < 1e6 { format!("{z}") } else { format!("{z:e}") };
    ensure!(
        z.is_finite() && z >= lo - span && z <= hi + span,
        "{what}: height {shown} m lies far outside the domain's vertical extent {lo}..{hi} m: check its units \
         and the NODATA value"
    );
    Ok(())
}

/// The band under the whole domain, up to 3x deeper on steep slopes, and
/// side walls as high as the domain.
pub(super) fn estimate(case: &Case, spec: &Spec, dx: f64) -> f64 {
    let d = &case.domain;
    let layers = case.tank_layers(spec.layers) as f64;
    let band = 3.0 * layers * cells(case.dim - 1, &d.lo, &d.hi, dx);
    let sides: f64 = spec
        .faces()
        .iter()
        .map(|&(a, _)| layers * cells(case.dim, &d.lo, &d.hi, dx) / ((d.hi[a] - d.lo[a]) / dx).max(1.0))
        .sum();
    band + sides
}

/// Columns follow the ground: dx apart straight down from dx/2 under it, so
/// the water above sits one spacing off every wall particle (a lattice cut
/// by a slope leaves gaps the water settles into). The band is `layers`
/// thick across the ground, not just downwards: on a slope s that is
/// sqrt(1 + s^2) times deeper, or steep banks would be too thin for the
/// kernel's support.
pub(super) fn build(case: &Case, spec: &Spec, index: usize, out: &mut WallParticles) -> Result<()> {
    let ground = spec.ground()?;
    let height: Height = Box::new(move |p| ground.height(&p[..2]));
    let layers = spec.layers;
    let thick = case.tank_layers(layers) as f64 * case.dx;
    let faces = spec.faces();
    // Within the side walls' thickness of a chosen face.
    let beside = {
        let (lo, hi, faces) = (case.domain.lo.clone(), case.domain.hi.clone(), faces.clone());
        move |p: &[f64; 3]| faces.iter().any(|&(a, up)| if up { p[a] > hi[a] - thick } else { p[a] < lo[a] + thick })
    };
    let side_top = spec.side_top.unwrap_or(case.domain.hi[case.dim - 1]);
    let (n, dx) = (case.dim, case.dx);
    let v = n - 1;
    let depth = case.tank_layers(layers) as f64 * dx;
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    let mut floor = hi.clone();
    floor[v] = lo[v] + dx;
    let mut cut = None;
    lattice(n, lo, &floor, dx, |mut p| {
        let z = height(&p);
        if z.is_nan() || spec.top.is_some_and(|top| z > top) && !beside(&p) {
            return;
        }
        // A side wall's column: from dx/2 over the ground to its top.
        if beside(&p) {
            let mut q = p;
            let mut k = 0.0;
            while z + (k + 0.5) * dx < side_top.min(hi[v]) {
                q[v] = z + (k + 0.5) * dx;
                out.push(q);
                k += 1.0;
            }
        }
        let mut slope2 = 0.0;
        for a in 0..v {
            let (mut lo, mut hi) = (p, p);
            lo[a] -= 0.5 * dx;
            hi[a] += 0.5 * dx;
            slope2 += ((height(&hi) - height(&lo)) / dx).powi(2);
        }
        let count = (depth * (1.0 + slope2).sqrt() / dx - 1e-9).ceil() as usize;
        for k in 0..count {
            p[v] = z - (k as f64 + 0.5) * dx;
            // The domain's lattice may end on its upper faces.
            if in_box(n, &p, lo, hi) {
                out.push(p)
            } else if p[v] <= lo[v] {
                cut.get_or_insert(p[v]);
            }
        }
    });
    // Water leaks through a band thinner than the kernel support.
    if let Some(z) = cut {
        bail!(
            "the domain's lower face (domain.lo[{v}] = {}) cuts the wall layers under `wall[{index}]`'s \
             terrain (a layer at {z:.4} m): lower domain.lo[{v}] below {:.4}",
            lo[v],
            z - 0.5 * dx
        );
    }
    out.ground.push((index, height));
    if !faces.is_empty() {
        // Water a spacing off the side walls' particles.
        let (lo, hi) = (case.domain.lo.clone(), case.domain.hi.clone());
        let clear = thick + 0.5 * dx * (1.0 - 1e-9);
        out.clear.push(Box::new(move |p| {
            faces.iter().all(|&(a, up)| if up { p[a] <= hi[a] - clear } else { p[a] >= lo[a] + clear })
        }));
    }
    Ok(())
}
