//! `probes.csv`: a header `time,<probe names>`, one row per sample, flushed
//! as it is written.
use std::io::Write as _;
use std::path::Path;

use anyhow::{Context as _, Result};

pub struct ProbeCsv {
    out: std::io::BufWriter<std::fs::File>,
}

impl ProbeCsv {
    pub fn create(path: &Path, names: &[String]) -> Result<Self> {
        let file = std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        let mut header = vec!["time".to_string()];
        header.extend(names.iter().cloned());
        writeln!(out, "{}", header.join(","))?;
        out.flush()?;
        Ok(Self { out })
    }

    pub fn row(&mut self, t: f64, values: &[f32]) -> Result<()> {
        write!(self.out, "{t:.6}")?;
        for v in values {
            write!(self.out, ",{v}")?;
        }
        writeln!(self.out)?;
        self.out.flush()?;
        Ok(())
    }
}
