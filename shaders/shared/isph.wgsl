// Projection ISPH: parameters and the pressure Poisson equation's
// coupling, shared by the ISPH kernels. Mirrors `sph::isph::Params`.

#import wendland

struct Isph {
    gravity: vec4<f32>,
    inv_h: f32,
    norm: f32,
    support2: f32,
    h: f32,
    rho0: f32,
    // Summation density of the initial lattice (the density-invariance target).
    rho_ref: f32,
    nu: f32,
    eta2: f32,
    dt: f32,
    // Weight of the density-invariance source (0: divergence only).
    alpha: f32,
    // Fluid rows with rho*/rho_ref below this are Dirichlet p = 0 (spray:
    // too few neighbours to place the surface).
    surface: f32,
    // Shifting coefficient A in dr = -A h |v| dt grad C (0: off).
    shift: f32,
    max_speed: f32,
    dx: f32,
    // The step the flow allows (dt may be shorter, to land on the end
    // time): the time scale of the density-invariance source.
    dt_flow: f32,
    // rho*/rho_ref of the first and second lattice rows under a flat free
    // surface: they place the surface (see `surface_distance`).
    c_top: f32,
    c_second: f32,
    // Bits: 1, fluid rows use the corrected Laplacian (`ls_basis`) where
    // `ppe_corrected` could build it; 2, wall rows too (`CORRECTED_WALLS`).
    corrected: u32,
    // Fluid rows with rho*/rho_ref below this couple to the vacuum (see
    // `surface_distance`; 0: none).
    band: f32,
    // Wall-function roughness ks (< 0: no wall function).
    wall_ks: f32,
}

// Row classes of the PPE (`linalg::multigrid::FREE_ROW` is 2): fixed rows
// are identities with a zero right-hand side.
const ROW_INACTIVE: u32 = 0u;
const ROW_SURFACE: u32 = 1u;
const ROW_FLUID: u32 = 2u;
const ROW_WALL: u32 = 3u;

// Free surface as a Dirichlet boundary p = 0 between the particles: a fluid
// row missing part of its support (rho*/rho_ref < c_band) couples to the
// vacuum as if ghost particles beyond the surface carried the linear
// extrapolation through p = 0 at distance delta above it; their sum is
// |m1| p_i / delta, with m1 = sum_j K_ij (x_i - x_j) the first moment of the
// couplings the particle has (zero for a full support). delta runs from
// dx/2 (first row, C = c_top) to 3 dx/2 (second row, C = c_second), so a
// tank at rest holds rho0 g (H - y) with the surface half a spacing above
// the top row, not on it.
fn surface_distance(c: f32) -> f32 {
    let t = clamp((c - prm.c_top) / (prm.c_second - prm.c_top), 0.0, 1.0);
    return prm.dx * (0.5 + t);
}

fn in_surface_band(c: f32) -> bool {
    return c < prm.band;
}

// -grad^2 p_i ~= sum_j K_ij (p_i - p_j): the Morris / Shao-Lo Laplacian with
// rho = rho0, symmetric in i and j (the particle volumes are averaged),
// positive; zero for r = 0 and outside the support.
fn ppe_coupling(r2: f32, m_i: f32, m_j: f32) -> f32 {
    if r2 >= prm.support2 {
        return 0.0;
    }
    let f = wendland_grad(sqrt(r2), prm.inv_h, prm.norm);
    return -(m_i + m_j) / prm.rho0 * f * r2 / (r2 + prm.eta2);
}

// The corrected (second-order-consistent) Laplacian: per fluid row a
// weighted least-squares fit of p_j - p_i ~= g . y + y^T H y / 2 over its
// neighbours (y = x_j - x_i, weights V_j W_ij), whose trace tr H is exact
// for every quadratic field. Its coefficients are linear in the p_j:
//   -grad^2 p_i ~= sum_j c_ij (p_i - p_j),  c_ij = V_j W_ij a_i . q(y_j),
// where a_i = M_i^-1 e / h^2 (M_i the weighted moment matrix of the basis
// q, e picking the H_aa) is built once per system by `ppe_corrected`.
// Layout of a_i in the per-row array: LS_LEN entries, then a flag (1: this
// row uses them; 0: fall back to `ppe_coupling`).
const LS_LEN: u32 = DIM + DIM * (DIM + 1u) / 2u;
const LS_STRIDE: u32 = 10u;
const LS_FLAG: u32 = 9u;
const CORRECTED_WALLS: u32 = 2u;

// Basis q(y / h): the d linear terms, the d halves of squares, the crossed
// terms (a < b).
fn ls_basis(y: vecd) -> array<f32, 9> {
    let s = y * prm.inv_h;
    var q: array<f32, 9>;
    for (var k = 0u; k < 9u; k++) {
        q[k] = 0.0;
    }
    var k = 0u;
    for (var a = 0u; a < DIM; a++) {
        q[k] = s[a];
        k++;
    }
    for (var a = 0u; a < DIM; a++) {
        q[k] = 0.5 * s[a] * s[a];
        k++;
    }
    for (var a = 0u; a < DIM; a++) {
        for (var b = a + 1u; b < DIM; b++) {
            q[k] = s[a] * s[b];
            k++;
        }
    }
    return q;
}

// Weight of neighbour j in the fit (its volume times the kernel).
fn ls_weight(r2: f32, m_j: f32) -> f32 {
    if r2 >= prm.support2 {
        return 0.0;
    }
    return m_j / prm.rho0 * wendland(sqrt(r2), prm.inv_h, prm.norm);
}

fn ls_dot(a: array<f32, 9>, q: array<f32, 9>) -> f32 {
    var s = 0.0;
    for (var k = 0u; k < LS_LEN; k++) {
        s += a[k] * q[k];
    }
    return s;
}

// c_ij of row coefficients `a` for neighbour j at d = x_i - x_j.
fn ls_coupling(a: array<f32, 9>, d: vecd, m_j: f32) -> f32 {
    let r2 = dot(d, d);
    if r2 >= prm.support2 {
        return 0.0;
    }
    return ls_weight(r2, m_j) * ls_dot(a, ls_basis(-d));
}
