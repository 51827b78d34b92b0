//! The bank step check: every bank's fixed-point step response against its f64 response.

use super::*;

/// One bank's step-check result.
#[derive(Clone, Debug, PartialEq)]
pub struct BankStep {
    pub name: String,
    pub role: Role,
    /// max |y_fixed − y_f64| / max |y_f64| over the run.
    pub max_error: f64,
    /// |y_fixed − y_f64| at the last sample / max |y_f64| (the step response of a bank
    /// with a zero at DC settles to 0, so it is normalised by the peak, not by the final
    /// value).
    pub final_error: f64,
    /// max |y_f64|.
    pub peak: f64,
    pub samples: usize,
    /// The run covers at least 5 time constants of the slowest pole (false only when
    /// [`MAX_SAMPLES`] cut it short).
    pub settled: bool,
    pub saturations: u64,
}

impl BankStep {
    pub fn passes(&self, tolerance: f64) -> bool {
        self.max_error <= tolerance && self.final_error <= tolerance && self.saturations == 0
    }
}

/// The step check of every bank of a design.
#[derive(Clone, Debug, PartialEq)]
pub struct StepReport {
    pub coefficient_bits: u32,
    pub form: Form,
    pub tolerance: f64,
    pub banks: Vec<BankStep>,
}

impl StepReport {
    /// The banks that fail the tolerance.
    pub fn failures(&self) -> Vec<&BankStep> {
        self.banks
            .iter()
            .filter(|b| !b.passes(self.tolerance))
            .collect()
    }

    pub fn worst(&self) -> Option<&BankStep> {
        self.banks
            .iter()
            .max_by(|a, b| a.max_error.total_cmp(&b.max_error))
    }
}

/// One bank's structure and ℓ1 bounds, computed once and shared by the exponents of its
/// own nodes and the full scales of the modal estimates ([`eta_full_scales`]).
pub(super) struct BankPlan {
    pub(super) cascade: Cascade,
    pub(super) form: Form,
    /// [`slowest_time_constant`] of the cascade, samples.
    pub(super) tau: f64,
    /// [`l1_norms`] of the cascade in `form`.
    pub(super) norms: Vec<(f64, f64)>,
}

impl BankPlan {
    pub(super) fn new(cascade: Cascade, form: Form) -> BankPlan {
        let tau = slowest_time_constant(&cascade.sections);
        let norms = l1_norms(&cascade, form, l1_head(tau));
        BankPlan {
            cascade,
            form,
            tau,
            norms,
        }
    }

    /// ‖h‖₁ bound of the whole bank (input → output).
    pub(super) fn output_l1(&self) -> f64 {
        self.norms.last().map_or(self.cascade.gain.abs(), |n| n.1)
    }
}

/// The plans of every bank of the layout, in layout order (computed in parallel; the result
/// does not depend on the thread count).
pub(super) fn bank_plans(layout: &Layout, form: Form) -> Vec<BankPlan> {
    layout
        .banks
        .par_iter()
        .map(|b| {
            let c = Cascade {
                gain: b.gain,
                sections: b.sos.clone(),
            };
            BankPlan::new(c, form)
        })
        .collect()
}

/// Full scale of each modal estimate η̂_i: `Σ_j ‖Ey_ij‖₁ Y_j + Σ_l ‖Eu_il‖₁ U_l` (the most
/// the estimator banks can produce from in-range sensors and drives), summed in layout
/// order.
pub(super) fn eta_full_scales(layout: &Layout, cfg: &FixedConfig, plans: &[BankPlan]) -> Vec<f64> {
    let mut fs = vec![0.0; layout.mode_count];
    let estimator = layout.sensor_banks.start..layout.drive_banks.end;
    for (b, plan) in layout.banks[estimator.clone()]
        .iter()
        .zip(&plans[estimator])
    {
        let input_fs = if b.role == Role::EstimatorSensor {
            cfg.sensor_full_scale[b.input]
        } else {
            cfg.actuator_full_scale[b.input]
        };
        fs[b.output] += plan.output_l1() * input_fs;
    }
    fs
}

/// The fixed-point banks (layout order) and the full scales of the modal estimates. A
/// bank's input full scale is its sensor's or actuator's; for a modal controller the bound
/// of the modal estimate it reads.
pub(super) fn banks_and_eta(layout: &Layout, cfg: &FixedConfig) -> (Vec<FixedBank>, Vec<f64>) {
    let plans = bank_plans(layout, cfg.form);
    let eta_fs = eta_full_scales(layout, cfg, &plans);
    let banks = layout
        .banks
        .iter()
        .zip(&plans)
        .map(|(b, plan)| {
            let fs = match b.role {
                Role::EstimatorSensor => cfg.sensor_full_scale[b.input],
                Role::EstimatorDrive => cfg.actuator_full_scale[b.input],
                _ => eta_fs[b.input],
            };
            FixedBank::planned(&b.name, plan, fs, cfg.coefficient_bits)
        })
        .collect();
    (banks, eta_fs)
}

/// Step check of one bank: a step of amplitude `step` (design units; the generator uses
/// `step_fraction` × the input's full scale) into the fixed-point bank, against the
/// designed bank's exact response, over at least 5 time constants of the slowest pole. The
/// designed bank gets the quantised input, so input quantisation does not count.
///
/// The errors are upper bounds (up to the f64 rounding of the δ simulation, module
/// `delta`), not a simulation of the integers:
/// `|y_int − y_designed| ≤ |δ| + R`, with δ the response of the coefficient quantisation,
/// simulated as a difference (module `delta`), and R the rigorous bound of the integer
/// code's rounding ([`bank_rounding`]). `saturations` counts the nodes whose largest value
/// in the run plus their rounding bound reaches their limit (0: nothing saturated).
/// [`bank_step_simulated`] runs the integers themselves (the tests check the bound against
/// it).
pub fn bank_step(bank: &FixedBank, cascade: &Cascade, role: Role, step: f64) -> BankStep {
    let samples = samples_for(bank.time_constant, 5.0);
    // The rounding paths' head as long as the run: their tails are then small.
    let rounding = bank_rounding(bank, samples);
    let settled = samples < MAX_SAMPLES || 5.0 * bank.time_constant <= MAX_SAMPLES as f64;
    // The integer bank clamps its input to full scale (counted); the designed bank gets the
    // clamped value, so the bound stays that of a linear recursion.
    let counts = bank.input_counts(step);
    let clamped = counts.clamp(-bank.input_limit, bank.input_limit);
    let xf = f64::from(clamped) * 2f64.powi(bank.input_exp);
    let mut run = delta::DeltaBank::new(bank, cascade);
    let (mut peak, mut max_diff, mut last_diff) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..samples {
        let (y, dy) = run.step(xf, 0.0);
        peak = peak.max(y.abs());
        max_diff = max_diff.max(dy.abs());
        last_diff = dy.abs();
    }
    let norm = |d: f64| {
        let e = if peak > 0.0 { d / peak } else { d };
        if e.is_nan() { f64::INFINITY } else { e }
    };
    BankStep {
        name: bank.name.clone(),
        role,
        max_error: norm(max_diff + rounding.output),
        final_error: norm(last_diff + rounding.output),
        peak,
        samples,
        settled,
        saturations: run.nodes_at_limit(&rounding, &node_limits(bank))
            + u64::from(clamped != counts) * samples as u64,
    }
}

/// [`bank_step`] measured on the integers themselves: the fixed-point bank run sample by
/// sample (i128 products) against the f64 biquad form; `saturations` counts the stores
/// that saturated. The cross-check of the bound (tests), 10–50× slower.
pub fn bank_step_simulated(bank: &FixedBank, cascade: &Cascade, role: Role, step: f64) -> BankStep {
    let samples = samples_for(bank.time_constant, 5.0);
    let settled = samples < MAX_SAMPLES || 5.0 * bank.time_constant <= MAX_SAMPLES as f64;
    let x = bank.input_counts(step);
    let xf = f64::from(x) * 2f64.powi(bank.input_exp);
    let quads: Vec<Biquad> = cascade.sections.iter().map(Biquad::from_sos).collect();
    let mut ref_state = vec![[0.0f64; 2]; quads.len()];
    let mut st = bank.new_state();
    let mut sat = 0u64;
    let scale = 2f64.powi(bank.output_exp);
    let (mut peak, mut max_diff, mut last_diff) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..samples {
        let mut v = xf * cascade.gain;
        for (q, s) in quads.iter().zip(&mut ref_state) {
            v = q.step(s, v);
        }
        let y = f64::from(bank.step(&mut st, x, &mut sat)) * scale;
        let d = (y - v).abs();
        peak = peak.max(v.abs());
        max_diff = max_diff.max(d);
        last_diff = d;
    }
    let norm = |d: f64| if peak > 0.0 { d / peak } else { d };
    BankStep {
        name: bank.name.clone(),
        role,
        max_error: norm(max_diff),
        final_error: norm(last_diff),
        peak,
        samples,
        settled,
        saturations: sat,
    }
}

/// The fixed-point banks of a design, in [`Layout`] order (controllers, sensor banks,
/// drive banks).
pub fn fixed_banks(g: &Generated, cfg: &FixedConfig) -> Vec<FixedBank> {
    banks_and_eta(&Layout::new(&g.controller), cfg).0
}

/// The step check of every bank (no tolerance applied): see [`bank_step`]; each bank gets a
/// step of `step_fraction` × its input's full scale.
pub fn step_report(g: &Generated, cfg: &FixedConfig) -> StepReport {
    let layout = Layout::new(&g.controller);
    let (banks, _) = banks_and_eta(&layout, cfg);
    step_report_of(&layout, &banks, cfg)
}

/// [`step_report`] of banks already built (layout order).
pub(super) fn step_report_of(
    layout: &Layout,
    banks: &[FixedBank],
    cfg: &FixedConfig,
) -> StepReport {
    let banks = layout
        .banks
        .par_iter()
        .zip(banks)
        .map(|(b, fb)| {
            let c = Cascade {
                gain: b.gain,
                sections: b.sos.clone(),
            };
            bank_step(fb, &c, b.role, cfg.step_fraction * fb.input_full_scale)
        })
        .collect();
    StepReport {
        coefficient_bits: cfg.coefficient_bits,
        form: cfg.form,
        tolerance: cfg.step_tolerance,
        banks,
    }
}

/// [`step_report`] with the tolerance enforced: an error naming every failing bank and what
/// to change.
pub fn step_check(g: &Generated, cfg: &FixedConfig) -> Result<StepReport, Error> {
    g.require_complete("fixed point")?;
    let report = step_report(g, cfg);
    match failure_message(&report, &[], cfg) {
        None => Ok(report),
        Some(message) => Err(Error::Invalid {
            path: "output.fixed_point",
            message,
        }),
    }
}

/// Failing entries listed in an error message (worst first); the rest are counted.
pub(super) const LISTED_FAILURES: usize = 8;

/// The error text for the banks of `report` and the `pairs` that miss the tolerance, or
/// None when everything passes. It names what can be changed: the word length, the
/// tolerance, and the full scales (`cfg`), which set the resolution of every signal. One
/// message written in the order it reads (failures, then each remedy), hence long.
pub(super) fn failure_message(
    report: &StepReport,
    pairs: &[PairStep],
    cfg: &FixedConfig,
) -> Option<String> {
    let tol = report.tolerance;
    let mut banks = report.failures();
    let mut bad_pairs: Vec<&PairStep> = pairs.iter().filter(|p| !p.passes(tol)).collect();
    if banks.is_empty() && bad_pairs.is_empty() {
        return None;
    }
    banks.sort_by(|a, b| b.max_error.total_cmp(&a.max_error));
    bad_pairs.sort_by(|a, b| b.max_error.total_cmp(&a.max_error));
    let entry = |name: String, max: f64, fin: f64, sat: u64| {
        format!("{name} (max error {max:.3e}, final error {fin:.3e}, {sat} saturations)")
    };
    let listed = |mut v: Vec<String>| {
        let more = v.len().saturating_sub(LISTED_FAILURES);
        v.truncate(LISTED_FAILURES);
        let mut text = v.join(", ");
        if more > 0 {
            text.push_str(&format!(" and {more} more"));
        }
        text
    };
    let mut parts = Vec::new();
    if !banks.is_empty() {
        parts.push(format!(
            "{} of {} banks: {}",
            banks.len(),
            report.banks.len(),
            listed(
                banks
                    .iter()
                    .map(|b| entry(b.name.clone(), b.max_error, b.final_error, b.saturations))
                    .collect()
            )
        ));
    }
    if !bad_pairs.is_empty() {
        parts.push(format!(
            "{} of {} sensor → actuator pairs of the whole controller: {}",
            bad_pairs.len(),
            pairs.len(),
            listed(
                bad_pairs
                    .iter()
                    .map(|p| {
                        entry(
                            format!("{} → {}", p.sensor, p.actuator),
                            p.max_error,
                            p.final_error,
                            p.saturations,
                        )
                    })
                    .collect()
            )
        ));
    }
    let scales = |v: &[f64]| {
        let v: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
        format!("[{}]", v.join(", "))
    };
    Some(format!(
        "the {}-bit fixed-point realisation ({}) misses the step tolerance {:e} in {}; raise \
         output.fixed_point.coefficient_bits (now {}, at most 32), loosen \
         output.fixed_point.step_tolerance (now {:e}), or run modalgen with --skip-step-check \
         to write the outputs without the fixed-point step check. The full scales set the \
         resolution of every signal (output.fixed_point.sensor_full_scale {}, \
         actuator_full_scale {}, design units, design order): where they are far above what \
         the loop really carries (e.g. a sensor range of 1 m with drives limited to 1e-4 N), \
         set them to the range the signals use",
        report.coefficient_bits,
        report.form.as_str(),
        tol,
        parts.join("; and in "),
        report.coefficient_bits,
        tol,
        scales(&cfg.sensor_full_scale),
        scales(&cfg.actuator_full_scale),
    ))
}
