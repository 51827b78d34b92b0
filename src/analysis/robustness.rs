//! The robustness assessment of a generation (docs/method.md#robustness): the Monte-Carlo
//! gate of the design's `robustness` block, the per-parameter tolerances, the smallest
//! destabilising extra delay and the worst-case mismatch search.

use serde_json::{Value, json};

use super::montecarlo::{self, Options, Summary};
use super::tolerance::{self, Tolerance};
use super::worst_case::{self, WorstCase};
use crate::Error;
use crate::design::{Parameter, PlantSpec};
use crate::pipeline::Generated;

/// Everything the report and the gate need.
#[derive(Clone, Debug)]
pub struct Assessment {
    /// The gate's Monte-Carlo run (`robustness.trials` at `robustness.spread`).
    pub gate: Summary,
    /// `robustness.threshold`.
    pub threshold: f64,
    /// Sorted tightest first.
    pub tolerances: Vec<Tolerance>,
    pub delay_tolerance: Option<usize>,
    pub worst_case: Option<WorstCase>,
    /// Why the stage parameters are not part of the assessment (`plant.matrices`).
    pub limited_to_calibration: Option<&'static str>,
    /// The nominal loop is unstable (`--allow-unstable`): tolerances, the delay and the
    /// worst case are not computed (every change would "destabilise" it).
    pub nominal_unstable: bool,
    /// `robustness.max_extra_delay_samples`.
    pub max_extra_delay_samples: usize,
}

impl Assessment {
    /// The gate passes when the 95 % Wilson upper bound of the unstable fraction is below
    /// the threshold.
    pub fn passes(&self) -> bool {
        self.gate.wilson95.1 < self.threshold
    }

    /// One paragraph for an error message or stderr: [`Assessment::finding`] and what to do.
    pub fn failure_message(&self, g: &Generated) -> String {
        format!(
            "fragile: {}. Run `modalgen tune` on the design to trade noise for robustness, or pass \
             --allow-fragile to write it anyway (report.md then starts with a FRAGILE warning)",
            self.finding(g)
        )
    }

    /// The gate's finding: the fraction, its interval, the three tightest tolerances.
    pub fn finding(&self, g: &Generated) -> String {
        let s = &self.gate;
        let mut m = format!(
            "{}/{} plants within ±{} % of the design are unstable ({:.2} %, 95 % \
             Wilson interval {:.2}–{:.2} %), and robustness.threshold is {} % (the upper \
             bound must be below it)",
            s.unstable,
            s.trials,
            percent(s.spread),
            100.0 * s.unstable_fraction,
            100.0 * s.wilson95.0,
            100.0 * s.wilson95.1,
            percent(self.threshold),
        );
        let tight: Vec<String> = self
            .tolerances
            .iter()
            .filter(|t| t.tightest().is_some())
            .take(3)
            .map(|t| format!("{} ({})", t.coordinate.label(g), describe(t)))
            .collect();
        if !tight.is_empty() {
            m += &format!("; most sensitive: {}", tight.join(", "));
        }
        if let Some(d) = self
            .delay_tolerance
            .filter(|d| *d <= self.max_extra_delay_samples)
        {
            m += &format!(
                "; an extra drive delay of {d} sample(s), within the modelled 0–{}, \
                 destabilises even the nominal plant",
                self.max_extra_delay_samples
            );
        }
        if self.nominal_unstable {
            m += "; the nominal loop itself is unstable";
        }
        m
    }
}

/// `12.5` for 0.125, shortest round-trip form.
pub fn percent(x: f64) -> String {
    format!("{}", (x * 1e6).round() / 1e4)
}

fn signed(change: Option<f64>, sign: char) -> String {
    change.map_or("none up to 50 %".into(), |c| {
        format!("{sign}{:.1} %", 100.0 * c)
    })
}

/// `unstable at +3.2 % / −4.1 %` for a tolerance.
pub fn describe(t: &Tolerance) -> String {
    format!(
        "unstable at {} / {}",
        signed(t.up, '+'),
        signed(t.down, '−')
    )
}

/// Run the gate, the tolerances and the worst-case search for `g`'s design.
pub fn assess(g: &Generated) -> Result<Assessment, Error> {
    let options = Options::gate(&g.design);
    let (gate, _) = montecarlo::run(g, &options, None)?;
    let r = &g.design.robustness;
    let nominal_unstable = g.closed_loop_spectral_radius() >= 1.0;
    let stable = !nominal_unstable;
    Ok(Assessment {
        gate,
        threshold: r.threshold,
        tolerances: if stable {
            tolerance::tolerances(g, &r.parameters)
        } else {
            Vec::new()
        },
        delay_tolerance: stable.then(|| tolerance::delay_tolerance(g)).flatten(),
        worst_case: stable
            .then(|| worst_case::search(g, &r.parameters, r.max_extra_delay_samples))
            .flatten(),
        nominal_unstable,
        max_extra_delay_samples: r.max_extra_delay_samples,
        limited_to_calibration: match g.design.plant {
            PlantSpec::Matrices(_) => Some(
                "a plant.matrices design has no physical parameters to perturb: only the \
                 sensor and actuator calibrations and the extra delay are assessed",
            ),
            PlantSpec::Pendulum(_) => None,
        },
    })
}

/// `tolerances` of `modalgen/analysis/v1`.
pub fn tolerances_json(a: &Assessment) -> Value {
    Value::Array(
        a.tolerances
            .iter()
            .map(|t| {
                json!({
                    "parameter": t.coordinate.json_path(),
                    "destabilising_change": {"up": t.up, "down": t.down},
                    "decay_rate_per_percent": t.decay_rate_per_percent,
                })
            })
            .collect(),
    )
}

/// `worst_case` of `modalgen/analysis/v1` (`null` when none was found up to ±50 %).
pub fn worst_case_json(a: &Assessment) -> Value {
    match &a.worst_case {
        None => Value::Null,
        Some(w) => {
            let factors: serde_json::Map<String, Value> = w
                .factors
                .iter()
                .map(|(c, f)| (c.json_path(), json!(f)))
                .collect();
            json!({
                "spread": w.spread,
                "factors": factors,
                "extra_delay_samples": w.extra_delay,
                "max_abs_eig": w.max_abs_eig,
            })
        }
    }
}

/// `robustness` of coefficients.json: the gate's figures.
pub fn gate_json(a: &Assessment) -> Value {
    let s = &a.gate;
    let mut v = json!({
        "spread": s.spread,
        "trials": s.trials,
        "seed": s.seed,
        "parameters": s.parameters.iter().map(|p| p.as_str()).collect::<Vec<_>>(),
        "max_extra_delay_samples": s.max_extra_delay_samples,
        "unstable": s.unstable,
        "wilson95": [s.wilson95.0, s.wilson95.1],
        "threshold": a.threshold,
        "passed": a.passes(),
    });
    // Absent when the search found no destabilising mismatch up to ±50 % (JSON has no
    // "none" number, and coefficients.json refuses nulls).
    if let Some(w) = &a.worst_case {
        v["worst_case_spread"] = json!(w.spread);
    }
    v
}

/// The uncertainty model in words: "every stage parameter × U[1 − p, 1 + p], every sensor
/// and actuator calibration × U[1 − p, 1 + p], an extra drive delay of 0–1 samples".
pub fn model_text(parameters: &[Parameter], max_extra_delay: usize) -> String {
    let stage: Vec<&str> = parameters
        .iter()
        .filter(|p| p.is_stage())
        .map(|p| p.as_str())
        .collect();
    let mut parts = Vec::new();
    if stage.len() == Parameter::STAGE.len() {
        parts.push("every stage parameter × U[1 − p, 1 + p]".to_string());
    } else if !stage.is_empty() {
        parts.push(format!(
            "the stage parameters {} × U[1 − p, 1 + p]",
            stage.join(", ")
        ));
    }
    let gains: Vec<&str> = [
        (Parameter::SensorGain, "sensor"),
        (Parameter::ActuatorGain, "actuator"),
    ]
    .iter()
    .filter(|(p, _)| parameters.contains(p))
    .map(|(_, n)| *n)
    .collect();
    if !gains.is_empty() {
        parts.push(format!(
            "every {} calibration × U[1 − p, 1 + p]",
            gains.join(" and ")
        ));
    }
    if parameters.contains(&Parameter::ExtraDelaySamples) {
        parts.push(format!(
            "an extra drive delay of 0–{max_extra_delay} whole samples"
        ));
    }
    parts.join(", ")
}

/// The report.md section of the assessment: the gate, the worst case, the delay and the
/// tolerance table.
pub fn markdown(g: &Generated, a: &Assessment) -> String {
    use std::fmt::Write;
    let mut r = String::new();
    let s = &a.gate;
    let _ = writeln!(
        r,
        "\n**Robustness gate** (the design's `robustness` block: {} trials at ±{} %, seed {}; \
         {}): {}/{} unstable ({:.2} %, 95 % Wilson {:.2}–{:.2} %); the upper bound must be \
         below {} %: **{}**.",
        s.trials,
        percent(s.spread),
        s.seed,
        model_text(&s.parameters, s.max_extra_delay_samples),
        s.unstable,
        s.trials,
        100.0 * s.unstable_fraction,
        100.0 * s.wilson95.0,
        100.0 * s.wilson95.1,
        percent(a.threshold),
        if a.passes() { "passed" } else { "FRAGILE" }
    );
    if let Some(why) = a.limited_to_calibration {
        let _ = writeln!(r, "\nNot assessed: the plant's own parameters ({why}).");
    }
    if a.nominal_unstable {
        let _ = writeln!(
            r,
            "\nThe nominal loop is unstable: the tolerances, the delay margin and the worst-case \
             search are not computed."
        );
        return r;
    }
    match &a.worst_case {
        Some(w) if w.spread == 0.0 => {
            let _ = writeln!(
                r,
                "\n**Smallest destabilising mismatch found: none needed**: the nominal plant \
                 with {} extra sample(s) of drive delay is already unstable (max |λ| = {:.10}).",
                w.extra_delay, w.max_abs_eig
            );
        }
        Some(w) => {
            let rank = |c: &super::mismatch::Coordinate| {
                a.tolerances
                    .iter()
                    .position(|t| t.coordinate == *c)
                    .unwrap_or(usize::MAX)
            };
            let mut factors = w.factors.clone();
            factors.sort_by_key(|(c, _)| rank(c));
            let shown: Vec<String> = factors
                .iter()
                .take(6)
                .map(|(c, f)| {
                    let sign = if *f >= 1.0 { '+' } else { '−' };
                    format!("{} {sign}{:.2} %", c.label(g), 100.0 * (f - 1.0).abs())
                })
                .collect();
            let more = factors.len().saturating_sub(6);
            let _ = writeln!(
                r,
                "\n**Smallest destabilising mismatch found: ±{:.2} %** ({}{}{}; max |λ| = \
                 {:.10}). Every parameter sits at a bound of the box; `modalgen analyze \
                 --json` lists them all (`worst_case`). This is a deterministic search \
                 (sensitivity signs, then single flips that raise max |λ|, bisection on the \
                 spread), not a proof: a smaller destabilising mismatch may exist.",
                100.0 * w.spread,
                shown.join(", "),
                if more > 0 {
                    format!(", and {more} more")
                } else {
                    String::new()
                },
                if w.extra_delay > 0 {
                    format!(", with {} extra sample(s) of drive delay", w.extra_delay)
                } else {
                    String::new()
                },
                w.max_abs_eig
            );
        }
        None => {
            let _ = writeln!(
                r,
                "\n**Smallest destabilising mismatch found:** none up to ±50 % (a search, not a \
                 proof)."
            );
        }
    }
    let fs = g.design.sample_rate_hz;
    let _ = writeln!(
        r,
        "\n**Extra drive delay** (nominal plant): {}.",
        match a.delay_tolerance {
            Some(d) => format!(
                "{d} whole samples ({:.3} ms) make the loop unstable, {} do not",
                1e3 * d as f64 / fs,
                d - 1
            ),
            None => format!(
                "stable with up to {} extra samples ({:.3} ms)",
                crate::design::MAX_EXTRA_DELAY_SAMPLES,
                1e3 * crate::design::MAX_EXTRA_DELAY_SAMPLES as f64 / fs
            ),
        }
    );
    if !a.tolerances.is_empty() {
        let _ = writeln!(
            r,
            "\n**Per-parameter tolerances** (one parameter changed at a time, the controller \
             nominal; the smallest destabilising change on a 1 % grid to ±50 %, refined to \
             0.1 %; σ = the slowest closed-loop decay rate): each must be known better than \
             its tolerance.\n"
        );
        let _ = writeln!(
            r,
            "| parameter | design field | unstable above | unstable below | must be known to | \
             dσ per +1 % (1/s) |\n|---|---|---|---|---|---|"
        );
        // The slope is a central difference at ±1 %: two significant digits is what it is
        // good for (coefficients.json keeps every digit), and a small design change then
        // leaves most rows of the table unchanged in a review diff.
        for t in &a.tolerances {
            let cell = |c: Option<f64>, sign: char| {
                c.map_or("—".to_string(), |c| format!("{sign}{:.1} %", 100.0 * c))
            };
            let _ = writeln!(
                r,
                "| {} | `{}` | {} | {} | {} | {:+.1e} |",
                t.coordinate.label(g),
                t.coordinate.json_path(),
                cell(t.up, '+'),
                cell(t.down, '−'),
                t.tightest()
                    .map_or("—".to_string(), |c| format!("±{:.1} %", 100.0 * c)),
                t.decay_rate_per_percent
            );
        }
        let _ = writeln!(r, "\n(— : stable to ±50 %.)");
    }
    r
}
