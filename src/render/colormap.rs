//! Perceptual colormaps as 256-entry tables: viridis and magma from their
//! published polynomial fits, and a blue-white-red diverging map.

use crate::case::Colormap;

fn poly(c: &[[f64; 3]; 7], t: f64) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        *o = c.iter().rev().fold(0.0, |acc, ci| acc * t + ci[k]);
    }
    out
}

const VIRIDIS: [[f64; 3]; 7] = [
    [0.277_727_327_223_417_7, 0.005_407_344_544_966_578, 0.334_099_805_335_306_1],
    [0.105_093_043_108_577_4, 1.404_613_529_898_575, 1.384_590_162_594_685],
    [-0.330_861_828_725_556_3, 0.214_847_559_468_213, 0.095_095_163_028_236_59],
    [-4.634_230_498_983_486, -5.799_100_973_351_585, -19.332_440_956_279_87],
    [6.228_269_936_347_081, 14.179_933_366_805_09, 56.690_552_600_681_05],
    [4.776_384_997_670_288, -13.745_145_377_746_01, -65.353_032_633_372_34],
    [-5.435_455_855_934_631, 4.645_852_612_178_535, 26.312_435_249_583_2],
];

const MAGMA: [[f64; 3]; 7] = [
    [-0.002_136_485_053_939_582, -0.000_749_655_052_795_221, -0.005_386_127_855_323_933],
    [0.251_660_540_737_164_2, 0.677_523_243_683_766_8, 2.494_026_599_312_351],
    [8.353_717_279_216_625, -3.577_719_514_958_484, 0.314_467_903_013_257_3],
    [-27.668_733_085_768_66, 14.264_730_780_965_33, -13.649_213_188_139_22],
    [52.176_139_812_340_68, -27.943_606_071_683_51, 12.944_169_442_383_94],
    [-50.768_525_364_735_88, 29.046_582_821_272_91, 4.234_152_993_845_98],
    [18.655_705_065_918_83, -11.489_773_519_977_11, -5.601_961_508_734_096],
];

impl Colormap {
    /// RGB in 0..1 at t in 0..1.
    pub fn at(self, t: f64) -> [f64; 3] {
        let t = t.clamp(0.0, 1.0);
        let c = match self {
            Colormap::Viridis => poly(&VIRIDIS, t),
            Colormap::Magma => poly(&MAGMA, t),
            Colormap::Coolwarm => {
                let (a, m, b) = ([0.230, 0.299, 0.754], [0.865, 0.865, 0.865], [0.706, 0.016, 0.150]);
                let (from, to, s) = if t < 0.5 { (a, m, 2.0 * t) } else { (m, b, 2.0 * t - 1.0) };
                [0, 1, 2].map(|k| from[k] + s * (to[k] - from[k]))
            }
        };
        c.map(|x| x.clamp(0.0, 1.0))
    }

    /// The 256-entry table the shader reads (RGBA, alpha 1).
    pub fn table(self) -> Vec<[f32; 4]> {
        (0..256).map(|i| self.at(i as f64 / 255.0)).map(|c| [c[0] as f32, c[1] as f32, c[2] as f32, 1.0]).collect()
    }

    /// Entry `i` as 8-bit RGB, as it lands in an Rgba8Unorm image.
    pub fn rgb8(self, i: usize) -> [u8; 3] {
        let c = self.table()[i];
        [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        let lo = Colormap::Viridis.rgb8(0);
        let hi = Colormap::Viridis.rgb8(255);
        assert!(lo[2] > lo[1] && lo[0] > 50 && lo[0] < 90, "{lo:?}");
        assert!(hi[0] > 230 && hi[1] > 200 && hi[2] < 60, "{hi:?}");
        // Perceptual maps brighten monotonically.
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        for cm in [Colormap::Viridis, Colormap::Magma] {
            for i in 1..256 {
                assert!(lum(cm.rgb8(i)) + 1.5 >= lum(cm.rgb8(i - 1)), "{cm:?} at {i}");
            }
        }
    }
}
