//! GPU linear algebra that knows nothing of SPH but "apply this operator":
//! deterministic reductions, CG and BiCGStab with Jacobi, a CSR matrix
//! operator.
mod bicgstab;
mod cg;
mod csr;
mod reduce;

pub use bicgstab::BiCgStab;
pub use cg::{Cg, Operator, Preconditioner, SolveOptions, SolveStats};
pub use csr::CsrMatrix;
pub use reduce::{Reducer, Reduction};
