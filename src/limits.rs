//! The policy constants (requirements, analysis windows, defaults) and the documented
//! resource limits and input ranges, in one place (README "Resource limits"). Each limit is checked before any work starts, by the library (design
//! validation, `analysis::montecarlo::run*`, `analysis::sweep::parse_grid`/`run*`) and again
//! by the command line's argument parser, so that a value out of range is an error naming
//! the limit, never a panic, an allocation failure or a run that does not end.
//!
//! Costs quoted below were measured with the release build on this project's 2-core
//! development machine (`examples/analysis_timing.rs`, `examples/designs/triple_xp.json`).

use std::ops::RangeInclusive;

// ---------------------------------------------------------------------------------------
// Requirements and defaults: the policy every stage applies, defined once.
// ---------------------------------------------------------------------------------------

/// The settling requirement (paper §5.1): every mode and the target within 10 s of a unit
/// suspension-point impulse.
pub const SETTLING_REQUIREMENT_S: f64 = 10.0;
/// Settling window of every settling measurement: 100 s. A response still above
/// [`SETTLING_FRACTION`] of its peak at the end is "not settled"; a `tune.settling_s` beyond
/// the window could never be verified.
pub const SETTLING_WINDOW_S: f64 = 100.0;
/// Settling threshold: 10 % of the response's peak magnitude.
pub const SETTLING_FRACTION: f64 = 0.1;
/// The frequency of the paper's headline noise figure (§5.3, §6): 20 Hz.
pub const HEADLINE_FREQUENCY_HZ: f64 = 20.0;
/// Default Monte-Carlo spread p of U[1 − p, 1 + p]: ±5 %, the largest mismatch the paper's
/// authors expect of a suspension built to drawings (`tune.spread`, the sweep's trials).
pub const DEFAULT_SPREAD: f64 = 0.05;
/// Spreads of report.md's Monte-Carlo figures and of tune's before/after table.
pub const HEADLINE_SPREADS: [f64; 3] = [DEFAULT_SPREAD, 0.1, 0.2];
/// Trial count of report.md's Monte-Carlo figures at each spread.
pub const HEADLINE_TRIALS: usize = 500;
/// Seed of report.md's Monte-Carlo figures.
pub const HEADLINE_SEED: u64 = 1;

/// Default coefficient word length (`output.fixed_point.coefficient_bits`).
pub const DEFAULT_COEFFICIENT_BITS: u32 = 32;
/// Default tolerance of the step check (`output.fixed_point.step_tolerance`).
pub const DEFAULT_STEP_TOLERANCE: f64 = 1e-3;
/// Default step amplitude of the step check, as a fraction of full scale
/// (`output.fixed_point.step_fraction`).
pub const DEFAULT_STEP_FRACTION: f64 = 0.5;
/// Default full scale of every sensor and actuator signal, in the design's units (m, rad,
/// N, N·m): the interface signals are relative to it.
pub const DEFAULT_FULL_SCALE: f64 = 1.0;
/// Default engage ramp (`output.engage_ramp_s`): 0 s, the outputs switch at once (foton
/// switching type 21, as before the field existed).
pub const DEFAULT_ENGAGE_RAMP_S: f64 = 0.0;
/// The suspension-point impulse of the engage, saturation and trip simulations
/// (`analysis::engage`) is scaled so that the target's peak displacement over the first
/// 10 s, loop open, is this: 10 µm, the swing of a suspension after a local disturbance.
pub const ENGAGE_SWING_M: f64 = 1e-5;
/// Loop open (outputs off) before the engage, and length of the watchdog trip, in the
/// engage and trip simulations: 10 s.
pub const OUTPUTS_OFF_S: f64 = 10.0;
/// The saturation simulation clamps the drive for at least this long: 1 s.
pub const SATURATION_MIN_S: f64 = 1.0;

// ---------------------------------------------------------------------------------------
// Resource limits and input ranges.
// ---------------------------------------------------------------------------------------

/// A value a field or command-line option does not accept: what is allowed and what was
/// found (quoted and capped by the caller, see [`quote`]). Command-line value parsers return
/// it, so clap prints the same message the library would.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{allowed}, found {found}")]
pub struct ValueError {
    pub allowed: String,
    pub found: String,
}

/// Largest design file `design::load` reads: 4 MiB. The largest shipped design
/// (`designs/triple_xp_robust.json`) is 5 963 bytes; the largest plant the banks can hold
/// (10 coordinates, see [`MAX_COORDINATES`]) written out in full is ~6 KB, so 4 MiB leaves room
/// for noise tables of ~10⁵ points while bounding what a wrong argument (`/dev/urandom`, a
/// data file) can make modalgen read: at most this + 1 byte, then the file is refused.
pub const MAX_DESIGN_BYTES: u64 = 4 * 1024 * 1024;

/// Most plant coordinates (hence modes): 10, foton's [`MAX_SECTIONS_PER_BANK`]. Every estimator bank (one per mode and sensor or
/// actuator) realises the whole 2n-state modal estimator, so it needs n second-order sections,
/// and foton holds at most 10 sections per filter module (`output.sections_per_bank` ≤ 10). A
/// larger plant can never be written; it is refused at validation, before the eigen- and QZ
/// decompositions whose cost grows as n³ per bank (a 200×200 plant ran > 100 s before this).
pub const MAX_COORDINATES: usize = 10;

/// Foton's limit of second-order sections per filter module (`output.sections_per_bank`).
pub const MAX_SECTIONS_PER_BANK: usize = 10;

/// Highest `sample_rate_hz`: 1 MHz (front ends run at 2¹⁴–2¹⁶ Hz; the bound keeps the 100 s
/// settling simulations finite).
pub const MAX_SAMPLE_RATE_HZ: f64 = 1e6;

/// Longest `output.module_prefix`: 20 characters. Foton/RCG module names are limited to 39
/// characters and modalgen appends suffixes such as `_EST_MODE10_DRV_` plus a sensor name.
pub const MAX_MODULE_PREFIX_LEN: usize = 20;

/// Longest `control.modes[i].settling_exempt` reason, in characters: a reason a reviewer
/// reads in a table cell of report.md.
pub const MAX_SETTLING_EXEMPT_CHARS: usize = 300;

/// Longest design `name`: 20 characters. The name is the prefix of every C identifier of the
/// generated code: C99 guarantees only 31 significant characters for external identifiers
/// (§5.2.4.1), and the longest external one is `<name>_init_fixed`/`<name>_step_fixed` (11
/// more). The default `output.module_prefix` is the upper-cased name, which has the same
/// limit (foton module names are at most 39 characters with modalgen's suffixes). The name is
/// also the output directory's name, far below file-name limits (255 bytes).
pub const MAX_NAME_LEN: usize = 20;

/// Most Monte-Carlo trials of one run (`montecarlo --trials`, `analyze --trials`,
/// `sweep --trials` per point, `tune.screen_trials`/`confirm_trials`): 10⁶. A trial costs
/// ~1 ms (plant rebuild, ZOH, loop eigenvalues) and keeps ~300 bytes of results, so 10⁶
/// trials take ~10 min on 2 cores and ~300 MB; 10⁶ trials resolve an unstable fraction of
/// 10⁻⁵ (Wilson upper bound 3.8·10⁻⁶ at 0 unstable), far beyond any requirement.
pub const MAX_TRIALS: usize = 1_000_000;

/// Most points of one sweep grid axis (`A:B:N`, `N` ≤ 1000).
pub const MAX_GRID_POINTS: usize = 1000;

/// Most points of a whole sweep (R1 points × R2 points, or gains): 10 000. A sweep point
/// costs ~0.1 s (DARE, loop eigenvalues, settling) for an (R1, R2) point and ~0.5–1 s for a
/// gain point (full regeneration), before its Monte-Carlo trials: 10⁴ points are ~10 min to
/// ~1.5 h on 2 cores. A finer map than 100 × 100 is not readable anyway.
pub const MAX_SWEEP_POINTS: usize = 10_000;

/// Most Monte-Carlo trials of a whole sweep (points × `--trials`): 10⁶, as [`MAX_TRIALS`].
pub const MAX_SWEEP_TRIALS: usize = MAX_TRIALS;

/// Most worker threads (`montecarlo --threads`, `tune --threads`): 256, at least 1. More
/// threads than cores only add memory (each rayon worker reserves a stack); results do not
/// depend on the count.
pub const THREADS: RangeInclusive<usize> = 1..=256;

/// Longest user text echoed in an error message (a found value, a name, a key): 80
/// characters; longer text is cut and followed by "… (N characters)". See [`echo`].
pub const MAX_ECHOED_CHARS: usize = 80;

/// A numeric range of a design field, with its unit and why it is what it is; validation
/// refuses a value outside it naming the field, the range and the value. The ranges are
/// physically broad (they cover every suspension from a table-top prototype to a large test
/// mass) and keep the numbers far from the magnitudes where the eigen-, Riccati and
/// bilinear computations break down (a mass of 5e-324 made the symmetric eigensolver fail,
/// a measurement weight of 1e-300 the Riccati doubling, a `pole_q` of 1e-300 put a
/// controller pole at −∞). A value inside every range can still describe a plant that cannot
/// be controlled; the pipeline then says why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
    /// Unit as the message shows it after the range ("kg"), or "" for a number.
    pub unit: &'static str,
    /// Why, for the error message, e.g. "1 g to 10 t".
    pub why: &'static str,
}

impl Range {
    pub fn contains(&self, x: f64) -> bool {
        x >= self.min && x <= self.max
    }
}

/// `output.engage_ramp_s`: 0 (switch at once) to 100 s.
pub const ENGAGE_RAMP_S: Range = Range {
    min: 0.0,
    max: 100.0,
    unit: " s",
    why: "at most 100 s; 0 switches at once",
};

/// `stages[i].mass_kg`: 1 g to 10 t (aLIGO's heaviest stage is 40 kg).
pub const MASS_KG: Range = Range {
    min: 1e-3,
    max: 1e4,
    unit: " kg",
    why: "1 g to 10 t",
};

/// `stages[i].pitch_inertia_kg_m2`: 1 g at 1 mm (1e-9) to 10 t at 1 m (1e4).
pub const PITCH_INERTIA_KG_M2: Range = Range {
    min: 1e-9,
    max: 1e4,
    unit: " kg·m²",
    why: "1 g at 1 mm to 10 t at 1 m",
};

/// `stages[i].wire_length_m`: 1 nm to 100 m. The lower end is far below any real wire on
/// purpose: a vanishing wire is how a compound (rigid) pendulum is modelled, and the test of
/// that limit (tests/plant.rs) uses 1e-7 m, where the stiffness matrix is still well
/// conditioned enough for the eigensolver.
pub const WIRE_LENGTH_M: Range = Range {
    min: 1e-9,
    max: 1e2,
    unit: " m",
    why: "1 nm, a compound pendulum's vanishing wire, to 100 m",
};

/// Break-offs (`suspension_break_off_m`, `break_off_above_m`, `break_off_below_m`) and
/// `wire_half_separation_m` (≥ 0): within 10 m of the centre of mass (a tenth of the longest
/// wire); at 1e300 the pitch stiffness overflows.
pub const OFFSET_M: Range = Range {
    min: -10.0,
    max: 10.0,
    unit: " m",
    why: "within 10 m of the centre of mass",
};

/// `stages[i].wire_half_separation_m`: 0 (one wire plane) to 10 m, as [`OFFSET_M`].
pub const HALF_SEPARATION_M: Range = Range {
    min: 0.0,
    max: 10.0,
    unit: " m",
    why: "within 10 m of the centre of mass",
};

/// `stages[i].wire_radius_m`: 1 µm to 10 cm.
pub const WIRE_RADIUS_M: Range = Range {
    min: 1e-6,
    max: 0.1,
    unit: " m",
    why: "1 µm to 10 cm",
};

/// `stages[i].wire_youngs_modulus_pa`: 1 MPa (rubber) to 10 TPa (10× diamond).
pub const YOUNGS_MODULUS_PA: Range = Range {
    min: 1e6,
    max: 1e13,
    unit: " Pa",
    why: "1 MPa, rubber, to 10 TPa, ten times diamond",
};

/// `stages[i].blade_frequency_hz`: 0.1 Hz (a very soft blade; a stage with its blades
/// softer than that would sag metres) to 1 kHz (a blade this stiff is a rigid clamp next to
/// any wire).
pub const BLADE_FREQUENCY_HZ: Range = Range {
    min: 0.1,
    max: 1e3,
    unit: " Hz",
    why: "0.1 Hz, a blade sagging metres, to 1 kHz, a rigid clamp",
};

/// `stages[i].wire_poisson_ratio`: 0 to 0.49 (isotropic solids lie in (−1, 0.5); wire
/// materials in [0.15, 0.35]; at 0.5 the material is incompressible, and below 0 no wire
/// material is known).
pub const POISSON_RATIO: Range = Range {
    min: 0.0,
    max: 0.49,
    unit: "",
    why: "wire materials lie in [0.15, 0.35]",
};

/// Poisson ratio of a wire when `wire_poisson_ratio` is omitted: steel's (music wire 0.29,
/// rounded; fused silica is 0.17).
pub const DEFAULT_POISSON_RATIO: f64 = 0.3;

/// `plant.pendulum.gravity_m_s2`: 0.1 to 100 m/s² (a small asteroid to 10 g); gravity sets
/// the pendulum stiffness, so at 1e-300 every mode had ω² ≈ 0.
pub const GRAVITY_M_S2: Range = Range {
    min: 0.1,
    max: 100.0,
    unit: " m/s²",
    why: "0.01 g to 10 g",
};

/// `control.modes[i].pole_ratio` ρ: the controller pole ω_p = ρ ω_i from a hundredth to a
/// hundred times the mode frequency (the sample rate bounds it further).
pub const POLE_RATIO: Range = Range {
    min: 1e-2,
    max: 1e2,
    unit: "",
    why: "controller pole 0.01 to 100 times the mode frequency",
};

/// `control.modes[i].pole_q` Q_p: 0.01 to 100; at Q_p = 0.01 one real pole is already at
/// 100 ω_p (at 1e-300 it was at −∞).
pub const POLE_Q: Range = Range {
    min: 1e-2,
    max: 1e2,
    unit: "",
    why: "the controller's poles stay within a factor 100 of ω_p",
};

/// `estimator.state_weight[i]` (process-noise intensity per mode, relative to R1): 1e-6 to
/// 1e9, beyond `tune.bounds.state_weight`'s default (1e-3, 1e6); at 1e300 the Riccati
/// doubling's matrices overflow.
pub const STATE_WEIGHT: Range = Range {
    min: 1e-6,
    max: 1e9,
    unit: "",
    why: "the Riccati equation's weights must stay within ~1e15 of each other",
};

/// `estimator.measurement_weight` R1: 1e-9 to 1e3, beyond `tune.bounds.measurement_weight`'s
/// default (1e-4, 10); at 1e-300 the doubling step matrix I + G H was singular.
pub const MEASUREMENT_WEIGHT: Range = Range {
    min: 1e-9,
    max: 1e3,
    unit: "",
    why: "the Riccati equation's weights must stay within ~1e15 of each other",
};

/// `estimator.measurement_ratios[i]` (R2 and the other sensors' scale factors): 1e-6 to 1e9,
/// beyond `tune.bounds.measurement_ratio`'s default (1, 1e5).
pub const MEASUREMENT_RATIO: Range = Range {
    min: 1e-6,
    max: 1e9,
    unit: "",
    why: "the Riccati equation's weights must stay within ~1e15 of each other",
};

/// Text from the user as an error message shows it: control characters (C0, DEL, C1) and
/// the Unicode bidirectional-control characters escaped as in JSON (`\n`, `\u0000`, never
/// printed raw), and
/// at most [`MAX_ECHOED_CHARS`] characters followed by "… (N characters)" when longer.
pub fn echo(text: &str) -> String {
    let count = text.chars().count();
    let mut out = String::new();
    for c in text.chars().take(MAX_ECHOED_CHARS) {
        push_escaped(&mut out, c, false);
    }
    if count > MAX_ECHOED_CHARS {
        out.push_str(&format!("… ({count} characters)"));
    }
    out
}

/// `text` with control and bidirectional-control characters escaped as [`echo`] does, not
/// shortened (for messages whose length the program bounds).
pub fn escape(text: &str) -> String {
    let mut out = String::new();
    for c in text.chars() {
        push_escaped(&mut out, c, false);
    }
    out
}

/// [`echo`] in double quotes, with `"` and `\` escaped as in JSON.
pub fn quote(text: &str) -> String {
    let count = text.chars().count();
    let mut out = String::from("\"");
    for c in text.chars().take(MAX_ECHOED_CHARS) {
        push_escaped(&mut out, c, true);
    }
    out.push('"');
    if count > MAX_ECHOED_CHARS {
        out.push_str(&format!("… ({count} characters)"));
    }
    out
}

fn push_escaped(out: &mut String, c: char, quoted: bool) {
    match c {
        '"' if quoted => out.push_str("\\\""),
        '\\' if quoted => out.push_str("\\\\"),
        '\n' => out.push_str("\\n"),
        '\r' => out.push_str("\\r"),
        '\t' => out.push_str("\\t"),
        '\u{8}' => out.push_str("\\b"),
        '\u{c}' => out.push_str("\\f"),
        // Every such character is in the Basic Multilingual Plane: four hex digits suffice.
        c if c.is_control() || is_bidi_control(c) => {
            out.push_str(&format!("\\u{:04x}", u32::from(c)));
        }
        c => out.push(c),
    }
}

/// Characters that reorder the text around them on a terminal (Trojan Source).
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}' | '\u{200E}' | '\u{200F}')
}
