//! `modalgen tune --report`: the tune report as Markdown, rendered from
//! `templates/tune_report.md` — the problem, the result, the before/after figures, the knobs
//! changed, the per-mode diagnostic and the Pareto front. Every figure is formatted here;
//! the template holds the prose.

use askama::Template;

use super::evaluate;
use super::report::Report;
use super::search::{Outcome, fmt_rob};
use crate::Error;
use crate::design::TuneSpec;

/// The report as Markdown.
pub fn to_markdown(r: &Report, o: &Outcome) -> Result<String, Error> {
    let mut text = TuneReport::new(r, o).render().map_err(|e| Error::Stage {
        stage: "tune",
        message: format!("report template: {e}"),
    })?;
    // askama drops the template file's final newline; a text file ends with one.
    text.push('\n');
    Ok(text)
}

#[derive(Template)]
#[template(path = "tune_report.md")]
struct TuneReport<'a> {
    spec: &'a TuneSpec,
    spread_percent: f64,
    threshold_percent: f64,
    met: bool,
    message: &'a str,
    /// (figure, before, after).
    figures: Vec<(String, String, String)>,
    /// (knob, before, after).
    changes: Vec<(String, f64, f64)>,
    modes: Vec<ModeRow<'a>>,
    pareto: Vec<ParetoRow>,
    /// Candidates screened (the Pareto front's population).
    screened: usize,
    evaluated: usize,
}

struct ModeRow<'a> {
    index: usize,
    frequency_hz: String,
    character: &'a str,
    spread_hz: String,
    /// 2π·Δf (1/s).
    spread_rate: String,
    decay_before: String,
    decay_after: String,
    /// σ/(2π·Δf) after.
    margin: String,
}

struct ParetoRow {
    index: usize,
    stage: &'static str,
    noise: String,
    screen: String,
    confirm: String,
}

impl<'a> TuneReport<'a> {
    fn new(r: &'a Report, o: &'a Outcome) -> Self {
        let two_pi = 2.0 * std::f64::consts::PI;
        let modes = (0..r.frequencies_hz.len())
            .map(|i| {
                let w = two_pi * o.frequency_spread_hz[i];
                ModeRow {
                    index: i + 1,
                    frequency_hz: format!("{:.4}", r.frequencies_hz[i]),
                    character: &r.characters[i],
                    spread_hz: format!("{:.4e}", o.frequency_spread_hz[i]),
                    spread_rate: format!("{w:.4}"),
                    decay_before: format!("{:.4}", r.before.decay_rates[i]),
                    decay_after: format!("{:.4}", r.after.decay_rates[i]),
                    margin: format!("{:.2}", r.after.decay_rates[i] / w),
                }
            })
            .collect();
        let pareto = r
            .pareto
            .iter()
            .map(|&k| {
                let h = &o.history[k];
                ParetoRow {
                    index: k,
                    stage: h.stage.as_str(),
                    noise: format!("{:.4e}", h.candidate.noise()),
                    screen: fmt_rob(&h.candidate.screen),
                    confirm: fmt_rob(&h.candidate.confirm),
                }
            })
            .collect();
        TuneReport {
            spec: &o.spec,
            spread_percent: 100.0 * o.spec.spread,
            threshold_percent: 100.0 * o.spec.threshold,
            met: o.met,
            message: &o.message,
            figures: before_after(r, o),
            changes: o.best.knobs.changes(&o.initial.knobs),
            modes,
            pareto,
            screened: o
                .history
                .iter()
                .filter(|h| h.candidate.screen.is_some())
                .count(),
            evaluated: o.history.len(),
        }
    }
}

/// The before/after table's rows.
fn before_after(r: &Report, o: &Outcome) -> Vec<(String, String, String)> {
    let (b, a) = (&r.before, &r.after);
    let both = |f: &dyn Fn(&super::report::Figures) -> String| (f(b), f(a));
    let row = |figure: String, (before, after): (String, String)| (figure, before, after);
    let mut rows = vec![
        row(
            format!("sensor noise at the target at {} Hz", o.spec.frequency_hz),
            both(&|x| format!("{:.4e}", x.nominal.noise)),
        ),
        row(
            "classic baseline noise".into(),
            both(&|x| optional(x.classic_noise, |v| format!("{v:.4e}"))),
        ),
        row(
            "ratio classic / modal".into(),
            both(&|x| optional(x.ratio_to_classic, |v| format!("{v:.1}×"))),
        ),
        row(
            "nominal max pole radius".into(),
            both(&|x| format!("{:.12}", x.nominal.max_pole_radius)),
        ),
    ];
    for i in 0..b.nominal.settling_modes.len() {
        rows.push(row(
            format!(
                "settling mode {} ({:.3} Hz, {})",
                i + 1,
                r.frequencies_hz[i],
                r.characters[i]
            ),
            both(&|x| seconds(x.nominal.settling_modes[i])),
        ));
    }
    rows.push(row(
        "settling target".into(),
        both(&|x| seconds(x.nominal.settling_target)),
    ));
    for (mb, ma) in b.montecarlo.iter().zip(&a.montecarlo) {
        rows.push(row(
            format!(
                "unstable at ±{} % ({} trials, seed {})",
                100.0 * mb.spread,
                mb.trials,
                mb.seed
            ),
            (fmt_rob(&Some(*mb)), fmt_rob(&Some(*ma))),
        ));
    }
    let mismatch = |p: Option<f64>| {
        p.map_or("none up to ±50 %".to_string(), |p| {
            format!("±{:.2} %", 100.0 * p)
        })
    };
    rows.push(row(
        "smallest destabilising mismatch found (worst-case search)".into(),
        both(&|x| mismatch(x.worst_case_spread)),
    ));
    rows.push(row(
        "fixed-point step check (generation's, `output.fixed_point`)".into(),
        (
            step_check(&o.initial.fixed_point),
            step_check(&o.best.fixed_point),
        ),
    ));
    rows
}

fn step_check(r: &Option<Result<(), evaluate::Rejection>>) -> String {
    match r {
        Some(Ok(())) => "passed".into(),
        Some(Err(e)) => format!("failed: {}", e.to_string().replace('|', "/")),
        None => "not run (the Monte-Carlo or nominal constraints failed first)".into(),
    }
}

fn seconds(t: Option<f64>) -> String {
    crate::analysis::seconds_or(t, "not settled")
}

fn optional(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or("—".into(), f)
}
