//! Case files: the TOML schema (`schema`), validation with messages that
//! name the field and the fix, the particles a case builds (`geometry`), and
//! terrain surfaces from profiles and GIS grids (`terrain`).
mod geometry;
mod schema;
pub mod stl;
pub mod terrain;
mod toml_file;

pub use geometry::{build_particles, build_with_pistons, GAMMA};
pub use schema::*;
pub use toml_file::{load, parse};
