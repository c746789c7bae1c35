//! What a run writes: VTK snapshots with their ParaView series, the probe
//! CSV, exported linear systems (Matrix Market), and the summary. Each file is complete on disk as soon as it is
//! written, so a run that stops early keeps everything written so far.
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
