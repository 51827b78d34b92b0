//! Fixed-point realisation of the filter banks and of the real-time controller, and the
//! step-accuracy check (README.md, “Fixed point”).
//!
//! # Number formats
//!
//! Every fixed-point quantity is an integer `n` standing for the value `n · 2^E`; the
//! exponent `E` is chosen by the generator, once, per signal, per state and per coefficient
//! (block floating point fixed at generation time; nothing is renormalised at run time).
//!
//! - **Signals** (bank inputs and outputs, sensors y, modal estimates η̂, modal forces f,
//!   drives u): `i32`. The exponent puts the signal's full scale (or its peak bound) at
//!   most at 2^30, so there is one bit of headroom below `i32::MAX` (Q1.30 of full scale,
//!   up to a power of two).
//! - **Internal signals and states** of a bank (the value after the gain, each section's
//!   output, each section's state pair): `i64`, exponent chosen so that the node's peak
//!   bound is at most 2^61 (one bit of headroom below `i64::MAX`).
//! - **Coefficients**: a mantissa `m` of `coefficient_bits` bits (16–32, two's complement,
//!   `|m| ≤ 2^(B−1) − 1`) and a per-coefficient shift `s`: `c ≈ m · 2^(−s)`, with
//!   `2^(B−2) ≤ |m| < 2^(B−1)` (every coefficient keeps B − 1 significant bits however small
//!   it is; an estimator drive gain of 1e-10 is as precise as a gain of 1).
//! - **Products and sums**: `i128` (`|m| < 2^31` times `|x| < 2^63` is below 2^94; a sum
//!   of four such terms cannot overflow).
//!
//! **Peak bounds (headroom).** A node's bound is `L1 · FS`: `FS` the full scale of the
//! bank's input, `L1 ≥ Σ_k |h_k|` an upper bound of the ℓ1 norm of the impulse response from
//! the bank input to that node ([`l1_norms`]: three time constants of the bank's slowest
//! pole simulated in f64, the rest bounded analytically from each section's poles). For
//! `|x| ≤ FS` no node can exceed its bound (`|y_k| ≤ Σ_m |h_m| |x_{k−m}|`), so with one bit
//! of headroom nothing saturates in normal operation. The bank input is clamped to ±FS (counted as a saturation), so an
//! input beyond full scale saturates instead of overflowing anything downstream.
//!
//! **Dynamic range (estimator drive gains 1e-10…1e-8).** Because every node has its own
//! exponent, the gain `g` is applied first with a full B-bit mantissa, and the tiny
//! product lands in a node whose exponent is ~33 binary orders finer than the input's: no
//! bit of the input is lost, and the sections behind it run at the scale of their own
//! signals. This is equivalent to distributing the gain over the sections (each section
//! sees a signal that fills its word), done by exponents instead of by splitting g.
//!
//! **Rounding**: every product is rounded once to the exponent of the node it feeds, round
//! half away from zero ([`round_shift`]); never truncated. **Saturation**: every store to
//! an `i64` node or `i32` signal saturates (never wraps) and increments the saturation
//! counter.
//!
//! # The realisation: offset biquad form
//!
//! Per section (foton `a1, a2, b1, b2`), state (w, u), input v, output y:
//!
//! ```text
//! w' = v + w + α·w + β·u        α = −(2 + a1),  β = −D₁,  D₁ = (1 + a1) + a2
//! y  = v + γ·w + β·u + ν·u      γ = b1 − a1,    ν = N₁,   N₁ = (1 + b1) + b2
//! u' = w + u
//! ```
//!
//! This is the RCG biquad form
//! (docs/conventions.md#the-biquad-form-the-real-time-code-runs: `a11 = 1 + α`, `a12 = β`,
//! `c1 = γ`, `c2 = ν + β`) with the two changes that make it survive short coefficients:
//! the 1 in `a11 = 1 − (2 + a1)` is exact (an addition of `w`, not a coefficient), and
//! `c2 = N₁ − D₁` is split into `β + ν`, so that the DC gain `N₁/D₁` is the ratio of two
//! coefficients each stored with B − 1 significant bits. For a pole pair at `1 − ε` all
//! four stored coefficients are small (`α ≈ −2ε`, `β ≈ −ε²`): with per-coefficient
//! exponents their *relative* error is 2^(1−B), so the poles' offsets from z = 1 (which
//! is what `2 + a1` and `1 + a1 + a2` are, LIGO 40m elog 394, LHO alog 921) move by a
//! relative 2^(1−B). In direct form the same offsets are differences of B-bit numbers
//! near 2 and 1 and lose `log2(1/ε²)` bits: on triple_xp a 32-bit direct form misplaces
//! the sub-Hz poles by percent (see the step-check table in the tests).
//!
//! [`Form::Direct`] is the plain direct form II of
//! docs/conventions.md#the-stored-form-direct-form-ii with the same word length,
//! per-coefficient exponents and state scaling, kept for comparison.

//!
//! # The bank step check as a bound
//!
//! A bank's error against its design is not simulated in integers: while nothing
//! saturates, `y_int − y_designed = δ + ρ` exactly, δ the response of the coefficient
//! quantisation (the stored coefficients' recursion minus the designed one, simulated as a
//! recursion of its own in f64: `delta.rs`) and ρ the response to the rounding of every
//! term, `|ρ| ≤ Σ_p ½ count_p · ‖g_p‖₁` over the rounding points p (`rounding.rs`, the
//! ‖g_p‖₁ from one run of the transposed cascade). So the check's figures are upper bounds
//! (up to the f64 rounding of the δ simulation, `delta.rs`): on the shipped designs
//! 1.0–35× the error the integer simulation measures ([`bank_step_simulated`], the tests'
//! cross-check), at 35–45 % of its cost (`cargo bench --bench pipeline`). The
//! whole-controller check in closed loop ([`controller_step`]) still simulates the
//! integers.
//!
//! # Files, one algorithm each
//!
//! * `number.rs`: the number format (quantised coefficients, rounding, saturation);
//! * `bounds.rs`: rigorous ℓ1 bounds of every node (the headroom of the state scaling), of
//!   any section recursion and of its transpose;
//! * `section.rs`: one bank in fixed point (sections, exponents, one sample);
//! * `shadow.rs`: the stored coefficients as an f64 recursion (for the bounds);
//! * `delta.rs`: the response of the coefficient quantisation, simulated as a difference;
//! * `rounding.rs`: rigorous bounds of the rounding of a bank, at its output and its nodes;
//! * `step.rs`: the bank step check;
//! * `controller.rs`: the whole integer controller and the closed-loop pair step check;
//! * `verdict.rs`: what generation does with the checks (`assess`, `check`, the opt-out).

use rayon::prelude::*;

use crate::Error;
use crate::banks::Role;
use crate::design::Design;
use crate::pipeline::Generated;
use crate::simulate::Layout;
use crate::sos::{Biquad, Cascade, Sos};

/// Magnitude bits of an `i32` signal below its headroom bit: full scale ≤ 2^30.
const SIGNAL_MAGNITUDE_BITS: i32 = 30;
/// Magnitude bits of an `i64` node below its headroom bit: peak bound ≤ 2^61.
const STATE_MAGNITUDE_BITS: i32 = 61;
/// Longest simulation of the step check and of the ℓ1 heads, in samples (2^22: 256 s at
/// 16384 Hz).
pub const MAX_SAMPLES: usize = 1 << 22;
/// Shortest step-check run, in samples.
const MIN_SAMPLES: usize = 1024;

/// Which section structure the fixed-point banks use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// The offset biquad form (module doc): the generator's choice.
    OffsetBiquad,
    /// Plain direct form II with the same word length (for comparison only).
    Direct,
}

impl Form {
    pub fn as_str(self) -> &'static str {
        match self {
            Form::OffsetBiquad => "offset biquad",
            Form::Direct => "direct form II",
        }
    }
}

/// Everything the fixed-point realisation depends on.
#[derive(Clone, Debug)]
pub struct FixedConfig {
    /// Coefficient word length, 16–32.
    pub coefficient_bits: u32,
    /// Step-check tolerance on max |y_fixed − y_f64| / max |y_f64| (and on the final-value
    /// error).
    pub step_tolerance: f64,
    /// Step amplitude of the step checks, as a fraction of the input's full scale, (0, 1].
    pub step_fraction: f64,
    pub form: Form,
    /// Full scale per sensor (design order), > 0.
    pub sensor_full_scale: Vec<f64>,
    /// Full scale per actuator (design order), > 0; the drives saturate there.
    pub actuator_full_scale: Vec<f64>,
}

impl FixedConfig {
    /// From the design's `output.fixed_point` (defaults already applied by the design
    /// validation), offset biquad form.
    pub fn from_design(d: &Design) -> FixedConfig {
        let f = &d.output.fixed_point;
        FixedConfig {
            coefficient_bits: f.coefficient_bits,
            step_tolerance: f.step_tolerance,
            step_fraction: f.step_fraction,
            form: Form::OffsetBiquad,
            sensor_full_scale: f.sensor_full_scale.clone(),
            actuator_full_scale: f.actuator_full_scale.clone(),
        }
    }

    /// The same with another word length and form (for the comparison tables).
    pub fn with(&self, coefficient_bits: u32, form: Form) -> FixedConfig {
        FixedConfig {
            coefficient_bits,
            form,
            ..self.clone()
        }
    }
}

mod bounds;
mod controller;
mod delta;
mod number;
mod rounding;
mod section;
mod shadow;
mod step;
mod verdict;

pub use bounds::*;
pub use controller::*;
pub use number::*;
pub use rounding::*;
pub use section::*;
pub use step::*;
pub use verdict::*;

#[cfg(test)]
mod tests;
