//! The time series a piston's drive reads from the files a case names: a
//! paddle displacement (or velocity) series X(t) and offshore conditions
//! (η, u)(t) or η(t), checked when the case is and interpolated as the run
//! goes.
use std::path::Path;

use anyhow::{Context as _, Result};

use super::table::{self, interpolate};

/// What a paddle `series` holds (`values` of a piston).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeriesValues {
    /// `t X`: the paddle's position (m).
    Displacement,
    /// `t U`: its velocity along +x (m/s).
    Velocity,
}

/// A paddle displacement series X(t): linear between its rows, at rest
/// before the first and after the last. X is measured from where the
/// case places the paddle at t = 0. A velocity series is integrated into
/// one (trapezoids: each segment moves the paddle by its mean velocity).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
}

impl Series {
    pub fn load(path: &Path, values: SeriesValues) -> Result<Self> {
        Self::parse(path, &table::read(path, "a paddle series")?, values)
    }

    /// Rows of `t X` or `t U` (spaces, tabs or commas; `#` comments and a
    /// header line of words skipped), t strictly increasing.
    pub fn parse(path: &Path, text: &str, values: SeriesValues) -> Result<Self> {
        let names = match values {
            SeriesValues::Displacement => "t X",
            SeriesValues::Velocity => "t U",
        };
        let mut c = table::series_text(path, text, names, "a paddle series")?;
        let v = c.pop().context("no X column")?;
        let t = c.pop().context("no t column")?;
        let x = match values {
            SeriesValues::Displacement => v,
            SeriesValues::Velocity => std::iter::once(0.0)
                .chain((1..t.len()).scan(0.0, |x, k| {
                    *x += 0.5 * (v[k - 1] + v[k]) * (t[k] - t[k - 1]);
                    Some(*x)
                }))
                .collect(),
        };
        Ok(Self { t, x })
    }

    /// The series with its time `start` played at t = 0.
    pub fn starting_at(mut self, start: f64) -> Self {
        self.t.iter_mut().for_each(|t| *t -= start);
        self
    }

    fn segment(&self, t: f64) -> Option<usize> {
        (t >= self.t[0] && t < self.t[self.t.len() - 1]).then(|| self.t.partition_point(|&s| s <= t) - 1)
    }

    fn position(&self, t: f64) -> f64 {
        match self.segment(t) {
            Some(k) => self.x[k] + (self.x[k + 1] - self.x[k]) * (t - self.t[k]) / (self.t[k + 1] - self.t[k]),
            None if t < self.t[0] => self.x[0],
            None => self.x[self.x.len() - 1],
        }
    }

    /// X(t) − X(0).
    pub fn displacement(&self, t: f64) -> f64 {
        self.position(t) - self.position(0.0)
    }

    /// dX/dt at `t` (the segment's slope; 0 outside the series).
    pub fn speed(&self, t: f64) -> f64 {
        self.segment(t).map_or(0.0, |k| (self.x[k + 1] - self.x[k]) / (self.t[k + 1] - self.t[k]))
    }
}

/// Offshore conditions: surface elevation η above the still water and,
/// if the file gives it, the depth-averaged velocity u along +x; linear
/// between rows, held at the last row after it and at the first before it.
#[derive(Debug, Clone, PartialEq)]
pub struct Offshore {
    pub t: Vec<f64>,
    pub eta: Vec<f64>,
    pub u: Option<Vec<f64>>,
}

impl Offshore {
    pub fn load(path: &Path) -> Result<Self> {
        Self::parse(path, &table::read(path, "an inflow series")?)
    }

    /// Rows of `t eta u` or `t eta` (as for `Series`), t strictly increasing.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut c = table::series_of(path, text, &["t eta u", "t eta"], "an inflow series")?;
        let u = if c.len() == 3 { c.pop() } else { None };
        let eta = c.pop().context("no eta column")?;
        Ok(Self { t: c.pop().context("no t column")?, eta, u })
    }

    /// The series with its time `start` played at t = 0.
    pub fn starting_at(mut self, start: f64) -> Self {
        self.t.iter_mut().for_each(|t| *t -= start);
        self
    }

    /// u at each row: the file's, or without a u column that of a long
    /// wave running along +x in water `depth` deep, u = √(g d) η / (d + η),
    /// what carries the discharge √(g d) η of a wave of celerity √(g d)
    /// (`celerity`).
    pub fn velocities(&self, depth: f64, celerity: f64) -> Vec<f64> {
        match &self.u {
            Some(u) => u.clone(),
            None => self.eta.iter().map(|&eta| celerity * eta / (depth + eta).max(0.1 * depth)).collect(),
        }
    }

    /// (η, u) at `t`, u from `velocities`' rows `u`.
    pub fn at(&self, u: &[f64], t: f64) -> (f64, f64) {
        (interpolate(&self.t, &self.eta, t), interpolate(&self.t, u, t))
    }
}
