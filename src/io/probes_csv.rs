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
    bytes: u64,
}

impl ProbeCsv {
    pub fn create(path: &Path, names: &[String]) -> Result<Self> {
        let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut csv = Self { path: path.to_path_buf(), file, bytes: 0 };
        let mut header = vec!["time".to_string()];
        header.extend(names.iter().cloned());
        csv.append(format!("{}\n", header.join(",")))?;
        Ok(csv)
    }

    /// The file as a resumed run finds it: cut back to its first `bytes`
    /// (the rows up to the checkpoint), then appended to.
    pub fn resume(path: &Path, bytes: u64) -> Result<Self> {
        let open = std::fs::OpenOptions::new().read(true).write(true).open(path);
        let file = open.with_context(|| format!("opening {} to resume it", path.display()))?;
        let len = file.metadata().with_context(|| format!("reading the size of {}", path.display()))?.len();
        anyhow::ensure!(
            len >= bytes,
            "{} holds {len} bytes, fewer than the {bytes} the checkpoint counted: resume in the output folder the \
             checkpoint was written in",
            path.display()
        );
        file.set_len(bytes).with_context(|| format!("cutting {} back to the checkpoint", path.display()))?;
        let mut file = file;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
            .with_context(|| format!("seeking {}", path.display()))?;
        Ok(Self { path: path.to_path_buf(), file, bytes })
    }

    /// Bytes written so far (what a checkpoint records).
    pub fn bytes(&self) -> u64 {
        self.bytes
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
        self.file.write_all(line.as_bytes()).with_context(|| format!("appending a row to {}", self.path.display()))?;
        self.bytes += line.len() as u64;
        Ok(())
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
