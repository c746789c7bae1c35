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

/// Writes the in-domain particles of `p` with the point fields in `fields`
/// (velocity, pressure, density, kind, id).
pub fn write_vtu(path: &Path, p: &HostParticles, fields: &[String]) -> Result<()> {
    let keep: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] & FLAG_OUT == 0).collect();
    let n = keep.len();
    let mut s = String::with_capacity(64 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str(&format!("<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<PointData>\n"));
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
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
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

    /// Records `file` (relative to the `.pvd`) at time `t`.
    pub fn push(&mut self, t: f64, file: String) -> Result<()> {
        self.entries.push((t, file));
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&self.path).with_context(|| format!("writing {}", self.path.display()))?,
        );
        writeln!(f, "<?xml version=\"1.0\"?>")?;
        writeln!(f, "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">")?;
        writeln!(f, "<Collection>")?;
        for (t, file) in &self.entries {
            writeln!(f, "<DataSet timestep=\"{t:.9}\" part=\"0\" file=\"{file}\"/>")?;
        }
        writeln!(f, "</Collection>\n</VTKFile>")?;
        f.flush()?;
        Ok(())
    }
}
