//! GPU linear algebra that knows nothing of SPH but "apply this operator":
//! deterministic reductions, conjugate gradients with Jacobi, a CSR matrix
//! operator.
mod cg;
mod csr;
mod reduce;

pub use cg::{Cg, Operator, Preconditioner, SolveOptions, SolveStats};
pub use csr::CsrMatrix;
pub use reduce::{Reducer, Reduction};
