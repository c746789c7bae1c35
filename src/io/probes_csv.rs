//! `probes.csv`: a header `time,<probe names>`, one row per sample. Each
//! row goes to the file in one write, so a run killed at any moment leaves
//! whole rows; a failed write names the file.
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};

pub struct ProbeCsv {
    path: PathBuf,
    file: std::fs::File,
}

impl ProbeCsv {
    pub fn create(path: &Path, names: &[String]) -> Result<Self> {
        let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut csv = Self { path: path.to_path_buf(), file };
        let mut header = vec!["time".to_string()];
        header.extend(names.iter().cloned());
        csv.append(format!("{}\n", header.join(",")))?;
        Ok(csv)
    }

    pub fn row(&mut self, t: f64, values: &[f32]) -> Result<()> {
        let mut line = format!("{t:.6}");
        for v in values {
            write!(line, ",{v}")?;
        }
        line.push('\n');
        self.append(line)
    }

    fn append(&mut self, line: String) -> Result<()> {
        self.file.write_all(line.as_bytes()).with_context(|| format!("appending a row to {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full disk (`/dev/full` refuses every write) names the file and the
    /// operation.
    #[test]
    fn a_full_disk_names_the_file() {
        let path = Path::new("/dev/full");
        if !path.exists() {
            return;
        }
        let e = format!("{:#}", ProbeCsv::create(path, &["p".into()]).err().expect("the header cannot be written"));
        assert!(e.starts_with("appending a row to /dev/full: ") && e.contains("No space left"), "{e}");
    }
}
