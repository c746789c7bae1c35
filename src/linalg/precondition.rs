//! Preconditioners z = M^-1 r behind one interface, so every Krylov solver
//! takes any of them: none, Jacobi, and the cell multigrid
//! (`multigrid::CellMultigrid`).
use anyhow::Result;

use super::vec_ops::VecOps;
use super::Operator;
use crate::gpu::Gpu;

pub trait Preconditioner {
    fn name(&self) -> &'static str;
    /// Prepares for solves with `a` (its diagonal, coarse operators).
    fn setup(&self, gpu: &Gpu, a: &dyn Operator) -> Result<()>;
    /// Records z = M^-1 r (on several ranks, submitting where the ranks
    /// must meet: `enc` is then a fresh encoder).
    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()>;
}

/// M = I.
pub struct Identity {
    n: u32,
}

impl Identity {
    pub fn new(n: u32) -> Self {
        Self { n }
    }
}

impl Preconditioner for Identity {
    fn name(&self) -> &'static str {
        "none"
    }

    fn setup(&self, _gpu: &Gpu, _a: &dyn Operator) -> Result<()> {
        Ok(())
    }

    fn apply(
        &self,
        _gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        _a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        enc.copy_buffer_to_buffer(r, 0, z, 0, self.n as u64 * 4);
        Ok(())
    }
}

/// M = diag(A).
pub struct Jacobi {
    ops: VecOps,
    dinv: wgpu::Buffer,
}

impl Jacobi {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        Ok(Self { ops: VecOps::new(gpu, n)?, dinv: gpu.storage("jacobi inverse diagonal", n as u64 * 4)? })
    }
}

impl Preconditioner for Jacobi {
    fn name(&self) -> &'static str {
        "jacobi"
    }

    fn setup(&self, gpu: &Gpu, a: &dyn Operator) -> Result<()> {
        let mut enc = gpu.encoder("jacobi setup");
        a.inverse_diagonal(gpu, &mut enc, &self.dinv);
        gpu.submit(enc);
        Ok(())
    }

    fn apply(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        _a: &dyn Operator,
        r: &wgpu::Buffer,
        z: &wgpu::Buffer,
    ) -> Result<()> {
        self.ops.diag(gpu, enc, &self.dinv, r, z);
        Ok(())
    }
}
