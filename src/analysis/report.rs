//! `modalgen analyze`: every figure of docs/method.md#analysis-definitions for the modal
//! loop and, when the design has one, the classic baseline; the JSON report
//! `modalgen/analysis/v1` and a text table.

use num_complex::Complex64;
use serde_json::{Value, json};

use super::closed_loop::{self, LoopKind, LoopSystem};
use super::noise::{self, TargetNoise};
use super::{Settling, settling};
use crate::Error;
use crate::pipeline::Generated;

use crate::limits::HEADLINE_FREQUENCY_HZ;

/// What to compute.
#[derive(Clone, Debug)]
pub struct AnalyzeOptions {
    /// Frequencies of the transmission tables (20 Hz always included first).
    pub frequencies_hz: Vec<f64>,
    /// Grid of the target noise ASD (default 0.1–100 Hz, 10 points per decade).
    pub noise_grid_hz: Vec<f64>,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        AnalyzeOptions {
            frequencies_hz: vec![HEADLINE_FREQUENCY_HZ],
            noise_grid_hz: noise::log_grid(0.1, 100.0, 31),
        }
    }
}

/// One sensor's transmission to the target at one frequency
/// (docs/method.md#analysis-definitions).
#[derive(Clone, Debug, PartialEq)]
pub struct Transmission {
    pub sensor: String,
    pub frequency_hz: f64,
    pub magnitude: f64,
}

/// Per-mode contribution to one sensor's noise transmission (paper Fig. 10–11): with the
/// closed-loop modal force `f_i / v_j` and the open-loop plant `P_z` (drives → target),
/// `c_ij = P_z · D e_i · (f_i / v_j)`. The complex `c_ij` sum over i to the total `z / v_j`
/// exactly (u = D f is the only path from the controller to the plant); the magnitudes
/// |c_ij| are what is reported.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeContribution {
    pub mode: usize,
    pub sensor: String,
    pub frequency_hz: f64,
    pub magnitude: f64,
}

/// The figures of one loop.
#[derive(Clone, Debug)]
pub struct LoopAnalysis {
    pub kind: LoopKind,
    pub sensor_noise_transmission: Vec<Transmission>,
    /// `(frequency, |z / w|)`.
    pub ground_transmission: Vec<(f64, f64)>,
    pub target_noise_asd: Vec<TargetNoise>,
    pub settling: Settling,
    pub max_pole_radius: f64,
    pub poles: Vec<Complex64>,
    /// Modal loop only.
    pub mode_contributions: Vec<ModeContribution>,
}

/// The whole analysis.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub design: String,
    pub modal: LoopAnalysis,
    pub classic: Option<LoopAnalysis>,
    /// Per sensor: classic |z/v_j| over modal |z/v_j| at 20 Hz.
    pub transmission_ratio_20hz: Vec<(String, f64)>,
    /// Classic over modal total sensor-noise ASD at the target at 20 Hz (ground excluded),
    /// when the design has sensor-noise tables.
    pub sensor_noise_ratio_20hz: Option<f64>,
    /// Per mode: exempted from the settling requirement (`control.modes[i].settling_exempt`).
    pub settling_exempt: Vec<bool>,
}

fn err(message: String) -> Error {
    Error::Stage {
        stage: "analysis",
        message,
    }
}

/// Analyse one loop.
pub fn analyze_loop(
    g: &Generated,
    sys: &LoopSystem,
    options: &AnalyzeOptions,
) -> Result<LoopAnalysis, Error> {
    let poles = sys.poles().map_err(|e| err(e.0))?;
    let max_pole_radius = closed_loop::spectral_radius(&poles);
    let settling = if max_pole_radius < 1.0 {
        settling::loop_settling(sys, &g.modal, &poles)
    } else {
        let nm = g.modes.len();
        Settling {
            modes: vec![None; nm],
            mode_actuators: vec![0; nm],
            target: None,
        }
    };
    let mut freqs = vec![HEADLINE_FREQUENCY_HZ];
    for &f in &options.frequencies_hz {
        if !freqs.contains(&f) {
            freqs.push(f);
        }
    }
    let singular = |f: f64| err(format!("the closed loop has a pole at {f} Hz"));
    let mut sensor_noise_transmission = Vec::new();
    let mut ground_transmission = Vec::new();
    let mut mode_contributions = Vec::new();
    for &f in &freqs {
        let r = sys.response(f).ok_or_else(|| singular(f))?;
        for (s, t) in g.design.sensors.iter().zip(&r.sensor) {
            sensor_noise_transmission.push(Transmission {
                sensor: s.name.clone(),
                frequency_hz: f,
                magnitude: t.norm(),
            });
        }
        ground_transmission.push((f, r.ground.norm()));
        if let Some(force) = &r.force {
            let pz = closed_loop::plant_target_response(&g.estimator.model, f)
                .ok_or_else(|| singular(f))?;
            for i in 0..force.nrows() {
                // P_z · D e_i.
                let pd: Complex64 = (0..pz.len())
                    .map(|l| pz[l] * g.controller.drive[(l, i)])
                    .sum();
                for (j, s) in g.design.sensors.iter().enumerate() {
                    mode_contributions.push(ModeContribution {
                        mode: i + 1,
                        sensor: s.name.clone(),
                        frequency_hz: f,
                        magnitude: (pd * force[(i, j)]).norm(),
                    });
                }
            }
        }
    }
    let mut target_noise_asd = Vec::new();
    if g.design.noise.is_some() {
        let mut grid = options.noise_grid_hz.clone();
        grid.push(HEADLINE_FREQUENCY_HZ);
        grid.sort_by(f64::total_cmp);
        grid.dedup();
        for &f in &grid {
            let r = sys.response(f).ok_or_else(|| singular(f))?;
            let tf: Vec<f64> = r.sensor.iter().map(|c| c.norm()).collect();
            target_noise_asd.push(noise::budget(&g.design, f, &tf, r.ground.norm()));
        }
    }
    Ok(LoopAnalysis {
        kind: sys.kind,
        sensor_noise_transmission,
        ground_transmission,
        target_noise_asd,
        settling,
        max_pole_radius,
        poles,
        mode_contributions,
    })
}

/// Sensor-noise-only total at the target at `f` (√Σ_j (|z/v_j| ASD_j)²).
fn sensor_noise_at(g: &Generated, sys: &LoopSystem, f: f64) -> Option<f64> {
    g.design.noise.as_ref()?;
    let r = sys.response(f)?;
    let tf: Vec<f64> = r.sensor.iter().map(|c| c.norm()).collect();
    let b = noise::budget(&g.design, f, &tf, 0.0);
    let s = b.sensors.iter().map(|x| x * x).sum::<f64>().sqrt();
    (s > 0.0).then_some(s)
}

/// Analyse the modal loop and the classic baseline of a generation.
pub fn analyze(g: &Generated, options: &AnalyzeOptions) -> Result<Analysis, Error> {
    let modal_sys = closed_loop::nominal_modal(g);
    let modal = analyze_loop(g, &modal_sys, options)?;
    let classic_sys = closed_loop::classic_loop(&g.estimator.model, g);
    let classic = classic_sys
        .as_ref()
        .map(|s| analyze_loop(g, s, options))
        .transpose()?;
    let at20 = |a: &LoopAnalysis| -> Vec<f64> {
        a.sensor_noise_transmission
            .iter()
            .filter(|t| t.frequency_hz == HEADLINE_FREQUENCY_HZ)
            .map(|t| t.magnitude)
            .collect()
    };
    let transmission_ratio_20hz = match &classic {
        Some(c) => g
            .design
            .sensors
            .iter()
            .zip(at20(c).iter().zip(at20(&modal)))
            .map(|(s, (c, m))| (s.name.clone(), c / m))
            .collect(),
        None => Vec::new(),
    };
    let sensor_noise_ratio_20hz = classic_sys.as_ref().and_then(|cs| {
        let c = sensor_noise_at(g, cs, HEADLINE_FREQUENCY_HZ)?;
        let m = sensor_noise_at(g, &modal_sys, HEADLINE_FREQUENCY_HZ)?;
        Some(c / m)
    });
    Ok(Analysis {
        design: g.design.name.clone(),
        modal,
        classic,
        transmission_ratio_20hz,
        sensor_noise_ratio_20hz,
        settling_exempt: g.design.control.settling_exempt(),
    })
}

/// One loop's JSON; `exempt` per mode as [`Analysis::settling_exempt`] (the exempted modes,
/// numbered from 1, are listed under `settling_s.exempt_modes` when there are any).
fn loop_json(a: &LoopAnalysis, exempt: &[bool]) -> Value {
    let req = crate::limits::SETTLING_REQUIREMENT_S;
    let mut v = json!({
        "sensor_noise_transmission": a.sensor_noise_transmission.iter().map(|t| json!({
            "sensor": t.sensor, "frequency_hz": t.frequency_hz, "magnitude": t.magnitude,
        })).collect::<Vec<_>>(),
        "ground_transmission": a.ground_transmission.iter().map(|(f, m)| json!({
            "frequency_hz": f, "magnitude": m,
        })).collect::<Vec<_>>(),
        "target_noise_asd": a.target_noise_asd.iter().map(|n| json!({
            "frequency_hz": n.frequency_hz, "total": n.total, "sensors": n.sensors,
            "ground": n.ground,
        })).collect::<Vec<_>>(),
        "settling_s": {
            "modes": a.settling.modes,
            "target": a.settling.target,
            "requirement": req,
            "meets_requirement": a.settling.meets(exempt, req),
        },
        "max_pole_radius": a.max_pole_radius,
        "mode_contributions": a.mode_contributions.iter().map(|c| json!({
            "mode": c.mode, "sensor": c.sensor, "frequency_hz": c.frequency_hz,
            "magnitude": c.magnitude,
        })).collect::<Vec<_>>(),
    });
    let exempt_modes = super::exempt_mode_numbers(exempt);
    if !exempt_modes.is_empty() {
        v["settling_s"]["exempt_modes"] = json!(exempt_modes);
    }
    v
}

/// The JSON report (schema `modalgen/analysis/v1`). Monte-Carlo results are appended by the
/// caller under `"montecarlo"` (an array, possibly empty). Settling times that do not settle
/// in the 100 s window are `null`.
pub fn to_json(a: &Analysis, montecarlo: &[super::montecarlo::Summary]) -> Value {
    let mut v = json!({
        "schema": "modalgen/analysis/v1",
        "design": a.design,
        "modal": loop_json(&a.modal, &a.settling_exempt),
    });
    if let Some(c) = &a.classic {
        v["classic"] = loop_json(c, &a.settling_exempt);
        v["transmission_ratio_classic_over_modal_20hz"] = Value::Array(
            a.transmission_ratio_20hz
                .iter()
                .map(|(s, r)| json!({"sensor": s, "ratio": r}))
                .collect(),
        );
        v["sensor_noise_ratio_classic_over_modal_20hz"] = json!(a.sensor_noise_ratio_20hz);
    }
    v["montecarlo"] = Value::Array(montecarlo.iter().map(super::montecarlo::to_json).collect());
    v
}

fn fmt_t(t: Option<f64>) -> String {
    super::seconds_or(t, "not settled")
}

/// Human-readable table.
pub fn to_text(a: &Analysis, montecarlo: &[super::montecarlo::Summary]) -> String {
    let mut out = format!("design {}\n", a.design);
    for l in std::iter::once(&a.modal).chain(a.classic.as_ref()) {
        out += &format!(
            "\n[{}] max pole radius {:.12}\n  settling (requirement 10 s): target {}; modes {}\n",
            l.kind.as_str(),
            l.max_pole_radius,
            fmt_t(l.settling.target),
            l.settling
                .modes
                .iter()
                .enumerate()
                .map(|(i, t)| format!("{}: {}", i + 1, fmt_t(*t)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        out += "  sensor-noise transmission to the target:\n";
        for t in &l.sensor_noise_transmission {
            out += &format!(
                "    {:>8} at {:>8.3} Hz: {:.4e}\n",
                t.sensor, t.frequency_hz, t.magnitude
            );
        }
        for (f, m) in &l.ground_transmission {
            out += &format!("    {:>8} at {f:>8.3} Hz: {m:.4e}\n", "ground");
        }
        if let Some(n) = l
            .target_noise_asd
            .iter()
            .find(|n| n.frequency_hz == HEADLINE_FREQUENCY_HZ)
        {
            let sensors = n.sensors.iter().map(|x| x * x).sum::<f64>().sqrt();
            out += &format!(
                "  target noise at {:.3} Hz: sensors only {sensors:.4e} (report.md's figure; per \
                 sensor {}), ground {:.4e}, total with ground {:.4e}\n",
                n.frequency_hz,
                n.sensors
                    .iter()
                    .map(|x| format!("{x:.4e}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                n.ground,
                n.total
            );
        }
        if !l.mode_contributions.is_empty() {
            out += "  per-mode contributions at 20 Hz:\n";
            for c in l
                .mode_contributions
                .iter()
                .filter(|c| c.frequency_hz == HEADLINE_FREQUENCY_HZ)
            {
                out += &format!("    mode {} {:>8}: {:.4e}\n", c.mode, c.sensor, c.magnitude);
            }
        }
    }
    for (s, r) in &a.transmission_ratio_20hz {
        out += &format!("\nclassic/modal transmission at 20 Hz, {s}: {r:.3}");
    }
    if let Some(r) = a.sensor_noise_ratio_20hz {
        out += &format!("\nclassic/modal sensor noise at the target at 20 Hz: {r:.3}");
    }
    out += "\n";
    for m in montecarlo {
        out += &super::montecarlo::to_text(m);
    }
    out
}

/// The headline figures for report.md: settling vs the 10 s requirement, noise at
/// 20 Hz modal vs classic, and the Monte-Carlo unstable fraction at ±5 %, ±10 %, ±20 %
/// (fixed seed and trial count: reproducible in review).
#[derive(Clone, Debug)]
pub struct Headline {
    pub modal_settling: Settling,
    pub classic_settling: Option<Settling>,
    /// Per sensor `(name, modal |z/v| at 20 Hz, classic |z/v| at 20 Hz)`.
    pub transmission_20hz: Vec<(String, f64, Option<f64>)>,
    /// Total sensor-noise ASD at the target at 20 Hz, modal and classic (design tables).
    pub sensor_noise_20hz: Option<(f64, Option<f64>)>,
    /// At `HEADLINE_SPREADS`, with the design's uncertainty model.
    pub montecarlo: Vec<super::montecarlo::Summary>,
    /// The classic loop's modulus margin per actuator and where it occurs
    /// ([`classic_margins`]).
    pub classic_margins: Option<Vec<(f64, f64)>>,
    /// The same for the modal loop ([`modal_margins`]).
    pub modal_margins: Option<Vec<(f64, f64)>>,
    /// The robustness gate, tolerances and worst case (`analysis::robustness`).
    pub robustness: super::robustness::Assessment,
    /// Engage, saturation and trip runs (`analysis::engage`); `None` for an unstable loop.
    pub engage: Option<super::engage::EngageAnalysis>,
    /// What the modes' `extra` shaping does (`analysis::shaping`); empty without shaping.
    pub shaping: Vec<super::shaping::ShapingEffect>,
}

/// The frequencies of the classic margin: 400 log-spaced points, 0.05–100 Hz.
pub fn margin_grid() -> Vec<f64> {
    noise::log_grid(0.05, 100.0, 400)
}

/// Per actuator, the minimum over `margin_grid()` of the classic loop's loop-at-a-time
/// modulus margin (`closed_loop::loop_margins`), with the frequency where it occurs; `None`
/// without a classic baseline.
pub fn classic_margins(g: &Generated) -> Option<Vec<(f64, f64)>> {
    margins(g, |f| closed_loop::classic_response(g, f))
}

/// [`classic_margins`] of the modal loop: the emitted controller's MIMO response
/// (`realise::Controller::response`, estimator banks, one-sample delay, controllers, drive
/// matrix; `u = K y`, the same sign convention) broken at each actuator with the other
/// loops closed. `None` if a response cannot be computed (a singular loop).
pub fn modal_margins(g: &Generated) -> Option<Vec<(f64, f64)>> {
    margins(g, |f| g.controller.response(f))
}

fn margins(
    g: &Generated,
    response: impl Fn(f64) -> Option<nalgebra::DMatrix<Complex64>>,
) -> Option<Vec<(f64, f64)>> {
    let mut worst = vec![(f64::INFINITY, 0.0); g.controller.actuator_count];
    for f in margin_grid() {
        let h = response(f)?;
        let p = closed_loop::plant_sensor_response(&g.estimator.model, f)?;
        for (w, m) in worst.iter_mut().zip(closed_loop::loop_margins(&h, &p)?) {
            if m < w.0 {
                *w = (m, f);
            }
        }
    }
    Some(worst)
}

use crate::limits::{HEADLINE_SEED, HEADLINE_SPREADS, HEADLINE_TRIALS};

/// Compute the headline figures: settling of both loops, the 20 Hz figures, the classic
/// margins and 3 × `HEADLINE_TRIALS` Monte-Carlo trials (500 per spread, seed 1: a Wilson
/// interval ≈ ±1.5 % wide at a few % unstable; the trial count keeps `modalgen designs/*.json`,
/// which the tests run in debug builds, to a few seconds per design).
pub fn headline(
    g: &Generated,
    robustness: super::robustness::Assessment,
) -> Result<Headline, Error> {
    let a = analyze(
        g,
        &AnalyzeOptions {
            frequencies_hz: vec![HEADLINE_FREQUENCY_HZ],
            noise_grid_hz: vec![HEADLINE_FREQUENCY_HZ],
        },
    )?;
    let at20 = |l: &LoopAnalysis, j: usize| l.sensor_noise_transmission[j].magnitude;
    let transmission_20hz = g
        .design
        .sensors
        .iter()
        .enumerate()
        .map(|(j, s)| {
            (
                s.name.clone(),
                at20(&a.modal, j),
                a.classic.as_ref().map(|c| at20(c, j)),
            )
        })
        .collect();
    let total = |l: &LoopAnalysis| {
        l.target_noise_asd
            .first()
            .map(|n| n.sensors.iter().map(|x| x * x).sum::<f64>().sqrt())
    };
    let sensor_noise_20hz = total(&a.modal).map(|m| (m, a.classic.as_ref().and_then(total)));
    let montecarlo = HEADLINE_SPREADS
        .iter()
        .map(|&p| {
            super::montecarlo::run(
                g,
                &super::montecarlo::Options::for_design(
                    &g.design,
                    HEADLINE_TRIALS,
                    p,
                    HEADLINE_SEED,
                )
                .summary_only(),
                None,
            )
            .map(|(s, _)| s)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Headline {
        modal_settling: a.modal.settling,
        classic_settling: a.classic.map(|c| c.settling),
        transmission_20hz,
        sensor_noise_20hz,
        montecarlo,
        classic_margins: classic_margins(g),
        modal_margins: modal_margins(g),
        robustness,
        engage: (g.closed_loop_spectral_radius() < 1.0).then(|| super::engage::analyse(g)),
        shaping: super::shaping::effects(g)?,
    })
}
