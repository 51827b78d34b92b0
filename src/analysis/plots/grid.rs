//! A frequency grid dense where the responses change fast (resonances, notches), so that a
//! plotted curve is not jagged there.
//!
//! Start from a base grid and the frequencies of the known resonances (the plant's modes,
//! the lightly damped closed-loop poles: a peak narrower than the base spacing between two
//! base points of equal height would otherwise go unseen); an interval whose end values
//! differ by more than
//! [`MAX_STEP_DECADES`] in any positive series (|Δ log₁₀ v|) gets its geometric midpoint,
//! pass after pass, until no interval does, the intervals are narrower than
//! [`MIN_RATIO`], or the grid holds [`MAX_POINTS`]. Deterministic: the same base and
//! responses give the same grid.

use crate::Error;

/// Largest change between neighbouring points, in decades (a factor 1.6).
const MAX_STEP_DECADES: f64 = 0.2;
/// Narrowest interval refined: f₁ / f₀ (a resonance at ζ = 10⁻³ is ~2·10⁻³ wide).
const MIN_RATIO: f64 = 1.0002;
/// Most points of a refined grid.
const MAX_POINTS: usize = 1500;
/// Most refinement passes (each at most doubles an interval's points).
const MAX_PASSES: usize = 8;

/// `(f, responses(f))` on `base` (ascending, > 0) with the `resonances` inside its range
/// added, refined as the module says.
pub(super) fn refine(
    base: &[f64],
    resonances: &[f64],
    responses: impl Fn(f64) -> Result<Vec<f64>, Error>,
) -> Result<Vec<(f64, Vec<f64>)>, Error> {
    let (lo, hi) = (base[0], base[base.len() - 1]);
    let mut start: Vec<f64> = base.to_vec();
    start.extend(resonances.iter().filter(|f| (lo..=hi).contains(*f)));
    start.sort_by(f64::total_cmp);
    start.dedup_by(|a, b| *a / *b < MIN_RATIO);
    let mut grid = start
        .iter()
        .map(|&f| Ok((f, responses(f)?)))
        .collect::<Result<Vec<_>, Error>>()?;
    for _ in 0..MAX_PASSES {
        let mut next = Vec::with_capacity(2 * grid.len());
        let mut added = 0;
        for (k, point) in grid.iter().enumerate() {
            next.push(point.clone());
            let Some(after) = grid.get(k + 1) else { break };
            let budget = grid.len() + added < MAX_POINTS;
            if budget && after.0 / point.0 > MIN_RATIO && steep(&point.1, &after.1) {
                let f = (point.0 * after.0).sqrt();
                next.push((f, responses(f)?));
                added += 1;
            }
        }
        grid = next;
        if added == 0 {
            break;
        }
    }
    Ok(grid)
}

/// Whether any series changes by more than [`MAX_STEP_DECADES`] between `a` and `b`.
fn steep(a: &[f64], b: &[f64]) -> bool {
    a.iter()
        .zip(b)
        .any(|(&x, &y)| x > 0.0 && y > 0.0 && (y / x).log10().abs() > MAX_STEP_DECADES)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A resonance |1 / (1 − (f/f₀)² + 2iζ f/f₀)| at f₀ = 1 Hz, ζ = 10⁻³, and the notch
    /// that is its inverse: the base grid misses the peak (1/2ζ = 500) by far; with the
    /// resonance's frequency given, the refined grid finds the peak and the notch's depth
    /// (2ζ) to 1 % and puts points across the half-power band f₀(1 ± ζ); ascending.
    #[test]
    fn refinement_resolves_a_sharp_resonance_and_notch() {
        let shape = |f: f64| {
            let (re, im) = (1.0 - f * f, 2.0 * 1e-3 * f);
            let m = (re * re + im * im).sqrt();
            Ok(vec![1.0 / m, m])
        };
        // 20 points: none falls on the resonance itself.
        let base = crate::analysis::noise::log_grid(0.1, 10.0, 20);
        let coarse = base.iter().map(|&f| shape(f).unwrap()[0]);
        assert!(coarse.fold(0.0f64, f64::max) < 60.0);
        let pole_hz = (1.0f64 - 1e-6).sqrt();
        let fine = refine(&base, &[pole_hz, 50.0], shape).unwrap();
        let peak = fine.iter().map(|p| p.1[0]).fold(0.0f64, f64::max);
        assert!((peak - 500.0).abs() < 5.0, "peak {peak}");
        let depth = fine.iter().map(|p| p.1[1]).fold(f64::MAX, f64::min);
        assert!((depth - 2e-3).abs() < 2e-5, "notch {depth}");
        let band = fine.iter().filter(|p| (p.0 - 1.0).abs() <= 1e-3).count();
        assert!(band >= 3, "{band} points in the half-power band");
        assert!(fine.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(fine.len() <= MAX_POINTS);
        let hi = base[base.len() - 1];
        assert!(
            fine.iter().all(|p| p.0 <= hi),
            "a resonance outside the range is left out"
        );
        // A flat response is left alone.
        assert_eq!(
            refine(&base, &[], |_| Ok(vec![1.0])).unwrap().len(),
            base.len()
        );
    }
}
