//! The case file, as TOML (serde; unknown keys are refused). SI units
//! throughout; the README documents every key.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    #[serde(default)]
    pub case: CaseMeta,
    pub materials: BTreeMap<String, Material>,
    pub particles: ParticleSpec,
    #[serde(default)]
    pub domain: DomainSpec,
    #[serde(default)]
    pub fluid: Vec<FluidBlock>,
    #[serde(default)]
    pub wall: Vec<WallBlock>,
    #[serde(default)]
    pub walls: WallSettings,
    #[serde(default)]
    pub solid: Vec<SolidBlock>,
    /// Inlet buffer (flow along +x): prescribed velocity U(t).
    #[serde(default)]
    pub inlet: Option<InletSpec>,
    /// Outlet buffer: P = 0, velocity extrapolated.
    #[serde(default)]
    pub outlet: Option<OutletSpec>,
    /// Cross-sections x = const whose volume rate and mean pressure go to sections.csv.
    #[serde(default)]
    pub section: Vec<SectionSpec>,
    /// Bodies whose fluid force goes to forces.csv (`forces.rs`).
    #[serde(default)]
    pub force: Vec<ForceSpec>,
    #[serde(default)]
    pub solid_numerics: SolidNumericsSpec,
    #[serde(default)]
    pub tracer: Vec<TracerSpec>,
    #[serde(default)]
    pub body_force: BodyForceSpec,
    pub time: TimeSpec,
    #[serde(default)]
    pub pressure: PressureSpec,
    #[serde(default)]
    pub shifting: Option<ShiftingSpec>,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub checkpoint: CheckpointSpec,
    #[serde(default)]
    pub probe: Vec<ProbeSpec>,
    /// The analytic solution of the case, if it has one (validation, `compare`).
    #[serde(default)]
    pub analytic: Option<crate::analytic::AnalyticSpec>,
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CaseMeta {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Reference density ρ0 (kg/m³).
    pub density: f64,
    /// Dynamic viscosity μ (Pa·s).
    #[serde(default)]
    pub viscosity: f64,
    /// Elastic solids: shear modulus G (Pa).
    pub shear_modulus: Option<f64>,
    /// Elastic solids: bulk modulus K of P = K(ρ/ρ0 − 1) (Pa).
    pub bulk_modulus: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Initial particle spacing Δx (m).
    pub dx: f64,
    /// Smoothing length over spacing, h/Δx.
    #[serde(default = "one")]
    pub h_over_dx: f64,
    /// Skin of the neighbour list, as a fraction of the kernel support (0: a
    /// fresh search every step). Its value changes only the speed and the
    /// memory. A skin keeps each row ascending; without one, the jacobi and
    /// wcsph steps take rows in the search's own order (`RowOrder::Gather`),
    /// so for them skin 0 and skin > 0 differ at round-off (the order of each
    /// row's sums); cg takes ascending rows either way.
    #[serde(default)]
    pub neighbour_skin: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Periodic in x over [lo, hi) (m).
    pub periodic_x: Option<[f64; 2]>,
    /// Periodic in y over [lo, hi) (m).
    pub periodic_y: Option<[f64; 2]>,
}

/// A number or an expression in x and y.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged, expecting = "a number or a string holding an expression in x and y, e.g. \"sin(2*pi*x)\"")]
pub enum Value {
    Num(f64),
    Expr(String),
}

impl Default for Value {
    fn default() -> Self {
        Value::Num(0.0)
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidBlock {
    #[serde(default)]
    pub name: String,
    pub material: String,
    /// Extent [x_min, x_max] (m).
    pub x: [f64; 2],
    /// Extent [y_min, y_max] (m).
    pub y: [f64; 2],
    /// Initial velocity [u, v] (m/s): numbers or expressions in x, y.
    #[serde(default)]
    pub velocity: [Value; 2],
    /// Start with the inlet's velocity profile at t = 0 (u of the particle's
    /// row, v = 0) in place of `velocity`: the developed flow the inlet feeds,
    /// so that inlet and channel agree from the first step.
    #[serde(default)]
    pub inlet_profile: bool,
    /// Initial pressure (Pa): the first warm start.
    #[serde(default)]
    pub pressure: Value,
    /// Random displacement of the lattice, as a fraction of Δx (each
    /// coordinate uniform in ±perturb/2; deterministic). A perfect lattice
    /// stretched by a symmetric flow has ∇C = 0 by symmetry, so shifting
    /// cannot act on it.
    #[serde(default)]
    pub perturb: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallBlock {
    #[serde(default)]
    pub name: String,
    pub material: String,
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// Prescribed velocity [u, v] (m/s), constant.
    #[serde(default)]
    pub velocity: [f64; 2],
    /// Unit normal of the fluid-facing surface; detected from the fluid blocks when absent.
    pub normal: Option<[f64; 2]>,
    /// A cylinder: keep only the lattice points inside this circle [x_c, y_c, r]
    /// (m); its normals are radial. It may sit inside a fluid block, which then
    /// leaves out the points inside the circle.
    #[serde(default)]
    pub circle: Option<[f64; 3]>,
    /// A polygon [[x, y], ...] (m, at least 3 vertices, either sense): keep the
    /// lattice points inside it (or inside the circle, when both are given:
    /// their union, e.g. a cylinder with a flag). Like a circle it may sit
    /// inside a fluid block; normals and depths are those of the nearest
    /// point of the shape's boundary.
    #[serde(default)]
    pub polygon: Option<Vec<[f64; 2]>>,
}

impl WallBlock {
    /// The circle and/or polygon cut from the block, if any.
    pub fn shape(&self) -> Option<super::shapes::Shape<'_>> {
        (self.circle.is_some() || self.polygon.is_some())
            .then_some(super::shapes::Shape { circle: self.circle, polygon: self.polygon.as_deref() })
    }
}

/// An elastic body: a rectangle of solid particles, with clamped sub-regions.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidBlock {
    #[serde(default)]
    pub name: String,
    /// A material with `shear_modulus` and `bulk_modulus`.
    pub material: String,
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// Spacing of the solid's particles (m); default `[particles] dx`.
    pub dx: Option<f64>,
    /// Initial velocity [u, v] (m/s): numbers or expressions in x, y.
    #[serde(default)]
    pub velocity: [Value; 2],
    /// Rectangles [x_min, x_max, y_min, y_max] (m) whose particles are held fixed.
    #[serde(default)]
    pub clamp: Vec<[f64; 4]>,
    /// Keep only the lattice points inside this circle [x_c, y_c, r] (m): a disc
    /// cut from the block's rectangle.
    pub circle: Option<[f64; 3]>,
}

/// An inlet buffer: a rectangle of fluid particles moving with the prescribed
/// velocity; the flow enters the fluid at its downstream edge `x[1]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InletSpec {
    /// The fluid material it feeds.
    pub material: String,
    /// Extent [x_min, x_max] (m); at least one kernel support long.
    pub x: [f64; 2],
    /// Extent [y_min, y_max] (m): the channel section.
    pub y: [f64; 2],
    /// The section-mean velocity U(t) (m/s): a number, or { a, b, period } for
    /// U = a + b sin(2πt/period) (seed eq. 30).
    pub velocity: SignalSpec,
    /// "plug" (default), "parabolic" or "womersley".
    #[serde(default)]
    pub profile: crate::boundary::inflow_profile::ProfileKind,
    /// "profile" (default): the rows keep the profile's shape at all times;
    /// "fluid": the profile at t = 0, then the fluid's own shape just
    /// downstream, shifted to the mean U(t) (`OpenBoundaries::inlet_shape`).
    #[serde(default)]
    pub shape: InletShape,
    /// The inlet's rows of the pressure equation: "continuity" (default):
    /// the compression at its particles plus the source of the imposed
    /// gradient; "extension": that source only (boundary/open.rs,
    /// `inlet_rows_extend`).
    #[serde(default)]
    pub pressure_rows: InletPressureRows,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InletPressureRows {
    #[default]
    Continuity,
    Extension,
}

/// How an inlet's velocity varies across the section after t = 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InletShape {
    #[default]
    Profile,
    Fluid,
}

/// An outlet buffer: fluid particles at P = 0; the flow leaves the fluid at `x[0]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutletSpec {
    pub material: String,
    /// Extent [x_min, x_max] (m); at least one kernel support long.
    pub x: [f64; 2],
    pub y: [f64; 2],
}

/// A body for forces.csv: the fluid's pressure and viscous force on the
/// particles of the named `[[wall]]` and `[[solid]]` blocks, summed.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    pub name: String,
    pub blocks: Vec<String>,
    /// A box [x0, x1] × [y0, y1] (m) around the body, in the fluid: forces.csv
    /// then also has the force from the momentum balance over it
    /// (`control_volume.rs`). Both or neither.
    #[serde(default)]
    pub box_x: Option<[f64; 2]>,
    #[serde(default)]
    pub box_y: Option<[f64; 2]>,
}

/// A cross-section x = const for the volume rate Q = ∫u dy and the mean pressure.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SectionSpec {
    pub name: String,
    /// Position of the section (m).
    pub x: f64,
}

/// Artificial viscosity and stress of the solids (Gray et al. 2001), and an
/// optional velocity damping for static problems.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidNumericsSpec {
    #[serde(default = "av_alpha")]
    pub alpha: f64,
    #[serde(default = "av_beta")]
    pub beta: f64,
    #[serde(default = "as_eps")]
    pub epsilon: f64,
    #[serde(default = "as_n")]
    pub n: i32,
    /// Damping rate γ (1/s) of du/dt −= γu; 0 for dynamics.
    #[serde(default)]
    pub damping: f64,
    /// Kernel-gradient correction (Bonet & Lok 1999) of the velocity gradient.
    #[serde(default = "yes")]
    pub gradient_correction: bool,
    /// "jaumann" (the seed's hypo-elastic model, default) or "total-lagrangian".
    #[serde(default)]
    pub formulation: crate::physics::solid_momentum::Formulation,
    /// Total-Lagrangian only: "quadratic" (default) or "kernel-corrected".
    #[serde(default)]
    pub tl_gradient: crate::physics::solid_momentum::TlGradient,
}

impl Default for SolidNumericsSpec {
    fn default() -> Self {
        SolidNumericsSpec {
            alpha: av_alpha(),
            beta: av_beta(),
            epsilon: as_eps(),
            n: as_n(),
            damping: 0.0,
            gradient_correction: true,
            formulation: Default::default(),
            tl_gradient: Default::default(),
        }
    }
}

fn av_alpha() -> f64 {
    1.0
}
fn av_beta() -> f64 {
    1.0
}
fn as_eps() -> f64 {
    0.3
}
fn as_n() -> i32 {
    4
}

/// A tracked particle: the one nearest to `at` at t = 0; writes its position,
/// displacement, velocity, pressure and stress (CSV) at every output time.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TracerSpec {
    pub name: String,
    pub at: [f64; 2],
}

/// Settings of the no-slip wall treatment.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallSettings {
    /// Cap of the ghost-velocity factor β (eq. 29); Morris et al. 1997 use 1.5.
    #[serde(default = "beta_max")]
    pub beta_max: f64,
    /// The walls' pressure (boundary/walls.rs): `"rows"` (default), rows of
    /// the fluid's PPE, or in the weakly compressible step the equation of
    /// state of their carried density; `"extrapolated"`, the fluid's pressure
    /// continued hydrostatically into the wall (Adami et al. 2012; implicit,
    /// in the PPE, or explicit), for free surfaces under gravity.
    #[serde(default)]
    pub pressure: WallPressureSpec,
    /// A fluid particle that has crossed the surface line of its nearest
    /// wall particle, inside that particle's lattice cell (inside the wall),
    /// is put back on the line and loses its velocity into the wall
    /// (`boundary::walls::keep_out`). Unset: on where the fluid has a free
    /// surface (`[pressure] free_surface`), off elsewhere; `case::parse`
    /// resolves it ([`Self::keeps_out`]).
    #[serde(default)]
    pub no_penetration: Option<bool>,
}

/// `[walls] pressure`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum WallPressureSpec {
    #[default]
    Rows,
    Extrapolated,
}

impl Default for WallSettings {
    fn default() -> Self {
        WallSettings { beta_max: beta_max(), pressure: WallPressureSpec::default(), no_penetration: None }
    }
}

impl WallSettings {
    /// Whether the step keeps fluid particles out of the walls: as set, or
    /// where unset, whether the fluid has a free surface.
    pub fn keeps_out(&self, free_surface: bool) -> bool {
        self.no_penetration.unwrap_or(free_surface)
    }
}

fn beta_max() -> f64 {
    crate::boundary::walls::DEFAULT_BETA_MAX
}

/// One axis of the body force: a constant, or a + b sin(2πt/T).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a number or a table { a = .., b = .., period = .., ramp = .. } (b, period and ramp optional)"
)]
pub enum SignalSpec {
    Constant(f64),
    Pulsed(PulsedSpec),
}

impl Default for SignalSpec {
    fn default() -> Self {
        SignalSpec::Constant(0.0)
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PulsedSpec {
    pub a: f64,
    #[serde(default)]
    pub b: f64,
    /// Period of the b part (s); default 1 (unused when b = 0).
    #[serde(default = "one")]
    pub period: f64,
    /// Start-up ramp (s): the signal times (1 − cos(πt/ramp))/2 until t = ramp.
    pub ramp: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BodyForceSpec {
    #[serde(default)]
    pub x: SignalSpec,
    #[serde(default)]
    pub y: SignalSpec,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// End time (s).
    pub t_end: f64,
    /// Fixed time step (s); by default the smallest stability limit, every step.
    pub dt: Option<f64>,
    /// Expected peak speed (m/s) for the advective limit, when larger than the current one.
    pub max_speed: Option<f64>,
    #[serde(default = "c_visc")]
    pub viscous: f64,
    #[serde(default = "c_cfl")]
    pub cfl: f64,
    #[serde(default = "c_force")]
    pub force: f64,
    /// Courant number of the solids' elastic-wave limit (default: `cfl`).
    pub elastic: Option<f64>,
    /// Multi-rate stepping (`multirate`): the step is the fluid's own, and
    /// coupled elastic solids take sub-steps at their elastic limit within it.
    #[serde(default)]
    pub multirate: bool,
    /// Multi-rate: at most this many solid sub-steps per step (caps the step
    /// at `max_substeps` elastic steps; default: no cap). Ignored single-rate.
    pub max_substeps: Option<u32>,
    /// How the correction moves the particles: `"central"` (seed eq. 27,
    /// x^{n+1} = xⁿ + Δt (uⁿ + u^{n+1})/2) or `"symplectic"` (x^{n+1} = xⁿ +
    /// Δt u^{n+1}); README, *Choices made*. Unset: symplectic where the fluid
    /// has a free surface (`[pressure] free_surface`: a liquid at rest under
    /// gravity, which nothing damps), central elsewhere; `case::parse`
    /// resolves it.
    #[serde(default)]
    pub positions: Option<PositionUpdate>,
}

impl TimeSpec {
    /// The position update: as set, or where unset, symplectic with a free
    /// surface and central (seed eq. 27) without.
    pub fn position_update(&self, free_surface: bool) -> PositionUpdate {
        self.positions.unwrap_or(if free_surface { PositionUpdate::Symplectic } else { PositionUpdate::Central })
    }
}

/// `[time] positions`: the position update of the correction (step/correction.rs).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PositionUpdate {
    /// Seed eq. 27: the mean of uⁿ and u^{n+1}. With the forces of xⁿ it
    /// amplifies an undamped oscillation of frequency ω by (1 + ω²Δt²/2)^½
    /// per step, a growth rate of ω²Δt/4.
    #[default]
    Central,
    /// Symplectic Euler, u^{n+1} then x^{n+1} = xⁿ + Δt u^{n+1}: neutral for
    /// such an oscillation.
    Symplectic,
}

fn c_visc() -> f64 {
    0.125
}
fn c_cfl() -> f64 {
    0.25
}
fn c_force() -> f64 {
    0.25
}

/// The pressure step.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// Explicit Jacobi iteration of the PPE (seed eq. 24).
    #[default]
    Jacobi,
    /// The PPE assembled (faer sparse, m-symmetrised) and solved by conjugate gradients.
    Cg,
    /// Weakly compressible: equation of state, no PPE.
    Wcsph,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureSpec {
    #[serde(default)]
    pub solver: SolverKind,
    /// α of the density relaxation (physics/density_relaxation.rs), projection
    /// solvers only; 0 (default): the seed's divergence-free projection.
    #[serde(default)]
    pub density_relaxation: f64,
    /// The fluid's pressure gradient in the correction: seed eq. 25
    /// (`"symmetric"`, default) or the difference form (`"difference"`).
    #[serde(default)]
    pub gradient: GradientSpec,
    /// Free surfaces in the fluid (projection solvers): fluid particles whose
    /// volume fraction is below `free_surface_fraction` of a full lattice's are
    /// Dirichlet rows P = 0 (physics/free_surface.rs). The weakly compressible
    /// step needs no such rows and ignores it.
    #[serde(default)]
    pub free_surface: bool,
    /// The threshold of `free_surface` (0.9: the first row of a flat surface).
    #[serde(default = "free_surface_fraction")]
    pub free_surface_fraction: f64,
    /// With `free_surface`: the fluid rows whose volume fraction is below this
    /// take the renormalised difference gradient, as the surface rows do
    /// (0: none, the default; 0.999: the first two rows of a flat surface;
    /// physics/free_surface.rs).
    #[serde(default)]
    pub renormalised_below: f64,
    /// With `free_surface`: the fluid's PPE rows take the Laplacian of the
    /// hydrostatic field ρ0 g·x as a source, so that a liquid at rest solves
    /// them exactly (true; physics/free_surface.rs). It changes nothing
    /// without a body force or a free surface.
    #[serde(default = "yes")]
    pub hydrostatic_rows: bool,
    /// Clip the pressure of fluid and walls at zero after each solve (or
    /// equation of state): water does not sustain tension, and a free-surface jet at
    /// negative pressure was drawn into the floor (cases/elastic_gate.toml).
    #[serde(default)]
    pub clamp_negative: bool,
    #[serde(default)]
    pub jacobi: JacobiSpec,
    #[serde(default)]
    pub cg: CgSpec,
    #[serde(default)]
    pub wcsph: WcsphSpec,
}

impl Default for PressureSpec {
    fn default() -> Self {
        PressureSpec {
            solver: SolverKind::default(),
            density_relaxation: 0.0,
            gradient: GradientSpec::default(),
            free_surface: false,
            free_surface_fraction: free_surface_fraction(),
            renormalised_below: 0.0,
            hydrostatic_rows: true,
            clamp_negative: false,
            jacobi: JacobiSpec::default(),
            cg: CgSpec::default(),
            wcsph: WcsphSpec::default(),
        }
    }
}

/// `[pressure] gradient` (physics/pressure_gradient.rs).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum GradientSpec {
    #[default]
    Symmetric,
    Difference,
}

/// The algorithm of `[pressure.cg]`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum CgMethodSpec {
    /// Jacobi-preconditioned CG (ours, parallel, deterministic).
    #[default]
    Pcg,
    /// faer's CG (sequential), for cross-checks.
    FaerCg,
    /// faer's sparse Cholesky, direct.
    Cholesky,
    /// CG preconditioned by the Cholesky factor of an earlier step, refreshed
    /// when it needs more than `refactor_iterations` iterations.
    CholeskyPcg,
    /// CG preconditioned by a smoothed-aggregation multigrid V-cycle.
    AmgPcg,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CgSpec {
    /// Relative residual of the symmetrised system (1e-8).
    #[serde(default = "cg_tol")]
    pub tolerance: f64,
    #[serde(default = "cg_max")]
    pub max_iterations: u32,
    #[serde(default = "yes")]
    pub warm_start: bool,
    #[serde(default)]
    pub method: CgMethodSpec,
    /// `cholesky-pcg`: PCG iterations after which the factor is refreshed (8).
    #[serde(default = "cg_refactor")]
    pub refactor_iterations: u32,
}

impl Default for CgSpec {
    fn default() -> Self {
        CgSpec {
            tolerance: cg_tol(),
            max_iterations: cg_max(),
            warm_start: true,
            method: CgMethodSpec::Pcg,
            refactor_iterations: cg_refactor(),
        }
    }
}

fn free_surface_fraction() -> f64 {
    crate::physics::free_surface::FLUID_FRACTION
}

fn cg_refactor() -> u32 {
    sphfsi_solvers::cg::DEFAULT_REFACTOR_ITERATIONS
}

fn cg_tol() -> f64 {
    1e-8
}
fn cg_max() -> u32 {
    5000
}

/// The equation of state of `[pressure.wcsph]`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum EosSpec {
    #[default]
    Linear,
    Tait,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WcsphSpec {
    /// Sound speed c0 (m/s); default 10 × `[time] max_speed`.
    pub sound_speed: Option<f64>,
    #[serde(default)]
    pub eos: EosSpec,
    /// γ of the Tait equation (7).
    pub gamma: Option<f64>,
    /// δ of the δ-SPH density diffusion (0.1).
    pub delta: Option<f64>,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JacobiSpec {
    #[serde(default = "omega")]
    pub omega: f64,
    #[serde(default = "tol")]
    pub tolerance: f64,
    #[serde(default = "min_it")]
    pub min_iterations: u32,
    #[serde(default = "max_it")]
    pub max_iterations: u32,
    #[serde(default = "yes")]
    pub warm_start: bool,
}

impl Default for JacobiSpec {
    fn default() -> Self {
        JacobiSpec {
            omega: omega(),
            tolerance: tol(),
            min_iterations: min_it(),
            max_iterations: max_it(),
            warm_start: true,
        }
    }
}

fn omega() -> f64 {
    0.5
}
fn tol() -> f64 {
    1e-6
}
fn min_it() -> u32 {
    1
}
fn max_it() -> u32 {
    2000
}
fn yes() -> bool {
    true
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShiftingSpec {
    /// A in D = A h² (Lind et al. 2012; ≤ 0.5).
    #[serde(default = "half")]
    pub coefficient: f64,
    /// R of the anti-clumping term.
    #[serde(default = "clump_r")]
    pub clump_r: f64,
    /// n of the anti-clumping term.
    #[serde(default = "clump_n")]
    pub clump_n: i32,
    /// Shift fluid particles within a kernel support of an inlet or outlet
    /// buffer too (default true); false leaves them unshifted.
    #[serde(default = "yes")]
    pub near_buffers: bool,
    /// Correct the velocity to the shifted position, u += (δr·∇)u (default
    /// true, Lind et al. 2012 eq. 27); false moves the particles only.
    #[serde(default = "yes")]
    pub velocity_correction: bool,
    /// D = A h² per step (`"per-step"`, Lind et al. 2012, the default) or
    /// D = A h |u| Δt (`"velocity"`, Skillen et al. 2013).
    #[serde(default)]
    pub form: ShiftFormSpec,
}

/// `[shifting] form`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ShiftFormSpec {
    #[default]
    PerStep,
    Velocity,
}

fn half() -> f64 {
    0.5
}
fn clump_r() -> f64 {
    0.2
}
fn clump_n() -> i32 {
    4
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Interval between outputs of probes and diagnostics (s).
    pub every: Option<f64>,
    /// Interval between the rows of forces.csv (s), on its own cadence: a
    /// row after the first step that reaches each multiple of it (steps are
    /// not shortened to land on it); 0: a row after every step. Unset: a
    /// row at every output.
    #[serde(default)]
    pub forces_every: Option<f64>,
    /// Re-sort particles in Morton order every this many steps (0: never).
    #[serde(default = "sort_every")]
    pub sort_every: u64,
    /// Write a VTK frame (ParaView) at every output time.
    #[serde(default = "yes")]
    pub vtk: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { every: None, forces_every: None, sort_every: sort_every(), vtk: true }
    }
}

/// When checkpoints are written (also always at the end of a run and on SIGINT/SIGTERM).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointSpec {
    /// Every this many steps (0: off).
    #[serde(default)]
    pub every_steps: u64,
    /// Every this many seconds of wall-clock time (0: off).
    #[serde(default = "ck_seconds")]
    pub every_seconds: f64,
    /// How many checkpoints to keep.
    #[serde(default = "ck_keep")]
    pub keep: usize,
}

impl Default for CheckpointSpec {
    fn default() -> Self {
        CheckpointSpec { every_steps: 0, every_seconds: ck_seconds(), keep: ck_keep() }
    }
}

fn ck_seconds() -> f64 {
    600.0
}
fn ck_keep() -> usize {
    3
}

fn sort_every() -> u64 {
    20
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    pub name: String,
    /// Start point (m).
    pub from: [f64; 2],
    /// End point (m).
    pub to: [f64; 2],
    /// Number of sample points, ≥ 2.
    pub points: usize,
}
