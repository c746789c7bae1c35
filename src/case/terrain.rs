//! Terrain for `[[wall]] type = "terrain"`: a ground surface z(x) from a 2D
//! profile (polyline) or z(x, y) from an ESRI ASCII grid (`.asc`, what every
//! GIS exports) or an `x y z` point file on a regular grid (`.xyz`, `.txt`,
//! `.csv`: what survey and GIS tools export as points), and the height
//! queries the particle builder needs. A malformed grid is refused with the
//! file, the line and the fix.
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context as _, Result};

/// An ESRI ASCII grid: values at cell centres, the first data row the
/// northernmost (largest y).
#[derive(Debug, Clone, PartialEq)]
pub struct Dem {
    pub path: PathBuf,
    pub ncols: usize,
    pub nrows: usize,
    /// Centre of the south-west cell.
    pub x0: f64,
    pub y0: f64,
    pub cellsize: f64,
    /// Row-major from the south (row 0 = smallest y); NaN where NODATA.
    pub z: Vec<f64>,
}

fn fail<T>(path: &Path, line: usize, what: String) -> Result<T> {
    bail!("{}:{line}: {what}", path.display())
}

impl Dem {
    /// An `.asc` grid or an `x y z` point file, by the file's extension.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read terrain grid {}", path.display()))?;
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "asc" => Self::parse(path, &text),
            "xyz" | "txt" | "csv" => Self::parse_points(path, &text),
            _ => bail!(
                "{}: unknown terrain file type: use an ESRI ASCII grid (.asc) or an x y z point file (.xyz, .txt, .csv)",
                path.display()
            ),
        }
    }

    /// An `x y z` point file: one point a line (spaces, tabs or commas
    /// between the numbers; `#` comments and a header line of words
    /// skipped), the points of a regular grid with square cells in any
    /// order. Every grid point must be there exactly once.
    pub fn parse_points(path: &Path, text: &str) -> Result<Self> {
        let points: Vec<(usize, [f64; 3])> = super::table::rows(path, text, "x y z", "a point file")?
            .into_iter()
            .map(|(no, r)| (no, [r[0], r[1], r[2]]))
            .collect();
        ensure!(points.len() >= 4, "{}: {} points: a grid needs at least 2 x 2", path.display(), points.len());
        // The distinct coordinates along each axis, and their spacing.
        let axis = |a: usize| -> Result<(f64, f64, usize)> {
            let mut v: Vec<f64> = points.iter().map(|(_, p)| p[a]).collect();
            v.sort_by(f64::total_cmp);
            let span = v[v.len() - 1] - v[0];
            let tol = 1e-6 * span.max(1.0);
            v.dedup_by(|b, a| (*b - *a).abs() <= tol);
            let name = ["x", "y"][a];
            ensure!(v.len() >= 2, "{}: every point has the same {name}: a grid needs two or more", path.display());
            // The mean step, to 12 digits: the coordinates are decimals, and
            // their f64 differences carry rounding the grid should not.
            let first = v[1] - v[0];
            for w in v.windows(2) {
                if ((w[1] - w[0]) - first).abs() > 1e-6 * first {
                    let no = points.iter().find(|(_, p)| (p[a] - w[1]).abs() <= tol).map_or(0, |(no, _)| *no);
                    return fail(
                        path,
                        no,
                        format!(
                            "non-uniform spacing in {name}: {} after {} (step {first}): resample the points to a regular grid",
                            w[1], w[0]
                        ),
                    );
                }
            }
            let step = (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64;
            Ok((v[0], format!("{step:.11e}").parse().unwrap_or(step), v.len()))
        };
        let (x0, dx, ncols) = axis(0)?;
        let (y0, dy, nrows) = axis(1)?;
        if (dx - dy).abs() > 1e-6 * dx {
            bail!("{}: non-uniform spacing dx = {dx}, dy = {dy}: resample the points to square cells", path.display());
        }
        let mut z = vec![f64::NAN; ncols * nrows];
        for &(no, [x, y, h]) in &points {
            let (c, r) = (((x - x0) / dx).round() as usize, ((y - y0) / dy).round() as usize);
            let k = r * ncols + c;
            if !z[k].is_nan() {
                return fail(path, no, format!("a second point at ({x}, {y}): keep one height per grid point"));
            }
            z[k] = h;
        }
        if let Some(k) = z.iter().position(|h| h.is_nan()) {
            let (x, y) = (x0 + (k % ncols) as f64 * dx, y0 + (k / ncols) as f64 * dy);
            bail!(
                "{}: {} of the {ncols} x {nrows} grid points are missing, the first at ({x}, {y}): give every point of the grid",
                path.display(),
                z.iter().filter(|h| h.is_nan()).count()
            );
        }
        Ok(Self { path: path.to_path_buf(), ncols, nrows, x0, y0, cellsize: dx, z })
    }

    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut lines =
            text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty()).peekable();
        let mut header = std::collections::BTreeMap::new();
        // Header lines start with a letter; the data starts at the first that does not.
        while let Some(&(no, line)) = lines.peek() {
            let mut words = line.split_whitespace();
            let key = words.next().unwrap_or("");
            if !key.starts_with(|c: char| c.is_ascii_alphabetic()) {
                break;
            }
            let key = key.to_ascii_lowercase();
            let Some(value) = words.next() else {
                return fail(path, no, format!("header `{key}` has no value: write `{key} <number>`"));
            };
            let Ok(value) = value.parse::<f64>() else {
                return fail(path, no, format!("header `{key}` has the value `{value}`, not a number"));
            };
            if words.next().is_some() {
                return fail(path, no, format!("header `{key}` has more than one value"));
            }
            const KNOWN: [&str; 10] = [
                "ncols",
                "nrows",
                "xllcorner",
                "yllcorner",
                "xllcenter",
                "yllcenter",
                "cellsize",
                "nodata_value",
                "dx",
                "dy",
            ];
            if !KNOWN.contains(&key.as_str()) {
                return fail(path, no, format!("unknown header `{key}`: an ESRI ASCII grid has {KNOWN:?}"));
            }
            header.insert(key, (no, value));
            lines.next();
        }
        let get = |k: &str| header.get(k).copied();
        let need = |k: &str| -> Result<(usize, f64)> {
            get(k).with_context(|| format!("{}: the header lacks `{k}`", path.display()))
        };
        let count = |k: &str| -> Result<usize> {
            let (no, v) = need(k)?;
            if !(v >= 1.0 && v.fract() == 0.0) {
                return fail(path, no, format!("`{k}` must be a positive whole number, got {v}"));
            }
            Ok(v as usize)
        };
        let (ncols, nrows) = (count("ncols")?, count("nrows")?);
        // Each value takes at least two characters (a digit and a space).
        if ncols.checked_mul(nrows).is_none_or(|n| n > text.len() / 2 + 1) {
            let no = need("ncols")?.0;
            return fail(path, no, format!("ncols x nrows = {ncols} x {nrows} values, more than the file can hold"));
        }
        let cellsize = match (get("cellsize"), get("dx"), get("dy")) {
            (Some((_, c)), None, None) => c,
            (None, Some((no, dx)), Some((_, dy))) => {
                if (dx - dy).abs() > 1e-9 * dx.abs() {
                    return fail(
                        path,
                        no,
                        format!("non-uniform spacing dx = {dx}, dy = {dy}: resample the grid to square cells"),
                    );
                }
                dx
            }
            _ => bail!("{}: the header needs `cellsize` (or equal `dx` and `dy`)", path.display()),
        };
        ensure!(
            cellsize > 0.0 && cellsize.is_finite(),
            "{}: cellsize must be positive, got {cellsize}",
            path.display()
        );
        let origin = |axis: &str| -> Result<f64> {
            match (get(&format!("{axis}llcorner")), get(&format!("{axis}llcenter"))) {
                (Some((_, c)), None) => Ok(c + 0.5 * cellsize),
                (None, Some((_, c))) => Ok(c),
                _ => bail!("{}: the header needs one of `{axis}llcorner` or `{axis}llcenter`", path.display()),
            }
        };
        let (x0, y0) = (origin("x")?, origin("y")?);
        let nodata = get("nodata_value").map(|(_, v)| v);
        let mut z = vec![f64::NAN; ncols * nrows];
        let mut row = 0;
        for (no, line) in lines {
            if row == nrows {
                return fail(path, no, format!("more data rows than nrows = {nrows}"));
            }
            let values: Vec<&str> = line.split_whitespace().collect();
            if values.len() != ncols {
                return fail(path, no, format!("{} values in this row, ncols = {ncols}", values.len()));
            }
            // File rows run north to south.
            let r = nrows - 1 - row;
            for (c, v) in values.iter().enumerate() {
                let Ok(v) = v.parse::<f64>() else {
                    return fail(path, no, format!("value {} is `{v}`, not a number", c + 1));
                };
                z[r * ncols + c] = if Some(v) == nodata { f64::NAN } else { v };
            }
            row += 1;
        }
        ensure!(row == nrows, "{}: {row} data rows, nrows = {nrows}", path.display());
        Ok(Self { path: path.to_path_buf(), ncols, nrows, x0, y0, cellsize, z })
    }

    /// Ground height at (x, y): bilinear between cell centres, clamped at
    /// the grid's edges; NaN where a NODATA cell takes part.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let fx = ((x - self.x0) / self.cellsize).clamp(0.0, (self.ncols - 1) as f64);
        let fy = ((y - self.y0) / self.cellsize).clamp(0.0, (self.nrows - 1) as f64);
        let (i, j) = (
            (fx.floor() as usize).min(self.ncols.saturating_sub(2)),
            (fy.floor() as usize).min(self.nrows.saturating_sub(2)),
        );
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let at = |c: usize, r: usize| self.z[r.min(self.nrows - 1) * self.ncols + c.min(self.ncols - 1)];
        let a = at(i, j) * (1.0 - tx) + at(i + 1, j) * tx;
        let b = at(i, j + 1) * (1.0 - tx) + at(i + 1, j + 1) * tx;
        a * (1.0 - ty) + b * ty
    }
}

/// What a terrain's numbers are (`values` of a terrain wall).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Values {
    /// Heights, z up.
    #[default]
    Elevation,
    /// Depths below a datum, positive down (negative above it): what
    /// bathymetry files give.
    Depth,
}

impl Values {
    /// The elevation of `value` with the datum at z = `offset`.
    pub fn elevation(self, value: f64, offset: f64) -> f64 {
        match self {
            Values::Elevation => offset + value,
            Values::Depth => offset - value,
        }
    }
}

/// The ground a case stands on, as elevations.
#[derive(Debug, Clone)]
pub enum Ground {
    Profile(Vec<[f64; 2]>),
    Grid(Dem),
}

impl Ground {
    /// A terrain wall's ground: its profile or grid file, its values
    /// turned into elevations.
    pub fn load(profile: Option<&[[f64; 2]]>, grid: Option<&Path>, values: Values, offset: f64) -> Result<Self> {
        let z = |v: f64| values.elevation(v, offset);
        Ok(match (profile, grid) {
            (Some(points), _) => Ground::Profile(points.iter().map(|p| [p[0], z(p[1])]).collect()),
            (_, Some(path)) => {
                let mut dem = Dem::load(path)?;
                // NODATA stays NaN.
                dem.z.iter_mut().for_each(|h| *h = z(*h));
                Ground::Grid(dem)
            }
            _ => bail!("a terrain wall needs a `profile` or a `grid`"),
        })
    }

    /// Height at horizontal position `at` (x in 2D, x and y in 3D).
    pub fn height(&self, at: &[f64]) -> f64 {
        match self {
            Ground::Profile(points) => profile_height(points, at[0]),
            Ground::Grid(dem) => dem.height(at[0], at[1]),
        }
    }
}

/// Ground height of a 2D profile at x: linear between its points (x
/// increasing), clamped beyond the ends.
pub fn profile_height(points: &[[f64; 2]], x: f64) -> f64 {
    let k = points.partition_point(|p| p[0] <= x);
    if k == 0 {
        return points[0][1];
    }
    if k == points.len() {
        return points[k - 1][1];
    }
    let (a, b) = (points[k - 1], points[k]);
    a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "ncols 3\nnrows 2\nxllcorner 0.0\nyllcorner 10.0\ncellsize 2.0\nNODATA_value -9999\n\
                        1 2 3\n4 5 -9999\n";

    fn err(text: &str) -> String {
        format!("{:#}", Dem::parse(Path::new("t.asc"), text).unwrap_err())
    }

    #[test]
    fn reads_a_grid_south_row_first() {
        let d = Dem::parse(Path::new("t.asc"), GOOD).unwrap();
        assert_eq!((d.ncols, d.nrows, d.x0, d.y0, d.cellsize), (3, 2, 1.0, 11.0, 2.0));
        // The last file row is the southern one.
        assert_eq!(&d.z[..2], &[4.0, 5.0]);
        assert!(d.z[2].is_nan());
        assert_eq!(&d.z[3..], &[1.0, 2.0, 3.0]);
        // Bilinear between centres, clamped outside.
        assert_eq!(d.height(1.0, 11.0), 4.0);
        assert_eq!(d.height(2.0, 12.0), 0.25 * (4.0 + 5.0 + 1.0 + 2.0));
        assert_eq!(d.height(-5.0, 100.0), 1.0);
        assert!(d.height(5.0, 11.0).is_nan());
        let centred = GOOD.replace("xllcorner 0.0", "xllcenter 1.0").replace("yllcorner 10.0", "yllcenter 11.0");
        assert_eq!(Dem::parse(Path::new("t.asc"), &centred).unwrap().x0, 1.0);
    }

    #[test]
    fn a_missing_header_key_is_named() {
        assert!(err(&GOOD.replace("nrows 2\n", "")).contains("lacks `nrows`"));
    }

    #[test]
    fn a_bad_header_value_names_its_line() {
        let e = err(&GOOD.replace("cellsize 2.0", "cellsize two"));
        assert!(e.contains("t.asc:5") && e.contains("not a number"), "{e}");
    }

    #[test]
    fn an_unknown_header_is_refused() {
        let e = err(&GOOD.replace("cellsize 2.0", "cellsize 2.0\nzscale 1"));
        assert!(e.contains("t.asc:6") && e.contains("unknown header `zscale`"), "{e}");
    }

    #[test]
    fn a_short_row_names_its_line_and_count() {
        let e = err(&GOOD.replace("4 5 -9999", "4 5"));
        assert!(e.contains("t.asc:8") && e.contains("2 values in this row, ncols = 3"), "{e}");
    }

    #[test]
    fn a_non_numeric_value_is_named() {
        let e = err(&GOOD.replace("1 2 3", "1 x 3"));
        assert!(e.contains("t.asc:7") && e.contains("value 2 is `x`"), "{e}");
    }

    #[test]
    fn too_few_or_too_many_rows_are_refused() {
        assert!(err(&GOOD.replace("4 5 -9999\n", "")).contains("1 data rows, nrows = 2"));
        assert!(err(&format!("{GOOD}7 8 9\n")).contains("more data rows than nrows = 2"));
    }

    #[test]
    fn non_uniform_spacing_is_refused() {
        let e = err(&GOOD.replace("cellsize 2.0", "dx 2.0\ndy 3.0"));
        assert!(e.contains("non-uniform spacing") && e.contains("resample"), "{e}");
    }

    #[test]
    fn a_non_positive_size_is_refused() {
        assert!(err(&GOOD.replace("cellsize 2.0", "cellsize -1")).contains("cellsize must be positive"));
        assert!(err(&GOOD.replace("ncols 3", "ncols 2.5")).contains("positive whole number"));
    }

    const POINTS: &str = "# survey\nx y z\n3 11 3\n1 11 1\n5 11 2\n1 13 4\n3 13 5\n5 13 6\n";

    fn points_err(text: &str) -> String {
        format!("{:#}", Dem::parse_points(Path::new("t.xyz"), text).unwrap_err())
    }

    #[test]
    fn reads_a_point_file_in_any_order() {
        let d = Dem::parse_points(Path::new("t.xyz"), POINTS).unwrap();
        assert_eq!((d.ncols, d.nrows, d.x0, d.y0, d.cellsize), (3, 2, 1.0, 11.0, 2.0));
        assert_eq!(d.z, vec![1.0, 3.0, 2.0, 4.0, 5.0, 6.0]);
        // Commas and tabs separate too; the same grid as an .asc.
        let csv = POINTS.replace(' ', ",").replacen(",", "\t", 3);
        assert_eq!(Dem::parse_points(Path::new("t.csv"), &csv).unwrap().z, d.z);
        let asc = "ncols 3\nnrows 2\nxllcenter 1\nyllcenter 11\ncellsize 2\n4 5 6\n1 3 2\n";
        assert_eq!(Dem::parse(Path::new("t.asc"), asc).unwrap().z, d.z);
    }

    /// The shipped bowl grid written as points, last row first, reads back
    /// as the same grid.
    #[test]
    fn the_bowl_as_points_is_the_bowl() {
        let asc = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/terrain/bowl.asc"));
        let d = Dem::load(asc).unwrap();
        let mut text = String::from("x,y,z\n");
        for k in (0..d.z.len()).rev() {
            let (x, y) = (d.x0 + (k % d.ncols) as f64 * d.cellsize, d.y0 + (k / d.ncols) as f64 * d.cellsize);
            text += &format!("{x},{y},{}\n", d.z[k]);
        }
        let p = Dem::parse_points(Path::new("bowl.csv"), &text).unwrap();
        assert_eq!((p.ncols, p.nrows), (d.ncols, d.nrows));
        assert!((p.x0 - d.x0).abs() < 1e-12 && (p.y0 - d.y0).abs() < 1e-12 && (p.cellsize - d.cellsize).abs() < 1e-12);
        assert_eq!(p.z, d.z);
    }

    #[test]
    fn a_point_file_line_with_two_values_is_named() {
        let e = points_err(&POINTS.replace("5 11 2", "5 11"));
        assert!(e.contains("t.xyz:5") && e.contains("2 values on this line"), "{e}");
    }

    #[test]
    fn a_point_file_value_that_is_no_number_is_named() {
        let e = points_err(&POINTS.replace("5 11 2", "5 11 two"));
        assert!(e.contains("t.xyz:5") && e.contains("value 3 is `two`"), "{e}");
    }

    #[test]
    fn a_missing_grid_point_is_named() {
        let e = points_err(&POINTS.replace("3 13 5\n", ""));
        assert!(e.contains("1 of the 3 x 2 grid points are missing, the first at (3, 13)"), "{e}");
    }

    #[test]
    fn a_duplicate_grid_point_is_refused() {
        let e = points_err(&format!("{POINTS}1 13 9\n"));
        assert!(e.contains("t.xyz:9") && e.contains("a second point at (1, 13)"), "{e}");
    }

    #[test]
    fn non_uniform_point_spacing_is_refused() {
        let e = points_err(&POINTS.replace("5 11 2", "6 11 2").replace("5 13 6", "6 13 6"));
        assert!(e.contains("non-uniform spacing in x: 6 after 3") && e.contains("resample"), "{e}");
        let e = points_err(&POINTS.replace(" 13 ", " 14 "));
        assert!(e.contains("dx = 2, dy = 3") && e.contains("square cells"), "{e}");
    }

    #[test]
    fn an_unknown_terrain_file_type_is_refused() {
        let dir = std::env::temp_dir().join("wgsph-terrain-type");
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("ground.tif");
        std::fs::write(&f, "x").unwrap();
        let e = format!("{:#}", Dem::load(&f).unwrap_err());
        assert!(e.contains("unknown terrain file type") && e.contains(".xyz"), "{e}");
    }

    #[test]
    fn profiles_interpolate_and_clamp() {
        let p = [[0.0, 1.0], [2.0, 3.0], [4.0, 3.0]];
        assert_eq!(profile_height(&p, -1.0), 1.0);
        assert_eq!(profile_height(&p, 1.0), 2.0);
        assert_eq!(profile_height(&p, 3.0), 3.0);
        assert_eq!(profile_height(&p, 9.0), 3.0);
    }
}
