//! The scene schema: what a TOML scene file may contain.
//!
//! Every struct denies unknown fields, so a typo is an error that names the key and its line.
//! All quantities are SI (m, kg, s, Pa, N/m). The commented reference is
//! `reference_inputs/vfunnel_mortar.toml`; the README carries the same table.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A whole scene.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name used in reports.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The effects this scene calls for. Only these are computed.
    pub effects: Vec<Effect>,
    pub geometry: GeometrySpec,
    /// Particle materials (`[[materials]]`); particles name one of them.
    pub materials: Vec<MaterialSpec>,
    #[serde(default)]
    pub walls: WallSpec,
    pub particles: ParticleSpec,
    #[serde(default)]
    pub contact: ContactSpec,
    pub time: TimeSpec,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub neighbour: NeighbourSpec,
    #[serde(default)]
    pub watchdog: WatchdogSpec,
    #[serde(default)]
    pub comparison: ComparisonSpec,
    // bonds issue: sections of the `bonds` and `clumps` effects (see bonds_schema)
    /// Parallel bonds, with the `bonds` effect. (Skipped when absent so that the scene hash of
    /// scenes without it is unchanged.)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bonds: Option<super::bonds_schema::BondsSpec>,
    /// Rigid clumps, with the `clumps` effect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clumps: Option<super::bonds_schema::ClumpsSpec>,
    /// Time after mixing and kinetics, with the `flocculation` and `hydration` effects.
    /// (Skipped when absent, so zero-age scene hashes are unchanged.)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aging: Option<super::aging_schema::AgingSpec>,
    /// Threads of the native engine (performance issue). Not physics, but two threads sum the
    /// contact forces in another order, so a non-default value enters the scene hash.
    #[serde(default, skip_serializing_if = "ParallelSpec::is_default")]
    pub parallel: ParallelSpec,
}

/// An effect a scene may call for.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    /// Uniform gravity, `geometry.gravity`.
    Gravity,
    /// Coulomb friction with tangential history at contacts (otherwise frictionless).
    Friction,
    /// Rolling resistance torque (`contact.rolling_model`).
    RollingResistance,
    /// Parallel bonds (`[bonds]`).
    Bonds,
    /// Bond strength follows the flocculation kinetics (`[aging.flocculation]`).
    Flocculation,
    /// Hydrated particles join their neighbours into clumps (`[aging.hydration]`).
    Hydration,
    /// Rigid clumps (`[clumps]`).
    Clumps,
}

impl Effect {
    pub fn implemented(self) -> bool {
        matches!(
            self,
            Effect::Gravity
                | Effect::Friction
                | Effect::RollingResistance
                | Effect::Bonds // bonds issue
                | Effect::Clumps // bonds issue
                | Effect::Flocculation
                | Effect::Hydration
        )
    }
    pub fn name(self) -> &'static str {
        match self {
            Effect::Gravity => "gravity",
            Effect::Friction => "friction",
            Effect::RollingResistance => "rolling_resistance",
            Effect::Bonds => "bonds",
            Effect::Flocculation => "flocculation",
            Effect::Hydration => "hydration",
            Effect::Clumps => "clumps",
        }
    }
}

/// Walls of the scene: a built-in V-funnel or STL files, plus optional infinite planes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GeometrySpec {
    /// Built-in mortar V-funnel.
    pub vfunnel: Option<VFunnelSpec>,
    /// Walls from STL files (paths relative to the scene file).
    pub stl: Option<StlSpec>,
    /// Particles whose centre falls below this height are counted as discharged and removed
    /// (m). Default: 0.02 m below the gate.
    pub sink_z: Option<f64>,
    /// Gravity vector (m/s^2), used when the `gravity` effect is on.
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Extra infinite planes (walls), e.g. a floor for single-contact checks.
    #[serde(default)]
    pub planes: Vec<PlaneSpec>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// The V-funnel for self-compacting mortar. Origin at the centre of the outlet's lower end, z up,
/// x across the width, y across the thickness.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VFunnelSpec {
    #[serde(default = "d_top_width")]
    pub top_width: f64,
    #[serde(default = "d_thickness")]
    pub thickness: f64,
    #[serde(default = "d_wedge_height")]
    pub wedge_height: f64,
    #[serde(default = "d_outlet")]
    pub outlet_width: f64,
    #[serde(default = "d_outlet")]
    pub outlet_height: f64,
    /// Optional straight section above the wedge (m).
    #[serde(default)]
    pub extension_height: f64,
}

fn d_top_width() -> f64 {
    0.27
}
fn d_thickness() -> f64 {
    0.03
}
fn d_wedge_height() -> f64 {
    0.24
}
fn d_outlet() -> f64 {
    0.03
}

impl Default for VFunnelSpec {
    fn default() -> Self {
        VFunnelSpec {
            top_width: d_top_width(),
            thickness: d_thickness(),
            wedge_height: d_wedge_height(),
            outlet_width: d_outlet(),
            outlet_height: d_outlet(),
            extension_height: 0.0,
        }
    }
}

/// Walls from STL files.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StlSpec {
    /// Side walls, one or more files.
    pub walls: Vec<PathBuf>,
    /// The gate: closed while filling and settling, removed at the gate opening.
    pub gate: Option<PathBuf>,
    /// Box in which particles are inserted (m).
    pub fill_lo: [f64; 3],
    pub fill_hi: [f64; 3],
}

/// An infinite plane wall through `point`, `normal` pointing to the side where particles are.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    pub point: [f64; 3],
    pub normal: [f64; 3],
    /// A gate plane is removed at the gate opening.
    #[serde(default)]
    pub gate: bool,
}

/// A particle material.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    /// kg/m^3
    pub density: f64,
    /// Young's modulus (Pa)
    pub young: f64,
    pub poisson: f64,
    /// Coefficient of restitution, in (0, 1].
    pub restitution: f64,
    /// Particle–particle Coulomb friction coefficient.
    pub friction: f64,
    /// Particle–wall Coulomb friction coefficient.
    pub wall_friction: f64,
    /// Rolling friction coefficient (dimensionless), used with `rolling_resistance`.
    #[serde(default)]
    pub rolling_friction: f64,
    /// Rolling friction against walls; default: `rolling_friction`.
    pub wall_rolling_friction: Option<f64>,
}

/// Wall elastic properties.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Young's modulus of the walls (Pa); default: that of the particle material.
    pub young: Option<f64>,
    /// Poisson ratio of the walls; default: that of the particle material.
    pub poisson: Option<f64>,
    /// Rigid walls: the wall term drops out of the effective modulus.
    #[serde(default)]
    pub rigid: bool,
}

/// One size class of a size distribution by mass fraction.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SizeClass {
    pub radius: f64,
    pub mass_fraction: f64,
}

/// The particles to insert.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Material name; default: the first material.
    pub material: Option<String>,
    /// Monodisperse radius (m). Give this or `size_distribution`.
    pub radius: Option<f64>,
    /// Radii by mass fraction (fractions sum to 1).
    pub size_distribution: Option<Vec<SizeClass>>,
    /// Number of particles. Give this or `fill_height`.
    pub count: Option<usize>,
    /// Fill up to this height after settling (m), assuming `settled_solid_fraction`.
    pub fill_height: Option<f64>,
    #[serde(default = "d_solid_fraction")]
    pub settled_solid_fraction: f64,
    /// Seed of the fill (positions, size assignment).
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Insertion lattice spacing as a multiple of the largest diameter.
    #[serde(default = "d_spacing")]
    pub insertion_spacing: f64,
}

fn d_solid_fraction() -> f64 {
    0.6
}
fn d_seed() -> u64 {
    1
}
fn d_spacing() -> f64 {
    1.1
}

/// Normal contact law.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum NormalKind {
    /// As LIGGGHTS `model hertz tangential history`.
    #[default]
    HertzMindlin,
    /// Linear spring–dashpot.
    Linear,
}

/// How the tangential spring force is formed from the tangential displacement.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum TangentialKind {
    /// F_t = -k_t(current) · xi, xi the total tangential displacement (LIGGGHTS).
    #[default]
    Total,
    /// dF_t = -k_t · dxi summed incrementally (YADE).
    Incremental,
}

/// Rolling resistance model (used with the `rolling_resistance` effect).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum RollingKind {
    /// Constant directional torque (LIGGGHTS `cdt`).
    ConstantTorque,
    /// Elastic–plastic spring (LIGGGHTS `epsd2`).
    #[default]
    Epsd2,
}

/// Contact law selection.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    #[serde(default)]
    pub model: NormalKind,
    #[serde(default)]
    pub tangential: TangentialKind,
    #[serde(default)]
    pub rolling_model: RollingKind,
    /// Keep the attractive normal force that viscous damping gives at the end of a contact
    /// (LIGGGHTS `limitForce off`). Off by default: the normal force is clamped at zero.
    #[serde(default)]
    pub keep_attractive_normal: bool,
    /// Stiffnesses for the linear law.
    pub linear: Option<LinearSpec>,
}

/// Linear spring–dashpot stiffnesses (N/m).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearSpec {
    pub kn: f64,
    /// Default: 2/7 of kn.
    pub kt: Option<f64>,
}

/// Time stepping and phase durations.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Absolute time step (s). Give this or `dt_fraction`.
    pub dt: Option<f64>,
    /// Time step as a fraction of the Rayleigh step.
    pub dt_fraction: Option<f64>,
    /// Settling time with the gate closed (s).
    pub settle: f64,
    /// Longest discharge (s).
    #[serde(default = "d_discharge")]
    pub discharge: f64,
    /// Stop when the funnel is empty (all particles passed the sink).
    #[serde(default = "d_true")]
    pub stop_when_empty: bool,
    /// Stop and report "blocked" when nothing passed for this long (s).
    #[serde(default = "d_stall")]
    pub stall_time: f64,
    /// Largest relative speed at which particles are expected to collide (m/s). Sets the Hertz
    /// part of the stable time-step bound. Default: sqrt(2 g H), H the height from the top of
    /// the walls to the sink; 1 m/s without walls or gravity.
    pub impact_speed: Option<f64>,
}

fn d_discharge() -> f64 {
    20.0
}
fn d_true() -> bool {
    true
}
fn d_stall() -> f64 {
    1.0
}

/// Outputs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Sampling interval of `discharge.csv` (s).
    #[serde(default = "d_interval")]
    pub interval: f64,
}

fn d_interval() -> f64 {
    0.01
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            interval: d_interval(),
        }
    }
}

/// Neighbour search.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NeighbourSpec {
    /// Verlet skin as a fraction of the largest radius.
    #[serde(default = "d_skin")]
    pub skin: f64,
}

fn d_skin() -> f64 {
    0.25
}

impl Default for NeighbourSpec {
    fn default() -> Self {
        NeighbourSpec { skin: d_skin() }
    }
}

/// How the native engine uses the machine.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParallelSpec {
    /// 1, or 2 for the calling thread plus one spinning worker (`engine::team`).
    #[serde(default = "d_threads")]
    pub threads: usize,
    /// Code of the particle–particle contacts: "auto" (AVX-512 where the CPU and the contact
    /// law allow it), "scalar", "avx2" or "avx512" (`engine::kernel`). All give identical bits.
    #[serde(default = "d_kernel")]
    pub kernel: String,
}

fn d_kernel() -> String {
    "auto".into()
}

fn d_threads() -> usize {
    1
}

impl Default for ParallelSpec {
    fn default() -> Self {
        ParallelSpec {
            threads: d_threads(),
            kernel: d_kernel(),
        }
    }
}

impl ParallelSpec {
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Run-time safety checks.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WatchdogSpec {
    /// Stop when an overlap exceeds this fraction of the smaller radius.
    #[serde(default = "d_overlap")]
    pub max_overlap_fraction: f64,
    /// Stop when mechanical energy exceeds its bound by this relative amount.
    #[serde(default = "d_energy_tol")]
    pub energy_tolerance: f64,
    /// Steps between checks.
    #[serde(default = "d_check_every")]
    pub check_every: u64,
}

fn d_overlap() -> f64 {
    0.4
}
fn d_energy_tol() -> f64 {
    0.1
}
fn d_check_every() -> u64 {
    200
}

impl Default for WatchdogSpec {
    fn default() -> Self {
        WatchdogSpec {
            max_overlap_fraction: d_overlap(),
            energy_tolerance: d_energy_tol(),
            check_every: d_check_every(),
        }
    }
}

/// Settings of the statistical comparison against peers.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ComparisonSpec {
    /// Equivalence margin as a fraction of the mean t95.
    #[serde(default = "d_margin")]
    pub margin_fraction: f64,
}

fn d_margin() -> f64 {
    0.03
}

impl Default for ComparisonSpec {
    fn default() -> Self {
        ComparisonSpec {
            margin_fraction: d_margin(),
        }
    }
}
