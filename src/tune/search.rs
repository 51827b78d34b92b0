//! The staged search of `modalgen tune`.
//!
//! Problem (`design::TuneSpec`): minimise the sensor noise at the target at the tune
//! frequency subject to (1) a stable nominal loop, (2) every mode and the target settling
//! within the requirement, (3) the 95 % Wilson upper bound of the Monte-Carlo unstable
//! fraction at ±spread below the threshold on the confirmation trials.
//!
//! Steps (every candidate is evaluated on the same perturbed plants: paired trials):
//! 1. **Initial.** The design as given, screened and confirmed. If it meets everything it is
//!    the starting point (so the result is never worse than a design that already meets the
//!    constraints).
//! 2. **Spread start** (otherwise). Per mode, the 95th percentile of the frequency shift
//!    |Δf_i| over the confirmation plants is compared with the estimator's decay rate σ_i of
//!    that mode (`evaluate::estimator_decay_rates`); a mode whose frequency is more uncertain
//!    than its estimator can follow (2π·Δf_i > σ_i) gets its state weight raised until
//!    σ_i ≥ 2π·Δf_i (secant iteration on ln σ against ln w, at most 8 DARE solves).
//! 3. **Repair** (while infeasible on the screening trials). Each round tries every single
//!    knob ×f and ÷f (gains: only raised, only on modes that settle too slowly) and takes
//!    the move that removes the most violation (`Candidate::violation`: unstable screening
//!    trials beyond the allowance, plus a term below 1 that falls as those trials become
//!    less unstable, plus the settling excess) per unit of added log-noise (at least 10⁻³
//!    counted, so free moves rank by the violation removed). f = 2; when no move helps,
//!    4, then √2, then 2^¼, back to 2 after each accepted move.
//! 4. **Descent.** Each round tries every knob ×f and ÷f and takes the lowest-noise move
//!    that keeps the candidate feasible on the screening trials (settles, unstable trials
//!    within `evaluate::screen_allowance`: 0 for the defaults);
//!    f = 2, √2, 2^¼, each until no move helps.
//! 5. **Confirm.** The result is checked on the confirmation trials and, if it passes them,
//!    generated in full and put through generation's fixed-point step check
//!    (`fixed::check`: a tuned design that `modalgen` would refuse is no result); if it
//!    fails, the accepted steps of the descent are bisected for the last one that passes
//!    (the first, the repaired or initial point, is confirmed too). If none passes, the screening set
//!    grows ×4 (up to the confirmation set; it is always a prefix of it) and steps 3–5
//!    run again from the end of the path. Nothing confirmed at the end: the last candidate
//!    is returned with `met = false` and a message saying why.
//!
//! Determinism: candidates of a round are evaluated in parallel (rayon) but collected in
//! order; every choice is a sequential scan with `total_cmp` and ties broken by move order;
//! Monte-Carlo results do not depend on the thread count (`analysis::montecarlo`). So the
//! search depends only on the design and the seed, not on the thread count.

use rayon::prelude::*;

use super::evaluate::{self, Candidate};
use super::knobs::{Knobs, Param};
use crate::Error;
use crate::design::{TuneKnob, TuneSpec};
use crate::pipeline::Generated;

/// Options that are not part of the problem.
#[derive(Clone, Copy, Default)]
pub struct Options<'a> {
    /// Worker threads (default: rayon's global pool); the result does not depend on it.
    pub threads: Option<usize>,
    /// Stop the repair and descent stages after this many candidate evaluations (the
    /// confirmation stage still runs).
    pub max_evaluations: Option<usize>,
    /// Called with one line per stage and round.
    pub progress: Option<&'a (dyn Fn(&str) + Sync)>,
}

/// Which stage produced a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Initial,
    SpreadStart,
    Repair,
    Descent,
}

impl Stage {
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Initial => "initial",
            Stage::SpreadStart => "spread start",
            Stage::Repair => "repair",
            Stage::Descent => "descent",
        }
    }
}

/// A move: knob, factor, and whether the mode's gain was rescaled to keep its damping
/// (`Knobs::moved_keeping_damping`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Move {
    pub param: Param,
    pub factor: f64,
    pub keeps_damping: bool,
}

/// One evaluated candidate with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluated {
    pub stage: Stage,
    pub candidate: Candidate,
    /// The move that produced it (`None` for the initial and start points).
    pub change: Option<Move>,
}

/// The search's result.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub spec: TuneSpec,
    /// The design as given (screened and confirmed when nominally fine).
    pub initial: Candidate,
    /// The returned candidate (confirmed when `met`).
    pub best: Candidate,
    /// Whether `best` meets every constraint on the confirmation trials.
    pub met: bool,
    /// What happened, one sentence.
    pub message: String,
    /// Every candidate evaluated, in evaluation order.
    pub history: Vec<Evaluated>,
    /// Per mode, the 95th percentile of |Δf| (Hz) over the confirmation plants.
    pub frequency_spread_hz: Vec<f64>,
}

/// How a search ended: the candidate, whether it meets every constraint, and why.
type Verdict = (Candidate, bool, String);

struct Search<'a> {
    base: &'a Generated,
    spec: &'a TuneSpec,
    base_knobs: Knobs,
    params: Vec<Param>,
    history: Vec<Evaluated>,
    evaluations: usize,
    options: Options<'a>,
    /// Screening trials of the current stage (grows when a confirmation fails).
    screen_trials: usize,
}

impl Search<'_> {
    fn say(&self, line: &str) {
        if let Some(p) = self.options.progress {
            p(line);
        }
    }

    fn budget_left(&self) -> bool {
        self.options
            .max_evaluations
            .is_none_or(|m| self.evaluations < m)
    }

    /// Nominal figures and, when `screen`, the screening count of every candidate that is
    /// nominally stable (and settles, unless `screen_all`), in parallel, in order.
    fn evaluate_batch(
        &mut self,
        batch: Vec<(Knobs, Option<Move>)>,
        stage: Stage,
        screen: impl Fn(&Candidate) -> bool + Sync,
    ) -> Result<Vec<Candidate>, Error> {
        let spec = self.spec;
        let base = self.base;
        let screen_trials = self.screen_trials;
        let allowance = evaluate::screen_allowance(&TuneSpec {
            screen_trials,
            ..spec.clone()
        });
        let out: Vec<Result<Candidate, Error>> = batch
            .par_iter()
            .map(|(k, _)| {
                let (mut c, g) = evaluate::candidate(base, k, spec);
                if let Some(g) = g
                    && screen(&c)
                {
                    c.screen = Some(evaluate::robustness(
                        &g,
                        spec.spread,
                        screen_trials,
                        spec.seed,
                        allowance,
                    )?);
                }
                Ok(c)
            })
            .collect();
        let out: Vec<Candidate> = out.into_iter().collect::<Result<_, _>>()?;
        self.evaluations += out.len();
        for (c, (_, change)) in out.iter().zip(&batch) {
            self.history.push(Evaluated {
                stage,
                candidate: c.clone(),
                change: *change,
            });
        }
        Ok(out)
    }

    /// The confirmation trials, then (when they pass) full generation and the fixed-point
    /// step check; the history's copy of the candidate is kept in step.
    fn confirm(&mut self, c: &mut Candidate) -> Result<(), Error> {
        if c.confirm.is_some() {
            return Ok(());
        }
        let design = c.knobs.apply(&self.base.design);
        if let Ok(g) = evaluate::variant(self.base, &design)
            && c.nominal.is_ok()
        {
            c.confirm = Some(evaluate::robustness(
                &g,
                self.spec.spread,
                self.spec.confirm_trials,
                self.spec.seed,
                evaluate::passing_count(self.spec.threshold, self.spec.confirm_trials).unwrap_or(0),
            )?);
            if c.robust(self.spec) {
                c.fixed_point = Some(evaluate::fixed_point(&design));
                if let Some(Err(e)) = &c.fixed_point {
                    self.say(&format!("fixed-point check failed: {e}"));
                }
            }
            if let Some(h) = self
                .history
                .iter_mut()
                .rev()
                .find(|h| h.candidate.knobs == c.knobs)
            {
                h.candidate.confirm = c.confirm;
                h.candidate.fixed_point = c.fixed_point.clone();
            }
        }
        Ok(())
    }

    /// The single-knob moves from `k` with factor `f` (both directions), gains restricted by
    /// `gain_ok(mode, up)`; with the gain knob enabled, every `pole_q`/`pole_ratio` move also
    /// comes with its damping-keeping gain change (`Knobs::moved_keeping_damping`), the
    /// coupled move a single-knob search cannot make when settling binds.
    fn moves(
        &self,
        k: &Knobs,
        f: f64,
        gain_ok: impl Fn(usize, bool) -> bool,
    ) -> Vec<(Knobs, Option<Move>)> {
        let mut out = Vec::new();
        let gains = self.spec.knobs.contains(&TuneKnob::Gain);
        for &p in &self.params {
            for (factor, up) in [(f, true), (1.0 / f, false)] {
                if let Param::Gain(i) = p
                    && !gain_ok(i, up)
                {
                    continue;
                }
                let mv = |keeps_damping| {
                    Some(Move {
                        param: p,
                        factor,
                        keeps_damping,
                    })
                };
                if let Some(m) = k.moved(p, factor, &self.spec.bounds, &self.base_knobs) {
                    out.push((m, mv(false)));
                }
                if gains
                    && let Some(m) =
                        k.moved_keeping_damping(p, factor, &self.spec.bounds, &self.base_knobs)
                    && !out.iter().any(|(o, _)| *o == m)
                {
                    out.push((m, mv(true)));
                }
            }
        }
        out
    }

    /// Step 2: raise the state weights of modes with 2π·Δf_i > σ_i.
    /// Step 3, repair: from `cur`, the move that removes the most violation per unit of
    /// log-noise added, until `cur` is feasible on the screening trials. `Some(verdict)` when
    /// no move helps or the budget runs out (the search ends there).
    fn repair(
        &mut self,
        cur: &mut Candidate,
        st: &TuneSpec,
        round: &mut usize,
    ) -> Result<Option<Verdict>, Error> {
        let mut f = REPAIR_FACTORS[0];
        while cur.violation(st) > 0.0 && self.budget_left() {
            *round += 1;
            let slow: Vec<bool> = match &cur.nominal {
                Ok(n) => n
                    .settling_modes
                    .iter()
                    .map(|t| t.is_none_or(|t| t > st.settling_s))
                    .collect(),
                Err(_) => vec![false; self.base.modes.len()],
            };
            let batch = self.moves(&cur.knobs, f, |i, up| up && slow[i]);
            let changes: Vec<_> = batch.iter().map(|(_, c)| *c).collect();
            let cands = self.evaluate_batch(batch, Stage::Repair, |_| true)?;
            let v0 = cur.violation(st);
            let n0 = cur.noise();
            let mut best: Option<(usize, f64)> = None;
            for (k, c) in cands.iter().enumerate() {
                let v = c.violation(st);
                if v >= v0 || v.is_nan() {
                    continue;
                }
                let dn = (c.noise() / n0).ln();
                // Efficiency: violation removed per unit of log-noise added (a move that adds
                // less than 1e-3, or lowers the noise, counts as adding 1e-3, so a free move
                // still ranks by how much violation it removes).
                let score = (v0 - v) / dn.max(1e-3);
                if best.is_none_or(|(_, b)| score > b) {
                    best = Some((k, score));
                }
            }
            match best {
                Some((k, _)) => {
                    *cur = cands[k].clone();
                    self.say(&format!(
                        "repair round {round} ({} screening trials): {} → violation {:.3} \
                     (screen {}), noise {:.4e} [{} evaluations]",
                        self.screen_trials,
                        fmt_move(changes[k]),
                        cur.violation(st),
                        fmt_rob(&cur.screen),
                        cur.noise(),
                        self.evaluations
                    ));
                    f = REPAIR_FACTORS[0];
                }
                // No move helps: a larger step (out of a shallow basin), then smaller ones
                // (a narrow valley), before giving up.
                None => match REPAIR_FACTORS.iter().position(|&x| x == f) {
                    Some(i) if i + 1 < REPAIR_FACTORS.len() => f = REPAIR_FACTORS[i + 1],
                    _ => break,
                },
            }
        }
        if cur.violation(st) > 0.0 {
            let mut b = cur.clone();
            self.confirm(&mut b)?;
            let why = if self.budget_left() {
                "no candidate met the constraints on the screening trials: widen tune.bounds or \
             relax tune.settling_s / tune.threshold"
            } else {
                "the evaluation budget ran out before the constraints were met on the \
             screening trials"
            };
            return Ok(Some((b, false, why.to_string())));
        }
        Ok(None)
    }

    /// Step 4, descent from a feasible `cur`: the move that lowers the noise most while
    /// staying feasible on the screening trials, with factors 2, √2, ⁴√2; returns the path,
    /// `cur` first.
    fn descent(
        &mut self,
        cur: &mut Candidate,
        st: &TuneSpec,
        round: &mut usize,
    ) -> Result<Vec<Candidate>, Error> {
        let mut path = vec![cur.clone()];
        for f in [2.0, std::f64::consts::SQRT_2, 2f64.powf(0.25)] {
            loop {
                if !self.budget_left() {
                    break;
                }
                *round += 1;
                let batch = self.moves(&cur.knobs, f, |_, _| true);
                let changes: Vec<_> = batch.iter().map(|(_, c)| *c).collect();
                let n0 = cur.noise();
                let stc = st;
                let cands = self.evaluate_batch(batch, Stage::Descent, |c| {
                    c.nominal_ok(stc) && c.noise() < n0
                })?;
                let mut best: Option<usize> = None;
                for (k, c) in cands.iter().enumerate() {
                    if c.screen.is_some()
                        && c.violation(st) == 0.0
                        && c.noise() < n0
                        && best.is_none_or(|b| c.noise() < cands[b].noise())
                    {
                        best = Some(k);
                    }
                }
                let Some(k) = best else { break };
                *cur = cands[k].clone();
                path.push(cur.clone());
                self.say(&format!(
                    "descent round {round} (factor {f:.3}, {} screening trials): {} → noise \
                 {:.4e} (screen {}) [{} evaluations]",
                    self.screen_trials,
                    fmt_move(changes[k]),
                    cur.noise(),
                    fmt_rob(&cur.screen),
                    self.evaluations
                ));
            }
        }
        Ok(path)
    }

    /// Step 5, confirm: the last step of `path` that passes the confirmation trials and the
    /// fixed-point check (bisection over the path, whose first point is tried too). `None`
    /// when nothing on the path confirmed and a stricter screen may help.
    fn confirm_path(
        &mut self,
        path: &mut [Candidate],
        spec: &TuneSpec,
    ) -> Result<Option<Verdict>, Error> {
        // The last step of the path that passes (bisection over the path, whose
        // first point is tried too).
        let last = path.len() - 1;
        self.confirm(&mut path[last])?;
        if path[last].confirmed(spec) {
            return Ok(Some((
                path[last].clone(),
                true,
                "all constraints met on the confirmation trials".to_string(),
            )));
        }
        self.confirm(&mut path[0])?;
        if path[0].confirmed(spec) {
            let (mut lo, mut hi) = (0, last);
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                self.confirm(&mut path[mid])?;
                if path[mid].confirmed(spec) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return Ok(Some((
                path[lo].clone(),
                true,
                format!(
                    "all constraints met on the confirmation trials (descent step {lo} of \
                 {last}; later steps failed the confirmation)"
                ),
            )));
        }
        // Robust but not realisable: a stricter screen cannot help.
        if let Some(Err(e)) = &path[0].fixed_point {
            return Ok(Some((
                path[0].clone(),
                false,
                format!(
                    "the first feasible candidate meets the Monte-Carlo constraint but fails \
                 generation's fixed-point step check ({e})"
                ),
            )));
        }
        Ok(None)
    }

    fn spread_start(&self, from: &Knobs, spread_hz: &[f64]) -> Knobs {
        let mut k = from.clone();
        if !self.spec.knobs.contains(&TuneKnob::StateWeight) {
            return k;
        }
        let two_pi = 2.0 * std::f64::consts::PI;
        let (lo, hi) = self.spec.bounds.state_weight;
        let mut slope = vec![0.5f64; k.state_weight.len()];
        let mut last: Vec<Option<(f64, f64)>> = vec![None; k.state_weight.len()];
        for _ in 0..8 {
            let design = k.apply(&self.base.design);
            let Ok(g) = evaluate::variant(self.base, &design) else {
                break;
            };
            let sigma = evaluate::estimator_decay_rates(&g);
            let mut changed = false;
            for i in 0..k.state_weight.len() {
                let target = two_pi * spread_hz[i];
                if !(sigma[i].is_finite() && target.is_finite() && sigma[i] > 0.0) {
                    continue;
                }
                let w = k.state_weight[i];
                if let Some((w0, s0)) = last[i]
                    && w != w0
                    && sigma[i] != s0
                {
                    slope[i] = ((sigma[i] / s0).ln() / (w / w0).ln()).clamp(0.1, 1.0);
                }
                last[i] = Some((w, sigma[i]));
                if sigma[i] >= target {
                    continue;
                }
                let factor = (target / sigma[i]).powf(1.0 / slope[i]).clamp(1.0, 1e3);
                let new = super::knobs::round_significant(
                    (w * factor).clamp(lo, hi),
                    super::knobs::SIGNIFICANT_DIGITS,
                );
                if new != w {
                    k.state_weight[i] = new;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        k
    }
}

/// Step factors of the repair stage, in the order tried when no move helps (module doc).
const REPAIR_FACTORS: [f64; 4] = [2.0, 4.0, std::f64::consts::SQRT_2, 1.189_207_115_002_721];

fn fmt_move(change: Option<Move>) -> String {
    match change {
        Some(m) => {
            let step = if m.factor >= 1.0 {
                format!("{} ×{:.3}", m.param.label(), m.factor)
            } else {
                format!("{} ÷{:.3}", m.param.label(), 1.0 / m.factor)
            };
            if m.keeps_damping {
                format!("{step} (gain rescaled to keep the damping)")
            } else {
                step
            }
        }
        None => "—".into(),
    }
}

/// Run the search on the nominal generation `g` of a design (`g.design.tune`, or the
/// defaults, states the problem).
pub fn run(g: &Generated, spec: &TuneSpec, options: &Options) -> Result<Outcome, Error> {
    match options.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| Error::Stage {
                stage: "tune",
                message: e.to_string(),
            })?
            .install(|| run_in_pool(g, spec, options)),
        None => run_in_pool(g, spec, options),
    }
}

fn run_in_pool(g: &Generated, spec: &TuneSpec, options: &Options) -> Result<Outcome, Error> {
    let base_knobs = Knobs::of(&g.design);
    let mut s = Search {
        base: g,
        spec,
        params: Param::all(&spec.knobs, g.modes.len(), g.design.sensors.len()),
        base_knobs: base_knobs.clone(),
        history: Vec::new(),
        evaluations: 0,
        options: *options,
        screen_trials: spec.screen_trials,
    };
    let frequency_spread_hz =
        evaluate::frequency_spread(g, spec.spread, spec.confirm_trials, spec.seed)?;
    // The problem of the current stage: `screen_trials` grows ×4 (up to the confirmation
    // set) each time a screened result fails its confirmation.
    let mut st = spec.clone();

    let (initial, cur) = s.start(&base_knobs, &frequency_spread_hz, &st)?;
    let (best, met, message) = s.rounds(cur, &mut st)?;
    // Never return something worse than an initial design that already meets everything.
    let (best, met, message) =
        if initial.confirmed(spec) && !(met && best.noise() <= initial.noise()) {
            (
                initial.clone(),
                true,
                "the design already met the constraints and no confirmed improvement was found"
                    .to_string(),
            )
        } else {
            (best, met, message)
        };
    s.say(&format!(
        "result: noise {:.4e}, confirm {}: {message}",
        best.noise(),
        fmt_rob(&best.confirm)
    ));
    Ok(Outcome {
        spec: spec.clone(),
        initial,
        best,
        met,
        message,
        history: s.history,
        frequency_spread_hz,
    })
}

impl Search<'_> {
    /// Steps 1 and 2: the initial design, confirmed, and the point the search starts from
    /// (the spread start when it violates the constraints less than the initial design).
    fn start(
        &mut self,
        base_knobs: &Knobs,
        frequency_spread_hz: &[f64],
        st: &TuneSpec,
    ) -> Result<(Candidate, Candidate), Error> {
        let spec = self.spec;
        // 1. Initial.
        let mut initial = self
            .evaluate_batch(vec![(base_knobs.clone(), None)], Stage::Initial, |_| true)?
            .remove(0);
        self.confirm(&mut initial)?;
        self.say(&format!(
            "initial: noise {:.4e}, settling worst {}, screen {}, confirm {}",
            initial.noise(),
            initial
                .nominal
                .as_ref()
                .ok()
                .and_then(|n| n.settling_worst())
                .map_or("—".to_string(), |t| format!("{t:.2} s")),
            fmt_rob(&initial.screen),
            fmt_rob(&initial.confirm)
        ));
        let mut cur = initial.clone();
        if !initial.confirmed(spec) {
            // 2. Spread start.
            let start = self.spread_start(base_knobs, frequency_spread_hz);
            if start != *base_knobs {
                let c = self
                    .evaluate_batch(vec![(start, None)], Stage::SpreadStart, |_| true)?
                    .remove(0);
                self.say(&format!(
                    "spread start: noise {:.4e}, violation {:.3}, screen {}",
                    c.noise(),
                    c.violation(st),
                    fmt_rob(&c.screen)
                ));
                if c.violation(st) < cur.violation(st) {
                    cur = c;
                }
            }
        }
        Ok((initial, cur))
    }

    /// Steps 3 to 5 in rounds, each with a stricter screen than the last, until a path
    /// confirms, the search gives up, or the budget is spent: (best, met, message).
    fn rounds(
        &mut self,
        mut cur: Candidate,
        st: &mut TuneSpec,
    ) -> Result<(Candidate, bool, String), Error> {
        let spec = self.spec;
        let mut round = 0;
        let (best, met, message) = loop {
            // Re-screen the starting point on this stage's trials.
            if cur.nominal.is_ok() && cur.screen.is_some_and(|r| r.trials != self.screen_trials) {
                let k = cur.knobs.clone();
                let change = self
                    .history
                    .iter()
                    .rev()
                    .find(|h| h.candidate.knobs == k)
                    .and_then(|h| h.change);
                cur = self
                    .evaluate_batch(vec![(k, change)], Stage::Repair, |_| true)?
                    .remove(0);
            }
            // 3. Repair.
            if let Some(verdict) = self.repair(&mut cur, st, &mut round)? {
                break verdict;
            }
            // 4. Descent (from a feasible point).
            let mut path = self.descent(&mut cur, st, &mut round)?;
            // 5. Confirm.
            if let Some(verdict) = self.confirm_path(&mut path, spec)? {
                break verdict;
            }
            let last = path.len() - 1;
            // Nothing on the path confirmed: a stricter screen, from the path's end.
            if self.screen_trials >= spec.confirm_trials || !self.budget_left() {
                break (
                    path[last].clone(),
                    false,
                    "feasible on the screening trials but not on the confirmation trials"
                        .to_string(),
                );
            }
            self.screen_trials = (4 * self.screen_trials).min(spec.confirm_trials);
            st.screen_trials = self.screen_trials;
            self.say(&format!(
                "confirmation failed ({}): screening on {} trials now",
                fmt_rob(&path[last].confirm),
                self.screen_trials
            ));
            cur = path[last].clone();
        };
        Ok((best, met, message))
    }
}

pub fn fmt_rob(r: &Option<evaluate::Robustness>) -> String {
    match r {
        Some(r) => format!(
            "{}/{} unstable (Wilson {:.2}–{:.2} %)",
            r.unstable,
            r.trials,
            100.0 * r.wilson95.0,
            100.0 * r.wilson95.1
        ),
        None => "—".into(),
    }
}
