//! Raw serde types → typed, validated [`Design`] (the rules of docs/design-file.md).
//!
//! Checks run in document order and stop at the first failure; each error names the JSON
//! path of the offending field, what is allowed and what was found.

use nalgebra::{Cholesky, DMatrix, DVector};

use super::raw::{
    RawAsd, RawChannel, RawClassic, RawControl, RawDesign, RawEstimator, RawFixedPoint,
    RawMatrices, RawNoise, RawOutput, RawPendulum, RawRobustness, RawStage, RawTune, RawTuneBounds,
    StateWeight,
};
use super::{
    AsdTable, Channel, ClassicSpec, ControlSpec, Design, DesignError, Dofs, EstimatorSpec,
    FixedPointSpec, ForceMap, MatrixSpec, ModeControl, NoiseSpec, OutputSpec, Parameter,
    PendulumSpec, PlantSpec, RobustnessSpec, Shaping, StageSpec, TuneBounds, TuneKnob, TuneSpec,
    Z95, default_trials, minimum_trials,
};
use crate::zpk::SZpk;

use crate::limits::{
    self, MAX_COORDINATES, MAX_MODULE_PREFIX_LEN, MAX_NAME_LEN, MAX_SAMPLE_RATE_HZ,
    MAX_SECTIONS_PER_BANK, MAX_SETTLING_EXEMPT_CHARS, Range,
};

// The default module prefix is the upper-cased name: it always fits.
const _: () = assert!(MAX_NAME_LEN <= MAX_MODULE_PREFIX_LEN);
/// `output.fixed_point.coefficient_bits` range.
pub(super) const COEFFICIENT_BITS: std::ops::RangeInclusive<u64> = 16..=32;
/// Relative tolerance of the symmetry check on `plant.matrices` (to the largest |entry|).
pub(super) const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// Words that cannot name the generated Rust module or prefix C identifiers: Rust's strict
/// and reserved keywords, then C99's (whitespace-separated).
const KEYWORDS: &str = "\
    as async await break const continue crate dyn else enum extern false fn for if impl in let \
     loop match mod move mut pub ref return self Self static struct super trait true type \
     unsafe use where while abstract become box do final gen macro override priv try typeof \
     unsized virtual yield \
    auto case char default double float goto inline int long register restrict short signed \
     sizeof switch typedef union unsigned void volatile _Bool _Complex _Imaginary";

fn is_keyword(name: &str) -> bool {
    KEYWORDS.split_ascii_whitespace().any(|k| k == name)
}

/// Validate `raw` (read from `file`, whose bytes hash to `sha256`) into a [`Design`].
pub(super) fn validate(raw: RawDesign, file: &str, sha256: String) -> Result<Design, DesignError> {
    let v = Checker { file };

    v.design_name(&raw.name)?;
    let sample_rate_hz = v.sample_rate(raw.sample_rate_hz)?;
    let modal_damping_ratio = v.damping_ratio(raw.plant.modal_damping_ratio)?;
    let (plant, coordinates) = v.plant(raw.plant.pendulum, raw.plant.matrices)?;
    let modes = coordinates.len();

    let dofs = plant.pendulum().map(|p| p.dofs);
    let plant_coordinates = (coordinates.as_slice(), dofs);
    let sensors = v.channels(raw.sensors, "sensors", "sensor", plant_coordinates)?;
    let actuators = v.channels(raw.actuators, "actuators", "actuator", plant_coordinates)?;
    let target = v.coordinate("target", &raw.target, plant_coordinates)?;
    let control = v.control(raw.control, modes, sample_rate_hz)?;
    let estimator = v.estimator(raw.estimator, modes, sensors.len())?;
    let noise = raw.noise.map(|n| v.noise(n, &sensors)).transpose()?;
    let classic = v.classic(
        raw.classic.unwrap_or_default(),
        &sensors,
        &actuators,
        sample_rate_hz,
    )?;
    let output = v.output(raw.output, &raw.name, modes, sensors.len(), actuators.len())?;
    v.engage_ramp(output.engage_ramp_s, sample_rate_hz)?;
    let tune = raw
        .tune
        .map(|t| v.tune(t, sensors.len(), sample_rate_hz))
        .transpose()?;
    let robustness = v.robustness(raw.robustness, plant.pendulum())?;

    let design = Design {
        name: raw.name,
        description: raw.description,
        sha256,
        sample_rate_hz,
        modal_damping_ratio,
        plant,
        coordinates,
        sensors,
        actuators,
        target,
        control,
        estimator,
        noise,
        classic,
        output,
        tune,
        robustness,
        family_entry: None,
    };
    super::bank_names::check(&design, file)?;
    Ok(design)
}

impl Checker<'_> {
    /// `name`: an identifier, not a Rust or C keyword, short enough for C identifiers.
    fn design_name(&self, name: &str) -> Result<(), DesignError> {
        self.identifier("name", name)?;
        if is_keyword(name) {
            return Err(self.err(
                "name",
                format!(
                    "must not be a Rust or C keyword (the name is the Rust module name and the C \
                     prefix), found {}",
                    quote(name)
                ),
            ));
        }
        let name_len = name.chars().count();
        if name_len > MAX_NAME_LEN {
            return Err(self.err(
                "name",
                format!(
                    "must be at most {MAX_NAME_LEN} characters (it prefixes the generated C \
                     identifiers such as <name>_step_fixed, of which C99 keeps 31 characters \
                     significant), found {}",
                    quote_with_length(name)
                ),
            ));
        }
        Ok(())
    }

    /// `sample_rate_hz`: a whole number of Hz within the limit.
    fn sample_rate(&self, rate: f64) -> Result<f64, DesignError> {
        let sample_rate_hz = self.positive("sample_rate_hz", rate)?;
        // Front-end rates are whole numbers of Hz (foton's `# SAMPLING RATE` is an integer); the
        // bound keeps the 100 s settling simulation finite.
        if sample_rate_hz.fract() != 0.0 || sample_rate_hz > MAX_SAMPLE_RATE_HZ {
            return Err(self.err(
                "sample_rate_hz",
                format!(
                    "must be a whole number of Hz no larger than 1000000 (front-end rates such as \
                     16384), found {}",
                    num(sample_rate_hz)
                ),
            ));
        }
        Ok(sample_rate_hz)
    }

    /// `plant.modal_damping_ratio`: in [0, 1).
    fn damping_ratio(&self, ratio: f64) -> Result<f64, DesignError> {
        let modal_damping_ratio = self.finite("plant.modal_damping_ratio", ratio)?;
        if !(0.0..1.0).contains(&modal_damping_ratio) {
            return Err(self.err(
                "plant.modal_damping_ratio",
                format!("must be in [0, 1), found {}", num(modal_damping_ratio)),
            ));
        }
        Ok(modal_damping_ratio)
    }

    /// `plant`: exactly one of `pendulum` and `matrices`, and the coordinates it defines.
    fn plant(
        &self,
        pendulum: Option<RawPendulum>,
        matrices: Option<RawMatrices>,
    ) -> Result<(PlantSpec, Vec<String>), DesignError> {
        match (pendulum, matrices) {
            (Some(p), None) => {
                let (spec, coordinates) = self.pendulum(p)?;
                Ok((PlantSpec::Pendulum(spec), coordinates))
            }
            (None, Some(m)) => {
                let (spec, coordinates) = self.matrices(m)?;
                Ok((PlantSpec::Matrices(spec), coordinates))
            }
            (Some(_), Some(_)) => Err(self.err(
                "plant",
                "must have exactly one of pendulum and matrices, found both",
            )),
            (None, None) => Err(self.err(
                "plant",
                "must have one of pendulum and matrices, found neither",
            )),
        }
    }

    /// `output.engage_ramp_s` at the design's rate: 0, or at least half a sample.
    fn engage_ramp(&self, engage_ramp_s: f64, sample_rate_hz: f64) -> Result<(), DesignError> {
        let ramp_samples = engage_ramp_s * sample_rate_hz;
        if ramp_samples > 0.0 && ramp_samples < 0.5 {
            return Err(self.err(
                "output.engage_ramp_s",
                format!(
                    "rounds to 0 samples at {} Hz (the ramp is round(engage_ramp_s · fs) \
                     samples): give 0 to switch at once, or at least {} s, found {}",
                    num(sample_rate_hz),
                    num(0.5 / sample_rate_hz),
                    num(engage_ramp_s)
                ),
            ));
        }
        Ok(())
    }
}

/// Why a classic filter may not be emitted, if it may not: a pole with a positive real
/// part (unstable), on the imaginary axis away from 0 (an undamped oscillator), or at s = 0
/// without `integrator: true`. In foton's "n" and "f" planes a root written as a positive
/// number of Hz is a stable pole (s = −2π f), so `[-10]` there is the unstable s = +2π·10.
fn unstable_classic_pole(filter: &SZpk, integrator: bool) -> Option<String> {
    let hz = |p: &num_complex::Complex64| p.norm() / std::f64::consts::TAU;
    let worst = filter.poles.iter().max_by(|a, b| a.re.total_cmp(&b.re))?;
    let at = format!(
        "s = {:.6}{:+.6}i rad/s (|s|/2π = {:.6} Hz)",
        worst.re,
        worst.im,
        hz(worst)
    );
    if worst.re > 0.0 {
        Some(format!(
            "has a pole in the right half-plane at {at}: an emitted filter must be stable \
             (every pole with a negative real part; in the \"n\" and \"f\" planes a \
             stable pole is written as a positive frequency)"
        ))
    } else if worst.re == 0.0 && worst.im != 0.0 {
        Some(format!(
            "has an undamped pole pair on the imaginary axis at {at}: an emitted filter must \
             be stable (give the poles a damping, a negative real part)"
        ))
    } else if worst.re == 0.0 && !integrator {
        Some(
            "has a pole at s = 0 (an integrator, z = 1 after discretisation): declare it with \
             \"integrator\": true in this classic entry if it is intended"
                .to_string(),
        )
    } else {
        None
    }
}

/// The top-level `name` of a design of several families, by the rules of a one-family
/// design's name (each family's design is then named `<name>_<family>`).
pub(super) fn several_name(file: &str, name: &str) -> Result<(), DesignError> {
    Checker { file }.design_name(name)
}

/// The top-level `output.module_prefix` of a design of several families (the combined
/// filter file's name and the start of each family's default prefix): the rules of a
/// one-family design's, the design's name in capitals when absent.
pub(super) fn several_module_prefix(
    file: &str,
    prefix: Option<String>,
    name: &str,
) -> Result<String, DesignError> {
    Checker { file }.module_prefix(prefix, name)
}

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn err(&self, path: impl Into<String>, message: impl Into<String>) -> DesignError {
        DesignError::value(self.file, path, message)
    }

    fn finite(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(path, format!("must be a finite number, found {}", num(x))))
        }
    }

    fn positive(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.finite(path, x)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(path, format!("must be > 0, found {}", num(x))))
        }
    }

    /// A number in `range` (`crate::limits`); a non-positive value where the range is
    /// positive gets the plain "must be > 0" (a sign error, not a magnitude).
    fn in_range(&self, path: &str, x: f64, range: &Range) -> Result<f64, DesignError> {
        self.finite(path, x)?;
        if range.min > 0.0 && x <= 0.0 {
            return self.positive(path, x);
        }
        if range.min == 0.0 && x < 0.0 {
            return self.non_negative(path, x);
        }
        if range.contains(x) {
            Ok(x)
        } else {
            Err(self.err(
                path,
                format!(
                    "must be in [{}, {}]{} ({}), found {}",
                    num(range.min),
                    num(range.max),
                    range.unit,
                    range.why,
                    num(x)
                ),
            ))
        }
    }

    fn inertia(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::PITCH_INERTIA_KG_M2)
    }

    fn offset(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::OFFSET_M)
    }

    fn separation(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::HALF_SEPARATION_M)
    }

    fn radius(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::WIRE_RADIUS_M)
    }

    fn modulus(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::YOUNGS_MODULUS_PA)
    }

    fn non_negative(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.finite(path, x)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(path, format!("must be >= 0, found {}", num(x))))
        }
    }

    /// An integer in `range`, with `why` explaining the limits.
    /// An optional number in the open interval (0, 1), `default` when omitted.
    fn open_unit(&self, path: &str, x: Option<f64>, default: f64) -> Result<f64, DesignError> {
        let Some(x) = x else { return Ok(default) };
        self.finite(path, x)?;
        if x > 0.0 && x < 1.0 {
            Ok(x)
        } else {
            Err(self.err(path, format!("must be in (0, 1), found {}", num(x))))
        }
    }

    fn integer_in(
        &self,
        path: &str,
        x: u64,
        range: std::ops::RangeInclusive<u64>,
        why: &str,
    ) -> Result<u64, DesignError> {
        if range.contains(&x) {
            Ok(x)
        } else {
            Err(self.err(
                path,
                format!(
                    "must be an integer in {}..={}{why}, found {x}",
                    range.start(),
                    range.end()
                ),
            ))
        }
    }

    fn identifier(&self, path: &str, s: &str) -> Result<(), DesignError> {
        if is_identifier(s) {
            Ok(())
        } else {
            Err(self.err(
                path,
                format!(
                    "must be an identifier [A-Za-z][A-Za-z0-9_]* (a letter, then letters, digits \
                     or underscores), found {}",
                    quote(s)
                ),
            ))
        }
    }

    /// `list[index].name` must not repeat one of the `earlier` names of the same list.
    fn unique<'s>(
        &self,
        name: &str,
        mut earlier: impl Iterator<Item = &'s str>,
        list: &str,
        index: usize,
        what: &str,
    ) -> Result<(), DesignError> {
        match earlier.position(|s| s == name) {
            Some(first) => Err(self.err(
                format!("{list}[{index}].name"),
                format!(
                    "{what} names must be unique, found {} again (first at {list}[{first}])",
                    quote(name)
                ),
            )),
            None => Ok(()),
        }
    }

    /// Resolve a coordinate name to its index in the plant's coordinates (with the
    /// pendulum's family, if any, to name it when the coordinate belongs to another family).
    fn coordinate(
        &self,
        path: &str,
        name: &str,
        (coordinates, dofs): (&[String], Option<Dofs>),
    ) -> Result<usize, DesignError> {
        coordinates.iter().position(|c| c == name).ok_or_else(|| {
            let kind = name.rsplit('.').next().unwrap_or(name);
            let family = match (dofs, name.contains('.').then(|| Dofs::of_kind(kind))) {
                (Some(d), Some(Some(other))) if !d.kinds().contains(&kind) => format!(
                    " (a {kind} coordinate, of dofs \"{}\"; this pendulum is dofs \"{}\", \
                     whose coordinates per stage are {})",
                    other.as_str(),
                    d.as_str(),
                    d.kinds().join(", ")
                ),
                _ => String::new(),
            };
            self.err(
                path,
                format!(
                    "unknown coordinate {}{family}; the plant's coordinates are {}",
                    quote(name),
                    echo_list(coordinates.iter().map(String::as_str))
                ),
            )
        })
    }

    /// Resolve a sensor or actuator name (`what`) to its index in `channels`.
    fn channel(
        &self,
        path: &str,
        name: &str,
        channels: &[Channel],
        what: &str,
    ) -> Result<usize, DesignError> {
        channels.iter().position(|c| c.name == name).ok_or_else(|| {
            self.err(
                path,
                format!(
                    "unknown {what} {}; the declared {what}s are {}",
                    quote(name),
                    echo_list(channels.iter().map(|c| c.name.as_str()))
                ),
            )
        })
    }

    fn pendulum(&self, p: RawPendulum) -> Result<(PendulumSpec, Vec<String>), DesignError> {
        let base = "plant.pendulum";
        let dofs = match Dofs::ALL.into_iter().find(|d| d.as_str() == p.dofs) {
            Some(d) => d,
            None => {
                return Err(self.err(
                    format!("{base}.dofs"),
                    format!(
                        "must be \"x\", \"x_pitch\", \"y_roll\", \"yaw\" or \"z\", found {}",
                        quote(&p.dofs)
                    ),
                ));
            }
        };
        let gravity_m_s2 = self.in_range(
            &format!("{base}.gravity_m_s2"),
            p.gravity_m_s2,
            &limits::GRAVITY_M_S2,
        )?;
        let ds_path = format!("{base}.suspension_break_off_m");
        let suspension_break_off_m = match p.suspension_break_off_m {
            Some(d) => self.offset(&ds_path, d)?,
            None if dofs == Dofs::XPitch => return Err(self.err(ds_path, required(dofs))),
            None => 0.0,
        };
        if p.stages.is_empty() {
            return Err(self.err(
                format!("{base}.stages"),
                "must list at least one stage, found none",
            ));
        }
        let count = p.stages.len();
        let per_stage = dofs.kinds().len();
        if count * per_stage > MAX_COORDINATES {
            return Err(self.err(
                format!("{base}.stages"),
                format!(
                    "must give at most {MAX_COORDINATES} coordinates ({WHY_MAX_COORDINATES}), \
                     found {count} stages of {per_stage} coordinate(s) each ({} coordinates)",
                    count * per_stage
                ),
            ));
        }
        let mut stages = Vec::with_capacity(count);
        let list = format!("{base}.stages");
        for (i, s) in p.stages.into_iter().enumerate() {
            let earlier = stages.iter().map(|s: &StageSpec| s.name.as_str());
            self.unique(&s.name, earlier, &list, i, "stage")?;
            stages.push(self.stage(s, &format!("{list}[{i}]"), dofs, i + 1 == count)?);
        }

        let mut coordinates = Vec::with_capacity(count * per_stage);
        for s in &stages {
            for kind in dofs.kinds() {
                coordinates.push(format!("{}.{kind}", s.name));
            }
        }
        let spec = PendulumSpec {
            dofs,
            gravity_m_s2,
            suspension_break_off_m,
            stages,
        };
        Ok((spec, coordinates))
    }

    /// One stage at `base`. A field the family `dofs` needs ([`needs`]) is required (the
    /// lower break-off on every stage but the last); the others are checked when given and 0
    /// when omitted (a missing `wire_splay_cosine` reads as 1, a missing Poisson ratio as
    /// 0.3, a missing blade as none). Long, and kept as one: it is a table of field checks
    /// in the order of the stage's fields, each naming its field in its error; the length is
    /// rustfmt's layout of one call per field.
    fn stage(
        &self,
        s: RawStage,
        base: &str,
        dofs: Dofs,
        last: bool,
    ) -> Result<StageSpec, DesignError> {
        self.identifier(&format!("{base}.name"), &s.name)?;
        let mass_kg = self.in_range(&format!("{base}.mass_kg"), s.mass_kg, &limits::MASS_KG)?;

        // A field some families need: required when `dofs` needs it (the lower break-off:
        // unless on the last stage), checked with `check` when present, `None` when absent.
        let optional = |name: &str,
                        value: Option<f64>,
                        check: fn(&Self, &str, f64) -> Result<f64, DesignError>|
         -> Result<Option<f64>, DesignError> {
            let path = format!("{base}.{name}");
            let but_last = name == "break_off_below_m";
            match value {
                Some(x) => check(self, &path, x).map(Some),
                None if needs(dofs, name) && !(but_last && last) => Err(self.err(
                    path,
                    if but_last {
                        required_but_last(dofs)
                    } else {
                        required(dofs)
                    },
                )),
                None => Ok(None),
            }
        };
        let field = |name: &str,
                     value: Option<f64>,
                     check: fn(&Self, &str, f64) -> Result<f64, DesignError>,
                     default: f64|
         -> Result<f64, DesignError> {
            Ok(optional(name, value, check)?.unwrap_or(default))
        };

        let pitch_inertia_kg_m2 = field(
            "pitch_inertia_kg_m2",
            s.pitch_inertia_kg_m2,
            Self::inertia,
            0.0,
        )?;
        let wire_length_m = self.in_range(
            &format!("{base}.wire_length_m"),
            s.wire_length_m,
            &limits::WIRE_LENGTH_M,
        )?;
        let break_off_above_m = field("break_off_above_m", s.break_off_above_m, Self::offset, 0.0)?;
        let break_off_below_m = field("break_off_below_m", s.break_off_below_m, Self::offset, 0.0)?;
        let wire_half_separation_m = field(
            "wire_half_separation_m",
            s.wire_half_separation_m,
            Self::separation,
            0.0,
        )?;
        let count_path = format!("{base}.wire_count");
        let wire_count = match s.wire_count {
            Some(n) => match u32::try_from(n) {
                Ok(n) if n >= 1 => n,
                _ => {
                    return Err(self.err(
                        count_path,
                        format!("must be an integer >= 1 (at most {}), found {n}", u32::MAX),
                    ));
                }
            },
            None if needs(dofs, "wire_count") => {
                return Err(self.err(count_path, required(dofs)));
            }
            None => 0,
        };
        if matches!(dofs, Dofs::YRoll | Dofs::Yaw) && wire_count % 2 == 1 {
            return Err(self.err(
                count_path,
                format!(
                    "must be even for dofs \"{}\" (half the wires on each side, ±y), found \
                     {wire_count}",
                    dofs.as_str()
                ),
            ));
        }
        let wire_radius_m = field("wire_radius_m", s.wire_radius_m, Self::radius, 0.0)?;
        let wire_youngs_modulus_pa = field(
            "wire_youngs_modulus_pa",
            s.wire_youngs_modulus_pa,
            Self::modulus,
            0.0,
        )?;
        let roll_inertia_kg_m2 = field(
            "roll_inertia_kg_m2",
            s.roll_inertia_kg_m2,
            Self::inertia,
            0.0,
        )?;
        let yaw_inertia_kg_m2 =
            field("yaw_inertia_kg_m2", s.yaw_inertia_kg_m2, Self::inertia, 0.0)?;
        let top = optional(
            "wire_half_separation_y_top_m",
            s.wire_half_separation_y_top_m,
            Self::separation,
        )?;
        let bottom = optional(
            "wire_half_separation_y_bottom_m",
            s.wire_half_separation_y_bottom_m,
            Self::separation,
        )?;
        // Both transverse half-separations set the splay, so x_pitch needs no cosine then.
        let given_splay = match (top, bottom, s.wire_splay_cosine) {
            (Some(_), Some(_), None) => None,
            _ => optional("wire_splay_cosine", s.wire_splay_cosine, Self::splay_cosine)?,
        };
        let wire_splay_cosine =
            self.implied_splay(base, wire_length_m, top, bottom, given_splay)?;
        let blade_frequency_hz = optional("blade_frequency_hz", s.blade_frequency_hz, Self::blade)?;
        let wire_poisson_ratio = field(
            "wire_poisson_ratio",
            s.wire_poisson_ratio,
            Self::poisson,
            limits::DEFAULT_POISSON_RATIO,
        )?;

        Ok(StageSpec {
            name: s.name,
            mass_kg,
            pitch_inertia_kg_m2,
            wire_length_m,
            break_off_above_m,
            break_off_below_m,
            wire_half_separation_m,
            wire_count,
            wire_radius_m,
            wire_youngs_modulus_pa,
            wire_splay_cosine,
            roll_inertia_kg_m2,
            yaw_inertia_kg_m2,
            wire_half_separation_y_top_m: top,
            wire_half_separation_y_bottom_m: bottom,
            blade_frequency_hz,
            wire_poisson_ratio,
        })
    }

    /// The splay cosine of a stage: with both transverse half-separations given, the one
    /// they imply, `c = √(1 − ((u_t − u_b)/l)²)` (the wire must reach: |u_t − u_b| < l), which
    /// a given `wire_splay_cosine` must equal to 1e-6; otherwise the given one, or 1.
    fn implied_splay(
        &self,
        base: &str,
        length: f64,
        top: Option<f64>,
        bottom: Option<f64>,
        given: Option<f64>,
    ) -> Result<f64, DesignError> {
        let (Some(top), Some(bottom)) = (top, bottom) else {
            return Ok(given.unwrap_or(1.0));
        };
        let sigma = (top - bottom) / length;
        if sigma.abs() >= 1.0 {
            return Err(self.err(
                format!("{base}.wire_half_separation_y_bottom_m"),
                format!(
                    "must differ from wire_half_separation_y_top_m ({}) by less than \
                     wire_length_m ({}) (the wire must reach), found {}",
                    num(top),
                    num(length),
                    num(bottom)
                ),
            ));
        }
        let implied = (1.0 - sigma * sigma).sqrt();
        match given {
            Some(c) if (c - implied).abs() > 1e-6 => Err(self.err(
                format!("{base}.wire_splay_cosine"),
                format!(
                    "must agree to 1e-6 with the splay the transverse half-separations imply, \
                     √(1 − ((u_t − u_b)/l)²) = {}, found {}",
                    num(implied),
                    num(c)
                ),
            )),
            _ => Ok(implied),
        }
    }

    fn blade(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::BLADE_FREQUENCY_HZ)
    }

    fn poisson(&self, path: &str, x: f64) -> Result<f64, DesignError> {
        self.in_range(path, x, &limits::POISSON_RATIO)
    }

    fn splay_cosine(&self, path: &str, c: f64) -> Result<f64, DesignError> {
        self.finite(path, c)?;
        if c > 0.0 && c <= 1.0 {
            Ok(c)
        } else {
            Err(self.err(
                path,
                format!(
                    "must be in (0, 1] (cosine of the wire angle to the vertical; 1 = vertical), \
                     found {}",
                    num(c)
                ),
            ))
        }
    }

    fn matrices(&self, m: RawMatrices) -> Result<(MatrixSpec, Vec<String>), DesignError> {
        let base = "plant.matrices";
        if m.coordinates.is_empty() {
            return Err(self.err(
                format!("{base}.coordinates"),
                "must list at least one coordinate, found none",
            ));
        }
        let n = m.coordinates.len();
        if n > MAX_COORDINATES {
            return Err(self.err(
                format!("{base}.coordinates"),
                format!(
                    "must list at most {MAX_COORDINATES} coordinates ({WHY_MAX_COORDINATES}), \
                     found {n} (mass and stiffness {n}×{n})"
                ),
            ));
        }
        for (i, c) in m.coordinates.iter().enumerate() {
            if !is_coordinate_name(c) {
                return Err(self.err(
                    format!("{base}.coordinates[{i}]"),
                    format!(
                        "must be a coordinate name [A-Za-z][A-Za-z0-9_.]* (a letter, then \
                         letters, digits, underscores or dots), found {}",
                        quote(c)
                    ),
                ));
            }
            if let Some(first) = m.coordinates[..i].iter().position(|d| d == c) {
                return Err(self.err(
                    format!("{base}.coordinates[{i}]"),
                    format!(
                        "coordinate names must be unique, found {} again (first at {base}.coordinates[{first}])",
                        quote(c)
                    ),
                ));
            }
        }
        let mass = self.symmetric(&m.mass, &format!("{base}.mass"), "mass", n)?;
        let stiffness =
            self.symmetric(&m.stiffness, &format!("{base}.stiffness"), "stiffness", n)?;
        if Cholesky::new(mass.clone()).is_none() {
            return Err(self.err(
                format!("{base}.mass"),
                "mass matrix is not positive definite (every motion of the coordinates must \
                 have positive kinetic energy)",
            ));
        }
        let gi_path = format!("{base}.ground_input");
        if m.ground_input.len() != n {
            return Err(self.err(
                gi_path,
                format!(
                    "must have one entry per coordinate ({n}), found {}",
                    m.ground_input.len()
                ),
            ));
        }
        for (i, &x) in m.ground_input.iter().enumerate() {
            self.finite(&format!("{gi_path}[{i}]"), x)?;
        }
        let spec = MatrixSpec {
            mass,
            stiffness,
            ground_input: DVector::from_vec(m.ground_input),
        };
        Ok((spec, m.coordinates))
    }

    /// An n×n symmetric matrix given as rows; returned exactly symmetrised, (A + Aᵀ)/2.
    fn symmetric(
        &self,
        rows: &[Vec<f64>],
        path: &str,
        what: &str,
        n: usize,
    ) -> Result<DMatrix<f64>, DesignError> {
        if rows.len() != n {
            return Err(self.err(
                path,
                format!(
                    "must be {n}×{n} (one row and one column per coordinate), found {} rows",
                    rows.len()
                ),
            ));
        }
        let mut a = DMatrix::zeros(n, n);
        for (i, row) in rows.iter().enumerate() {
            if row.len() != n {
                return Err(self.err(
                    format!("{path}[{i}]"),
                    format!(
                        "must have {n} entries (one per coordinate), found {}",
                        row.len()
                    ),
                ));
            }
            for (j, &x) in row.iter().enumerate() {
                a[(i, j)] = self.finite(&format!("{path}[{i}][{j}]"), x)?;
            }
        }
        let scale = a.amax();
        for i in 0..n {
            for j in i + 1..n {
                let (upper, lower) = (a[(i, j)], a[(j, i)]);
                if (upper - lower).abs() > SYMMETRY_TOLERANCE * scale {
                    return Err(self.err(
                        format!("{path}[{i}][{j}]"),
                        format!(
                            "{what} matrix must be symmetric (to {} of its largest entry), found \
                             {what}[{i}][{j}] = {} but {what}[{j}][{i}] = {}",
                            num(SYMMETRY_TOLERANCE),
                            num(upper),
                            num(lower)
                        ),
                    ));
                }
            }
        }
        Ok((&a + a.transpose()) * 0.5)
    }

    fn channels(
        &self,
        list: Vec<RawChannel>,
        field: &str,
        what: &str,
        coordinates: (&[String], Option<Dofs>),
    ) -> Result<Vec<Channel>, DesignError> {
        if list.is_empty() {
            return Err(self.err(field, format!("must list at least one {what}, found none")));
        }
        let mut out = Vec::with_capacity(list.len());
        for (i, c) in list.into_iter().enumerate() {
            self.identifier(&format!("{field}[{i}].name"), &c.name)?;
            self.unique(
                &c.name,
                out.iter().map(|c: &Channel| c.name.as_str()),
                field,
                i,
                what,
            )?;
            let coordinate = self.coordinate(
                &format!("{field}[{i}].coordinate"),
                &c.coordinate,
                coordinates,
            )?;
            out.push(Channel {
                name: c.name,
                coordinate,
            });
        }
        Ok(out)
    }

    fn control(
        &self,
        c: RawControl,
        modes: usize,
        sample_rate_hz: f64,
    ) -> Result<ControlSpec, DesignError> {
        let force_map = match c.force_map.as_deref() {
            None | Some("transpose") => ForceMap::Transpose,
            Some("pseudo_inverse") => ForceMap::PseudoInverse,
            Some(other) => {
                return Err(self.err(
                    "control.force_map",
                    format!(
                        "must be \"transpose\" or \"pseudo_inverse\", found {}",
                        quote(other)
                    ),
                ));
            }
        };
        if c.modes.len() != modes {
            return Err(self.err(
                "control.modes",
                format!(
                    "must have one entry per mode ({modes}: one per plant coordinate, in \
                     ascending frequency), found {}",
                    c.modes.len()
                ),
            ));
        }
        let mut out = Vec::with_capacity(modes);
        for (i, m) in c.modes.into_iter().enumerate() {
            let base = format!("control.modes[{i}]");
            let gain = self.finite(&format!("{base}.gain"), m.gain)?;
            if gain < 0.0 {
                return Err(self.err(
                    format!("{base}.gain"),
                    format!(
                        "must be >= 0 (0 leaves the mode uncontrolled), found {}",
                        num(gain)
                    ),
                ));
            }
            let pole_ratio = match m.pole_ratio {
                Some(r) => self.in_range(&format!("{base}.pole_ratio"), r, &limits::POLE_RATIO)?,
                None => 2.0,
            };
            let pole_q = match m.pole_q {
                Some(q) => self.in_range(&format!("{base}.pole_q"), q, &limits::POLE_Q)?,
                None => std::f64::consts::FRAC_1_SQRT_2,
            };
            let extra = m
                .extra
                .map(|text| self.shaping(&format!("{base}.extra"), text, sample_rate_hz))
                .transpose()?;
            let settling_exempt = m
                .settling_exempt
                .map(|why| self.settling_exemption(&base, gain, why))
                .transpose()?;
            out.push(ModeControl {
                gain,
                pole_ratio,
                pole_q,
                extra,
                settling_exempt,
            });
        }
        Ok(ControlSpec {
            force_map,
            modes: out,
        })
    }

    /// `control.modes[i].settling_exempt`: the reason, one line, for a mode with gain 0 only.
    /// A mode the controller damps must meet the settling requirement; an exemption is for
    /// one it leaves alone because its sensors and actuators barely reach it (a reviewer
    /// reads the reason in report.md's mode table).
    fn settling_exemption(
        &self,
        base: &str,
        gain: f64,
        why: String,
    ) -> Result<String, DesignError> {
        let path = format!("{base}.settling_exempt");
        let why = why.trim().to_string();
        if why.is_empty() {
            return Err(self.err(
                path,
                "must give the reason the mode is left out of the settling requirement (a \
                 non-empty string, e.g. \"the test mass bouncing on its fibres: out of reach \
                 of the top-mass sensors\")",
            ));
        }
        // U+2028/U+2029 are line breaks without being control characters.
        if why
            .chars()
            .any(|c| c.is_control() || c == '\u{2028}' || c == '\u{2029}')
        {
            return Err(self.err(
                path,
                "must be one line of text (it is printed in a table cell of report.md's mode \
                 table): no line breaks or other control characters",
            ));
        }
        let chars = why.chars().count();
        if chars > MAX_SETTLING_EXEMPT_CHARS {
            return Err(self.err(
                path,
                format!(
                    "must be at most {MAX_SETTLING_EXEMPT_CHARS} characters (a reason a \
                     reviewer reads in a table cell), found {chars}"
                ),
            ));
        }
        if gain != 0.0 {
            return Err(self.err(
                path,
                format!(
                    "only a mode with gain 0 may be exempted from the settling requirement: a \
                     mode the controller damps must settle within it; this mode's gain is {}",
                    num(gain)
                ),
            ));
        }
        Ok(why)
    }

    fn estimator(
        &self,
        e: RawEstimator,
        modes: usize,
        sensors: usize,
    ) -> Result<EstimatorSpec, DesignError> {
        let state_weights = match e.state_weight {
            None => vec![1.0; modes],
            Some(StateWeight::One(w)) => {
                vec![self.in_range("estimator.state_weight", w, &limits::STATE_WEIGHT)?; modes]
            }
            Some(StateWeight::PerMode(ws)) => {
                if ws.len() != modes {
                    return Err(self.err(
                        "estimator.state_weight",
                        format!(
                            "must be one number or an array with one entry per mode ({modes}), \
                             found an array of {}",
                            ws.len()
                        ),
                    ));
                }
                for (i, &w) in ws.iter().enumerate() {
                    self.in_range(
                        &format!("estimator.state_weight[{i}]"),
                        w,
                        &limits::STATE_WEIGHT,
                    )?;
                }
                ws
            }
        };
        let measurement_weight = self.in_range(
            "estimator.measurement_weight",
            e.measurement_weight,
            &limits::MEASUREMENT_WEIGHT,
        )?;
        let measurement_ratios = match e.measurement_ratios {
            None => vec![1.0; sensors],
            Some(rs) => {
                if rs.len() != sensors {
                    return Err(self.err(
                        "estimator.measurement_ratios",
                        format!(
                            "must have one entry per sensor ({sensors}), found {}",
                            rs.len()
                        ),
                    ));
                }
                for (i, &r) in rs.iter().enumerate() {
                    self.in_range(
                        &format!("estimator.measurement_ratios[{i}]"),
                        r,
                        &limits::MEASUREMENT_RATIO,
                    )?;
                }
                rs
            }
        };
        Ok(EstimatorSpec {
            state_weights,
            measurement_weight,
            measurement_ratios,
        })
    }

    fn noise(&self, n: RawNoise, sensors: &[Channel]) -> Result<NoiseSpec, DesignError> {
        let mut tables = std::collections::BTreeMap::new();
        for (key, table) in n.sensors.0 {
            let path = format!("noise.sensors.{}", crate::limits::echo(&key));
            self.channel(&path, &key, sensors, "sensor")?;
            if tables.contains_key(&key) {
                return Err(self.err(
                    path,
                    format!("sensor {} is given more than once", quote(&key)),
                ));
            }
            let table = self.asd_table(&path, table)?;
            tables.insert(key, table);
        }
        let ground = n
            .ground
            .map(|t| self.asd_table("noise.ground", t))
            .transpose()?;
        Ok(NoiseSpec {
            sensors: tables,
            ground,
        })
    }

    fn asd_table(&self, base: &str, t: RawAsd) -> Result<AsdTable, DesignError> {
        let f_path = format!("{base}.frequency_hz");
        if t.frequency_hz.is_empty() {
            return Err(self.err(f_path, "must have at least one entry, found none"));
        }
        let mut previous: Option<f64> = None;
        for (i, &f) in t.frequency_hz.iter().enumerate() {
            let path = format!("{f_path}[{i}]");
            self.positive(&path, f)?;
            if let Some(p) = previous
                && f <= p
            {
                return Err(self.err(
                    path,
                    format!(
                        "must be > {} (the previous entry: frequencies must be strictly \
                         increasing), found {}",
                        num(p),
                        num(f)
                    ),
                ));
            }
            previous = Some(f);
        }
        let a_path = format!("{base}.asd");
        if t.asd.len() != t.frequency_hz.len() {
            return Err(self.err(
                a_path,
                format!(
                    "must have one entry per frequency ({}), found {}",
                    t.frequency_hz.len(),
                    t.asd.len()
                ),
            ));
        }
        for (i, &a) in t.asd.iter().enumerate() {
            self.non_negative(&format!("{a_path}[{i}]"), a)?;
        }
        Ok(AsdTable {
            frequency_hz: t.frequency_hz,
            asd: t.asd,
        })
    }

    /// `control.modes[i].extra`: a foton design string whose every factor is proper (foton
    /// discretises each factor of a product on its own), with stable poles (no
    /// integrator: the modal controller already blocks DC) and a gain other than 0.
    fn shaping(
        &self,
        path: &str,
        text: String,
        sample_rate_hz: f64,
    ) -> Result<Shaping, DesignError> {
        let factors =
            crate::foton::parse_design_factors_at(&text, sample_rate_hz).map_err(|e| {
                self.err(
                    path,
                    format!(
                        "must be a foton design string such as notch(f0,Q,depth_dB), found {}: {e}",
                        quote(&text)
                    ),
                )
            })?;
        for (k, f) in factors.iter().enumerate() {
            if f.zeros.len() > f.poles.len() {
                return Err(self.err(
                    path,
                    format!(
                        "factor {} has {} zeros and {} poles: every factor must be proper (no \
                         more zeros than poles; foton discretises each factor on its own); found {}",
                        k + 1,
                        f.zeros.len(),
                        f.poles.len(),
                        quote(&text)
                    ),
                ));
            }
        }
        let product = SZpk::product(&factors);
        // foton's per-root prewarp tan(|s|/(2 fs)) diverges above Nyquist.
        let nyquist_hz = sample_rate_hz / 2.0;
        let above = product
            .zeros
            .iter()
            .chain(&product.poles)
            .map(|r| r.norm() / std::f64::consts::TAU)
            .find(|f| *f > nyquist_hz);
        if let Some(f) = above {
            return Err(self.err(
                path,
                format!(
                    "has a root at {f:.6} Hz, above the Nyquist frequency {nyquist_hz} Hz of \
                     sample_rate_hz (foton cannot discretise it); found {}",
                    quote(&text)
                ),
            ));
        }
        // Right half-plane and undamped poles as for a classic filter; an integrator never.
        let integrator = product.poles.iter().any(|p| p.re == 0.0 && p.im == 0.0);
        let problem = unstable_classic_pole(&product, true).or_else(|| {
            integrator.then(|| {
                "has a pole at s = 0 (an integrator), which a modal \
                                controller's shaping must not have"
                    .to_string()
            })
        });
        if let Some(message) = problem {
            return Err(self.err(path, format!("{message}; found {}", quote(&text))));
        }
        if product.gain == 0.0 {
            return Err(self.err(
                path,
                format!(
                    "has gain 0, which switches the mode's controller off (set the mode's gain \
                     to 0 for that); found {}",
                    quote(&text)
                ),
            ));
        }
        Ok(Shaping {
            design: text,
            factors,
        })
    }

    fn classic(
        &self,
        list: Vec<RawClassic>,
        sensors: &[Channel],
        actuators: &[Channel],
        sample_rate_hz: f64,
    ) -> Result<Vec<ClassicSpec>, DesignError> {
        let mut out = Vec::with_capacity(list.len());
        for (i, c) in list.into_iter().enumerate() {
            let base = format!("classic[{i}]");
            let sensor = self.channel(&format!("{base}.sensor"), &c.sensor, sensors, "sensor")?;
            let actuator = self.channel(
                &format!("{base}.actuator"),
                &c.actuator,
                actuators,
                "actuator",
            )?;
            let filter = crate::foton::parse_design_at(&c.design, sample_rate_hz).map_err(|e| {
                self.err(
                    format!("{base}.design"),
                    format!(
                        "must be a foton design string such as zpk([z…],[p…],k,\"n\"), found {}: {e}",
                        quote(&c.design)
                    ),
                )
            })?;
            let integrator = c.integrator.unwrap_or(false);
            if let Some(message) = unstable_classic_pole(&filter, integrator) {
                return Err(self.err(
                    format!("{base}.design"),
                    format!("{message}; found {}", quote(&c.design)),
                ));
            }
            out.push(ClassicSpec {
                sensor,
                actuator,
                design: c.design,
                filter,
                integrator,
            });
        }
        Ok(out)
    }

    fn output(
        &self,
        o: Option<RawOutput>,
        name: &str,
        modes: usize,
        sensors: usize,
        actuators: usize,
    ) -> Result<OutputSpec, DesignError> {
        let (module_prefix, sections, limits, ramp, fixed_point) = match o {
            Some(o) => (
                o.module_prefix,
                o.sections_per_bank,
                o.actuator_limits,
                o.engage_ramp_s,
                o.fixed_point,
            ),
            None => (None, None, None, None, None),
        };
        let module_prefix = self.module_prefix(module_prefix, name)?;
        let sections_per_bank = self.sections_per_bank(sections, modes)?;
        let actuator_limits = match limits {
            Some(l) => Some(self.full_scales(
                "output.actuator_limits",
                Some(l),
                actuators,
                "actuator",
                limits::DEFAULT_FULL_SCALE,
            )?),
            None => None,
        };
        let engage_ramp_s = match ramp {
            Some(t) => self.in_range("output.engage_ramp_s", t, &limits::ENGAGE_RAMP_S)?,
            None => limits::DEFAULT_ENGAGE_RAMP_S,
        };
        let fixed_point =
            self.fixed_point(fixed_point, sensors, actuators, actuator_limits.as_deref())?;
        if let Some(limits) = &actuator_limits {
            self.limits_within_full_scales(limits, &fixed_point.actuator_full_scale)?;
        }
        Ok(OutputSpec {
            module_prefix,
            sections_per_bank: usize::try_from(sections_per_bank).unwrap_or(10),
            actuator_limits,
            engage_ramp_s,
            fixed_point,
        })
    }

    /// `output.module_prefix`: an identifier short enough for RCG module names; the design's
    /// name in capitals when absent.
    fn module_prefix(&self, prefix: Option<String>, name: &str) -> Result<String, DesignError> {
        match prefix {
            Some(p) => {
                self.identifier("output.module_prefix", &p)?;
                if p.len() > MAX_MODULE_PREFIX_LEN {
                    return Err(self.err(
                        "output.module_prefix",
                        format!(
                            "must be at most {MAX_MODULE_PREFIX_LEN} characters (RCG module names \
                             are limited to 39 and modalgen appends suffixes), found {}",
                            quote_with_length(&p)
                        ),
                    ));
                }
                Ok(p)
            }
            // At most MAX_NAME_LEN ≤ MAX_MODULE_PREFIX_LEN characters (checked first).
            None => Ok(name.to_ascii_uppercase()),
        }
    }

    /// `output.sections_per_bank`: at most foton's 10, at least one per mode.
    fn sections_per_bank(&self, sections: Option<u64>, modes: usize) -> Result<u64, DesignError> {
        let sections_per_bank = match sections {
            Some(n) => self.integer_in(
                "output.sections_per_bank",
                n,
                1..=MAX_SECTIONS_PER_BANK as u64,
                " (foton allows at most 10 sections per filter module)",
            )?,
            None => MAX_SECTIONS_PER_BANK as u64,
        };
        if sections_per_bank < modes as u64 {
            return Err(self.err(
                "output.sections_per_bank",
                format!(
                    "must be at least the number of modes ({modes}): every estimator bank \
                     realises the whole modal estimator and needs one second-order section per \
                     mode, found {sections_per_bank}"
                ),
            ));
        }
        Ok(sections_per_bank)
    }

    /// `output.actuator_limits`, each at most its actuator's fixed-point full scale.
    fn limits_within_full_scales(
        &self,
        limits: &[f64],
        full_scales: &[f64],
    ) -> Result<(), DesignError> {
        for (l, (&limit, &full)) in limits.iter().zip(full_scales).enumerate() {
            if limit > full {
                return Err(self.err(
                    format!("output.actuator_limits[{l}]"),
                    format!(
                        "must be at most the actuator's fixed-point full scale \
                         (output.fixed_point.actuator_full_scale[{l}] = {}): the \
                         fixed-point drive saturates at its full scale first; raise the \
                         full scale or lower the limit, found {}",
                        num(full),
                        num(limit)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `output.fixed_point`, every field optional (defaults: `crate::limits::DEFAULT_*`).
    fn fixed_point(
        &self,
        f: Option<RawFixedPoint>,
        sensors: usize,
        actuators: usize,
        actuator_limits: Option<&[f64]>,
    ) -> Result<FixedPointSpec, DesignError> {
        use crate::limits::{
            DEFAULT_COEFFICIENT_BITS, DEFAULT_FULL_SCALE, DEFAULT_STEP_FRACTION,
            DEFAULT_STEP_TOLERANCE,
        };
        let f = f.unwrap_or(RawFixedPoint {
            coefficient_bits: None,
            step_tolerance: None,
            step_fraction: None,
            sensor_full_scale: None,
            actuator_full_scale: None,
        });
        let coefficient_bits = match f.coefficient_bits {
            Some(b) => self.integer_in(
                "output.fixed_point.coefficient_bits",
                b,
                COEFFICIENT_BITS,
                "",
            )?,
            None => u64::from(DEFAULT_COEFFICIENT_BITS),
        };
        let step_tolerance = match f.step_tolerance {
            Some(t) => self.positive("output.fixed_point.step_tolerance", t)?,
            None => DEFAULT_STEP_TOLERANCE,
        };
        let step_fraction = match f.step_fraction {
            Some(x) => {
                let path = "output.fixed_point.step_fraction";
                self.finite(path, x)?;
                if x <= 0.0 || x > 1.0 {
                    return Err(self.err(
                        path,
                        format!(
                            "must be in (0, 1] (the step amplitude as a fraction of full \
                             scale), found {}",
                            num(x)
                        ),
                    ));
                }
                x
            }
            None => DEFAULT_STEP_FRACTION,
        };
        let sensor_full_scale = self.full_scales(
            "output.fixed_point.sensor_full_scale",
            f.sensor_full_scale,
            sensors,
            "sensor",
            DEFAULT_FULL_SCALE,
        )?;
        let actuator_full_scale = match (f.actuator_full_scale, actuator_limits) {
            // Omitted with limits given: full scale at the limit, so that the fixed-point
            // drive uses its whole range up to where the controller clamps anyway.
            (None, Some(limits)) => limits.to_vec(),
            (given, _) => self.full_scales(
                "output.fixed_point.actuator_full_scale",
                given,
                actuators,
                "actuator",
                DEFAULT_FULL_SCALE,
            )?,
        };
        Ok(FixedPointSpec {
            coefficient_bits: u32::try_from(coefficient_bits).unwrap_or(u32::MAX),
            step_tolerance,
            step_fraction,
            sensor_full_scale,
            actuator_full_scale,
        })
    }

    /// One positive finite number for every channel, or an array with one per channel
    /// (`count` of them, design order); absent: `default` for each.
    fn full_scales(
        &self,
        path: &str,
        value: Option<StateWeight>,
        count: usize,
        what: &str,
        default: f64,
    ) -> Result<Vec<f64>, DesignError> {
        match value {
            None => Ok(vec![default; count]),
            Some(StateWeight::One(x)) => Ok(vec![self.positive(path, x)?; count]),
            Some(StateWeight::PerMode(xs)) => {
                if xs.len() != count {
                    return Err(self.err(
                        path,
                        format!(
                            "must be one number or an array with one entry per {what} ({count}, \
                             in design order), found an array of {}",
                            xs.len()
                        ),
                    ));
                }
                for (i, &x) in xs.iter().enumerate() {
                    self.positive(&format!("{path}[{i}]"), x)?;
                }
                Ok(xs)
            }
        }
    }
}

use crate::limits::SETTLING_WINDOW_S;

impl Checker<'_> {
    /// `tune` (docs/design-file.md#tune).
    fn tune(
        &self,
        t: RawTune,
        sensors: usize,
        sample_rate_hz: f64,
    ) -> Result<TuneSpec, DesignError> {
        let d = TuneSpec::default();
        let frequency_hz = self.tune_frequency(t.frequency_hz, d.frequency_hz, sample_rate_hz)?;
        let settling_s = self.tune_settling(t.settling_s, d.settling_s)?;
        let spread = self.open_unit("tune.spread", t.spread, d.spread)?;
        let threshold = self.open_unit("tune.threshold", t.threshold, d.threshold)?;
        let (screen_trials, confirm_trials) = self.tune_trials(&t, &d, threshold)?;
        let seed = t.seed.unwrap_or(d.seed);
        let knobs = match t.knobs {
            None => d.knobs,
            Some(names) => self.tune_knobs(&names, sensors)?,
        };
        let bounds = self.tune_bounds(t.bounds)?;
        Ok(TuneSpec {
            frequency_hz,
            settling_s,
            spread,
            threshold,
            screen_trials,
            confirm_trials,
            seed,
            knobs,
            bounds,
        })
    }

    /// `robustness` (docs/design-file.md#robustness) of the pendulum `pendulum` (`None`:
    /// `plant.matrices`).
    fn robustness(
        &self,
        r: Option<RawRobustness>,
        pendulum: Option<&crate::design::PendulumSpec>,
    ) -> Result<RobustnessSpec, DesignError> {
        let d = RobustnessSpec::default_for_plant(pendulum.map(|p| p.dofs));
        let Some(r) = r else { return Ok(d) };
        let spread = self.open_unit("robustness.spread", r.spread, d.spread)?;
        let threshold = self.open_unit("robustness.threshold", r.threshold, d.threshold)?;
        let needed = minimum_trials(threshold);
        if needed > limits::MAX_TRIALS {
            return Err(self.err(
                "robustness.threshold",
                format!(
                    "too small to be shown with at most {} trials (0 unstable trials of n give \
                     a 95 % Wilson upper bound of z²/(n + z²), 3.8e-6 at the limit), found {}",
                    limits::MAX_TRIALS,
                    num(threshold)
                ),
            ));
        }
        let trials = match r.trials {
            None => default_trials(threshold),
            Some(n) => self.robustness_trials(n, threshold, needed)?,
        };
        let seed = r.seed.unwrap_or(d.seed);
        let parameters = match r.parameters {
            None => d.parameters,
            Some(names) => self.robustness_parameters(&names, pendulum)?,
        };
        let max_extra_delay_samples = match r.max_extra_delay_samples {
            None => d.max_extra_delay_samples,
            Some(n) => usize::try_from(self.integer_in(
                "robustness.max_extra_delay_samples",
                n,
                0..=crate::design::MAX_EXTRA_DELAY_SAMPLES as u64,
                " (each sample of delay adds a state per actuator to every trial)",
            )?)
            .unwrap_or(usize::MAX),
        };
        Ok(RobustnessSpec {
            spread,
            threshold,
            trials,
            seed,
            parameters,
            max_extra_delay_samples,
        })
    }

    /// `tune.frequency_hz`: positive, below half the sample rate.
    fn tune_frequency(
        &self,
        frequency_hz: Option<f64>,
        default: f64,
        sample_rate_hz: f64,
    ) -> Result<f64, DesignError> {
        let frequency_hz = match frequency_hz {
            Some(f) => self.positive("tune.frequency_hz", f)?,
            None => default,
        };
        // The objective is evaluated at z = e^{j2πf/fs}: above fs/2 it would silently be the
        // noise at an aliased frequency.
        if frequency_hz >= 0.5 * sample_rate_hz {
            return Err(self.err(
                "tune.frequency_hz",
                format!(
                    "must be below half the sample rate ({} Hz), found {}",
                    num(0.5 * sample_rate_hz),
                    num(frequency_hz)
                ),
            ));
        }
        Ok(frequency_hz)
    }

    /// `tune.settling_s`: positive, within the analysis' settling window.
    fn tune_settling(&self, settling_s: Option<f64>, default: f64) -> Result<f64, DesignError> {
        let Some(s) = settling_s else {
            return Ok(default);
        };
        self.positive("tune.settling_s", s)?;
        if s > SETTLING_WINDOW_S {
            return Err(self.err(
                "tune.settling_s",
                format!(
                    "must be at most {SETTLING_WINDOW_S} (the settling window of the \
                     analysis), found {}",
                    num(s)
                ),
            ));
        }
        Ok(s)
    }

    /// `tune.screen_trials` and `tune.confirm_trials`: within the trial limit, the
    /// confirmation set at least the screening set and large enough to show an unstable
    /// fraction below `threshold`.
    fn tune_trials(
        &self,
        t: &RawTune,
        d: &TuneSpec,
        threshold: f64,
    ) -> Result<(usize, usize), DesignError> {
        let trials = |path: &str, x: Option<u64>, default: usize| -> Result<usize, DesignError> {
            match x {
                None => Ok(default),
                Some(n) => {
                    let n = self.integer_in(
                        path,
                        n,
                        1..=limits::MAX_TRIALS as u64,
                        " (the Monte-Carlo trial limit)",
                    )?;
                    Ok(usize::try_from(n).unwrap_or(usize::MAX))
                }
            }
        };
        let screen_trials = trials("tune.screen_trials", t.screen_trials, d.screen_trials)?;
        let confirm_trials = trials("tune.confirm_trials", t.confirm_trials, d.confirm_trials)?;
        if confirm_trials < screen_trials {
            return Err(self.err(
                "tune.confirm_trials",
                format!(
                    "must be >= tune.screen_trials ({screen_trials}: the screening trials are \
                     the first trials of the confirmation set), found {confirm_trials}"
                ),
            ));
        }
        // With k = 0 unstable trials of n, the 95 % Wilson upper bound is z²/(n + z²)
        // (z = 1.96); it must be able to fall below the threshold.
        let z2 = 1.959_963_984_540_054f64.powi(2);
        let upper0 = z2 / (confirm_trials as f64 + z2);
        if upper0 >= threshold {
            let needed = (z2 * (1.0 - threshold) / threshold).floor() as u64 + 1;
            return Err(self.err(
                "tune.confirm_trials",
                format!(
                    "too few to show an unstable fraction below tune.threshold = {}: with 0 \
                     unstable trials the 95 % Wilson upper bound is {}; use at least {needed}, \
                     found {confirm_trials}",
                    num(threshold),
                    num(upper0)
                ),
            ));
        }
        Ok((screen_trials, confirm_trials))
    }

    /// `tune.knobs` as given: known names, each once, R2 only with two sensors or more, at
    /// least one; sorted.
    fn tune_knobs(&self, names: &[String], sensors: usize) -> Result<Vec<TuneKnob>, DesignError> {
        let mut knobs = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let path = format!("tune.knobs[{i}]");
            let Some(k) = TuneKnob::ALL.iter().find(|k| k.as_str() == name) else {
                return Err(self.err(
                    path,
                    format!(
                        "must be one of {}, found {}",
                        TuneKnob::ALL.map(|k| quote(k.as_str())).join(", "),
                        quote(name)
                    ),
                ));
            };
            if knobs.contains(k) {
                return Err(self.err(
                    path,
                    format!("knob {} is given more than once", quote(name)),
                ));
            }
            if *k == TuneKnob::MeasurementRatio && sensors < 2 {
                return Err(self.err(
                    path,
                    format!(
                        "measurement_ratio (R2) scales the measurement weight of the \
                         sensors after the first; the design has {sensors} sensor"
                    ),
                ));
            }
            knobs.push(*k);
        }
        if knobs.is_empty() {
            return Err(self.err(
                "tune.knobs",
                "must list at least one knob (omit the field for all of them), found none",
            ));
        }
        knobs.sort();
        Ok(knobs)
    }

    /// `robustness.trials` as given: within the trial limit and at least `needed` to show an
    /// unstable fraction below `threshold`.
    fn robustness_trials(
        &self,
        n: u64,
        threshold: f64,
        needed: usize,
    ) -> Result<usize, DesignError> {
        let n = self.integer_in(
            "robustness.trials",
            n,
            1..=limits::MAX_TRIALS as u64,
            " (the Monte-Carlo trial limit)",
        )?;
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        if n < needed {
            return Err(self.err(
                "robustness.trials",
                format!(
                    "too few to show an unstable fraction below robustness.threshold = \
                     {}: with 0 unstable trials the 95 % Wilson upper bound is \
                     z²/(n + z²) = {}; use at least {needed}, found {n}",
                    num(threshold),
                    num(Z95 * Z95 / (n as f64 + Z95 * Z95))
                ),
            ));
        }
        Ok(n)
    }

    /// `robustness.parameters` as given: known names, each once, stage parameters only of
    /// the family of the pendulum `pendulum` (none for `plant.matrices`, `None`), at least one;
    /// sorted.
    fn robustness_parameters(
        &self,
        names: &[String],
        pendulum: Option<&crate::design::PendulumSpec>,
    ) -> Result<Vec<Parameter>, DesignError> {
        let mut out = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let path = format!("robustness.parameters[{i}]");
            let Some(p) = Parameter::from_name(name) else {
                return Err(self.err(
                    path,
                    format!(
                        "must be one of {}, found {}",
                        Parameter::ALL.map(|p| quote(p.as_str())).join(", "),
                        quote(name)
                    ),
                ));
            };
            if out.contains(&p) {
                return Err(self.err(
                    path,
                    format!("parameter {} is given more than once", quote(name)),
                ));
            }
            self.parameter_of_plant(&path, name, p, pendulum)?;
            out.push(p);
        }
        if out.is_empty() {
            return Err(self.err(
                "robustness.parameters",
                "must list at least one parameter (omit the field for all of them), \
                 found none",
            ));
        }
        out.sort();
        Ok(out)
    }

    /// `robustness.parameters[i]` (`path`, the name `name`, parsed as `p`) is a parameter
    /// of this plant: no stage parameter for `plant.matrices`, only the family's stage
    /// parameters for a pendulum of family `dofs`, and only those some stage gives.
    fn parameter_of_plant(
        &self,
        path: &str,
        name: &str,
        p: Parameter,
        pendulum: Option<&crate::design::PendulumSpec>,
    ) -> Result<(), DesignError> {
        let dofs = pendulum.map(|p| p.dofs);
        if p.is_stage() && dofs.is_none() {
            return Err(self.err(
                path.to_string(),
                format!(
                    "{} is a pendulum stage parameter, and a plant.matrices design \
                     has none; allowed here: {}",
                    quote(name),
                    Parameter::NON_STAGE.map(|p| quote(p.as_str())).join(", ")
                ),
            ));
        }
        let foreign = |d: &crate::design::Dofs| !Parameter::stage_parameters(*d).contains(&p);
        if let Some(d) = dofs.filter(|d| p.is_stage() && foreign(d)) {
            let allowed = Parameter::of_plant(Some(d));
            return Err(self.err(
                path.to_string(),
                format!(
                    "{} is not read by the {} plant (plant.pendulum.dofs), so perturbing \
                     it would test nothing; allowed here: {}",
                    quote(name),
                    d.as_str(),
                    allowed
                        .iter()
                        .map(|p| quote(p.as_str()))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        if p.is_stage() && !Parameter::of_pendulum(pendulum).contains(&p) {
            return Err(self.err(
                path.to_string(),
                format!(
                    "{}: {}; allowed here: {}",
                    quote(name),
                    crate::design::robustness::missing_words(p, dofs),
                    Parameter::of_pendulum(pendulum)
                        .iter()
                        .map(|p| quote(p.as_str()))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        Ok(())
    }

    fn tune_bounds(&self, b: Option<RawTuneBounds>) -> Result<TuneBounds, DesignError> {
        let d = TuneBounds::default();
        let Some(b) = b else { return Ok(d) };
        let pair = |name: &str, v: Option<Vec<f64>>, default: (f64, f64)| {
            let path = format!("tune.bounds.{name}");
            match v {
                None => Ok(default),
                Some(v) => {
                    if v.len() != 2 {
                        return Err(self.err(
                            path,
                            format!("must be [min, max], found an array of {}", v.len()),
                        ));
                    }
                    let lo = self.positive(&format!("{path}[0]"), v[0])?;
                    let hi = self.positive(&format!("{path}[1]"), v[1])?;
                    if hi < lo {
                        return Err(self.err(
                            format!("{path}[1]"),
                            format!("must be >= {path}[0] = {}, found {}", num(lo), num(hi)),
                        ));
                    }
                    Ok((lo, hi))
                }
            }
        };
        Ok(TuneBounds {
            pole_q: pair("pole_q", b.pole_q, d.pole_q)?,
            pole_ratio: pair("pole_ratio", b.pole_ratio, d.pole_ratio)?,
            state_weight: pair("state_weight", b.state_weight, d.state_weight)?,
            gain_factor: pair("gain_factor", b.gain_factor, d.gain_factor)?,
            measurement_weight: pair(
                "measurement_weight",
                b.measurement_weight,
                d.measurement_weight,
            )?,
            measurement_ratio: pair(
                "measurement_ratio",
                b.measurement_ratio,
                d.measurement_ratio,
            )?,
        })
    }
}

/// Why a plant has at most `MAX_COORDINATES` coordinates, for the error messages.
const WHY_MAX_COORDINATES: &str = "one mode per coordinate, and every estimator bank needs \
     one second-order section per mode, of which a foton filter module holds at most 10";

/// Whether the family `dofs` needs the stage field `field` (docs/design-file.md's table):
/// the fields its stiffness or mass matrix reads and that have no natural default.
fn needs(dofs: Dofs, field: &str) -> bool {
    let families: &[Dofs] = match field {
        "pitch_inertia_kg_m2" | "wire_splay_cosine" => &[Dofs::XPitch],
        "break_off_above_m" | "break_off_below_m" => &[Dofs::XPitch, Dofs::YRoll],
        "wire_half_separation_m" => &[Dofs::XPitch, Dofs::Yaw],
        "wire_count" | "wire_radius_m" | "wire_youngs_modulus_pa" => {
            &[Dofs::XPitch, Dofs::YRoll, Dofs::Yaw, Dofs::Z]
        }
        "roll_inertia_kg_m2" => &[Dofs::YRoll],
        "yaw_inertia_kg_m2" => &[Dofs::Yaw],
        "wire_half_separation_y_top_m" | "wire_half_separation_y_bottom_m" => {
            &[Dofs::YRoll, Dofs::Yaw]
        }
        _ => &[],
    };
    families.contains(&dofs)
}

/// "required for dofs "…", missing".
fn required(dofs: Dofs) -> String {
    format!("required for dofs \"{}\", missing", dofs.as_str())
}

/// The lower break-off's message: "… on every stage but the last, missing".
fn required_but_last(dofs: Dofs) -> String {
    format!(
        "required for dofs \"{}\" on every stage but the last, missing",
        dofs.as_str()
    )
}

/// `[A-Za-z][A-Za-z0-9_]*`.
pub(super) fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// `[A-Za-z][A-Za-z0-9_.]*` (pendulum coordinates are `<stage>.x`, `<stage>.pitch`).
fn is_coordinate_name(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
}

/// A number as error messages show it: plain for moderate magnitudes, else exponent form
/// (shortest round-trip digits either way).
pub(super) fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// [`quote`], followed by the length in characters, e.g. `"SUS_TRIPLE_LONG" (25 characters)`
/// (text cut by [`quote`] already ends with its length).
fn quote_with_length(s: &str) -> String {
    let count = s.chars().count();
    if count > crate::limits::MAX_ECHOED_CHARS {
        quote(s)
    } else {
        format!("{} ({count} characters)", quote(s))
    }
}

/// Names as a list in an error message: each as `limits::echo` shows it, comma-separated.
fn echo_list<'s>(names: impl Iterator<Item = &'s str>) -> String {
    names
        .map(crate::limits::echo)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A string as error messages show it: JSON-quoted, control characters escaped, at most
/// `limits::MAX_ECHOED_CHARS` characters (`limits::quote`).
fn quote(s: &str) -> String {
    crate::limits::quote(s)
}
