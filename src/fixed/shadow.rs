//! The f64 shadow of the fixed-point realisation: the same structure and the same stored
//! coefficients (their exact values m·2^−s), each product and sum computed in f64 instead of
//! being rounded to a node's exponent.
//!
//! The integer code is linear as long as nothing saturates, so its output is the shadow's
//! exact-arithmetic output plus the response to the rounding of every term (each at most
//! half a count of its node: `rounding.rs`). The shadow therefore carries the whole effect
//! of coefficient quantisation, and the bank step check bounds the rest instead of
//! simulating the integers (`step.rs`).

use super::*;

/// One section of the shadow: the form and the values of its four stored coefficients,
/// `[α, β, γ, ν]` (offset biquad) or `[a1, a2, b1, b2]` (direct form II).
#[derive(Clone, Copy, Debug)]
pub(super) struct ShadowSection {
    form: Form,
    c: [f64; 4],
}

impl ShadowSection {
    pub(super) fn of(s: &FixedSection) -> ShadowSection {
        let form = match s {
            FixedSection::Offset { .. } => Form::OffsetBiquad,
            FixedSection::Direct { .. } => Form::Direct,
        };
        ShadowSection {
            form,
            c: s.coefs().map(Coef::value),
        }
    }
}

impl LinearSection for ShadowSection {
    /// The integer recursion of [`FixedSection::step`] on values: offset form
    /// `w' = v + w + α·w + β·u`, `y = v + γ·w + β·u + ν·u`, `u' = w + u`; direct form
    /// `h = v − a1·h1 − a2·h2`, `y = h + b1·h1 + b2·h2`, state `[h, h1]`.
    #[inline]
    fn step(&self, st: &mut [f64; 2], v: f64) -> f64 {
        let [c0, c1, c2, c3] = self.c;
        match self.form {
            Form::OffsetBiquad => {
                let [w, u] = *st;
                let y = v + c2 * w + c1 * u + c3 * u;
                *st = [v + w + c0 * w + c1 * u, w + u];
                y
            }
            Form::Direct => {
                let [h1, h2] = *st;
                let h = v - c0 * h1 - c1 * h2;
                *st = [h, h1];
                h + c2 * h1 + c3 * h2
            }
        }
    }

    /// The poles of the stored coefficients: offset form `δ² − α δ − β` (z = 1 + δ), so
    /// the offsets are the stored values themselves; direct form `z² + a1 z + a2`.
    fn poles(&self) -> SectionPoles {
        let [c0, c1, ..] = self.c;
        match self.form {
            Form::OffsetBiquad => SectionPoles::of_offsets(-c0, -c1),
            // a1 = m·2^−s with |m| < 2^31 near −2: 2 + a1 and 1 + a1 are exact in f64.
            Form::Direct => SectionPoles::of_offsets(2.0 + c0, (1.0 + c0) + c1),
        }
    }

    fn independent_states(&self) -> usize {
        if self.form == Form::OffsetBiquad {
            2
        } else {
            1
        }
    }
}
