//! STL surfaces for `[[wall]] type = "stl"` (3D): buildings, breakwaters and
//! sea walls as closed triangle meshes, ASCII or binary (what CAD and GIS
//! tools export). The particle builder asks whether a point is inside the
//! solid (ray parity) and how far it is from the surface; a mesh that is
//! not a closed solid is refused, since "inside" would mean nothing.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context as _, Result};

type V3 = [f64; 3];

#[derive(Debug, Clone)]
pub struct Mesh {
    pub path: PathBuf,
    pub triangles: Vec<[V3; 3]>,
    pub lo: V3,
    pub hi: V3,
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl Mesh {
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read STL file {}", path.display()))?;
        Self::parse(path, &bytes)
    }

    /// Binary when the size is 84 + 50 × the header's triangle count, else
    /// ASCII.
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let binary = bytes.len() >= 84 && {
            let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
            bytes.len() == 84 + 50 * n
        };
        let triangles = if binary { Self::binary(bytes) } else { Self::ascii(path, bytes)? };
        ensure!(!triangles.is_empty(), "{}: no triangles", path.display());
        let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
        for v in triangles.iter().flatten() {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        let mesh = Self { path: path.to_path_buf(), triangles, lo, hi };
        mesh.check_closed()?;
        Ok(mesh)
    }

    fn binary(bytes: &[u8]) -> Vec<[V3; 3]> {
        let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64;
        // Each record: normal (ignored), three vertices, 2 attribute bytes.
        let n = (bytes.len() - 84) / 50;
        (0..n).map(|k| [0, 1, 2].map(|v| [0, 1, 2].map(|a| f(84 + 50 * k + 12 + 12 * v + 4 * a)))).collect()
    }

    fn ascii(path: &Path, bytes: &[u8]) -> Result<Vec<[V3; 3]>> {
        let text = std::str::from_utf8(bytes)
            .map_err(|_| anyhow::anyhow!("{}: neither binary STL (size ≠ 84 + 50 × count) nor text", path.display()))?;
        ensure!(
            text.trim_start().starts_with("solid"),
            "{}: an ASCII STL starts with `solid` (or give a binary STL)",
            path.display()
        );
        let mut triangles = Vec::new();
        let mut corners: Vec<V3> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let mut w = line.split_whitespace();
            match w.next() {
                Some("vertex") => {
                    let mut v = [0.0; 3];
                    for (a, c) in v.iter_mut().enumerate() {
                        let word = w.next().unwrap_or("");
                        *c = word.parse::<f64>().ok().filter(|x| x.is_finite()).with_context(|| {
                            format!(
                                "{}:{}: coordinate {} of the vertex is `{word}`, not a number",
                                path.display(),
                                i + 1,
                                a + 1
                            )
                        })?;
                    }
                    corners.push(v);
                }
                Some("endloop") => {
                    if corners.len() != 3 {
                        bail!(
                            "{}:{}: a facet with {} vertices: STL facets are triangles",
                            path.display(),
                            i + 1,
                            corners.len()
                        );
                    }
                    triangles.push([corners[0], corners[1], corners[2]]);
                    corners.clear();
                }
                _ => {}
            }
        }
        Ok(triangles)
    }

    /// Every edge shared by exactly two triangles (vertices matched to
    /// 1e-9 of the mesh's size).
    fn check_closed(&self) -> Result<()> {
        let size = (0..3).map(|a| self.hi[a] - self.lo[a]).fold(0.0, f64::max).max(1e-12);
        let key = |v: V3| v.map(|c| (c / (1e-9 * size)).round() as i64);
        let mut edges: HashMap<([i64; 3], [i64; 3]), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
                *edges.entry(if a < b { (a, b) } else { (b, a) }).or_default() += 1;
            }
        }
        let open = edges.values().filter(|&&c| c != 2).count();
        if open > 0 {
            bail!(
                "{}: not a closed solid ({open} of {} edges are not shared by exactly two triangles): close the mesh (e.g. `fill holes` in the CAD tool)",
                self.path.display(),
                edges.len()
            );
        }
        Ok(())
    }

    /// Whether `p` is inside the solid: the parity of a ray's crossings
    /// (a direction no axis-aligned face or edge lies along).
    pub fn contains(&self, p: V3) -> bool {
        if (0..3).any(|a| p[a] < self.lo[a] || p[a] > self.hi[a]) {
            return false;
        }
        const DIR: V3 = [0.5773502691896258, 0.5773502691896257 * 1.0003, 0.5773502691896258 * 0.9991];
        let mut crossings = 0;
        for t in &self.triangles {
            // Möller–Trumbore.
            let (e1, e2) = (sub(t[1], t[0]), sub(t[2], t[0]));
            let h = cross(DIR, e2);
            let det = dot(e1, h);
            if det.abs() < 1e-300 {
                continue;
            }
            let s = sub(p, t[0]);
            let u = dot(s, h) / det;
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let q = cross(s, e1);
            let v = dot(DIR, q) / det;
            if v < 0.0 || u + v > 1.0 {
                continue;
            }
            if dot(e2, q) / det > 0.0 {
                crossings += 1;
            }
        }
        crossings % 2 == 1
    }

    /// Distance from `p` to the surface.
    pub fn distance(&self, p: V3) -> f64 {
        self.triangles.iter().map(|t| triangle_distance(p, t)).fold(f64::INFINITY, f64::min)
    }
}

/// Distance from `p` to triangle `t` (closest point by region, Ericson's
/// Real-Time Collision Detection §5.1.5).
fn triangle_distance(p: V3, t: &[V3; 3]) -> f64 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let at = |q: V3| dot(sub(p, q), sub(p, q)).sqrt();
    let lerp = |o: V3, d: V3, s: f64| [o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2]];
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return at(a);
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return at(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return at(lerp(a, ab, d1 / (d1 - d3)));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return at(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return at(lerp(a, ac, d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return at(lerp(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    at([a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w])
}

/// An ASCII STL of the box `lo`..`hi` (12 triangles, outward normals).
pub fn box_stl(lo: V3, hi: V3) -> String {
    let corner = |k: usize| [0, 1, 2].map(|a| if k >> a & 1 == 1 { hi[a] } else { lo[a] });
    // Each face as two triangles of corner indices, counter-clockwise seen from outside.
    const FACES: [[usize; 4]; 6] = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut s = String::from("solid box\n");
    for f in FACES {
        for tri in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
            s += "  facet normal 0 0 0\n    outer loop\n";
            for k in tri {
                let v = corner(k);
                s += &format!("      vertex {} {} {}\n", v[0], v[1], v[2]);
            }
            s += "    endloop\n  endfacet\n";
        }
    }
    s + "endsolid box\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Mesh {
        Mesh::parse(Path::new("c.stl"), box_stl([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]).as_bytes()).unwrap()
    }

    #[test]
    fn inside_and_distance_of_a_box() {
        let m = cube();
        assert_eq!(m.triangles.len(), 12);
        assert!(m.contains([0.5, 1.0, 1.5]) && m.contains([0.01, 0.01, 0.01]));
        assert!(!m.contains([1.5, 1.0, 1.5]) && !m.contains([0.5, -0.1, 1.5]) && !m.contains([0.5, 1.0, 3.2]));
        assert!((m.distance([0.5, 1.0, 1.5]) - 0.5).abs() < 1e-12);
        assert!((m.distance([0.2, 1.9, 1.5]) - 0.1).abs() < 1e-12);
        assert!((m.distance([2.0, 1.0, 1.5]) - 1.0).abs() < 1e-12);
        assert!((m.distance([2.0, 3.0, 4.0]) - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn binary_reads_as_ascii() {
        let m = cube();
        let mut b = vec![0u8; 80];
        b.extend((m.triangles.len() as u32).to_le_bytes());
        for t in &m.triangles {
            b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
            for v in t {
                b.extend(v.iter().flat_map(|&x| (x as f32).to_le_bytes()));
            }
            b.extend([0u8; 2]);
        }
        let m2 = Mesh::parse(Path::new("c.stl"), &b).unwrap();
        assert_eq!(m2.triangles, m.triangles);
    }

    #[test]
    fn an_open_mesh_is_refused() {
        let text = box_stl([0.0; 3], [1.0; 3]);
        let cut = text.rfind("  facet").unwrap();
        let e = format!(
            "{:#}",
            Mesh::parse(Path::new("c.stl"), format!("{}endsolid\n", &text[..cut]).as_bytes()).unwrap_err()
        );
        assert!(e.contains("not a closed solid") && e.contains("close the mesh"), "{e}");
    }

    #[test]
    fn a_bad_vertex_names_its_line() {
        let text = box_stl([0.0; 3], [1.0; 3]).replacen("vertex 0 0 0", "vertex 0 zero 0", 1);
        let e = format!("{:#}", Mesh::parse(Path::new("c.stl"), text.as_bytes()).unwrap_err());
        assert!(e.contains("c.stl:4") && e.contains("coordinate 2") && e.contains("`zero`"), "{e}");
        let e = format!("{:#}", Mesh::parse(Path::new("c.stl"), b"hello").unwrap_err());
        assert!(e.contains("starts with `solid`"), "{e}");
    }
}
