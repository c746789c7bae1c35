//! Matrix Market files (NIST format): a sparse matrix in coordinate form
//! and dense vectors in array form, so an exported linear system can be
//! loaded by SciPy (`scipy.io.mmread`), Julia, MATLAB or PETSc.
use std::io::Write;
use std::path::Path;

use anyhow::{ensure, Context as _, Result};

/// Writes the n x n matrix given in compressed sparse rows.
pub fn write_matrix(path: &Path, row_start: &[u32], col: &[u32], val: &[f64], comment: &str) -> Result<()> {
    let n = row_start.len().saturating_sub(1);
    ensure!(col.len() == val.len() && row_start.last().copied() == Some(val.len() as u32), "inconsistent CSR arrays");
    super::atomic::write_with(path, |w| {
        writeln!(w, "%%MatrixMarket matrix coordinate real general")?;
        for line in comment.lines() {
            writeln!(w, "% {line}")?;
        }
        writeln!(w, "{n} {n} {}", val.len())?;
        for i in 0..n {
            for k in row_start[i] as usize..row_start[i + 1] as usize {
                writeln!(w, "{} {} {:.17e}", i + 1, col[k] + 1, val[k])?;
            }
        }
        Ok(())
    })
}

/// Writes a column vector.
pub fn write_vector(path: &Path, v: &[f64], comment: &str) -> Result<()> {
    super::atomic::write_with(path, |w| {
        writeln!(w, "%%MatrixMarket matrix array real general")?;
        for line in comment.lines() {
            writeln!(w, "% {line}")?;
        }
        writeln!(w, "{} 1", v.len())?;
        for x in v {
            writeln!(w, "{x:.9e}")?;
        }
        Ok(())
    })
}

/// A matrix entry (row, column, value), 0-based.
pub type Entry = (usize, usize, f64);

/// Reads a coordinate matrix back as (n, entries), 0-based.
pub fn read_matrix(path: &Path) -> Result<(usize, Vec<Entry>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('%'));
    let header: Vec<usize> =
        lines.next().context("no size line")?.split_whitespace().map(|t| t.parse()).collect::<Result<_, _>>()?;
    ensure!(header.len() == 3, "bad size line");
    let mut entries = Vec::with_capacity(header[2]);
    for line in lines {
        let t: Vec<&str> = line.split_whitespace().collect();
        ensure!(t.len() == 3, "bad entry line {line:?}");
        entries.push((t[0].parse::<usize>()? - 1, t[1].parse::<usize>()? - 1, t[2].parse()?));
    }
    ensure!(entries.len() == header[2], "expected {} entries, found {}", header[2], entries.len());
    Ok((header[0], entries))
}

/// Reads an array vector back.
pub fn read_vector(path: &Path) -> Result<Vec<f64>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('%'));
    lines.next().context("no size line")?;
    lines.map(|l| l.trim().parse::<f64>().with_context(|| format!("bad value {l:?}"))).collect()
}
