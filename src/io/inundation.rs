//! The inundation maps on disk, as a GIS and an engineer take them: in 3D
//! ESRI ASCII grids (`max_depth.asc`, `max_speed.asc`, `max_rise.asc`,
//! NODATA where never wet) and PNG maps with a colour bar; in 2D a CSV
//! profile (x, ground, maximum depth, speed and rise) and its plot.
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context as _, Result};

use super::image::Image;
use super::plot::{LinePlot, Series};
use crate::render::Colormap;
use crate::sph::Maps;

pub const NODATA: f64 = -9999.0;

/// Writes the maps into `dir` (created); 3D maps when `ny` > 1.
pub fn write_maps(dir: &Path, maps: &Maps) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    if maps.ny > 1 {
        write_asc(&dir.join("max_depth.asc"), maps, &maps.depth)?;
        write_asc(&dir.join("max_speed.asc"), maps, &maps.speed)?;
        write_asc(&dir.join("max_rise.asc"), maps, &maps.rise)?;
        map_png(maps, &maps.depth, "max flow depth [m]").save_png(&dir.join("max_depth.png"))?;
        map_png(maps, &maps.speed, "max flow speed [m/s]").save_png(&dir.join("max_speed.png"))?;
        map_png(maps, &maps.rise, "max rise [m]").save_png(&dir.join("max_rise.png"))?;
        return Ok(());
    }
    let mut csv = String::from("x,ground,max_depth,max_speed,max_rise\n");
    for i in 0..maps.nx {
        let x = maps.x0 + i as f64 * maps.cell;
        writeln!(csv, "{x:.6},{:.6},{:.6},{:.6},{:.6}", maps.ground[i], maps.depth[i], maps.speed[i], maps.rise[i])?;
    }
    let path = dir.join("max_depth.csv");
    super::atomic::write(&path, csv.as_bytes())?;
    let series = |name: &str, rgb, v: &[f64]| Series {
        name: name.into(),
        rgb,
        points: (0..maps.nx).map(|i| (maps.x0 + i as f64 * maps.cell, v[i])).filter(|p| p.1.is_finite()).collect(),
    };
    LinePlot {
        title: "inundation: maximum over the run".into(),
        x_label: "x [m]".into(),
        y_label: "depth [m], speed [m/s]".into(),
        series: vec![
            series("max depth", [31, 119, 180], &maps.depth),
            series("max speed", [214, 39, 40], &maps.speed),
            series("max rise", [44, 160, 44], &maps.rise),
        ],
    }
    .save(&dir.join("max_depth.png"))
}

/// An ESRI ASCII grid of `values` (cell centres; first row northernmost).
pub fn write_asc(path: &Path, maps: &Maps, values: &[f64]) -> Result<()> {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcenter {}\nyllcenter {}\ncellsize {}\nNODATA_value {NODATA}\n",
        maps.nx, maps.ny, maps.x0, maps.y0, maps.cell
    );
    for j in (0..maps.ny).rev() {
        let row: Vec<String> = (0..maps.nx)
            .map(|i| values[j * maps.nx + i])
            .map(|v| if v.is_nan() { format!("{NODATA}") } else { format!("{v:.5}") })
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    super::atomic::write(path, s.as_bytes())
}

/// North up, never-wet cells light grey, viridis from 0 to the largest
/// value, a colour bar with its range and `label`.
fn map_png(maps: &Maps, values: &[f64], label: &str) -> Image {
    let scale = (900 / maps.nx.max(maps.ny)).clamp(1, 16) as i64;
    let (w, h) = (maps.nx as i64 * scale, maps.ny as i64 * scale);
    let bar = 90;
    let mut img = Image::new((w + bar + 20) as u32, (h + 40).max(200) as u32, [255, 255, 255]);
    let top = values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max).max(1e-9);
    for j in 0..maps.ny {
        for i in 0..maps.nx {
            let v = values[j * maps.nx + i];
            let c = if v.is_nan() { [220, 220, 220] } else { rgb(Colormap::Viridis.at(v / top)) };
            let (px, py) = (i as i64 * scale, (maps.ny - 1 - j) as i64 * scale + 30);
            for dy in 0..scale {
                for dx in 0..scale {
                    img.put(px + dx, py + dy, c);
                }
            }
        }
    }
    img.text(label, 0, 8, 2, false, [0, 0, 0]);
    let (bx, by, bh) = (w + 20, 30, (h - 10).max(100));
    for y in 0..bh {
        let c = rgb(Colormap::Viridis.at(1.0 - y as f64 / bh as f64));
        for x in 0..20 {
            img.put(bx + x, by + y, c);
        }
    }
    img.text(&format!("{top:.3}"), bx + 24, by, 1, false, [0, 0, 0]);
    img.text("0", bx + 24, by + bh - 8, 1, false, [0, 0, 0]);
    img
}

fn rgb(c: [f64; 3]) -> [u8; 3] {
    c.map(|x| (x * 255.0).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::terrain::Dem;

    /// The grid reads back through the terrain parser: same layout, same
    /// values, NODATA where never wet.
    #[test]
    fn asc_maps_read_back_as_terrain_grids() {
        let maps = Maps {
            x0: 0.25,
            y0: -1.0,
            cell: 0.5,
            nx: 3,
            ny: 2,
            ground: vec![0.0; 6],
            depth: vec![0.1, 0.2, f64::NAN, 0.4, 0.5, 0.6],
            speed: vec![0.0; 6],
            rise: vec![0.0; 6],
        };
        let dir = std::env::temp_dir().join("wgsph-asc-test");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("d.asc");
        write_asc(&path, &maps, &maps.depth).unwrap();
        let dem = Dem::load(&path).unwrap();
        assert_eq!((dem.ncols, dem.nrows, dem.x0, dem.y0, dem.cellsize), (3, 2, 0.25, -1.0, 0.5));
        for k in 0..6 {
            let (a, b) = (dem.z[k], maps.depth[k]);
            assert!((a.is_nan() && b.is_nan()) || (a - b).abs() < 1e-9, "{k}: {a} vs {b}");
        }
    }
}
