//! The `[[wall]]` kinds, one file each with its checks, its particle
//! estimate and its build: `boxes` (and the piston's box), `tank`,
//! `polygon`, `line`, `terrain`, `stl`, `piston` (the drive). This file
//! dispatches on the kind and holds what the builds share.
mod boxes;
mod line;
mod piston;
mod polygon;
mod stl;
mod tank;
mod terrain;

pub use piston::Drive;

use std::ops::Range;

use anyhow::{bail, Result};

use super::{Case, Scheme, Wall};
use crate::particles::{HostParticles, Kind};

/// Membership test of a region.
pub(super) type Region<'a> = Box<dyn Fn(&[f64; 3]) -> bool + 'a>;

/// Ground height under a point (NaN: no data).
pub(super) type Height<'a> = Box<dyn Fn(&[f64; 3]) -> f64 + 'a>;

/// The walls' particles and what the fluid blocks are filled against.
pub(super) struct WallParticles<'a> {
    pub host: HostParticles,
    /// Each piston's particle ids, in wall order.
    pub pistons: Vec<Range<u32>>,
    /// Solid walls (by wall index): fluid inside one is an overlap.
    pub solid: Vec<(usize, Region<'a>)>,
    /// Terrains (by wall index): fluid fills down to their height.
    pub ground: Vec<(usize, Height<'a>)>,
    /// Line, polygon and STL walls clip the fluid instead: true where a
    /// fluid point is kept.
    pub clear: Vec<Region<'a>>,
    rho0: f32,
    mass: f32,
}

impl WallParticles<'_> {
    fn push(&mut self, p: [f64; 3]) {
        self.host.push(p, [0.0; 3], self.rho0, self.mass, Kind::Wall);
    }
}

impl Case {
    /// Every wall's particles, in wall order.
    pub(super) fn build_walls(&self) -> Result<WallParticles<'_>> {
        let rho0 = self.physics.rho0;
        let mut out = WallParticles {
            host: HostParticles::default(),
            pistons: Vec::new(),
            solid: Vec::new(),
            ground: Vec::new(),
            clear: Vec::new(),
            rho0: rho0 as f32,
            mass: (rho0 * self.dx.powi(self.dim as i32)) as f32,
        };
        for (k, w) in self.wall.iter().enumerate() {
            w.build(self, k, &mut out)?;
        }
        Ok(out)
    }

    /// Warnings for static boxes thinner than the kernel's reach (VMS's
    /// Dirichlet walls hold the water with one layer).
    pub fn thin_walls(&self) -> Vec<String> {
        if matches!(self.scheme, Scheme::Vms(_)) {
            return Vec::new();
        }
        self.wall
            .iter()
            .enumerate()
            .filter_map(|(k, w)| match w {
                Wall::Box { lo, hi } => boxes::thin(self, &format!("wall[{k}]"), lo, hi),
                _ => None,
            })
            .collect()
    }
}

impl Wall {
    /// What serde cannot check; messages name `field` and the fix.
    pub(super) fn check(&self, case: &Case, field: &str) -> Result<()> {
        let vms = matches!(case.scheme, Scheme::Vms(_));
        match self {
            Wall::Line { .. } if !vms => bail!(
                "`{field}` is a line wall (one particle layer), which only the VMS scheme's Dirichlet walls \
                 support: use `scheme.type = \"vms\"`, or a polygon or tank wall"
            ),
            Wall::Piston { .. } if vms => bail!(
                "`{field}`: the VMS scheme holds walls at rest (Dirichlet v = 0); moving pistons need \
                 `scheme.type = \"wcsph\"` or `\"isph\"`"
            ),
            _ => {}
        }
        match self {
            Wall::Box { lo, hi } => boxes::check(case, field, lo, hi),
            Wall::Piston { lo, hi, .. } => {
                boxes::check(case, field, lo, hi)?;
                piston::check(case, field, self)
            }
            Wall::Tank { lo, hi, layers, open_top } => tank::check(case, field, lo, hi, *layers, *open_top),
            Wall::Stl { path, layers } => stl::check(case, field, path, *layers),
            Wall::Polygon { points } => polygon::check(case, field, points),
            Wall::Line { points, closed } => line::check(case, field, points, *closed),
            Wall::Terrain { .. } => terrain::check(case, field, &self.terrain().expect("a terrain wall")),
        }
    }

    fn terrain(&self) -> Option<terrain::Spec<'_>> {
        match self {
            Wall::Terrain { profile, grid, layers, values, offset, top, sides, side_top } => Some(terrain::Spec {
                profile: profile.as_deref(),
                grid: grid.as_deref(),
                layers: *layers,
                values: values.unwrap_or_default(),
                offset: *offset,
                top: *top,
                sides,
                side_top: *side_top,
            }),
            _ => None,
        }
    }

    /// Upper estimate of the wall's particles at spacing dx, before
    /// building it.
    pub(super) fn estimate(&self, case: &Case, dx: f64) -> f64 {
        match self {
            Wall::Box { lo, hi } | Wall::Piston { lo, hi, .. } => boxes::estimate(case, lo, hi, dx),
            Wall::Tank { lo, hi, layers, open_top } => tank::estimate(case, lo, hi, *layers, *open_top, dx),
            Wall::Terrain { .. } => terrain::estimate(case, &self.terrain().expect("a terrain wall"), dx),
            Wall::Line { points, closed } => line::estimate(points, *closed, dx),
            Wall::Stl { path, .. } => stl::estimate(path, dx),
            Wall::Polygon { points } => polygon::estimate(points, dx),
        }
    }

    /// Adds wall `index`'s particles to `out`.
    fn build<'a>(&'a self, case: &'a Case, index: usize, out: &mut WallParticles<'a>) -> Result<()> {
        match self {
            Wall::Box { lo, hi } => boxes::build(case, lo, hi, index, out),
            Wall::Piston { lo, hi, .. } => {
                let first = out.host.len() as u32;
                boxes::build(case, lo, hi, index, out);
                out.pistons.push(first..out.host.len() as u32);
            }
            Wall::Tank { lo, hi, layers, open_top } => tank::build(case, lo, hi, *layers, *open_top, index, out),
            Wall::Line { points, closed } => line::build(case, points, *closed, out),
            Wall::Stl { path, layers } => stl::build(case, path, *layers, out)?,
            Wall::Polygon { points } => polygon::build(case, points, out),
            Wall::Terrain { .. } => terrain::build(case, &self.terrain().expect("a terrain wall"), index, out)?,
        }
        Ok(())
    }
}
