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
    rows_of(path, text, &[names], what)
}

/// As `rows`, for a table whose rows are all as wide as one of `forms`
/// (the first data row says which).
pub fn rows_of(path: &Path, text: &str, forms: &[&str], what: &str) -> Result<Vec<(usize, Vec<f64>)>> {
    let widths: Vec<usize> = forms.iter().map(|f| f.split_whitespace().count()).collect();
    let names = forms.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(" or ");
    let mut width = None;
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
        let fits = match width {
            None => widths.contains(&words.len()),
            Some(w) => words.len() == w,
        };
        if !fits {
            let per = match width {
                Some(w) => format!("`{}`", forms[widths.iter().position(|&x| x == w).unwrap_or(0)]),
                None => names.clone(),
            };
            bail!("{}:{no}: {} values on this line: {what} has {per} per line", path.display(), words.len());
        }
        width = Some(words.len());
        let mut row = Vec::with_capacity(words.len());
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

/// The text of `what` (a file a case names).
pub fn read(path: &Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {what} {}", path.display()))
}

/// A time series file's text: the columns of its rows (`names` wide, the
/// first the time, strictly increasing, at least two rows).
pub fn series_text(path: &Path, text: &str, names: &str, what: &str) -> Result<Vec<Vec<f64>>> {
    series_of(path, text, &[names], what)
}

/// As `series_text`, for rows as wide as one of `forms` (the columns of
/// the form the file has).
pub fn series_of(path: &Path, text: &str, forms: &[&str], what: &str) -> Result<Vec<Vec<f64>>> {
    let rows = rows_of(path, text, forms, what)?;
    for pair in rows.windows(2) {
        let ((_, a), (no, b)) = (&pair[0], &pair[1]);
        ensure!(b[0] > a[0], "{}:{no}: t = {} after t = {}: times must increase", path.display(), b[0], a[0]);
    }
    let names = forms.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(" or ");
    ensure!(rows.len() >= 2, "{}: {} rows: {what} needs at least two {names} rows", path.display(), rows.len());
    let width = rows[0].1.len();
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
