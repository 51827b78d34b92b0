//! The robustness gate, the uncertainty model, the per-parameter tolerances and the
//! worst-case search (docs/method.md#robustness), each checked by a second construction:
//! a full regeneration of the changed design closed with the nominal controller's banks
//! (`realise::closed_loop`, bank by bank, not the minimal `analysis::closed_loop`), and an
//! explicitly augmented plant for the delay.

mod common;

use std::process::Command;

use modalgen::analysis::mismatch::{Coordinate, Mismatch};
use modalgen::analysis::{closed_loop, montecarlo, tolerance, worst_case};
use modalgen::design::{Parameter, PlantSpec};
use modalgen::estimator::DiscreteModel;
use modalgen::pipeline::Generated;
use nalgebra::{DMatrix, DVector, RowDVector};
use serde_json::Value;

/// The noise-optimal triple: robust designs have no tolerance within ±50 %.
const FRAGILE: &str = "triple_xp";

fn fragile_text() -> String {
    std::fs::read_to_string(common::design_path(FRAGILE)).unwrap()
}

/// max |z| of the nominal controller's banks closed around `plant` (bank by bank).
fn bank_loop_radius(plant: &DiscreteModel, nominal: &Generated) -> f64 {
    let a = modalgen::realise::closed_loop(plant, &nominal.controller);
    let poles = modalgen::realise::closed_loop_poles(&a).unwrap();
    modalgen::numerics::spectral_radius(&poles)
}

/// The design text with `coordinate` multiplied by `factor`, regenerated in full
/// (its own modes, ZOH, everything), and its ZOH plant with the calibration factors of
/// `gains` applied to its sensor rows and actuator columns.
fn regenerated_plant(text: &str, changes: &[(Coordinate, f64)]) -> DiscreteModel {
    let mut v: Value = serde_json::from_str(text).unwrap();
    let mut sensor = Vec::new();
    let mut actuator = Vec::new();
    for (c, f) in changes {
        match *c {
            Coordinate::Stage(s, p) => {
                let field = p.stage_field().unwrap();
                let x = &mut v["plant"]["pendulum"]["stages"][s][field];
                *x = Value::from(x.as_f64().unwrap() * f);
            }
            Coordinate::Sensor(j) => sensor.push((j, *f)),
            Coordinate::Actuator(a) => actuator.push((a, *f)),
        }
    }
    let design = modalgen::design::parse(&v.to_string(), "changed.json").unwrap();
    let g = modalgen::generate(
        &design,
        modalgen::Options {
            allow_unstable: true,
        },
    )
    .unwrap();
    let mut dm = g.estimator.model.clone();
    for (j, f) in sensor {
        dm.c.row_mut(j).scale_mut(f);
    }
    for (a, f) in actuator {
        dm.b.column_mut(a).scale_mut(f);
    }
    dm
}

#[test]
fn tolerances_hold_on_a_full_regeneration() {
    let g = common::generate(FRAGILE);
    let text = fragile_text();
    let tolerances = tolerance::tolerances(&g, &Parameter::ALL);
    // The three tightest with a finite change (and one calibration), both directions.
    let mut checked = 0;
    for t in tolerances.iter().filter(|t| t.tightest().is_some()).take(3) {
        for (change, sign) in [(t.up, 1.0), (t.down, -1.0)] {
            let Some(c) = change else { continue };
            let at = |x: f64| {
                bank_loop_radius(
                    &regenerated_plant(&text, &[(t.coordinate, 1.0 + sign * x)]),
                    &g,
                )
            };
            let (r_at, r_below) = (at(c), at(0.9 * c));
            println!(
                "{}: {:+.4} → max|z| {r_at:.12}; 0.9× → {r_below:.12}",
                t.coordinate.json_path(),
                sign * c
            );
            assert!(r_at >= 1.0, "{:?} at {c}: {r_at}", t.coordinate);
            assert!(r_below < 1.0, "{:?} at 0.9 × {c}: {r_below}", t.coordinate);
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} finite tolerances checked");
    // Sorted tightest first.
    let tight: Vec<f64> = tolerances.iter().filter_map(|t| t.tightest()).collect();
    assert!(tight.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn worst_case_factors_destabilise_within_the_spread() {
    let g = common::generate(FRAGILE);
    // Without the delay, so that the full regeneration (which has no delay line) can
    // check it.
    let selected: Vec<Parameter> = Parameter::ALL
        .into_iter()
        .filter(|p| *p != Parameter::ExtraDelaySamples)
        .collect();
    let w = worst_case::search(&g, &selected, 0).expect("a destabilising mismatch");
    println!(
        "worst case: ±{:.3} %, max|z| {}",
        100.0 * w.spread,
        w.max_abs_eig
    );
    assert!(w.spread > 0.0 && w.spread < 0.05, "{}", w.spread);
    assert!(w.max_abs_eig >= 1.0);
    assert_eq!(w.extra_delay, 0);
    for (_, f) in &w.factors {
        assert!((f - 1.0).abs() <= w.spread * (1.0 + 1e-12), "{f}");
    }
    let r = bank_loop_radius(&regenerated_plant(&fragile_text(), &w.factors), &g);
    println!("regenerated: max|z| {r:.12}");
    assert!(r >= 1.0, "{r}");
}

/// `modal_loop_delayed(plant, d = 2)` against `modal_loop` around a plant whose state has
/// the delay line appended by hand: `[x; u₁; u₂]`, `x' = A x + B u₂`, `u₂' = u₁`, `u₁' = u`.
#[test]
fn extra_delay_equals_an_augmented_plant() {
    let g = common::generate("triple_x");
    let p = &g.estimator.model;
    let (np, nu) = (p.state_count(), p.b.ncols());
    let n = np + 2 * nu;
    let mut ami = DMatrix::zeros(n, n);
    ami.view_mut((0, 0), (np, np))
        .copy_from(&p.a_minus_identity);
    ami.view_mut((0, np + nu), (np, nu)).copy_from(&p.b);
    for k in 0..nu {
        ami[(np + nu + k, np + k)] = 1.0;
    }
    for k in np..n {
        ami[(k, k)] = -1.0;
    }
    let mut b = DMatrix::zeros(n, nu);
    for k in 0..nu {
        b[(np + k, k)] = 1.0;
    }
    let mut c = DMatrix::zeros(p.c.nrows(), n);
    c.view_mut((0, 0), (p.c.nrows(), np)).copy_from(&p.c);
    let mut b_ground = DVector::zeros(n);
    b_ground.rows_mut(0, np).copy_from(&p.b_ground);
    let mut c_target = RowDVector::zeros(n);
    c_target.columns_mut(0, np).copy_from(&p.c_target);
    let augmented = DiscreteModel {
        sample_rate_hz: p.sample_rate_hz,
        a: &ami + DMatrix::identity(n, n),
        a_minus_identity: ami,
        b,
        b_ground,
        c,
        c_target,
    };
    let cascades = g.controller_cascades();
    let mut by_hand =
        closed_loop::modal_loop(&augmented, &g.estimator, &cascades, &g.controller.drive)
            .poles()
            .unwrap();
    let mut delayed =
        closed_loop::modal_loop_delayed(p, &g.estimator, &cascades, &g.controller.drive, 2)
            .poles()
            .unwrap();
    assert_eq!(by_hand.len(), delayed.len());
    let key = |z: &num_complex::Complex64| (z.re, z.im);
    by_hand.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    delayed.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    for (a, b) in by_hand.iter().zip(&delayed) {
        assert!((a - b).norm() < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn draws_are_seeded_paired_and_extend_the_paper_model() {
    let g = common::generate(FRAGILE);
    let stages = match &g.design.plant {
        PlantSpec::Pendulum(p) => p.stages.len(),
        PlantSpec::Matrices(_) => unreachable!(),
    };
    let all = Mismatch::draw(&g, 7, 3, 0.05, &Parameter::ALL, 4);
    assert_eq!(all, Mismatch::draw(&g, 7, 3, 0.05, &Parameter::ALL, 4));
    assert_ne!(all, Mismatch::draw(&g, 7, 4, 0.05, &Parameter::ALL, 4));
    assert_ne!(all, Mismatch::draw(&g, 8, 3, 0.05, &Parameter::ALL, 4));
    // The stage factors are the paper model's draws.
    assert_eq!(all.stage, montecarlo::draw_factors(7, 3, stages, 0.05));
    // A subset sees the same draws; the rest stays nominal.
    let gains = Mismatch::draw(&g, 7, 3, 0.05, &[Parameter::SensorGain], 4);
    assert_eq!(gains.sensor_gain, all.sensor_gain);
    assert!(gains.stage.iter().all(|f| *f == 1.0));
    assert!(gains.actuator_gain.iter().all(|f| *f == 1.0));
    assert_eq!(gains.extra_delay, 0);
    // Every factor within the spread, every delay within 0…N, all delays seen.
    let mut seen = [false; 5];
    for t in 0..400 {
        let m = Mismatch::draw(&g, 1, t, 0.05, &Parameter::ALL, 4);
        let factors = m.stage.iter().chain(&m.sensor_gain).chain(&m.actuator_gain);
        assert!(factors.clone().all(|f| (f - 1.0).abs() <= 0.05));
        assert!(factors.clone().any(|f| *f != 1.0));
        seen[m.extra_delay] = true;
    }
    assert_eq!(seen, [true; 5]);
}

#[test]
fn calibration_errors_reach_the_loop() {
    // A sensor gain of zero opens that sensor's loop: the modal loop around the nominal
    // plant must then differ; and a 1.0 factor must leave the poles bit-identical.
    let g = common::generate("triple_x");
    let cascades = g.controller_cascades();
    let nominal =
        modalgen::analysis::mismatch::spectral_radius(&g, &Mismatch::nominal(&g), &cascades);
    let sys = closed_loop::nominal_modal(&g);
    let direct = closed_loop::spectral_radius(&sys.poles().unwrap());
    assert_eq!(nominal, direct);
    let mut m = Mismatch::nominal(&g);
    m.sensor_gain[0] = 3.0;
    let r = modalgen::analysis::mismatch::spectral_radius(&g, &m, &cascades);
    assert_ne!(r, nominal);
    let dm = {
        let mut d = g.estimator.model.clone();
        d.c.row_mut(0).scale_mut(3.0);
        d
    };
    assert!((bank_loop_radius(&dm, &g) - r).abs() < 1e-9);
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn the_gate_refuses_a_fragile_design_and_allow_fragile_writes_it_with_a_warning() {
    let out = std::env::temp_dir().join(format!("modalgen-gate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let design = common::design_path(FRAGILE);
    let design = design.to_str().unwrap();
    let o = run(&[design, "--out", out.to_str().unwrap(), "--skip-step-check"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    println!("{stderr}");
    assert!(!o.status.success());
    for needle in [
        "fragile",
        "95 % Wilson interval",
        "most sensitive",
        "modalgen tune",
    ] {
        assert!(stderr.contains(needle), "{needle} not in {stderr}");
    }
    assert!(!out.exists(), "the refused run wrote {}", out.display());
    let o = run(&[
        design,
        "--out",
        out.to_str().unwrap(),
        "--skip-step-check",
        "--allow-fragile",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning"));
    let dir = out.join(FRAGILE);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let second = report.lines().nth(2).unwrap();
    assert!(second.starts_with("> **FRAGILE"), "{second}");
    let coefficients: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("coefficients.json")).unwrap())
            .unwrap();
    let r = &coefficients["robustness"];
    assert_eq!(r["passed"], Value::Bool(false));
    assert_eq!(r["trials"], 1000);
    let (k, n) = (r["unstable"].as_u64().unwrap(), 1000);
    let (_, hi) = montecarlo::wilson(k as usize, n);
    assert_eq!(r["wilson95"][1].as_f64().unwrap(), hi);
    assert!(hi >= 0.01);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn every_shipped_design_passes_the_default_gate() {
    for name in common::shipped() {
        let g = common::generate(&name);
        let a = modalgen::analysis::robustness::assess(&g).unwrap();
        println!(
            "{name}: gate {}/{} unstable (Wilson upper {:.4} %), p* {:?}",
            a.gate.unstable,
            a.gate.trials,
            100.0 * a.gate.wilson95.1,
            a.worst_case.as_ref().map(|w| w.spread)
        );
        assert!(a.passes(), "{name}: {}", a.finding(&g));
    }
}

#[test]
fn install_refuses_a_fragile_design_and_leaves_the_file_untouched() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("install-fragile");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let original = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/foton/L1ISIHAM4.txt"),
    )
    .unwrap()
    .replace("# SAMPLING RATE 4096", "# SAMPLING RATE 16384");
    let site = dir.join("L1SUS.txt");
    std::fs::write(&site, &original).unwrap();
    let design = common::design_path(FRAGILE);
    let args = [
        "install",
        design.to_str().unwrap(),
        "--filter-file",
        site.to_str().unwrap(),
        "--skip-step-check",
    ];
    let o = run(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(stderr.contains("fragile"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&site).unwrap(), original);
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "no backup, no temporary file"
    );
    let mut allowed = args.to_vec();
    allowed.push("--allow-fragile");
    let o = run(&allowed);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning"));
    assert!(
        std::fs::read_to_string(&site)
            .unwrap()
            .contains("SUS_TRIPLE_CTRL_MODE1")
    );
}

/// A two-mass `plant.matrices` design (a valid variant of an invalid-corpus file).
fn matrices_text() -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/invalid/16_stiffness_not_symmetric.json"),
    )
    .unwrap()
    .replace("-99.0", "-100.0")
}

#[test]
fn a_matrices_plant_is_assessed_on_its_calibrations_and_delay_and_says_so() {
    let g = modalgen::generate(&common::parse(&matrices_text()), Default::default()).unwrap();
    let a = modalgen::analysis::robustness::assess(&g).unwrap();
    assert_eq!(a.gate.parameters, Parameter::NON_STAGE.to_vec());
    assert!(a.limited_to_calibration.is_some());
    assert!(
        a.tolerances
            .iter()
            .all(|t| !matches!(t.coordinate, Coordinate::Stage(..)))
    );
    let md = modalgen::emit::report::robustness::markdown(&g, &a).unwrap();
    assert!(
        md.contains("Not assessed: the plant's own parameters"),
        "{md}"
    );
    // The delay alone, up to 64 samples and down to none; only the delay.
    for (n, params) in [
        (64, r#"["extra_delay_samples"]"#),
        (0, r#"["sensor_gain", "extra_delay_samples"]"#),
    ] {
        let mut v: Value = serde_json::from_str(&matrices_text()).unwrap();
        v["robustness"] = serde_json::from_str(&format!(
            r#"{{"max_extra_delay_samples": {n}, "parameters": {params}, "trials": 400}}"#
        ))
        .unwrap();
        let d = modalgen::design::parse(&v.to_string(), "m.json").unwrap();
        let g = modalgen::generate(&d, Default::default()).unwrap();
        let a = modalgen::analysis::robustness::assess(&g).unwrap();
        assert_eq!(a.gate.trials, 400);
        assert_eq!(a.gate.max_extra_delay_samples, n);
        if let Some(w) = &a.worst_case {
            assert!(w.extra_delay <= n && w.max_abs_eig >= 1.0);
        }
        println!("matrices, delay ≤ {n}: {}/400 unstable", a.gate.unstable);
    }
}

#[test]
fn allow_unstable_does_not_let_a_stable_fragile_design_through() {
    let g = common::generate(FRAGILE);
    assert!(g.closed_loop_spectral_radius() < 1.0);
    let e = modalgen::build::robustness_gate(&g, false, true).unwrap_err();
    assert!(e.to_string().starts_with("fragile:"), "{e}");
    assert!(modalgen::build::robustness_gate(&g, true, false).is_ok());
}
