//! Deterministic reductions against f64 sums and exact max/min; the bench's
//! copy kernel against its input.
use wgsph::linalg::{Reducer, Reduction};

use crate::common::{gpu, Rng};

#[test]
fn reductions_match_the_reference_and_repeat_bit_for_bit() {
    let gpu = gpu();
    let mut rng = Rng::fresh("reduce");
    for n in [0usize, 1, 2, 255, 1023, 1024, 1025, 4097, 300_000, 1_100_000] {
        let a: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let b: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let ba = gpu.storage_init("a", &a).unwrap();
        let bb = gpu.storage_init("b", &b).unwrap();
        let r = Reducer::new(gpu, n as u32).unwrap();

        let sum = r.compute(gpu, Reduction::Sum, &ba, None).unwrap();
        let want: f64 = a.iter().map(|&x| x as f64).sum();
        let abs: f64 = a.iter().map(|&x| x.abs() as f64).sum();
        assert!((sum as f64 - want).abs() <= 1e-6 * abs + 1e-30, "n={n}: sum {sum} vs {want}");

        let dot = r.compute(gpu, Reduction::Dot, &ba, Some(&bb)).unwrap();
        let want: f64 = a.iter().zip(&b).map(|(&x, &y)| x as f64 * y as f64).sum();
        let abs: f64 = a.iter().zip(&b).map(|(&x, &y)| (x as f64 * y as f64).abs()).sum();
        assert!((dot as f64 - want).abs() <= 1e-6 * abs + 1e-30, "n={n}: dot {dot} vs {want}");

        let norm2 = r.compute(gpu, Reduction::Dot, &ba, None).unwrap();
        let want: f64 = a.iter().map(|&x| x as f64 * x as f64).sum();
        assert!((norm2 as f64 - want).abs() <= 1e-6 * want + 1e-30, "n={n}: norm² {norm2} vs {want}");

        let max = r.compute(gpu, Reduction::Max, &ba, None).unwrap();
        let min = r.compute(gpu, Reduction::Min, &ba, None).unwrap();
        assert_eq!(max, a.iter().copied().fold(-f32::MAX, f32::max), "n={n}: max");
        assert_eq!(min, a.iter().copied().fold(f32::MAX, f32::min), "n={n}: min");

        // Same inputs, same bits.
        for _ in 0..3 {
            assert_eq!(r.compute(gpu, Reduction::Sum, &ba, None).unwrap().to_bits(), sum.to_bits(), "n={n}");
            assert_eq!(r.compute(gpu, Reduction::Dot, &ba, Some(&bb)).unwrap().to_bits(), dot.to_bits(), "n={n}");
        }
    }
}

/// The bench's copy kernel, for an odd element count.
#[test]
fn copy_kernel_copies() {
    let gpu = gpu();
    let mut rng = Rng::fresh("copy");
    let n = 100_003usize;
    let src: Vec<u32> = (0..4 * n).map(|_| rng.next_u64() as u32).collect();
    let a = gpu.storage_init("src", &src).unwrap();
    let b = gpu.storage("dst", 16 * n as u64 + 16).unwrap();
    let k = wgsph::bench::CopyKernel::new(gpu, n as u32).unwrap();
    let mut enc = gpu.encoder("copy");
    k.record(gpu, &mut enc, &a, &b);
    gpu.submit(enc);
    let got: Vec<u32> = gpu.read(&b, 4 * n + 4).unwrap();
    assert_eq!(&got[..4 * n], &src[..]);
    assert_eq!(&got[4 * n..], &[0; 4], "wrote past n");
}
