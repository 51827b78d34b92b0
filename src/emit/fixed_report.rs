//! The fixed-point realisation in coefficients.json (its `fixed_point` object, from the
//! [`StepCheck`] generation ran or skipped) and README's word-length comparison table.
//! report.md's "Fixed point" section is `emit::report::fixed_point`.

use std::fmt::Write;

use serde::Serialize;

use crate::fixed::{Form, StepCheck};
use crate::pipeline::Generated;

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
