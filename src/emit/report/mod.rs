//! report.md: the figures a reviewer checks, rendered from `templates/report.md`.
//!
//! The template holds the prose and the layout; [`ReportPage`] holds every figure already
//! formatted (precision and units are decisions about the figure, made once here), and the
//! sections owned by other stages (verdict, headline figures, fixed point) arrive rendered
//! by their own templates.

mod certificates;
pub mod engage;
mod fixed_point;
pub mod headline;
pub mod robustness;
mod verdict;

use askama::Template;

use crate::Error;
use crate::analysis::Settling;
use crate::analysis::robustness::Assessment;
use crate::analysis::verdict::Verdict;
use crate::checks::Checks;
use crate::emit::{GENERATOR_NAME, GENERATOR_VERSION, regenerate_command};
use crate::fixed::StepCheck;
use crate::pipeline::Generated;

/// What report.md carries from the analysis, when the generation ran it.
#[derive(Clone, Copy)]
pub(crate) struct AnalysisSections<'a> {
    /// The "Headline figures" section, rendered.
    pub headline: &'a str,
    pub robustness: &'a Assessment,
    pub verdict: &'a Verdict,
}

/// report.md: modes, estimator, closed loop, banks, checks, fixed point, and, with
/// `analysis`, the verdict and the headline figures.
pub(crate) fn render(
    g: &Generated,
    checks: &Checks,
    settling: Option<&Settling>,
    fixed: &StepCheck,
    analysis: Option<AnalysisSections>,
    design_path: &str,
) -> Result<String, Error> {
    let page = ReportPage::new(g, checks, settling, fixed, analysis, design_path)?;
    crate::emit::c::render(&page, "report.md")
}

/// A section rendered from its template, as it is (a section ends where its template
/// does: no newline added).
fn section(t: &impl Template, what: &str) -> Result<String, Error> {
    t.render().map_err(|e| Error::Stage {
        stage: "emit",
        message: format!("report.md {what} template: {e}"),
    })
}

/// A settling time as the tables show it.
pub(crate) fn settling_text(t: Option<f64>) -> String {
    crate::analysis::seconds_or(t, "not settled in 100 s")
}

#[derive(Template)]
#[template(path = "report.md")]
struct ReportPage<'a> {
    name: &'a str,
    /// The robustness finding when the gate failed and the generation was let through.
    fragile: Option<String>,
    generator: &'static str,
    version: &'static str,
    sha256: &'a str,
    regenerate: String,
    verdict: Option<String>,
    description: Option<&'a str>,
    sample_rate_hz: f64,
    /// "2 sensors (M1_X, M1_P)".
    sensors: String,
    actuators: String,
    target: &'a str,
    headline: Option<&'a str>,
    modes: Vec<ModeRow<'a>>,
    target_settling: Option<String>,
    estimator: EstimatorFigures,
    closed_loop: ClosedLoopFigures,
    banks: Vec<BankRow<'a>>,
    /// The "Section certificates" section, rendered.
    certificates: String,
    checked: CheckedFigures<'a>,
    /// The settling simulation ran (the "What was checked" list says so).
    settled: bool,
    fixed_point: String,
}

struct ModeRow<'a> {
    index: usize,
    frequency_hz: String,
    character: &'a str,
    gain: f64,
    pole_ratio: f64,
    pole_q: String,
    settling: String,
}

struct EstimatorFigures {
    states: usize,
    r1: f64,
    ratios: String,
    state_weights: String,
    dare_residual: String,
    doubling_steps: usize,
    spectral_radius: String,
    gain_mismatch: String,
}

struct ClosedLoopFigures {
    poles: usize,
    spectral_radius: String,
    verdict: &'static str,
    /// The sentence on the controller alone (loop open, fed its own drive).
    controller_alone: String,
    outputs_off_verdict: &'static str,
    outputs_off_spectral_radius: String,
}

struct BankRow<'a> {
    name: &'a str,
    role: &'static str,
    input: &'a str,
    output: &'a str,
    sections: usize,
    capacity: usize,
    gain: String,
    worst_relative_error: String,
}

struct CheckedFigures<'a> {
    mass_orthonormality: String,
    stiffness_diagonality: String,
    dare_residual: String,
    estimator_poles: usize,
    estimator_spectral_radius: String,
    top_frequency_hz: f64,
    worst_bank_error: String,
    worst_bank: &'a str,
    assembled_error: String,
    closed_loop_spectral_radius: String,
}

impl<'a> ReportPage<'a> {
    fn new(
        g: &'a Generated,
        checks: &'a Checks,
        settling: Option<&Settling>,
        fixed: &StepCheck,
        analysis: Option<AnalysisSections<'a>>,
        design_path: &str,
    ) -> Result<Self, Error> {
        let d = &g.design;
        let certs = crate::certificate::certify(g).map_err(|e| Error::Stage {
            stage: "certificate",
            message: e.to_string(),
        })?;
        let fragile = analysis
            .map(|a| a.robustness)
            .filter(|a| !a.passes())
            .map(|a| a.finding(g));
        Ok(ReportPage {
            name: &d.name,
            fragile,
            generator: GENERATOR_NAME,
            version: GENERATOR_VERSION,
            sha256: &d.sha256,
            regenerate: regenerate_command(design_path),
            verdict: analysis.map(|a| verdict::markdown(a.verdict)).transpose()?,
            description: d.description.as_deref(),
            sample_rate_hz: d.sample_rate_hz,
            sensors: channel_list(d.sensors.iter().map(|s| s.name.as_str()), "sensor"),
            actuators: channel_list(d.actuators.iter().map(|s| s.name.as_str()), "actuator"),
            target: &d.coordinates[d.target],
            headline: analysis.map(|a| a.headline),
            modes: mode_rows(g, settling),
            target_settling: settling.map(|s| settling_text(s.target)),
            estimator: EstimatorFigures::new(g, checks),
            closed_loop: ClosedLoopFigures::new(g, checks),
            banks: g
                .controller
                .banks
                .iter()
                .zip(&checks.banks)
                .map(|(b, c)| BankRow {
                    name: &b.name,
                    role: b.role.as_str(),
                    input: &b.input,
                    output: &b.output,
                    sections: b.cascade.sections.len(),
                    capacity: b.capacity,
                    gain: format!("{:e}", b.cascade.gain),
                    worst_relative_error: format!("{:.2e}", c.worst_relative_error),
                })
                .collect(),
            certificates: certificates::markdown(g, &certs)?,
            checked: CheckedFigures::new(g, checks),
            settled: settling.is_some(),
            fixed_point: fixed_point::markdown(g, fixed)?,
        })
    }
}

/// "2 sensors (M1_X, M1_P)", "1 actuator (M1_X)".
fn channel_list<'n>(names: impl ExactSizeIterator<Item = &'n str>, what: &str) -> String {
    let count = names.len();
    let plural = if count == 1 { "" } else { "s" };
    format!(
        "{count} {what}{plural} ({})",
        names.collect::<Vec<_>>().join(", ")
    )
}

fn mode_rows<'a>(g: &'a Generated, settling: Option<&Settling>) -> Vec<ModeRow<'a>> {
    (0..g.modes.len())
        .map(|i| {
            let mc = &g.design.control.modes[i];
            ModeRow {
                index: i + 1,
                frequency_hz: format!("{:.4}", g.modes.frequency_hz(i)),
                character: &g.modes.characters[i],
                gain: mc.gain,
                pole_ratio: mc.pole_ratio,
                pole_q: format!("{:.4}", mc.pole_q),
                settling: {
                    let t = settling
                        .map(|s| settling_text(s.modes[i]))
                        .unwrap_or_else(|| "–".into());
                    match &mc.settling_exempt {
                        // In a table cell: a `|` would end the cell, and a `\` before it
                        // would escape the escape.
                        Some(why) => format!(
                            "{t}; exempt from the requirement: {}",
                            why.replace('\\', "\\\\").replace('|', "\\|")
                        ),
                        None => t,
                    }
                },
            }
        })
        .collect()
}

impl EstimatorFigures {
    fn new(g: &Generated, checks: &Checks) -> Self {
        let spec = &g.design.estimator;
        let est = &g.estimator;
        EstimatorFigures {
            states: est.model.state_count(),
            r1: spec.measurement_weight,
            ratios: format!("{:?}", spec.measurement_ratios),
            state_weights: format!("{:?}", spec.state_weights),
            dare_residual: format!("{:.3e}", est.dare_relative_residual),
            doubling_steps: est.doubling_steps,
            spectral_radius: format!("{:.12}", est.spectral_radius()),
            gain_mismatch: format!("{:.3e}", checks.predictor_filter_gain_mismatch),
        }
    }
}

impl ClosedLoopFigures {
    fn new(g: &Generated, checks: &Checks) -> Self {
        let radius = g.closed_loop_spectral_radius();
        let alone = checks.controller_alone_spectral_radius;
        let off = checks.outputs_off_spectral_radius;
        let controller_alone = if alone.is_nan() {
            "The spectral radius of the controller on its own could not be computed.".to_string()
        } else if alone >= 1.0 {
            format!(
                "The controller on its own (loop open, y = 0), fed its own computed drive, is \
                 **unstable**: spectral radius {alone:.12} (its state grows by e every {:.3} s).",
                1.0 / (alone.ln() * g.design.sample_rate_hz)
            )
        } else {
            format!(
                "The controller on its own (loop open, y = 0), fed its own computed drive, is \
                 stable: spectral radius {alone:.12}."
            )
        };
        ClosedLoopFigures {
            poles: g.closed_loop_poles.len(),
            spectral_radius: format!("{radius:.12}"),
            verdict: if radius < 1.0 { "stable" } else { "UNSTABLE" },
            controller_alone,
            outputs_off_verdict: if off < 1.0 { "stable" } else { "**unstable**" },
            outputs_off_spectral_radius: format!("{off:.12}"),
        }
    }
}

impl<'a> CheckedFigures<'a> {
    fn new(g: &Generated, checks: &'a Checks) -> Self {
        let est = &g.estimator;
        let (worst_error, worst_bank) = checks
            .worst_bank()
            .map(|b| (b.worst_relative_error, b.name.as_str()))
            .unwrap_or((0.0, ""));
        CheckedFigures {
            mass_orthonormality: format!("{:.1e}", checks.mass_orthonormality),
            stiffness_diagonality: format!("{:.1e}", checks.stiffness_diagonality),
            dare_residual: format!("{:.1e}", est.dare_relative_residual),
            estimator_poles: est.poles.len(),
            estimator_spectral_radius: format!("{:.12}", est.spectral_radius()),
            top_frequency_hz: 0.45 * g.design.sample_rate_hz,
            worst_bank_error: format!("{worst_error:.2e}"),
            worst_bank,
            assembled_error: format!("{:.2e}", checks.assembled_relative_error),
            closed_loop_spectral_radius: format!("{:.12}", g.closed_loop_spectral_radius()),
        }
    }
}
