//! Trade-off sweeps (paper §5.3, Fig. 15–16, 19–20; README.md, “Command line”): over
//! log grids of R1 and R2 (`Q2c = R1·diag(r)` with R2 the second sensor's ratio, set by
//! `EstimatorSpec::with_r2`), the design is re-synthesised (`pipeline::redesign`: DARE and
//! controllers, generation's refusals) and the loop closed with the state-space estimator
//! (equal to its banks to ~1e-9, so the banks are not re-realised per point); per point: the noise at the target at 20 Hz
//! per sensor (transmission × the sensor's ASD, or the bare transmission without a table),
//! the settling times, the 10 s mark, and the ±5 % Monte-Carlo unstable fraction.

use rayon::prelude::*;
use serde_json::{Value, json};

use super::closed_loop;
use super::montecarlo;
use super::noise;
use super::settling;
use crate::Error;
use crate::limits::HEADLINE_FREQUENCY_HZ;
use crate::pipeline::Generated;

use crate::limits::SETTLING_REQUIREMENT_S as REQUIREMENT_S;

/// Parse `A:B:N` into N log-spaced values from A to B (A, B > 0, 1 ≤ N ≤
/// `limits::MAX_GRID_POINTS`).
pub fn parse_grid(text: &str) -> Result<Vec<f64>, crate::limits::ValueError> {
    use crate::limits::MAX_GRID_POINTS;
    let parts: Vec<&str> = text.split(':').collect();
    let bad = || crate::limits::ValueError {
        allowed: format!("expected A:B:N with 0 < A, 0 < B and 1 ≤ N ≤ {MAX_GRID_POINTS}"),
        found: crate::limits::quote(text),
    };
    if parts.len() != 3 {
        return Err(bad());
    }
    let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    let n: usize = parts[2].trim().parse().map_err(|_| bad())?;
    if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite() && (1..=MAX_GRID_POINTS).contains(&n))
    {
        return Err(bad());
    }
    Ok(noise::log_grid(a, b, n))
}

#[derive(Clone, Debug)]
pub struct Options {
    pub r1: Vec<f64>,
    pub r2: Vec<f64>,
    /// Monte-Carlo trials per point at ±5 % (0: none).
    pub trials: usize,
    pub seed: u64,
}

/// One grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub r1: f64,
    pub r2: f64,
    /// `None` when the estimator DARE failed or the closed loop is unstable.
    pub max_pole_radius: Option<f64>,
    /// Noise at the target at 20 Hz per sensor (design order).
    pub noise_20hz: Vec<f64>,
    pub noise_20hz_total: f64,
    pub settling_modes: Vec<Option<f64>>,
    pub settling_target: Option<f64>,
    pub settling_worst: Option<f64>,
    pub meets_requirement: bool,
    /// ±5 % Monte-Carlo: unstable fraction and Wilson interval.
    pub unstable_fraction_5pc: Option<(f64, (f64, f64))>,
}

impl Point {
    /// A point whose estimator could not be designed or whose loop could not be analysed.
    fn failed(r1: f64, r2: f64, modes: usize) -> Point {
        Point {
            r1,
            r2,
            max_pole_radius: None,
            noise_20hz: Vec::new(),
            noise_20hz_total: f64::NAN,
            settling_modes: vec![None; modes],
            settling_target: None,
            settling_worst: None,
            meets_requirement: false,
            unstable_fraction_5pc: None,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Sweep {
    pub points: Vec<Point>,
    /// Index of the point meeting 10 s with the least total 20 Hz noise.
    pub best: Option<usize>,
    pub trials: usize,
    pub seed: u64,
}

fn point(g: &Generated, r1: f64, r2: f64, options: &Options) -> Point {
    let mut design = g.design.clone();
    design.estimator.measurement_weight = r1;
    design.estimator.measurement_ratios = design.estimator.with_r2(r2);
    match crate::pipeline::redesign(g, &design) {
        Ok(g2) => evaluate(&g2, r1, r2, options.trials, options.seed),
        Err(_) => Point::failed(r1, r2, g.modes.len()),
    }
}

/// The figures of one sweep point for a controller `g2` (estimator re-designed or a mode's
/// gain changed): closed-loop poles, noise at 20 Hz per sensor, settling, the ±5 %
/// Monte-Carlo unstable fraction (`trials` > 0).
fn evaluate(g2: &Generated, r1: f64, r2: f64, trials: usize, seed: u64) -> Point {
    let nm = g2.modes.len();
    let failed = Point::failed(r1, r2, nm);
    let sys = closed_loop::nominal_modal(g2);
    let Ok(poles) = sys.poles() else {
        return failed;
    };
    let radius = closed_loop::spectral_radius(&poles);
    if radius.is_nan() || radius >= 1.0 {
        return Point {
            max_pole_radius: Some(radius),
            ..failed
        };
    }
    let Some(resp) = sys.response(HEADLINE_FREQUENCY_HZ) else {
        return failed;
    };
    let tf: Vec<f64> = resp.sensor.iter().map(|c| c.norm()).collect();
    let noise_20hz: Vec<f64> = match &g2.design.noise {
        Some(_) => noise::budget(&g2.design, HEADLINE_FREQUENCY_HZ, &tf, 0.0).sensors,
        None => tf,
    };
    let noise_20hz_total = noise_20hz.iter().map(|x| x * x).sum::<f64>().sqrt();
    let s = settling::loop_settling(&sys, &g2.modal, &poles);
    // The worst over what the requirement covers (modes exempted by the design left out).
    let worst = s.worst_required(&g2.design.control.settling_exempt());
    let unstable_fraction_5pc = (trials > 0)
        .then(|| {
            montecarlo::run(
                g2,
                &montecarlo::Options::for_design(
                    &g2.design,
                    trials,
                    crate::limits::DEFAULT_SPREAD,
                    seed,
                )
                .summary_only(),
                None,
            )
            .ok()
            .map(|(m, _)| (m.unstable_fraction, m.wilson95))
        })
        .flatten();
    Point {
        r1,
        r2,
        max_pole_radius: Some(radius),
        noise_20hz,
        noise_20hz_total,
        settling_modes: s.modes,
        settling_target: s.target,
        settling_worst: worst,
        meets_requirement: worst.is_some_and(|t| t <= REQUIREMENT_S),
        unstable_fraction_5pc,
    }
}

/// Sweep of one mode's controller gain (README.md, “Command line”, paper §5.2): the
/// design's estimator is kept; per gain the design is regenerated with
/// `control.modes[mode].gain = gain` (the same pipeline as `modalgen DESIGN.json`, unstable
/// loops allowed and reported) and the same figures as an (R1, R2) point are computed.
#[derive(Clone, Debug)]
pub struct GainOptions {
    /// 0-based mode index.
    pub mode: usize,
    pub gains: Vec<f64>,
    pub trials: usize,
    pub seed: u64,
}

/// One gain of a [`GainSweep`]; `point.r1`/`point.r2` are the design's.
#[derive(Clone, Debug)]
pub struct GainPoint {
    pub gain: f64,
    pub point: Point,
}

#[derive(Clone, Debug)]
pub struct GainSweep {
    pub mode: usize,
    pub points: Vec<GainPoint>,
    /// Index of the gain meeting 10 s with the least total 20 Hz noise.
    pub best: Option<usize>,
    pub trials: usize,
    pub seed: u64,
}

/// Run a gain sweep (gains in parallel, results in grid order).
pub fn run_gain(g: &Generated, options: &GainOptions) -> Result<GainSweep, Error> {
    check_size(options.gains.len(), options.trials)?;
    let nm = g.modes.len();
    if options.mode >= nm {
        return Err(Error::Invalid {
            path: "--mode",
            message: format!(
                "the design has modes 1 to {nm} (1-based), found {}",
                options.mode + 1
            ),
        });
    }
    let r1 = g.design.estimator.measurement_weight;
    let r2 = g.design.estimator.r2();
    let points: Vec<GainPoint> = options
        .gains
        .par_iter()
        .map(|&gain| {
            let mut design = g.design.clone();
            let mode = &mut design.control.modes[options.mode];
            mode.gain = gain;
            // An exemption from the settling requirement is for a mode the controller leaves
            // alone (validation allows it on gain 0 only): a point that damps the mode holds
            // it to the requirement.
            if gain != 0.0 {
                mode.settling_exempt = None;
            }
            let point = match crate::generate(
                &design,
                crate::Options {
                    allow_unstable: true,
                },
            ) {
                Ok(g2) => evaluate(&g2, r1, r2, options.trials, options.seed),
                Err(_) => Point::failed(r1, r2, nm),
            };
            GainPoint { gain, point }
        })
        .collect();
    let best = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.point.meets_requirement)
        .min_by(|a, b| {
            a.1.point
                .noise_20hz_total
                .total_cmp(&b.1.point.noise_20hz_total)
        })
        .map(|(i, _)| i);
    Ok(GainSweep {
        mode: options.mode,
        points,
        best,
        trials: options.trials,
        seed: options.seed,
    })
}

fn point_json(p: &Point) -> Value {
    json!({
        "r1": p.r1, "r2": p.r2, "max_pole_radius": p.max_pole_radius,
        "noise_20hz": p.noise_20hz,
        "noise_20hz_total": if p.noise_20hz_total.is_finite() { json!(p.noise_20hz_total) } else { Value::Null },
        "settling_s": {"modes": p.settling_modes, "target": p.settling_target, "worst": p.settling_worst},
        "meets_requirement": p.meets_requirement,
        "unstable_fraction_5pc": p.unstable_fraction_5pc.map(|(f, _)| f),
        "wilson95_5pc": p.unstable_fraction_5pc.map(|(_, w)| [w.0, w.1]),
    })
}

/// `v` with `settling_exempt_modes` (1-based) when the design exempts any: `settling_s.worst`
/// and `meets_requirement` leave them out (a gain sweep holds the swept mode to the
/// requirement at every gain but 0).
fn with_exempt(mut v: Value, g: &Generated) -> Value {
    let exempt = super::exempt_mode_numbers(&g.design.control.settling_exempt());
    if !exempt.is_empty() {
        v["settling_exempt_modes"] = json!(exempt);
    }
    v
}

/// JSON of a gain sweep (schema `modalgen/gain_sweep/v1`): `mode` is 1-based; each point is
/// an (R1, R2) sweep point plus its `gain`.
pub fn gain_to_json(g: &Generated, s: &GainSweep) -> Value {
    with_exempt(
        json!({
            "schema": "modalgen/gain_sweep/v1",
            "design": g.design.name,
            "mode": s.mode + 1,
            "sensors": g.design.sensors.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
            "requirement_s": REQUIREMENT_S,
            "montecarlo": {"spread": crate::limits::DEFAULT_SPREAD, "trials": s.trials, "seed": s.seed},
            "points": s.points.iter().map(|p| {
                let mut v = point_json(&p.point);
                v["gain"] = json!(p.gain);
                v
            }).collect::<Vec<_>>(),
            "best": s.best,
        }),
        g,
    )
}

/// Text table of a gain sweep.
pub fn gain_to_text(g: &Generated, s: &GainSweep) -> String {
    let mut out = format!(
        "mode {} gain sweep (R1 {}, ratios {:?})\n{:>12} {}\n",
        s.mode + 1,
        g.design.estimator.measurement_weight,
        g.design.estimator.measurement_ratios,
        "gain",
        row_header(g)
    );
    for (i, gp) in s.points.iter().enumerate() {
        out += &format!(
            "{:>12.5e} {}{}\n",
            gp.gain,
            row(&gp.point, g.design.sensors.len()),
            if s.best == Some(i) { "  ← best" } else { "" }
        );
    }
    out
}

/// The column titles of [`row`].
fn row_header(g: &Generated) -> String {
    let noise: Vec<String> = g
        .design
        .sensors
        .iter()
        .map(|s| format!("{:>12}", format!("noise {}", s.name)))
        .collect();
    format!(
        "{} {:>12} {:>10} {:>5} {:>10}",
        noise.join(" "),
        "total",
        "settling",
        "10 s",
        "±5 % unst."
    )
}

/// One point's columns (as [`row_header`] names them, `sensors` noise columns); a point
/// whose loop is unstable or could not be designed has no noise figures: "unstable" /
/// "failed" in the total's column, "—" in the others (not NaN).
fn row(p: &Point, sensors: usize) -> String {
    let noise: Vec<String> = if p.noise_20hz.len() == sensors {
        p.noise_20hz.iter().map(|v| format!("{v:>12.4e}")).collect()
    } else {
        vec![format!("{:>12}", "—"); sensors]
    };
    let total = if p.noise_20hz_total.is_finite() {
        format!("{:>12.4e}", p.noise_20hz_total)
    } else if p.max_pole_radius.is_some_and(|r| r >= 1.0) {
        format!("{:>12}", "unstable")
    } else {
        format!("{:>12}", "failed")
    };
    format!(
        "{} {} {:>10} {:>5} {:>10}",
        noise.join(" "),
        total,
        p.settling_worst
            .map_or("—".to_string(), |t| format!("{t:.2} s")),
        if p.meets_requirement { "yes" } else { "no" },
        p.unstable_fraction_5pc
            .map_or("—".to_string(), |(f, _)| format!("{:.1} %", 100.0 * f)),
    )
}

/// A sweep of `points` grid points with `trials` Monte-Carlo trials each within
/// `limits::MAX_SWEEP_POINTS` and `limits::MAX_SWEEP_TRIALS` (checked before any work).
pub fn check_size(points: usize, trials: usize) -> Result<(), Error> {
    use crate::limits::{MAX_SWEEP_POINTS, MAX_SWEEP_TRIALS};
    if points == 0 || points > MAX_SWEEP_POINTS {
        return Err(Error::Invalid {
            path: "sweep",
            message: format!(
                "a sweep must have 1 to {MAX_SWEEP_POINTS} grid points (0.1–1 s each), found \
                 {points}"
            ),
        });
    }
    if points.saturating_mul(trials) > MAX_SWEEP_TRIALS {
        return Err(Error::Invalid {
            path: "--trials",
            message: format!(
                "a sweep may run at most {MAX_SWEEP_TRIALS} Monte-Carlo trials in all (~1 ms \
                 each): {points} points × {trials} trials is {}; lower --trials or the grid",
                points.saturating_mul(trials)
            ),
        });
    }
    Ok(())
}

/// Run the sweep (points in parallel, results in grid order: R1 outer, R2 inner).
pub fn run(g: &Generated, options: &Options) -> Result<Sweep, Error> {
    check_size(
        options.r1.len().saturating_mul(options.r2.len()),
        options.trials,
    )?;
    let grid: Vec<(f64, f64)> = options
        .r1
        .iter()
        .flat_map(|&a| options.r2.iter().map(move |&b| (a, b)))
        .collect();
    let points: Vec<Point> = grid
        .par_iter()
        .map(|&(a, b)| point(g, a, b, options))
        .collect();
    let best = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.meets_requirement)
        .min_by(|a, b| a.1.noise_20hz_total.total_cmp(&b.1.noise_20hz_total))
        .map(|(i, _)| i);
    Ok(Sweep {
        points,
        best,
        trials: options.trials,
        seed: options.seed,
    })
}

pub fn to_json(g: &Generated, s: &Sweep) -> Value {
    with_exempt(
        json!({
            "schema": "modalgen/sweep/v1",
            "design": g.design.name,
            "sensors": g.design.sensors.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
            "requirement_s": REQUIREMENT_S,
            "montecarlo": {"spread": crate::limits::DEFAULT_SPREAD, "trials": s.trials, "seed": s.seed},
            "points": s.points.iter().map(point_json).collect::<Vec<_>>(),
            "best": s.best,
        }),
        g,
    )
}

pub fn to_text(g: &Generated, s: &Sweep) -> String {
    let mut out = format!("{:>10} {:>10} {}\n", "R1", "R2", row_header(g));
    for (i, p) in s.points.iter().enumerate() {
        out += &format!(
            "{:>10.4e} {:>10.4e} {}{}\n",
            p.r1,
            p.r2,
            row(p, g.design.sensors.len()),
            if s.best == Some(i) { "  ← best" } else { "" }
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An unstable or failed point prints words in the total's column, "—" in the sensors',
    /// aligned with a stable row (the gain sweep printed a bare, misaligned `NaN`).
    #[test]
    fn unstable_and_failed_rows_are_labelled_and_aligned() {
        let stable = Point {
            max_pole_radius: Some(0.99),
            noise_20hz: vec![1.7e-20, 3.5e-20],
            noise_20hz_total: 3.9e-20,
            settling_worst: Some(9.5),
            meets_requirement: true,
            ..Point::failed(0.04, 500.0, 6)
        };
        let unstable = Point {
            max_pole_radius: Some(1.0001),
            ..Point::failed(0.04, 500.0, 6)
        };
        let failed = Point::failed(0.04, 500.0, 6);
        let nan = Point {
            max_pole_radius: Some(f64::NAN),
            ..Point::failed(0.04, 500.0, 6)
        };
        let rows: Vec<String> = [&stable, &unstable, &failed, &nan]
            .iter()
            .map(|p| row(p, 2))
            .collect();
        assert!(rows.iter().all(|r| !r.contains("NaN")), "{rows:?}");
        assert!(
            rows[1].contains("unstable") && rows[2].contains("failed"),
            "{rows:?}"
        );
        let width = |r: &String| r.chars().count();
        assert!(
            rows.iter().all(|r| width(r) == width(&rows[0])),
            "{rows:#?}"
        );
    }
}
