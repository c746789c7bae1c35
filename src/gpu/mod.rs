//! Everything that touches wgpu directly: device choice, buffers, shader
//! composition, kernels and the timestamp profiler. Other modules ask it for
//! kernels and buffers.
mod buffers;
mod context;
mod kernel;
mod levels;
mod profiler;
pub mod shaders;

pub use buffers::Staging;
pub use context::{local_rank, rank_choice, DeviceReport, Gpu};
pub use kernel::{dispatch_size, Kernel};
pub use levels::{length_uniform, levels, Level};
pub use profiler::Profiler;
#[cfg(test)]
pub(crate) use shaders::assert_mirrors;
