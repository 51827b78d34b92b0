//! Monte-Carlo robustness (docs/method.md#analysis-definitions, paper §5.4, Fig. 17).
//!
//! Each trial draws a [`Mismatch`] (`analysis::mismatch`, docs/method.md#robustness): every
//! selected stage parameter of the design's family (`Parameter::stage_parameters`; for
//! `x_pitch` mass, pitch inertia, wire length, both break-offs, wire half-separation, wire
//! radius, Young's modulus; gravity, wire count, the splay cosine, d_s and ζ stay nominal),
//! sensor and actuator calibration × an independent U[1 − p, 1 + p] factor, and an
//! extra drive delay of 0…N samples; it rebuilds the plant (`plant::pendulum_matrices`,
//! modes, modal model, ZOH) and closes the NOMINAL controller and estimator around it. The
//! perturbed plant is simulated in its own modal coordinates: the controller reads the
//! perturbed plant's sensors (`C_y Φ'`) and drives its actuators (`Φ'ᵀ B_u`). Unstable means
//! closed-loop max |λ| ≥ 1 (a perturbed plant whose stiffness is no longer positive definite
//! counts as unstable).
//!
//! The stability decision (issue 15): unless the trial's poles or settling times are wanted,
//! the closed-loop eigenvalues come from `numerics::eigenvalues_until` (Householder–
//! Hessenberg + Francis double-shift QR, Golub & Van Loan Alg. 7.4.2/7.5.1, LAPACK `dlahqr`
//! for eigenvalues only), which stops at the first deflated eigenvalue with
//! `|λ| > 1 + DECISION_MARGIN` (unstable). A trial is stable when every eigenvalue has
//! `|λ| < 1 − DECISION_MARGIN`; `|λ| − 1 = (2 Re μ + |μ|²) / (|1 + μ| + 1)` for `λ = 1 + μ`
//! (the loop is stored as `A − I`), without cancellation. Anything else (a pole within the
//! margin of the unit circle, no convergence) is decided as before, by faer's eigenvalues
//! (`LoopSystem::poles`) and `max |λ| ≥ 1`. That outside the margin both decide alike is
//! measured, not proven: both routines are backward stable on the same balanced matrix,
//! but the first-order bound κ ε ‖A − I‖ on their difference (κ the outermost pole's
//! condition number, up to 5e6 on the shipped loops, ‖A − I‖ up to ~10) reaches ~1e-8.
//! The margin is ten times that; measured, the two differ by less than 1e-15 in `|λ|` on
//! the shipped designs (tests/montecarlo_decision.rs asserts < 1e-11 trial by trial;
//! `examples/montecarlo_decision.rs` reports the largest difference and the trials within
//! the margin).
//! With [`Options::exact_radius`] (tune, which ranks candidates by the unstable trials'
//! radii) an unstable trial's radius is faer's, and so is that of the stable trials whose
//! fast radius is within `2 · DECISION_MARGIN` of the largest one (so the largest stable
//! radius is faer's too); without it an unstable trial's radius is that of the first
//! eigenvalue found outside the margin, a lower bound of `max |λ|`.
//!
//! Reproducibility: trial t's draws depend only on (seed, t) and are paired across parameter
//! subsets (`Mismatch::draw`); trials run in parallel (rayon), are collected in order and
//! summed sequentially: the results do not depend on the number of threads.

use num_complex::Complex64;
use rayon::prelude::*;
use serde_json::{Value, json};

use super::mismatch::{self, Coordinate, Mismatch};
use super::{closed_loop, settling};
use crate::Error;
use crate::design::{PendulumSpec, PlantSpec};
use crate::limits::HEADLINE_FREQUENCY_HZ;
use crate::numerics::Deflation;
use crate::pipeline::Generated;
use crate::sos::Cascade;

pub use super::mismatch::perturbed_models;
pub use crate::design::Parameter;

/// Monte-Carlo options.
#[derive(Clone, Debug)]
pub struct Options {
    pub trials: usize,
    /// p in U[1 − p, 1 + p], 0 ≤ p < 1.
    pub spread: f64,
    pub seed: u64,
    /// The parameters perturbed; a run keeps those the plant has (`Parameter::within`).
    pub parameters: Vec<Parameter>,
    /// N of the extra drive delay 0…N samples (with `Parameter::ExtraDelaySamples`).
    pub max_extra_delay_samples: usize,
    /// Also compute the settling times of every stable trial (≈ 0.1–0.2 s per trial).
    pub settling: bool,
    /// Keep every trial's closed-loop poles (for the pole map).
    pub keep_poles: bool,
    /// `Trial::max_pole_radius` of every unstable trial, and the largest of the stable
    /// trials, from faer's eigenvalues as before issue 15 (module docs); off, an unstable
    /// trial's radius is only a lower bound ≥ 1 (the summary does not use it).
    pub exact_radius: bool,
}

impl Options {
    /// The paper's model: every stage parameter (of the plant's family, when run), no
    /// calibration error, no extra delay.
    pub fn new(trials: usize, spread: f64, seed: u64) -> Options {
        Options {
            trials,
            spread,
            seed,
            parameters: Parameter::STAGE.to_vec(),
            max_extra_delay_samples: 0,
            settling: false,
            keep_poles: false,
            exact_radius: true,
        }
    }

    /// The design's uncertainty model (`robustness.parameters`, narrowed to the parameters
    /// of its family, and `robustness.max_extra_delay_samples`) at another trial count,
    /// spread and seed.
    pub fn for_design(
        design: &crate::design::Design,
        trials: usize,
        spread: f64,
        seed: u64,
    ) -> Options {
        Options {
            parameters: Parameter::within(&design.robustness.parameters, design.dofs()),
            max_extra_delay_samples: design.robustness.max_extra_delay_samples,
            ..Options::new(trials, spread, seed)
        }
    }

    /// The design's robustness gate (`robustness`).
    pub fn gate(design: &crate::design::Design) -> Options {
        let r = &design.robustness;
        Options::for_design(design, r.trials, r.spread, r.seed)
    }

    /// These options with `exact_radius` off: for callers that use only the [`Summary`].
    pub fn summary_only(self) -> Options {
        Options {
            exact_radius: false,
            ..self
        }
    }
}

/// Half-width of the band around the unit circle, in `|λ|`, within which the fast stability
/// decision defers to faer's eigenvalues (module docs).
pub const DECISION_MARGIN: f64 = 1e-7;

/// The fast stability decision of a loop (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// Every `|λ| < 1 − DECISION_MARGIN`; the largest `|λ|`.
    Stable(f64),
    /// An eigenvalue with `|λ| > 1 + DECISION_MARGIN` (the first found): its `|λ|`.
    Unstable(f64),
    /// Within the margin, or the iteration did not converge: ask faer.
    Undecided,
}

/// `|λ| − 1` for `λ = 1 + μ`: `(2 Re μ + |μ|²) / (|1 + μ| + 1)`, without cancellation near
/// λ = 1, where the decision is made (near λ = −1 it cancels, to ~1e-15: harmless against
/// the margin).
/// (`|1 + μ|` as a plain square root: the loop's `|μ|` is far from overflow, and `hypot`
/// costs more than the whole test.)
fn excess(mu: Complex64) -> f64 {
    (2.0 * mu.re + mu.norm_sqr()) / (modulus(1.0 + mu) + 1.0)
}

fn modulus(z: Complex64) -> f64 {
    z.norm_sqr().sqrt()
}

/// The fast stability decision of `sys` (module docs): the Francis QR eigenvalues of
/// `A − I`, stopped at the first one with `|λ| > 1 + DECISION_MARGIN`.
pub fn decide(sys: &closed_loop::LoopSystem) -> Decision {
    let mut beyond = |mu: Complex64| excess(mu) > DECISION_MARGIN;
    match crate::numerics::eigenvalues_until(&sys.a_minus_identity, &mut beyond) {
        Ok(Deflation::Stopped(mu)) => Decision::Unstable(modulus(1.0 + mu)),
        Ok(Deflation::All(mus)) if mus.iter().all(|&m| excess(m) < -DECISION_MARGIN) => {
            Decision::Stable(mus.iter().fold(0.0f64, |r, m| r.max(modulus(1.0 + m))))
        }
        _ => Decision::Undecided,
    }
}

/// One trial's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// The plant of this trial (factors of 1 for parameters not selected).
    pub mismatch: Mismatch,
    /// max |λ| of the closed loop. For an unstable trial decided by the fast decision
    /// without [`Options::exact_radius`] it is the `|λ|` of the first eigenvalue found
    /// outside the margin: a lower bound of max |λ|, and above `1 + DECISION_MARGIN`.
    pub max_pole_radius: f64,
    pub stable: bool,
    /// |z / v_j| at 20 Hz per sensor (stable trials).
    pub noise_20hz: Vec<f64>,
    /// Worst settling time (stable trials, `settling` on) over what the requirement covers
    /// (modes exempted by `control.modes[i].settling_exempt` left out): `Some(None)` = not
    /// settled.
    pub settling_worst: Option<Option<f64>>,
    pub poles: Vec<Complex64>,
}

/// Quantiles (5 %, 50 %, 95 %) of a sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantiles {
    pub count: usize,
    pub p05: f64,
    pub median: f64,
    pub p95: f64,
}

fn quantiles(mut v: Vec<f64>) -> Option<Quantiles> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Some(Quantiles {
        count: v.len(),
        p05: q(0.05),
        median: q(0.5),
        p95: q(0.95),
    })
}

/// The parameter that accompanies instability: point-biserial correlation between the
/// signed deviation `factor − 1` and the unstable indicator.
#[derive(Clone, Debug, PartialEq)]
pub struct Culprit {
    /// `M2 mass`, `sensor M1_X gain`, `extra delay`.
    pub parameter: String,
    pub correlation: f64,
    /// Mean (factor − 1)/spread over the unstable trials (for the delay: samples / N).
    pub mean_deviation_unstable: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub spread: f64,
    pub trials: usize,
    pub seed: u64,
    pub parameters: Vec<Parameter>,
    pub max_extra_delay_samples: usize,
    pub unstable: usize,
    pub unstable_fraction: f64,
    pub wilson95: (f64, f64),
    /// Per sensor, over the stable trials.
    pub noise_20hz: Vec<(String, Option<Quantiles>)>,
    /// Over the stable trials that settled (with `settling` on).
    pub settling_worst: Option<Quantiles>,
    /// Stable trials that did not settle in the window (with `settling` on).
    pub not_settled: usize,
    /// Sorted by decreasing |correlation|, at most 5.
    pub culprits: Vec<Culprit>,
}

/// 95 % Wilson score interval of k successes in n trials (z = 1.959963984540054).
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    wilson_z(k, n, 1.959_963_984_540_054)
}

/// Wilson score interval for a given z.
pub fn wilson_z(k: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let nf = n as f64;
    let p = k as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    // At k = 0 (k = n) the bound is exactly 0 (1): centre and half are then equal in exact
    // arithmetic, but not after rounding (1e-19 was printed as the lower bound).
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k >= n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

/// An error when `options` perturbs stage parameters of a plant that has none.
fn check_parameters(g: &Generated, options: &Options) -> Result<(), Error> {
    if matches!(g.design.plant, PlantSpec::Matrices(_))
        && options.parameters.iter().any(|p| p.is_stage())
    {
        return Err(Error::Invalid {
            path: "--parameters",
            message: format!(
                "a plant.matrices design has no pendulum stage parameters (masses, inertias, \
                 wire lengths, …) to perturb; allowed here: {}",
                Parameter::NON_STAGE.map(|p| p.as_str()).join(", ")
            ),
        });
    }
    Ok(())
}

/// The stage factors of trial `index` for the pendulum `p` (all of them: one per stage and
/// parameter of its family, `Parameter::stage_parameters` order, stage by stage): the first
/// draws of [`Mismatch::draw`].
pub fn draw_factors(seed: u64, index: u64, p: &PendulumSpec, spread: f64) -> Vec<f64> {
    let mut rng = mismatch::trial_rng(seed, index);
    (0..Parameter::stage_parameters(p.dofs).len() * p.stages.len())
        .map(|_| mismatch::factor(&mut rng, spread))
        .collect()
}

fn run_trial(g: &Generated, cascades: &[Cascade], options: &Options, index: usize) -> Trial {
    let mismatch = Mismatch::draw(
        g,
        options.seed,
        index as u64,
        options.spread,
        &options.parameters,
        options.max_extra_delay_samples,
    );
    let unstable = |mismatch: Mismatch, r: f64, poles: Vec<Complex64>| Trial {
        mismatch,
        max_pole_radius: r,
        stable: false,
        noise_20hz: Vec::new(),
        settling_worst: None,
        poles,
    };
    let Some((modal, sys)) = mismatch::perturbed_loop(g, &mismatch, cascades) else {
        return unstable(mismatch, f64::INFINITY, Vec::new());
    };
    let fast = !options.settling && !options.keep_poles;
    let decision = if fast {
        decide(&sys)
    } else {
        Decision::Undecided
    };
    let (r, poles) = match decision {
        Decision::Stable(r) => (r, Vec::new()),
        Decision::Unstable(r) if !options.exact_radius => {
            return unstable(mismatch, r, Vec::new());
        }
        _ => {
            let Ok(poles) = sys.poles() else {
                return unstable(mismatch, f64::NAN, Vec::new());
            };
            let r = closed_loop::spectral_radius(&poles);
            let keep = |p: Vec<Complex64>| if options.keep_poles { p } else { Vec::new() };
            if r.is_nan() || r >= 1.0 {
                return unstable(mismatch, r, keep(poles));
            }
            (r, poles)
        }
    };
    let noise_20hz = sys
        .response(HEADLINE_FREQUENCY_HZ)
        .map(|resp| resp.sensor.iter().map(|c| c.norm()).collect())
        .unwrap_or_default();
    let settling_worst = options.settling.then(|| {
        settling::loop_settling(&sys, &modal, &poles)
            .worst_required(&g.design.control.settling_exempt())
    });
    Trial {
        mismatch,
        max_pole_radius: r,
        stable: true,
        noise_20hz,
        settling_worst,
        poles: if options.keep_poles {
            poles
        } else {
            Vec::new()
        },
    }
}

/// Trial `index` decided as before issue 15: faer's eigenvalues, `max |λ| ≥ 1` (for the
/// comparison with the fast decision, tests/montecarlo_decision.rs).
pub fn trial_by_eigenvalues(g: &Generated, options: &Options, index: usize) -> Trial {
    let exact = Options {
        keep_poles: true,
        ..options.clone()
    };
    let mut t = run_trial(g, &g.controller_cascades(), &exact, index);
    if !options.keep_poles {
        t.poles = Vec::new();
    }
    t
}

/// Trial `index` with the fast decision (module docs).
pub fn trial(g: &Generated, options: &Options, index: usize) -> Trial {
    run_trial(g, &g.controller_cascades(), options, index)
}

/// Run the trials (rayon; the global pool unless `threads` is given) and summarise.
pub fn run(
    g: &Generated,
    options: &Options,
    threads: Option<usize>,
) -> Result<(Summary, Vec<Trial>), Error> {
    run_with_progress(g, options, threads, &|_| {})
}

/// [`run`], calling `progress(done)` from the worker threads after each finished trial
/// (`done` counts finished trials, in completion order; the results do not depend on it).
pub fn run_with_progress(
    g: &Generated,
    options: &Options,
    threads: Option<usize>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Summary, Vec<Trial>), Error> {
    check_trials(options.trials)?;
    if let Some(t) = threads {
        check_threads(t)?;
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    check_parameters(g, options)?;
    // What this plant has of the parameters asked for: only those are drawn, listed and
    // summarised (`Parameter::within`).
    let options = &Options {
        parameters: Parameter::within(&options.parameters, g.design.dofs()),
        ..options.clone()
    };
    if !(0.0..1.0).contains(&options.spread) {
        return Err(Error::Invalid {
            path: "--spread",
            message: format!("must be in [0, 1), found {}", options.spread),
        });
    }
    let cascades = g.controller_cascades();
    let work = || -> Vec<Trial> {
        let mut trials: Vec<Trial> = (0..options.trials)
            .into_par_iter()
            .map(|i| {
                let t = run_trial(g, &cascades, options, i);
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                t
            })
            .collect();
        if options.exact_radius && !options.keep_poles && !options.settling {
            exact_largest_stable_radius(g, &cascades, options, &mut trials);
        }
        trials
    };
    let trials = match threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| Error::Stage {
                stage: "montecarlo",
                message: e.to_string(),
            })?
            .install(work),
        None => work(),
    };
    Ok((summarise(g, options, &trials), trials))
}

/// Re-run with faer's eigenvalues the stable trials whose fast radius is within
/// `2 · DECISION_MARGIN` of the largest: fast and faer radii differ by less than the margin
/// (module docs), so the trial with faer's largest stable radius is among them.
fn exact_largest_stable_radius(
    g: &Generated,
    cascades: &[Cascade],
    options: &Options,
    trials: &mut [Trial],
) {
    let largest = trials
        .iter()
        .filter(|t| t.stable)
        .fold(f64::NEG_INFINITY, |m, t| m.max(t.max_pole_radius));
    let exact = Options {
        keep_poles: true,
        ..options.clone()
    };
    // In the caller's pool, like the trials: many stable trials can share the largest
    // radius (a slowest pole the mismatch does not move).
    trials.par_iter_mut().enumerate().for_each(|(i, t)| {
        if t.stable && t.max_pole_radius >= largest - 2.0 * DECISION_MARGIN {
            *t = run_trial(g, cascades, &exact, i);
            t.poles = Vec::new();
        }
    });
}

/// A trial count within `limits::MAX_TRIALS` (checked before any work).
pub fn check_trials(trials: usize) -> Result<(), Error> {
    use crate::limits::MAX_TRIALS;
    if trials > MAX_TRIALS {
        return Err(Error::Invalid {
            path: "--trials",
            message: format!(
                "must be at most {MAX_TRIALS} Monte-Carlo trials (~1 ms each; 10^6 resolve an \
                 unstable fraction of 1e-5), found {trials}"
            ),
        });
    }
    Ok(())
}

/// A worker-thread count within `limits::THREADS` (checked before any work).
pub fn check_threads(threads: usize) -> Result<(), Error> {
    use crate::limits::THREADS;
    if !THREADS.contains(&threads) {
        return Err(Error::Invalid {
            path: "--threads",
            message: format!(
                "must be {} to {} worker threads (results do not depend on it), found {threads}",
                THREADS.start(),
                THREADS.end()
            ),
        });
    }
    Ok(())
}

/// The five perturbed scalars most correlated with instability: the point-biserial
/// correlation of each with the trial being unstable (sequential sums: deterministic). The
/// delay's deviation is in samples over N, the others' in (factor − 1) / p. Empty when every
/// trial or none is unstable.
fn culprits(g: &Generated, options: &Options, trials: &[Trial], unstable: usize) -> Vec<Culprit> {
    let n = trials.len();
    let mut culprits = Vec::new();
    if unstable > 0 && unstable < n && options.spread > 0.0 {
        let mut columns: Vec<(String, Vec<f64>)> = Mismatch::coordinates(g, &options.parameters)
            .into_iter()
            .map(|c: Coordinate| {
                let xs = trials
                    .iter()
                    .map(|t| (t.mismatch.get(c) - 1.0) / options.spread)
                    .collect();
                (c.label(g), xs)
            })
            .collect();
        if options.parameters.contains(&Parameter::ExtraDelaySamples)
            && options.max_extra_delay_samples > 0
        {
            let nd = options.max_extra_delay_samples as f64;
            columns.push((
                "extra delay".to_string(),
                trials
                    .iter()
                    .map(|t| t.mismatch.extra_delay as f64 / nd)
                    .collect(),
            ));
        }
        for (name, xs) in columns {
            let mean = xs.iter().sum::<f64>() / n as f64;
            let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
            if var <= 0.0 {
                continue;
            }
            let mean_over = |want_stable: bool| {
                trials
                    .iter()
                    .zip(&xs)
                    .filter(|(t, _)| t.stable == want_stable)
                    .map(|(_, x)| x)
                    .sum::<f64>()
            };
            let mu1 = mean_over(false) / unstable as f64;
            let mu0 = mean_over(true) / (n - unstable) as f64;
            let p = unstable as f64 / n as f64;
            culprits.push(Culprit {
                parameter: name,
                correlation: (mu1 - mu0) / var.sqrt() * (p * (1.0 - p)).sqrt(),
                mean_deviation_unstable: mu1,
            });
        }
        culprits.sort_by(|a, b| b.correlation.abs().total_cmp(&a.correlation.abs()));
        culprits.truncate(5);
    }
    culprits
}

fn summarise(g: &Generated, options: &Options, trials: &[Trial]) -> Summary {
    let n = trials.len();
    let unstable = trials.iter().filter(|t| !t.stable).count();
    let stable: Vec<&Trial> = trials.iter().filter(|t| t.stable).collect();
    let noise_20hz = g
        .design
        .sensors
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let v: Vec<f64> = stable
                .iter()
                .filter_map(|t| t.noise_20hz.get(j).copied())
                .collect();
            (s.name.clone(), quantiles(v))
        })
        .collect();
    let settled: Vec<f64> = stable
        .iter()
        .filter_map(|t| t.settling_worst.flatten())
        .collect();
    let not_settled = stable
        .iter()
        .filter(|t| matches!(t.settling_worst, Some(None)))
        .count();
    let culprits = culprits(g, options, trials, unstable);
    Summary {
        spread: options.spread,
        trials: n,
        seed: options.seed,
        parameters: options.parameters.clone(),
        max_extra_delay_samples: options.max_extra_delay_samples,
        unstable,
        unstable_fraction: if n == 0 {
            0.0
        } else {
            unstable as f64 / n as f64
        },
        wilson95: wilson(unstable, n),
        noise_20hz,
        settling_worst: quantiles(settled),
        not_settled,
        culprits,
    }
}

fn q_json(q: &Option<Quantiles>) -> Value {
    match q {
        Some(q) => json!({"count": q.count, "p05": q.p05, "median": q.median, "p95": q.p95}),
        None => Value::Null,
    }
}

/// One entry of the `"montecarlo"` array of `modalgen/analysis/v1`.
pub fn to_json(s: &Summary) -> Value {
    json!({
        "spread": s.spread,
        "trials": s.trials,
        "seed": s.seed,
        "parameters": s.parameters.iter().map(|p| p.as_str()).collect::<Vec<_>>(),
        "max_extra_delay_samples": s.max_extra_delay_samples,
        "unstable": s.unstable,
        "unstable_fraction": s.unstable_fraction,
        "wilson95": [s.wilson95.0, s.wilson95.1],
        "noise_20hz_transmission": s.noise_20hz.iter().map(|(n, q)| json!({
            "sensor": n, "quantiles": q_json(q),
        })).collect::<Vec<_>>(),
        "settling_worst_s": q_json(&s.settling_worst),
        "not_settled": s.not_settled,
        "culprits": s.culprits.iter().map(|c| json!({
            "parameter": c.parameter, "correlation": c.correlation,
            "mean_deviation_unstable": c.mean_deviation_unstable,
        })).collect::<Vec<_>>(),
    })
}

/// Text lines of a summary.
pub fn to_text(s: &Summary) -> String {
    let mut out = format!(
        "\nMonte-Carlo ±{} % ({} trials, seed {}, parameters {}): {} unstable = {:.2} % \
         (95 % Wilson {:.2}–{:.2} %)\n",
        (1e6 * s.spread).round() / 1e4,
        s.trials,
        s.seed,
        s.parameters
            .iter()
            .map(|p| p.as_str())
            .collect::<Vec<_>>()
            .join(","),
        s.unstable,
        100.0 * s.unstable_fraction,
        100.0 * s.wilson95.0,
        100.0 * s.wilson95.1
    );
    for (name, q) in &s.noise_20hz {
        if let Some(q) = q {
            out += &format!(
                "  |z/v| at 20 Hz, {name}: median {:.4e} (5–95 %: {:.4e}–{:.4e})\n",
                q.median, q.p05, q.p95
            );
        }
    }
    if let Some(q) = &s.settling_worst {
        out += &format!(
            "  worst settling: median {:.2} s (5–95 %: {:.2}–{:.2} s); {} stable trial(s) not settled\n",
            q.median, q.p05, q.p95, s.not_settled
        );
    }
    for c in &s.culprits {
        out += &format!(
            "  {}: correlation with instability {:+.3}, mean deviation in unstable trials {:+.2}·p\n",
            c.parameter, c.correlation, c.mean_deviation_unstable
        );
    }
    out
}
