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

/// Particle layers across `thickness` at spacing `dx` (at least one).
pub(super) fn layers(thickness: f64, dx: f64) -> u32 {
    ((thickness / dx + 0.5 - 1e-6).floor() as u32).max(1)
}

/// A static box thinner than the kernel's reach along an axis: water can
/// pass it, or find too few particles behind its face to be held. A warning,
/// not a refusal: a thin plate the water only brushes may be meant.
pub(super) fn thin(case: &Case, field: &str, lo: &[f64], hi: &[f64]) -> Option<String> {
    let needed = case.tank_layers(None);
    let (axis, thickness) = (0..case.dim).map(|a| (a, hi[a] - lo[a])).min_by(|a, b| a.1.total_cmp(&b.1))?;
    let have = layers(thickness, case.dx);
    (have < needed).then(|| {
        format!(
            "`{field}` is {thickness:.4} m thick along {}, {have} particle layer(s) at dx = {}: water may pass a \
             wall thinner than the kernel's reach (2h = {:.4} m); make `{field}.hi[{axis}] - lo[{axis}]` at least \
             {:.4} m ({needed} layers) or refine dx",
            ["x", "y", "z"][axis],
            case.dx,
            2.0 * case.h(),
            needed as f64 * case.dx
        )
    })
}

#[cfg(test)]
mod tests {
    use crate::case::Case;

    /// A 2D tank with a plate 0.04 m thick along x standing in the water.
    fn plate(dx: f64, scheme: &str) -> Case {
        let text = format!(
            "dim = 2\ndx = {dx}\n[domain]\nlo = [-0.2, -0.2]\nhi = [1.2, 0.8]\n[physics]\nrho0 = 1000.0\nnu = 1e-6\n\
             gravity = [0.0, -9.81]\n[scheme]\ntype = \"{scheme}\"\n[time]\nend = 1.0\n\
             [[fluid]]\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\n\
             [[wall]]\ntype = \"tank\"\nlo = [0.0, 0.0]\nhi = [1.0, 0.6]\n\
             [[wall]]\ntype = \"box\"\nlo = [0.5, 0.0]\nhi = [0.54, 0.3]\n"
        );
        crate::case::parse::<Case>(&text, &[]).unwrap()
    }

    /// Two layers at dx = 0.02 are warned of, naming the key and the
    /// thickness that holds; four at dx = 0.01 pass, as does VMS.
    #[test]
    fn a_box_thinner_than_the_kernel_is_warned_of() {
        let warned = plate(0.02, "wcsph").thin_walls();
        assert_eq!(warned.len(), 1, "{warned:?}");
        let w = &warned[0];
        assert!(w.contains("`wall[1]`") && w.contains("along x") && w.contains("hi[0] - lo[0]"), "{w}");
        assert!(w.contains("2 particle layer(s)") && w.contains("0.0600 m (3 layers)"), "{w}");
        assert!(plate(0.01, "wcsph").thin_walls().is_empty());
        assert!(plate(0.02, "vms").thin_walls().is_empty());
    }
}
