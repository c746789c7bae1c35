//! Preconditioned conjugate gradients on the GPU for any symmetric positive
//! definite `Operator`. α and β are computed on the GPU from the dot
//! products (`shaders/linalg/cg_scalars.wgsl`), so an iteration has no host round
//! trip; convergence is judged by the shared Krylov loop.
use anyhow::Result;

use super::krylov::{Operator, SolveOptions, SolveStats, System, Workspace, EXACT};
use super::Preconditioner;
use crate::gpu::{Gpu, Kernel};
use crate::Dim;

const RZ: u32 = 0;
const PAP: u32 = 1;
const RZ_NEW: u32 = 2;
const ALPHA: u32 = 3;
const BETA: u32 = 4;

pub struct Cg {
    ws: Workspace,
    alpha: Kernel,
    beta: Kernel,
    by_alpha: wgpu::Buffer,
    by_beta: wgpu::Buffer,
    r: wgpu::Buffer,
    z: wgpu::Buffer,
    p: wgpu::Buffer,
    ap: wgpu::Buffer,
}

impl Cg {
    pub fn new(gpu: &Gpu, n: u32) -> Result<Self> {
        let ws = Workspace::new(gpu, n)?;
        let k = |entry: &str| Kernel::new(gpu, "cg_scalars", entry, Dim::Two, 1, &[]);
        let v = |label: &str| gpu.storage(label, n as u64 * 4);
        Ok(Self {
            alpha: k("alpha")?,
            beta: k("beta")?,
            by_alpha: ws.op(gpu, ALPHA),
            by_beta: ws.op(gpu, BETA),
            r: v("cg r")?,
            z: v("cg z")?,
            p: v("cg p")?,
            ap: v("cg Ap")?,
            ws,
        })
    }

    /// The low words of the last solve's double-single iterate (its high
    /// words are the solution buffer): for checking its true residual.
    pub fn low_words(&self) -> &wgpu::Buffer {
        self.ws.low_words()
    }

    /// Solves A x = b from the initial guess in `x`.
    pub fn solve(
        &self,
        gpu: &Gpu,
        a: &dyn Operator,
        pre: &dyn Preconditioner,
        b: &wgpu::Buffer,
        x: &wgpu::Buffer,
        opts: SolveOptions,
    ) -> Result<SolveStats> {
        let ws = &self.ws;
        ws.fit(gpu, a.rows(), &[&self.r, &self.z, &self.p, &self.ap])?;
        let Some(b_norm) = ws.begin(gpu, System { a, b, x }, pre)? else {
            return Ok(EXACT);
        };
        // r = b - A x (x_lo is zero at the start); z = M^-1 r; p = z; rz = r.z
        let mut enc = gpu.encoder("cg start");
        ws.residual(gpu, &mut enc, a, b, x, &self.r)?;
        pre.apply(gpu, &mut enc, a, &self.r, &self.z)?;
        ws.copy(&mut enc, &self.z, &self.p);
        ws.dot(gpu, &mut enc, a, &self.r, &self.z, RZ)?;
        gpu.submit(enc);
        ws.iterate(gpu, System { a, b, x }, &self.r, b_norm, opts, |enc| {
            ws.apply(gpu, enc, a, &self.p, &self.ap)?;
            ws.dot(gpu, enc, a, &self.p, &self.ap, PAP)?;
            self.alpha.run_groups(gpu, enc, &[("s", &ws.scalars)], 1);
            ws.axpy(gpu, enc, &self.by_alpha, &self.p, &ws.dx);
            ws.axmy(gpu, enc, &self.by_alpha, &self.ap, &self.r);
            pre.apply(gpu, enc, a, &self.r, &self.z)?;
            ws.dot(gpu, enc, a, &self.r, &self.z, RZ_NEW)?;
            self.beta.run_groups(gpu, enc, &[("s", &ws.scalars)], 1);
            ws.xpby(gpu, enc, &self.by_beta, &self.z, &self.p);
            Ok(())
        })
    }
}
