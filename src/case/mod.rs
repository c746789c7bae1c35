//! Case files: the TOML schema (`schema`), validation with messages that
//! name the field and the fix, the particles a case builds (`geometry`),
//! terrain surfaces from profiles, GIS grids and point files (`terrain`),
//! STL solids (`stl`), the numeric tables cases name (`table`) and the
//! series that drive pistons (`drive`).
mod checks;
pub mod drive;
mod geometry;
mod schema;
mod shapes;
pub mod stl;
pub mod table;
pub mod terrain;
mod toml_file;
mod walls;

pub use walls::Drive;

pub use geometry::{build_particles, build_with_pistons, Built, Dropped, GAMMA};
pub use schema::*;
pub use toml_file::{load, parse};
