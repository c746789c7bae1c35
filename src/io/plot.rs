//! Line plots to PNG (validation figures): axes with ticks and labels,
//! one colour per series, a legend. Pure CPU, no fonts needed.
use std::path::Path;

use anyhow::Result;

use super::font::text_width;
use super::image::Image;

pub struct Series {
    pub name: String,
    pub rgb: [u8; 3],
    pub points: Vec<(f64, f64)>,
}

pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// About five round tick values covering lo..hi.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    out
}

fn label(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

impl LinePlot {
    pub fn render(&self, width: u32, height: u32) -> Image {
        let mut img = Image::new(width, height, [255, 255, 255]);
        let (l, r, t, b) = (80.0, 20.0, 40.0, 60.0);
        let (pw, ph) = (width as f64 - l - r, height as f64 - t - b);
        let pts = self.series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        let (y0, y1) = (y0 - pad, y1 + pad);
        let (x1, y1) = (x1.max(x0 + 1e-9), y1.max(y0 + 1e-9));
        let sx = |x: f64| l + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| t + ph - (y - y0) / (y1 - y0) * ph;
        let grey = [200, 200, 200];
        let black = [0, 0, 0];
        for v in ticks(x0, x1) {
            img.line((sx(v), t), (sx(v), t + ph), grey, 1);
            let s = label(v);
            img.text(&s, sx(v) as i64 - text_width(&s, 2) as i64 / 2, (t + ph + 8.0) as i64, 2, false, black);
        }
        for v in ticks(y0, y1) {
            img.line((l, sy(v)), (l + pw, sy(v)), grey, 1);
            let s = label(v);
            img.text(&s, (l - 8.0) as i64 - text_width(&s, 2) as i64, sy(v) as i64 - 7, 2, false, black);
        }
        for (a, bb) in [
            ((l, t), (l + pw, t)),
            ((l, t + ph), (l + pw, t + ph)),
            ((l, t), (l, t + ph)),
            ((l + pw, t), (l + pw, t + ph)),
        ] {
            img.line(a, bb, black, 1);
        }
        for s in &self.series {
            for w in s.points.windows(2) {
                let (a, c) = (w[0], w[1]);
                if a.0.is_finite() && a.1.is_finite() && c.0.is_finite() && c.1.is_finite() {
                    img.line((sx(a.0), sy(a.1)), (sx(c.0), sy(c.1)), s.rgb, 2);
                }
            }
        }
        img.text(&self.title, l as i64, 12, 2, false, black);
        img.text(
            &self.x_label,
            (l + pw / 2.0) as i64 - text_width(&self.x_label, 2) as i64 / 2,
            height as i64 - 24,
            2,
            false,
            black,
        );
        img.text(&self.y_label, 8, (t + ph / 2.0) as i64 + text_width(&self.y_label, 2) as i64 / 2, 2, true, black);
        // Legend, top right.
        let mut y = t as i64 + 10;
        for s in &self.series {
            let x = (l + pw) as i64 - 20 - text_width(&s.name, 2) as i64 - 40;
            img.line((x as f64, y as f64 + 7.0), (x as f64 + 30.0, y as f64 + 7.0), s.rgb, 3);
            img.text(&s.name, x + 36, y, 2, false, black);
            y += 22;
        }
        img
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        self.render(800, 480).save_png(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(0.0, 1.0);
        assert_eq!(t.len(), 6);
        assert!(t.iter().zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]).all(|(a, b)| (a - b).abs() < 1e-12), "{t:?}");
        let t = ticks(-3.2, 7.9);
        assert!(t.first().unwrap() >= &-3.2 && t.last().unwrap() <= &7.9 && t.len() >= 4);
    }

    #[test]
    fn series_are_drawn_in_their_colour() {
        let plot = LinePlot {
            title: "T".into(),
            x_label: "X".into(),
            y_label: "Y".into(),
            series: vec![Series { name: "A".into(), rgb: [255, 0, 0], points: vec![(0.0, 0.0), (1.0, 1.0)] }],
        };
        let img = plot.render(200, 200);
        let red = img.rgb.chunks(3).filter(|p| p == &[255, 0, 0]).count();
        assert!(red > 100, "{red} red pixels");
    }
}
