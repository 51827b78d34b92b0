//! The response of the coefficient quantisation, simulated as a difference.
//!
//! A bank in its form with the designed coefficients c (the f64 values the quantiser
//! rounds, [`form_coefficients`]) and the same bank with the stored ones `c_q = c + Δc`
//! (the shadow, `shadow.rs`) are two linear recursions. Subtracting the designed recursion
//! from the quantised one gives the recursion of their difference δ directly; with (w, u)
//! the designed state, v its input and δv the difference of the inputs, the offset form is
//!
//! ```text
//! δw' = δv + δw + α_q δw + β_q δu + Δα w + Δβ u
//! δu' = δw + δu
//! δy  = δv + γ_q δw + β_q δu + ν_q δu + Δγ w + Δβ u + Δν u
//! ```
//!
//! and direct form II (state h1, h2)
//!
//! ```text
//! δh = δv − a1_q δh1 − a2_q δh2 − Δa1 h1 − Δa2 h2,   δy = δh + b1_q δh1 + b2_q δh2 + Δb1 h1 + Δb2 h2
//! ```
//!
//! (exact identities; the gain node is `δ(g x) = g_q δx + Δg x`). Each Δc is exact in f64
//! (Sterbenz: `c_q / c ∈ [1 − 2^(2−B), 1 + 2^(2−B)]`). Simulated this way, in the offset
//! form, the f64 rounding of δ is of the order of 10^−16 of δ itself instead of 10^−16 of
//! the signals as when two simulations are subtracted (on triple_xp's estimator banks δ is
//! ~10^−8 of the signals and the rounding of a subtraction could reach 10^−4 of the peak by
//! the worst-case bound). In direct form II the state is ~1/ε² times the output for a pole
//! pair at 1 − ε, so f64 loses more (~10^−10 of the output near z = 1), against a δ at the
//! percent level there. The designed state enters δ only through Δc, so its own f64
//! rounding reaches δ multiplied by ≤ 2^(2−B). Neither f64 effect is bounded: the step
//! check's figures are upper bounds up to the f64 rounding of this simulation.

use super::*;

/// One section's coefficients: designed, stored, and their difference.
#[derive(Clone, Copy, Debug)]
struct DeltaSection {
    c: [f64; 4],
    q: [f64; 4],
    d: [f64; 4],
}

/// A bank run twice at once: the designed recursion and the difference of the stored one
/// from it (module doc), tracking the largest value every node of the stored recursion
/// takes (for the saturation proof, in the order of [`BankRounding::nodes`]).
#[derive(Clone, Debug)]
pub(super) struct DeltaBank {
    form: Form,
    gain: f64,
    gain_q: f64,
    gain_delta: f64,
    sections: Vec<DeltaSection>,
    x: Vec<[f64; 2]>,
    dx: Vec<[f64; 2]>,
    /// max |designed + δ| per node: gain node, per section state and output, output.
    peaks: Vec<f64>,
}

impl DeltaBank {
    /// `bank` (the stored coefficients) against `designed` (its cascade).
    pub(super) fn new(bank: &FixedBank, designed: &Cascade) -> DeltaBank {
        let sections: Vec<DeltaSection> = bank
            .sections
            .iter()
            .zip(&designed.sections)
            .map(|(fs, s)| {
                let c = form_coefficients(s, bank.form);
                let q = fs.coefs().map(Coef::value);
                DeltaSection {
                    c,
                    q,
                    d: [q[0] - c[0], q[1] - c[1], q[2] - c[2], q[3] - c[3]],
                }
            })
            .collect();
        let n = sections.len();
        DeltaBank {
            form: bank.form,
            gain: designed.gain,
            gain_q: bank.gain.value(),
            gain_delta: bank.gain.value() - designed.gain,
            sections,
            x: vec![[0.0; 2]; n],
            dx: vec![[0.0; 2]; n],
            peaks: vec![0.0; 2 * n + 2],
        }
    }

    /// One sample: designed input v and its difference δv → designed output and its
    /// difference.
    #[inline]
    pub(super) fn step(&mut self, v: f64, dv: f64) -> (f64, f64) {
        let mut y = self.gain * v;
        let mut dy = self.gain_q * dv + self.gain_delta * v;
        let peaks = &mut self.peaks;
        peaks[0] = peaks[0].max((y + dy).abs());
        for (k, ((s, x), dx)) in self
            .sections
            .iter()
            .zip(&mut self.x)
            .zip(&mut self.dx)
            .enumerate()
        {
            let ([c0, c1, c2, c3], [q0, q1, q2, q3], [d0, d1, d2, d3]) = (s.c, s.q, s.d);
            let (v, dv) = (y, dy);
            match self.form {
                Form::OffsetBiquad => {
                    let [w, u] = *x;
                    let [dw, du] = *dx;
                    dy = dv + q2 * dw + q1 * du + q3 * du + d2 * w + d1 * u + d3 * u;
                    *dx = [dv + dw + q0 * dw + q1 * du + d0 * w + d1 * u, dw + du];
                    y = v + c2 * w + c1 * u + c3 * u;
                    *x = [v + w + c0 * w + c1 * u, w + u];
                }
                Form::Direct => {
                    let [h1, h2] = *x;
                    let [dh1, dh2] = *dx;
                    let dh = dv - q0 * dh1 - q1 * dh2 - d0 * h1 - d1 * h2;
                    let h = v - c0 * h1 - c1 * h2;
                    dy = dh + q2 * dh1 + q3 * dh2 + d2 * h1 + d3 * h2;
                    y = h + c2 * h1 + c3 * h2;
                    *x = [h, h1];
                    *dx = [dh, dh1];
                }
            }
            let state = (x[0] + dx[0]).abs().max((x[1] + dx[1]).abs());
            peaks[1 + 2 * k] = peaks[1 + 2 * k].max(state);
            peaks[2 + 2 * k] = peaks[2 + 2 * k].max((y + dy).abs());
        }
        let last = peaks.len() - 1;
        peaks[last] = peaks[last].max((y + dy).abs());
        (y, dy)
    }

    /// The nodes whose largest stored value plus its rounding bound is not below its limit
    /// (NaN, from an unstable stored recursion, counts).
    pub(super) fn nodes_at_limit(&self, rounding: &BankRounding, limits: &[f64]) -> u64 {
        self.peaks
            .iter()
            .zip(&rounding.nodes)
            .zip(limits)
            .filter(|&((p, e), l)| (p + e).partial_cmp(l) != Some(std::cmp::Ordering::Less))
            .count() as u64
    }
}
