//! report.md's "Headline figures" section, rendered from `templates/report/headline.md`:
//! settling of both loops against the requirement, the loop margins, the sensor noise at
//! the target at the headline frequency, the Monte-Carlo table, then the robustness and
//! engage sections (rendered by their own stages) and the links to the plots.

use askama::Template;

use super::settling_text;
use crate::Error;
use crate::analysis::Settling;
use crate::analysis::report::Headline;
use crate::limits::{HEADLINE_FREQUENCY_HZ, SETTLING_REQUIREMENT_S};
use crate::pipeline::Generated;

/// The section, with links to `plots` (`(file name, title)`, relative to report.md).
pub(crate) fn render(
    g: &Generated,
    h: &Headline,
    plots: &[(String, String)],
) -> Result<String, Error> {
    super::section(&HeadlineSection::new(g, h, plots)?, "headline")
}

#[derive(Template)]
#[template(path = "report/headline.md")]
struct HeadlineSection<'a> {
    /// The design has a classic baseline: every table gains its columns.
    classic: bool,
    /// Per mode, then the target, then the worst.
    settling: Vec<SettlingRow>,
    modal_margins: Option<String>,
    classic_margins: Option<String>,
    frequency_hz: f64,
    transmission: Vec<TransmissionRow<'a>>,
    /// The total sensor-noise sentence after "…at 20 Hz: ".
    total_noise: Option<String>,
    montecarlo: Option<MonteCarloTable>,
    /// The actuators' names, for the shaping table's columns.
    actuators: Vec<&'a str>,
    shaping: Vec<ShapingRow>,
    /// The shaping table assumed 1 per √Hz for every sensor (no ASD tables).
    shaping_unit_noise: bool,
    robustness: String,
    engage: Option<String>,
    plots: &'a [(String, String)],
}

struct SettlingRow {
    response: String,
    modal: String,
    classic: Option<String>,
}

struct TransmissionRow<'a> {
    sensor: &'a str,
    modal: String,
    /// Classic |z/v| and classic / modal.
    classic: Option<(String, String)>,
}

struct ShapingRow {
    design: String,
    modes: String,
    frequency_hz: String,
    shaping_db: String,
    /// Per actuator: "with / without (change in dB)".
    drives: Vec<String>,
    target: String,
}

struct MonteCarloTable {
    model: String,
    trials: usize,
    seed: u64,
    rows: Vec<MonteCarloRow>,
}

struct MonteCarloRow {
    spread: String,
    unstable: usize,
    trials: usize,
    fraction: String,
    low: String,
    high: String,
}

impl<'a> HeadlineSection<'a> {
    fn new(
        g: &'a Generated,
        h: &'a Headline,
        plots: &'a [(String, String)],
    ) -> Result<Self, Error> {
        let margins = |ms: &[(f64, f64)]| {
            ms.iter()
                .zip(&g.design.actuators)
                .map(|((m, f), a)| format!("{}: {m:.3} at {f:.3} Hz", a.name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let actuators: Vec<&str> = g.design.actuators.iter().map(|a| a.name.as_str()).collect();
        Ok(HeadlineSection {
            classic: h.classic_settling.is_some(),
            settling: settling_rows(g, h),
            modal_margins: h.modal_margins.as_deref().map(margins),
            classic_margins: h.classic_margins.as_deref().map(margins),
            frequency_hz: HEADLINE_FREQUENCY_HZ,
            transmission: h
                .transmission_20hz
                .iter()
                .map(|(sensor, m, c)| TransmissionRow {
                    sensor,
                    modal: format!("{m:.4e}"),
                    classic: c.map(|c| (format!("{c:.4e}"), format!("{:.1}", c / m))),
                })
                .collect(),
            total_noise: h.sensor_noise_20hz.map(|(m, c)| match c {
                Some(c) => format!(
                    "modal {m:.4e}, classic {c:.4e} per √Hz: classic / modal = **{:.1}×**.",
                    c / m
                ),
                None => format!("{m:.4e} per √Hz."),
            }),
            montecarlo: montecarlo_table(h),
            actuators: actuators.clone(),
            shaping: h.shaping.iter().map(shaping_row).collect(),
            shaping_unit_noise: h.shaping.iter().any(|e| e.unit_noise),
            robustness: super::robustness::markdown(g, &h.robustness)?,
            engage: match &h.engage {
                Some(e) => Some(super::engage::markdown(
                    e,
                    SETTLING_REQUIREMENT_S,
                    &actuators,
                    &drive_units(g),
                )?),
                None => None,
            },
            plots,
        })
    }
}

/// One row per mode, the target, and the worst with its verdict; the classic column when
/// the design has a classic baseline. A mode exempted from the requirement
/// (`control.modes[i].settling_exempt`) says so in its row, and the worst is over the rest.
fn settling_rows(g: &Generated, h: &Headline) -> Vec<SettlingRow> {
    let modal = &h.modal_settling;
    let classic = h.classic_settling.as_ref();
    let exempt = g.design.control.settling_exempt();
    let mark = |i: usize, text: String| {
        if exempt[i] {
            format!("{text} (exempt)")
        } else {
            text
        }
    };
    let modes = (0..modal.modes.len()).map(|i| SettlingRow {
        response: format!("mode {} ({:.4} Hz)", i + 1, g.modes.frequency_hz(i)),
        modal: mark(i, settling_text(modal.modes[i])),
        classic: classic.map(|c| mark(i, settling_text(c.modes[i]))),
    });
    let target = SettlingRow {
        response: "target after a suspension-point impulse".to_string(),
        modal: settling_text(modal.target),
        classic: classic.map(|c| settling_text(c.target)),
    };
    let worst = |s: &Settling| {
        format!(
            "{} ({})",
            settling_text(s.worst_required(&exempt)),
            verdict(s, &exempt)
        )
    };
    let label = if exempt.contains(&true) {
        "**worst** (of the modes not exempt and the target)"
    } else {
        "**worst**"
    };
    let worst = SettlingRow {
        response: label.to_string(),
        modal: worst(modal),
        classic: classic.map(worst),
    };
    modes.chain([target, worst]).collect()
}

fn verdict(s: &Settling, exempt: &[bool]) -> &'static str {
    if s.meets(exempt, SETTLING_REQUIREMENT_S) {
        "meets 10 s"
    } else {
        "**misses 10 s**"
    }
}

/// "with / without (Δ dB)" of an ASD with and without the shaping.
fn with_without(with: f64, without: f64) -> String {
    let change = if with > 0.0 && without > 0.0 {
        format!("{:+.1} dB", 20.0 * (with / without).log10())
    } else {
        "—".to_string()
    };
    format!("{with:.3e} / {without:.3e} ({change})")
}

fn shaping_row(e: &crate::analysis::shaping::ShapingEffect) -> ShapingRow {
    let designs: Vec<&str> = e.modes.iter().map(|(_, d)| d.as_str()).collect();
    let mut distinct = designs.clone();
    distinct.dedup();
    ShapingRow {
        design: distinct
            .iter()
            .map(|d| format!("`{d}`"))
            .collect::<Vec<_>>()
            .join(", "),
        modes: e
            .modes
            .iter()
            .map(|(i, _)| (i + 1).to_string())
            .collect::<Vec<_>>()
            .join(", "),
        frequency_hz: format!("{:.3}", e.frequency_hz),
        shaping_db: format!("{:.1} dB", e.shaping_db),
        drives: e
            .drive_with
            .iter()
            .zip(&e.drive_without)
            .map(|(w, wo)| with_without(*w, *wo))
            .collect(),
        target: with_without(e.target_with, e.target_without),
    }
}

fn montecarlo_table(h: &Headline) -> Option<MonteCarloTable> {
    let first = h.montecarlo.first()?;
    Some(MonteCarloTable {
        model: crate::analysis::robustness::model_text(
            &first.parameters,
            first.max_extra_delay_samples,
        ),
        trials: first.trials,
        seed: first.seed,
        rows: h
            .montecarlo
            .iter()
            .map(|m| MonteCarloRow {
                spread: format!("{:.0}", 100.0 * m.spread),
                unstable: m.unstable,
                trials: m.trials,
                fraction: format!("{:.2}", 100.0 * m.unstable_fraction),
                low: format!("{:.2}", 100.0 * m.wilson95.0),
                high: format!("{:.2}", 100.0 * m.wilson95.1),
            })
            .collect(),
    })
}

/// Each actuator's unit as report.md names it: N, N·m (a rotation: pitch, roll, yaw), or
/// "design units" for a `plant.matrices` design.
fn drive_units(g: &Generated) -> Vec<&'static str> {
    g.design
        .actuators
        .iter()
        .map(|a| match g.design.plant {
            crate::design::PlantSpec::Matrices(_) => "(design units)",
            crate::design::PlantSpec::Pendulum(_)
                if crate::design::Dofs::is_rotation(&g.design.coordinates[a.coordinate]) =>
            {
                "N·m"
            }
            crate::design::PlantSpec::Pendulum(_) => "N",
        })
        .collect()
}
