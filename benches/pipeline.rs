//! Benchmark of the whole generation of `examples/designs/triple_xp.json` (a plain timing harness:
//! `cargo bench`). Prints medians over repeated runs, measured in the same process:
//! * generation: design parse + plant + modes + estimator + banks + closed-loop check;
//! * checks: the bank and assembled-controller response checks (report.md);
//! * fixed-point step check: `fixed::assess` (every bank in both forms, the whole
//!   controller in closed loop), part of generation since issue 4;
//! * emit: every output file (coefficients.json, report.md, C, Rust, foton) rendered;
//! * settling: the 100 s closed-loop simulations (analysis, not part of generation);
//! * before/after of issue 15, in the same run: the bank step checks as bounds
//!   (`fixed::bank_step`) against the integer simulation they replaced
//!   (`fixed::bank_step_simulated`), and the closed-loop pairs with the plain-addition
//!   sections against the saturating ones (`FixedBank::use_saturating_sums`), one thread each;
//!   and 300 Monte-Carlo trials (±20 %, the design's uncertainty model) decided by faer's
//!   eigenvalues (`montecarlo::trial_by_eigenvalues`, as before) against the fast decision
//!   (`montecarlo::run`, `summary_only`), one thread.

use std::time::{Duration, Instant};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> Duration {
    let mut v = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(f());
        v.push(t.elapsed());
    }
    median(v)
}

/// Medians of `runs` runs of `a` and of `b`, alternated (a, b, a, b, …) so that a slow
/// stretch of a shared machine hits both alike.
fn time_ab<T, U>(
    runs: usize,
    mut a: impl FnMut() -> T,
    mut b: impl FnMut() -> U,
) -> (Duration, Duration) {
    let (mut va, mut vb) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(a());
        va.push(t.elapsed());
        let t = Instant::now();
        std::hint::black_box(b());
        vb.push(t.elapsed());
    }
    (median(va), median(vb))
}

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/designs/triple_xp.json"
    );
    let text = std::fs::read_to_string(path).expect("read design");
    let design = modalgen::design::parse(&text, "examples/designs/triple_xp.json").expect("design");
    let g = modalgen::generate(&design, Default::default()).expect("generate");
    let checks = modalgen::checks::run(&g);
    let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
    let step =
        modalgen::fixed::StepCheck::Done(Box::new(modalgen::fixed::assess(&g, &cfg).unwrap()));
    let runs = 31;
    let t_parse = time(runs, || {
        modalgen::design::parse(&text, "examples/designs/triple_xp.json").unwrap()
    });
    let t_generate = time(runs, || {
        modalgen::generate(&design, Default::default()).unwrap()
    });
    let t_checks = time(runs, || modalgen::checks::run(&g));
    let t_step = time(5, || modalgen::fixed::assess(&g, &cfg).unwrap());
    let t_emit = time(runs, || {
        modalgen::emit::render_all(&g, &checks, None, &step, "examples/designs/triple_xp.json")
            .unwrap()
    });
    let t_total = time(11, || {
        let d = modalgen::design::parse(&text, "examples/designs/triple_xp.json").unwrap();
        let g = modalgen::generate(&d, Default::default()).unwrap();
        let c = modalgen::checks::run(&g);
        let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
        let report = modalgen::fixed::assess(&g, &cfg).unwrap();
        report.check().unwrap();
        let step = modalgen::fixed::StepCheck::Done(Box::new(report));
        modalgen::emit::render_all(&g, &c, None, &step, "examples/designs/triple_xp.json").unwrap()
    });
    let t_settling = time(5, || modalgen::analysis::settling(&g));
    // Before/after, one thread (the same work in both columns).
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let layout = modalgen::simulate::Layout::new(&g.controller);
    let banks = modalgen::fixed::fixed_banks(&g, &cfg);
    let bank_checks = |simulated: bool| {
        for (b, fb) in layout.banks.iter().zip(&banks) {
            let c = modalgen::sos::Cascade {
                gain: b.gain,
                sections: b.sos.clone(),
            };
            let step = cfg.step_fraction * fb.input_full_scale;
            std::hint::black_box(if simulated {
                modalgen::fixed::bank_step_simulated(fb, &c, b.role, step)
            } else {
                modalgen::fixed::bank_step(fb, &c, b.role, step)
            });
        }
    };
    let (t_banks_sim, t_banks_bound) =
        one.install(|| time_ab(5, || bank_checks(true), || bank_checks(false)));
    let narrow = modalgen::fixed::FixedController::new(&g, &cfg);
    let mut saturating = narrow.clone();
    for b in &mut saturating.banks {
        b.use_saturating_sums();
    }
    let pairs =
        |fc: &modalgen::fixed::FixedController| modalgen::fixed::controller_step_with(&g, fc, &cfg);
    let (t_pairs_sat, t_pairs_narrow) =
        one.install(|| time_ab(5, || pairs(&saturating), || pairs(&narrow)));
    let mc =
        modalgen::analysis::montecarlo::Options::for_design(&g.design, 300, 0.2, 1).summary_only();
    let (t_mc_old, t_mc_new) = one.install(|| {
        time_ab(
            5,
            || {
                (0..mc.trials)
                    .filter(|&i| {
                        !modalgen::analysis::montecarlo::trial_by_eigenvalues(&g, &mc, i).stable
                    })
                    .count()
            },
            || {
                modalgen::analysis::montecarlo::run(&g, &mc, None)
                    .unwrap()
                    .0
                    .unstable
            },
        )
    });
    println!("triple_xp, medians of {runs} runs:");
    println!("  parse + validate          {t_parse:>10.3?}");
    println!("  generate (incl. closed-loop eigenvalues) {t_generate:>10.3?}");
    println!("  checks (bank + assembled responses)      {t_checks:>10.3?}");
    println!("  fixed-point step check (5 runs) {t_step:>10.3?}");
    println!("  emit (all output files)   {t_emit:>10.3?}");
    println!("  whole generation incl. step check (11 runs) {t_total:>10.3?}");
    println!("  settling analysis (5 runs) {t_settling:>10.3?}");
    println!("issue 15, before → after, one thread, medians of 5 alternated runs:");
    println!(
        "  bank step checks (30 banks): integer simulation {t_banks_sim:>10.3?} → bounds {t_banks_bound:>10.3?}"
    );
    println!(
        "  closed-loop pairs: saturating sums {t_pairs_sat:>10.3?} → plain sums {t_pairs_narrow:>10.3?}"
    );
    println!(
        "  Monte-Carlo, 300 trials: faer eigenvalues {t_mc_old:>10.3?} → fast decision {t_mc_new:>10.3?}"
    );
}
