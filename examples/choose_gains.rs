//! Choose the modal gains of a design by the paper's §5.2 procedure, automated:
//!
//! 1. raise/lower gains (coordinate search on a log scale) until every mode and the target
//!    settle within the requirement (10 s, docs/method.md);
//! 2. then, mode by mode, lower the gain of the largest contributor to sensor noise at the
//!    target (20 Hz) and raise the others, keeping every settling time within 10 s, as long
//!    as the noise at the target falls.
//!
//! Usage: `cargo run --release --example choose_gains -- examples/designs/triple_xp.json`
//! Prints the chosen gains; it does not edit the design file.

use modalgen::design::Design;

use modalgen::limits::SETTLING_REQUIREMENT_S as REQUIREMENT_S;

struct Eval {
    worst_settling: f64,
    noise: f64,
}

fn evaluate(design: &Design) -> Option<Eval> {
    let g = modalgen::generate(design, Default::default()).ok()?;
    let s = modalgen::analysis::settling(&g);
    let worst = s
        .modes
        .iter()
        .chain([&s.target])
        .map(|t| t.unwrap_or(1e3))
        .fold(0.0, f64::max);
    let cascades = g.controller_cascades();
    let tf = modalgen::analysis::sensor_noise_transmission(&g, 20.0, |f| {
        modalgen::realise::direct_response(&g.estimator, &cascades, &g.controller.drive, f)
    })?;
    let asd = |name: &str| {
        design
            .noise
            .as_ref()
            .and_then(|n| n.sensors.get(name))
            .map(|t| interp_loglog(&t.frequency_hz, &t.asd, 20.0))
            .unwrap_or(1.0)
    };
    let noise = tf
        .iter()
        .zip(&design.sensors)
        .map(|(m, s)| (m * asd(&s.name)).powi(2))
        .sum::<f64>()
        .sqrt();
    Some(Eval {
        worst_settling: worst,
        noise,
    })
}

/// Slowest decay rate (1/s) of the state-feedback loop (plant + modal controllers fed by the
/// true modal displacements): by the separation principle (paper Eq. 5.6) the closed loop's
/// other poles are the estimator's. A fast proxy for settling during the search.
fn state_feedback_decay(design: &Design) -> Option<f64> {
    let g = modalgen::generate(design, Default::default()).ok()?;
    let model = &g.estimator.model;
    let np = model.state_count();
    let nm = np / 2;
    let cascades = g.controller_cascades();
    let ss: Vec<_> = cascades
        .iter()
        .map(modalgen::realise::cascade_state_space)
        .collect();
    let n = np + ss.iter().map(|s| s.a_minus_identity.nrows()).sum::<usize>();
    let mut a = nalgebra::DMatrix::zeros(n, n);
    a.view_mut((0, 0), (np, np))
        .copy_from(&model.a_minus_identity);
    let mut f_rows = nalgebra::DMatrix::zeros(nm, n);
    let mut off = np;
    for (i, s) in ss.iter().enumerate() {
        let k = s.a_minus_identity.nrows();
        a.view_mut((off, off), (k, k))
            .copy_from(&s.a_minus_identity);
        for r in 0..k {
            a[(off + r, 2 * i)] += s.b[(r, 0)];
        }
        for j in 0..k {
            f_rows[(i, off + j)] = s.c[(0, j)];
        }
        f_rows[(i, 2 * i)] += s.d[(0, 0)];
        off += k;
    }
    let bu = &model.b * &g.controller.drive * f_rows;
    let mut top = a.view_mut((0, 0), (np, n));
    top += bu;
    let poles = modalgen::realise::closed_loop_poles(&a).ok()?;
    let fs = design.sample_rate_hz;
    Some(
        poles
            .iter()
            .map(|p| -p.norm().ln() * fs)
            .fold(f64::INFINITY, f64::min),
    )
}

fn interp_loglog(f: &[f64], a: &[f64], x: f64) -> f64 {
    if x <= f[0] {
        return a[0];
    }
    for k in 1..f.len() {
        if x <= f[k] {
            let t = (x.ln() - f[k - 1].ln()) / (f[k].ln() - f[k - 1].ln());
            return (a[k - 1].ln() + t * (a[k].ln() - a[k - 1].ln())).exp();
        }
    }
    a[a.len() - 1]
}

fn with_gains(design: &Design, gains: &[f64]) -> Design {
    let mut d = design.clone();
    for (m, g) in d.control.modes.iter_mut().zip(gains) {
        m.gain = *g;
    }
    d
}

/// Coordinate search on a log scale: for each step factor, multiply or divide one gain at a
/// time and keep the change whenever `better(trial)` says so, until no single change helps.
fn coordinate_search(
    gains: &mut Vec<f64>,
    factors: &[f64],
    mut better: impl FnMut(&[f64]) -> bool,
    mut done: impl FnMut() -> bool,
) {
    for &factor in factors {
        let mut improved = true;
        while improved && !done() {
            improved = false;
            for i in 0..gains.len() {
                for f in [factor, 1.0 / factor] {
                    let mut trial = gains.clone();
                    trial[i] *= f;
                    if better(&trial) {
                        *gains = trial;
                        improved = true;
                    }
                }
            }
        }
    }
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: choose_gains DESIGN.json");
    let design = modalgen::design::load(std::path::Path::new(&path)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let mut gains: Vec<f64> = design.control.modes.iter().map(|m| m.gain).collect();
    let start = evaluate(&with_gains(&design, &gains)).expect("initial design fails");
    println!(
        "start: worst {:.2} s, noise {:.3e}, gains {gains:?}",
        start.worst_settling, start.noise
    );

    // Phase 0 (fast proxy): maximise the slowest state-feedback decay rate.
    let mut decay = state_feedback_decay(&with_gains(&design, &gains)).unwrap_or(0.0);
    coordinate_search(
        &mut gains,
        &[2.0, 1.4, 1.15, 1.05],
        |trial| match state_feedback_decay(&with_gains(&design, trial)) {
            Some(d) if d > decay * (1.0 + 1e-4) => {
                decay = d;
                true
            }
            _ => false,
        },
        || false,
    );
    println!("proxy: slowest state-feedback decay {decay:.4}/s, gains {gains:?}");
    let mut best = evaluate(&with_gains(&design, &gains)).expect("proxy design fails");
    println!(
        "after proxy: worst {:.2} s, noise {:.3e}",
        best.worst_settling, best.noise
    );

    // Phase 1: settle everything within the requirement (minimise the worst settling time).
    let worst = std::cell::Cell::new(best.worst_settling);
    coordinate_search(
        &mut gains,
        &[2.0, 1.4, 1.15],
        |trial| match evaluate(&with_gains(&design, trial)) {
            Some(e) if e.worst_settling < worst.get() - 1e-3 => {
                println!(
                    "settle: worst {:.2} s noise {:.3e} gains {trial:?}",
                    e.worst_settling, e.noise
                );
                worst.set(e.worst_settling);
                best = e;
                true
            }
            _ => false,
        },
        || worst.get() <= 0.95 * REQUIREMENT_S,
    );

    // Phase 2: lower the noise at the target while every response still settles in time.
    let noise = std::cell::Cell::new(best.noise);
    coordinate_search(
        &mut gains,
        &[1.4, 1.15, 1.05],
        |trial| match evaluate(&with_gains(&design, trial)) {
            Some(e)
                if e.worst_settling <= 0.98 * REQUIREMENT_S
                    && e.noise < noise.get() * (1.0 - 1e-4) =>
            {
                println!(
                    "noise: worst {:.2} s noise {:.3e} gains {trial:?}",
                    e.worst_settling, e.noise
                );
                noise.set(e.noise);
                best = e;
                true
            }
            _ => false,
        },
        || false,
    );
    println!(
        "final: worst {:.2} s, noise at 20 Hz {:.3e}",
        best.worst_settling, best.noise
    );
    println!(
        "gains: {:?}",
        gains.iter().map(|g| format!("{g:.4e}")).collect::<Vec<_>>()
    );
}
