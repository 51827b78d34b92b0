//! Rigorous bounds of what rounding adds to a fixed-point bank, for any input, and at each
//! of its nodes (for the step check's saturation proof).
//!
//! # The error model
//!
//! Every term `round(m·x·2^(−r))` with `r > 0` differs from its exact value by at most half
//! a count of the node it feeds, `2^(E−1)` in value units (round half away from zero,
//! [`round_shift`]); a term with `r ≤ 0` is exact. While nothing saturates the integer
//! recursion is linear, so
//!
//! ```text
//! y_int[k] = y_exact[k] + Σ_p (g_p ∗ ε_p)[k],   |ε_p| ≤ e_p,
//! ```
//!
//! with `y_exact` the stored recursion's output in exact arithmetic (`shadow.rs`), ε_p the
//! rounding injected at node p each sample and g_p the impulse response from p to the
//! output. By Young's inequality `‖g ∗ ε‖∞ ≤ ‖g‖₁ ‖ε‖∞`, so
//! `|y_int − y_exact| ≤ Σ_p e_p ‖g_p‖₁`, whatever the input.
//!
//! The norms `‖g_p‖₁` of every node's path come from one simulation of the transposed
//! cascade ([`paths`], [`TransposedSection`]): run in reverse section order behind a unit
//! impulse, its nodes are the responses from each node of the bank to its output. The
//! rounding points are, per section, the first state entry (w' or h: the rounded terms of
//! its sum) and the output node (its rounded terms; in direct form II also the new h,
//! which the output adds in the same sample), the gain node, and the move to the i32
//! output.
//!
//! # Saturation
//!
//! A node of exponent E saturates beyond `(2^63 − 1)·2^E` (i64 nodes) or
//! `(2^31 − 1)·2^E` (the i32 output). The step check tracks the largest value each node of
//! the stored recursion takes in its run and adds the node's rounding bound
//! ([`BankRounding::nodes`]); a node whose sum reaches its limit is counted, so a count of
//! 0 proves that nothing saturated in the run.

use super::shadow::ShadowSection;
use super::*;

impl Term {
    /// The most this term's rounding changes its value: half a count of the node it
    /// feeds (exponent `to`) when it shifts right, nothing when it is exact.
    pub(super) fn rounding(self, to: i32) -> f64 {
        if self.r > 0 { 2f64.powi(to - 1) } else { 0.0 }
    }
}

/// What rounding can do to one bank ([`bank_rounding`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BankRounding {
    /// Bound of |y_int − y_exact| at the output (design units), for every input: the
    /// rounding of the integer code.
    pub output: f64,
    /// The same bound at every node the integer code stores: the gain node, then per
    /// section its state entries (the larger) and its output, then the i32 output (a
    /// coarser bound, for the saturation proof against [`node_limits`]).
    pub nodes: Vec<f64>,
}

/// Largest value an i64 node of exponent `e` holds.
fn i64_limit(e: i32) -> f64 {
    // 2^63 (1 − 2^−52) = 2^63 − 2^11: below i64::MAX, which f64 rounds up to 2^63.
    2f64.powi(63 + e) * (1.0 - f64::EPSILON)
}

/// The limits of the nodes of `bank` in the order of [`BankRounding::nodes`] (design
/// units): i64 nodes saturate beyond `(2^63 − 1)·2^E`, the i32 output beyond
/// `(2^31 − 1)·2^E`.
pub fn node_limits(bank: &FixedBank) -> Vec<f64> {
    let mut v = vec![i64_limit(bank.gain_exp)];
    for s in &bank.sections {
        v.push(i64_limit(s.state_exp()));
        v.push(i64_limit(s.out_exp()));
    }
    v.push(f64::from(i32::MAX) * 2f64.powi(bank.output_exp));
    v
}

/// ℓ1 norms (upper bounds) of the paths from each node of a quantised bank to its output:
/// from the gain node, from each section's state entries (the larger of the two) and from
/// each section's output node. One simulation of the transposed cascade
/// ([`TransposedSection`]) over `head` samples, then the analytic tail.
#[derive(Clone, Debug, PartialEq)]
pub struct Paths {
    pub gain: f64,
    pub state: Vec<f64>,
    pub output: Vec<f64>,
}

pub(super) fn paths(maps: &[SectionMap], head: usize) -> Paths {
    let transposed: Vec<TransposedSection> =
        maps.iter().rev().map(|m| TransposedSection(*m)).collect();
    let mut to_output = l1_norms_of(1.0, &transposed, head);
    to_output.reverse();
    // to_output[k] = (section k's state entries → output, section k's input → output);
    // the last section's output reaches the bank output at once, with gain 1.
    let n = maps.len();
    Paths {
        gain: to_output.first().map_or(1.0, |p| p.1),
        state: to_output.iter().map(|p| p.0).collect(),
        output: (0..n)
            .map(|k| to_output.get(k + 1).map_or(1.0, |p| p.1))
            .collect(),
    }
}

/// The integer rounding injected per sample into a section's nodes: `[first state
/// entry, output]` in design units, and the share of a first-state injection in the same
/// sample's output (0 in the offset form, whose output reads the old state; 1 in direct
/// form II, whose output adds the new h).
pub(super) fn injections(section: &FixedSection) -> ([f64; 2], f64) {
    let (state, output) = section.terms();
    let sum = |terms: &[Term], to: i32| terms.iter().map(|t| t.rounding(to)).sum::<f64>();
    let same_sample = match section {
        FixedSection::Offset { .. } => 0.0,
        FixedSection::Direct { .. } => 1.0,
    };
    (
        [
            sum(&state, section.state_exp()),
            sum(&output, section.out_exp()),
        ],
        same_sample,
    )
}

/// The bounds of the module doc for `bank`: at the output through the exact paths
/// ([`paths`], simulated over `head` samples), at every node section by section (the
/// error `E` entering a section leaves it at most `E (|d| + Σ|c A^m b|)` plus the
/// section's own: coarse, but the rounding is ~2^−60 of a node's scale against the factor
/// 4 between the headroom, 2^61 counts, and the limit, 2^63).
pub fn bank_rounding(bank: &FixedBank, head: usize) -> BankRounding {
    let maps: Vec<SectionMap> = bank
        .sections
        .iter()
        .map(|s| SectionMap::read(&ShadowSection::of(s)))
        .collect();
    bank_rounding_with(bank, &maps, &paths(&maps, head))
}

/// [`bank_rounding`] with the maps of the quantised sections and their paths.
pub(super) fn bank_rounding_with(bank: &FixedBank, maps: &[SectionMap], p: &Paths) -> BankRounding {
    let gain = bank.gain_term.rounding(bank.gain_exp);
    let mut output = gain * p.gain;
    let mut nodes = vec![gain];
    let mut error = gain;
    let unit0 = [1.0, 0.0];
    for (k, (section, map)) in bank.sections.iter().zip(maps).enumerate() {
        let ([e0, ey], same_sample) = injections(section);
        output += e0 * p.state[k] + (ey + same_sample * e0) * p.output[k];
        let state = (0..2)
            .map(|j| error * map.state_l1(j, map.b) + e0 * map.state_l1(j, unit0))
            .fold(0.0, f64::max);
        error = error * (map.d.abs() + map.output_l1(map.b))
            + e0 * (same_sample + map.output_l1(unit0))
            + ey;
        nodes.push(state);
        nodes.push(error);
    }
    // The last node to the i32 output (a plain move between exponents).
    let last = bank.out_term.rounding(bank.output_exp);
    output += last;
    nodes.push(error + last);
    BankRounding { output, nodes }
}
