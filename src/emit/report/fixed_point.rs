//! report.md's "Fixed point" section, rendered from `templates/report/fixed_point.md`: why
//! the offset biquad form, the number formats, each signal's full scale and count, and the
//! step check's tables (or, skipped, each bank's structure).

use std::fmt::Write;

use askama::Template;

use crate::Error;
use crate::fixed::{FixedController, FixedPointReport, Form, StepCheck, slowest_time_constant};
use crate::pipeline::Generated;

/// The section (it starts with an empty line).
pub(crate) fn markdown(g: &Generated, check: &StepCheck) -> Result<String, Error> {
    super::section(&FixedPointSection::new(g, check), "fixed-point")
}

#[derive(Template)]
#[template(path = "report/fixed_point.md")]
struct FixedPointSection<'a> {
    why: String,
    bits: u32,
    signals: Vec<SignalRow>,
    /// The step check's tables; `None` when it was skipped.
    step: Option<StepTables<'a>>,
    /// Without a step check: each bank's full scale, ℓ1 bound and exponents.
    structure: Vec<StructureRow<'a>>,
}

struct SignalRow {
    signal: String,
    full_scale: String,
    exponent: i32,
}

struct StructureRow<'a> {
    name: &'a str,
    input_full_scale: String,
    l1_bound: String,
    input_exponent: i32,
    output_exponent: i32,
}

struct StepTables<'a> {
    fraction: f64,
    tolerance: String,
    /// The smallest gain (estimator drive banks: ~1e-10…1e-8) and how that bank fared.
    smallest_gain: Option<SmallestGain<'a>>,
    banks: Vec<BankRow<'a>>,
    /// `None`: the closed loop is unstable, so the pairs were not checked.
    pairs: Option<Vec<PairRow<'a>>>,
}

struct SmallestGain<'a> {
    gain: String,
    bank: &'a str,
    /// How many binary orders finer the node's count is than the input's.
    finer_by: i32,
    max_error: String,
    final_error: String,
}

struct BankRow<'a> {
    name: &'a str,
    gain: String,
    input_full_scale: String,
    l1_bound: String,
    samples: usize,
    max_error: String,
    final_error: String,
    saturations: u64,
    result: &'static str,
    direct_max_error: String,
    direct_passes: bool,
}

struct PairRow<'a> {
    sensor: &'a str,
    actuator: &'a str,
    step: String,
    samples: usize,
    max_error: String,
    final_error: String,
    saturations: u64,
    result: &'static str,
}

impl<'a> FixedPointSection<'a> {
    fn new(g: &'a Generated, check: &'a StepCheck) -> Self {
        let fc = check.controller();
        let cfg = check.config();
        let d = &g.design;
        let row = |signal: String, full_scale: String, exponent: i32| SignalRow {
            signal,
            full_scale,
            exponent,
        };
        let sensors = d.sensors.iter().enumerate().map(|(j, s)| {
            row(
                format!("sensor {}", s.name),
                format!("{:e}", cfg.sensor_full_scale[j]),
                fc.sensor_exp[j],
            )
        });
        let drives = d.actuators.iter().enumerate().map(|(l, a)| {
            row(
                format!("drive {}", a.name),
                format!("{:e}", cfg.actuator_full_scale[l]),
                fc.actuator_exp[l],
            )
        });
        let estimates = (0..fc.mode_count).map(|i| {
            row(
                format!("estimate mode{}", i + 1),
                format!("{:.3e}", fc.eta_full_scale[i]),
                fc.eta_exp[i],
            )
        });
        let forces = (0..fc.mode_count).map(|i| {
            row(
                format!("force mode{}_force", i + 1),
                format!("{:.3e}", fc.force_full_scale[i]),
                fc.force_exp[i],
            )
        });
        let (step, structure) = match check {
            StepCheck::Done(rep) => (Some(StepTables::new(rep)), Vec::new()),
            StepCheck::Skipped(..) => (None, structure_rows(fc)),
        };
        FixedPointSection {
            why: why(g, fc, check),
            bits: fc.coefficient_bits,
            signals: sensors
                .chain(drives)
                .chain(estimates)
                .chain(forces)
                .collect(),
            step,
            structure,
        }
    }
}

fn structure_rows(fc: &FixedController) -> Vec<StructureRow<'_>> {
    fc.banks
        .iter()
        .map(|b| StructureRow {
            name: &b.name,
            input_full_scale: format!("{:.3e}", b.input_full_scale),
            l1_bound: format!("{:.3e}", b.output_bound / b.input_full_scale),
            input_exponent: b.input_exp,
            output_exponent: b.output_exp,
        })
        .collect()
}

impl<'a> StepTables<'a> {
    fn new(rep: &'a FixedPointReport) -> Self {
        let cfg = &rep.config;
        let tol = cfg.step_tolerance;
        let fc = &rep.controller;
        let smallest_gain = rep
            .banks
            .banks
            .iter()
            .zip(&fc.banks)
            .min_by(|a, b| a.1.gain.value().abs().total_cmp(&b.1.gain.value().abs()))
            .map(|(s, fb)| SmallestGain {
                gain: format!("{:.3e}", fb.gain.value()),
                bank: &s.name,
                finer_by: fb.input_exp - fb.gain_exp,
                max_error: format!("{:.2e}", s.max_error),
                final_error: format!("{:.2e}", s.final_error),
            });
        let banks = rep
            .banks
            .banks
            .iter()
            .zip(&fc.banks)
            .zip(&rep.direct.banks)
            .map(|((s, fb), dir)| BankRow {
                name: &s.name,
                gain: format!("{:.3e}", fb.gain.value()),
                input_full_scale: format!("{:.3e}", fb.input_full_scale),
                l1_bound: format!("{:.3e}", fb.output_bound / fb.input_full_scale),
                samples: s.samples,
                max_error: format!("{:.2e}", s.max_error),
                final_error: format!("{:.2e}", s.final_error),
                saturations: s.saturations,
                result: pass(s.passes(tol)),
                direct_max_error: format!("{:.2e}", dir.max_error),
                direct_passes: dir.passes(tol),
            })
            .collect();
        let pairs = rep.pairs.as_ref().map(|pairs| {
            pairs
                .iter()
                .map(|p| PairRow {
                    sensor: &p.sensor,
                    actuator: &p.actuator,
                    step: format!("{:.3e}", p.step),
                    samples: p.samples,
                    max_error: format!("{:.2e}", p.max_error),
                    final_error: format!("{:.2e}", p.final_error),
                    saturations: p.saturations,
                    result: pass(p.passes(tol)),
                })
                .collect()
        });
        StepTables {
            fraction: cfg.step_fraction,
            tolerance: format!("{tol:e}"),
            smallest_gain,
            banks,
            pairs,
        }
    }
}

fn pass(ok: bool) -> &'static str {
    if ok { "pass" } else { "**FAIL**" }
}

/// The sentence on why the offset biquad form was chosen, with the measurements when the
/// check ran.
fn why(g: &Generated, fc: &FixedController, check: &StepCheck) -> String {
    let bits = fc.coefficient_bits;
    // The slowest pole of any bank: |z| = e^(−1/τ) ≈ 1 − 1/τ.
    let tau = g
        .controller
        .banks
        .iter()
        .filter(|b| b.role != crate::banks::Role::Classic)
        .map(|b| slowest_time_constant(&b.cascade.sections))
        .fold(0.0f64, f64::max);
    let eps = 1.0 - (-1.0 / tau).exp();
    let mut r = format!(
        "Realisation: **{}** with {bits}-bit coefficients (`{}_step_fixed` in C, \
         `ControllerFixed` in Rust), chosen by coefficient sensitivity. The slowest bank pole \
         is at |z| = 1 − {eps:.2e} (time constant {tau:.0} samples). What sets such a pole \
         is its offset from z = 1: `2 + a1` and `1 + a1 + a2` (≈ 2ε and ε² for a pair at \
         1 − ε). In direct form these are differences of stored coefficients near −2 and 1, \
         so a {bits}-bit a1, a2 resolves them only to ~2^−{} while ε² ≈ {:.1e}: the pole moves \
         by a large fraction of its distance from the unit circle. The offset form stores \
         α = −(2 + a1), β = −(1 + a1 + a2), γ = b1 − a1 and ν = 1 + b1 + b2 themselves, each \
         with {} significant bits however small, and adds the exact 1 of `a11 = 1 + α` as an \
         addition (docs/conventions.md#the-biquad-form-the-real-time-code-runs, rearranged).",
        Form::OffsetBiquad.as_str(),
        g.design.name,
        bits - 2,
        eps * eps,
        bits - 1
    );
    if let StepCheck::Done(rep) = check {
        let d = &rep.direct;
        let worst = d.worst().map(|b| (b.name.as_str(), b.max_error));
        let _ = write!(
            r,
            " Checked on this design (the step check below) with the same word length, full scales and step: direct \
             form II misses the step tolerance in **{} of {}** banks",
            d.failures().len(),
            d.banks.len()
        );
        if let Some((name, e)) = worst {
            let _ = write!(r, " (worst {name}, max error bound {e:.2e})");
        }
        let _ = write!(
            r,
            "; the offset biquad form in {} of {}.",
            rep.banks.failures().len(),
            rep.banks.banks.len()
        );
    }
    r
}
