//! `modalgen tune` (issue 6): the constraints hold when the returned design is re-evaluated
//! independently (full generation, the 16 kHz simulation for settling, the direct
//! state-space response for noise, more Monte-Carlo trials from a different seed); the search
//! is reproducible and independent of the thread count; a design that already meets the
//! constraints is never made worse; the tuned file changes only the knobs and the
//! description; the `tune` block's defaults.
//!
//! Budgets are tiny (few trials, `max_evaluations`) so that the debug build stays fast.

mod common;

use modalgen::analysis::{self, montecarlo};
use modalgen::design::{TuneKnob, TuneSpec};
use modalgen::tune::{self, report};
use serde_json::Value;

/// Sensor noise at the target at `f` through the direct state-space response of the
/// estimator and controllers (`realise::direct_response`), not the closed-loop system the
/// tool uses.
fn independent_noise(g: &modalgen::Generated, f: f64) -> f64 {
    let cascades = g.controller_cascades();
    let tf = analysis::sensor_noise_transmission(g, f, |f| {
        modalgen::realise::direct_response(&g.estimator, &cascades, &g.controller.drive, f)
    })
    .expect("noise transmission");
    let b = analysis::noise::budget(&g.design, f, &tf, 0.0);
    b.sensors.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Re-evaluate a tuned design text independently; returns (noise, worst settling, unstable,
/// trials, Wilson upper).
fn reevaluate(text: &str, spec: &TuneSpec, trials: usize, seed: u64) -> (f64, f64, usize, f64) {
    let d = common::parse(text);
    let g = modalgen::generate(&d, Default::default()).expect("tuned design generates");
    let s = analysis::settling(&g);
    let worst = s.worst().expect("tuned design settles");
    assert!(
        worst <= spec.settling_s,
        "16 kHz simulation: worst settling {worst} s > {} s",
        spec.settling_s
    );
    let noise = independent_noise(&g, spec.frequency_hz);
    let (m, _) = montecarlo::run(
        &g,
        &montecarlo::Options::for_design(&g.design, trials, spec.spread, seed),
        None,
    )
    .unwrap();
    (noise, worst, m.unstable, m.wilson95.1)
}

/// Strip the knob fields and the description, for comparing design files.
fn without_knobs(text: &str) -> Value {
    let mut v: Value = serde_json::from_str(text).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("description");
    o.remove("name");
    for m in v["control"]["modes"].as_array_mut().unwrap() {
        let m = m.as_object_mut().unwrap();
        for k in ["gain", "pole_ratio", "pole_q"] {
            m.remove(k);
        }
    }
    let e = v["estimator"].as_object_mut().unwrap();
    for k in ["state_weight", "measurement_weight", "measurement_ratios"] {
        e.remove(k);
    }
    v
}

/// A small problem on the X-only triple at ±10 % (where the shipped gains are not robust: ~3 % unstable),
/// so that repair and descent both run.
fn small_spec() -> TuneSpec {
    TuneSpec {
        spread: 0.1,
        screen_trials: 24,
        confirm_trials: 400,
        seed: 11,
        ..TuneSpec::default()
    }
}

#[test]
fn tune_is_reproducible_and_independent_of_the_thread_count() {
    let g = common::generate("triple_x");
    let spec = small_spec();
    let run = |threads| {
        tune::run(
            &g,
            &spec,
            &tune::Options {
                threads: Some(threads),
                max_evaluations: Some(60),
                progress: None,
            },
        )
        .unwrap()
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.best.knobs, b.best.knobs);
    assert_eq!(a.met, b.met);
    assert_eq!(a.history.len(), b.history.len());
    for (x, y) in a.history.iter().zip(&b.history) {
        assert_eq!(
            x.candidate, y.candidate,
            "same candidates, same figures, same order"
        );
    }
    assert!(a.history.len() > 2, "the search did not run");
}

#[test]
fn constraints_hold_on_independent_reevaluation_of_the_tuned_design() {
    let path = common::design_path("triple_x");
    let (design, text) = modalgen::design::load_with_text(&path).unwrap();
    let g = modalgen::generate(&design, Default::default()).unwrap();
    let spec = small_spec();
    let o = tune::run(
        &g,
        &spec,
        &tune::Options {
            threads: None,
            max_evaluations: Some(400),
            progress: None,
        },
    )
    .unwrap();
    eprintln!(
        "triple_x at ±10 %: met {}, {} candidates, noise {:.4e} → {:.4e}, confirm {:?}",
        o.met,
        o.history.len(),
        o.initial.noise(),
        o.best.noise(),
        o.best.confirm
    );
    let tuned = report::tuned_design_text(&text, &design, &o, None).unwrap();
    // Only knobs (and the description) changed.
    assert_eq!(without_knobs(&tuned), without_knobs(&text));
    if !o.met {
        // The tool must say so, in its result and in the file.
        assert!(tuned.contains("CONSTRAINTS NOT MET"), "{tuned}");
        return;
    }
    // More trials (3×) and a different seed than the search's confirmation.
    let (noise, _, unstable, upper) = reevaluate(&tuned, &spec, 3 * spec.confirm_trials, 90_210);
    assert!(
        upper < spec.threshold,
        "independent Monte-Carlo: {unstable} unstable of {}, Wilson upper {upper} ≥ {}",
        3 * spec.confirm_trials,
        spec.threshold
    );
    // The noise the tool reports is the noise of the written design.
    assert!(
        common::rel(noise, o.best.noise()) < 1e-6,
        "independent noise {noise} vs reported {}",
        o.best.noise()
    );
    // The design as given was not robust at ±10 % on these trials, so the tool had work.
    assert!(!o.initial.confirmed(&spec));
}

#[test]
fn shipped_robust_triple_meets_its_constraints_on_independent_trials() {
    // triple_xp_robust is triple_xp tuned with triple_xp's own tune block (±20 % below 5 %).
    let spec = common::parse(&std::fs::read_to_string(common::design_path("triple_xp")).unwrap())
        .tune
        .expect("triple_xp states its tune problem");
    assert_eq!((spec.spread, spec.threshold), (0.2, 0.05));
    let text = std::fs::read_to_string(common::design_path("triple_xp_robust")).unwrap();
    // 4000 trials (twice the confirmation set) from a seed the search never used.
    let (noise, worst, unstable, upper) = reevaluate(&text, &spec, 4000, 2026);
    assert!(
        upper < spec.threshold,
        "±20 %: {unstable}/4000 unstable, Wilson upper {upper}"
    );
    assert!(worst <= 10.0);
    // Issue 6's goal for triple_xp: also ±5 % with an upper bound below 1 %, and at least
    // 100× less sensor noise than the classic baseline.
    let five = TuneSpec {
        spread: 0.05,
        ..spec.clone()
    };
    let (_, _, unstable5, upper5) = reevaluate(&text, &five, 4000, 2026);
    assert!(
        upper5 < 0.01,
        "±5 %: {unstable5}/4000 unstable, Wilson upper {upper5}"
    );
    let g = modalgen::generate(&common::parse(&text), Default::default()).unwrap();
    let a = analysis::report::analyze(&g, &Default::default()).unwrap();
    let ratio = a.sensor_noise_ratio_20hz.unwrap();
    assert!(ratio >= 100.0, "classic/modal {ratio}");
    let original = independent_noise(&common::generate("triple_xp"), spec.frequency_hz);
    eprintln!(
        "triple_xp_robust: noise {noise:.4e} (triple_xp {original:.4e}), classic/modal \
         {ratio:.1}×, worst settling {worst:.2} s, ±20 %: {unstable}/4000 unstable (Wilson \
         upper {upper:.4}), ±5 %: {unstable5}/4000 (upper {upper5:.4})"
    );
}

#[test]
fn a_design_that_already_meets_everything_is_not_made_worse() {
    // The X-only triple is robust at ±5 %: 0 of 400 unstable on the default seed.
    let path = common::design_path("triple_x");
    let (design, text) = modalgen::design::load_with_text(&path).unwrap();
    let g = modalgen::generate(&design, Default::default()).unwrap();
    let spec = TuneSpec {
        screen_trials: 24,
        confirm_trials: 400,
        ..TuneSpec::default()
    };
    let o = tune::run(
        &g,
        &spec,
        &tune::Options {
            threads: None,
            max_evaluations: Some(2),
            progress: None,
        },
    )
    .unwrap();
    assert!(o.initial.confirmed(&spec), "{:?}", o.initial.confirm);
    eprintln!(
        "triple_x at ±5 %: {} candidates, noise {:.4e} → {:.4e}, changes {:?}",
        o.history.len(),
        o.initial.noise(),
        o.best.noise(),
        o.best.knobs.changes(&o.initial.knobs)
    );
    assert!(o.met);
    assert!(o.best.noise() <= o.initial.noise());
    let tuned = report::tuned_design_text(&text, &design, &o, None).unwrap();
    if o.best.knobs == o.initial.knobs {
        assert_eq!(
            serde_json::from_str::<Value>(&tuned).unwrap(),
            serde_json::from_str::<Value>(&text).unwrap(),
            "unchanged knobs must give the same design"
        );
    } else {
        let (noise, _, _, upper) = reevaluate(&tuned, &spec, 1200, 5);
        assert!(noise <= independent_noise(&g, spec.frequency_hz) * (1.0 + 1e-9));
        assert!(upper < spec.threshold);
    }
}

#[test]
fn tune_block_defaults_and_subset_of_knobs() {
    let text = std::fs::read_to_string(common::design_path("triple_xp")).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["tune"] = serde_json::json!({});
    let d = common::parse(&v.to_string());
    assert_eq!(d.tune, Some(TuneSpec::default()));
    let t = d.tune.unwrap();
    assert_eq!(
        (t.frequency_hz, t.settling_s, t.spread, t.threshold, t.seed),
        (20.0, 10.0, 0.05, 0.01, 1)
    );
    assert_eq!(t.knobs, TuneKnob::ALL.to_vec());
    v["tune"] = serde_json::json!({"knobs": ["state_weight", "pole_q"], "seed": 9,
        "bounds": {"pole_q": [1.0, 2.0]}});
    let t = common::parse(&v.to_string()).tune.unwrap();
    assert_eq!(t.knobs, vec![TuneKnob::PoleQ, TuneKnob::StateWeight]);
    assert_eq!(t.seed, 9);
    assert_eq!(t.bounds.pole_q, (1.0, 2.0));
    assert_eq!(t.bounds.pole_ratio, (1.2, 8.0));
    // No tune block: None (the CLI then uses the defaults).
    v.as_object_mut().unwrap().remove("tune");
    assert!(common::parse(&v.to_string()).tune.is_none());
}

#[test]
fn cli_writes_a_loadable_tuned_design_a_pareto_svg_and_json() {
    let dir = std::env::temp_dir().join(format!("modalgen-tune-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // triple_x with a small tune block.
    let text = std::fs::read_to_string(common::design_path("triple_x")).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["tune"] = serde_json::json!({"screen_trials": 20, "confirm_trials": 400, "seed": 3});
    let input = dir.join("in.json");
    std::fs::write(&input, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let (out, svg) = (dir.join("tuned.json"), dir.join("pareto.svg"));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args([
            "tune",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args([
            "--name",
            "triple_x_tuned",
            "--pareto-svg",
            svg.to_str().unwrap(),
        ])
        .args(["--max-evaluations", "1", "--json"])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["schema"], "modalgen/tune/v1");
    assert_eq!(report["after"]["montecarlo"].as_array().unwrap().len(), 3);
    let tuned = modalgen::design::load(&out).unwrap();
    assert_eq!(tuned.name, "triple_x_tuned");
    assert!(tuned.tune.is_some(), "the tune block is kept");
    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // Progress went to stderr, one line per stage.
    assert!(String::from_utf8_lossy(&run.stderr).contains("tune: initial"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn screening_allowance_follows_the_confirmation_threshold() {
    use modalgen::tune::evaluate::{passing_count, screen_allowance};
    // Wilson 95 % upper bounds on 2000 trials computed independently (python, the score
    // interval with z = 1.959963984540054): 11 → 0.9822 %, 12 → 1.0458 %; 80 → 4.9507 %,
    // 81 → 5.0057 %; 0 of 100 → 3.6993 %.
    assert_eq!(passing_count(0.01, 2000), Some(11));
    assert_eq!(passing_count(0.05, 2000), Some(80));
    assert_eq!(passing_count(0.01, 100), None);
    for (t, n) in [(0.01, 2000), (0.05, 2000), (0.2, 381), (0.05, 10_000)] {
        let k = passing_count(t, n).unwrap();
        assert!(montecarlo::wilson(k, n).1 < t && montecarlo::wilson(k + 1, n).1 >= t);
    }
    // Half the screening share of k_c: 0 for the defaults, 4 of 200 at 5 %.
    assert_eq!(screen_allowance(&TuneSpec::default()), 0);
    let five = TuneSpec {
        spread: 0.2,
        threshold: 0.05,
        ..TuneSpec::default()
    };
    assert_eq!(screen_allowance(&five), 4);
}

#[test]
fn growth_to_fix_sums_the_least_unstable_trials() {
    // triple_xp at ±20 % is unstable in most trials (report.md headline: 90 %).
    let g = common::generate("triple_xp");
    let (trials, spread, seed) = (60, 0.2, 5);
    let (_, t) = montecarlo::run(
        &g,
        &montecarlo::Options::for_design(&g.design, trials, spread, seed),
        None,
    )
    .unwrap();
    // Growth rates fs·ln ρ of the unstable trials, recomputed from the trials.
    let fs = g.design.sample_rate_hz;
    let mut growth: Vec<f64> = t
        .iter()
        .filter(|t| t.max_pole_radius >= 1.0)
        .map(|t| fs * t.max_pole_radius.ln())
        .collect();
    growth.sort_by(f64::total_cmp);
    let n = growth.len();
    assert!(n > 10, "{n} unstable");
    let r = |allowance| {
        tune::evaluate::robustness(&g, spread, trials, seed, allowance)
            .unwrap()
            .growth_to_fix
    };
    assert_eq!(r(n), 0.0);
    assert_eq!(r(n + 5), 0.0);
    assert!(common::rel(r(n - 1), growth[0]) < 1e-12);
    assert!(common::rel(r(n - 3), growth[..3].iter().sum()) < 1e-12);
    assert!(common::rel(r(0), growth.iter().sum()) < 1e-12);
    assert!(growth[0] > 0.0);
}

/// The light re-synthesis that tune, the sweep and the Monte-Carlo evaluate cannot reach an
/// output: its estimator banks are the original generation's.
#[test]
fn a_light_variant_is_refused_by_emitters_and_the_fixed_point_check() {
    let g = common::generate("triple_x");
    let mut d = g.design.clone();
    d.estimator.measurement_weight *= 2.0;
    let r = modalgen::pipeline::redesign(&g, &d).expect("redesign");
    assert_ne!(r.estimator.l, g.estimator.l);
    let cfg = modalgen::fixed::FixedConfig::from_design(&r.design);
    let refused = |e: modalgen::Error| e.to_string().contains("light re-synthesis");
    assert!(modalgen::emit::foton::render(&r, "x.json").is_err_and(refused));
    assert!(modalgen::emit::c::render_c(&r, "x.json").is_err_and(refused));
    assert!(modalgen::fixed::check(&r, &cfg).is_err_and(refused));
    assert!(modalgen::fixed::assess(&r, &cfg).is_err_and(refused));
    assert!(modalgen::fixed::step_check(&r, &cfg).is_err_and(refused));
    // The full generation of the same design is accepted.
    let full = modalgen::generate(&d, Default::default()).expect("generate");
    assert!(modalgen::emit::foton::render(&full, "x.json").is_ok());
}
