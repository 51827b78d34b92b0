//! The Monte-Carlo's fast stability decision (issue 15) against faer's eigenvalues, trial by
//! trial, and its timing (not a test):
//! `cargo run --release --example montecarlo_decision -- [trials] [design.json …]`
//! (default 10000 trials of every shipped design at the design's uncertainty model and
//! ±20 %, seed 1).
//!
//! Per design: the largest |Δ max|λ|| between the Francis QR eigenvalues (all of them) and
//! faer's, the trials in which the decisions differ (expected 0), the trials within
//! `DECISION_MARGIN` of the unit circle (decided by faer), and the time per trial (one
//! thread) of faer's eigenvalues, of all Francis eigenvalues and of the decision with its
//! early stop, and of whole trials decided both ways.
use std::time::Instant;

use modalgen::analysis::{closed_loop, mismatch, montecarlo};
use modalgen::numerics::{self, Deflation};

const DESIGNS: [&str; 5] = [
    "designs/triple_x.json",
    "designs/triple_xp_robust.json",
    "designs/quad_xp_robust.json",
    "examples/designs/triple_xp.json",
    "examples/designs/quad_xp.json",
];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let paths: Vec<String> = if args.len() > 1 {
        args[1..].to_vec()
    } else {
        DESIGNS.iter().map(|s| s.to_string()).collect()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for path in paths {
        let d = modalgen::design::load(std::path::Path::new(&path)).unwrap();
        let g = modalgen::generate(&d, Default::default()).unwrap();
        let options = montecarlo::Options::for_design(&d, trials, 0.2, 1).summary_only();
        let cascades = g.controller_cascades();
        let (mut worst_diff, mut differ, mut borderline, mut unstable, mut n_loops) =
            (0.0f64, 0, 0, 0, 0);
        let (mut t_faer, mut t_all, mut t_decide) = (0.0, 0.0, 0.0);
        let mut size = 0;
        let (mut seen_sum, mut stopped_count) = (0.0, 0);
        for i in 0..trials {
            let m = mismatch::Mismatch::draw(
                &g,
                options.seed,
                i as u64,
                options.spread,
                &options.parameters,
                options.max_extra_delay_samples,
            );
            let Some((_, sys)) = mismatch::perturbed_loop(&g, &m, &cascades) else {
                continue;
            };
            n_loops += 1;
            size = size.max(sys.state_count());
            let t = Instant::now();
            let faer = closed_loop::spectral_radius(&sys.poles().unwrap());
            t_faer += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let Deflation::All(mus) =
                numerics::eigenvalues_until(&sys.a_minus_identity, &mut |_| false).unwrap()
            else {
                unreachable!()
            };
            t_all += t.elapsed().as_secs_f64();
            let fast = mus.iter().fold(0.0f64, |r, m| r.max((1.0 + m).norm()));
            worst_diff = worst_diff.max((fast - faer).abs());
            let mut seen = 0usize;
            let stopped = numerics::eigenvalues_until(&sys.a_minus_identity, &mut |mu| {
                seen += 1;
                (1.0 + mu).norm() > 1.0 + montecarlo::DECISION_MARGIN
            });
            if matches!(stopped, Ok(Deflation::Stopped(_))) {
                seen_sum += seen as f64 / sys.state_count() as f64;
                stopped_count += 1;
            }
            let t = Instant::now();
            let decision = montecarlo::decide(&sys);
            t_decide += t.elapsed().as_secs_f64();
            let old = faer >= 1.0;
            unstable += old as usize;
            match decision {
                montecarlo::Decision::Stable(_) => differ += old as usize,
                montecarlo::Decision::Unstable(_) => differ += !old as usize,
                montecarlo::Decision::Undecided => {
                    borderline += 1;
                    println!(
                        "  trial {i} within the margin: faer max |λ| = {faer:.15}, Francis {fast:.15}"
                    );
                }
            }
        }
        let per = |t: f64| 1e6 * t / n_loops.max(1) as f64;
        println!(
            "{path}: {trials} trials ({n_loops} loops of up to {size} states, {unstable} unstable): \
             max |Δ max|λ|| = {worst_diff:.2e}, decisions differing {differ}, within the margin \
             {borderline}"
        );
        println!(
            "  per loop, one thread: faer eigenvalues {:.1} µs, Francis all {:.1} µs, decision {:.1} µs",
            per(t_faer),
            per(t_all),
            per(t_decide)
        );
        println!(
            "  early stop: {stopped_count} loops, after {:.0} % of the eigenvalues on average",
            100.0 * seen_sum / stopped_count.max(1) as f64
        );
        let (t_old, t_new) = one.install(|| {
            let t = Instant::now();
            let old: Vec<bool> = (0..trials)
                .map(|i| montecarlo::trial_by_eigenvalues(&g, &options, i).stable)
                .collect();
            let t_old = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (s, _) = montecarlo::run(&g, &options, None).unwrap();
            let t_new = t.elapsed().as_secs_f64();
            assert_eq!(s.unstable, old.iter().filter(|s| !**s).count());
            (t_old, t_new)
        });
        println!(
            "  whole trials, one thread: faer decision {:.1} µs → fast decision {:.1} µs per trial",
            1e6 * t_old / trials as f64,
            1e6 * t_new / trials as f64
        );
    }
}
