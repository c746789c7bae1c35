//! What a run writes: VTK snapshots with their ParaView series, the probe
//! CSV, exported linear systems (Matrix Market), the summary and the
//! checkpoints a run resumes from. Each file
//! is written whole under a temporary name and renamed (`atomic`), and the
//! probe CSV grows a whole row at a time, so a run that stops at any moment
//! keeps everything written so far, readable.
pub mod atomic;
pub mod checkpoint;
mod font;
mod image;
pub mod inundation;
pub mod matrix_market;
pub mod plot;
mod probes_csv;
mod vtk;

pub use font::{draw_text, text_width};
pub use image::Image;
pub use probes_csv::ProbeCsv;
pub use vtk::{read_vtu, write_pvtu, write_vtu, Series, Snapshot};
