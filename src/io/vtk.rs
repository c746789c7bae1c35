//! VTK XML unstructured grids (`.vtu`, base64 binary with UInt64 headers)
//! of the particles, one vertex cell each, and the `.pvd` collection that
//! ParaView opens as a time series.
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};
use base64::Engine as _;

use crate::particles::{HostParticles, FLAG_OUT};

fn encode(bytes: &[u8]) -> String {
    let mut block = (bytes.len() as u64).to_le_bytes().to_vec();
    block.extend_from_slice(bytes);
    base64::engine::general_purpose::STANDARD.encode(block)
}

fn array(out: &mut String, ty: &str, name: &str, components: usize, bytes: &[u8]) {
    out.push_str(&format!(
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"binary\">{}</DataArray>\n",
        encode(bytes)
    ));
}

/// Writes the in-domain particles of `p` at time `time` with the point
/// fields in `fields` (velocity, pressure, density, kind, id).
pub fn write_vtu(path: &Path, p: &HostParticles, fields: &[String], time: f64) -> Result<()> {
    let keep: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] & FLAG_OUT == 0).collect();
    let n = keep.len();
    let mut s = String::with_capacity(64 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str("<UnstructuredGrid>\n<FieldData>\n");
    s.push_str(&format!(
        "<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{time:.9}</DataArray>\n"
    ));
    s.push_str(&format!("</FieldData>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<PointData>\n"));
    let has = |f: &str| fields.iter().any(|x| x == f);
    if has("velocity") {
        let v: Vec<f32> = keep.iter().flat_map(|&i| p.vel[i]).collect();
        array(&mut s, "Float32", "velocity", 3, bytemuck::cast_slice(&v));
    }
    if has("pressure") {
        let v: Vec<f32> = keep.iter().map(|&i| p.pressure[i]).collect();
        array(&mut s, "Float32", "pressure", 1, bytemuck::cast_slice(&v));
    }
    if has("density") {
        let v: Vec<f32> = keep.iter().map(|&i| p.density[i]).collect();
        array(&mut s, "Float32", "density", 1, bytemuck::cast_slice(&v));
    }
    if has("kind") {
        let v: Vec<i32> = keep.iter().map(|&i| (p.kind[i] & 0xffff) as i32).collect();
        array(&mut s, "Int32", "kind", 1, bytemuck::cast_slice(&v));
    }
    if has("id") {
        let v: Vec<u32> = keep.iter().map(|&i| p.id[i]).collect();
        array(&mut s, "UInt32", "id", 1, bytemuck::cast_slice(&v));
    }
    s.push_str("</PointData>\n<Points>\n");
    let pts: Vec<f64> = keep.iter().flat_map(|&i| p.pos[i]).collect();
    array(&mut s, "Float64", "Points", 3, bytemuck::cast_slice(&pts));
    s.push_str("</Points>\n<Cells>\n");
    let conn: Vec<i64> = (0..n as i64).collect();
    let offsets: Vec<i64> = (1..=n as i64).collect();
    array(&mut s, "Int64", "connectivity", 1, bytemuck::cast_slice(&conn));
    array(&mut s, "Int64", "offsets", 1, bytemuck::cast_slice(&offsets));
    array(&mut s, "UInt8", "types", 1, &vec![1u8; n]);
    s.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    super::atomic::write(path, s.as_bytes())
}

/// The parallel file (`.pvtu`) over the ranks' pieces, what a `.pvd`
/// entry of a run on several ranks points to; `pieces` are relative to it.
pub fn write_pvtu(path: &Path, pieces: &[String], fields: &[String]) -> Result<()> {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str("<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData>\n");
    for (name, ty, comps) in [
        ("velocity", "Float32", 3),
        ("pressure", "Float32", 1),
        ("density", "Float32", 1),
        ("kind", "Int32", 1),
        ("id", "UInt32", 1),
    ] {
        if fields.iter().any(|f| f == name) {
            s.push_str(&format!("<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"/>\n"));
        }
    }
    s.push_str("</PPointData>\n<PPoints>\n<PDataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\"/>\n");
    s.push_str("</PPoints>\n");
    for p in pieces {
        s.push_str(&format!("<Piece Source=\"{p}\"/>\n"));
    }
    s.push_str("</PUnstructuredGrid>\n</VTKFile>\n");
    super::atomic::write(path, s.as_bytes())
}

/// A snapshot read back: the particles, the time, and whether it is 2D (all
/// z exactly zero).
pub struct Snapshot {
    pub particles: HostParticles,
    pub time: f64,
    pub planar: bool,
}

/// Reads a `.vtu` written by `write_vtu` (fields it lacks read as zero).
pub fn read_vtu(path: &Path) -> Result<Snapshot> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let doc = roxmltree::Document::parse(&text).with_context(|| format!("{} is not XML", path.display()))?;
    let bad = |what: &str| anyhow::anyhow!("{}: {what} (not a wgsph snapshot?)", path.display());
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).ok_or_else(|| bad("no <Piece>"))?;
    let n: usize =
        piece.attribute("NumberOfPoints").and_then(|v| v.parse().ok()).ok_or_else(|| bad("no NumberOfPoints"))?;
    let array =
        |name: &str| doc.descendants().find(|x| x.has_tag_name("DataArray") && x.attribute("Name") == Some(name));
    let bytes = |node: roxmltree::Node| -> Result<Vec<u8>> {
        let raw = base64::engine::general_purpose::STANDARD
            .decode(node.text().unwrap_or("").trim())
            .map_err(|e| bad(&format!("bad base64: {e}")))?;
        anyhow::ensure!(raw.len() >= 8, bad("short data array"));
        Ok(raw[8..].to_vec())
    };
    let pts = bytes(array("Points").ok_or_else(|| bad("no Points"))?)?;
    anyhow::ensure!(pts.len() == 24 * n, bad("Points has the wrong length"));
    let f64s: Vec<f64> = pts.chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    let scalars = |name: &str, width: usize| -> Result<Vec<[u8; 4]>> {
        match array(name) {
            Some(node) => {
                let b = bytes(node)?;
                anyhow::ensure!(b.len() == 4 * width * n, bad(&format!("`{name}` has the wrong length")));
                Ok(b.chunks(4).map(|c| c.try_into().unwrap()).collect())
            }
            None => Ok(vec![[0; 4]; width * n]),
        }
    };
    let vel = scalars("velocity", 3)?;
    let (pressure, density, kind, id) =
        (scalars("pressure", 1)?, scalars("density", 1)?, scalars("kind", 1)?, scalars("id", 1)?);
    let mut p = HostParticles::default();
    for i in 0..n {
        p.pos.push([f64s[3 * i], f64s[3 * i + 1], f64s[3 * i + 2]]);
        p.vel.push([0, 1, 2].map(|k| f32::from_le_bytes(vel[3 * i + k])));
        p.pressure.push(f32::from_le_bytes(pressure[i]));
        p.density.push(f32::from_le_bytes(density[i]));
        p.kind.push(i32::from_le_bytes(kind[i]) as u32);
        p.id.push(u32::from_le_bytes(id[i]));
        p.mass.push(0.0);
    }
    let time = array("TimeValue").and_then(|n| n.text()).and_then(|t| t.trim().parse().ok()).unwrap_or(0.0);
    let planar = p.pos.iter().all(|q| q[2] == 0.0);
    Ok(Snapshot { particles: p, time, planar })
}

/// The `.pvd` time series, rewritten after every snapshot so it is always
/// complete.
pub struct Series {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl Series {
    pub fn new(path: PathBuf) -> Self {
        Self { path, entries: Vec::new() }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Counts `file` in without writing the `.pvd` (a rank other than 0).
    pub fn push_entry(&mut self, t: f64, file: String) {
        self.entries.push((t, file));
    }

    /// The snapshots so far: (time, file).
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// The series as it was (a resumed run), rewritten on disk when `write`.
    pub fn resume(&mut self, entries: Vec<(f64, String)>, write: bool) -> Result<()> {
        self.entries = entries;
        if write {
            self.write()?;
        }
        Ok(())
    }

    /// Records `file` (relative to the `.pvd`) at time `t`.
    pub fn push(&mut self, t: f64, file: String) -> Result<()> {
        self.entries.push((t, file));
        self.write()
    }

    fn write(&self) -> Result<()> {
        super::atomic::write_with(&self.path, |f| {
            writeln!(f, "<?xml version=\"1.0\"?>")?;
            writeln!(f, "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">")?;
            writeln!(f, "<Collection>")?;
            for (t, file) in &self.entries {
                writeln!(f, "<DataSet timestep=\"{t:.9}\" part=\"0\" file=\"{file}\"/>")?;
            }
            writeln!(f, "</Collection>\n</VTKFile>")?;
            Ok(())
        })
    }
}
