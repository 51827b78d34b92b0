//! Reference simulation of the assembled real-time controller (docs/wiring.md#per-sample),
//! in f64, with exactly the operations, in exactly the order, of the emitted C and Rust
//! (`emit::c`, `emit::rust`), so that the three give bit-identical outputs.
//!
//! # The computation, per sample k
//!
//! Every bank runs its cascade in the RCG biquad form
//! (docs/conventions.md#the-biquad-form-the-real-time-code-runs): `v = x · gain`, then, per
//! section in cascade order with state (w, u): `w' = (v + a11·w) + a12·u`,
//! `v ← (v + c1·w) + c2·u`, `u' = w + u`; the bank's output is the last `v`. The constants
//! `a11 = −a1 − 1`, `a12 = −a2 − a1 − 1`, `c1 = b1 − a1`, `c2 = b2 − a2 + b1 − a1` are
//! computed once, here ([`Biquad::from_sos`], grouped so that each is rounded once), and
//! the emitters print the resulting doubles as literals that read back exactly, so nothing
//! is converted at run time.
//!
//! Then, with η̂ the delayed modal estimates (zero after reset):
//! 1. `f_i = 0`; for each modal_controller bank b, in [`Layout::banks`] order:
//!    `f[out_b] = f[out_b] + bank_b(η̂[in_b])`.
//! 2. `e_i = 0`; for each estimator_sensor bank: `e[out_b] = e[out_b] + bank_b(y[in_b])`.
//! 3. For each actuator l: `acc = 0`, then for each mode i in order `acc = acc + D[l][i]·f[i]`;
//!    `u[l] = acc` (D = the drive matrix, sign included); then the clamp
//!    `u[l] = min(max(u[l], −L_l), L_l)` when the design has `output.actuator_limits`; then
//!    the engage gain: the engage counter c moves one step towards its target (n when
//!    engaged, 0 when disengaged; n = max(ramp samples, 1)) and `u[l] = u[l] · (c / n)`, the
//!    quotient computed in f64 every sample (exactly 1.0 when engaged, so then u is unchanged
//!    bit for bit). This is `output(y)`.
//! 4. `update(u_applied)`: for each estimator_drive bank
//!    `e[out_b] = e[out_b] + bank_b(u_applied[in_b])`, with u_applied the drive that really
//!    reached the actuators (the caller passes u back when nothing else intervened).
//! 5. `η̂ = e` (the one-sample delay).
//!
//! `step(y)` is `output(y)` then `update(u)`. The sensor banks of step 2 run in `update`, on
//! the y stored by `output`: they are independent of u and of the controller banks, so
//! where they run changes no result; `output` reads all of `y` before it writes `u` (in C a
//! caller may pass the same array for both). Feeding the drive banks the applied drive is
//! what keeps the controller stable while its loop is open: with u_applied = 0 the estimator
//! banks are the plain observer `x̂' = (A − LC) x̂ + L y` and the controller banks are driven
//! by its stable estimates (docs/wiring.md, "The controller on its own"). Every sum starts from `0.0` and adds left to right; there is no fused
//! multiply-add (Rust never contracts; the C must be compiled with `-ffp-contract=off`,
//! GCC's default in ISO C mode). Classic banks (role `classic`) are not part of this
//! controller: they are the separate baseline that runs in the foton filter file.

use std::ops::Range;

use crate::banks::{Bank, Role};
use crate::realise::Controller;
use crate::sos::{Biquad, Sos};

/// One bank as the real-time code runs it.
#[derive(Clone, Debug)]
pub struct LayoutBank {
    pub name: String,
    pub role: Role,
    /// Index into η̂ (controllers), y (estimator_sensor) or u (estimator_drive).
    pub input: usize,
    /// Index into f (controllers) or the next η̂ (estimator banks).
    pub output: usize,
    pub gain: f64,
    /// The bank's sections in [`Layout::biquads`] (and its state slots).
    pub sections: Range<usize>,
    /// The sections as stored in coefficients.json, for the emitters' comments.
    pub sos: Vec<Sos>,
    /// Where the bank's signals come from and go, for comments: `mode1 -> mode1_force`.
    pub signals: String,
}

/// The coefficient tables of the real-time controller, in execution order: what the
/// emitters print and what [`RtController`] runs. Configuration only; the state is in
/// [`RtController`].
#[derive(Clone, Debug)]
pub struct Layout {
    pub sample_rate_hz: f64,
    pub sensor_count: usize,
    pub actuator_count: usize,
    pub mode_count: usize,
    /// Modal controllers, then estimator_sensor banks, then estimator_drive banks, each
    /// group in the order of `Controller::banks`. Classic banks are left out.
    pub banks: Vec<LayoutBank>,
    /// Index ranges of the three groups in `banks`.
    pub controller_banks: Range<usize>,
    pub sensor_banks: Range<usize>,
    pub drive_banks: Range<usize>,
    /// Every section of every bank, bank after bank.
    pub biquads: Vec<Biquad>,
    /// `u = drive · f`, row-major (actuators × modes), sign included.
    pub drive: Vec<Vec<f64>>,
    /// Per actuator, the clamp |u_l| ≤ L_l after the drive matrix; `None`: no clamp.
    pub actuator_limits: Option<Vec<f64>>,
    /// Engage ramp length in samples (0: at once).
    pub engage_ramp_samples: u32,
}

impl Layout {
    /// # Panics
    /// If a bank's input or output index is out of range for its role (the pipeline builds
    /// consistent banks; this guards the emitted code against reading out of bounds).
    pub fn new(c: &Controller) -> Layout {
        let mut banks = Vec::new();
        let mut biquads = Vec::new();
        let mut group = |role: Role, inputs: usize, outputs: usize| {
            let start = banks.len();
            for b in c.banks.iter().filter(|b| b.role == role) {
                assert!(
                    b.input_index < inputs && b.output_index < outputs,
                    "bank {}: input {} / output {} out of range",
                    b.name,
                    b.input_index,
                    b.output_index
                );
                let first = biquads.len();
                biquads.extend(b.cascade.sections.iter().map(Biquad::from_sos));
                banks.push(layout_bank(b, first..biquads.len()));
            }
            start..banks.len()
        };
        let (ny, nu, nm) = (c.sensor_count, c.actuator_count, c.mode_count);
        let controller_banks = group(Role::ModalController, nm, nm);
        let sensor_banks = group(Role::EstimatorSensor, ny, nm);
        let drive_banks = group(Role::EstimatorDrive, nu, nm);
        Layout {
            sample_rate_hz: c.sample_rate_hz,
            sensor_count: ny,
            actuator_count: nu,
            mode_count: nm,
            banks,
            controller_banks,
            sensor_banks,
            drive_banks,
            biquads,
            drive: c
                .drive
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
            actuator_limits: c.actuator_limits.clone(),
            engage_ramp_samples: c.engage_ramp_samples,
        }
    }

    /// The engage counter's full value n = max(ramp samples, 1): the gain is c / n.
    pub fn engage_steps(&self) -> u32 {
        self.engage_ramp_samples.max(1)
    }

    pub fn section_count(&self) -> usize {
        self.biquads.len()
    }
}

fn layout_bank(b: &Bank, sections: Range<usize>) -> LayoutBank {
    LayoutBank {
        name: b.name.clone(),
        role: b.role,
        input: b.input_index,
        output: b.output_index,
        gain: b.cascade.gain,
        sections,
        sos: b.cascade.sections.clone(),
        signals: format!("{} -> {}", b.input, b.output),
    }
}

/// The real-time controller, simulated: [`Layout`] plus state. Allocation-free per step
/// through [`RtController::step_into`].
#[derive(Clone, Debug)]
pub struct RtController {
    layout: Layout,
    /// `[w, u]` of every section, in [`Layout::biquads`] order.
    sections: Vec<[f64; 2]>,
    /// The delayed modal estimates η̂[k].
    eta: Vec<f64>,
    /// The sensors of this sample, stored by `output` for `update`.
    y: Vec<f64>,
    /// The engage counter c (gain c / n) and whether it moves towards n (engaged) or 0.
    engage_count: u32,
    engaged: bool,
    /// Scratch: modal forces and the next estimates.
    f: Vec<f64>,
    eta_next: Vec<f64>,
}

impl RtController {
    pub fn new(c: &Controller) -> RtController {
        RtController::from_layout(Layout::new(c))
    }

    /// At rest and engaged (gain 1), as after the emitted `init`.
    pub fn from_layout(layout: Layout) -> RtController {
        let n = layout.mode_count;
        RtController {
            sections: vec![[0.0; 2]; layout.section_count()],
            eta: vec![0.0; n],
            y: vec![0.0; layout.sensor_count],
            engage_count: layout.engage_steps(),
            engaged: true,
            f: vec![0.0; n],
            eta_next: vec![0.0; n],
            layout,
        }
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// All state to zero, engaged at gain 1 (the emitted `init` / `reset`).
    pub fn reset(&mut self) {
        self.sections.fill([0.0; 2]);
        self.eta.fill(0.0);
        self.y.fill(0.0);
        self.engage_count = self.layout.engage_steps();
        self.engaged = true;
    }

    /// Start ramping the engage gain towards 1 (from where it is).
    pub fn engage(&mut self) {
        self.engaged = true;
    }

    /// Start ramping the engage gain towards 0 (from where it is).
    pub fn disengage(&mut self) {
        self.engaged = false;
    }

    /// The engage gain the last `output` applied (1 after reset).
    pub fn engage_gain(&self) -> f64 {
        f64::from(self.engage_count) / f64::from(self.layout.engage_steps())
    }

    /// One sample: sensors `y` (design order) → drives u (design order).
    ///
    /// # Panics
    /// If `y` does not hold one value per sensor.
    pub fn step(&mut self, y: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; self.layout.actuator_count];
        self.step_into(y, &mut u);
        u
    }

    /// [`RtController::step`] into a caller's buffer (for benchmarks: no allocation):
    /// [`RtController::output_into`] then [`RtController::update`] with the same drive.
    ///
    /// # Panics
    /// If `y` or `u` has the wrong length.
    pub fn step_into(&mut self, y: &[f64], u: &mut [f64]) {
        self.output_into(y, u);
        self.update(u);
    }

    /// First phase of a sample (module doc, steps 1 and 3): the drives u from the delayed
    /// estimates, clamped to the limits and scaled by the engage gain; stores `y` for
    /// [`RtController::update`].
    ///
    /// # Panics
    /// If `y` or `u` has the wrong length.
    pub fn output_into(&mut self, y: &[f64], u: &mut [f64]) {
        let l = &self.layout;
        assert_eq!(y.len(), l.sensor_count, "one value per sensor");
        assert_eq!(u.len(), l.actuator_count, "one value per actuator");
        self.y.copy_from_slice(y);
        self.f.fill(0.0);
        for bank in &l.banks[l.controller_banks.clone()] {
            self.f[bank.output] += run_bank(l, bank, &mut self.sections, self.eta[bank.input]);
        }
        for (u_l, row) in u.iter_mut().zip(&l.drive) {
            let mut acc = 0.0;
            for (d, f_i) in row.iter().zip(&self.f) {
                acc += d * f_i;
            }
            *u_l = acc;
        }
        if let Some(limits) = &l.actuator_limits {
            for (u_l, &lim) in u.iter_mut().zip(limits) {
                *u_l = clamp(*u_l, lim);
            }
        }
        let n = l.engage_steps();
        self.engage_count = next_engage_count(self.engage_count, self.engaged, n);
        let gain = f64::from(self.engage_count) / f64::from(n);
        for u_l in u.iter_mut() {
            *u_l *= gain;
        }
    }

    /// Second phase (module doc, steps 2, 4 and 5): the estimator banks fed with the sensors
    /// stored by [`RtController::output_into`] and the drive really applied, then the
    /// one-sample delay.
    ///
    /// # Panics
    /// If `u_applied` has the wrong length.
    pub fn update(&mut self, u_applied: &[f64]) {
        let l = &self.layout;
        assert_eq!(u_applied.len(), l.actuator_count, "one value per actuator");
        self.eta_next.fill(0.0);
        for bank in &l.banks[l.sensor_banks.clone()] {
            self.eta_next[bank.output] += run_bank(l, bank, &mut self.sections, self.y[bank.input]);
        }
        for bank in &l.banks[l.drive_banks.clone()] {
            self.eta_next[bank.output] +=
                run_bank(l, bank, &mut self.sections, u_applied[bank.input]);
        }
        std::mem::swap(&mut self.eta, &mut self.eta_next);
    }

    /// max |η̂_i| over the delayed modal estimates (what the controller banks act on).
    pub fn estimate_magnitude(&self) -> f64 {
        self.eta.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// The whole state, for boundedness checks: max |value| over the section states and the
    /// delayed estimates.
    pub fn state_magnitude(&self) -> f64 {
        self.sections
            .iter()
            .flatten()
            .chain(&self.eta)
            .fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// Run `y` (samples × sensors, row-major) from the current state; returns samples ×
    /// actuators, row-major.
    pub fn run(&mut self, y: &[f64]) -> Vec<f64> {
        let (ny, nu) = (self.layout.sensor_count, self.layout.actuator_count);
        let mut out = vec![0.0; y.len() / ny * nu];
        for (yk, uk) in y.chunks_exact(ny).zip(out.chunks_exact_mut(nu)) {
            self.step_into(yk, uk);
        }
        out
    }
}

/// The engage counter after one `output`: one step towards `steps` (engaged) or 0.
pub fn next_engage_count(count: u32, engaged: bool, steps: u32) -> u32 {
    if engaged {
        (count + 1).min(steps)
    } else {
        count.saturating_sub(1)
    }
}

/// One sample of `bank` on input `x` (`v = x · gain`, then its sections); advances the
/// bank's sections.
fn run_bank(l: &Layout, bank: &LayoutBank, sections: &mut [[f64; 2]], x: f64) -> f64 {
    let mut v = x * bank.gain;
    for (q, s) in l.biquads[bank.sections.clone()]
        .iter()
        .zip(&mut sections[bank.sections.clone()])
    {
        v = q.step(s, v);
    }
    v
}

/// `x` clamped to `[−limit, limit]` by two comparisons, as the emitted code does (a NaN stays
/// NaN).
fn clamp(x: f64, limit: f64) -> f64 {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

/// The test inputs of the equivalence tests and benchmarks, so that the generator, the
/// tests and the compiled harnesses agree on them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stimulus {
    /// 1 on every sensor at k = 0, then 0.
    Impulse,
    /// 1 on every sensor from k = 0 on.
    Step,
    /// Independent uniform values in [−1, 1) per sensor and sample, from xorshift64*
    /// seeded with `seed` (a zero seed is replaced by a fixed non-zero one).
    Random { seed: u64 },
}

impl Stimulus {
    /// `samples` × `sensors` values, row-major.
    pub fn samples(self, sensors: usize, samples: usize) -> Vec<f64> {
        let n = sensors * samples;
        match self {
            Stimulus::Impulse => {
                let mut v = vec![0.0; n];
                v[..sensors.min(n)].fill(1.0);
                v
            }
            Stimulus::Step => vec![1.0; n],
            Stimulus::Random { seed } => {
                let mut x = if seed == 0 {
                    0x9e37_79b9_7f4a_7c15
                } else {
                    seed
                };
                (0..n)
                    .map(|_| {
                        x ^= x >> 12;
                        x ^= x << 25;
                        x ^= x >> 27;
                        let r = x.wrapping_mul(0x2545_f491_4f6c_dd1d);
                        // 53 random bits → [0, 1) exactly, then [−1, 1) exactly.
                        (r >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
                    })
                    .collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sos::Cascade;

    #[test]
    fn biquad_form_matches_direct_form_ii() {
        // Two forms of the same transfer function
        // (docs/conventions.md#the-biquad-form-the-real-time-code-runs), checked by
        // simulation: the biquad cascade against `Cascade::filter` (RCG DF-II).
        let cascade = Cascade {
            gain: 0.7,
            sections: vec![
                Sos {
                    a1: -1.6,
                    a2: 0.8,
                    b1: -1.2,
                    b2: 0.5,
                },
                Sos {
                    a1: -0.3,
                    a2: 0.0,
                    b1: 0.4,
                    b2: 0.0,
                },
            ],
        };
        let x = Stimulus::Random { seed: 7 }.samples(1, 500);
        let reference = cascade.filter(&x);
        let quads: Vec<Biquad> = cascade.sections.iter().map(Biquad::from_sos).collect();
        let mut state = vec![[0.0; 2]; quads.len()];
        for (k, &xk) in x.iter().enumerate() {
            let mut v = xk * cascade.gain;
            for (q, s) in quads.iter().zip(&mut state) {
                v = q.step(s, v);
            }
            assert!(
                (v - reference[k]).abs() <= 1e-13 * (1.0 + reference[k].abs()),
                "k = {k}: {v} vs {}",
                reference[k]
            );
        }
    }

    #[test]
    fn random_stimulus_is_in_range_and_seeded() {
        let a = Stimulus::Random { seed: 1 }.samples(2, 1000);
        let b = Stimulus::Random { seed: 1 }.samples(2, 1000);
        let c = Stimulus::Random { seed: 2 }.samples(2, 1000);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|v| (-1.0..1.0).contains(v)));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!(mean.abs() < 0.1, "{mean}");
    }
}
