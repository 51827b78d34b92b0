//! Raw serde types of the design file, schema v1 (docs/design-file.md).
//!
//! These mirror the file exactly: every object rejects unknown fields and accepts only a JSON
//! object (serde's derive would also take a positional array, which the schema does not
//! allow). Optional fields are `Option`s; defaults, ranges and cross-references are applied
//! in `validate`, never here. String enumerations (`dofs`, `force_map`) are kept as strings so
//! that a bad value gets the same "must be …, found …" message as every other field.

use std::fmt;

use serde::de::value::MapAccessDeserializer;
use serde::de::{MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

/// The whole design file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawDesign {
    pub name: String,
    pub description: Option<String>,
    pub sample_rate_hz: f64,
    pub plant: RawPlant,
    pub sensors: Vec<RawChannel>,
    pub actuators: Vec<RawChannel>,
    pub target: String,
    pub control: RawControl,
    pub estimator: RawEstimator,
    pub noise: Option<RawNoise>,
    pub classic: Option<Vec<RawClassic>>,
    pub output: Option<RawOutput>,
    pub tune: Option<RawTune>,
    pub robustness: Option<RawRobustness>,
}

/// A design file of several families (`plant.pendulum.dofs` a list; docs/design-file.md,
/// "Several families"): the plant and the shared output settings once, and per family the
/// fields of a one-family design that belong to its loops.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawSeveral {
    pub name: String,
    pub description: Option<String>,
    pub sample_rate_hz: f64,
    pub plant: RawSeveralPlant,
    pub families: RawFamilies,
    pub output: Option<RawOutput>,
}

/// `plant` of a design of several families: a pendulum (a plant given as matrices has no
/// families).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawSeveralPlant {
    pub modal_damping_ratio: f64,
    pub pendulum: RawSeveralPendulum,
}

/// `plant.pendulum` with `dofs` a list of families.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawSeveralPendulum {
    pub dofs: Vec<String>,
    pub gravity_m_s2: f64,
    pub suspension_break_off_m: Option<f64>,
    pub stages: Vec<RawStage>,
}

/// `families`: one entry per family of `dofs`, keyed by the family.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawFamilies {
    pub x: Option<RawFamily>,
    pub x_pitch: Option<RawFamily>,
    pub y_roll: Option<RawFamily>,
    pub yaw: Option<RawFamily>,
    pub z: Option<RawFamily>,
}

/// `families.<family>`: the fields of a one-family design that belong to one family's loops.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawFamily {
    pub sensors: Vec<RawChannel>,
    pub actuators: Vec<RawChannel>,
    pub target: String,
    pub control: RawControl,
    pub estimator: RawEstimator,
    pub noise: Option<RawNoise>,
    pub classic: Option<Vec<RawClassic>>,
    pub output: Option<RawOutput>,
    pub tune: Option<RawTune>,
    pub robustness: Option<RawRobustness>,
}

/// `plant`: exactly one of `pendulum` and `matrices` (checked in `validate`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawPlant {
    pub modal_damping_ratio: f64,
    pub pendulum: Option<RawPendulum>,
    pub matrices: Option<RawMatrices>,
}

/// `plant.pendulum`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawPendulum {
    pub dofs: String,
    pub gravity_m_s2: f64,
    pub suspension_break_off_m: Option<f64>,
    pub stages: Vec<RawStage>,
}

/// `plant.pendulum.stages[i]`. `name`, `mass_kg` and `wire_length_m` are required for every
/// `dofs`; the rest is required by the families that use it (checked in `validate`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawStage {
    pub name: String,
    pub mass_kg: f64,
    pub pitch_inertia_kg_m2: Option<f64>,
    pub wire_length_m: f64,
    pub break_off_above_m: Option<f64>,
    pub break_off_below_m: Option<f64>,
    pub wire_half_separation_m: Option<f64>,
    pub wire_count: Option<u64>,
    pub wire_radius_m: Option<f64>,
    pub wire_youngs_modulus_pa: Option<f64>,
    pub wire_splay_cosine: Option<f64>,
    pub roll_inertia_kg_m2: Option<f64>,
    pub yaw_inertia_kg_m2: Option<f64>,
    pub wire_half_separation_y_top_m: Option<f64>,
    pub wire_half_separation_y_bottom_m: Option<f64>,
    pub blade_frequency_hz: Option<f64>,
    pub wire_poisson_ratio: Option<f64>,
}

/// `plant.matrices`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawMatrices {
    pub coordinates: Vec<String>,
    pub mass: Vec<Vec<f64>>,
    pub stiffness: Vec<Vec<f64>>,
    pub ground_input: Vec<f64>,
}

/// `sensors[i]` and `actuators[i]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawChannel {
    pub name: String,
    pub coordinate: String,
}

/// `control`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawControl {
    pub force_map: Option<String>,
    pub modes: Vec<RawMode>,
}

/// `control.modes[i]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawMode {
    pub gain: f64,
    pub pole_ratio: Option<f64>,
    pub pole_q: Option<f64>,
    pub extra: Option<String>,
    pub settling_exempt: Option<String>,
}

/// `estimator`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawEstimator {
    pub state_weight: Option<StateWeight>,
    pub measurement_weight: f64,
    pub measurement_ratios: Option<Vec<f64>>,
}

/// `estimator.state_weight`: one number for every mode, or one number per mode.
#[derive(Clone, Debug)]
pub(super) enum StateWeight {
    One(f64),
    PerMode(Vec<f64>),
}

/// `noise`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawNoise {
    pub sensors: Entries<RawAsd>,
    pub ground: Option<RawAsd>,
}

/// An ASD table (`noise.sensors.NAME`, `noise.ground`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawAsd {
    pub frequency_hz: Vec<f64>,
    pub asd: Vec<f64>,
}

/// `classic[i]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawClassic {
    pub sensor: String,
    pub actuator: String,
    pub design: String,
    pub integrator: Option<bool>,
}

/// `output`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawOutput {
    pub module_prefix: Option<String>,
    pub sections_per_bank: Option<u64>,
    /// One number for every actuator, or one per actuator.
    pub actuator_limits: Option<StateWeight>,
    pub engage_ramp_s: Option<f64>,
    pub fixed_point: Option<RawFixedPoint>,
}

/// `output.fixed_point`; every field optional.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawFixedPoint {
    pub coefficient_bits: Option<u64>,
    pub step_tolerance: Option<f64>,
    pub step_fraction: Option<f64>,
    /// One number for every sensor, or one per sensor (the "number or array" reader of
    /// `estimator.state_weight`).
    pub sensor_full_scale: Option<StateWeight>,
    /// One number for every actuator, or one per actuator.
    pub actuator_full_scale: Option<StateWeight>,
}

/// `tune` (`modalgen tune`): every field optional.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawTune {
    pub frequency_hz: Option<f64>,
    pub settling_s: Option<f64>,
    pub spread: Option<f64>,
    pub threshold: Option<f64>,
    pub screen_trials: Option<u64>,
    pub confirm_trials: Option<u64>,
    pub seed: Option<u64>,
    pub knobs: Option<Vec<String>>,
    pub bounds: Option<RawTuneBounds>,
}

/// `robustness` (the generation's Monte-Carlo gate): every field optional.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawRobustness {
    pub spread: Option<f64>,
    pub threshold: Option<f64>,
    pub trials: Option<u64>,
    pub seed: Option<u64>,
    pub parameters: Option<Vec<String>>,
    pub max_extra_delay_samples: Option<u64>,
}

/// `tune.bounds`: each an optional `[min, max]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub(super) struct RawTuneBounds {
    pub pole_q: Option<Vec<f64>>,
    pub pole_ratio: Option<Vec<f64>>,
    pub state_weight: Option<Vec<f64>>,
    pub gain_factor: Option<Vec<f64>>,
    pub measurement_weight: Option<Vec<f64>>,
    pub measurement_ratio: Option<Vec<f64>>,
}

/// A JSON object with free keys, in file order, duplicates kept (so that `validate` can
/// name a key given twice instead of silently keeping the last one).
#[derive(Debug)]
pub(super) struct Entries<T>(pub Vec<(String, T)>);

/// Implements `Deserialize` for `remote = "Self"` structs so that only a JSON object is
/// accepted (serde's derive also takes a positional array).
macro_rules! objects_only {
    ($($t:ty => $what:literal),* $(,)?) => {$(
        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                struct ObjectVisitor;
                impl<'de> Visitor<'de> for ObjectVisitor {
                    type Value = $t;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        f.write_str($what)
                    }
                    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<$t, A::Error> {
                        <$t>::deserialize(MapAccessDeserializer::new(map))
                    }
                }
                deserializer.deserialize_map(ObjectVisitor)
            }
        }
    )*};
}

objects_only!(
    RawDesign => "a design object",
    RawSeveral => "a design object",
    RawSeveralPlant => "a plant object",
    RawSeveralPendulum => "a pendulum object",
    RawFamilies => "an object with one entry per family",
    RawFamily => "a family object",
    RawPlant => "a plant object",
    RawPendulum => "a pendulum object",
    RawStage => "a stage object",
    RawMatrices => "a matrices object",
    RawChannel => "an object with name and coordinate",
    RawControl => "a control object",
    RawMode => "a mode object",
    RawEstimator => "an estimator object",
    RawNoise => "a noise object",
    RawAsd => "an ASD table object",
    RawClassic => "a classic filter object",
    RawOutput => "an output object",
    RawFixedPoint => "a fixed_point object",
    RawTune => "a tune object",
    RawTuneBounds => "a bounds object",
    RawRobustness => "a robustness object",
);

impl<'de> Deserialize<'de> for StateWeight {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct WeightVisitor;
        impl<'de> Visitor<'de> for WeightVisitor {
            type Value = StateWeight;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an array of numbers")
            }
            fn visit_f64<E>(self, v: f64) -> Result<StateWeight, E> {
                Ok(StateWeight::One(v))
            }
            // JSON integers: the conversion to f64 rounds to nearest, as serde_json does.
            fn visit_u64<E>(self, v: u64) -> Result<StateWeight, E> {
                Ok(StateWeight::One(v as f64))
            }
            fn visit_i64<E>(self, v: i64) -> Result<StateWeight, E> {
                Ok(StateWeight::One(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<StateWeight, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(StateWeight::PerMode(values))
            }
        }
        deserializer.deserialize_any(WeightVisitor)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Entries<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct EntriesVisitor<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for EntriesVisitor<T> {
            type Value = Entries<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object keyed by sensor name")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Entries<T>, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = map.next_entry::<String, T>()? {
                    entries.push(entry);
                }
                Ok(Entries(entries))
            }
        }
        deserializer.deserialize_map(EntriesVisitor(std::marker::PhantomData))
    }
}
