//! Runs over several ranks (one GPU each): the communicator (`comm`: one
//! rank, or MPI with the `mpi` feature), the slice decomposition of the
//! background cells and the domain it cuts (`slices`), the per-step
//! exchange and halo refreshes (`halo`), a case's decomposition before it
//! runs (`plan`), each rank's report (`report`), the launch check
//! `wgsph ranks` runs (`check`) and the watch on calls that wait for other
//! ranks (`watchdog`). A single rank runs the same code with the
//! one-rank communicator.
pub mod check;
pub mod comm;
pub mod halo;
pub mod plan;
pub mod report;
pub mod slices;
pub mod watchdog;

pub use comm::{launched_with_ranks, on_world, world, Comm, Solo};
pub use slices::{alignment, balanced, rebalanced, Slices};
