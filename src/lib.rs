//! wgsph: a GPU-first SPH fluid engine on wgpu/WGSL.
//!
//! All particle data lives on the GPU; the host schedules passes and reads
//! back only what it writes out. See `README.md` and `docs/` for the tour.
pub mod bench;
pub mod case;
pub mod demo;
mod dim;
pub mod gpu;
pub mod grid;
pub mod host_memory;
pub mod io;
pub mod linalg;
pub mod particles;
pub mod ranks;
pub mod render;
pub mod run;
pub mod sph;
pub mod validate;

pub use dim::Dim;
