//! The VMS block system on the GPU: the PPE's row classes and pressure
//! Laplacian K (`pressure::Ppe`, wall rows included), the stabilisation, the
//! gradient correction and the right-hand side (`vms_prepare`), and the
//! matrix-free block operator (`vms_apply`) with its pressure block for the
//! field split.
use anyhow::Result;

use crate::gpu::{Gpu, Kernel};
use crate::linalg::{Operator, Ranks, ScalarBlock};
use crate::ranks::halo::SliceRanks;
use crate::sph::pressure::{Ppe, PpeOperator};
use crate::sph::SphState;

const WG: u32 = 64;

/// Unknowns per particle: q and the velocity.
pub fn stride(dim: crate::Dim) -> u32 {
    dim.n() as u32 + 1
}

/// The uniforms every VMS kernel binds.
#[derive(Clone, Copy)]
pub struct Uniforms<'a> {
    /// `pressure::Params`: kernel, free surface, dt, nu.
    pub isph: &'a wgpu::Buffer,
    /// `vms::Params`: the stabilisation.
    pub vms: &'a wgpu::Buffer,
}

pub struct BlockSystem {
    bound: Kernel,
    prepare: Kernel,
    diagonal: Kernel,
    gradient: Kernel,
    apply: Kernel,
    pack: Kernel,
    unpack: Kernel,
    displace: Kernel,
    pub ppe: Ppe,
    /// beta = tau rho0 / dt per particle.
    pub beta: wgpu::Buffer,
    /// B^-1 per particle, 9 floats (column-major 3x3).
    pub corr: wgpu::Buffer,
    pub rhs: wgpu::Buffer,
    pub inv_diag: wgpu::Buffer,
    /// The unknowns: the initial guess, then the solution.
    pub x: wgpu::Buffer,
    /// G q of the vector the operator applies to.
    pub grad: wgpu::Buffer,
    pub disp: wgpu::Buffer,
    pub dt_bound: wgpu::Buffer,
    /// Per q row, the form of its stabilisation (`FORM_*` in `vms.wgsl`).
    pub form: wgpu::Buffer,
}

impl BlockSystem {
    pub fn new(gpu: &Gpu, state: &SphState, corrected: bool, dx: f64) -> Result<Self> {
        let dim = state.set.dim;
        let n = state.set.capacity as u64;
        let s = stride(dim) as u64;
        let k = |file: &str, entry: &str| Kernel::new(gpu, file, entry, dim, WG, &[]);
        let ppe = Ppe::new(gpu, state, corrected, dx)?;
        // The operator's passes walk the PPE's lists (the same support).
        let walking = ppe.neighbours().constants();
        let kw = |file: &str| Kernel::new(gpu, file, "main", dim, WG, &walking);
        Ok(Self {
            bound: k("vms_bound", "main")?,
            prepare: k("vms_prepare", "main")?,
            diagonal: k("vms_diagonal", "main")?,
            gradient: kw("vms_gradient")?,
            apply: kw("vms_apply")?,
            pack: k("vms_unknowns", "pack")?,
            unpack: k("vms_unknowns", "unpack")?,
            displace: k("vms_displace", "main")?,
            ppe,
            beta: gpu.storage("vms beta", n * 4)?,
            corr: gpu.storage("vms gradient correction", n * 36)?,
            rhs: gpu.storage("vms rhs", n * s * 4)?,
            inv_diag: gpu.storage("vms inverse diagonal", n * s * 4)?,
            x: gpu.storage("vms unknowns", n * s * 4)?,
            grad: gpu.storage("vms pressure gradient", n * dim.vec_words() as u64 * 4)?,
            disp: gpu.storage("vms displacement", n * dim.vec_words() as u64 * 4)?,
            dt_bound: gpu.storage("vms dt bound", n * 4)?,
            form: gpu.storage("vms stabilisation form", n * 4)?,
        })
    }

    /// Records the time-step bounds at v^n.
    pub fn bound(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, u: Uniforms) {
        let s = &state.set;
        let b = &s.bufs;
        self.bound.run(
            gpu,
            enc,
            &[
                ("count_in", &s.count),
                ("prm_in", u.isph),
                ("vms_in", u.vms),
                ("kind", &b.kind),
                ("vel", &b.vel),
                ("dt_bound", &self.dt_bound),
            ],
            s.n,
        );
    }

    /// Records the system at x^n, v^n (dt in the uniforms): the PPE's row
    /// classes and K, then beta, B^-1, right-hand side, diagonal and the
    /// initial guess. On several ranks the solver's vectors are cleared
    /// past the particle count, and B^-1 is refreshed over the halo (the
    /// diagonal reads it at the neighbours).
    pub fn assemble(
        &self,
        gpu: &Gpu,
        enc: wgpu::CommandEncoder,
        state: &SphState,
        u: Uniforms,
    ) -> Result<wgpu::CommandEncoder> {
        let mut enc = self.ppe.assemble(gpu, enc, state, u.isph)?;
        let s = &state.set;
        let b = &s.bufs;
        let g = &state.grid;
        if state.halo.is_some() {
            enc.clear_buffer(&self.rhs, 0, None);
            enc.clear_buffer(&self.inv_diag, 0, None);
        }
        self.prepare.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", u.isph),
                ("vms_in", u.vms),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("vel", &b.vel),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("row_class", &self.ppe.row_class),
                ("beta", &self.beta),
                ("corr", &self.corr),
                ("rhs", &self.rhs),
                ("inv_diag", &self.inv_diag),
            ],
            s.n,
        );
        if let Some(h) = &state.halo {
            gpu.submit(std::mem::replace(&mut enc, gpu.encoder("vms system after halo refresh")));
            h.refresh_arrays(gpu, &[(&self.corr, 9)])?;
        }
        self.diagonal.run(
            gpu,
            &mut enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", u.isph),
                ("vms_in", u.vms),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("row_class", &self.ppe.row_class),
                ("vacuum", &self.ppe.vacuum),
                ("ls", &self.ppe.ls),
                ("beta", &self.beta),
                ("corr", &self.corr),
                ("inv_diag", &self.inv_diag),
                ("form", &self.form),
                ("rhs", &self.rhs),
            ],
            s.n,
        );
        self.pack.run(
            gpu,
            &mut enc,
            &[
                ("count", &s.count),
                ("prm", u.isph),
                ("kind", &b.kind),
                ("row_class", &self.ppe.row_class),
                ("x", &self.x),
                ("pressure", &b.pressure),
                ("vel", &b.vel),
                ("disp", &self.disp),
                ("form", &self.form),
            ],
            s.n,
        );
        Ok(enc)
    }

    /// Records v^{n+1}, p^{n+1} and the step's displacement from the solution.
    pub fn unpack(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, state: &SphState, u: Uniforms) -> Result<()> {
        let s = &state.set;
        let b = &s.bufs;
        self.unpack.run(
            gpu,
            enc,
            &[
                ("count", &s.count),
                ("prm", u.isph),
                ("kind", &b.kind),
                ("row_class", &self.ppe.row_class),
                ("x", &self.x),
                ("pressure", &b.pressure),
                ("vel", &b.vel),
                ("disp", &self.disp),
            ],
            s.n,
        );
        // The collisions read the solution's velocities at the halo copies.
        if let Some(h) = &state.halo {
            gpu.submit(std::mem::replace(enc, gpu.encoder("vms unpack after halo refresh")));
            h.refresh_arrays(gpu, &[(&self.x, stride(s.dim))])?;
        }
        self.displace.run(
            gpu,
            enc,
            &[
                ("grid_in", &state.grid.uniform),
                ("count_in", &s.count),
                ("prm_in", u.isph),
                ("cell_start", state.sort.cell_start()),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("row_class", &self.ppe.row_class),
                ("density", &b.density),
                ("x", &self.x),
                ("vel", &b.vel),
                ("disp", &self.disp),
            ],
            s.n,
        );
        Ok(())
    }

    /// The operator of the assembled system.
    pub fn operator<'a>(&'a self, state: &'a SphState<'a>, u: Uniforms<'a>) -> BlockOperator<'a> {
        let words = stride(state.set.dim);
        let ranks = state.halo.as_ref().map(|halo| SliceRanks { halo, words });
        BlockOperator { sys: self, state, u, pressure: self.ppe.operator(state, u.isph), ranks }
    }
}

/// A of the assembled block system, bound to the state's current bank.
pub struct BlockOperator<'a> {
    sys: &'a BlockSystem,
    state: &'a SphState<'a>,
    u: Uniforms<'a>,
    /// K, whose rows times beta are the q rows' pressure block.
    pressure: PpeOperator<'a>,
    ranks: Option<SliceRanks<'a>>,
}

impl Operator for BlockOperator<'_> {
    fn rows(&self) -> u32 {
        self.state.set.n * stride(self.state.set.dim)
    }

    fn apply(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) -> Result<()> {
        let s = &self.state.set;
        let b = &s.bufs;
        let g = &self.state.grid;
        let ppe = &self.sys.ppe;
        let cs = self.state.sort.cell_start();
        let sys = self.sys;
        sys.gradient.run(
            gpu,
            enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", self.u.isph),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("row_class", &ppe.row_class),
                ("corr", &sys.corr),
                ("x", x),
                ("g", &sys.grad),
                ("nb_list", ppe.neighbours().rows()),
            ],
            s.n,
        );
        // The second pass reads G q at the halo copies.
        if let Some(h) = &self.state.halo {
            gpu.submit(std::mem::replace(enc, gpu.encoder("vms apply after halo refresh")));
            h.refresh_arrays(gpu, &[(&sys.grad, s.dim.vec_words())])?;
        }
        sys.apply.run(
            gpu,
            enc,
            &[
                ("grid_in", &g.uniform),
                ("count_in", &s.count),
                ("prm_in", self.u.isph),
                ("vms_in", self.u.vms),
                ("cell_start", cs),
                ("pos_hi", &b.pos_hi),
                ("pos_lo", &b.pos_lo),
                ("mass", &b.mass),
                ("kind", &b.kind),
                ("row_class", &ppe.row_class),
                ("vacuum", &ppe.vacuum),
                ("ls", &ppe.ls),
                ("beta", &sys.beta),
                ("corr", &sys.corr),
                ("g", &sys.grad),
                ("form", &sys.form),
                ("x", x),
                ("y", y),
                ("nb_list", ppe.neighbours().rows()),
            ],
            s.n,
        );
        Ok(())
    }

    fn inverse_diagonal(&self, _gpu: &Gpu, enc: &mut wgpu::CommandEncoder, out: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(&self.sys.inv_diag, 0, out, 0, self.rows() as u64 * 4);
    }

    fn ranks(&self) -> Option<&dyn Ranks> {
        self.ranks.as_ref().map(|r| r as &dyn Ranks)
    }

    fn scalar_block(&self) -> Option<ScalarBlock<'_>> {
        Some(ScalarBlock {
            op: &self.pressure,
            stride: stride(self.state.set.dim),
            component: 0,
            scale: &self.sys.beta,
        })
    }
}
