//! Per-parameter tolerances (docs/method.md#robustness): how well each physical parameter
//! must be known for the nominal controller to stay stable.
//!
//! For each scalar of the uncertainty model (`mismatch::Mismatch::coordinates`: a stage
//! parameter of one stage, or one channel's calibration), changed alone by a relative
//! amount c (factor 1 + c up, 1 − c down):
//! - the destabilising change is the smallest c on the grid 1 %, 2 %, …, 50 % whose closed
//!   loop has max |λ| ≥ 1, refined by bisection between it and the grid point below until
//!   the interval is narrower than 1e-3; the reported value is the interval's unstable end
//!   (so the change itself is destabilising). `None` if the loop stays stable up to 50 %.
//!   A destabilising island narrower than the 1 % grid step can be missed: this is a
//!   search, not a proof.
//! - `decay_rate_per_percent` is the central difference, at ±1 %, of the slowest decay rate
//!   of the closed loop σ = −fs ln max|λ| (1/s): the change of σ per +1 % of the parameter
//!   (negative: increasing the parameter slows the slowest decay).
//!
//! The extra loop delay is an integer: [`delay_tolerance`] is the smallest whole number of
//! samples (up to `MAX_EXTRA_DELAY_SAMPLES`) that destabilises the nominal plant's loop.

use rayon::prelude::*;

use super::mismatch::{self, Coordinate, Mismatch};
use crate::design::{MAX_EXTRA_DELAY_SAMPLES, Parameter};
use crate::pipeline::Generated;
use crate::sos::Cascade;

/// The largest relative change searched (50 %).
pub const MAX_CHANGE: f64 = 0.5;
/// Grid step of the search (1 %).
pub const GRID_STEP: f64 = 0.01;
/// Width below which the bisection stops.
pub const RESOLUTION: f64 = 1e-3;

/// One parameter's tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct Tolerance {
    pub coordinate: Coordinate,
    /// Smallest destabilising relative increase (0.032 = +3.2 %), `None` up to +50 %.
    pub up: Option<f64>,
    /// Smallest destabilising relative decrease (0.032 = −3.2 %), `None` up to −50 %.
    pub down: Option<f64>,
    /// dσ/d(1 %) in 1/s (σ = −fs ln max|λ|).
    pub decay_rate_per_percent: f64,
}

impl Tolerance {
    /// The smaller of `up` and `down`: the parameter must be known better than this.
    pub fn tightest(&self) -> Option<f64> {
        match (self.up, self.down) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// The slowest decay rate σ = −fs ln max|λ| (1/s; −∞ for an unstable or indefinite plant).
fn decay_rate(g: &Generated, m: &Mismatch, cascades: &[Cascade]) -> f64 {
    let r = mismatch::spectral_radius(g, m, cascades);
    -g.design.sample_rate_hz * r.ln()
}

fn unstable_at(g: &Generated, c: Coordinate, factor: f64, cascades: &[Cascade]) -> bool {
    let mut m = Mismatch::nominal(g);
    m.set(c, factor);
    mismatch::spectral_radius(g, &m, cascades) >= 1.0
}

/// The smallest destabilising change of `c` in direction `sign` (±1), module docs.
pub fn destabilising_change(
    g: &Generated,
    c: Coordinate,
    sign: f64,
    cascades: &[Cascade],
) -> Option<f64> {
    let steps = (MAX_CHANGE / GRID_STEP).round() as usize;
    let mut stable_below = 0.0;
    for k in 1..=steps {
        let change = GRID_STEP * k as f64;
        if unstable_at(g, c, 1.0 + sign * change, cascades) {
            let (mut lo, mut hi) = (stable_below, change);
            while hi - lo > RESOLUTION {
                let mid = 0.5 * (lo + hi);
                if unstable_at(g, c, 1.0 + sign * mid, cascades) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(hi);
        }
        stable_below = change;
    }
    None
}

/// Tolerances of every scalar of `selected` that enters the plant, sorted by
/// [`Tolerance::tightest`] (tightest first, `None` last; ties in model order).
pub fn tolerances(g: &Generated, selected: &[Parameter]) -> Vec<Tolerance> {
    let cascades = g.controller_cascades();
    let mut out: Vec<Tolerance> = Mismatch::coordinates(g, selected)
        .into_par_iter()
        .map(|c| {
            let at = |factor: f64| {
                let mut m = Mismatch::nominal(g);
                m.set(c, factor);
                decay_rate(g, &m, &cascades)
            };
            Tolerance {
                coordinate: c,
                up: destabilising_change(g, c, 1.0, &cascades),
                down: destabilising_change(g, c, -1.0, &cascades),
                decay_rate_per_percent: 0.5 * (at(1.01) - at(0.99)),
            }
        })
        .collect();
    out.sort_by(|a, b| match (a.tightest(), b.tightest()) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    out
}

/// The smallest whole number of extra samples of drive delay that destabilises the loop
/// around the nominal plant, `None` up to `MAX_EXTRA_DELAY_SAMPLES`: found by doubling
/// (1, 2, 4, …) and then bisection, which assumes that a loop stable at d samples is stable
/// at fewer (phase lag grows with the delay; a search, not a proof).
pub fn delay_tolerance(g: &Generated) -> Option<usize> {
    let cascades = g.controller_cascades();
    let unstable = |d: usize| {
        let mut m = Mismatch::nominal(g);
        m.extra_delay = d;
        mismatch::spectral_radius(g, &m, &cascades) >= 1.0
    };
    let mut stable_at = 0;
    let mut d = 1;
    loop {
        if unstable(d) {
            break;
        }
        if d == MAX_EXTRA_DELAY_SAMPLES {
            return None;
        }
        stable_at = d;
        d = (2 * d).min(MAX_EXTRA_DELAY_SAMPLES);
    }
    let (mut lo, mut hi) = (stable_at, d);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}
