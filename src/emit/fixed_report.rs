//! The fixed-point realisation in the outputs: the "Fixed point" section of
//! report.md and the `fixed_point` object of coefficients.json, from the
//! [`StepCheck`] generation ran (or skipped).

use std::fmt::Write;

use serde::Serialize;

use crate::fixed::{FixedController, FixedPointReport, Form, StepCheck, slowest_time_constant};
use crate::pipeline::Generated;

/// The exponent of one count, as report.md writes it.
fn pow2(e: i32) -> String {
    format!("2^{e}")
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

/// The "## Fixed point" section of report.md.
pub fn markdown(g: &Generated, check: &StepCheck) -> String {
    let fc = check.controller();
    let cfg = check.config();
    let d = &g.design;
    let mut r = String::new();
    let _ = writeln!(r, "\n## Fixed point\n");
    let _ = writeln!(r, "{}\n", why(g, fc, check));
    let _ = writeln!(
        r,
        "Number formats (value = n · 2^E, E fixed at generation time):\n"
    );
    let b = fc.coefficient_bits;
    let _ = writeln!(
        r,
        "- coefficients: `m · 2^−s`, m a {b}-bit two's-complement mantissa with \
         2^{} ≤ |m| < 2^{}, s chosen per coefficient (per-coefficient scaling);",
        b - 2,
        b - 1
    );
    let _ = writeln!(
        r,
        "- signals (sensors, modal estimates, modal forces, drives, bank inputs and outputs): \
         `i32`, E per signal so that its full scale is at most 2^30 counts (one bit of \
         headroom); sensors and drives are clamped to ± full scale, counted as saturations;"
    );
    let _ = writeln!(
        r,
        "- bank nodes and section states: `i64`, E per node so that the node's peak bound is \
         at most 2^61; a bank's gain is applied first with a full mantissa into a node whose \
         exponent is set by gain × full scale, so a gain of 1e-10 loses no input bit;"
    );
    let _ = writeln!(
        r,
        "- products and sums: `i128`; each product is rounded once to its destination's \
         exponent, half away from zero; every store saturates (never wraps) and increments \
         the saturation counter."
    );
    let _ = writeln!(
        r,
        "\nHeadroom: a node's peak bound is ‖h‖₁ × the bank input's full scale, ‖h‖₁ the ℓ1 \
         norm of the impulse response from the bank input to that node (three time constants \
         simulated, the rest bounded analytically from the section poles: an upper bound), so \
         no input within full scale can overflow a state. A modal estimate's full scale is \
         Σ ‖h‖₁ × full scale over its estimator banks; a modal force's, Σ ‖h‖₁ × the estimate's.\n"
    );
    let _ = writeln!(r, "| signal | full scale | one count |");
    let _ = writeln!(r, "|---|---|---|");
    for (j, s) in d.sensors.iter().enumerate() {
        let _ = writeln!(
            r,
            "| sensor {} | {:e} | {} |",
            s.name,
            cfg.sensor_full_scale[j],
            pow2(fc.sensor_exp[j])
        );
    }
    for (l, a) in d.actuators.iter().enumerate() {
        let _ = writeln!(
            r,
            "| drive {} | {:e} | {} |",
            a.name,
            cfg.actuator_full_scale[l],
            pow2(fc.actuator_exp[l])
        );
    }
    for i in 0..fc.mode_count {
        let _ = writeln!(
            r,
            "| estimate mode{} | {:.3e} | {} |",
            i + 1,
            fc.eta_full_scale[i],
            pow2(fc.eta_exp[i])
        );
    }
    for i in 0..fc.mode_count {
        let _ = writeln!(
            r,
            "| force mode{}_force | {:.3e} | {} |",
            i + 1,
            fc.force_full_scale[i],
            pow2(fc.force_exp[i])
        );
    }
    match check {
        StepCheck::Skipped(..) => {
            let _ = writeln!(
                r,
                "\nThe step check was **not run** (`--skip-step-check`): the accuracy of this \
                 fixed-point controller is unverified. Run modalgen without the flag to measure \
                 it."
            );
            bank_structure_table(&mut r, fc);
        }
        StepCheck::Done(rep) => step_tables(&mut r, rep),
    }
    r
}

/// Without a step check: each bank's full scale, ℓ1 bound and exponents.
fn bank_structure_table(r: &mut String, fc: &FixedController) {
    let _ = writeln!(
        r,
        "\n| bank | input full scale | ‖h‖₁ bound | input count | output count |"
    );
    let _ = writeln!(r, "|---|---|---|---|---|");
    for b in &fc.banks {
        let _ = writeln!(
            r,
            "| {} | {:.3e} | {:.3e} | {} | {} |",
            b.name,
            b.input_full_scale,
            b.output_bound / b.input_full_scale,
            pow2(b.input_exp),
            pow2(b.output_exp)
        );
    }
}

fn step_tables(r: &mut String, rep: &FixedPointReport) {
    let cfg = &rep.config;
    let tol = cfg.step_tolerance;
    let fc = &rep.controller;
    let _ = writeln!(
        r,
        "\nStep check: a step of {} of the input's full scale into every bank, fixed point \
         against the designed bank for at least 5 time constants of the bank's slowest pole; \
         max error = max|y_fixed − y_designed| / max|y_designed|, final error = the same at \
         the last sample. Both are upper bounds (up to the f64 rounding of the simulation \
         of the difference), not a simulation of the integers: the \
         response of the coefficient quantisation (simulated as a difference of the stored \
         and the designed recursion) plus a rigorous bound of the rounding (half a count per \
         rounded term, through the ℓ1 norm of its path to the output); saturations counts the \
         nodes whose largest value in the run plus their rounding bound could reach their \
         limit. A bank passes when both errors are ≤ {tol:e} \
         (`output.fixed_point.step_tolerance`) and no node can saturate. Last column: the same \
         bank in direct form II with the same word length.\n",
        cfg.step_fraction
    );
    // The smallest gain (estimator drive banks: ~1e-10…1e-8) and how that bank fared.
    let smallest = rep
        .banks
        .banks
        .iter()
        .zip(&fc.banks)
        .min_by(|a, b| a.1.gain.value().abs().total_cmp(&b.1.gain.value().abs()));
    if let Some((s, fb)) = smallest {
        let _ = writeln!(
            r,
            "Smallest bank gain: {:.3e} ({}), applied first with a full {}-bit mantissa into \
             a node whose count is 2^{} times finer than the input's; its step error bound is \
             {:.2e} (max) and {:.2e} (final).\n",
            fb.gain.value(),
            s.name,
            fc.coefficient_bits,
            fb.input_exp - fb.gain_exp,
            s.max_error,
            s.final_error
        );
    }
    let _ = writeln!(
        r,
        "| bank | gain | input full scale | ‖h‖₁ bound | samples | max error | final error | \
         saturations | result | direct form II max error |"
    );
    let _ = writeln!(r, "|---|---|---|---|---|---|---|---|---|---|");
    for ((s, fb), dir) in rep.banks.banks.iter().zip(&fc.banks).zip(&rep.direct.banks) {
        let _ = writeln!(
            r,
            "| {} | {:.3e} | {:.3e} | {:.3e} | {} | {:.2e} | {:.2e} | {} | {} | {:.2e}{} |",
            s.name,
            fb.gain.value(),
            fb.input_full_scale,
            fb.output_bound / fb.input_full_scale,
            s.samples,
            s.max_error,
            s.final_error,
            s.saturations,
            pass(s.passes(tol)),
            dir.max_error,
            if dir.passes(tol) { "" } else { " (fails)" }
        );
    }
    match &rep.pairs {
        None => {
            let _ = writeln!(
                r,
                "\nWhole controller: not checked (the closed loop is unstable, so a step has no \
                 steady f64 reference)."
            );
        }
        Some(pairs) => {
            let _ = writeln!(
                r,
                "\nWhole controller, each sensor → actuator pair, in closed loop with the ZOH plant \
                 (the controller alone is not stable for every design): a sensor offset of {} of \
                 full scale (reduced so that no f64 signal exceeds that fraction of its full \
                 scale), the fixed-point drives against the f64 controller's over 5 time constants \
                 of the slowest closed-loop pole; errors relative to max|u_f64|.\n",
                cfg.step_fraction
            );
            let _ = writeln!(
                r,
                "| sensor → actuator | step | samples | max error | final error | saturations | \
                 result |"
            );
            let _ = writeln!(r, "|---|---|---|---|---|---|---|");
            for p in pairs {
                let _ = writeln!(
                    r,
                    "| {} → {} | {:.3e} | {} | {:.2e} | {:.2e} | {} | {} |",
                    p.sensor,
                    p.actuator,
                    p.step,
                    p.samples,
                    p.max_error,
                    p.final_error,
                    p.saturations,
                    pass(p.passes(tol))
                );
            }
        }
    }
}

/// `fixed_point` in coefficients.json.
#[derive(Serialize)]
pub(crate) struct FixedPointInfo<'a> {
    realisation: &'static str,
    coefficient_bits: u32,
    step_tolerance: f64,
    step_fraction: f64,
    sensor_full_scale: &'a [f64],
    actuator_full_scale: &'a [f64],
    modal_estimate_full_scale: &'a [f64],
    modal_force_full_scale: &'a [f64],
    /// Exponent E of one count (value = n · 2^E) of each signal.
    sensor_exponent: &'a [i32],
    actuator_exponent: &'a [i32],
    modal_estimate_exponent: &'a [i32],
    modal_force_exponent: &'a [i32],
    /// `passed`, `failed` or `skipped`.
    step_check: &'static str,
    banks: Vec<BankInfo<'a>>,
    /// Empty when the check was skipped or the closed loop is unstable.
    pairs: Vec<PairInfo<'a>>,
}

#[derive(Serialize)]
struct BankInfo<'a> {
    name: &'a str,
    input_full_scale: f64,
    l1_bound: f64,
    input_exponent: i32,
    output_exponent: i32,
    #[serde(skip_serializing_if = "Option::is_none")]
    step: Option<StepInfo>,
}

#[derive(Serialize)]
struct StepInfo {
    /// How the errors were obtained: "bound" (upper bounds: the quantisation response
    /// plus the rigorous rounding bound, `fixed::bank_step`).
    errors: &'static str,
    samples: usize,
    max_error: f64,
    final_error: f64,
    saturations: u64,
    passes: bool,
    direct_form_max_error: f64,
    direct_form_passes: bool,
}

#[derive(Serialize)]
struct PairInfo<'a> {
    /// How the errors were obtained: "simulated" (the integer loop run,
    /// `fixed::controller_step`).
    errors: &'static str,
    sensor: &'a str,
    actuator: &'a str,
    step: f64,
    samples: usize,
    max_error: f64,
    final_error: f64,
    saturations: u64,
    passes: bool,
}

/// The `fixed_point` object of coefficients.json.
pub(crate) fn json(check: &StepCheck) -> FixedPointInfo<'_> {
    let fc = check.controller();
    let cfg = check.config();
    let tol = cfg.step_tolerance;
    let rep = match check {
        StepCheck::Done(r) => Some(r.as_ref()),
        StepCheck::Skipped(..) => None,
    };
    let banks = fc
        .banks
        .iter()
        .enumerate()
        .map(|(k, b)| BankInfo {
            name: &b.name,
            input_full_scale: b.input_full_scale,
            l1_bound: b.output_bound / b.input_full_scale,
            input_exponent: b.input_exp,
            output_exponent: b.output_exp,
            step: rep.map(|r| {
                let (s, dir) = (&r.banks.banks[k], &r.direct.banks[k]);
                StepInfo {
                    errors: "bound",
                    samples: s.samples,
                    max_error: s.max_error,
                    final_error: s.final_error,
                    saturations: s.saturations,
                    passes: s.passes(tol),
                    direct_form_max_error: dir.max_error,
                    direct_form_passes: dir.passes(tol),
                }
            }),
        })
        .collect();
    let pairs = rep
        .and_then(|r| r.pairs.as_ref())
        .map(|ps| {
            ps.iter()
                .map(|p| PairInfo {
                    errors: "simulated",
                    sensor: &p.sensor,
                    actuator: &p.actuator,
                    step: p.step,
                    samples: p.samples,
                    max_error: p.max_error,
                    final_error: p.final_error,
                    saturations: p.saturations,
                    passes: p.passes(tol),
                })
                .collect()
        })
        .unwrap_or_default();
    FixedPointInfo {
        realisation: match fc.form {
            Form::OffsetBiquad => "offset_biquad",
            Form::Direct => "direct_form_2",
        },
        coefficient_bits: fc.coefficient_bits,
        step_tolerance: tol,
        step_fraction: cfg.step_fraction,
        sensor_full_scale: &cfg.sensor_full_scale,
        actuator_full_scale: &cfg.actuator_full_scale,
        modal_estimate_full_scale: &fc.eta_full_scale,
        modal_force_full_scale: &fc.force_full_scale,
        sensor_exponent: &fc.sensor_exp,
        actuator_exponent: &fc.actuator_exp,
        modal_estimate_exponent: &fc.eta_exp,
        modal_force_exponent: &fc.force_exp,
        step_check: match rep {
            None => "skipped",
            Some(r) if r.check().is_ok() => "passed",
            Some(_) => "failed",
        },
        banks,
        pairs,
    }
}

/// The comparison table of README.md: every bank's step error (max error, the
/// [`StepReport`](crate::fixed::StepReport) measure) for each word length in `bits`, direct
/// form II against the offset biquad form, with the design's full scales, step and
/// tolerance; failing cells are marked ✗ (saturations: "sat"), and the last row counts the
/// failing banks. Printed by `cargo run --release --example fixed_point_table`.
pub fn comparison_table(g: &Generated, base: &crate::fixed::FixedConfig, bits: &[u32]) -> String {
    use crate::fixed::step_report;
    let mut reports = Vec::new();
    for &b in bits {
        for form in [Form::Direct, Form::OffsetBiquad] {
            reports.push(step_report(g, &base.with(b, form)));
        }
    }
    let tol = base.step_tolerance;
    let mut r = String::new();
    let header: Vec<String> = bits
        .iter()
        .flat_map(|b| [format!("DF-II {b}"), format!("offset {b}")])
        .collect();
    let _ = writeln!(r, "| bank | {} |", header.join(" | "));
    let _ = writeln!(r, "|---|{}", "---|".repeat(header.len()));
    let Some(first) = reports.first() else {
        return r;
    };
    for (k, b) in first.banks.iter().enumerate() {
        let cells: Vec<String> = reports
            .iter()
            .map(|rep| {
                let s = &rep.banks[k];
                let mark = if s.saturations > 0 {
                    " ✗ sat"
                } else if s.passes(tol) {
                    ""
                } else {
                    " ✗"
                };
                format!("{:.1e}{mark}", s.max_error)
            })
            .collect();
        let _ = writeln!(r, "| {} | {} |", b.name, cells.join(" | "));
    }
    let fails: Vec<String> = reports
        .iter()
        .map(|rep| format!("**{}/{}**", rep.failures().len(), rep.banks.len()))
        .collect();
    let _ = writeln!(r, "| banks failing {tol:e} | {} |", fails.join(" | "));
    r
}
