//! The design file (schema v1, DESIGN.md §5): serde types, validation, typed `Design`.
//!
//! OWNED BY HELPER A (in progress): raw serde types (`deny_unknown_fields`), `parse`, `load`,
//! validation. The typed structs below are the interface the later stages use: keep their
//! field names and meanings; add fields only if needed.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use crate::zpk::SZpk;

/// A validated design: every number finite and in range, every name a valid identifier,
/// every reference (sensor/actuator coordinate, target, classic sensor/actuator, noise
/// sensor) resolved, every vector of the right length. Later stages trust it.
#[derive(Clone, Debug)]
pub struct Design {
    /// `name`: identifier `[A-Za-z][A-Za-z0-9_]*`; also the C prefix and Rust module name.
    pub name: String,
    pub description: Option<String>,
    /// Lower-case hex SHA-256 of the design file's bytes exactly as read.
    pub sha256: String,
    pub sample_rate_hz: f64,
    /// `plant.modal_damping_ratio` ζ, 0 ≤ ζ < 1.
    pub modal_damping_ratio: f64,
    pub plant: PlantSpec,
    /// Plant coordinate names in state order (pendulum: `M1.x, M1.pitch, M2.x, …` for
    /// `x_pitch`, `M1.x, M2.x, …` for `x`; matrices: as given).
    pub coordinates: Vec<String>,
    pub sensors: Vec<Channel>,
    pub actuators: Vec<Channel>,
    /// Index into `coordinates` of the target coordinate.
    pub target: usize,
    pub control: ControlSpec,
    pub estimator: EstimatorSpec,
    pub noise: Option<NoiseSpec>,
    pub classic: Vec<ClassicSpec>,
    pub output: OutputSpec,
}

#[derive(Clone, Debug)]
pub enum PlantSpec {
    Pendulum(PendulumSpec),
    Matrices(MatrixSpec),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dofs {
    /// Longitudinal only, point masses: coordinates `<stage>.x`.
    X,
    /// Longitudinal and pitch: coordinates `<stage>.x, <stage>.pitch` per stage.
    XPitch,
}

#[derive(Clone, Debug)]
pub struct PendulumSpec {
    pub dofs: Dofs,
    pub gravity_m_s2: f64,
    /// d_s: depth of the top break-off below the suspension-point pitch axis (0 for `x`).
    pub suspension_break_off_m: f64,
    /// Top to bottom.
    pub stages: Vec<StageSpec>,
}

/// One pendulum stage (pendulum-model.md §2.2). For `dofs = "x"` the pitch-only fields
/// are 0 (inertia, break-offs, separation, radius, modulus) and `wire_count` is 0 when omitted.
#[derive(Clone, Debug)]
pub struct StageSpec {
    pub name: String,
    pub mass_kg: f64,
    pub pitch_inertia_kg_m2: f64,
    pub wire_length_m: f64,
    pub break_off_above_m: f64,
    /// 0 for the last stage when omitted (nothing hangs below it).
    pub break_off_below_m: f64,
    pub wire_half_separation_m: f64,
    pub wire_count: u32,
    pub wire_radius_m: f64,
    pub wire_youngs_modulus_pa: f64,
    /// c: cosine of the wire angle to the vertical in the transverse plane; default 1.
    pub wire_splay_cosine: f64,
}

/// `plant.matrices`: M (symmetric positive definite), K (symmetric), ground input vector.
#[derive(Clone, Debug)]
pub struct MatrixSpec {
    pub mass: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    /// Generalised force per unit suspension-point displacement.
    pub ground_input: DVector<f64>,
}

/// A sensor or actuator: its name and the index of its plant coordinate.
#[derive(Clone, Debug)]
pub struct Channel {
    pub name: String,
    pub coordinate: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceMap {
    /// `T = B_mᵀ` (default).
    Transpose,
    /// `T = pinv(B_m)`.
    PseudoInverse,
}

#[derive(Clone, Debug)]
pub struct ControlSpec {
    pub force_map: ForceMap,
    /// One per mode, ascending frequency; `modes.len() == coordinates.len()`.
    pub modes: Vec<ModeControl>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeControl {
    /// g_i (finite, may be 0 to leave a mode uncontrolled; never negative).
    pub gain: f64,
    /// ρ_i > 0, default 2.
    pub pole_ratio: f64,
    /// Q_p > 0, default exactly 1/√2.
    pub pole_q: f64,
}

#[derive(Clone, Debug)]
pub struct EstimatorSpec {
    /// One per mode (a single number in the file is repeated), each > 0; default 1.
    pub state_weights: Vec<f64>,
    /// R1 > 0.
    pub measurement_weight: f64,
    /// One per sensor, each > 0; default all ones.
    pub measurement_ratios: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct NoiseSpec {
    /// Keyed by sensor name (every key a declared sensor).
    pub sensors: BTreeMap<String, AsdTable>,
    pub ground: Option<AsdTable>,
}

/// An amplitude spectral density table: frequencies strictly increasing and > 0, ASD ≥ 0.
#[derive(Clone, Debug)]
pub struct AsdTable {
    pub frequency_hz: Vec<f64>,
    pub asd: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct ClassicSpec {
    /// Index into `Design::sensors`.
    pub sensor: usize,
    /// Index into `Design::actuators`.
    pub actuator: usize,
    /// The design string as written.
    pub design: String,
    /// The parsed continuous-time filter.
    pub filter: SZpk,
}

#[derive(Clone, Debug)]
pub struct OutputSpec {
    /// Default: the upper-cased design name.
    pub module_prefix: String,
    /// Default 10 (foton's limit); 1 ≤ n ≤ 10.
    pub sections_per_bank: usize,
    pub fixed_point: Option<FixedPointSpec>,
}

#[derive(Clone, Copy, Debug)]
pub struct FixedPointSpec {
    pub coefficient_bits: u32,
    pub step_tolerance: f64,
}
