//! Benchmark of the whole generation of `examples/designs/triple_xp.json` (a plain timing harness:
//! `cargo bench`). Prints medians over repeated runs, measured in the same process:
//! * generation: design parse + plant + modes + estimator + banks + closed-loop check;
//! * checks: the bank and assembled-controller response checks (report.md);
//! * fixed-point step check: `fixed::assess` (every bank in both forms, the whole
//!   controller in closed loop), part of generation since issue 4;
//! * emit: every output file (coefficients.json, report.md, C, Rust, foton) rendered;
//! * settling: the 100 s closed-loop simulations (analysis, not part of generation).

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
    println!("triple_xp, medians of {runs} runs:");
    println!("  parse + validate          {t_parse:>10.3?}");
    println!("  generate (incl. closed-loop eigenvalues) {t_generate:>10.3?}");
    println!("  checks (bank + assembled responses)      {t_checks:>10.3?}");
    println!("  fixed-point step check (5 runs) {t_step:>10.3?}");
    println!("  emit (all output files)   {t_emit:>10.3?}");
    println!("  whole generation incl. step check (11 runs) {t_total:>10.3?}");
    println!("  settling analysis (5 runs) {t_settling:>10.3?}");
}
