//! The Monte-Carlo's fast stability decision (issue 15: Francis QR eigenvalues with an early
//! stop, `montecarlo::decide`) against the decision it replaced (faer's eigenvalues,
//! `max |λ| ≥ 1`), trial by trial, on every shipped design (designs/*.json and
//! examples/designs/*.json): 1000 trials at ±20 % and 1000 at the design's gate spread,
//! the design's uncertainty model (calibrations and extra delay included). The two must
//! agree on every trial outside `DECISION_MARGIN` of the unit circle; the trials within it
//! are decided by faer in the Monte-Carlo (counted and printed, expected 0); and the
//! largest |λ| of the two eigenvalue routines must agree to 1e-11, the claim the margin
//! rests on (module docs of `analysis::montecarlo`). Heavier runs:
//! `cargo run --release --example montecarlo_decision`.

mod common;

use modalgen::analysis::{closed_loop, mismatch, montecarlo};
use modalgen::numerics::{self, Deflation};
use rayon::prelude::*;

#[derive(Default)]
struct Tally {
    trials: usize,
    unstable: usize,
    differing: usize,
    borderline: usize,
    worst_radius_difference: f64,
}

fn compare(name: &str) {
    let g = common::generate(name);
    let cascades = g.controller_cascades();
    let gate_spread = g.design.robustness.spread;
    let per_spread = 1000;
    let jobs: Vec<(f64, usize)> = [0.2, gate_spread]
        .into_iter()
        .flat_map(|p| (0..per_spread).map(move |i| (p, i)))
        .collect();
    let results: Vec<(bool, montecarlo::Decision, f64)> = jobs
        .par_iter()
        .filter_map(|&(spread, i)| {
            let o = montecarlo::Options::for_design(&g.design, per_spread, spread, 1);
            let m = mismatch::Mismatch::draw(
                &g,
                o.seed,
                i as u64,
                o.spread,
                &o.parameters,
                o.max_extra_delay_samples,
            );
            // A plant without a positive definite stiffness is unstable for both (no loop).
            let (_, sys) = mismatch::perturbed_loop(&g, &m, &cascades)?;
            let faer = closed_loop::spectral_radius(&sys.poles().unwrap());
            let Deflation::All(all) =
                numerics::eigenvalues_until(&sys.a_minus_identity, &mut |_| false).unwrap()
            else {
                panic!("stopped without a stop test")
            };
            let francis = all.iter().fold(0.0f64, |r, m| r.max((1.0 + m).norm()));
            Some((
                faer >= 1.0,
                montecarlo::decide(&sys),
                (francis - faer).abs(),
            ))
        })
        .collect();
    let mut t = Tally::default();
    for (old_unstable, decision, diff) in results {
        t.trials += 1;
        t.unstable += old_unstable as usize;
        t.worst_radius_difference = t.worst_radius_difference.max(diff);
        match decision {
            montecarlo::Decision::Stable(_) => t.differing += old_unstable as usize,
            montecarlo::Decision::Unstable(_) => t.differing += !old_unstable as usize,
            montecarlo::Decision::Undecided => t.borderline += 1,
        }
    }
    println!(
        "{name}: {} loops, {} unstable, {} decided differently, {} within the margin, \
         max |Δ max|λ|| {:.1e}",
        t.trials, t.unstable, t.differing, t.borderline, t.worst_radius_difference
    );
    assert!(t.trials > 1900, "{name}: {} loops", t.trials);
    assert_eq!(t.differing, 0, "{name}");
    assert!(
        t.worst_radius_difference < 1e-11,
        "{name}: {:e}",
        t.worst_radius_difference
    );
    // A loop within the margin (1e-7) of the unit circle is rare (the radii spread over
    // ~1e-4): the fallback to faer stays below 1 % of the trials.
    assert!(
        t.borderline * 100 <= t.trials,
        "{name}: {} within the margin",
        t.borderline
    );
}

#[test]
fn triple_x_decides_as_before() {
    compare("triple_x");
}

#[test]
fn triple_xp_robust_decides_as_before() {
    compare("triple_xp_robust");
}

#[test]
fn quad_xp_robust_decides_as_before() {
    compare("quad_xp_robust");
}

#[test]
fn triple_xp_decides_as_before() {
    compare("triple_xp");
}

#[test]
fn quad_xp_decides_as_before() {
    compare("quad_xp");
}

/// With `exact_radius` (tune's options) the radius of every unstable trial and the largest
/// stable radius are faer's bit for bit; with `summary_only` the summary is the same.
#[test]
fn exact_radius_keeps_the_radii_tune_uses() {
    let g = common::generate("triple_xp_robust");
    let o = montecarlo::Options::for_design(&g.design, 300, 0.2, 3);
    assert!(o.exact_radius);
    let (s, fast) = montecarlo::run(&g, &o, None).unwrap();
    let old: Vec<_> = (0..o.trials)
        .into_par_iter()
        .map(|i| montecarlo::trial_by_eigenvalues(&g, &o, i))
        .collect();
    assert!(s.unstable > 0 && s.unstable < o.trials, "{}", s.unstable);
    for (f, e) in fast.iter().zip(&old) {
        assert_eq!(f.stable, e.stable);
        assert_eq!(f.noise_20hz, e.noise_20hz);
        if !e.stable {
            assert_eq!(f.max_pole_radius.to_bits(), e.max_pole_radius.to_bits());
        } else {
            assert!((f.max_pole_radius - e.max_pole_radius).abs() < 1e-11);
        }
    }
    let largest = |t: &[montecarlo::Trial]| {
        t.iter()
            .filter(|t| t.stable)
            .map(|t| t.max_pole_radius)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    assert_eq!(largest(&fast).to_bits(), largest(&old).to_bits());
    let (s2, _) = montecarlo::run(&g, &o.clone().summary_only(), None).unwrap();
    assert_eq!(s, s2);
}
