//! A sparse matrix in compressed sparse rows as an `Operator`
//! (`shaders/linalg/csr_spmv.wgsl`): the general matrix of solver tests and
//! exported systems.
use anyhow::{ensure, Result};
use bytemuck::{Pod, Zeroable};

use super::Operator;
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Rows {
    n: u32,
    _pad: [u32; 3],
}

pub struct CsrMatrix {
    n: u32,
    spmv: Kernel,
    rows: wgpu::Buffer,
    row_start: wgpu::Buffer,
    col: wgpu::Buffer,
    val: wgpu::Buffer,
    inverse_diagonal: wgpu::Buffer,
}

impl CsrMatrix {
    /// `row_start` has n + 1 entries; a row without a non-zero diagonal is refused.
    pub fn new(gpu: &Gpu, row_start: &[u32], col: &[u32], val: &[f32]) -> Result<Self> {
        ensure!(!row_start.is_empty(), "row_start needs n + 1 entries");
        let n = row_start.len() - 1;
        ensure!(col.len() == val.len() && row_start[n] as usize == val.len(), "inconsistent CSR arrays");
        let mut dinv = vec![0f32; n];
        for (i, d) in dinv.iter_mut().enumerate() {
            let range = row_start[i] as usize..row_start[i + 1] as usize;
            let diag = range.clone().find(|&k| col[k] as usize == i).map(|k| val[k]).unwrap_or(0.0);
            ensure!(diag != 0.0, "row {i} has no non-zero diagonal entry");
            ensure!(range.clone().all(|k| (col[k] as usize) < n), "row {i} has a column out of range");
            *d = 1.0 / diag;
        }
        Ok(Self {
            n: n as u32,
            spmv: Kernel::new(gpu, "csr_spmv", "spmv", Dim::Two, 128, &[])?,
            rows: gpu.params("csr rows", &Rows { n: n as u32, _pad: [0; 3] }),
            row_start: gpu.storage_init("csr row start", row_start)?,
            col: gpu.storage_init("csr columns", col)?,
            val: gpu.storage_init("csr values", val)?,
            inverse_diagonal: gpu.storage_init("csr inverse diagonal", &dinv)?,
        })
    }
}

impl Operator for CsrMatrix {
    fn rows(&self) -> u32 {
        self.n
    }

    fn apply(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) -> Result<()> {
        self.spmv.run(
            gpu,
            encoder,
            &[
                ("rows", &self.rows),
                ("row_start", &self.row_start),
                ("col", &self.col),
                ("val", &self.val),
                ("x", x),
                ("y", y),
            ],
            self.n,
        );
        Ok(())
    }

    fn inverse_diagonal(&self, _gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        encoder.copy_buffer_to_buffer(&self.inverse_diagonal, 0, out, 0, self.n as u64 * 4);
    }
}
