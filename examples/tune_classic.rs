//! How the classic baselines were chosen (paper §3.4: "the gain is then adjusted to provide a
//! 10 seconds settling time to an impulse excitation"), so that the modal-vs-classic
//! comparison is against a competently tuned classic loop, not a strawman:
//! `cargo run --release --example tune_classic -- examples/designs/triple_xp.json`.
//!
//! Structure (kept from the design file): per DOF one collocated velocity-damping filter
//! `zpk([0],[f_r;f_r],k,"n")`: a zero at 0 Hz (velocity feedback below f_r) and a double
//! roll-off pole at f_r. Searched: f_r on a grid and the gain of every classic entry on a
//! log grid. Accepted: closed loop stable, every mode and the target settle within 10 s
//! (docs/method.md, `analysis::settling::loop_settling`), and in every loop (broken at its
//! actuator, the others closed) a modulus margin min |1 + L| ≥ 0.5 on 0.05–100 Hz
//! (`closed_loop::loop_margins`: gain margin ≥ 6 dB, phase margin ≥ 29°). Among the accepted: the least total
//! sensor-noise ASD at the target at 20 Hz. Prints the best filters per f_r.

use modalgen::analysis::{closed_loop, noise, settling};
use modalgen::banks::Role;
use modalgen::pipeline::Generated;

struct Eval {
    worst: Option<f64>,
    radius: f64,
    margin: f64,
    noise_20hz: f64,
    per_sensor: Vec<f64>,
}

fn with_classic(g: &Generated, designs: &[String]) -> Generated {
    let mut g2 = g.clone();
    let fs = g.design.sample_rate_hz;
    let mut k = 0;
    for b in g2.controller.banks.iter_mut() {
        if b.role == Role::Classic {
            let factors = modalgen::foton::parse_design_factors(&designs[k]).unwrap();
            b.cascade = modalgen::discrete::foton_cascade_factors(&factors, fs).unwrap();
            b.design = Some(designs[k].clone());
            k += 1;
        }
    }
    g2
}

/// `bound`: skip the (costlier) margin and settling when the 20 Hz noise is not below it.
fn evaluate(g: &Generated, margin_grid: &[f64], bound: f64) -> Eval {
    let sys = closed_loop::classic_loop(&g.estimator.model, g).unwrap();
    let poles = sys.poles().unwrap();
    let radius = closed_loop::spectral_radius(&poles);
    let mut e = Eval {
        worst: None,
        radius,
        margin: 0.0,
        noise_20hz: f64::INFINITY,
        per_sensor: Vec::new(),
    };
    if radius >= 1.0 {
        return e;
    }
    let r = sys.response(20.0).unwrap();
    let tf: Vec<f64> = r.sensor.iter().map(|c| c.norm()).collect();
    let b = noise::budget(&g.design, 20.0, &tf, 0.0);
    e.noise_20hz = b.sensors.iter().map(|x| x * x).sum::<f64>().sqrt();
    e.per_sensor = b.sensors;
    if e.noise_20hz >= bound {
        return e;
    }
    e.margin = margin_grid
        .iter()
        .map(|&f| {
            let h = closed_loop::classic_response(g, f).unwrap();
            let p = closed_loop::plant_sensor_response(&g.estimator.model, f).unwrap();
            closed_loop::loop_margins(&h, &p)
                .unwrap()
                .into_iter()
                .fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min);
    if e.margin < 0.5 {
        return e;
    }
    e.worst = settling::loop_settling(&sys, &g.modal, &poles).worst();
    e
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("examples/designs/triple_xp.json".into());
    let d = modalgen::design::load(std::path::Path::new(&path)).unwrap();
    let mut g = modalgen::generate(&d, Default::default()).unwrap();
    // CLASSIC="design 1|design 2": evaluate these filters instead of the design's.
    if let Ok(c) = std::env::var("CLASSIC") {
        let designs: Vec<String> = c.split('|').map(str::to_string).collect();
        g = with_classic(&g, &designs);
    }
    let n_classic = d.classic.len();
    assert!(n_classic > 0, "{path}: no classic baseline");
    let current: Vec<String> = g
        .controller
        .banks
        .iter()
        .filter(|b| b.role == Role::Classic)
        .map(|b| b.design.clone().unwrap_or_default())
        .collect();
    let margin_grid = noise::log_grid(0.05, 100.0, 400);
    let e = evaluate(&g, &margin_grid, f64::INFINITY);
    println!(
        "current {current:?}: radius {:.9}, worst settling {:?}, margin {:.3}, 20 Hz noise {:.4e} {:?}",
        e.radius, e.worst, e.margin, e.noise_20hz, e.per_sensor
    );
    if std::env::var("DIAG").is_ok() {
        let mut worst = (f64::INFINITY, 0.0);
        for &f in &margin_grid {
            let h = closed_loop::classic_response(&g, f).unwrap();
            let p = closed_loop::plant_sensor_response(&g.estimator.model, f).unwrap();
            let m = closed_loop::loop_margins(&h, &p)
                .unwrap()
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            if m < worst.0 {
                worst = (m, f);
            }
        }
        println!("margin minimum {:.3} at {:.3} Hz", worst.0, worst.1);
        let sys = closed_loop::classic_loop(&g.estimator.model, &g).unwrap();
        let poles = sys.poles().unwrap();
        println!("{:?}", settling::loop_settling(&sys, &g.modal, &poles));
        for p in poles.iter().filter(|p| p.norm() > 0.9999) {
            let f = p.arg() * g.design.sample_rate_hz / (2.0 * std::f64::consts::PI);
            let tau = -1.0 / (p.norm().ln() * g.design.sample_rate_hz);
            println!("pole {f:.4} Hz tau {tau:.2} s");
        }
        return;
    }
    // Gains: log grid around the current ones, 1/10 to 100×, 8 points per decade.
    let base: Vec<f64> = d
        .classic
        .iter()
        .map(|c| {
            let s = &c.design;
            let i = s.rfind("],").unwrap() + 2;
            let j = s[i..].find(',').unwrap() + i;
            s[i..j].parse::<f64>().unwrap()
        })
        .collect();
    // Per entry: gain factors over the design's gain (8 per decade), and the x loops may
    // carry a lag (low-frequency boost: pole f_p, zero f_z > f_p) to reach the lowest
    // pendulum mode with less gain at 20 Hz.
    let factor_range = |k: usize| -> Vec<f64> {
        let (lo, hi) = if n_classic > 1 && k == 1 {
            (-8, 16)
        } else {
            (-8, 32)
        };
        (lo..=hi).map(|j| 10f64.powf(j as f64 / 8.0)).collect()
    };
    let factor_sets: Vec<Vec<f64>> = (0..n_classic).map(factor_range).collect();
    let boosts: [Option<(f64, f64)>; 8] = [
        None,
        Some((0.3, 1.0)),
        Some((0.3, 3.0)),
        Some((0.3, 10.0)),
        Some((0.5, 2.0)),
        Some((0.5, 5.0)),
        Some((1.0, 3.0)),
        Some((1.0, 10.0)),
    ];
    let mut overall: Option<(f64, Vec<String>)> = None;
    for (boost, &fr) in boosts
        .iter()
        .flat_map(|b| [10.0, 15.0, 20.0].iter().map(move |f| (*b, f)))
    {
        let order = 2;
        let poles = vec![format!("{fr}"); order].join(";");
        let mut best: Option<(f64, Vec<String>, Eval)> = None;
        let mut idx = vec![0usize; n_classic];
        loop {
            let designs: Vec<String> = (0..n_classic)
                .map(|k| {
                    let gain = base[k] * factor_sets[k][idx[k]];
                    match boost {
                        Some((fp, fz)) if k == 0 => {
                            format!("zpk([0;{fz}],[{fp};{poles}],{},\"n\")", sig4(gain))
                        }
                        _ => format!("zpk([0],[{poles}],{},\"n\")", sig4(gain)),
                    }
                })
                .collect();
            let g2 = with_classic(&g, &designs);
            let e = evaluate(
                &g2,
                &margin_grid,
                best.as_ref().map_or(f64::INFINITY, |b| b.0),
            );
            let ok = e.radius < 1.0 && e.worst.is_some_and(|t| t <= 10.0) && e.margin >= 0.5;
            if ok && best.as_ref().is_none_or(|b| e.noise_20hz < b.0) {
                best = Some((e.noise_20hz, designs, e));
            }
            // Next grid point.
            let mut k = 0;
            while k < n_classic {
                idx[k] += 1;
                if idx[k] < factor_sets[k].len() {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
            if k == n_classic {
                break;
            }
        }
        match best {
            Some((n, designs, e)) => {
                println!(
                    "boost {boost:?}, f_r {fr} Hz: best {designs:?}: worst settling {:.2} s, margin {:.3}, radius {:.9}, 20 Hz noise {n:.4e} {:?}",
                    e.worst.unwrap(),
                    e.margin,
                    e.radius,
                    e.per_sensor
                );
                if overall.as_ref().is_none_or(|o| n < o.0) {
                    overall = Some((n, designs));
                }
            }
            None => println!("boost {boost:?}, f_r {fr} Hz: nothing meets 10 s with margin ≥ 0.5"),
        }
    }
    if let Some((n, designs)) = overall {
        println!("overall best: {designs:?} (20 Hz sensor noise {n:.4e})");
    }
}

/// Four significant digits (design strings stay readable).
fn sig4(x: f64) -> String {
    let e = x.abs().log10().floor() as i32;
    let scale = 10f64.powi(3 - e);
    let r = (x * scale).round() / scale;
    format!("{r}")
}
