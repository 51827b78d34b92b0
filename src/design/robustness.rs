//! `robustness` (docs/design-file.md#robustness): the uncertainty model of the Monte-Carlo
//! robustness gate, and the parameters it perturbs.
//!
//! A trial multiplies each selected stage parameter of every stage, each sensor's and each
//! actuator's calibration by an independent factor from U[1 − p, 1 + p], and adds an extra
//! loop delay of 0…N whole samples (uniform), docs/method.md#robustness.

use crate::limits::{self, ValueError};

/// A Monte-Carlo parameter: a stage parameter (one factor per stage), a calibration (one
/// factor per channel) or the extra loop delay.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Parameter {
    Mass,
    PitchInertia,
    WireLength,
    BreakOffAbove,
    BreakOffBelow,
    WireHalfSeparation,
    WireRadius,
    YoungsModulus,
    /// Each sensor's calibration: the controller reads `g_j y_j`.
    SensorGain,
    /// Each actuator's calibration: the plant receives `g_a u_a`.
    ActuatorGain,
    /// Whole samples of delay added between the drive computed and the drive applied.
    ExtraDelaySamples,
}

impl Parameter {
    /// The stage parameters, in draw order (8 factors per stage).
    pub const STAGE: [Parameter; 8] = [
        Parameter::Mass,
        Parameter::PitchInertia,
        Parameter::WireLength,
        Parameter::BreakOffAbove,
        Parameter::BreakOffBelow,
        Parameter::WireHalfSeparation,
        Parameter::WireRadius,
        Parameter::YoungsModulus,
    ];

    /// Every parameter: the stage parameters, then the calibrations and the delay.
    pub const ALL: [Parameter; 11] = [
        Parameter::Mass,
        Parameter::PitchInertia,
        Parameter::WireLength,
        Parameter::BreakOffAbove,
        Parameter::BreakOffBelow,
        Parameter::WireHalfSeparation,
        Parameter::WireRadius,
        Parameter::YoungsModulus,
        Parameter::SensorGain,
        Parameter::ActuatorGain,
        Parameter::ExtraDelaySamples,
    ];

    /// The parameters a `plant.matrices` design has (no stage parameters).
    pub const NON_STAGE: [Parameter; 3] = [
        Parameter::SensorGain,
        Parameter::ActuatorGain,
        Parameter::ExtraDelaySamples,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Parameter::Mass => "mass",
            Parameter::PitchInertia => "pitch_inertia",
            Parameter::WireLength => "wire_length",
            Parameter::BreakOffAbove => "break_off_above",
            Parameter::BreakOffBelow => "break_off_below",
            Parameter::WireHalfSeparation => "wire_half_separation",
            Parameter::WireRadius => "wire_radius",
            Parameter::YoungsModulus => "youngs_modulus",
            Parameter::SensorGain => "sensor_gain",
            Parameter::ActuatorGain => "actuator_gain",
            Parameter::ExtraDelaySamples => "extra_delay_samples",
        }
    }

    /// A human name: `mass`, `pitch inertia`, `Young's modulus`, …
    pub fn label(self) -> &'static str {
        match self {
            Parameter::Mass => "mass",
            Parameter::PitchInertia => "pitch inertia",
            Parameter::WireLength => "wire length",
            Parameter::BreakOffAbove => "break-off above",
            Parameter::BreakOffBelow => "break-off below",
            Parameter::WireHalfSeparation => "wire half-separation",
            Parameter::WireRadius => "wire radius",
            Parameter::YoungsModulus => "wire Young's modulus",
            Parameter::SensorGain => "sensor gain",
            Parameter::ActuatorGain => "actuator gain",
            Parameter::ExtraDelaySamples => "extra delay",
        }
    }

    /// The design-file field of a stage parameter (`plant.pendulum.stages[i].<field>`).
    pub fn stage_field(self) -> Option<&'static str> {
        Some(match self {
            Parameter::Mass => "mass_kg",
            Parameter::PitchInertia => "pitch_inertia_kg_m2",
            Parameter::WireLength => "wire_length_m",
            Parameter::BreakOffAbove => "break_off_above_m",
            Parameter::BreakOffBelow => "break_off_below_m",
            Parameter::WireHalfSeparation => "wire_half_separation_m",
            Parameter::WireRadius => "wire_radius_m",
            Parameter::YoungsModulus => "wire_youngs_modulus_pa",
            _ => return None,
        })
    }

    pub fn is_stage(self) -> bool {
        self.stage_field().is_some()
    }

    /// The value of this stage parameter in `stage` (`None` for the others).
    pub fn value(self, stage: &super::StageSpec) -> Option<f64> {
        Some(match self {
            Parameter::Mass => stage.mass_kg,
            Parameter::PitchInertia => stage.pitch_inertia_kg_m2,
            Parameter::WireLength => stage.wire_length_m,
            Parameter::BreakOffAbove => stage.break_off_above_m,
            Parameter::BreakOffBelow => stage.break_off_below_m,
            Parameter::WireHalfSeparation => stage.wire_half_separation_m,
            Parameter::WireRadius => stage.wire_radius_m,
            Parameter::YoungsModulus => stage.wire_youngs_modulus_pa,
            _ => return None,
        })
    }

    /// Multiply this stage parameter of `stage` by `factor` (no-op for the others).
    pub fn apply(self, stage: &mut super::StageSpec, factor: f64) {
        let value = match self {
            Parameter::Mass => &mut stage.mass_kg,
            Parameter::PitchInertia => &mut stage.pitch_inertia_kg_m2,
            Parameter::WireLength => &mut stage.wire_length_m,
            Parameter::BreakOffAbove => &mut stage.break_off_above_m,
            Parameter::BreakOffBelow => &mut stage.break_off_below_m,
            Parameter::WireHalfSeparation => &mut stage.wire_half_separation_m,
            Parameter::WireRadius => &mut stage.wire_radius_m,
            Parameter::YoungsModulus => &mut stage.wire_youngs_modulus_pa,
            _ => return,
        };
        *value *= factor;
    }

    /// Look a name up (`mass`, …, `sensor_gain`, `actuator_gain`, `extra_delay_samples`).
    pub fn from_name(name: &str) -> Option<Parameter> {
        Parameter::ALL.into_iter().find(|p| p.as_str() == name)
    }

    /// Parse a comma-separated list of parameter names (also the groups `masses`,
    /// `inertias`, `lengths`, `break_offs`, `stage` (the 8 stage parameters), `calibration`
    /// (both gains) and `all`), without repeats, in [`Parameter::ALL`] order.
    pub fn parse_list(text: &str) -> Result<Vec<Parameter>, ValueError> {
        let mut out = Vec::new();
        for word in text.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            let add: Vec<Parameter> = match word {
                "all" => Parameter::ALL.to_vec(),
                "stage" => Parameter::STAGE.to_vec(),
                "calibration" => vec![Parameter::SensorGain, Parameter::ActuatorGain],
                "masses" => vec![Parameter::Mass],
                "inertias" => vec![Parameter::PitchInertia],
                "lengths" => vec![Parameter::WireLength],
                "break_offs" => vec![Parameter::BreakOffAbove, Parameter::BreakOffBelow],
                w => match Parameter::from_name(w) {
                    Some(p) => vec![p],
                    None => {
                        return Err(ValueError {
                            allowed: format!(
                                "unknown parameter; allowed: all, stage, calibration, masses, \
                                 inertias, lengths, break_offs, {}",
                                Parameter::ALL.map(|p| p.as_str()).join(", ")
                            ),
                            found: limits::quote(w),
                        });
                    }
                },
            };
            out.extend(add);
        }
        if out.is_empty() {
            return Err(ValueError {
                allowed: "at least one parameter name".to_string(),
                found: limits::quote(text),
            });
        }
        out.sort();
        out.dedup();
        Ok(out)
    }
}

/// `robustness`: the Monte-Carlo gate every generation runs (defaults when omitted).
#[derive(Clone, Debug, PartialEq)]
pub struct RobustnessSpec {
    /// p of U[1 − p, 1 + p], in (0, 1); default 0.05.
    pub spread: f64,
    /// Generation refuses to write when the 95 % Wilson upper bound of the unstable fraction
    /// is ≥ this, in (0, 1); default 0.01.
    pub threshold: f64,
    /// Trials, ≥ the count at which 0 unstable trials prove the threshold; default
    /// [`default_trials`].
    pub trials: usize,
    /// Default 1.
    pub seed: u64,
    /// Sorted, no repeats; default every parameter the plant has.
    pub parameters: Vec<Parameter>,
    /// N of the extra delay 0…N samples; default 1.
    pub max_extra_delay_samples: usize,
}

/// Default of `robustness.max_extra_delay_samples`: one sample, the delay a front end adds
/// when a model's output reaches the DAC one cycle later than the model assumed.
pub const DEFAULT_MAX_EXTRA_DELAY_SAMPLES: usize = 1;

/// Largest `robustness.max_extra_delay_samples` (each sample adds one state per actuator).
pub const MAX_EXTRA_DELAY_SAMPLES: usize = 64;

/// z of the two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The fewest trials with which 0 unstable trials give a 95 % Wilson upper bound
/// z²/(n + z²) below `threshold`: n > z²(1 − t)/t (381 for t = 0.01).
pub fn minimum_trials(threshold: f64) -> usize {
    (Z95 * Z95 * (1.0 - threshold) / threshold).floor() as usize + 1
}

/// Default trial count: 10 / threshold rounded up to a hundred, at least 1000 (1000 for the
/// default 1 %). With 0 unstable trials the upper bound is then ≈ 0.38 × threshold, and a
/// design with a true unstable fraction of a tenth of the threshold passes with high
/// probability (at 1 %: up to 3 unstable of 1000 pass, Wilson upper 0.88 %).
pub fn default_trials(threshold: f64) -> usize {
    let n = (10.0 / threshold / 100.0).ceil() * 100.0;
    if n.is_finite() && n > 1000.0 {
        (n as usize).min(limits::MAX_TRIALS)
    } else {
        1000
    }
}

impl RobustnessSpec {
    /// The defaults for a plant with (`true`) or without stage parameters.
    pub fn default_for(has_stages: bool) -> RobustnessSpec {
        let threshold = 0.01;
        RobustnessSpec {
            spread: limits::DEFAULT_SPREAD,
            threshold,
            trials: default_trials(threshold),
            seed: limits::HEADLINE_SEED,
            parameters: if has_stages {
                Parameter::ALL.to_vec()
            } else {
                Parameter::NON_STAGE.to_vec()
            },
            max_extra_delay_samples: DEFAULT_MAX_EXTRA_DELAY_SAMPLES,
        }
    }
}
