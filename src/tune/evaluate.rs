//! One candidate's figures: noise at the target, settling, Monte-Carlo robustness.
//!
//! A candidate is evaluated on a light re-generation of the nominal design (the approach of
//! `analysis::sweep`): the estimator is re-designed (DARE) and the modal controllers are
//! re-discretised exactly as `pipeline::generate` does (foton's bilinear transform and
//! section grouping), but the estimator banks are not re-factored and the 318-state bank
//! closed loop is not formed. The loop is closed with the state-space estimator (equal to its
//! banks to ~1e-9, which `checks` and tests/banks.rs verify on every generation) and the
//! emitted controller sections (`analysis::closed_loop::modal_loop`). The tuned design is
//! re-generated in full before it is written (`tune::tune_design`, and the tests).
//!
//! Figures (docs/method.md#analysis-definitions): the objective is the total sensor-noise
//! ASD at the target at the tune frequency, `sqrt(Σ_j (|z/v_j| ASD_j)²)` (the bare
//! transmissions when the design has no noise tables); settling times per mode and of the
//! target from `analysis::settling`; the Monte-Carlo unstable count from
//! `analysis::montecarlo::run`, whose trials are drawn per index from the seed, so every
//! candidate sees the same perturbed plants (paired trials), and the screening trials are
//! the first trials of the confirmation set.

use super::knobs::Knobs;
use crate::Error;
use crate::analysis::{closed_loop, montecarlo, noise, settling};
use crate::design::{Design, TuneSpec};
use crate::pipeline::Generated;

/// A Monte-Carlo count on the candidate: `unstable` of `trials`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Robustness {
    pub spread: f64,
    pub trials: usize,
    pub seed: u64,
    pub unstable: usize,
    /// 95 % Wilson interval of the unstable fraction.
    pub wilson95: (f64, f64),
    /// Largest closed-loop pole radius over the trials (≥ 1: some trial unstable).
    pub worst_radius: f64,
    /// How far the unstable trials beyond `allowance` are from stability: the sum of the
    /// smallest `unstable − allowance` growth rates `fs·ln ρ_t` (1/s) among the unstable
    /// trials, the least unstable being the cheapest to stabilise (0 within the allowance).
    pub growth_to_fix: f64,
}

impl Robustness {
    pub fn fraction(&self) -> f64 {
        if self.trials == 0 {
            0.0
        } else {
            self.unstable as f64 / self.trials as f64
        }
    }
}

/// The nominal figures of a candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Nominal {
    /// Nominal closed-loop spectral radius.
    pub max_pole_radius: f64,
    /// Objective: total sensor noise at the target at the tune frequency.
    pub noise: f64,
    /// Per sensor, design order.
    pub noise_sensors: Vec<f64>,
    pub settling_modes: Vec<Option<f64>>,
    pub settling_target: Option<f64>,
    /// Per mode: left out of the settling constraint (`control.modes[i].settling_exempt`).
    pub settling_exempt: Vec<bool>,
}

impl Nominal {
    /// Worst settling time over the constrained responses (the exempted modes left out),
    /// `None` if one does not settle in the window.
    pub fn settling_worst(&self) -> Option<f64> {
        crate::analysis::worst_required(
            &self.settling_modes,
            self.settling_target,
            &self.settling_exempt,
        )
    }

    /// Settling violation: `Σ max(0, t − S)/S` over the constrained responses (the exempted
    /// modes left out), a response that does not settle counting as the 100 s window.
    pub fn settling_violation(&self, requirement_s: f64) -> f64 {
        let exempt = |i: usize| self.settling_exempt.get(i).copied().unwrap_or(false);
        self.settling_modes
            .iter()
            .enumerate()
            .filter(|&(i, _)| !exempt(i))
            .map(|(_, t)| t)
            .chain(std::iter::once(&self.settling_target))
            .map(|t| {
                let t = t.unwrap_or(crate::limits::SETTLING_WINDOW_S);
                (t - requirement_s).max(0.0) / requirement_s
            })
            .sum()
    }

    pub fn settles(&self, requirement_s: f64) -> bool {
        self.settling_worst().is_some_and(|t| t <= requirement_s)
    }
}

/// Why a candidate has no nominal figures, or why its fixed-point check failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// The light re-synthesis refused the knobs.
    #[error(transparent)]
    Redesign(#[from] crate::pipeline::RedesignError),
    #[error("closed-loop poles: {0}")]
    Poles(crate::numerics::NumericsError),
    #[error("nominal closed loop unstable (max |λ| = {0})")]
    Unstable(f64),
    #[error("the closed loop has a pole at the tune frequency")]
    PoleAtFrequency,
    /// The full generation refused the candidate; the generation error's message.
    #[error("generation: {0}")]
    Generation(String),
    /// The fixed-point step check failed; its message.
    #[error("{0}")]
    FixedPoint(String),
}

/// A candidate: its knobs and what is known about it.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub knobs: Knobs,
    /// `Err` when the estimator or the controllers cannot be built or the nominal loop is
    /// unstable (the message says which).
    pub nominal: Result<Nominal, Rejection>,
    /// On the screening trials.
    pub screen: Option<Robustness>,
    /// On the confirmation trials.
    pub confirm: Option<Robustness>,
    /// Full generation and the fixed-point step check (`fixed::check`, as `modalgen` runs
    /// it), done on candidates that pass the confirmation trials: `Err` says what failed.
    pub fixed_point: Option<Result<(), Rejection>>,
}

impl Candidate {
    pub fn noise(&self) -> f64 {
        self.nominal.as_ref().map_or(f64::INFINITY, |n| n.noise)
    }

    /// Nominally stable and settles within the requirement.
    pub fn nominal_ok(&self, spec: &TuneSpec) -> bool {
        self.nominal
            .as_ref()
            .is_ok_and(|n| n.settles(spec.settling_s))
    }

    /// Infeasibility on the screening trials: unstable trials beyond the allowance
    /// [`screen_allowance`], plus `g/(g + 1/s)` < 1 of their growth rates
    /// ([`Robustness::growth_to_fix`]: a move that makes those trials less unstable counts as
    /// progress before it changes the count), plus the settling violation weighted as
    /// `screen_trials` unstable trials per requirement exceeded; `f64::INFINITY` for a
    /// nominally unstable or unbuildable candidate.
    pub fn violation(&self, spec: &TuneSpec) -> f64 {
        match (&self.nominal, &self.screen) {
            (Err(_), _) => f64::INFINITY,
            (Ok(n), s) => {
                let settle = n.settling_violation(spec.settling_s) * spec.screen_trials as f64;
                let excess = s.map_or(0.0, |s| {
                    let g = s.growth_to_fix;
                    s.unstable.saturating_sub(screen_allowance(spec)) as f64 + g / (g + 1.0)
                });
                settle + excess
            }
        }
    }

    /// Meets the nominal and Monte-Carlo constraints on the confirmation trials.
    pub fn robust(&self, spec: &TuneSpec) -> bool {
        self.nominal_ok(spec) && self.confirm.is_some_and(|c| c.wilson95.1 < spec.threshold)
    }

    /// Meets every constraint: [`Candidate::robust`], and its full generation passes the
    /// fixed-point step check.
    pub fn confirmed(&self, spec: &TuneSpec) -> bool {
        self.robust(spec) && matches!(self.fixed_point, Some(Ok(())))
    }
}

/// Unstable screening trials a feasible candidate may have: half the screening share of the
/// most unstable confirmation trials that still pass, `⌊k_c · screen_trials /
/// (2 · confirm_trials)⌋` with `k_c` = [`passing_count`] (the half is the margin for the
/// screening trials being few and the search picking the lucky ones). The defaults (1 %,
/// 2000 and 200 trials) give 0 (k_c = 11); a 5 % threshold gives 4 (k_c = 80).
pub fn screen_allowance(spec: &TuneSpec) -> usize {
    let n = spec.confirm_trials.max(1);
    passing_count(spec.threshold, n).map_or(0, |k| (k * spec.screen_trials) / (2 * n))
}

/// The largest unstable count of `trials` whose 95 % Wilson upper bound is below
/// `threshold` (`None`: not even 0 passes).
pub fn passing_count(threshold: f64, trials: usize) -> Option<usize> {
    let passes = |k: usize| montecarlo::wilson(k, trials).1 < threshold;
    if !passes(0) {
        return None;
    }
    // The upper bound grows with k: bisect for the last count that passes.
    let (mut lo, mut hi) = (0, trials + 1);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if passes(mid) { lo = mid } else { hi = mid }
    }
    Some(lo)
}

/// The nominal generation with other knob values, for the analysis (module doc): the light
/// re-synthesis of [`crate::pipeline::redesign`].
pub fn variant(g: &Generated, design: &Design) -> Result<Generated, Rejection> {
    Ok(crate::pipeline::redesign(g, design)?)
}

/// Total sensor noise at the target at `f` on a loop, and per sensor.
pub fn sensor_noise(
    design: &Design,
    sys: &closed_loop::LoopSystem,
    f: f64,
) -> Option<(f64, Vec<f64>)> {
    let r = sys.response(f)?;
    let tf: Vec<f64> = r.sensor.iter().map(|c| c.norm()).collect();
    let per: Vec<f64> = match &design.noise {
        Some(_) => noise::budget(design, f, &tf, 0.0).sensors,
        None => tf,
    };
    let total = per.iter().map(|x| x * x).sum::<f64>().sqrt();
    Some((total, per))
}

/// Nominal figures of a (light or full) generation.
pub fn nominal(g: &Generated, spec: &TuneSpec) -> Result<Nominal, Rejection> {
    let sys = closed_loop::nominal_modal(g);
    let poles = sys.poles().map_err(Rejection::Poles)?;
    let radius = closed_loop::spectral_radius(&poles);
    if radius.is_nan() || radius >= 1.0 {
        return Err(Rejection::Unstable(radius));
    }
    let (noise, noise_sensors) =
        sensor_noise(&g.design, &sys, spec.frequency_hz).ok_or(Rejection::PoleAtFrequency)?;
    let s = settling::loop_settling(&sys, &g.modal, &poles);
    Ok(Nominal {
        max_pole_radius: radius,
        noise,
        noise_sensors,
        settling_modes: s.modes,
        settling_target: s.target,
        settling_exempt: g.design.control.settling_exempt(),
    })
}

/// Monte-Carlo count of a generation on `trials` trials at `spread` from `seed` (the
/// design's uncertainty model, as the generation's robustness gate; the current rayon
/// pool).
/// `allowance` is the number of unstable trials a feasible candidate may have
/// ([`Robustness::growth_to_fix`]).
pub fn robustness(
    g: &Generated,
    spread: f64,
    trials: usize,
    seed: u64,
    allowance: usize,
) -> Result<Robustness, Error> {
    let options = montecarlo::Options::for_design(&g.design, trials, spread, seed);
    let (s, t) = montecarlo::run(g, &options, None)?;
    // Growth rate of each unstable trial; a radius that is not finite counts as 1e6 /s.
    let fs = g.design.sample_rate_hz;
    let mut growth: Vec<f64> = t
        .iter()
        .filter(|t| !t.stable)
        .map(|t| {
            let r = fs * t.max_pole_radius.ln();
            if r.is_finite() {
                r.clamp(0.0, 1e6)
            } else {
                1e6
            }
        })
        .collect();
    growth.sort_by(f64::total_cmp);
    let excess = growth.len().saturating_sub(allowance);
    let growth_to_fix = growth[..excess].iter().fold(0.0, |a, g| a + g);
    let worst_radius = t
        .iter()
        .map(|t| {
            if t.max_pole_radius.is_nan() {
                f64::INFINITY
            } else {
                t.max_pole_radius
            }
        })
        .fold(0.0f64, f64::max);
    Ok(Robustness {
        spread,
        trials,
        seed,
        unstable: s.unstable,
        wilson95: s.wilson95,
        worst_radius,
        growth_to_fix,
    })
}

/// Generate `design` in full (banks factored, generation's checks) and run the fixed-point
/// step check on it: what `modalgen` would do with the tuned file.
pub fn fixed_point(design: &Design) -> Result<(), Rejection> {
    let g = crate::generate(design, crate::Options::default())
        .map_err(|e| Rejection::Generation(e.to_string()))?;
    crate::fixed::check(&g, &crate::fixed::FixedConfig::from_design(&g.design))
        .map_err(|e| Rejection::FixedPoint(e.to_string()))
}

/// Evaluate a candidate's nominal figures (no Monte-Carlo).
pub fn candidate(
    base: &Generated,
    knobs: &Knobs,
    spec: &TuneSpec,
) -> (Candidate, Option<Generated>) {
    let design = knobs.apply(&base.design);
    match variant(base, &design) {
        Err(e) => (
            Candidate {
                knobs: knobs.clone(),
                nominal: Err(e),
                screen: None,
                confirm: None,
                fixed_point: None,
            },
            None,
        ),
        Ok(g) => {
            let nominal = nominal(&g, spec);
            let ok = nominal.is_ok();
            (
                Candidate {
                    knobs: knobs.clone(),
                    nominal,
                    screen: None,
                    confirm: None,
                    fixed_point: None,
                },
                ok.then_some(g),
            )
        }
    }
}

/// Per-mode estimator decay rates (1/s): each mode gets the estimator pole (eig(F), upper
/// half plane) nearest to it in frequency, greedily in mode order, and its decay rate
/// `σ = −ln|λ|·fs`. Poles come from `Estimator::poles` (faer via `numerics`).
pub fn estimator_decay_rates(g: &Generated) -> Vec<f64> {
    let fs = g.design.sample_rate_hz;
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut poles: Vec<(f64, f64)> = g
        .estimator
        .poles
        .iter()
        .filter(|p| p.im >= 0.0)
        .map(|p| (p.arg().abs() * fs / two_pi, -p.norm().ln() * fs))
        .collect();
    let mut out = Vec::with_capacity(g.modes.len());
    for i in 0..g.modes.len() {
        let f = g.modes.frequency_hz(i);
        let best = poles
            .iter()
            .enumerate()
            .min_by(|a, b| {
                let da = (a.1.0.max(1e-9) / f).ln().abs();
                let db = (b.1.0.max(1e-9) / f).ln().abs();
                da.total_cmp(&db)
            })
            .map(|(k, _)| k);
        match best {
            Some(k) => out.push(poles.remove(k).1),
            None => out.push(f64::NAN),
        }
    }
    out
}

/// Per mode: the 95th percentile of |f' − f| (Hz) over the perturbed plants of trials
/// `0..trials` at `spread` from `seed` (mode i of a perturbed plant = its i-th frequency in
/// ascending order; plants whose stiffness is not positive definite are skipped).
pub fn frequency_spread(
    g: &Generated,
    spread: f64,
    trials: usize,
    seed: u64,
) -> Result<Vec<f64>, Error> {
    use rayon::prelude::*;
    let crate::design::PlantSpec::Pendulum(p) = &g.design.plant else {
        return Err(Error::Invalid {
            path: "plant",
            message: "modalgen tune needs a plant.pendulum design (the Monte-Carlo robustness \
                      constraint perturbs pendulum parameters)"
                .into(),
        });
    };
    let nm = g.modes.len();
    let all = montecarlo::Parameter::ALL;
    let shifts: Vec<Option<Vec<f64>>> = (0..trials)
        .into_par_iter()
        .map(|t| {
            let factors = montecarlo::draw_factors(seed, t as u64, p, spread);
            let (modal, _) = montecarlo::perturbed_models(g, p, &factors, &all)?;
            Some(
                (0..nm)
                    .map(|i| {
                        let two_pi = 2.0 * std::f64::consts::PI;
                        (modal.frequencies_rad_s[i] / two_pi - g.modes.frequency_hz(i)).abs()
                    })
                    .collect(),
            )
        })
        .collect();
    let mut per_mode = vec![Vec::new(); nm];
    for s in shifts.iter().flatten() {
        for (i, v) in s.iter().enumerate() {
            per_mode[i].push(*v);
        }
    }
    Ok(per_mode
        .into_iter()
        .map(|mut v| {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * 0.95).round() as usize]
        })
        .collect())
}
