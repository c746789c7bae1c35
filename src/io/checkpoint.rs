//! Checkpoint files, one per rank and self-describing: the magic
//! `WGSPHCK1`, the header's length (u64, little-endian), the header as JSON
//! (what wrote the file, for which case, rank and step, and each blob's
//! name, length and FNV-1a hash), then the blobs back to back. Written
//! through `atomic`, so a file on disk is whole; a torn or altered one is
//! refused by name when read.
use std::collections::BTreeMap;
use std::io::{Read as _, Write as _};
use std::path::Path;

use anyhow::{bail, ensure, Context as _, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

const MAGIC: &[u8; 8] = b"WGSPHCK1";

/// Named byte arrays (GPU buffers as they were read back).
pub type Blobs = BTreeMap<String, Vec<u8>>;

#[derive(Serialize, Deserialize)]
struct Envelope<H> {
    header: H,
    blobs: Vec<BlobEntry>,
}

#[derive(Serialize, Deserialize)]
struct BlobEntry {
    name: String,
    bytes: u64,
    fnv1a: String,
}

/// FNV-1a, 64 bits: a stable hash (std's may change between releases).
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl std::hash::Hasher for Fnv1a {
    fn write(&mut self, bytes: &[u8]) {
        self.0 = bytes.iter().fold(self.0, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3));
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// FNV-1a of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::default();
    std::hash::Hasher::write(&mut h, bytes);
    h.0
}

/// Writes `header` and `blobs` to `path` atomically.
pub fn write<H: Serialize>(path: &Path, header: &H, blobs: &Blobs) -> Result<()> {
    let entries = blobs
        .iter()
        .map(|(name, b)| BlobEntry { name: name.clone(), bytes: b.len() as u64, fnv1a: format!("{:016x}", fnv1a(b)) })
        .collect();
    let head = serde_json::to_vec_pretty(&Envelope { header, blobs: entries })?;
    super::atomic::write_with(path, |w| {
        w.write_all(MAGIC)?;
        w.write_all(&(head.len() as u64).to_le_bytes())?;
        w.write_all(&head)?;
        for b in blobs.values() {
            w.write_all(b)?;
        }
        Ok(())
    })
}

/// The header alone (to pick a checkpoint without reading its blobs).
pub fn read_header<H: DeserializeOwned>(path: &Path) -> Result<H> {
    Ok(open(path)?.0.header)
}

/// Reads `path` back, every blob checked against its length and hash.
pub fn read<H: DeserializeOwned>(path: &Path) -> Result<(H, Blobs)> {
    let (envelope, mut file) = open(path)?;
    let mut blobs = Blobs::new();
    for e in &envelope.blobs {
        let mut b = vec![0u8; e.bytes as usize];
        file.read_exact(&mut b)
            .with_context(|| format!("checkpoint {}: blob `{}` is cut short (a torn file)", path.display(), e.name))?;
        ensure!(
            format!("{:016x}", fnv1a(&b)) == e.fnv1a,
            "checkpoint {}: blob `{}` does not match its hash (the file was altered or damaged)",
            path.display(),
            e.name
        );
        blobs.insert(e.name.clone(), b);
    }
    Ok((envelope.header, blobs))
}

fn open<H: DeserializeOwned>(path: &Path) -> Result<(Envelope<H>, std::io::BufReader<std::fs::File>)> {
    let file = std::fs::File::open(path).with_context(|| format!("opening checkpoint {}", path.display()))?;
    let mut r = std::io::BufReader::new(file);
    let mut magic = [0u8; 8];
    let mut len = [0u8; 8];
    if r.read_exact(&mut magic).is_err() || &magic != MAGIC || r.read_exact(&mut len).is_err() {
        bail!("{} is not a wgsph checkpoint (it does not start with {:?})", path.display(), "WGSPHCK1");
    }
    let len = u64::from_le_bytes(len);
    ensure!(len < 1 << 32, "checkpoint {}: a header of {len} bytes (a damaged file)", path.display());
    let mut head = vec![0u8; len as usize];
    r.read_exact(&mut head).with_context(|| format!("checkpoint {}: the header is cut short", path.display()))?;
    let envelope = serde_json::from_slice(&head)
        .with_context(|| format!("checkpoint {}: the header is not what this wgsph writes", path.display()))?;
    Ok((envelope, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blobs_come_back_and_damage_is_named() {
        let dir = std::env::temp_dir().join(format!("wgsph-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.ckpt");
        let blobs: Blobs = [("x".to_string(), vec![1u8, 2, 3]), ("y".to_string(), vec![9u8; 1000])].into();
        write(&path, &serde_json::json!({"step": 7}), &blobs).unwrap();
        let (h, back): (serde_json::Value, Blobs) = read(&path).unwrap();
        assert_eq!((h["step"].as_u64(), &back), (Some(7), &blobs));

        let mut bytes = std::fs::read(&path).unwrap();
        *bytes.last_mut().unwrap() ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        let e = format!("{:#}", read::<serde_json::Value>(&path).unwrap_err());
        assert!(e.contains("blob `y` does not match its hash"), "{e}");
        std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        let e = format!("{:#}", read::<serde_json::Value>(&path).unwrap_err());
        assert!(e.contains("blob `y` is cut short"), "{e}");
        std::fs::write(&path, b"hello").unwrap();
        let e = format!("{:#}", read::<serde_json::Value>(&path).unwrap_err());
        assert!(e.contains("is not a wgsph checkpoint"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
