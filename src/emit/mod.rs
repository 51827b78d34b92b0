//! Emitters: one view-model per output, rendered to strings (no I/O here).
//!
//! * `coefficients.json` (schema `modalgen/coefficients/v1`, README.md “The coefficient
//!   file”) from serde_json, floats in shortest round-trip form (ryu; `float_roundtrip`
//!   makes reading them back exact).
//! * `report.md`, the figures a reviewer checks (`report`, from `templates/report.md`).

pub mod c;
pub mod fixed_report;
pub mod foton;
pub mod report;
pub mod rust;

use serde::Serialize;

use crate::Error;
use crate::analysis::Settling;
use crate::analysis::robustness::Assessment;
use crate::checks::Checks;
use crate::fixed::StepCheck;
use crate::pipeline::Generated;

pub const GENERATOR_NAME: &str = "modalgen";
pub const GENERATOR_VERSION: &str = env!("CARGO_PKG_VERSION");

/// How the outputs say they were made: the design path as given, normalised lexically
/// (`./designs/x.json` and `designs/../designs/x.json` both read `designs/x.json`, so the
/// bytes do not depend on how the path was typed). Absolute paths are reduced to the file
/// name (outputs must not depend on where the checkout lives).
pub fn regenerate_command(design_path: &str) -> String {
    use std::path::Component;
    let p = std::path::Path::new(design_path);
    let shown = if p.is_absolute() {
        p.file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default()
    } else {
        let mut parts: Vec<String> = Vec::new();
        for c in p.components() {
            match c {
                Component::CurDir => {}
                Component::ParentDir if parts.last().is_some_and(|l| l != "..") => {
                    parts.pop();
                }
                other => parts.push(other.as_os_str().to_string_lossy().into_owned()),
            }
        }
        parts.join("/")
    };
    format!("modalgen {}", shell_word(&shown))
}

/// `text` as one word a shell reads back, safe on every line modalgen writes it to (a foton
/// comment, a C block comment, a Rust line comment, Markdown): characters outside printable
/// ASCII are written as Rust escapes (`\n`, `\u{e9}`), so nothing can start a new line;
/// `*/` and `/*` are broken up (`*\/`, `/\*`), so nothing can close or open a C comment;
/// a word with any character outside `[A-Za-z0-9_./+,=@%-]` is single-quoted.
pub fn shell_word(text: &str) -> String {
    let visible: String = text
        .chars()
        .map(|c| {
            if c == ' ' || c.is_ascii_graphic() {
                c.to_string()
            } else {
                c.escape_default().to_string()
            }
        })
        .collect();
    let visible = visible.replace("*/", "*\\/").replace("/*", "/\\*");
    let plain = |c: char| c.is_ascii_alphanumeric() || "_./+,=@%-".contains(c);
    if !visible.is_empty() && visible.chars().all(plain) {
        visible
    } else {
        format!("'{}'", visible.replace('\'', "'\\''"))
    }
}

#[derive(Serialize)]
struct CoefficientFile<'a> {
    schema: &'static str,
    notice: String,
    generator: GeneratorInfo,
    design: DesignInfo<'a>,
    sample_rate_hz: f64,
    sensors: Vec<&'a str>,
    actuators: Vec<&'a str>,
    modes: Vec<ModeInfo<'a>>,
    banks: Vec<BankInfo<'a>>,
    drive_matrix: DriveMatrix<'a>,
    estimator: EstimatorInfo,
    fixed_point: fixed_report::FixedPointInfo<'a>,
    /// The robustness gate's figures (`analysis::robustness::gate_json`), when the
    /// generation ran the analysis.
    #[serde(skip_serializing_if = "Option::is_none")]
    robustness: Option<serde_json::Value>,
    /// The clamp and the engage ramp the emitted controller applies after the drive matrix
    /// (an extension of schema v1, after the existing fields).
    engage: EngageInfo<'a>,
}

#[derive(Serialize)]
struct EngageInfo<'a> {
    /// Per actuator (design order); absent without `output.actuator_limits` (a `null`
    /// would read as a non-finite number).
    #[serde(skip_serializing_if = "Option::is_none")]
    actuator_limits: Option<&'a [f64]>,
    ramp_s: f64,
    ramp_samples: u32,
}

#[derive(Serialize)]
struct GeneratorInfo {
    name: &'static str,
    version: &'static str,
}

#[derive(Serialize)]
struct DesignInfo<'a> {
    name: &'a str,
    sha256: &'a str,
}

#[derive(Serialize)]
struct ModeInfo<'a> {
    index: usize,
    name: String,
    frequency_hz: f64,
    character: &'a str,
}

#[derive(Serialize)]
struct BankInfo<'a> {
    name: &'a str,
    role: &'static str,
    input: &'a str,
    output: &'a str,
    capacity: usize,
    gain: f64,
    sections: Vec<SectionInfo>,
    #[serde(skip_serializing_if = "Option::is_none")]
    design: Option<&'a str>,
}

#[derive(Serialize)]
struct SectionInfo {
    a1: f64,
    a2: f64,
    b1: f64,
    b2: f64,
}

#[derive(Serialize)]
struct DriveMatrix<'a> {
    rows: Vec<&'a str>,
    columns: Vec<String>,
    values: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct EstimatorInfo {
    form: &'static str,
    state_order: Vec<String>,
    a: Vec<Vec<f64>>,
    /// `A − I` as computed (cancellation-free). The diagonal of `a` is 1 − (3e-8 … 1e-5) at
    /// 16 kHz, so `a` keeps only 8–11 digits of those offsets; this keeps all 16 for anyone
    /// re-deriving the poles.
    a_minus_identity: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    l: Vec<Vec<f64>>,
    m: Vec<Vec<f64>>,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// coefficients.json, pretty-printed with a trailing newline. Fails if any number is not
/// finite (JSON has no NaN; serde_json would silently write `null`). `fixed` is the
/// fixed-point realisation and its step check (`fixed_point`).
pub fn coefficients_json(
    g: &Generated,
    fixed: &StepCheck,
    design_path: &str,
) -> Result<String, Error> {
    coefficients_json_with(g, fixed, design_path, None)
}

/// [`coefficients_json`] with the robustness assessment (`robustness`).
pub fn coefficients_json_with(
    g: &Generated,
    fixed: &StepCheck,
    design_path: &str,
    robustness: Option<&Assessment>,
) -> Result<String, Error> {
    let d = &g.design;
    let est = &g.estimator;
    let nm = g.modes.len();
    let file = CoefficientFile {
        schema: "modalgen/coefficients/v1",
        // The hash once per file: in `design.sha256`.
        notice: format!(
            "Generated by {GENERATOR_NAME} {GENERATOR_VERSION} from design {} (its sha256: \
             design.sha256 below); do not edit. Regenerate with: {}",
            d.name,
            regenerate_command(design_path)
        ),
        generator: GeneratorInfo {
            name: GENERATOR_NAME,
            version: GENERATOR_VERSION,
        },
        design: DesignInfo {
            name: &d.name,
            sha256: &d.sha256,
        },
        sample_rate_hz: d.sample_rate_hz,
        sensors: d.sensors.iter().map(|s| s.name.as_str()).collect(),
        actuators: d.actuators.iter().map(|s| s.name.as_str()).collect(),
        modes: (0..nm)
            .map(|i| ModeInfo {
                index: i + 1,
                name: format!("mode{}", i + 1),
                frequency_hz: g.modes.frequency_hz(i),
                character: &g.modes.characters[i],
            })
            .collect(),
        banks: g
            .controller
            .banks
            .iter()
            .map(|b| BankInfo {
                name: &b.name,
                role: b.role.as_str(),
                input: &b.input,
                output: &b.output,
                capacity: b.capacity,
                gain: b.cascade.gain,
                sections: b
                    .cascade
                    .sections
                    .iter()
                    .map(|s| SectionInfo {
                        a1: s.a1,
                        a2: s.a2,
                        b1: s.b1,
                        b2: s.b2,
                    })
                    .collect(),
                design: b.design.as_deref(),
            })
            .collect(),
        drive_matrix: DriveMatrix {
            rows: d.actuators.iter().map(|s| s.name.as_str()).collect(),
            columns: (0..nm).map(|i| format!("mode{}_force", i + 1)).collect(),
            values: rows(&g.controller.drive),
        },
        engage: EngageInfo {
            actuator_limits: g.controller.actuator_limits.as_deref(),
            ramp_s: d.output.engage_ramp_s,
            ramp_samples: g.controller.engage_ramp_samples,
        },
        estimator: EstimatorInfo {
            form: "predictor",
            state_order: (0..nm)
                .flat_map(|i| {
                    [
                        format!("mode{}.eta", i + 1),
                        format!("mode{}.eta_dot", i + 1),
                    ]
                })
                .collect(),
            a: rows(&est.model.a),
            a_minus_identity: rows(&est.model.a_minus_identity),
            b: rows(&est.model.b),
            c: rows(&est.model.c),
            l: rows(&est.l),
            m: rows(&est.m),
        },
        fixed_point: fixed_report::json(fixed),
        robustness: robustness.map(crate::analysis::robustness::gate_json),
    };
    let value = serde_json::to_value(&file).map_err(|e| Error::Stage {
        stage: "emit",
        message: format!("coefficients.json: {e}"),
    })?;
    if let Some(path) = first_null(&value, String::new()) {
        return Err(Error::Stage {
            stage: "emit",
            message: format!("coefficients.json: {path} is not a finite number"),
        });
    }
    let mut text = serde_json::to_string_pretty(&value).map_err(|e| Error::Stage {
        stage: "emit",
        message: format!("coefficients.json: {e}"),
    })?;
    text.push('\n');
    Ok(text)
}

/// Where a serialised value holds `null` (a non-finite float), if anywhere.
fn first_null(v: &serde_json::Value, path: String) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(path),
        serde_json::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, x)| first_null(x, format!("{path}[{i}]"))),
        serde_json::Value::Object(o) => o.iter().find_map(|(k, x)| {
            first_null(
                x,
                if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                },
            )
        }),
        _ => None,
    }
}

/// Every output file of a design, as (file name, content), in a fixed order. The CLI writes
/// them into `<out>/<design name>/` (or compares them, with `--check`). `step` is the
/// fixed-point step check (or the opt-out); its controller is the one emitted.
pub fn render_all(
    g: &Generated,
    checks: &Checks,
    settling: Option<&Settling>,
    step: &StepCheck,
    design_path: &str,
) -> Result<Vec<(String, String)>, Error> {
    render_files(g, checks, settling, step, None, design_path)
}

/// [`render_all`] with the analysis: report.md gains the headline figures
/// (`report::headline`, its settling column from the analysis' `Headline`) and links to
/// the plots, which follow as `plots/<file>` (`plots`: `(file name, SVG)`, from
/// `analysis::plots::plots`).
pub fn render_all_with_analysis(
    g: &Generated,
    checks: &Checks,
    headline: &crate::analysis::report::Headline,
    verdict: &crate::analysis::verdict::Verdict,
    plots: &[(String, String)],
    step: &StepCheck,
    design_path: &str,
) -> Result<Vec<(String, String)>, Error> {
    let links: Vec<(String, String)> = plots
        .iter()
        .map(|(f, _)| (f.clone(), crate::analysis::plots::title(f).to_string()))
        .collect();
    let section = report::headline::render(g, headline, &links)?;
    let mut files = render_files(
        g,
        checks,
        Some(&headline.modal_settling),
        step,
        Some(report::AnalysisSections {
            headline: &section,
            robustness: &headline.robustness,
            verdict,
        }),
        design_path,
    )?;
    files.extend(
        plots
            .iter()
            .map(|(f, svg)| (format!("plots/{f}"), svg.clone())),
    );
    Ok(files)
}

fn render_files(
    g: &Generated,
    checks: &Checks,
    settling: Option<&Settling>,
    step: &StepCheck,
    analysis: Option<report::AnalysisSections>,
    design_path: &str,
) -> Result<Vec<(String, String)>, Error> {
    g.require_complete("emit")?;
    let fixed = c::FixedCell::from(step.controller().clone());
    let (header, source) = c::render_c_with(g, design_path, &fixed)?;
    let (header_name, source_name) = c::file_names(g);
    Ok(vec![
        (
            "coefficients.json".to_string(),
            coefficients_json_with(g, step, design_path, analysis.map(|a| a.robustness))?,
        ),
        (
            "report.md".to_string(),
            report::render(g, checks, settling, step, analysis, design_path)?,
        ),
        (header_name, header),
        (source_name, source),
        (
            rust::file_name(g),
            rust::render_rust_with(g, design_path, &fixed)?,
        ),
        (
            format!("{}.txt", g.design.output.module_prefix),
            foton::render(g, design_path)?,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::regenerate_command;

    #[test]
    fn regenerate_command_does_not_depend_on_how_the_path_is_spelled() {
        for p in [
            "designs/x.json",
            "./designs/x.json",
            "designs/../designs/x.json",
            "designs//x.json",
        ] {
            assert_eq!(regenerate_command(p), "modalgen designs/x.json", "{p}");
        }
        assert_eq!(regenerate_command("/abs/where/x.json"), "modalgen x.json");
        assert_eq!(regenerate_command("../x.json"), "modalgen ../x.json");
    }

    #[test]
    fn hostile_paths_cannot_start_a_line_or_close_a_comment() {
        for (path, shown) in [
            ("a\nb.json", "modalgen 'a\\nb.json'"),
            ("x*/y.json", "modalgen 'x*\\/y.json'"),
            ("x/*y.json", "modalgen 'x/\\*y.json'"),
            ("it's.json", "modalgen 'it'\\''s.json'"),
            ("d\u{e9}.json", "modalgen 'd\\u{e9}.json'"),
            ("my design.json", "modalgen 'my design.json'"),
        ] {
            let command = regenerate_command(path);
            assert_eq!(command, shown, "{path:?}");
            assert!(!command.contains(['\n', '\r']) && !command.contains("*/"));
        }
    }
}
