//! GPU linear algebra that knows nothing of SPH: for now the deterministic
//! reductions (sum, max, min, dot) the solvers and the time step build on.
mod reduce;

pub use reduce::{Reducer, Reduction};
