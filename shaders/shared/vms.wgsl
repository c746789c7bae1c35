// The VMS monolithic scheme (see `sph::vms`): its parameters, the layout
// of the block vector and the stabilisation weight. Kernels also bind the
// ISPH parameters `prm` (kernel, surface, dt, nu) and the PPE's row classes.
// Mirrors `sph::vms::Params`.

#import isph

struct Vms {
    c1: f32,
    c2: f32,
    tau_dyn: f32,
    // Diameter of the circle / sphere of one background cell's area / volume.
    h_sharp: f32,
    // Multiplies tau: 1 for the scheme, 0 for the unstabilised saddle-point
    // system (tests).
    tau_scale: f32,
    max_speed: f32,
    // Weight of the pressure stabilisation beta (K + D G) q (see `vms_apply`).
    stab: f32,
    _pad: f32,
}

// Unknowns per particle, interleaved: [q, v_0, .., v_{d-1}] with
// q = dt p / rho0 (velocity and q rows then weigh alike in the solver).
const STRIDE: u32 = DIM + 1u;

// Rows of the block system (classes from `ppe_surface`): a q row for fluid
// and wall particles with fluid about (spray and inactive rows are q = 0),
// velocity rows for fluid in the system; walls are Dirichlet v = 0.
fn has_q(cls: u32) -> bool {
    return cls >= ROW_FLUID;
}

fn has_v(k: u32, cls: u32) -> bool {
    return k == KIND_FLUID && cls != ROW_INACTIVE;
}

// The form of a q row's stabilisation S q (`vms_diagonal` picks it per row,
// `vms_apply` applies it):
//   corrected: K q + D g with the PPE's corrected K;
//   linear:    sum_j K_ij (q_i - q_j - d_ij . (g_i + g_j) / 2), Shao-Lo K
//              less its linear part, where the corrected K could not be built;
//   shao-lo:   K q, where neither keeps a clearly positive diagonal;
//   free:      none: a fluid row that cannot hold a pressure, made surface.
const FORM_SHAO_LO: u32 = 0u;
const FORM_CORRECTED: u32 = 1u;
const FORM_LINEAR: u32 = 2u;
const FORM_FREE: u32 = 3u;
// A consistent form's diagonal must keep this share of the Shao-Lo one (as
// the PPE's corrected rows do).
const FORM_DIAG_MIN: f32 = 0.25;
// Smallest eigenvalue B^-1 may see (`correction_inverse`); B is about I on a
// full support and its eigenvalues about 0.35 on a half one.
const CORRECTION_FLOOR: f32 = 0.1;
// A wall particle holds a pressure only where the fluid rows' summation
// density at it reaches this share of the lattice's (q = 0 otherwise): about
// 0.5 under deep water, 0.4 under a film two particles thick, 0.2 for one
// interior particle half a spacing away.
const WALL_COVER: f32 = 0.15;
