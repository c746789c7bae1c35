//! Case files: the TOML schema (`schema`), validation with messages that
//! name the field and the fix, and the particles a case builds (`geometry`).
mod geometry;
mod schema;
mod toml_file;

pub use geometry::{build_particles, GAMMA};
pub use schema::*;
pub use toml_file::{load, parse};
