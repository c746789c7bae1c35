//! Plain numeric tables that cases name: terrain point files and time
//! series (paddle paths, offshore conditions). One row a line, spaces, tabs or commas between the numbers, `#`
//! comments and a header line of words before the data skipped; a row of
//! the wrong width or a value that is not a finite number is refused with
//! the file and line.
use std::path::Path;

use anyhow::{bail, ensure, Context as _, Result};

/// The (line number, values) of each data row, each `names.len()` wide
/// (`names` says what a row holds, for the message: e.g. "x y z").
pub fn rows(path: &Path, text: &str, names: &str, what: &str) -> Result<Vec<(usize, Vec<f64>)>> {
    let width = names.split_whitespace().count();
    let mut out: Vec<(usize, Vec<f64>)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let no = i + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        let words: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|w| !w.is_empty()).collect();
        if words.is_empty()
            || (out.is_empty() && words.iter().all(|w| w.starts_with(|c: char| c.is_ascii_alphabetic())))
        {
            continue;
        }
        if words.len() != width {
            bail!("{}:{no}: {} values on this line: {what} has `{names}` per line", path.display(), words.len());
        }
        let mut row = Vec::with_capacity(width);
        for (k, w) in words.iter().enumerate() {
            match w.parse::<f64>() {
                Ok(v) if v.is_finite() => row.push(v),
                _ => bail!("{}:{no}: value {} is `{w}`, not a finite number", path.display(), k + 1),
            }
        }
        out.push((no, row));
    }
    Ok(out)
}

/// A time series file: the columns of its rows (`names` wide, the first
/// the time, strictly increasing, at least two rows).
pub fn series(path: &Path, names: &str, what: &str) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {what} {}", path.display()))?;
    series_text(path, &text, names, what)
}

/// As `series`, from the file's text.
pub fn series_text(path: &Path, text: &str, names: &str, what: &str) -> Result<Vec<Vec<f64>>> {
    let rows = rows(path, text, names, what)?;
    for pair in rows.windows(2) {
        let ((_, a), (no, b)) = (&pair[0], &pair[1]);
        ensure!(b[0] > a[0], "{}:{no}: t = {} after t = {}: times must increase", path.display(), b[0], a[0]);
    }
    ensure!(rows.len() >= 2, "{}: {} rows: {what} needs at least two `{names}` rows", path.display(), rows.len());
    let width = names.split_whitespace().count();
    Ok((0..width).map(|c| rows.iter().map(|(_, r)| r[c]).collect()).collect())
}

/// Linear interpolation of sorted samples at x (clamped at the ends).
pub fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.partition_point(|&v| v < x) {
        0 => ys[0],
        k if k >= xs.len() => ys[xs.len() - 1],
        k => {
            let t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
            ys[k - 1] + t * (ys[k] - ys[k - 1])
        }
    }
}
