//! The case-file schema. Every table refuses unknown keys; `Case::validate`
//! checks what serde cannot, naming the field and the fix.
use anyhow::{Context as _, Result};
use serde::Deserialize;

use crate::Dim;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Free text shown in the summary.
    #[serde(default)]
    pub name: String,
    /// 2 or 3.
    pub dim: usize,
    /// Particle spacing [m].
    pub dx: f64,
    /// Smoothing length h / dx (Wendland C2, support 2h = cell edge).
    #[serde(default = "default_h_ratio")]
    pub h_ratio: f64,
    /// The background grid; particles leaving it are flagged out.
    pub domain: Aabb,
    pub physics: Physics,
    pub scheme: Scheme,
    pub time: Time,
    pub fluid: Vec<Fluid>,
    #[serde(default)]
    pub wall: Vec<Wall>,
    #[serde(default)]
    pub output: Output,
    #[serde(default)]
    pub probe: Vec<Probe>,
    /// Absorbing layers: zones along x where the flow is damped.
    #[serde(default)]
    pub damping: Vec<Damping>,
    /// How a run on several ranks keeps its slices balanced.
    #[serde(default)]
    pub parallel: Parallel,
    /// Compare the run with a reference afterwards: "lobovsky2014",
    /// "nthmp_bp4", "nthmp_bp7" (probes against experiments), "hydrostatic" (the final
    /// pressure against rho g (H - y)).
    pub validation: Option<String>,
}

pub const VALIDATIONS: [&str; 4] = ["lobovsky2014", "nthmp_bp4", "nthmp_bp7", "hydrostatic"];

/// At h/dx = 1.5 the lattice moment of the Wendland C2 gradient,
/// -sum V_j (x_j - x_i) dW/dx, is 0.997 (2D) and 1.001 (3D); at 1.3 it is
/// 0.974 and 0.979, so a WCSPH tank at rest settles 2-3 % above rho g (H - y).
fn default_h_ratio() -> f64 {
    1.5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// A block of fluid on the lattice filling lo..hi (down to any terrain;
/// the top is the still-water level), at rest with hydrostatic pressure, or
/// carrying a solitary wave.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub solitary: Option<Solitary>,
}

impl Fluid {
    pub fn aabb(&self) -> Aabb {
        Aabb { lo: self.lo.clone(), hi: self.hi.clone() }
    }
}

/// A solitary wave on the block (first axis): surface
/// eta = H sech^2(gamma (x - crest) / d), gamma = sqrt(3 H / (4 d)), d the
/// block's height (the still-water depth over a flat bed), with the
/// long-wave velocity u = eta sqrt(g / d) towards `toward` and hydrostatic
/// pressure under the displaced surface.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solitary {
    /// Wave height H [m].
    pub height: f64,
    /// Crest position X1 [m] along the first axis; or give `toe`.
    pub crest: Option<f64>,
    /// Beach toe X0 [m]: the crest then sits half a wavelength off it,
    /// X1 = X0 + L/2 on the offshore side (`toward` says which), with the
    /// wavelength L = 2 (d / gamma) arccosh(sqrt(20)) between the points
    /// where eta falls to 5 % of H (Synolakis 1987, Yamazaki et al. 2009):
    /// the layout of the laboratory's measured profiles (NTHMP BP4).
    pub toe: Option<f64>,
    /// "-x" (the default: towards a beach at smaller x) or "+x".
    #[serde(default = "default_toward")]
    pub toward: String,
}

fn default_toward() -> String {
    "-x".into()
}

impl Solitary {
    fn gamma(&self, d: f64) -> f64 {
        (0.75 * self.height / d).sqrt()
    }

    /// The crest position X1 for depth d.
    pub fn crest(&self, d: f64) -> f64 {
        match (self.crest, self.toe) {
            (Some(c), _) => c,
            (None, Some(x0)) => {
                let half = d / self.gamma(d) * 20f64.sqrt().acosh();
                if self.toward == "+x" {
                    x0 - half
                } else {
                    x0 + half
                }
            }
            (None, None) => f64::NAN,
        }
    }

    /// Surface elevation above the still-water level at x, for depth d.
    pub fn eta(&self, x: f64, d: f64) -> f64 {
        self.height / (self.gamma(d) * (x - self.crest(d)) / d).cosh().powi(2)
    }

    /// Horizontal velocity at x (signed by `toward`), for depth d and gravity g.
    pub fn velocity(&self, x: f64, d: f64, g: f64) -> f64 {
        let sign = if self.toward == "+x" { 1.0 } else { -1.0 };
        sign * self.eta(x, d) * (g / d).sqrt()
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Rest density [kg/m³].
    pub rho0: f64,
    /// Kinematic viscosity [m²/s].
    pub nu: f64,
    /// Gravity vector [m/s²], `dim` components.
    pub gravity: Vec<f64>,
    /// Turbulent wall friction on the fluid layer next to every wall (a
    /// log-law wall function, WCSPH and ISPH); none by default.
    pub wall_friction: Option<WallFriction>,
}

/// The log law of the wall, u/u* = ln(y u* / (nu + 0.3 ks u*)) / 0.41 + 5.2,
/// with the viscous sublayer u = u*² y / nu below y u*/nu = 11.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallFriction {
    /// Equivalent sand roughness ks [m]; 0 is a hydraulically smooth wall.
    #[serde(default)]
    pub roughness: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum Scheme {
    Wcsph(Wcsph),
    Isph(Isph),
    Vms(Vms),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wcsph {
    /// Speed of sound [m/s]; default 10 sqrt(2 g H) with H the tallest fluid block.
    pub c0: Option<f64>,
    /// δ-SPH density diffusion coefficient.
    #[serde(default = "default_delta")]
    pub delta: f64,
    /// Monaghan artificial viscosity α (0: laminar viscosity only).
    #[serde(default)]
    pub alpha: f64,
    /// Courant number of the variable time step, in (0, 1].
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// A particle faster than this [m/s] stops the run as diverged; default c0.
    pub max_speed: Option<f64>,
}

/// Projection ISPH (see `sph::isph`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Isph {
    /// dt = cfl min(h / |v|, sqrt(h / |a|)), cfl in (0, 1].
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Weight of the density-invariance source α (ρ_ref − ρ*)/dt² (0: divergence only).
    #[serde(default = "default_isph_alpha")]
    pub alpha: f64,
    /// Fluid particles with ρ*/ρ_ref below this are spray with p = 0 (the
    /// free surface itself is placed between the particles, see `sph::isph`).
    #[serde(default = "default_surface")]
    pub surface: f64,
    /// Lind's shifting coefficient A in δr = −A h |v| dt ∇C (0: off).
    #[serde(default = "default_shifting")]
    pub shifting: f64,
    /// A particle faster than this [m/s] stops the run as diverged; default 20 sqrt(2 g H).
    pub max_speed: Option<f64>,
    /// "shao-lo" (symmetric, CG) or "corrected" (second-order consistent, BiCGStab).
    #[serde(default)]
    pub laplacian: Laplacian,
    #[serde(default)]
    pub solver: Solver,
}

/// Velocity–pressure monolithic implicit SPH stabilised by variational
/// multiscale subgrid scales (see `sph::vms`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vms {
    /// dt = min(cfl min(h / |v|max, sqrt(h / |g|)), time.dt_max).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// tau = (1/rho) (tau_dyn/dt + c2 |v|/h# + c1 nu/h#^2)^-1.
    #[serde(default = "default_c1")]
    pub c1: f64,
    #[serde(default = "default_c2")]
    pub c2: f64,
    #[serde(default = "default_tau_dyn")]
    pub tau_dyn: f64,
    /// Weight of the odd-even pressure stabilisation beta (K + D G) q, the
    /// narrow minus the wide Laplacian (zero for linear pressure fields).
    #[serde(default = "default_stabilisation")]
    pub stabilisation: f64,
    /// Lind's shifting coefficient A in δr = −A h |v| dt ∇C off the free
    /// surface (0: off).
    #[serde(default = "default_shifting")]
    pub shifting: f64,
    /// Fluid particles with rho/rho_ref below this are the free surface,
    /// p = 0; default: 70 % of the way from the summation density of a
    /// flat surface's first lattice row to its second's (the top row is the
    /// surface).
    pub surface: Option<f64>,
    /// A particle faster than this [m/s] stops the run as diverged; default 20 sqrt(2 g H).
    pub max_speed: Option<f64>,
    /// The pressure block's Laplacian: "corrected" (exact for quadratic
    /// fields, at walls too: the default) or "shao-lo".
    #[serde(default = "default_vms_laplacian")]
    pub laplacian: Laplacian,
    /// BiCGStab; preconditioner "mg" (the default) is Jacobi on the
    /// velocity rows and the cell multigrid on the pressure block,
    /// "jacobi" Jacobi on every row.
    #[serde(default = "default_vms_solver", deserialize_with = "vms_solver")]
    pub solver: Solver,
}

fn default_c1() -> f64 {
    4.0
}

fn default_c2() -> f64 {
    2.0
}

fn default_tau_dyn() -> f64 {
    1.0
}

fn default_stabilisation() -> f64 {
    1.0
}

fn default_vms_laplacian() -> Laplacian {
    Laplacian::Corrected
}

fn default_vms_solver() -> Solver {
    toml::from_str("method = \"bicgstab\"").expect("every solver field has a default")
}

/// A VMS solver table: BiCGStab unless it names a method.
fn vms_solver<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Solver, D::Error> {
    let mut table = toml::Table::deserialize(d)?;
    table.entry("method").or_insert_with(|| "bicgstab".into());
    toml::Value::Table(table).try_into().map_err(serde::de::Error::custom)
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Laplacian {
    #[default]
    ShaoLo,
    Corrected,
}

/// The pressure solve.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// "cg" or "bicgstab".
    #[serde(default = "default_method")]
    pub method: String,
    /// "none", "jacobi", "mg" (multiplicative cell multigrid) or "mg-additive".
    #[serde(default = "default_preconditioner")]
    pub preconditioner: String,
    /// Relative residual |b − A x| / |b| to reach.
    #[serde(default = "default_tol")]
    pub tol: f64,
    #[serde(default = "default_max_iter")]
    pub max_iter: u32,
    /// Iterations between convergence checks (each one host round trip).
    #[serde(default = "default_check_every")]
    pub check_every: u32,
    /// Jacobi sweeps per cell level before and after the coarse correction.
    #[serde(default = "default_sweeps")]
    pub mg_sweeps: u32,
    /// Jacobi damping of the multigrid.
    #[serde(default = "default_omega")]
    pub mg_omega: f64,
    /// Scale of the prolonged coarse corrections.
    #[serde(default = "default_mg_scale")]
    pub mg_scale: f64,
    /// Coarse corrections per cell level: "w" (two, flat iteration counts)
    /// or "v" (one).
    #[serde(default)]
    pub mg_cycle: MgCycle,
    /// Transfer between the particles and the cells: "constant"
    /// (piecewise constant) or "smoothed" (smoothed aggregation: fewer
    /// iterations; Shao-Lo Laplacian, ISPH, one rank).
    #[serde(default)]
    pub mg_transfer: MgTransfer,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MgTransfer {
    #[default]
    Constant,
    Smoothed,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MgCycle {
    V,
    #[default]
    W,
}

impl Default for Solver {
    fn default() -> Self {
        toml::from_str("").expect("every solver field has a default")
    }
}

pub const METHODS: [&str; 2] = ["cg", "bicgstab"];
pub const PRECONDITIONERS: [&str; 4] = ["none", "jacobi", "mg", "mg-additive"];

fn default_isph_alpha() -> f64 {
    0.01
}

fn default_surface() -> f64 {
    0.5
}

fn default_shifting() -> f64 {
    2.0
}

fn default_method() -> String {
    "cg".into()
}

fn default_preconditioner() -> String {
    "mg".into()
}

fn default_tol() -> f64 {
    1e-6
}

fn default_max_iter() -> u32 {
    500
}

fn default_check_every() -> u32 {
    5
}

fn default_sweeps() -> u32 {
    2
}

fn default_omega() -> f64 {
    0.7
}

fn default_mg_scale() -> f64 {
    1.5
}

fn default_delta() -> f64 {
    0.1
}

fn default_cfl() -> f64 {
    0.2
}

/// An absorbing layer (damping zone) across the domain between x = `x0`,
/// where it starts, and x = `x1`, its outer end (x1 < x0 for a layer at
/// the low end): each step the fluid velocity there is multiplied by
/// exp(-strength t² dt), t = (x - x0)/(x1 - x0) clamped to 1, so waves
/// entering it die out over its length instead of reflecting.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    pub x0: f64,
    pub x1: f64,
    /// Relaxation rate at the outer end [1/s].
    #[serde(default = "default_damping_strength")]
    pub strength: f64,
}

fn default_damping_strength() -> f64 {
    20.0
}

/// Load balance on several ranks: every `rebalance_every` steps the ranks
/// count their particles per cell layer; when the largest load passes
/// `rebalance_threshold` times the mean, the slice boundaries move (by
/// whole layers, at most to the neighbours' far ends) to even it out.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parallel {
    #[serde(default = "default_rebalance_every")]
    pub rebalance_every: u64,
    #[serde(default = "default_rebalance_threshold")]
    pub rebalance_threshold: f64,
    /// Seconds a rank waits in a call for the others before it takes one
    /// for lost and ends the run (`ranks::watchdog`).
    #[serde(default = "default_collective_timeout")]
    pub collective_timeout: f64,
    /// The cell multigrid's levels of more cells than this are split over
    /// the ranks (halo exchange of one cell layer); the first level of at
    /// most this many (or the first a rank would own no layer of) is
    /// gathered whole onto every rank and the coarser ones run redundantly.
    #[serde(default = "default_mg_gather_cells")]
    pub mg_gather_cells: u64,
}

impl Default for Parallel {
    fn default() -> Self {
        Self {
            rebalance_every: default_rebalance_every(),
            rebalance_threshold: default_rebalance_threshold(),
            collective_timeout: default_collective_timeout(),
            mg_gather_cells: default_mg_gather_cells(),
        }
    }
}

fn default_collective_timeout() -> f64 {
    crate::ranks::watchdog::DEFAULT_TIMEOUT.as_secs_f64()
}

fn default_mg_gather_cells() -> u64 {
    crate::linalg::multigrid::GATHER_CELLS
}

fn default_rebalance_every() -> u64 {
    50
}

fn default_rebalance_threshold() -> f64 {
    1.1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Simulated time to reach [s].
    pub end: f64,
    /// Upper bound on the time step [s].
    pub dt_max: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum Wall {
    /// A filled box of wall particles.
    Box { lo: Vec<f64>, hi: Vec<f64> },
    /// Walls around the inner box lo..hi, `layers` thick (default: enough
    /// for the kernel support), open at the top unless `open_top = false`.
    Tank {
        lo: Vec<f64>,
        hi: Vec<f64>,
        layers: Option<u32>,
        #[serde(default = "yes")]
        open_top: bool,
    },
    /// A filled polygon of wall particles (2D), vertices in order; fluid
    /// blocks fill around it.
    Polygon { points: Vec<[f64; 2]> },
    /// One layer of wall particles along a polyline (2D) at spacing at most
    /// dx, closed back to its first point unless `closed = false`: the VMS
    /// scheme's Dirichlet walls, any shape. Fluid blocks are clipped to
    /// stay dx/2 clear of it and, when closed, to its inside.
    Line {
        points: Vec<[f64; 2]>,
        #[serde(default = "yes")]
        closed: bool,
    },
    /// Ground: wall particles `layers` thick (default as for tanks) below a
    /// surface, a 2D `profile` of [x, z] points (x increasing) or a 3D ESRI
    /// ASCII `grid` (`.asc`, relative to the case file). Fluid blocks fill
    /// down to it: their particles below the ground are left out. The
    /// values are elevations (z up) or, with `values = "depth"`, depths
    /// (positive down, what bathymetry files give), either from the datum
    /// z = `offset` (default 0): z = offset + value or offset - value.
    /// Unless `values` is given, a fluid block that keeps less than a
    /// quarter of its box above the ground is refused (what a depth file
    /// read as elevations gives). `top`: no wall particles under ground
    /// higher than this elevation (ground no water reaches). `sides`: the
    /// domain faces ("-x", "+x", "-y", "+y") along which a vertical wall
    /// `layers` thick stands on the ground, up to `side_top` (default the
    /// domain's top); fluid blocks keep a spacing clear of it.
    Terrain {
        profile: Option<Vec<[f64; 2]>>,
        grid: Option<std::path::PathBuf>,
        layers: Option<u32>,
        values: Option<super::terrain::Values>,
        #[serde(default)]
        offset: f64,
        top: Option<f64>,
        #[serde(default)]
        sides: Vec<String>,
        side_top: Option<f64>,
    },
    /// A piston wave maker: a box of wall particles moving along +x, either
    /// as Goring's method says for a solitary wave of `height` in water
    /// `depth` deep (default: the tallest fluid block's height), from rest
    /// at t = 0, or along a time series of its displacement (`series`, a
    /// file of `t X` rows relative to the case file: what a lab's paddle
    /// log or a wave-maker transfer function gives; `values =
    /// "velocity"`: `t U` rows of its velocity, which `values` must say),
    /// or as an inflow boundary (`inflow`, a file of `t eta u` rows: the
    /// offshore surface elevation and depth-averaged velocity along +x,
    /// what a propagation model gives, or `t eta` rows, u then from the
    /// long-wave relation): the paddle carries that discharge in and
    /// absorbs the waves that come back to it (see `sph::piston::Inflow`).
    /// `start`: the file's time played at t = 0 (default 0).
    Piston {
        lo: Vec<f64>,
        hi: Vec<f64>,
        height: Option<f64>,
        depth: Option<f64>,
        series: Option<std::path::PathBuf>,
        values: Option<super::drive::SeriesValues>,
        inflow: Option<std::path::PathBuf>,
        start: Option<f64>,
    },
    /// A solid from an STL file (3D; ASCII or binary, a closed mesh, path
    /// relative to the case file): a shell of wall particles `layers` thick
    /// inside its surface (default as for tanks); fluid blocks fill around
    /// it, half a spacing clear.
    Stl { path: std::path::PathBuf, layers: Option<u32> },
}

fn yes() -> bool {
    true
}

pub const FIELDS: [&str; 5] = ["velocity", "pressure", "density", "kind", "id"];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Seconds between VTK snapshots; none when absent.
    pub vtk_interval: Option<f64>,
    /// Seconds between probe samples.
    #[serde(default = "default_probe_interval")]
    pub probe_interval: f64,
    /// Point fields in the snapshots.
    #[serde(default = "default_fields")]
    pub fields: Vec<String>,
    /// PNG frames rendered on the GPU during the run.
    pub render: Option<RenderOutput>,
    /// Maximum flow depth and speed over the terrain, accumulated on the GPU
    /// every step.
    pub inundation: Option<InundationOutput>,
    /// Checkpoints to restart from (`wgsph run --restart`).
    pub checkpoint: Option<CheckpointOutput>,
}

/// `[output.checkpoint]`: the whole state every `steps` steps and/or every
/// `every` of wall time ("30min", "2h", "90s"), the last `keep` kept. A run
/// also writes one when it ends and when SIGTERM or SIGINT stops it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointOutput {
    pub steps: Option<u64>,
    pub every: Option<String>,
    #[serde(default = "default_keep")]
    pub keep: usize,
}

fn default_keep() -> usize {
    2
}

impl CheckpointOutput {
    /// `every` as a duration (a bad one is refused by the case checks).
    pub fn every(&self) -> Result<Option<std::time::Duration>, String> {
        self.every
            .as_deref()
            .map(|e| {
                humantime::parse_duration(e).map_err(|err| {
                    format!("`output.checkpoint.every` = {e:?}: {err}; write a wall time such as \"30min\", \"2h\" or \"90s\"")
                })
            })
            .transpose()
    }
}

/// `[output.inundation]`: maps over the horizontal extent of the domain in
/// cells of `cell` metres (default: the terrain grid's cell size in 3D, 2 dx
/// in 2D).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InundationOutput {
    pub cell: Option<f64>,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            vtk_interval: None,
            probe_interval: default_probe_interval(),
            fields: default_fields(),
            render: None,
            inundation: None,
            checkpoint: None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderOutput {
    /// Seconds between frames.
    pub interval: f64,
    #[serde(default)]
    pub field: RenderField,
    #[serde(default)]
    pub colormap: Colormap,
    /// Fixed colour range; automatic per frame when absent.
    pub range: Option<[f32; 2]>,
    #[serde(default = "default_width")]
    pub width: u32,
    #[serde(default = "default_height")]
    pub height: u32,
    /// 3D only: the camera (default: looking at the domain from the front).
    pub camera: Option<CameraSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub position: Vec<f64>,
    pub target: Vec<f64>,
    /// Vertical field of view [degrees].
    #[serde(default = "default_fov")]
    pub fov: f64,
}

/// What a rendered frame colours the particles by.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RenderField {
    #[default]
    Speed,
    Pressure,
    Density,
    Kind,
}

/// A rendered frame's colormap (the tables are `render::colormap`'s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Colormap {
    #[default]
    Viridis,
    Magma,
    Coolwarm,
}

fn default_width() -> u32 {
    1280
}

fn default_height() -> u32 {
    720
}

fn default_fov() -> f64 {
    40.0
}

fn default_probe_interval() -> f64 {
    1e-3
}

fn default_fields() -> Vec<String> {
    FIELDS.iter().map(|s| s.to_string()).collect()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum Probe {
    /// Pressure at a point, SPH-interpolated (Shepard) from fluid particles.
    Pressure { name: String, at: Vec<f64> },
    /// One velocity component (`axis`, 0 = x) at a point, Shepard-interpolated
    /// from fluid particles.
    Velocity {
        name: String,
        at: Vec<f64>,
        #[serde(default)]
        axis: usize,
    },
    /// Discharge through the plane x = `x` [m³/s; m²/s in 2D]: the x-flux of
    /// the fluid particles within dx/2 of it, Σ V u_x / dx, over y in `lo`..`hi`
    /// in 3D (default: the domain's width).
    Discharge { name: String, x: f64, lo: Option<f64>, hi: Option<f64> },
    /// Height of the free surface above `bottom` at a gauge position (x in
    /// 2D, x and y in 3D), or with `datum` the surface's elevation above
    /// the datum (η relative to still water with `datum` at its level).
    Level {
        name: String,
        at: Vec<f64>,
        #[serde(default)]
        bottom: f64,
        datum: Option<f64>,
    },
    /// Runup: the highest elevation the water reaches over the horizontal
    /// region lo..hi (x in 2D, x and y in 3D), e.g. the dry beach landward
    /// of the initial shoreline: the ground of the highest wall particle
    /// wet by the region's connected water (a fluid particle within 1.2 dx,
    /// joined through fluid particles 2h apart or closer to the region's
    /// lowest water, not alone, standing at least `film` over the wall
    /// particle; the ground is its centre plus dx/2); NaN while the region
    /// is dry.
    Runup {
        name: String,
        lo: Vec<f64>,
        hi: Vec<f64>,
        /// The least water depth over wet ground [m]; default dx/4.
        film: Option<f64>,
    },
    /// Wet/dry front: the farthest first-axis coordinate a fluid particle
    /// reaches over the region, towards `toward` ("-x", the default, or
    /// "+x"); NaN while the region is dry.
    Front {
        name: String,
        lo: Vec<f64>,
        hi: Vec<f64>,
        #[serde(default = "default_toward")]
        toward: String,
    },
    /// A transect of the free surface: `count` level gauges evenly from
    /// `lo` to `hi` (x in 2D, x and y in 3D), columns `name@x` (`name@x:y`).
    Levels {
        name: String,
        lo: Vec<f64>,
        hi: Vec<f64>,
        count: usize,
        #[serde(default)]
        bottom: f64,
        datum: Option<f64>,
    },
}

impl Probe {
    pub fn name(&self) -> &str {
        match self {
            Probe::Pressure { name, .. }
            | Probe::Velocity { name, .. }
            | Probe::Discharge { name, .. }
            | Probe::Level { name, .. }
            | Probe::Runup { name, .. }
            | Probe::Front { name, .. }
            | Probe::Levels { name, .. } => name,
        }
    }

    /// The probes this one samples: a transect's gauges, else itself.
    pub fn expand(&self) -> Vec<Probe> {
        let Probe::Levels { name, lo, hi, count, bottom, datum } = self else {
            return vec![self.clone()];
        };
        (0..*count)
            .map(|k| {
                let s = k as f64 / (count - 1).max(1) as f64;
                let at: Vec<f64> = lo.iter().zip(hi).map(|(a, b)| a + s * (b - a)).collect();
                let place: Vec<String> = at.iter().map(|x| format!("{x:.4}")).collect();
                Probe::Level { name: format!("{name}@{}", place.join(":")), at, bottom: *bottom, datum: *datum }
            })
            .collect()
    }
}

impl Case {
    pub fn dimension(&self) -> Dim {
        Dim::from_n(self.dim).expect("validated")
    }

    pub fn h(&self) -> f64 {
        self.h_ratio * self.dx
    }

    /// The WCSPH settings, or None for another scheme.
    pub fn wcsph(&self) -> Option<&Wcsph> {
        match &self.scheme {
            Scheme::Wcsph(w) => Some(w),
            _ => None,
        }
    }

    /// (H/d, d) of the first fluid block carrying a solitary wave.
    pub fn solitary_wave(&self) -> Option<(f64, f64)> {
        let v = self.dim - 1;
        self.fluid.iter().find_map(|b| {
            let d = b.hi[v] - b.lo[v];
            b.solitary.as_ref().map(|s| (s.height / d, d))
        })
    }

    /// The height of the tallest fluid block.
    pub fn fluid_height(&self) -> f64 {
        let v = self.dim - 1;
        self.fluid.iter().map(|b| b.hi[v] - b.lo[v]).fold(0.0, f64::max)
    }

    /// |g|, or 9.81 for a gravity-free case (used for default sound speeds).
    pub fn g(&self) -> f64 {
        let g = self.physics.gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
        if g > 0.0 {
            g
        } else {
            9.81
        }
    }

    /// The speed of sound: given, or 10 sqrt(2 g H) for the tallest fluid block.
    /// The ground of the first terrain wall, if any.
    pub fn ground(&self) -> Result<Option<super::terrain::Ground>> {
        for w in &self.wall {
            if let Wall::Terrain { profile, grid, values, offset, .. } = w {
                let values = values.unwrap_or_default();
                return super::terrain::Ground::load(profile.as_deref(), grid.as_deref(), values, *offset).map(Some);
            }
        }
        Ok(None)
    }

    pub fn c0(&self) -> f64 {
        self.wcsph().and_then(|w| w.c0).unwrap_or_else(|| 10.0 * (2.0 * self.g() * self.fluid_height()).sqrt())
    }

    /// The wall function's roughness for the kernels; negative: none.
    pub fn wall_ks(&self) -> f32 {
        self.physics.wall_friction.as_ref().map_or(-1.0, |f| f.roughness as f32)
    }

    /// Wall layers of a tank: given, or enough to cover the support 2h.
    pub fn tank_layers(&self, layers: Option<u32>) -> u32 {
        layers.unwrap_or_else(|| (2.0 * self.h() / self.dx - 1e-9).ceil() as u32)
    }
}

/// Reads, overrides and validates a case file.
pub fn load_case(path: &std::path::Path, sets: &[String]) -> Result<Case> {
    let mut case: Case = super::load(path, sets)?;
    // Terrain grids and paddle series are named relative to the case file.
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    for w in &mut case.wall {
        if let Wall::Terrain { grid: Some(g), .. }
        | Wall::Piston { series: Some(g), .. }
        | Wall::Piston { inflow: Some(g), .. }
        | Wall::Stl { path: g, .. } = w
        {
            if g.is_relative() {
                *g = dir.join(&*g);
            }
        }
    }
    case.validate().with_context(|| format!("case file {}", path.display()))?;
    Ok(case)
}
