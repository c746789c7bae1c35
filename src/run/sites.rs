//! Where the probes sit in the particles a case built, reported at the
//! start (log and `summary.json`), so that a gauge that cannot read is known
//! before the run: point probes in the water, in the dry (no fluid
//! particle within the kernel support) or inside a wall (wall particles
//! fill at least `IN_WALL` of the kernel around it: deeper than a sensor
//! on a wall's face or in a corner, it reads nothing useful), and level
//! gauges over water or dry (no fluid particle within dx of their vertical
//! line: they read the ground until water comes), with the ground under
//! each (the surface of its nearest static wall column within dx, moving
//! walls left out: the gauge counts wall particles below it as ground).
//! Starting dry is normal for a gauge the flood reaches later (logged as
//! information); inside a wall is a warning.
use std::collections::HashMap;
use std::ops::Range;

use serde::Serialize;

use crate::case::{Case, Probe};
use crate::particles::{HostParticles, Kind};
use crate::sph::{wendland, Grounds};

/// A wall face fills half the kernel, a corner three quarters.
const IN_WALL: f64 = 0.9;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Place {
    Wet,
    Dry,
    InWall,
}

#[derive(Debug, Clone, Serialize)]
pub struct Site {
    pub probe: String,
    pub at: Vec<f64>,
    pub place: Place,
    /// Level gauges: the ground's surface under it, dx/2 over the centre of
    /// the top static wall particle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground: Option<f64>,
}

impl Site {
    /// The warning of a probe inside a wall.
    pub fn warning(&self) -> Option<String> {
        (self.place == Place::InWall).then(|| {
            format!(
                "probe `{}` at {:?} lies inside a wall: it reads no water there; move it into the fluid",
                self.probe, self.at
            )
        })
    }
}

/// Logs the probes that start dry (information) or inside a wall (warnings).
pub fn log(sites: &[Site]) {
    let dry: Vec<&str> = sites.iter().filter(|s| s.place == Place::Dry).map(|s| s.probe.as_str()).collect();
    if !dry.is_empty() {
        tracing::info!("probes starting dry (they read the ground, or nothing, until water comes): {}", dry.join(", "));
    }
    for line in sites.iter().filter_map(Site::warning) {
        tracing::warn!("{line}");
    }
}

/// The level gauges' grounds among `sites`.
pub fn grounds(sites: &[Site]) -> Grounds {
    sites.iter().filter_map(|s| Some((s.probe.clone(), s.ground?))).collect()
}

/// The sites of the case's point probes and level gauges (transects
/// expanded) among `host`, whose particles with ids in `moving` are moving
/// walls.
pub fn sites(case: &Case, host: &HostParticles, moving: &[Range<u32>]) -> Vec<Site> {
    let (n, h, dx) = (case.dim, case.h(), case.dx);
    let v = n - 1;
    let mut points = Vec::new();
    let mut columns = Vec::new();
    for p in case.probe.iter().flat_map(|p| p.expand()) {
        match p {
            Probe::Pressure { name, at } | Probe::Velocity { name, at, .. } => points.push((name, at)),
            Probe::Level { name, at, .. } => columns.push((name, at)),
            _ => {}
        }
    }
    // Per point: the wall volume fraction and whether fluid is within 2h;
    // per column: whether fluid is within dx of its vertical line.
    let mut wall = vec![0.0; points.len()];
    let mut wet = vec![false; points.len()];
    let mut wet_column = vec![false; columns.len()];
    // Per column: the horizontal distance and height of its nearest static
    // wall column's top particle.
    let mut ground: Vec<Option<(f64, f64)>> = vec![None; columns.len()];
    let cell = |x: &[f64], axes: usize, edge: f64| -> [i64; 3] {
        std::array::from_fn(|a| if a < axes { (x[a] / edge).floor() as i64 } else { 0 })
    };
    let by_cell = |sites: &[(String, Vec<f64>)], axes: usize, edge: f64| {
        let mut map: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (k, (_, at)) in sites.iter().enumerate() {
            map.entry(cell(at, axes, edge)).or_default().push(k);
        }
        map
    };
    let (point_cells, column_cells) = (by_cell(&points, n, 2.0 * h), by_cell(&columns, v, dx));
    let rest = case.physics.rho0;
    for j in 0..host.len() {
        let (q, fluid) = (&host.pos[j], host.kind[j] == Kind::Fluid as u32);
        let near = |map: &HashMap<[i64; 3], Vec<usize>>, axes: usize, edge: f64| {
            let c = cell(q, axes, edge);
            let reach = if axes == 3 {
                27
            } else if axes == 2 {
                9
            } else {
                3
            };
            (0..reach)
                .filter_map(move |o| {
                    let off = [o % 3 - 1, o / 3 % 3 - 1, o / 9 - 1];
                    let k: [i64; 3] = std::array::from_fn(|a| if a < axes { c[a] + off[a] as i64 } else { 0 });
                    map.get(&k)
                })
                .flatten()
                .copied()
                .collect::<Vec<usize>>()
        };
        for k in near(&point_cells, n, 2.0 * h) {
            let r = (0..n).map(|a| (q[a] - points[k].1[a]).powi(2)).sum::<f64>().sqrt();
            if fluid {
                wet[k] |= r < 2.0 * h;
            } else if host.kind[j] == Kind::Wall as u32 {
                wall[k] += wendland(case.dimension(), r, h) * host.mass[j] as f64 / rest;
            }
        }
        let static_wall = host.kind[j] == Kind::Wall as u32 && !moving.iter().any(|m| m.contains(&host.id[j]));
        if fluid || static_wall {
            for k in near(&column_cells, v, dx) {
                let r = (0..v).map(|a| (q[a] - columns[k].1[a]).powi(2)).sum::<f64>().sqrt();
                if fluid {
                    wet_column[k] |= r < dx;
                } else if r < dx {
                    ground[k] = Some(nearer_top(ground[k], (r, q[v]), dx));
                }
            }
        }
    }
    let point_sites = points.into_iter().enumerate().map(|(k, (probe, at))| {
        let place = if wall[k] >= IN_WALL {
            Place::InWall
        } else if wet[k] {
            Place::Wet
        } else {
            Place::Dry
        };
        Site { probe, at, place, ground: None }
    });
    let column_sites = columns.into_iter().enumerate().map(|(k, (probe, at))| Site {
        probe,
        at,
        place: if wet_column[k] { Place::Wet } else { Place::Dry },
        ground: ground[k].map(|(_, z)| z + 0.5 * dx),
    });
    point_sites.chain(column_sites).collect()
}

/// Of a column's (distance, height) and a wall particle's, the nearer
/// column's, the higher particle of one column (distances within dx/100).
fn nearer_top(have: Option<(f64, f64)>, new: (f64, f64), dx: f64) -> (f64, f64) {
    match have {
        Some(h) if h.0 < new.0 - 0.01 * dx => h,
        Some(h) if h.0 <= new.0 + 0.01 * dx => (h.0.min(new.0), h.1.max(new.1)),
        _ => new,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Water 0.2 m deep on x < 0.5 beside a wall box on 0.6..0.8: probes in
    /// the water, over it, in the box; gauges over the water, the dry
    /// floor and the box.
    #[test]
    fn probes_are_placed_wet_dry_or_in_a_wall() {
        let text = "dim = 2\ndx = 0.02\n[domain]\nlo = [-0.1, -0.1]\nhi = [1.0, 0.6]\n[physics]\nrho0 = 1000.0\n\
                    nu = 1e-6\ngravity = [0.0, -9.81]\n[scheme]\ntype = \"wcsph\"\n[time]\nend = 1.0\n\
                    [[fluid]]\nlo = [0.0, 0.0]\nhi = [0.5, 0.2]\n\
                    [[wall]]\ntype = \"box\"\nlo = [0.6, 0.0]\nhi = [0.8, 0.4]\n\
                    [[probe]]\ntype = \"pressure\"\nname = \"deep\"\nat = [0.25, 0.1]\n\
                    [[probe]]\ntype = \"pressure\"\nname = \"air\"\nat = [0.25, 0.4]\n\
                    [[probe]]\ntype = \"pressure\"\nname = \"box\"\nat = [0.7, 0.2]\n\
                    [[probe]]\ntype = \"levels\"\nname = \"h\"\nlo = [0.1]\nhi = [0.9]\ncount = 3\n\
                    [[probe]]\ntype = \"level\"\nname = \"over_box\"\nat = [0.7]\n";
        let case = crate::case::parse::<Case>(text, &[]).unwrap();
        let host = crate::case::build_particles(&case, u64::MAX, 0).unwrap();
        let placed: Vec<(String, Place)> = sites(&case, &host, &[]).into_iter().map(|s| (s.probe, s.place)).collect();
        let want = [
            ("deep", Place::Wet),
            ("air", Place::Dry),
            ("box", Place::InWall),
            ("h@0.1000", Place::Wet),
            ("h@0.5000", Place::Wet),
            ("h@0.9000", Place::Dry),
            ("over_box", Place::Dry),
        ];
        assert_eq!(placed, want.map(|(n, p)| (n.to_string(), p)).to_vec());
        let s = sites(&case, &host, &[]);
        // A gauge's ground: the box's top; none
        // where no wall is under a gauge (this case has no floor).
        assert!((s[6].ground.unwrap() - 0.4).abs() < 1e-9, "{:?}", s[6]);
        assert!(s[..6].iter().all(|p| p.ground.is_none()));
        assert_eq!(grounds(&s).keys().collect::<Vec<_>>(), ["over_box"]);
        assert!(s[1].warning().is_none());
        assert!(s[2].warning().unwrap().contains("probe `box` at [0.7, 0.2] lies inside a wall"));
        assert!(s[0].warning().is_none());
    }
}
