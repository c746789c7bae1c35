//! An RGB canvas with lines and bitmap text, saved as PNG: what plots and
//! rendered frames are drawn into.
use std::path::Path;

use anyhow::Result;

use super::font::draw_text;

/// Canvas of RGB pixels.
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Self {
        Self { width, height, rgb: background.repeat((width * height) as usize) }
    }

    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// A line `thick` pixels wide (DDA).
    pub fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 3], thick: i64) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (x, y) = ((x0 + t * (x1 - x0)).round() as i64, (y0 + t * (y1 - y0)).round() as i64);
            for d in 0..thick {
                self.put(x, y + d - thick / 2, c);
                self.put(x + d - thick / 2, y, c);
            }
        }
    }

    pub fn text(&mut self, s: &str, x: i64, y: i64, scale: u32, vertical: bool, c: [u8; 3]) {
        let mut pixels = Vec::new();
        draw_text(s, x, y, scale, vertical, |px, py| pixels.push((px, py)));
        for (px, py) in pixels {
            self.put(px, py, c);
        }
    }

    pub fn save_png(&self, path: &Path) -> Result<()> {
        super::atomic::write_with(path, |out| {
            let mut enc = png::Encoder::new(out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            // Frames are written during the run: fast deflate, about 3x quicker than the default level.
            enc.set_compression(png::Compression::Fast);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.rgb)?;
            // finish() reports what a drop would swallow (a full disk).
            w.finish()?;
            Ok(())
        })
    }
}
