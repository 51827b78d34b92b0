//! Rigorous ℓ1 bounds of every node of a cascade (the headroom the state scaling needs),
//! from the sections' poles and a simulated head.

use super::*;

/// Time constant (samples) of the slowest pole of a cascade: `−1/ln ρ`, ρ the largest pole
/// modulus, computed from the offsets `2 + a1`, `1 + a1 + a2`.
pub fn slowest_time_constant(sections: &[Sos]) -> f64 {
    let mut ln_rho = f64::NEG_INFINITY;
    for s in sections {
        let l = if s.a2 == 0.0 {
            // z (z + a1): poles 0 and −a1.
            s.a1.abs().ln()
        } else {
            let p = 2.0 + s.a1;
            let q = (1.0 + s.a1) + s.a2;
            let disc = p * p - 4.0 * q;
            if disc < 0.0 {
                0.5 * (s.a2 - 1.0).ln_1p()
            } else {
                // δ² + p δ + q = 0, the roots without cancellation.
                let d1 = -0.5 * (p + disc.sqrt().copysign(p));
                let d2 = if d1 != 0.0 { q / d1 } else { 0.0 };
                let ln_abs = |d: f64| {
                    if d > -1.0 {
                        d.ln_1p()
                    } else {
                        (1.0 + d).abs().ln()
                    }
                };
                ln_abs(d1).max(ln_abs(d2))
            }
        };
        ln_rho = ln_rho.max(l);
    }
    if ln_rho >= 0.0 {
        f64::INFINITY
    } else if ln_rho == f64::NEG_INFINITY {
        0.0
    } else {
        -1.0 / ln_rho
    }
}

/// Samples for a run covering `k` time constants, within [MIN_SAMPLES, MAX_SAMPLES].
pub(super) fn samples_for(tau: f64, k: f64) -> usize {
    let n = (k * tau).ceil();
    if n.is_finite() && n < MAX_SAMPLES as f64 {
        (n as usize).max(MIN_SAMPLES) // < 2^22: exact
    } else {
        MAX_SAMPLES
    }
}

/// The two poles of a section `1 + a1 z⁻¹ + a2 z⁻²` as `z = 1 + δ` (roots of
/// `δ² + (2 + a1) δ + (1 + a1 + a2) = 0`, computed without cancellation), with their
/// stability margins `1 − |z|`.
#[derive(Clone, Copy, Debug)]
pub(super) struct SectionPoles {
    pub(super) z: [num_complex::Complex64; 2],
    /// `1 − |z_i|`, computed from the offsets (accurate when |z| is near 1).
    pub(super) margin: [f64; 2],
    /// |z1 z2| = |a2|.
    pub(super) product: f64,
}

impl SectionPoles {
    pub(super) fn of(s: &Sos) -> SectionPoles {
        let p = 2.0 + s.a1;
        let q = (1.0 + s.a1) + s.a2;
        SectionPoles::from_parts(p, q, s.a2, 1.0 - s.a2)
    }

    /// The poles of `δ² + p δ + q` (z = 1 + δ) given the offsets themselves, as the
    /// fixed-point shadow stores them (offset form: p = −α, q = −β), with `a2 = 1 − p + q`
    /// and `1 − a2 = p − q` formed from the small offsets, not from a2 near 1.
    pub(super) fn of_offsets(p: f64, q: f64) -> SectionPoles {
        let one_minus_a2 = p - q;
        SectionPoles::from_parts(p, q, 1.0 - one_minus_a2, one_minus_a2)
    }

    fn from_parts(p: f64, q: f64, a2: f64, one_minus_a2: f64) -> SectionPoles {
        use num_complex::Complex64;
        let disc = p * p - 4.0 * q;
        if disc < 0.0 {
            // Complex pair: |z|² = a2 > 0, 1 − |z| = (1 − a2)/(1 + |z|) (1 − a2 exact near 1).
            let im = 0.5 * (-disc).sqrt();
            let re = 1.0 - 0.5 * p;
            let r = a2.sqrt();
            let m = one_minus_a2 / (1.0 + r);
            SectionPoles {
                z: [Complex64::new(re, im), Complex64::new(re, -im)],
                margin: [m, m],
                product: a2.abs(),
            }
        } else {
            let d1 = -0.5 * (p + disc.sqrt().copysign(p));
            let d2 = if d1 != 0.0 { q / d1 } else { -p - d1 };
            let margin = |d: f64| {
                let z = 1.0 + d;
                if z >= 0.0 { -d } else { 2.0 + d }
            };
            SectionPoles {
                z: [Complex64::new(1.0 + d1, 0.0), Complex64::new(1.0 + d2, 0.0)],
                margin: [margin(d1), margin(d2)],
                product: a2.abs(),
            }
        }
    }
}

/// Relative margin added to every tail bound to cover the f64 rounding of the bound's own
/// evaluation (its terms are computed with relative errors of a few ulps).
pub(super) const BOUND_MARGIN: f64 = 1e-9;

/// A rigorous upper bound of `Σ_{m≥0} |s_m|` for a sequence obeying the section's
/// recurrence `s_{m+2} = −a1 s_{m+1} − a2 s_m`, i.e. `s_m = c A^m x` for the section's 2×2
/// state matrix A (whose characteristic polynomial is `z² + a1 z + a2`, Cayley–Hamilton),
/// given `s0 = c x` and `s1 = c A x`. The smaller of two bounds, both exact inequalities:
///
/// 1. **Modal** (distinct poles z1 ≠ z2): `s_m = κ1 z1^m + κ2 z2^m` with
///    `κ1 = (s1 − z2 s0)/(z1 − z2)`, `κ2 = (z1 s0 − s1)/(z1 − z2)`, so
///    `Σ|s_m| ≤ |κ1|/(1 − |z1|) + |κ2|/(1 − |z2|)` (for a lightly damped complex pair this
///    is within π/2 of the true sum).
/// 2. **Generic** (any poles, also repeated): `s_m = s0 u_m + s1 g_{m−1}` with
///    `g_k = Σ_{i=0}^{k} z1^i z2^{k−i}` (`g_{−1} = 0`) and `u_m = −a2 g_{m−2}` for m ≥ 2;
///    `|g_k| ≤ (k + 1) ρ^k`, ρ = max|z_i|, and `Σ_{k≥0} (k+1) ρ^k = 1/(1 − ρ)²` give
///    `Σ|s_m| ≤ |s0| (1 + |a2| G) + |s1| G`, `G = 1/(1 − ρ)²`.
///
/// ∞ when a pole is on or outside the unit circle.
pub(super) fn recurrence_l1_bound(p: &SectionPoles, s0: f64, s1: f64) -> f64 {
    let worst_margin = p.margin[0].min(p.margin[1]);
    // (NaN margins, from non-finite coefficients, also give no bound.)
    if worst_margin.is_nan() || worst_margin <= 0.0 {
        return f64::INFINITY;
    }
    let (a0, a1) = (s0.abs(), s1.abs());
    if a0 == 0.0 && a1 == 0.0 {
        return 0.0;
    }
    let g = 1.0 / (worst_margin * worst_margin);
    let generic = a0 * (1.0 + p.product * g) + a1 * g;
    let diff = p.z[0] - p.z[1];
    let modal = if diff.norm() > 0.0 {
        let k1 = (s1 - p.z[1] * s0) / diff;
        let k2 = (p.z[0] * s0 - s1) / diff;
        // Rounding of κ: a few ulps of the terms before the division.
        let err = 8.0 * f64::EPSILON * (a1 + 2.0 * a0) / diff.norm();
        (k1.norm() + err) / p.margin[0] + (k2.norm() + err) / p.margin[1]
    } else {
        f64::INFINITY
    };
    generic.min(modal) * (1.0 + BOUND_MARGIN)
}

/// One section's linear shadow in `form`: state `[w, u]` (offset biquad, as
/// `sos::Biquad`) or `[h1, h2]` (direct form II); returns the output.
#[inline]
pub(super) fn shadow_step(form: Form, q: &Biquad, s: &Sos, st: &mut [f64; 2], v: f64) -> f64 {
    match form {
        Form::OffsetBiquad => q.step(st, v),
        Form::Direct => {
            let [h1, h2] = *st;
            let h = v - s.a1 * h1 - s.a2 * h2;
            *st = [h, h1];
            h + s.b1 * h1 + s.b2 * h2
        }
    }
}

/// A second-order section as the ℓ1 bounds see it: one f64 step of its recursion, and its
/// poles. Implemented by the designed section in a form ([`DesignedSection`]) and by the
/// fixed-point shadow with the stored coefficients (`shadow::ShadowSection`).
pub(super) trait LinearSection {
    /// One sample: state, input → output (the state updated).
    fn step(&self, st: &mut [f64; 2], v: f64) -> f64;
    fn poles(&self) -> SectionPoles;
    /// The state entries the structure stores independently: 2 (offset form), 1 (direct
    /// form: the second entry is the first delayed, so it has the same ℓ1 norm).
    fn independent_states(&self) -> usize;
}

/// A designed section (exact f64 coefficients) run in `form`.
pub(super) struct DesignedSection<'a> {
    form: Form,
    quad: Biquad,
    sos: &'a Sos,
}

impl LinearSection for DesignedSection<'_> {
    #[inline]
    fn step(&self, st: &mut [f64; 2], v: f64) -> f64 {
        shadow_step(self.form, &self.quad, self.sos, st, v)
    }

    fn poles(&self) -> SectionPoles {
        SectionPoles::of(self.sos)
    }

    fn independent_states(&self) -> usize {
        if self.form == Form::OffsetBiquad {
            2
        } else {
            1
        }
    }
}

/// A section's recursion `x' = A x + b v`, `y = c x + d v`, read off its own f64 step (one
/// step from each unit state and from a unit input), so that every bound is of exactly
/// the recursion simulated; and its poles.
#[derive(Clone, Copy, Debug)]
pub(super) struct SectionMap {
    /// The columns of A.
    a: [[f64; 2]; 2],
    c: [f64; 2],
    pub(super) b: [f64; 2],
    pub(super) d: f64,
    poles: SectionPoles,
}

impl SectionMap {
    pub(super) fn read(s: &impl LinearSection) -> SectionMap {
        let step = |x: [f64; 2], v: f64| {
            let mut x = x;
            let y = s.step(&mut x, v);
            (x, y)
        };
        let (col0, c0) = step([1.0, 0.0], 0.0);
        let (col1, c1) = step([0.0, 1.0], 0.0);
        let (b, d) = step([0.0, 0.0], 1.0);
        SectionMap {
            a: [col0, col1],
            c: [c0, c1],
            b,
            d,
            poles: s.poles(),
        }
    }

    fn apply(&self, x: [f64; 2]) -> [f64; 2] {
        let [col0, col1] = self.a;
        [
            col0[0] * x[0] + col1[0] * x[1],
            col0[1] * x[0] + col1[1] * x[1],
        ]
    }

    fn out(&self, x: [f64; 2]) -> f64 {
        self.c[0] * x[0] + self.c[1] * x[1]
    }

    /// Upper bound of `Σ_{m≥0} |c A^m x|`: the output of the free response from state x.
    pub(super) fn output_l1(&self, x: [f64; 2]) -> f64 {
        recurrence_l1_bound(&self.poles, self.out(x), self.out(self.apply(x)))
    }

    /// Upper bound of `Σ_{m≥0} |(A^m x)_j|`: state entry j of the free response from x.
    pub(super) fn state_l1(&self, j: usize, x: [f64; 2]) -> f64 {
        recurrence_l1_bound(&self.poles, x[j], self.apply(x)[j])
    }
}

/// The transpose of a section's recursion, `ξ' = Aᵀ ξ + cᵀ ν`, `ν_out = bᵀ ξ + d ν` (the
/// same poles). Run in reverse section order behind a unit impulse, the transposed cascade's
/// nodes are the impulse responses *from* each node of the cascade *to* its output
/// (`Σ_m C A^m e_j` read through the adjoint: for x' = A x + B v, y = C x, the response
/// to a unit injection into state j is `C A^m e_j = (Aᵀ)^m Cᵀ · e_j`), so one simulation
/// gives the ℓ1 norms of every rounding point's path to the output (`rounding.rs`).
pub(super) struct TransposedSection(pub(super) SectionMap);

impl LinearSection for TransposedSection {
    #[inline]
    fn step(&self, st: &mut [f64; 2], v: f64) -> f64 {
        let m = &self.0;
        let [col0, col1] = m.a;
        let y = m.b[0] * st[0] + m.b[1] * st[1] + m.d * v;
        *st = [
            col0[0] * st[0] + col0[1] * st[1] + m.c[0] * v,
            col1[0] * st[0] + col1[1] * st[1] + m.c[1] * v,
        ];
        y
    }

    fn poles(&self) -> SectionPoles {
        self.0.poles
    }

    fn independent_states(&self) -> usize {
        2
    }
}

/// Head length of the ℓ1 simulation: [`L1_HEAD_TIME_CONSTANTS`] time constants of the
/// slowest pole (at least 4096 samples, at most [`MAX_SAMPLES`]); the rest is bounded
/// analytically ([`l1_norms`]).
pub(super) fn l1_head(tau: f64) -> usize {
    samples_for(tau, L1_HEAD_TIME_CONSTANTS).max(4 * MIN_SAMPLES)
}

/// Time constants of the slowest pole simulated before the analytic tail bound.
/// Three keep the bound within 26 % of the norm on triple_xp (the test
/// `l1_bounds_of_every_triple_xp_bank_hold_and_are_tight`).
pub const L1_HEAD_TIME_CONSTANTS: f64 = 3.0;

/// Upper bounds of the ℓ1 norms of the impulse responses from the bank input to each node
/// in the f64 shadow of the structure `form`: per section `(state, output)` (state: the
/// larger of the state entries the structure stores), and so the final output.
///
/// `‖h‖₁ = Σ_{k<N} |h_k| + Σ_{k≥N} |h_k|`: the head (N = `head` samples) is simulated, the
/// tail is bounded section by section. After N samples the impulse has passed; section i
/// holds the state x_i[N] and is driven by the tail of section i − 1's output. By
/// superposition and Young's inequality (‖g ∗ v‖₁ ≤ ‖g‖₁ ‖v‖₁) its tails satisfy
/// `T_i ≤ F_i + H_i · T_{i−1}` (T_0 = 0): F_i the ℓ1 norm of the free response from x_i[N],
/// H_i the ℓ1 norm of the section's own impulse response (input → that node, `|d|` plus the
/// state part). Every F and H is `Σ_{m≥0} |c A^m x|` for the section's 2×2 matrix A, bounded
/// by [`recurrence_l1_bound`]. The state matrix, b, c and d are read off the shadow itself
/// (one step from each unit state and from a unit input), so the bound is of exactly the
/// recursion simulated. Rigorous for the f64 shadow (up to [`BOUND_MARGIN`]); ∞ for a
/// bank with a pole on or outside the unit circle.
pub(super) fn l1_norms(c: &Cascade, form: Form, head: usize) -> Vec<(f64, f64)> {
    let sections: Vec<DesignedSection> = c
        .sections
        .iter()
        .map(|s| DesignedSection {
            form,
            quad: Biquad::from_sos(s),
            sos: s,
        })
        .collect();
    l1_norms_of(c.gain, &sections, head)
}

/// [`l1_norms`] of any cascade of sections behind a gain (the designed sections in a form,
/// or the fixed-point shadow with the stored coefficients).
pub(super) fn l1_norms_of(
    gain: f64,
    sections: &[impl LinearSection],
    head: usize,
) -> Vec<(f64, f64)> {
    let n = sections.len();
    let mut st = vec![[0.0f64; 2]; n];
    let mut acc = vec![[0.0f64; 3]; n];
    for k in 0..head {
        let mut v = if k == 0 { gain } else { 0.0 };
        for i in 0..n {
            v = sections[i].step(&mut st[i], v);
            acc[i][0] += st[i][0].abs();
            if sections[i].independent_states() == 2 {
                // The direct form's second state is the first one delayed: same ℓ1 norm.
                acc[i][1] += st[i][1].abs();
            }
            acc[i][2] += v.abs();
        }
    }
    let mut tail_in = 0.0f64;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let map = SectionMap::read(&sections[i]);
        let x = st[i];
        let free_out = map.output_l1(x);
        let h_out = map.d.abs() + map.output_l1(map.b);
        let mut state_bound = 0.0f64;
        for (j, head_sum) in acc[i]
            .iter()
            .take(sections[i].independent_states())
            .enumerate()
        {
            let free = map.state_l1(j, x);
            let h = map.state_l1(j, map.b);
            state_bound = state_bound.max(head_sum + free + h * tail_in);
        }
        let tail_out = free_out + h_out * tail_in;
        out.push((state_bound, acc[i][2] + tail_out));
        tail_in = tail_out;
    }
    out
}
