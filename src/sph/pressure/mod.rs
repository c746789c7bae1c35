//! The pressure equation ISPH and VMS share: its parameters (`Params`,
//! the kernel, fluid and free-surface constants every pressure kernel
//! reads), the PPE's assembly and matrix-free operator on the GPU (`ppe`),
//! its f64 host twin and Matrix Market export (`host`), and the solve:
//! Krylov method, preconditioner by its case-file name, the multigrid's
//! options and the report summary.json gives (`solve`).
pub mod host;
mod ppe;
mod solve;

use bytemuck::{Pod, Zeroable};

pub use ppe::{cell_layout, whole_layout, Ppe, PpeOperator, LS_STRIDE};
pub use solve::{
    mg_options, preconditioner, solve_reported, HostState, IterationStats, Krylov, ResidualStats, SolverReport,
};

use crate::case::Case;
use crate::Dim;

/// Matches `Isph` in `shaders/shared/isph.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Params {
    pub gravity: [f32; 4],
    pub inv_h: f32,
    pub norm: f32,
    pub support2: f32,
    pub h: f32,
    pub rho0: f32,
    pub rho_ref: f32,
    pub nu: f32,
    pub eta2: f32,
    pub dt: f32,
    pub alpha: f32,
    pub surface: f32,
    pub shift: f32,
    pub max_speed: f32,
    pub dx: f32,
    pub dt_flow: f32,
    pub c_top: f32,
    pub c_second: f32,
    /// 1 when fluid rows use the corrected Laplacian.
    pub corrected: u32,
    /// Fluid rows with rho*/rho_ref below this couple to the vacuum
    /// (0: no vacuum coupling).
    pub band: f32,
    /// Wall-function roughness ks (< 0: no wall function).
    pub wall_ks: f32,
}

impl Params {
    /// The kernel, fluid and free-surface constants of `case` (the
    /// scheme's own terms off: no density source, shifting or corrected
    /// Laplacian); `max_speed` defaults to 20 sqrt(2 g H).
    pub fn for_case(case: &Case, surface: f64, max_speed: Option<f64>) -> Self {
        let dim = case.dimension();
        let h = case.h();
        let rho0 = case.physics.rho0;
        let mut gravity = [0f32; 4];
        for (a, g) in case.physics.gravity.iter().enumerate() {
            gravity[a] = *g as f32;
        }
        let max_speed = max_speed.unwrap_or_else(|| 20.0 * (2.0 * case.g() * case.fluid_height()).sqrt());
        let full = lattice_density(dim, case.h_ratio);
        let (c_top, c_second) =
            (surface_density(dim, case.h_ratio, 0) / full, surface_density(dim, case.h_ratio, 1) / full);
        Params {
            gravity,
            inv_h: (1.0 / h) as f32,
            norm: super::kernel_norm(dim, h) as f32,
            support2: (4.0 * h * h) as f32,
            h: h as f32,
            rho0: rho0 as f32,
            rho_ref: (rho0 * full) as f32,
            nu: case.physics.nu as f32,
            eta2: (0.01 * h * h) as f32,
            dt: 0.0,
            alpha: 0.0,
            surface: surface as f32,
            shift: 0.0,
            max_speed: max_speed as f32,
            dx: case.dx as f32,
            dt_flow: 0.0,
            c_top: c_top as f32,
            c_second: c_second as f32,
            corrected: 0,
            band: (0.5 * (c_second + 1.0)) as f32,
            wall_ks: case.wall_ks(),
        }
    }
}

/// Summation density of a regular lattice of spacing dx at h = h_ratio dx,
/// over rho0: the rest state the density-invariance source aims at.
pub fn lattice_density(dim: Dim, h_ratio: f64) -> f64 {
    surface_density(dim, h_ratio, (2.0 * h_ratio).ceil() as i64)
}

/// As `lattice_density`, for the lattice row `row` below a flat surface
/// (0: the top row; rows beyond the support see the full lattice).
pub fn surface_density(dim: Dim, h_ratio: f64, row: i64) -> f64 {
    let m = (2.0 * h_ratio).ceil() as i64;
    let ks = if dim == Dim::Three { -m..=m } else { 0..=0 };
    let mut sum = 0.0;
    for i in -m..=m {
        for j in -m..=row.min(m) {
            for k in ks.clone() {
                sum += super::wendland(dim, ((i * i + j * j + k * k) as f64).sqrt(), h_ratio);
            }
        }
    }
    sum
}
