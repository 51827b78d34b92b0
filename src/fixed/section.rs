//! One bank in fixed point: its sections (offset biquad or direct form II), their
//! per-coefficient exponents and state scaling, and one sample through them.

use super::*;

/// A product term `round(m · x · 2^(−r))` (coefficient mantissa m, shift r from the
/// coefficient's and the nodes' exponents).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Term {
    pub m: i32,
    pub r: i32,
}

impl Term {
    /// The term feeding node exponent `to` from node exponent `from` with coefficient `c`:
    /// `c·x = m·2^(−s)·n·2^from = round(m·n·2^(from − s − to)) · 2^to`.
    pub(super) fn new(c: Coef, from: i32, to: i32) -> Term {
        Term {
            m: c.m,
            r: to - from + c.s,
        }
    }

    /// A plain move of a node value to another exponent (coefficient exactly 1).
    pub(super) fn unit(from: i32, to: i32) -> Term {
        Term { m: 1, r: to - from }
    }

    #[inline]
    pub(super) fn apply(self, x: i64) -> i128 {
        round_shift(i128::from(self.m) * i128::from(x), self.r)
    }
}

/// The smallest shift of a term for which a section's sums cannot overflow i128 without
/// saturating additions ([`FixedSection::step_narrow`]): at most 2^30 of left shift.
pub const NARROW_SHIFT: i32 = -30;

/// One fixed-point section.
#[derive(Clone, Debug, PartialEq)]
pub enum FixedSection {
    /// Offset biquad form (module doc); state `[w, u]` at exponent `state_exp`.
    Offset {
        v_to_w: Term,
        alpha: Term,
        beta_w: Term,
        v_to_y: Term,
        gamma: Term,
        beta_y: Term,
        nu: Term,
        coefs: [Coef; 4],
        state_exp: i32,
        out_exp: i32,
    },
    /// Direct form II: `h = v − a1·h1 − a2·h2`, `y = h + b1·h1 + b2·h2`; state `[h1, h2]`.
    Direct {
        v_to_h: Term,
        a1: Term,
        a2: Term,
        h_to_y: Term,
        b1: Term,
        b2: Term,
        coefs: [Coef; 4],
        state_exp: i32,
        out_exp: i32,
    },
}

impl FixedSection {
    /// One sample: input `v` (the previous node), state, saturation counter → output node.
    #[inline]
    pub fn step(&self, st: &mut [i64; 2], v: i64, sat: &mut u64) -> i64 {
        match self {
            FixedSection::Offset {
                v_to_w,
                alpha,
                beta_w,
                v_to_y,
                gamma,
                beta_y,
                nu,
                ..
            } => {
                let [w, u] = *st;
                let new_w = v_to_w
                    .apply(v)
                    .saturating_add(i128::from(w))
                    .saturating_add(alpha.apply(w))
                    .saturating_add(beta_w.apply(u));
                let y = v_to_y
                    .apply(v)
                    .saturating_add(gamma.apply(w))
                    .saturating_add(beta_y.apply(u))
                    .saturating_add(nu.apply(u));
                *st = [sat64(new_w, sat), sat64(i128::from(w) + i128::from(u), sat)];
                sat64(y, sat)
            }
            FixedSection::Direct {
                v_to_h,
                a1,
                a2,
                h_to_y,
                b1,
                b2,
                ..
            } => {
                let [h1, h2] = *st;
                let h = v_to_h
                    .apply(v)
                    .saturating_sub(a1.apply(h1))
                    .saturating_sub(a2.apply(h2));
                let h = sat64(h, sat);
                let y = h_to_y
                    .apply(h)
                    .saturating_add(b1.apply(h1))
                    .saturating_add(b2.apply(h2));
                *st = [h, h1];
                sat64(y, sat)
            }
        }
    }

    /// [`FixedSection::step`] with plain additions, for a section whose every term shifts
    /// by [`NARROW_SHIFT`] or more ([`FixedSection::is_narrow`]): then each term is below
    /// 2^124 in magnitude (|m| < 2^31, |x| < 2^63, at most 2^30 of left shift) and a sum of
    /// four below 2^127, so no saturating addition of [`FixedSection::step`] can saturate
    /// and both give the same value (also for saturated i64 inputs). The terms that do not
    /// depend on the section input are summed first, so the input's path through the
    /// cascade is one addition per node. `cargo bench --bench pipeline` prints the gain
    /// (the closed-loop pairs of triple_xp: 4.45 s → 4.27 s on one thread).
    #[inline]
    pub fn step_narrow(&self, st: &mut [i64; 2], v: i64, sat: &mut u64) -> i64 {
        match self {
            FixedSection::Offset {
                v_to_w,
                alpha,
                beta_w,
                v_to_y,
                gamma,
                beta_y,
                nu,
                ..
            } => {
                let [w, u] = *st;
                let new_w = alpha.apply(w) + beta_w.apply(u) + i128::from(w) + v_to_w.apply(v);
                let y = gamma.apply(w) + beta_y.apply(u) + nu.apply(u) + v_to_y.apply(v);
                *st = [sat64(new_w, sat), sat64(i128::from(w) + i128::from(u), sat)];
                sat64(y, sat)
            }
            FixedSection::Direct {
                v_to_h,
                a1,
                a2,
                h_to_y,
                b1,
                b2,
                ..
            } => {
                let [h1, h2] = *st;
                let h = v_to_h.apply(v) - (a1.apply(h1) + a2.apply(h2));
                let h = sat64(h, sat);
                let y = b1.apply(h1) + b2.apply(h2) + h_to_y.apply(h);
                *st = [h, h1];
                sat64(y, sat)
            }
        }
    }

    /// Every term shifts by at least [`NARROW_SHIFT`] (see [`FixedSection::step_narrow`]).
    pub fn is_narrow(&self) -> bool {
        let (state, output) = self.terms();
        state.iter().chain(&output).all(|t| t.r >= NARROW_SHIFT)
    }

    /// The terms summed into the first state entry (w' or h) and into the output, in the
    /// order of [`FixedSection::step`].
    pub fn terms(&self) -> (Vec<Term>, Vec<Term>) {
        match *self {
            FixedSection::Offset {
                v_to_w,
                alpha,
                beta_w,
                v_to_y,
                gamma,
                beta_y,
                nu,
                ..
            } => (vec![v_to_w, alpha, beta_w], vec![v_to_y, gamma, beta_y, nu]),
            FixedSection::Direct {
                v_to_h,
                a1,
                a2,
                h_to_y,
                b1,
                b2,
                ..
            } => (vec![v_to_h, a1, a2], vec![h_to_y, b1, b2]),
        }
    }

    pub fn out_exp(&self) -> i32 {
        match self {
            FixedSection::Offset { out_exp, .. } | FixedSection::Direct { out_exp, .. } => *out_exp,
        }
    }

    pub fn state_exp(&self) -> i32 {
        match self {
            FixedSection::Offset { state_exp, .. } | FixedSection::Direct { state_exp, .. } => {
                *state_exp
            }
        }
    }

    /// The stored coefficients: `[α, β, γ, ν]` (offset) or `[a1, a2, b1, b2]` (direct).
    pub fn coefs(&self) -> [Coef; 4] {
        match self {
            FixedSection::Offset { coefs, .. } | FixedSection::Direct { coefs, .. } => *coefs,
        }
    }
}

/// One bank in fixed point: input `i32` at `input_exp`, clamped to ±`input_limit`;
/// output `i32` at `output_exp`.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedBank {
    pub name: String,
    pub form: Form,
    /// The input's full scale (design units).
    pub input_full_scale: f64,
    pub input_exp: i32,
    /// The input's full scale in counts (|x| is clamped to it).
    pub input_limit: i32,
    pub output_exp: i32,
    pub gain: Coef,
    /// The gain term into the first node (exponent `gain_exp`).
    pub gain_term: Term,
    pub gain_exp: i32,
    pub sections: Vec<FixedSection>,
    /// The last node to the output signal.
    pub out_term: Term,
    /// Slowest pole's time constant in samples (∞ for a pole on the unit circle).
    pub time_constant: f64,
    /// Peak bound of the output for inputs within full scale (`‖h‖₁ · FS`).
    pub output_bound: f64,
    /// Every section is [`FixedSection::is_narrow`]: [`FixedBank::step`] runs them with
    /// plain additions (the same values). Set at construction only (true is safe only when
    /// it holds); [`FixedBank::use_saturating_sums`] turns it off.
    pub(super) narrow: bool,
}

/// The four coefficients a section stores in `form`, before quantisation: offset biquad
/// `[α, β, γ, ν] = [−(2 + a1), −D₁, b1 − a1, N₁]` with `D₁ = (1 + a1) + a2`,
/// `N₁ = (1 + b1) + b2` (module doc); direct form II `[a1, a2, b1, b2]`.
pub(super) fn form_coefficients(s: &Sos, form: Form) -> [f64; 4] {
    match form {
        Form::OffsetBiquad => {
            let d1 = (1.0 + s.a1) + s.a2;
            let n1 = (1.0 + s.b1) + s.b2;
            [-(2.0 + s.a1), -d1, s.b1 - s.a1, n1]
        }
        Form::Direct => [s.a1, s.a2, s.b1, s.b2],
    }
}

/// Exponent E of a node whose peak is `bound`, with `bits` magnitude bits:
/// the smallest E with `bound ≤ 2^(bits + E)`. A zero bound gets `fallback`.
pub(super) fn exponent_for(bound: f64, bits: i32, fallback: i32) -> i32 {
    if bound <= 0.0 || !bound.is_finite() {
        return fallback;
    }
    let mut e = bound.log2().ceil() as i32 - bits; // finite: fits
    while bound > 2f64.powi(bits + e) {
        e += 1;
    }
    while bound <= 2f64.powi(bits + e - 1) {
        e -= 1;
    }
    e
}

impl FixedBank {
    /// The fixed-point realisation of `cascade` for inputs of full scale `input_full_scale`
    /// (module doc: exponents from ℓ1 bounds, coefficients with `bits`-bit mantissas).
    ///
    /// # Panics
    /// If `bits` is outside 2–32, or a coefficient or the full scale is not finite.
    pub fn new(
        name: &str,
        cascade: &Cascade,
        input_full_scale: f64,
        bits: u32,
        form: Form,
    ) -> FixedBank {
        let plan = BankPlan::new(cascade.clone(), form);
        FixedBank::planned(name, &plan, input_full_scale, bits)
    }

    /// [`FixedBank::new`] from precomputed ℓ1 bounds (in the plan's form).
    pub(super) fn planned(
        name: &str,
        plan: &BankPlan,
        input_full_scale: f64,
        bits: u32,
    ) -> FixedBank {
        let (cascade, form, tau, norms) = (&plan.cascade, plan.form, plan.tau, &plan.norms);
        let input_exp = exponent_for(input_full_scale, SIGNAL_MAGNITUDE_BITS, 0);
        let limit = (input_full_scale * 2f64.powi(-input_exp)).round();
        // ≤ 2^30 by the choice of the exponent.
        let input_limit = limit.clamp(1.0, f64::from(1u32 << SIGNAL_MAGNITUDE_BITS)) as i32;
        let fs = input_full_scale;
        let gain = Coef::quantise(cascade.gain, bits);
        let gain_exp = exponent_for(cascade.gain.abs() * fs, STATE_MAGNITUDE_BITS, input_exp);
        let mut from = gain_exp;
        let mut sections = Vec::with_capacity(cascade.sections.len());
        for (s, &(l1_state, l1_out)) in cascade.sections.iter().zip(norms) {
            let state_exp = exponent_for(l1_state * fs, STATE_MAGNITUDE_BITS, from);
            let out_exp = exponent_for(l1_out * fs, STATE_MAGNITUDE_BITS, from);
            let q = |c: f64| Coef::quantise(c, bits);
            let section = match form {
                Form::OffsetBiquad => {
                    let coefs = form_coefficients(s, form).map(q);
                    let [alpha, beta, gamma, nu] = coefs;
                    FixedSection::Offset {
                        v_to_w: Term::unit(from, state_exp),
                        alpha: Term::new(alpha, state_exp, state_exp),
                        beta_w: Term::new(beta, state_exp, state_exp),
                        v_to_y: Term::unit(from, out_exp),
                        gamma: Term::new(gamma, state_exp, out_exp),
                        beta_y: Term::new(beta, state_exp, out_exp),
                        nu: Term::new(nu, state_exp, out_exp),
                        coefs,
                        state_exp,
                        out_exp,
                    }
                }
                Form::Direct => {
                    let coefs = form_coefficients(s, form).map(q);
                    FixedSection::Direct {
                        v_to_h: Term::unit(from, state_exp),
                        a1: Term::new(coefs[0], state_exp, state_exp),
                        a2: Term::new(coefs[1], state_exp, state_exp),
                        h_to_y: Term::unit(state_exp, out_exp),
                        b1: Term::new(coefs[2], state_exp, out_exp),
                        b2: Term::new(coefs[3], state_exp, out_exp),
                        coefs,
                        state_exp,
                        out_exp,
                    }
                }
            };
            sections.push(section);
            from = out_exp;
        }
        let out_bound = norms.last().map_or(cascade.gain.abs(), |n| n.1) * fs;
        let output_exp = exponent_for(out_bound, SIGNAL_MAGNITUDE_BITS, input_exp);
        FixedBank {
            name: name.to_string(),
            form,
            input_full_scale,
            input_exp,
            input_limit,
            output_exp,
            gain,
            gain_term: Term::new(gain, input_exp, gain_exp),
            gain_exp,
            narrow: sections.iter().all(FixedSection::is_narrow),
            sections,
            out_term: Term::unit(from, output_exp),
            time_constant: tau,
            output_bound: out_bound,
        }
    }

    /// Whether [`FixedBank::step`] uses plain additions ([`FixedSection::step_narrow`]).
    pub fn narrow(&self) -> bool {
        self.narrow
    }

    /// Run every section with saturating additions ([`FixedSection::step`]): the same
    /// values, more slowly (for the benchmark's before/after).
    pub fn use_saturating_sums(&mut self) {
        self.narrow = false;
    }

    /// A zeroed state for this bank.
    pub fn new_state(&self) -> Vec<[i64; 2]> {
        vec![[0; 2]; self.sections.len()]
    }

    /// One sample: input x (counts at `input_exp`) → output (counts at `output_exp`).
    /// Integer only.
    #[inline]
    pub fn step(&self, st: &mut [[i64; 2]], x: i32, sat: &mut u64) -> i32 {
        let x = sat_to(i128::from(x), self.input_limit, sat);
        let mut v = sat64(self.gain_term.apply(i64::from(x)), sat);
        if self.narrow {
            for (s, state) in self.sections.iter().zip(st.iter_mut()) {
                v = s.step_narrow(state, v, sat);
            }
        } else {
            for (s, state) in self.sections.iter().zip(st.iter_mut()) {
                v = s.step(state, v, sat);
            }
        }
        sat_to(self.out_term.apply(v), i32::MAX, sat)
    }

    /// Input value (design units) → counts, rounded (test and check helper, not per-sample).
    pub fn input_counts(&self, x: f64) -> i32 {
        to_counts(x, self.input_exp)
    }

    /// Output counts → value.
    pub fn output_value(&self, y: i32) -> f64 {
        f64::from(y) * 2f64.powi(self.output_exp)
    }
}
