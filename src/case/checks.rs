//! What a case must satisfy beyond what serde checks: each part of the case
//! checks itself; messages name the field (with its index in a list) and
//! the fix.
use anyhow::{bail, ensure, Result};

use super::schema::*;

impl Case {
    /// Checks everything serde cannot; messages name the field and the fix.
    pub fn validate(&self) -> Result<()> {
        self.check_setting()?;
        match &self.scheme {
            Scheme::Wcsph(w) => w.validate()?,
            Scheme::Isph(i) => i.validate()?,
            Scheme::Vms(v) => v.validate()?,
        }
        ensure!(!self.fluid.is_empty(), "no `[[fluid]]` block: add at least one box of fluid");
        for (k, b) in self.fluid.iter().enumerate() {
            b.check(self, &format!("fluid[{k}]"))?;
            if let Some(j) = (0..k).find(|&j| self.fluid[j].overlaps(b, self.dim)) {
                bail!(
                    "`fluid[{j}]` and `fluid[{k}]` overlap: their particles would sit on top of each other; \
                     make the boxes meet face to face"
                );
            }
        }
        for (k, wall) in self.wall.iter().enumerate() {
            wall.check(self, &format!("wall[{k}]"))?;
        }
        self.output.check(self)?;
        self.check_validation()?;
        let mut names = std::collections::HashSet::new();
        for (k, p) in self.probe.iter().enumerate() {
            let field = format!("probe[{k}]");
            ensure!(!p.name().is_empty() && !p.name().contains(','), "`{field}.name` must be non-empty without commas");
            for one in p.expand() {
                ensure!(
                    names.insert(one.name().to_string()),
                    "`{field}.name`: probe `{}` is defined twice",
                    one.name()
                );
            }
            p.check(&field, self.dim)?;
        }
        Ok(())
    }

    /// Dimension, spacing, physics, domain, time, damping zones, ranks.
    fn check_setting(&self) -> Result<()> {
        ensure!(self.dim == 2 || self.dim == 3, "`dim` must be 2 or 3, got {}", self.dim);
        let n = self.dim;
        positive("dx", self.dx)?;
        positive("h_ratio", self.h_ratio)?;
        positive("physics.rho0", self.physics.rho0)?;
        ensure!(self.physics.nu.is_finite() && self.physics.nu >= 0.0, "`physics.nu` must be zero or positive");
        check_vec("physics.gravity", &self.physics.gravity, n)?;
        if let Some(f) = &self.physics.wall_friction {
            ensure!(
                f.roughness.is_finite() && f.roughness >= 0.0,
                "`physics.wall_friction.roughness` is a length (ks, m): zero (smooth) or positive"
            );
            ensure!(
                !matches!(self.scheme, Scheme::Vms(_)),
                "`physics.wall_friction` is a wall function for the layered walls of `wcsph` and `isph`; the VMS \
                 scheme's walls are no-slip Dirichlet: remove it or change `scheme.type`"
            );
        }
        check_box("domain", &self.domain, n)?;
        positive("time.end", self.time.end)?;
        ensure!(self.damping.len() <= 4, "at most 4 `[[damping]]` zones");
        for (k, z) in self.damping.iter().enumerate() {
            ensure!(
                z.x0.is_finite() && z.x1.is_finite() && z.x0 != z.x1,
                "`damping[{k}]`: x0 and x1 must differ (x0 where the layer starts, x1 its outer end)"
            );
            positive(&format!("damping[{k}].strength"), z.strength)?;
        }
        ensure!(self.parallel.rebalance_every >= 1, "`parallel.rebalance_every` must be at least 1 step");
        let t = self.parallel.collective_timeout;
        ensure!(
            (1.0..=1e6).contains(&t),
            "`parallel.collective_timeout` = {t} s: give the seconds a rank may wait for the others, 1 to 1e6"
        );
        ensure!(
            self.parallel.rebalance_threshold >= 1.0,
            "`parallel.rebalance_threshold` is the largest load over the mean and must be at least 1 (1.1: rebalance \
             past 10 % imbalance)"
        );
        if let Some(dt) = self.time.dt_max {
            positive("time.dt_max", dt)?;
        }
        Ok(())
    }

    fn check_validation(&self) -> Result<()> {
        let Some(v) = &self.validation else { return Ok(()) };
        ensure!(VALIDATIONS.contains(&v.as_str()), "`validation`: unknown `{v}`; known: {}", VALIDATIONS.join(", "));
        if v == "nthmp_bp4" {
            ensure!(
                self.solitary_wave().is_some(),
                "`validation = \"nthmp_bp4\"` needs a fluid block with a `solitary` wave"
            );
        }
        Ok(())
    }

    pub(super) fn inside_domain(&self, field: &str, lo: &[f64], hi: &[f64]) -> Result<()> {
        for a in 0..self.dim {
            if lo[a] < self.domain.lo[a] || hi[a] > self.domain.hi[a] {
                bail!(
                    "`{field}` lies outside the domain along axis {a} ({}..{} vs domain {}..{}): \
                     enlarge `[domain]` or move it inside",
                    lo[a],
                    hi[a],
                    self.domain.lo[a],
                    self.domain.hi[a]
                );
            }
        }
        Ok(())
    }
}

impl Fluid {
    fn overlaps(&self, other: &Fluid, n: usize) -> bool {
        (0..n).all(|a| self.lo[a] < other.hi[a] && other.lo[a] < self.hi[a])
    }

    fn check(&self, case: &Case, field: &str) -> Result<()> {
        let n = case.dim;
        check_box(field, &self.aabb(), n)?;
        case.inside_domain(field, &self.lo, &self.hi)?;
        if let Some(s) = &self.solitary {
            let d = self.hi[n - 1] - self.lo[n - 1];
            positive(&format!("{field}.solitary.height"), s.height)?;
            ensure!(
                s.height / d <= 0.78,
                "`{field}.solitary`: H/d = {:.3} is past the highest solitary wave (0.78): \
                 lower the height or deepen the block",
                s.height / d
            );
            ensure!(
                s.crest.is_some() != s.toe.is_some(),
                "`{field}.solitary` needs exactly one of `crest` (X1) or `toe` (X0, the crest then at X0 + L/2)"
            );
            ensure!(
                s.toward == "-x" || s.toward == "+x",
                "`{field}.solitary.toward` must be \"-x\" or \"+x\", got {:?}",
                s.toward
            );
            let crest_top = self.hi[n - 1] + s.height;
            ensure!(
                crest_top <= case.domain.hi[n - 1],
                "`{field}.solitary`: the crest reaches {crest_top} m, above the domain's top {}: raise domain.hi",
                case.domain.hi[n - 1]
            );
        }
        Ok(())
    }
}

impl Output {
    fn check(&self, case: &Case) -> Result<()> {
        let n = case.dim;
        if let Some(v) = self.vtk_interval {
            interval("output.vtk_interval", v, case.time.end)?;
        }
        interval("output.probe_interval", self.probe_interval, case.time.end)?;
        if let Some(m) = &self.inundation {
            if let Some(c) = m.cell {
                positive("output.inundation.cell", c)?;
            }
            ensure!(
                case.wall.iter().any(|w| matches!(w, Wall::Terrain { .. })),
                "`output.inundation` maps flow depth over the ground: add a `[[wall]] type = \"terrain\"`"
            );
        }
        if let Some(r) = &self.render {
            interval("output.render.interval", r.interval, case.time.end)?;
            ensure!(r.width >= 160 && r.height >= 64, "`output.render`: width and height must be at least 160 x 64");
            if let Some(range) = r.range {
                ensure!(range[1] > range[0], "`output.render.range` must be [min, max] with max > min");
            }
            if let Some(cam) = &r.camera {
                ensure!(n == 3, "`output.render.camera` is for 3D; 2D frames fit the domain");
                check_vec("output.render.camera.position", &cam.position, 3)?;
                check_vec("output.render.camera.target", &cam.target, 3)?;
                ensure!(cam.fov > 1.0 && cam.fov < 170.0, "`output.render.camera.fov` must be in 1..170 degrees");
            }
        }
        if let Some(c) = &self.checkpoint {
            let every = c.every().map_err(anyhow::Error::msg)?;
            ensure!(
                c.steps.is_some() || every.is_some(),
                "`[output.checkpoint]` needs `steps = N` or `every = \"30min\"` (or both)"
            );
            ensure!(c.steps != Some(0), "`output.checkpoint.steps` must be at least 1");
            ensure!(every.is_none_or(|e| e.as_secs_f64() >= 1.0), "`output.checkpoint.every` must be at least 1 s");
            ensure!(c.keep >= 1, "`output.checkpoint.keep` must be at least 1 (the checkpoints kept)");
        }
        for f in &self.fields {
            ensure!(FIELDS.contains(&f.as_str()), "`output.fields`: unknown field `{f}`; known: {}", FIELDS.join(", "));
        }
        Ok(())
    }
}

impl Probe {
    fn check(&self, field: &str, n: usize) -> Result<()> {
        match self {
            Probe::Pressure { at, .. } => check_vec(&format!("{field}.at"), at, n)?,
            Probe::Velocity { at, axis, .. } => {
                check_vec(&format!("{field}.at"), at, n)?;
                ensure!(*axis < n, "`{field}.axis` must be 0..{} (0 = x)", n - 1);
            }
            Probe::Discharge { x, lo, hi, .. } => {
                ensure!(x.is_finite(), "`{field}.x` must be finite");
                ensure!(
                    n == 3 || (lo.is_none() && hi.is_none()),
                    "`{field}`: `lo`/`hi` bound y in 3D; a 2D discharge is per unit width"
                );
                if let (Some(a), Some(b)) = (lo, hi) {
                    ensure!(b > a, "`{field}`: hi = {b} must exceed lo = {a}");
                }
            }
            Probe::Level { at, .. } => check_vec(&format!("{field}.at"), at, n - 1)?,
            Probe::Levels { lo, hi, count, .. } => {
                check_vec(&format!("{field}.lo"), lo, n - 1)?;
                check_vec(&format!("{field}.hi"), hi, n - 1)?;
                ensure!(
                    (2..=4096).contains(count),
                    "`{field}.count` must be 2..4096 gauges along the transect, got {count}"
                );
            }
            Probe::Runup { lo, hi, .. } | Probe::Front { lo, hi, .. } => {
                if let Probe::Front { toward, .. } = self {
                    ensure!(
                        toward == "-x" || toward == "+x",
                        "`{field}.toward` must be \"-x\" or \"+x\", got {toward:?}"
                    );
                }
                if let Probe::Runup { film: Some(f), .. } = self {
                    ensure!(
                        f.is_finite() && *f >= 0.0,
                        "`{field}.film` is the least water depth over wet ground (m): zero or positive, got {f}"
                    );
                }
                check_vec(&format!("{field}.lo"), lo, n - 1)?;
                check_vec(&format!("{field}.hi"), hi, n - 1)?;
                for a in 0..n - 1 {
                    ensure!(hi[a] > lo[a], "`{field}`: hi[{a}] = {} must exceed lo[{a}] = {}", hi[a], lo[a]);
                }
            }
        }
        Ok(())
    }
}

impl Wcsph {
    fn validate(&self) -> Result<()> {
        if let Some(c0) = self.c0 {
            positive("scheme.c0", c0)?;
        }
        courant(self.cfl)?;
        ensure!(self.delta >= 0.0 && self.alpha >= 0.0, "`scheme.delta` and `scheme.alpha` must not be negative");
        if let Some(v) = self.max_speed {
            positive("scheme.max_speed", v)?;
        }
        Ok(())
    }
}

fn check_vec(field: &str, v: &[f64], n: usize) -> Result<()> {
    ensure!(v.len() == n, "`{field}` needs {n} components (dim = {n}), got {}", v.len());
    ensure!(v.iter().all(|x| x.is_finite()), "`{field}` has a non-finite component");
    Ok(())
}

pub(super) fn check_box(field: &str, b: &Aabb, n: usize) -> Result<()> {
    check_vec(&format!("{field}.lo"), &b.lo, n)?;
    check_vec(&format!("{field}.hi"), &b.hi, n)?;
    for a in 0..n {
        ensure!(b.hi[a] > b.lo[a], "`{field}`: hi[{a}] = {} must exceed lo[{a}] = {}", b.hi[a], b.lo[a]);
    }
    Ok(())
}

fn surface_fraction(v: f64) -> Result<()> {
    ensure!(v > 0.0 && v < 1.0, "`scheme.surface` must lie between 0 and 1 (a fraction of the rest density), got {v}");
    Ok(())
}

/// The Courant number: a step moves a particle (or a sound wave) at most
/// this fraction of h; past 1 it crosses its neighbours in one step.
fn courant(v: f64) -> Result<()> {
    ensure!(
        v.is_finite() && v > 0.0 && v <= 1.0,
        "`scheme.cfl` = {v}: a step would carry a particle further than its smoothing length; use a value in \
         (0, 1] (0.1 to 0.4 is usual)"
    );
    Ok(())
}

/// An output interval: positive, and at most a million outputs to `end`.
fn interval(field: &str, v: f64, end: f64) -> Result<()> {
    positive(field, v)?;
    let least = end * 1e-6;
    ensure!(
        v >= least,
        "`{field}` = {v:e} s writes more than a million outputs up to time.end = {end} s: use at least {least:e} s"
    );
    Ok(())
}

pub(super) fn positive(field: &str, v: f64) -> Result<()> {
    ensure!(v.is_finite() && v > 0.0, "`{field}` must be positive, got {v}");
    Ok(())
}

impl Solver {
    fn validate(&self) -> Result<()> {
        let s = self;
        ensure!(
            METHODS.contains(&s.method.as_str()),
            "`scheme.solver.method` = {:?} is not one of {METHODS:?}",
            s.method
        );
        ensure!(
            PRECONDITIONERS.contains(&s.preconditioner.as_str()),
            "`scheme.solver.preconditioner` = {:?} is not one of {PRECONDITIONERS:?}",
            s.preconditioner
        );
        ensure!(s.tol > 0.0 && s.tol < 1.0, "`scheme.solver.tol` must lie between 0 and 1, got {}", s.tol);
        ensure!(
            s.max_iter >= 1 && s.mg_sweeps >= 1 && s.check_every >= 1,
            "`scheme.solver.max_iter`, `check_every` and `mg_sweeps` must be at least 1"
        );
        ensure!(s.mg_omega > 0.0 && s.mg_omega <= 1.0, "`scheme.solver.mg_omega` must lie in (0, 1]");
        positive("scheme.solver.mg_scale", s.mg_scale)?;
        Ok(())
    }
}

impl Vms {
    fn validate(&self) -> Result<()> {
        courant(self.cfl)?;
        positive("scheme.c1", self.c1)?;
        positive("scheme.c2", self.c2)?;
        positive("scheme.tau_dyn", self.tau_dyn)?;
        ensure!(self.stabilisation >= 0.0, "`scheme.stabilisation` must not be negative");
        ensure!(self.shifting >= 0.0, "`scheme.shifting` must not be negative (0 turns it off)");
        if let Some(s) = self.surface {
            surface_fraction(s)?;
        }
        if let Some(v) = self.max_speed {
            positive("scheme.max_speed", v)?;
        }
        self.solver.validate()?;
        ensure!(
            self.solver.method == "bicgstab",
            "the VMS block system is not symmetric, which CG cannot solve: set `scheme.solver.method = \"bicgstab\"`"
        );
        ensure!(
            self.solver.mg_transfer == MgTransfer::Constant,
            "`scheme.solver.mg_transfer = \"smoothed\"` is ISPH's (Shao-Lo Laplacian): the VMS pressure block \
             takes `mg_transfer = \"constant\"`"
        );
        Ok(())
    }
}

impl Isph {
    fn validate(&self) -> Result<()> {
        courant(self.cfl)?;
        ensure!(self.alpha >= 0.0 && self.shifting >= 0.0, "`scheme.alpha` and `scheme.shifting` must not be negative");
        surface_fraction(self.surface)?;
        if let Some(v) = self.max_speed {
            positive("scheme.max_speed", v)?;
        }
        self.solver.validate()?;
        let s = &self.solver;
        if self.laplacian == Laplacian::Corrected && s.method == "cg" {
            bail!(
                "`scheme.laplacian = \"corrected\"` gives a non-symmetric matrix, which CG cannot solve: \
                 set `scheme.solver.method = \"bicgstab\"`"
            );
        }
        smoothed_on_shao_lo(s, self.laplacian)
    }
}

/// The smoothed cell transfer is built on the Shao-Lo operator's K_ij
/// (`ppe_smoothed`), not on the corrected Laplacian's c_ij.
fn smoothed_on_shao_lo(s: &Solver, laplacian: Laplacian) -> Result<()> {
    ensure!(
        s.mg_transfer == MgTransfer::Constant || laplacian == Laplacian::ShaoLo,
        "`scheme.solver.mg_transfer = \"smoothed\"` needs `scheme.laplacian = \"shao-lo\"`: \
         set `mg_transfer = \"constant\"` for the corrected Laplacian"
    );
    Ok(())
}
