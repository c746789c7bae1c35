//! Every GPU kernel against a plain-Rust reference on fresh random inputs
//! (the CPU twins), in 2D and 3D. Run with `cargo test --release`.
mod bench;
mod cg;
mod clock;
mod common;
mod damping;
mod density;
mod device;
mod inundation;
mod isph;
mod multigrid;
mod piston;
mod precision;
mod probes;
mod reduce;
mod render;
mod scan;
mod sort;
mod twin_table;
mod vms;
mod wcsph;
