//! report.md's robustness paragraphs, rendered from `templates/report/robustness.md`: the
//! gate, the smallest destabilising mismatch found, the drive-delay margin and the
//! per-parameter tolerance table of `analysis::robustness::Assessment`.

use askama::Template;

use crate::Error;
use crate::analysis::mismatch::Coordinate;
use crate::analysis::robustness::{Assessment, model_text, percent};
use crate::design::MAX_EXTRA_DELAY_SAMPLES;
use crate::pipeline::Generated;

/// The section (it starts with an empty line: it follows a table).
pub fn markdown(g: &Generated, a: &Assessment) -> Result<String, Error> {
    super::section(&RobustnessSection::new(g, a), "robustness")
}

/// How many parameters of the worst case the sentence names (the rest are counted).
const WORST_CASE_SHOWN: usize = 6;

#[derive(Template)]
#[template(path = "report/robustness.md")]
struct RobustnessSection {
    gate: Gate,
    passes: bool,
    limited_to_calibration: Option<&'static str>,
    nominal_unstable: bool,
    /// The nominal plant is unstable with the extra delay alone.
    unstable_without_mismatch: Option<AlreadyUnstable>,
    worst_case: Option<WorstCaseText>,
    delay_tolerance: Option<Delay>,
    /// The largest extra delay the assessment tries.
    max_delay: Delay,
    tolerances: Vec<ToleranceRow>,
}

struct Gate {
    trials: usize,
    spread: String,
    seed: u64,
    model: String,
    unstable: usize,
    fraction: String,
    low: String,
    high: String,
    threshold: String,
}

struct AlreadyUnstable {
    extra_delay: usize,
    max_abs_eig: String,
}

struct WorstCaseText {
    spread: String,
    /// The first parameters, tightest tolerance first: "M3 wire length +10.99 %, …".
    shown: String,
    more: usize,
    extra_delay: usize,
    max_abs_eig: String,
}

struct Delay {
    samples: usize,
    ms: String,
    /// One sample less: the largest delay that is still stable.
    stable_samples: usize,
}

struct ToleranceRow {
    label: String,
    field: String,
    up: String,
    down: String,
    tightest: String,
    slope: String,
}

impl RobustnessSection {
    fn new(g: &Generated, a: &Assessment) -> Self {
        let s = &a.gate;
        let fs = g.design.sample_rate_hz;
        let delay = |samples: usize| Delay {
            samples,
            ms: format!("{:.3}", 1e3 * samples as f64 / fs),
            stable_samples: samples.saturating_sub(1),
        };
        let (unstable_without_mismatch, worst_case) = match &a.worst_case {
            Some(w) if w.spread == 0.0 => (
                Some(AlreadyUnstable {
                    extra_delay: w.extra_delay,
                    max_abs_eig: format!("{:.10}", w.max_abs_eig),
                }),
                None,
            ),
            Some(w) => {
                let rank = |c: &Coordinate| {
                    a.tolerances
                        .iter()
                        .position(|t| t.coordinate == *c)
                        .unwrap_or(usize::MAX)
                };
                let mut factors = w.factors.clone();
                factors.sort_by_key(|(c, _)| rank(c));
                let shown: Vec<String> = factors
                    .iter()
                    .take(WORST_CASE_SHOWN)
                    .map(|(c, f)| {
                        let sign = if *f >= 1.0 { '+' } else { '−' };
                        format!("{} {sign}{:.2} %", c.label(g), 100.0 * (f - 1.0).abs())
                    })
                    .collect();
                (
                    None,
                    Some(WorstCaseText {
                        spread: format!("{:.2}", 100.0 * w.spread),
                        shown: shown.join(", "),
                        more: factors.len().saturating_sub(WORST_CASE_SHOWN),
                        extra_delay: w.extra_delay,
                        max_abs_eig: format!("{:.10}", w.max_abs_eig),
                    }),
                )
            }
            None => (None, None),
        };
        RobustnessSection {
            gate: Gate {
                trials: s.trials,
                spread: percent(s.spread),
                seed: s.seed,
                model: model_text(&s.parameters, s.max_extra_delay_samples),
                unstable: s.unstable,
                fraction: format!("{:.2}", 100.0 * s.unstable_fraction),
                low: format!("{:.2}", 100.0 * s.wilson95.0),
                high: format!("{:.2}", 100.0 * s.wilson95.1),
                threshold: percent(a.threshold),
            },
            passes: a.passes(),
            limited_to_calibration: a.limited_to_calibration,
            nominal_unstable: a.nominal_unstable,
            unstable_without_mismatch,
            worst_case,
            delay_tolerance: a.delay_tolerance.map(delay),
            max_delay: delay(MAX_EXTRA_DELAY_SAMPLES),
            tolerances: a.tolerances.iter().map(|t| tolerance_row(g, t)).collect(),
        }
    }
}

/// One row of the tolerance table. The slope is a central difference at ±1 %: two
/// significant digits is what it is good for (coefficients.json keeps every digit), and a
/// small design change then leaves most rows unchanged in a review diff.
fn tolerance_row(g: &Generated, t: &crate::analysis::tolerance::Tolerance) -> ToleranceRow {
    let cell = |c: Option<f64>, sign: char| {
        c.map_or("—".to_string(), |c| format!("{sign}{:.1} %", 100.0 * c))
    };
    ToleranceRow {
        label: t.coordinate.label(g),
        field: t.coordinate.json_path().to_string(),
        up: cell(t.up, '+'),
        down: cell(t.down, '−'),
        tightest: t
            .tightest()
            .map_or("—".to_string(), |c| format!("±{:.1} %", 100.0 * c)),
        slope: format!("{:+.1e}", t.decay_rate_per_percent),
    }
}
