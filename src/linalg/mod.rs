//! GPU linear algebra that knows nothing of SPH but "apply this operator":
//! deterministic reductions, CG and BiCGStab with Jacobi, a CSR matrix
//! operator.
mod bicgstab;
mod cg;
mod csr;
mod krylov;
mod reduce;

pub use bicgstab::BiCgStab;
pub use cg::Cg;
pub use csr::CsrMatrix;
pub use krylov::{Operator, Preconditioner, SolveOptions, SolveStats};
pub use reduce::{Reducer, Reduction};
