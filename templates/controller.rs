// {{ m.generated_by }}
// {{ m.regenerate }}
//
// Real-time modal damping controller of design {{ m.name }}: modal controllers on the
// delayed modal estimates, the drive matrix, and the estimator filter banks, every bank a
// cascade of second-order sections in the RCG biquad form (modalgen DESIGN.md section 2,
// foton-format.md section 2.3). A self-contained module for `#![no_std]` code: no std, no
// alloc, no unsafe, no dependencies. Use it with `mod {{ m.name }};`, `#[path]` or `include!`.
//
// Per sample, with eta the delayed modal estimates (the order of modalgen's reference model,
// simulate.rs; every sum starts from 0.0 and adds in table order), bit-identical to that
// model and to the emitted C:
//   1. f[i]    = sum of mode i's controller banks, fed with eta[i];
//   2. next[i] = sum of mode i's estimator banks fed with a sensor y[j];
//   3. u[l]    = sum over modes i of DRIVE[l][i] * f[i];
//   4. next[i] = next[i] + mode i's estimator banks fed with a drive u[l];
//   5. eta     = next (the one-sample delay), so u depends on y up to the previous sample.
// A bank computes v = x * gain, then for each of its sections, with state (w, u):
//   w' = v + a11*w + a12*u;  v = v + c1*w + c2*u;  u' = w + u.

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
}

impl Controller {
    /// A controller at rest (all state zero).
    #[must_use]
    pub const fn new() -> Self {
        Self {
            sections: [[0.0; 2]; N_SECTIONS],
            eta: [0.0; N_MODES],
        }
    }

    /// Back to rest (all state zero).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// One sample: sensors `y` (order `SENSORS`) -> actuator drives (order `ACTUATORS`).
    pub fn step(&mut self, y: &[f64; N_SENSORS]) -> [f64; N_ACTUATORS] {
        let mut f = [0.0; N_MODES];
        for bank in &BANKS[..END_CONTROLLER_BANKS] {
            f[bank.output] += run_bank(bank, &mut self.sections, self.eta[bank.input]);
        }
        let mut next = [0.0; N_MODES];
        for bank in &BANKS[END_CONTROLLER_BANKS..END_SENSOR_BANKS] {
            next[bank.output] += run_bank(bank, &mut self.sections, y[bank.input]);
        }
        let mut u = [0.0; N_ACTUATORS];
        for (u_l, row) in u.iter_mut().zip(&DRIVE) {
            let mut acc = 0.0;
            for (d, f_i) in row.iter().zip(&f) {
                acc += d * f_i;
            }
            *u_l = acc;
        }
        for bank in &BANKS[END_SENSOR_BANKS..] {
            next[bank.output] += run_bank(bank, &mut self.sections, u[bank.input]);
        }
        self.eta = next;
        u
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
