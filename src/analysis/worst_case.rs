//! Worst-case mismatch (docs/method.md#robustness): the smallest spread p* for which some
//! plant with every selected parameter within ±p* of nominal (and the extra delay at its
//! largest allowed value N) destabilises the nominal controller.
//!
//! Deterministic search, not a proof (a smaller destabilising box may exist):
//! 1. Sensitivity signs: s_c = sign of the central difference of max |λ| at ±0.1 % of each
//!    scalar c (`mismatch::Mismatch::coordinates`), at nominal.
//! 2. At a spread p, start from the vertex x_c = 1 + p s_c and ascend max |λ| over the
//!    box's vertices: flip one coordinate to its other bound at a time, keep the flip when
//!    the radius grows, at most [`FLIP_PASSES`] passes; stop as soon as max |λ| ≥ 1.
//! 0. If the nominal plant with the delay at N is already unstable, p* = 0.
//! 3. If p = 50 % finds no unstable vertex, there is none found (`None`); otherwise bisect p
//!    on [0, 50 %] (each step warm-started from the last unstable vertex's signs) down to a
//!    width of [`RESOLUTION`]; p* is the bisection's unstable end, with that vertex.

use super::mismatch::{self, Coordinate, Mismatch};
use crate::design::Parameter;
use crate::pipeline::Generated;
use crate::sos::Cascade;

/// The largest spread searched.
pub const MAX_SPREAD: f64 = 0.5;
/// Width at which the bisection on p stops.
pub const RESOLUTION: f64 = 5e-4;
/// Passes of one-coordinate flips at each spread.
pub const FLIP_PASSES: usize = 2;

/// The destabilising plant found.
#[derive(Clone, Debug, PartialEq)]
pub struct WorstCase {
    /// p*: every factor lies in [1 − p*, 1 + p*].
    pub spread: f64,
    /// The factor of every scalar of the search, in `Mismatch::coordinates` order.
    pub factors: Vec<(Coordinate, f64)>,
    /// The extra delay of the plant found (samples).
    pub extra_delay: usize,
    /// Its closed loop's max |λ| (≥ 1).
    pub max_abs_eig: f64,
}

struct Search<'a> {
    g: &'a Generated,
    cascades: Vec<Cascade>,
    coordinates: Vec<Coordinate>,
    extra_delay: usize,
}

impl Search<'_> {
    fn radius(&self, signs: &[f64], p: f64) -> f64 {
        let mut m = Mismatch::nominal(self.g);
        m.extra_delay = self.extra_delay;
        for (c, s) in self.coordinates.iter().zip(signs) {
            m.set(*c, 1.0 + s * p);
        }
        mismatch::spectral_radius(self.g, &m, &self.cascades)
    }

    /// Step 2 at spread `p` from `signs` (updated in place): the radius reached.
    fn ascend(&self, signs: &mut [f64], p: f64) -> f64 {
        let mut best = self.radius(signs, p);
        for _ in 0..FLIP_PASSES {
            let mut improved = false;
            for k in 0..signs.len() {
                if best >= 1.0 {
                    return best;
                }
                signs[k] = -signs[k];
                let r = self.radius(signs, p);
                if r > best {
                    best = r;
                    improved = true;
                } else {
                    signs[k] = -signs[k];
                }
            }
            if !improved {
                break;
            }
        }
        best
    }
}

/// The search of the module docs over the scalars of `selected`, with the delay at
/// `max_extra_delay` when `selected` has `ExtraDelaySamples` (else 0). `None` when no
/// destabilising plant is found up to ±50 %.
pub fn search(g: &Generated, selected: &[Parameter], max_extra_delay: usize) -> Option<WorstCase> {
    let search = Search {
        g,
        cascades: g.controller_cascades(),
        coordinates: Mismatch::coordinates(g, selected),
        extra_delay: if selected.contains(&Parameter::ExtraDelaySamples) {
            max_extra_delay
        } else {
            0
        },
    };
    let n = search.coordinates.len();
    // The delay alone (at N) may destabilise the nominal plant: then p* = 0.
    let at_nominal = search.radius(&vec![0.0; n], 0.0);
    if at_nominal >= 1.0 {
        return Some(WorstCase {
            spread: 0.0,
            factors: search.coordinates.iter().map(|c| (*c, 1.0)).collect(),
            extra_delay: search.extra_delay,
            max_abs_eig: at_nominal,
        });
    }
    let h = 1e-3;
    let mut signs: Vec<f64> = (0..n)
        .map(|k| {
            let mut unit = vec![0.0; n];
            unit[k] = 1.0;
            let up = search.radius(&unit, h);
            let down = search.radius(&unit, -h);
            if up >= down { 1.0 } else { -1.0 }
        })
        .collect();
    let mut found = signs.clone();
    let mut r_found = search.ascend(&mut found, MAX_SPREAD);
    if r_found < 1.0 {
        return None;
    }
    let (mut lo, mut hi) = (0.0, MAX_SPREAD);
    signs.clone_from(&found);
    while hi - lo > RESOLUTION {
        let mid = 0.5 * (lo + hi);
        let mut trial = signs.clone();
        let r = search.ascend(&mut trial, mid);
        if r >= 1.0 {
            hi = mid;
            found.clone_from(&trial);
            r_found = r;
            signs = trial;
        } else {
            lo = mid;
        }
    }
    Some(WorstCase {
        spread: hi,
        factors: search
            .coordinates
            .iter()
            .zip(&found)
            .map(|(c, s)| (*c, 1.0 + s * hi))
            .collect(),
        extra_delay: search.extra_delay,
        max_abs_eig: r_found,
    })
}
