//! Deterministic reductions of f32 arrays on the GPU (`shaders/linalg/reduce.wgsl`):
//! fixed blocks, a fixed tree, no atomics, so reruns give the same bits.
use std::cell::RefCell;

use anyhow::Result;

use crate::gpu::{levels, Gpu, Kernel, Level};
use crate::Dim;

const WG: u32 = 256;
/// Elements per workgroup per level (ITEMS in the shader times WG).
const BLOCK: u32 = 4 * WG;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reduction {
    Sum,
    Max,
    Min,
    /// Sum of a[i] * b[i].
    Dot,
}

/// Reductions of arrays of length n (up to the capacity it was built
/// for); the result stays on the GPU.
pub struct Reducer {
    sum: Kernel,
    max: Kernel,
    min: Kernel,
    dot: Kernel,
    levels: Vec<Level>,
    /// Elements each level folds now (`set_len`).
    lens: RefCell<Vec<u32>>,
}

impl Reducer {
    /// Threads of a reduction workgroup, also of a kernel that folds the
    /// last block itself (`record_but_last`).
    pub const WORKGROUP: u32 = WG;

    pub fn new(gpu: &Gpu, capacity: u32) -> Result<Self> {
        let levels = levels(gpu, "reduce level", capacity, BLOCK)?;
        let k = |entry: &str| Kernel::new(gpu, "reduce", entry, Dim::Two, WG, &[]);
        let lens = RefCell::new(levels.iter().map(|l| l.n).collect());
        Ok(Self { sum: k("sum")?, max: k("max_value")?, min: k("min_value")?, dot: k("dot_product")?, levels, lens })
    }

    /// Reduces the first `n` elements from now on (n up to the capacity;
    /// the levels past the needed ones fold one value into itself).
    pub fn set_len(&self, gpu: &Gpu, n: u32) {
        let mut lens = self.lens.borrow_mut();
        if lens[0] == n {
            return;
        }
        let mut len = n;
        for (lv, l) in self.levels.iter().zip(lens.iter_mut()) {
            *l = len;
            lv.set_len(gpu, len);
            len = len.div_ceil(BLOCK).max(1);
        }
    }

    /// The length reduced now.
    pub fn reduced_len(&self) -> u32 {
        self.lens.borrow()[0]
    }

    /// The one-element buffer the result is written to.
    pub fn result(&self) -> &wgpu::Buffer {
        &self.levels.last().unwrap().out
    }

    /// Records `op` over `a` (and `b` for a dot product, `a` itself when
    /// `None`: the squared norm); the result lands in
    /// `result()`. The empty array gives the identity (0, -f32::MAX, f32::MAX).
    pub fn record(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        op: Reduction,
        a: &wgpu::Buffer,
        b: Option<&wgpu::Buffer>,
    ) {
        let (first, rest) = match op {
            Reduction::Sum => (&self.sum, &self.sum),
            Reduction::Max => (&self.max, &self.max),
            Reduction::Min => (&self.min, &self.min),
            Reduction::Dot => (&self.dot, &self.sum),
        };
        let mut binds = Vec::with_capacity(self.levels.len());
        for (l, lv) in self.levels.iter().enumerate() {
            let bind = if l == 0 {
                match op {
                    Reduction::Dot => first
                        .bind(gpu, &[("level", &lv.uniform), ("a", a), ("partial", &lv.out), ("b", b.unwrap_or(a))]),
                    _ => first.bind(gpu, &[("level", &lv.uniform), ("a", a), ("partial", &lv.out)]),
                }
            } else {
                rest.bind(gpu, &[("level", &lv.uniform), ("a", &self.levels[l - 1].out), ("partial", &lv.out)])
            };
            binds.push(bind);
        }
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("reduce"), timestamp_writes: None });
        let lens = self.lens.borrow();
        for (l, (len, bind)) in lens.iter().zip(&binds).enumerate() {
            let k = if l == 0 { first } else { rest };
            k.dispatch_groups(gpu, &mut pass, bind, len.div_ceil(BLOCK).max(1));
        }
    }

    /// Records every level of `op` (not a dot product) over `a` but the
    /// last, and returns what the last would fold: at most `BLOCK`
    /// elements and the `Level` uniform with their count, for a kernel of
    /// `WG` threads that finishes the reduction itself
    /// (`shaders/shared/reduce_block.wgsl`) and saves a pass.
    pub fn record_but_last<'a>(
        &'a self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        op: Reduction,
        a: &'a wgpu::Buffer,
    ) -> (&'a wgpu::Buffer, &'a wgpu::Buffer) {
        let kernel = match op {
            Reduction::Sum => &self.sum,
            Reduction::Max => &self.max,
            Reduction::Min => &self.min,
            Reduction::Dot => unreachable!("a dot product's first level reads two arrays"),
        };
        let lens = self.lens.borrow();
        // Levels past the needed ones fold one value into itself: stop at
        // the first that gets a single block.
        let last = lens.iter().position(|&n| n <= BLOCK).unwrap_or(lens.len() - 1);
        let mut input = a;
        if last > 0 {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("reduce"), timestamp_writes: None });
            for (lv, len) in self.levels.iter().zip(lens.iter()).take(last) {
                let bind = kernel.bind(gpu, &[("level", &lv.uniform), ("a", input), ("partial", &lv.out)]);
                kernel.dispatch_groups(gpu, &mut pass, &bind, len.div_ceil(BLOCK));
                input = &lv.out;
            }
        }
        (input, &self.levels[last].uniform)
    }

    /// Runs `op` and reads the value back.
    pub fn compute(&self, gpu: &Gpu, op: Reduction, a: &wgpu::Buffer, b: Option<&wgpu::Buffer>) -> Result<f32> {
        let mut encoder = gpu.encoder("reduce");
        self.record(gpu, &mut encoder, op, a, b);
        gpu.submit(encoder);
        Ok(gpu.read::<f32>(self.result(), 1)?[0])
    }
}
