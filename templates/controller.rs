// {{ m.generated_by_hash_below }}
// {{ m.regenerate }}
//
// Real-time modal damping controller of design {{ m.name }}: modal controllers on the
// delayed modal estimates, the drive matrix, and the estimator filter banks, every bank a
// cascade of second-order sections in the RCG biquad form (modalgen's docs/conventions.md;
// wiring and order of operations: docs/wiring.md). A self-contained module for `#![no_std]`
// code: no std, no alloc, no unsafe, no dependencies. Use it with `mod {{ m.name }};` or
// `#[path = "…/{{ m.name }}.rs"] mod {{ m.name }};` (not `include!`: the file starts with an
// inner attribute). A front end uses a part of the API (the float or the fixed-point
// controller, not every constant), so the module allows dead code: the rest raises no
// warnings.
//
// Per sample, in two phases: `output(&y)` computes the drives from the delayed estimates
// (u depends on y only up to the previous sample), clamped to `ACTUATOR_LIMITS` where the
// design has them and scaled by the engage gain; then, once the drive has gone out,
// `update(&u_applied)` feeds the estimator with this sample's sensors and the drive really
// applied (after any limiter, output switch or watchdog downstream; pass u back when nothing
// intervened). `step(&y)` is both with u_applied = u.
//
// Engage: `new()` is engaged (gain 1); `disengage()` ramps the gain linearly to 0 and
// `engage()` back to 1, over `ENGAGE_RAMP_SAMPLES` samples (at once when 0). While
// disengaged keep calling both phases: fed the applied drive (0), the estimator is a plain
// observer and stays stable, so the controller is ready when it is engaged again
// (docs/wiring.md, "The controller on its own").
//
// The controller on its own (loop open):
{%- for line in m.open_loop %}
// {{ line }}
{%- endfor %}
//
// Per sample, with eta the delayed modal estimates (the order of modalgen's reference model,
// simulate.rs; every sum starts from 0.0 and adds in table order), bit-identical to that
// model and to the emitted C:
//   1. f[i]    = sum of mode i's controller banks, fed with eta[i];
//   2. next[i] = sum of mode i's estimator banks fed with a sensor y[j] (stored);
//   3. u[l]    = sum over modes i of DRIVE[l][i] * f[i], clamped to the actuator limits
//               (when the design has them), times the engage gain c / N: this is `output`
//               (which runs 1 and 3 and stores y);
//   4. next[i] = next[i] + mode i's estimator banks fed with the applied drive u_applied[l];
//   5. eta     = next (the one-sample delay): `update` runs 2, 4 and 5.
// The engage counter c moves one step towards N = max(ramp samples, 1) (engaged) or 0
// (disengaged) before each output; the gain c / N is exactly 1 when engaged, so then `step`
// gives the same bits as without the gain.
// A bank computes v = x * gain, then for each of its sections, with state (w, u):
//   w' = v + a11*w + a12*u;  v = v + c1*w + c2*u;  u' = w + u.

#![allow(dead_code)]

/// Version of modalgen that generated this module.
pub const GENERATOR_VERSION: &str = "{{ m.version }}";
/// Name of the design this controller was generated from.
pub const DESIGN_NAME: &str = "{{ m.name }}";
/// SHA-256 of the design file's bytes.
pub const DESIGN_SHA256: &str = "{{ m.sha256 }}";

/// Sample rate the coefficients were designed for (Hz).
pub const SAMPLE_RATE_HZ: f64 = {{ m.sample_rate_hz }};

/// Number of sensors (length of `y`).
pub const N_SENSORS: usize = {{ m.sensors.len() }};
/// Number of actuators (length of `u`).
pub const N_ACTUATORS: usize = {{ m.actuators.len() }};
/// Number of modes (modal controllers and estimates).
pub const N_MODES: usize = {{ m.mode_count }};
/// Number of filter banks the controller runs.
pub const N_BANKS: usize = {{ m.bank_count }};
/// Number of second-order sections, all banks together.
pub const N_SECTIONS: usize = {{ m.section_count }};
/// Engage ramp length in samples (0: the gain switches at once).
pub const ENGAGE_RAMP_SAMPLES: u32 = {{ m.engage_ramp_samples }};
/// The engage counter's full value max(ramp samples, 1); the gain is count / this.
const ENGAGE_STEPS: u32 = {{ m.engage_steps }};
{%- if let Some(lims) = m.actuator_limits %}
/// The drives are clamped to |u[l]| <= these (design units, order `ACTUATORS`).
#[allow(
    clippy::approx_constant,
    clippy::unreadable_literal,
    reason = "generated round-trip values"
)]
pub const ACTUATOR_LIMITS: [f64; N_ACTUATORS] = [{{ lims }}];
{%- endif %}

/// Sensor names in the order of `y`.
pub const SENSORS: [&str; N_SENSORS] = [{% for c in m.sensors %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %}];
/// Actuator names in the order of `u`.
pub const ACTUATORS: [&str; N_ACTUATORS] = [{% for c in m.actuators %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %}];
{% for c in m.sensors %}/// Index of sensor `{{ c.name }}` in `y`.
pub const SENSOR_{{ c.upper }}: usize = {{ c.index }};
{% endfor %}{% for c in m.actuators %}/// Index of actuator `{{ c.name }}` in `u`.
pub const ACTUATOR_{{ c.upper }}: usize = {{ c.index }};
{% endfor %}
/// One filter bank: its gain, its sections in `SECTIONS`, its input and output index.
struct Bank {
    gain: f64,
    first: usize,
    count: usize,
    input: usize,
    output: usize,
}

// Table order: banks ..END_CONTROLLER_BANKS are the modal controllers (input: eta index,
// output: f index); then, up to END_SENSOR_BANKS, the estimator banks fed with a sensor
// (input: y index); then those fed with a drive (input: u index). Estimator outputs are mode
// indices.
const END_CONTROLLER_BANKS: usize = {{ m.controller_banks_end }};
const END_SENSOR_BANKS: usize = {{ m.sensor_banks_end }};

#[allow(
    clippy::approx_constant,
    clippy::unreadable_literal,
    reason = "generated round-trip coefficients: a value near pi is not meant as pi, and \
              digit separators would not make them readable"
)]
const BANKS: [Bank; N_BANKS] = [
{% for b in m.banks %}    // {{ b.comment }}
    Bank { gain: {{ b.gain }}, first: {{ b.first }}, count: {{ b.count }}, input: {{ b.input }}, output: {{ b.output }} },
{% endfor %}];

// Every section as RCG biquad constants [a11, a12, c1, c2], computed by modalgen from the
// foton coefficients in the comments and printed so that they read back exactly: nothing is
// converted at run time. RCG's a11 = -a1 - 1, a12 = -a2 - a1 - 1, c1 = b1 - a1,
// c2 = b2 - a2 + b1 - a1, grouped as a12 = -D1, c2 = N1 - D1 with D1 = (1 + a1) + a2 and
// N1 = (1 + b1) + b2 (exact sums near z = 1), so that each constant is rounded once.
#[allow(
    clippy::approx_constant,
    clippy::unreadable_literal,
    reason = "generated round-trip coefficients: a value near pi is not meant as pi, and \
              digit separators would not make them readable"
)]
const SECTIONS: [[f64; 4]; N_SECTIONS] = [
{% for s in m.sections %}    // {{ s.comment }}
    [{{ s.values }}],
{% endfor %}];

// u = DRIVE * f (actuators x modes), sign included.
#[allow(
    clippy::approx_constant,
    clippy::unreadable_literal,
    reason = "generated round-trip coefficients: a value near pi is not meant as pi, and \
              digit separators would not make them readable"
)]
const DRIVE: [[f64; N_MODES]; N_ACTUATORS] = [
{% for r in m.drive %}    // {{ r.comment }}
    [{{ r.values }}],
{% endfor %}];

/// The controller's state. The coefficients are constants, so several controllers can run
/// independently.
#[derive(Clone, Debug)]
pub struct Controller {
    /// `[w, u]` of every second-order section, bank after bank.
    sections: [[f64; 2]; N_SECTIONS],
    /// The delayed modal estimates: `eta[i]` is mode i+1's estimate for this sample.
    eta: [f64; N_MODES],
    /// The sensors of this sample, stored by `output` for `update`.
    y: [f64; N_SENSORS],
    /// Engage counter c (the gain is c / `ENGAGE_STEPS`) and its direction.
    engage_count: u32,
    engaged: bool,
}

impl Controller {
    /// A controller at rest (all state zero), engaged (gain 1).
    #[must_use]
    pub const fn new() -> Self {
        Self {
            sections: [[0.0; 2]; N_SECTIONS],
            eta: [0.0; N_MODES],
            y: [0.0; N_SENSORS],
            engage_count: ENGAGE_STEPS,
            engaged: true,
        }
    }

    /// Back to rest (all state zero), engaged (gain 1).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Ramp the engage gain towards 1 (from where it is).
    pub fn engage(&mut self) {
        self.engaged = true;
    }

    /// Ramp the engage gain towards 0 (from where it is).
    pub fn disengage(&mut self) {
        self.engaged = false;
    }

    /// The engage gain the last `output` applied (1 after `new`).
    #[must_use]
    pub fn engage_gain(&self) -> f64 {
        f64::from(self.engage_count) / f64::from(ENGAGE_STEPS)
    }

    /// One sample: sensors `y` (order `SENSORS`) -> actuator drives (order `ACTUATORS`):
    /// `output`, then `update` with the same drive.
    pub fn step(&mut self, y: &[f64; N_SENSORS]) -> [f64; N_ACTUATORS] {
        let u = self.output(y);
        self.update(&u);
        u
    }

    /// First phase: the drives from the delayed estimates, clamped and scaled by the engage
    /// gain; stores `y` for `update`.
    pub fn output(&mut self, y: &[f64; N_SENSORS]) -> [f64; N_ACTUATORS] {
        self.y = *y;
        let mut f = [0.0; N_MODES];
        for bank in &BANKS[..END_CONTROLLER_BANKS] {
            f[bank.output] += run_bank(bank, &mut self.sections, self.eta[bank.input]);
        }
        let mut u = [0.0; N_ACTUATORS];
        for (u_l, row) in u.iter_mut().zip(&DRIVE) {
            let mut acc = 0.0;
            for (d, f_i) in row.iter().zip(&f) {
                acc += d * f_i;
            }
            *u_l = acc;
        }
{%- if m.actuator_limits.is_some() %}
        for (u_l, &lim) in u.iter_mut().zip(&ACTUATOR_LIMITS) {
            if *u_l > lim {
                *u_l = lim;
            } else if *u_l < -lim {
                *u_l = -lim;
            }
        }
{%- endif %}
        if self.engaged {
            if self.engage_count < ENGAGE_STEPS {
                self.engage_count += 1;
            }
        } else if self.engage_count > 0 {
            self.engage_count -= 1;
        }
        let gain = self.engage_gain();
        for u_l in &mut u {
            *u_l *= gain;
        }
        u
    }

    /// Second phase: the estimator fed with this sample's sensors and the drive really
    /// applied (`u_applied`, order `ACTUATORS`), then the one-sample delay.
    pub fn update(&mut self, u_applied: &[f64; N_ACTUATORS]) {
        let mut next = [0.0; N_MODES];
        for bank in &BANKS[END_CONTROLLER_BANKS..END_SENSOR_BANKS] {
            next[bank.output] += run_bank(bank, &mut self.sections, self.y[bank.input]);
        }
        for bank in &BANKS[END_SENSOR_BANKS..] {
            next[bank.output] += run_bank(bank, &mut self.sections, u_applied[bank.input]);
        }
        self.eta = next;
    }
}

impl Default for Controller {
    fn default() -> Self {
        Self::new()
    }
}

/// One sample of `bank` on input `x`; advances the bank's sections.
fn run_bank(bank: &Bank, sections: &mut [[f64; 2]; N_SECTIONS], x: f64) -> f64 {
    let range = bank.first..bank.first + bank.count;
    let mut v = x * bank.gain;
    for (s, c) in sections[range.clone()].iter_mut().zip(&SECTIONS[range]) {
        let [w, u] = *s;
        let new_w = v + c[0] * w + c[1] * u;
        v = v + c[2] * w + c[3] * u;
        *s = [new_w, w + u];
    }
    v
}
{% if let Some(fx) = m.fixed %}
// ---------------------------------------------------------------------------------------
// Fixed-point controller ({{ fx.coefficient_bits }}-bit coefficients), integer only, bit-identical to
// modalgen's model (fixed.rs, FixedController) and to `{{ m.name }}_step_fixed` in the C.
// Every quantity is an integer n standing for n * 2^E. A term (m, r) applied to a node
// value x gives round(m * x * 2^-r) in i128, rounded half away from zero; every store
// saturates (never wraps) and counts in `saturations()`. Per section, state (w, u), input v
// (offset biquad form):
//   w' = v + w + alpha*w + beta*u;  y = v + gamma*w + beta*u + nu*u;  u' = w + u
// with alpha = -(2 + a1), beta = -(1 + a1 + a2), gamma = b1 - a1, nu = 1 + b1 + b2.

/// Coefficient word length of the fixed-point tables.
pub const FIXED_COEFFICIENT_BITS: u32 = {{ fx.coefficient_bits }};
/// Sensor counts: value = count * 2^E with these exponents (design units).
pub const FIXED_SENSOR_EXPONENTS: [i32; N_SENSORS] = [{{ fx.sensor_exp }}];
/// Sensor full scale in counts (inputs are clamped to it).
#[allow(clippy::unreadable_literal, reason = "generated integer tables")]
pub const FIXED_SENSOR_LIMITS: [i32; N_SENSORS] = [{{ fx.sensor_limit }}];
/// Drive counts: value = count * 2^E with these exponents (design units).
pub const FIXED_ACTUATOR_EXPONENTS: [i32; N_ACTUATORS] = [{{ fx.actuator_exp }}];
/// Drive full scale in counts (the drives saturate there).
#[allow(clippy::unreadable_literal, reason = "generated integer tables")]
pub const FIXED_ACTUATOR_LIMITS: [i32; N_ACTUATORS] = [{{ fx.actuator_limit }}];
/// Exponents of the modal estimates.
pub const FIXED_ETA_EXPONENTS: [i32; N_MODES] = [{{ fx.eta_exp }}];
/// Exponents of the modal forces.
pub const FIXED_FORCE_EXPONENTS: [i32; N_MODES] = [{{ fx.force_exp }}];

/// `round(m * x * 2^-r)`.
#[derive(Clone, Copy)]
struct Term {
    m: i32,
    r: i32,
}

/// A fixed-point bank: gain term, input limit, output shift, shift to the destination,
/// sections, input, output.
struct FixedBank {
    gain: Term,
    input_limit: i32,
    out_r: i32,
    dest_r: i32,
    first: usize,
    count: usize,
    input: usize,
    output: usize,
}

const fn t(m: i32, r: i32) -> Term {
    Term { m, r }
}

#[allow(clippy::unreadable_literal, reason = "generated integer tables")]
const FIXED_BANKS: [FixedBank; N_BANKS] = [
{% for b in fx.banks %}    // {{ b.comment }}
    FixedBank { gain: t({{ b.gain_m }}, {{ b.gain_r }}), input_limit: {{ b.input_limit }}, out_r: {{ b.out_r }}, dest_r: {{ b.dest_r }}, first: {{ b.first }}, count: {{ b.count }}, input: {{ b.input }}, output: {{ b.output }} },
{% endfor %}];

// Per section: v->w, alpha, beta->w, v->y, gamma, beta->y, nu.
#[allow(clippy::unreadable_literal, reason = "generated integer tables")]
const FIXED_SECTIONS: [[Term; 7]; N_SECTIONS] = [
{% for s in fx.sections %}    // {{ s.comment }}
    [{{ s.values }}],
{% endfor %}];

// u = drive * f: f[i] -> u[l] terms.
#[allow(clippy::unreadable_literal, reason = "generated integer tables")]
const FIXED_DRIVE: [[Term; N_MODES]; N_ACTUATORS] = [
{% for r in fx.drive %}    // {{ r.comment }}
    [{{ r.values }}],
{% endfor %}];

/// `round(x * 2^-r)`, half away from zero; `r <= 0`: exact left shift saturating at
/// `±i128::MAX`; `r >= 127`: 0.
fn round_shift(x: i128, r: i32) -> i128 {
    if r <= -127 {
        return x.signum() * i128::MAX;
    }
    if r <= 0 {
        let k = r.unsigned_abs();
        let lim = i128::MAX >> k;
        return if x > lim {
            i128::MAX
        } else if x < -lim {
            -i128::MAX
        } else {
            x * (1i128 << k)
        };
    }
    if r >= 127 {
        return 0;
    }
    let k = r.unsigned_abs();
    let half = 1i128 << (k - 1);
    if x >= 0 { (x + half) >> k } else { -((half - x) >> k) }
}

fn apply(t: Term, x: i64) -> i128 {
    round_shift(i128::from(t.m) * i128::from(x), t.r)
}

fn sat64(x: i128, sat: &mut u64) -> i64 {
    if let Ok(v) = i64::try_from(x) {
        v
    } else {
        *sat = sat.saturating_add(1);
        if x > 0 { i64::MAX } else { i64::MIN }
    }
}

fn sat_to(x: i128, limit: i32, sat: &mut u64) -> i32 {
    let l = i128::from(limit);
    if x > l {
        *sat = sat.saturating_add(1);
        limit
    } else if x < -l {
        *sat = sat.saturating_add(1);
        -limit
    } else {
        // |x| <= limit: always Ok.
        i32::try_from(x).unwrap_or(limit)
    }
}

/// The fixed-point controller's state (same tables for every instance).
#[derive(Clone, Debug)]
pub struct ControllerFixed {
    /// `[w, u]` of every second-order section.
    sections: [[i64; 2]; N_SECTIONS],
    /// The delayed modal estimates (counts).
    eta: [i32; N_MODES],
    saturations: u64,
    /// The clamped sensor counts of this sample, stored by `output` for `update`.
    y: [i32; N_SENSORS],
    /// Engage counter and direction, as in `Controller`.
    engage_count: u32,
    engaged: bool,
}

impl ControllerFixed {
    /// A controller at rest, engaged (gain 1).
    #[must_use]
    pub const fn new() -> Self {
        Self {
            sections: [[0; 2]; N_SECTIONS],
            eta: [0; N_MODES],
            saturations: 0,
            y: [0; N_SENSORS],
            engage_count: ENGAGE_STEPS,
            engaged: true,
        }
    }

    /// Back to rest (state and saturation counter zero), engaged.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Saturated stores since the last reset (non-zero: something was clipped).
    #[must_use]
    pub const fn saturations(&self) -> u64 {
        self.saturations
    }

    /// Ramp the engage gain towards 1 (from where it is).
    pub fn engage(&mut self) {
        self.engaged = true;
    }

    /// Ramp the engage gain towards 0 (from where it is).
    pub fn disengage(&mut self) {
        self.engaged = false;
    }

    /// One sample: sensor counts -> drive counts (integer only): `output`, then `update`
    /// with the same drive.
    pub fn step(&mut self, y: &[i32; N_SENSORS]) -> [i32; N_ACTUATORS] {
        let u = self.output(y);
        self.update(&u);
        u
    }

    /// First phase: sensor counts -> drive counts, saturated at the limits, engage gain
    /// applied; stores the clamped sensors for `update`.
    pub fn output(&mut self, y: &[i32; N_SENSORS]) -> [i32; N_ACTUATORS] {
        let sat = &mut self.saturations;
        for ((c, &v), &lim) in self.y.iter_mut().zip(y).zip(&FIXED_SENSOR_LIMITS) {
            *c = sat_to(i128::from(v), lim, sat);
        }
        let mut acc = [0i128; N_MODES];
        for bank in &FIXED_BANKS[..END_CONTROLLER_BANKS] {
            let o = run_bank_fixed(bank, &mut self.sections, self.eta[bank.input], sat);
            acc[bank.output] = acc[bank.output].saturating_add(o);
        }
        let mut f = [0i32; N_MODES];
        for (f_i, &a) in f.iter_mut().zip(&acc) {
            *f_i = sat_to(a, i32::MAX, sat);
        }
        let mut u = [0i32; N_ACTUATORS];
        for ((u_l, row), &lim) in u.iter_mut().zip(&FIXED_DRIVE).zip(&FIXED_ACTUATOR_LIMITS) {
            let mut sum = 0i128;
            for (&term, &f_i) in row.iter().zip(&f) {
                sum = sum.saturating_add(apply(term, i64::from(f_i)));
            }
            *u_l = sat_to(sum, lim, sat);
        }
        if self.engaged {
            if self.engage_count < ENGAGE_STEPS {
                self.engage_count += 1;
            }
        } else if self.engage_count > 0 {
            self.engage_count -= 1;
        }
        for u_l in &mut u {
            *u_l = engage_scaled(*u_l, self.engage_count, ENGAGE_STEPS);
        }
        u
    }

    /// Second phase: the estimator fed with this sample's sensors and the drive counts
    /// really applied, then the one-sample delay.
    pub fn update(&mut self, u_applied: &[i32; N_ACTUATORS]) {
        let sat = &mut self.saturations;
        let mut next = [0i128; N_MODES];
        for bank in &FIXED_BANKS[END_CONTROLLER_BANKS..END_SENSOR_BANKS] {
            let o = run_bank_fixed(bank, &mut self.sections, self.y[bank.input], sat);
            next[bank.output] = next[bank.output].saturating_add(o);
        }
        for bank in &FIXED_BANKS[END_SENSOR_BANKS..] {
            let o = run_bank_fixed(bank, &mut self.sections, u_applied[bank.input], sat);
            next[bank.output] = next[bank.output].saturating_add(o);
        }
        for (e, &n) in self.eta.iter_mut().zip(&next) {
            *e = sat_to(n, i32::MAX, sat);
        }
    }
}

/// `round(u * c / n)`, half away from zero, exact in i128; `u` itself when `c >= n`.
fn engage_scaled(u: i32, c: u32, n: u32) -> i32 {
    if c >= n {
        return u;
    }
    let mag = i128::from(u).abs();
    let q = (2 * mag * i128::from(c) + i128::from(n)) / (2 * i128::from(n));
    // q <= |u| because c < n.
    i32::try_from(if u < 0 { -q } else { q }).unwrap_or(0)
}

impl Default for ControllerFixed {
    fn default() -> Self {
        Self::new()
    }
}

/// One sample of a fixed-point bank; returns its output shifted to the destination.
fn run_bank_fixed(
    bank: &FixedBank,
    sections: &mut [[i64; 2]; N_SECTIONS],
    input: i32,
    sat: &mut u64,
) -> i128 {
    let range = bank.first..bank.first + bank.count;
    let clamped = sat_to(i128::from(input), bank.input_limit, sat);
    let mut node = sat64(apply(bank.gain, i64::from(clamped)), sat);
    for (state, terms) in sections[range.clone()].iter_mut().zip(&FIXED_SECTIONS[range]) {
        let [w, u] = *state;
        let new_w = apply(terms[0], node)
            .saturating_add(i128::from(w))
            .saturating_add(apply(terms[1], w))
            .saturating_add(apply(terms[2], u));
        let out = apply(terms[3], node)
            .saturating_add(apply(terms[4], w))
            .saturating_add(apply(terms[5], u))
            .saturating_add(apply(terms[6], u));
        *state = [sat64(new_w, sat), sat64(i128::from(w) + i128::from(u), sat)];
        node = sat64(out, sat);
    }
    let out = sat_to(round_shift(i128::from(node), bank.out_r), i32::MAX, sat);
    round_shift(i128::from(out), bank.dest_r)
}
{% endif %}
