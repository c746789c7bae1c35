//! GPU linear algebra that knows nothing of SPH but "apply this operator":
//! deterministic reductions, vector kernels, CG and BiCGStab, the
//! preconditioners (none, Jacobi, the cell multigrid, a field split for
//! block systems), a CSR matrix operator.
mod bicgstab;
mod cg;
mod csr;
mod field_split;
mod krylov;
pub mod multigrid;
mod precondition;
pub mod ranks;
mod reduce;
mod vec_ops;

pub use bicgstab::BiCgStab;
pub use cg::Cg;
pub use csr::CsrMatrix;
pub use field_split::{FieldSplit, ScalarBlock};
pub use krylov::{Operator, SolveOptions, SolveStats};
pub use multigrid::{CellLayout, CellMultigrid, CellOperator, Cycle, Form, MgOptions, SmoothedInputs, Transfer};
pub use precondition::{Identity, Jacobi, Preconditioner};
pub use ranks::Ranks;
pub use reduce::{Reducer, Reduction};
