//! The level hierarchy of multi-pass tree algorithms (scan, reductions):
//! each level folds blocks of the one below into one value per block,
//! until a single block is left.
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::Gpu;

/// A level's length, as the `Level` uniform of the shaders.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LevelUniform {
    n: u32,
    _pad: [u32; 3],
}

pub struct Level {
    /// Elements this level folds.
    pub n: u32,
    pub uniform: wgpu::Buffer,
    /// One value per block of this level: the next level's input.
    pub out: wgpu::Buffer,
}

impl Level {
    /// Makes the shader fold `n` elements from now on (at most what `out`
    /// was sized for times the block); `n` stays the capacity.
    pub fn set_len(&self, gpu: &Gpu, n: u32) {
        gpu.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&LevelUniform { n, _pad: [0; 3] }));
    }
}

/// A `Level` uniform saying `n` elements.
pub fn length_uniform(gpu: &Gpu, label: &str, n: u32) -> wgpu::Buffer {
    gpu.params(label, &LevelUniform { n, _pad: [0; 3] })
}

/// Levels for `n` elements folded `block` at a time; the last level's `out`
/// holds the single result.
pub fn levels(gpu: &Gpu, label: &str, n: u32, block: u32) -> Result<Vec<Level>> {
    let mut levels = Vec::new();
    let mut len = n;
    loop {
        let blocks = len.div_ceil(block).max(1);
        levels.push(Level {
            n: len,
            uniform: length_uniform(gpu, label, len),
            out: gpu.storage(label, blocks as u64 * 4)?,
        });
        if blocks == 1 {
            return Ok(levels);
        }
        len = blocks;
    }
}
