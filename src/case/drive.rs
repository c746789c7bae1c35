//! The time series a piston's drive reads from the files a case names: a
//! paddle displacement series X(t) and offshore conditions (η, u)(t),
//! checked when the case is and interpolated as the run goes.
use std::path::Path;

use anyhow::{Context as _, Result};

use super::table::{self, interpolate};

/// A paddle displacement series X(t): linear between its rows, at rest
/// before the first and after the last. X is measured from where the
/// case places the paddle at the first time.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
}

impl Series {
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_columns(table::series(path, "t X", "a paddle series")?)
    }

    /// Rows of `t X` (spaces, tabs or commas; `#` comments and a header
    /// line of words skipped), t strictly increasing.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        Self::from_columns(table::series_text(path, text, "t X", "a paddle series")?)
    }

    fn from_columns(mut c: Vec<Vec<f64>>) -> Result<Self> {
        let x = c.pop().context("no X column")?;
        Ok(Self { t: c.pop().context("no t column")?, x })
    }

    fn segment(&self, t: f64) -> Option<usize> {
        (t >= self.t[0] && t < self.t[self.t.len() - 1]).then(|| self.t.partition_point(|&s| s <= t) - 1)
    }

    /// X(t) − X(first time).
    pub fn displacement(&self, t: f64) -> f64 {
        let x = match self.segment(t) {
            Some(k) => self.x[k] + (self.x[k + 1] - self.x[k]) * (t - self.t[k]) / (self.t[k + 1] - self.t[k]),
            None if t < self.t[0] => self.x[0],
            None => self.x[self.x.len() - 1],
        };
        x - self.x[0]
    }

    /// dX/dt at `t` (the segment's slope; 0 outside the series).
    pub fn speed(&self, t: f64) -> f64 {
        self.segment(t).map_or(0.0, |k| (self.x[k + 1] - self.x[k]) / (self.t[k + 1] - self.t[k]))
    }
}

/// Offshore conditions: surface elevation η above the still water and
/// depth-averaged velocity u along +x, linear between rows, held at the
/// last row after it and at the first before it.
#[derive(Debug, Clone, PartialEq)]
pub struct Offshore {
    pub t: Vec<f64>,
    pub eta: Vec<f64>,
    pub u: Vec<f64>,
}

impl Offshore {
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_columns(table::series(path, "t eta u", "an inflow series")?)
    }

    /// Rows of `t eta u` (as for `Series`), t strictly increasing.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        Self::from_columns(table::series_text(path, text, "t eta u", "an inflow series")?)
    }

    fn from_columns(mut c: Vec<Vec<f64>>) -> Result<Self> {
        let (u, eta) = (c.pop().context("no u column")?, c.pop().context("no eta column")?);
        Ok(Self { t: c.pop().context("no t column")?, eta, u })
    }

    /// (η, u) at `t`.
    pub fn at(&self, t: f64) -> (f64, f64) {
        (interpolate(&self.t, &self.eta, t), interpolate(&self.t, &self.u, t))
    }
}
