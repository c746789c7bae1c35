//! `type = "stl"` (3D): a solid from an STL mesh, `layers` thick inside its
//! surface; fluid blocks stay dx/2 clear of it.
use std::path::Path;

use anyhow::{ensure, Context as _, Result};

use super::WallParticles;
use crate::case::shapes::{cells, lattice};
use crate::case::stl::Mesh;
use crate::case::Case;

pub(super) fn check(case: &Case, field: &str, path: &Path, layers: Option<u32>) -> Result<()> {
    ensure!(case.dim == 3, "`{field}`: STL walls are 3D; use `polygon` or `line` walls in 2D");
    ensure!(layers.is_none_or(|l| l > 0), "`{field}.layers` must be at least 1");
    let mesh = Mesh::load(path).with_context(|| format!("`{field}.path`"))?;
    case.inside_domain(&format!("{field} ({})", path.display()), &mesh.lo, &mesh.hi)
}

pub(super) fn estimate(path: &Path, dx: f64) -> f64 {
    Mesh::load(path).map_or(0.0, |m| cells(3, &m.lo, &m.hi, dx))
}

pub(super) fn build(case: &Case, path: &Path, layers: Option<u32>, out: &mut WallParticles) -> Result<()> {
    let dx = case.dx;
    let mesh = Mesh::load(path)?;
    let depth = case.tank_layers(layers) as f64 * dx;
    lattice(case.dim, &mesh.lo, &mesh.hi, dx, |p| {
        if mesh.contains(p) && mesh.distance(p) < depth {
            out.push(p)
        }
    });
    out.clear.push(Box::new(move |p| !mesh.contains(*p) && mesh.distance(*p) >= 0.5 * dx * (1.0 - 1e-9)));
    Ok(())
}
