//! Trade-off sweeps (paper §5.3, Fig. 15–16, 19–20; DESIGN.md §3 "Trade-off tools"): over
//! log grids of R1 and R2 (`Q2c = R1·diag(1, R2, R2, …)`), the estimator is re-designed
//! (DARE) and the loop closed with the state-space estimator (equal to its banks to ~1e-9,
//! so the banks are not re-realised per point); per point: the noise at the target at 20 Hz
//! per sensor (transmission × the sensor's ASD, or the bare transmission without a table),
//! the settling times, the 10 s mark, and the ±5 % Monte-Carlo unstable fraction.

use rayon::prelude::*;
use serde_json::{Value, json};

use super::closed_loop;
use super::montecarlo;
use super::noise;
use super::report::HEADLINE_FREQUENCY_HZ;
use super::settling;
use crate::Error;
use crate::estimator;
use crate::pipeline::Generated;

/// The settling requirement (paper §5.1): 10 s.
pub const REQUIREMENT_S: f64 = 10.0;

/// Parse `A:B:N` into N log-spaced values from A to B (A, B > 0, N ≥ 1).
pub fn parse_grid(text: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let bad = || format!("expected A:B:N with 0 < A, 0 < B and N ≥ 1, found {text:?}");
    if parts.len() != 3 {
        return Err(bad());
    }
    let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    let n: usize = parts[2].trim().parse().map_err(|_| bad())?;
    if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite() && n >= 1) {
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
    for (j, r) in design.estimator.measurement_ratios.iter_mut().enumerate() {
        *r = if j == 0 { 1.0 } else { r2 };
    }
    let nm = g.modes.len();
    let failed = Point {
        r1,
        r2,
        max_pole_radius: None,
        noise_20hz: Vec::new(),
        noise_20hz_total: f64::NAN,
        settling_modes: vec![None; nm],
        settling_target: None,
        settling_worst: None,
        meets_requirement: false,
        unstable_fraction_5pc: None,
    };
    let (q1, q2) = estimator::sampled_weights(&design, nm);
    let Ok(est) = estimator::design(g.estimator.model.clone(), q1, q2) else {
        return failed;
    };
    let mut g2 = g.clone();
    g2.design = design;
    g2.estimator = est;
    let sys = closed_loop::nominal_modal(&g2);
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
    let noise_20hz: Vec<f64> = match &g.design.noise {
        Some(_) => noise::budget(&g.design, HEADLINE_FREQUENCY_HZ, &tf, 0.0).sensors,
        None => tf,
    };
    let noise_20hz_total = noise_20hz.iter().map(|x| x * x).sum::<f64>().sqrt();
    let s = settling::loop_settling(&sys, &g2.modal, &poles);
    let worst = s.worst();
    let unstable_fraction_5pc = (options.trials > 0)
        .then(|| {
            montecarlo::run(
                &g2,
                &montecarlo::Options::new(options.trials, 0.05, options.seed),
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

/// Run the sweep (points in parallel, results in grid order: R1 outer, R2 inner).
pub fn run(g: &Generated, options: &Options) -> Result<Sweep, Error> {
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
    json!({
        "schema": "modalgen/sweep/v1",
        "design": g.design.name,
        "sensors": g.design.sensors.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "requirement_s": REQUIREMENT_S,
        "montecarlo": {"spread": 0.05, "trials": s.trials, "seed": s.seed},
        "points": s.points.iter().map(|p| json!({
            "r1": p.r1, "r2": p.r2, "max_pole_radius": p.max_pole_radius,
            "noise_20hz": p.noise_20hz,
            "noise_20hz_total": if p.noise_20hz_total.is_finite() { json!(p.noise_20hz_total) } else { Value::Null },
            "settling_s": {"modes": p.settling_modes, "target": p.settling_target, "worst": p.settling_worst},
            "meets_requirement": p.meets_requirement,
            "unstable_fraction_5pc": p.unstable_fraction_5pc.map(|(f, _)| f),
            "wilson95_5pc": p.unstable_fraction_5pc.map(|(_, w)| [w.0, w.1]),
        })).collect::<Vec<_>>(),
        "best": s.best,
    })
}

pub fn to_text(g: &Generated, s: &Sweep) -> String {
    let names: Vec<&str> = g.design.sensors.iter().map(|s| s.name.as_str()).collect();
    let mut out = format!(
        "{:>10} {:>10} {} {:>12} {:>10} {:>5} {:>10}\n",
        "R1",
        "R2",
        names
            .iter()
            .map(|n| format!("{:>12}", format!("noise {n}")))
            .collect::<Vec<_>>()
            .join(" "),
        "total",
        "settling",
        "10 s",
        "±5 % unst."
    );
    for (i, p) in s.points.iter().enumerate() {
        out += &format!(
            "{:>10.4e} {:>10.4e} {} {:>12.4e} {:>10} {:>5} {:>10}{}\n",
            p.r1,
            p.r2,
            p.noise_20hz
                .iter()
                .map(|v| format!("{v:>12.4e}"))
                .collect::<Vec<_>>()
                .join(" "),
            p.noise_20hz_total,
            p.settling_worst
                .map_or("—".to_string(), |t| format!("{t:.2} s")),
            if p.meets_requirement { "yes" } else { "no" },
            p.unstable_fraction_5pc
                .map_or("—".to_string(), |(f, _)| format!("{:.1} %", 100.0 * f)),
            if s.best == Some(i) { "  ← best" } else { "" }
        );
    }
    out
}
