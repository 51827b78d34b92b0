//! The analysis tools (DESIGN.md §3), each figure checked by an independent route.

mod common;

use common::generate;
use modalgen::analysis::{self, closed_loop, settling};

#[test]
fn fast_settling_matches_the_16khz_simulation() {
    for name in common::SHIPPED {
        let g = generate(name);
        let t0 = std::time::Instant::now();
        let sim = analysis::settling(&g);
        let t_sim = t0.elapsed();
        let t0 = std::time::Instant::now();
        let sys = closed_loop::nominal_modal(&g);
        let poles = sys.poles().unwrap();
        let fast = settling::loop_settling(&sys, &g.modal, &poles);
        let t_fast = t0.elapsed();
        println!(
            "{name}: grid {} samples; simulation {:?} in {t_sim:?}; fast {:?} in {t_fast:?}",
            settling::grid_step(&poles, g.design.sample_rate_hz),
            sim,
            fast
        );
        assert_eq!(sim.mode_actuators, fast.mode_actuators);
        let fs = g.design.sample_rate_hz;
        for (a, b) in sim
            .modes
            .iter()
            .chain([&sim.target])
            .zip(fast.modes.iter().chain([&fast.target]))
        {
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= 1.5 / fs, "{name}: {a} vs {b}"),
                (None, None) => {}
                _ => panic!("{name}: {a:?} vs {b:?}"),
            }
        }
    }
}

use modalgen::analysis::{montecarlo, noise, report};
use modalgen::estimator::DiscreteModel;
use modalgen::simulate::RtController;
use modalgen::sos::Cascade;
use num_complex::Complex64;

/// One step of the ZOH plant `x ← x + (A − I) x + B u`.
fn plant_step(p: &DiscreteModel, x: &mut [f64], u: &[f64]) {
    let n = x.len();
    let dx: Vec<f64> = (0..n)
        .map(|r| {
            (0..n)
                .map(|j| p.a_minus_identity[(r, j)] * x[j])
                .sum::<f64>()
                + (0..u.len()).map(|l| p.b[(r, l)] * u[l]).sum::<f64>()
        })
        .collect();
    for (xi, d) in x.iter_mut().zip(dx) {
        *xi += d;
    }
}

/// A cascade run sample by sample in the RCG direct form II (foton-format.md §2.2).
struct Df2<'a> {
    c: &'a Cascade,
    h: Vec<[f64; 2]>,
}

impl<'a> Df2<'a> {
    fn new(c: &'a Cascade) -> Self {
        Df2 {
            c,
            h: vec![[0.0; 2]; c.sections.len()],
        }
    }
    fn step(&mut self, x: f64) -> f64 {
        let mut out = x * self.c.gain;
        for (s, h) in self.c.sections.iter().zip(self.h.iter_mut()) {
            out -= h[0] * s.a1;
            let new = out - h[1] * s.a2;
            out = new + h[0] * s.b1 + h[1] * s.b2;
            h[1] = h[0];
            h[0] = new;
        }
        out
    }
}

/// The classic loop simulated sample by sample (DF-II banks, direct feed-through, ZOH plant):
/// settling per DESIGN.md §3, against the fast method on the classic `LoopSystem`.
#[test]
fn classic_settling_matches_a_direct_simulation() {
    for name in ["triple_xp", "triple_x"] {
        let g = generate(name);
        let p = &g.estimator.model;
        let fs = g.design.sample_rate_hz;
        let sys = closed_loop::classic_loop(p, &g).expect("a classic baseline");
        let poles = sys.poles().unwrap();
        let fast = settling::loop_settling(&sys, &g.modal, &poles);
        let banks: Vec<_> = g
            .controller
            .banks
            .iter()
            .filter(|b| b.role == modalgen::banks::Role::Classic)
            .collect();
        let samples = (analysis::SETTLING_WINDOW_S * fs).round() as usize + 1;
        let nm = g.modes.len();
        let run = |eta_dot: &[f64], observe: &dyn Fn(&[f64]) -> Vec<f64>| -> Vec<Vec<f64>> {
            let mut x = vec![0.0; 2 * nm];
            for i in 0..nm {
                x[2 * i + 1] = eta_dot[i];
            }
            let mut filters: Vec<Df2> = banks.iter().map(|b| Df2::new(&b.cascade)).collect();
            let mut traces = Vec::new();
            for _ in 0..samples {
                traces.push(observe(&x));
                let y: Vec<f64> = (0..p.c.nrows())
                    .map(|j| (0..2 * nm).map(|k| p.c[(j, k)] * x[k]).sum())
                    .collect();
                let mut u = vec![0.0; p.b.ncols()];
                for (b, f) in banks.iter().zip(filters.iter_mut()) {
                    u[b.output_index] += f.step(y[b.input_index]);
                }
                plant_step(p, &mut x, &u);
            }
            traces
        };
        let bm = &g.modal.input;
        let mut sim_modes = vec![None; nm];
        for i in 0..nm {
            let l = fast.mode_actuators[i];
            let eta: Vec<f64> = bm.column(l).iter().copied().collect();
            let tr = run(&eta, &|x: &[f64]| vec![x[2 * i]]);
            let r: Vec<f64> = tr.iter().map(|v| v[0]).collect();
            sim_modes[i] = analysis::settling_time(&r, fs);
        }
        let ground: Vec<f64> = g.modal.ground_input.iter().copied().collect();
        let ct = p.c_target.clone();
        let tr = run(&ground, &|x: &[f64]| {
            vec![(0..x.len()).map(|k| ct[k] * x[k]).sum()]
        });
        let r: Vec<f64> = tr.iter().map(|v| v[0]).collect();
        let sim_target = analysis::settling_time(&r, fs);
        println!(
            "{name} classic: simulation modes {sim_modes:?} target {sim_target:?}; fast {:?} {:?}",
            fast.modes, fast.target
        );
        for (a, b) in sim_modes
            .iter()
            .chain([&sim_target])
            .zip(fast.modes.iter().chain([&fast.target]))
        {
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= 1.5 / fs, "{name}: {a} vs {b}"),
                (None, None) => {}
                _ => panic!("{name}: {a:?} vs {b:?}"),
            }
        }
    }
}

/// Sensor-noise transmission at 20 Hz by a sine-response test on the emitted banks
/// (`RtController`, what the front end runs) around the ZOH plant, demodulated at 20 Hz,
/// against the closed-loop frequency response of the minimal state-space loop; and against
/// `analysis::sensor_noise_transmission` with the assembled bank response.
#[test]
fn noise_transmission_matches_a_sine_response_of_the_banks() {
    let g = generate("triple_xp");
    let p = &g.estimator.model;
    let fs = g.design.sample_rate_hz;
    let sys = closed_loop::nominal_modal(&g);
    let f = 20.0;
    let resp = sys.response(f).unwrap();
    let banks = analysis::sensor_noise_transmission(&g, f, |f| g.controller.response(f)).unwrap();
    for (j, b) in banks.iter().enumerate() {
        let rel = (resp.sensor[j].norm() - b).abs() / b;
        println!(
            "sensor {j}: state space {:.6e}, banks {b:.6e} (rel {rel:.1e})",
            resp.sensor[j].norm()
        );
        assert!(rel < 1e-6);
    }
    // Sine on sensor j with a 2 s raised-cosine onset; Hann-windowed lock-in over 10 s
    // (200 periods) after 20 s.
    let ny = p.c.nrows();
    for j in 0..ny {
        let mut rt = RtController::new(&g.controller);
        let nm = g.modes.len();
        let mut x = vec![0.0; 2 * nm];
        let (t_on, t0, t1) = (2.0, 20.0, 30.0);
        let mut acc = Complex64::new(0.0, 0.0);
        let mut weight = 0.0;
        let total = (t1 * fs) as usize;
        for k in 0..total {
            let t = k as f64 / fs;
            let ramp = if t < t_on {
                0.5 - 0.5 * (std::f64::consts::PI * t / t_on).cos()
            } else {
                1.0
            };
            let v = ramp * (2.0 * std::f64::consts::PI * f * t).sin();
            let mut y: Vec<f64> = (0..ny)
                .map(|s| (0..2 * nm).map(|q| p.c[(s, q)] * x[q]).sum())
                .collect();
            y[j] += v;
            let z: f64 = (0..2 * nm).map(|q| p.c_target[q] * x[q]).sum();
            if t >= t0 {
                // Hann window: leakage of the slow closed-loop transient falls as 1/Δf³.
                let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * (t - t0) / (t1 - t0)).cos();
                acc += w * z * Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f * t);
                weight += w;
            }
            let u = rt.step(&y);
            plant_step(p, &mut x, &u);
        }
        // z = |T| sin(ωt + φ) ⇒ demodulated mean = |T| e^{jφ} / (2j).
        let measured = 2.0 * acc.norm() / weight;
        let rel = (measured - resp.sensor[j].norm()).abs() / resp.sensor[j].norm();
        println!(
            "sensor {j}: |z/v| at 20 Hz sine test {measured:.6e}, frequency response {:.6e} (rel {rel:.1e})",
            resp.sensor[j].norm()
        );
        assert!(rel < 1e-3, "sensor {j}: {rel}");
    }
}

/// Per-mode contributions add up (complex) to the total transmission; at DC the target
/// follows the suspension point (|z/w| → 1: the modal controllers have a zero at 0 Hz).
#[test]
fn mode_contributions_sum_to_the_total_and_ground_transmission_is_one_at_dc() {
    let g = generate("triple_xp");
    let sys = closed_loop::nominal_modal(&g);
    for f in [0.3, 1.0, 20.0] {
        let r = sys.response(f).unwrap();
        let pz = closed_loop::plant_target_response(&g.estimator.model, f).unwrap();
        let force = r.force.as_ref().unwrap();
        for j in 0..r.sensor.len() {
            let sum: Complex64 = (0..force.nrows())
                .map(|i| {
                    let pd: Complex64 = (0..pz.len())
                        .map(|l| pz[l] * g.controller.drive[(l, i)])
                        .sum();
                    pd * force[(i, j)]
                })
                .sum();
            let rel = (sum - r.sensor[j]).norm() / r.sensor[j].norm();
            assert!(rel < 1e-9, "{f} Hz sensor {j}: {rel}");
        }
    }
    let dc = sys.response(1e-4).unwrap().ground.norm();
    assert!((dc - 1.0).abs() < 1e-3, "|z/w| at 1e-4 Hz = {dc}");
}

#[test]
fn asd_interpolation_is_log_log_and_held_at_the_ends() {
    let t = modalgen::design::AsdTable {
        frequency_hz: vec![1.0, 10.0, 100.0],
        asd: vec![1e-8, 1e-10, 1e-10],
    };
    assert_eq!(noise::interpolate(&t, 0.01), 1e-8);
    assert_eq!(noise::interpolate(&t, 1e3), 1e-10);
    let mid = noise::interpolate(&t, 10f64.sqrt());
    assert!((mid / 1e-9 - 1.0).abs() < 1e-12, "{mid}");
}

/// Wilson 95 % intervals against tabulated values (Newcombe 1998, Table I: 0/10, 1/10,
/// 5/10 … as commonly quoted).
#[test]
fn wilson_interval_known_values() {
    for (k, n, lo, hi) in [
        (0, 10, 0.0, 0.2775),
        (1, 10, 0.0179, 0.4042),
        (5, 10, 0.2366, 0.7634),
        (81, 263, 0.2553, 0.3662),
    ] {
        let (a, b) = montecarlo::wilson(k, n);
        assert!(
            (a - lo).abs() < 1e-4 && (b - hi).abs() < 1e-4,
            "{k}/{n}: {a} {b}"
        );
    }
}

#[test]
fn montecarlo_is_reproducible_thread_independent_and_zero_at_zero_spread() {
    let g = generate("triple_xp");
    let (s0, _) = montecarlo::run(&g, &montecarlo::Options::new(40, 0.0, 7), Some(2)).unwrap();
    assert_eq!(s0.unstable, 0);
    let o = montecarlo::Options::new(64, 0.05, 7);
    let (a, ta) = montecarlo::run(&g, &o, Some(1)).unwrap();
    let (b, tb) = montecarlo::run(&g, &o, Some(2)).unwrap();
    assert_eq!(ta, tb);
    assert_eq!(a, b);
    println!("triple_xp ±5 %, 64 trials, seed 7: {} unstable", a.unstable);
    // Subsets reuse the same draws.
    let f = montecarlo::draw_factors(7, 3, 3, 0.05);
    assert_eq!(f.len(), 24);
    assert!(f.iter().all(|x| (0.95..1.05).contains(x)));
}

/// The verdict of a Monte-Carlo trial on the minimal loop against the bank-by-bank closed
/// loop of the assembled controller (`realise::closed_loop`) around the same perturbed plant.
#[test]
fn montecarlo_trials_agree_with_the_bank_closed_loop() {
    let g = generate("triple_xp");
    let modalgen::design::PlantSpec::Pendulum(nominal) = &g.design.plant else {
        panic!()
    };
    let cascades = g.controller_cascades();
    let all = montecarlo::Parameter::ALL;
    for t in 0..12u64 {
        let f = montecarlo::draw_factors(3, t, nominal.stages.len(), 0.05);
        let (_, dm) = montecarlo::perturbed_models(&g, nominal, &f, &all).unwrap();
        let sys = closed_loop::modal_loop(&dm, &g.estimator, &cascades, &g.controller.drive);
        let r_min = closed_loop::spectral_radius(&sys.poles().unwrap());
        let acl = modalgen::realise::closed_loop(&dm, &g.controller);
        let r_banks = modalgen::numerics::spectral_radius(
            &modalgen::realise::closed_loop_poles(&acl).unwrap(),
        );
        println!("trial {t}: radius minimal {r_min:.12}, banks {r_banks:.12}");
        assert!((r_min - r_banks).abs() < 1e-9);
        assert_eq!(r_min < 1.0, r_banks < 1.0);
    }
}

#[test]
fn montecarlo_on_a_matrices_plant_is_an_error() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/invalid/16_stiffness_not_symmetric.json"),
    )
    .unwrap()
    .replace("-99.0", "-100.0");
    let g = modalgen::generate(&common::parse(&text), Default::default()).unwrap();
    let e = montecarlo::run(&g, &montecarlo::Options::new(4, 0.1, 1), None).unwrap_err();
    assert!(e.to_string().contains("not applicable"), "{e}");
}

#[test]
fn analyze_report_has_the_schema_names() {
    let g = generate("triple_xp");
    let a = report::analyze(&g, &report::AnalyzeOptions::default()).unwrap();
    let v = report::to_json(&a, &[]);
    assert_eq!(v["schema"], "modalgen/analysis/v1");
    assert_eq!(v["design"], "triple_xp");
    for l in ["modal", "classic"] {
        assert!(v[l]["sensor_noise_transmission"][0]["magnitude"].is_f64());
        assert!(v[l]["target_noise_asd"][0]["total"].is_f64());
        assert!(v[l]["settling_s"]["modes"].is_array());
        assert!(v[l]["max_pole_radius"].is_f64());
    }
    println!("{}", report::to_text(&a, &[]));
}

#[test]
fn plots_are_well_formed_deterministic_svg() {
    let g = generate("triple_xp");
    let a = modalgen::analysis::plots::plots(&g).unwrap();
    let b = modalgen::analysis::plots::plots(&g).unwrap();
    assert_eq!(a, b);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    for (name, svg) in &a {
        std::fs::write(dir.join(name), svg).unwrap();
        assert!(svg.starts_with("<svg"), "{name}");
        assert!(svg.trim_end().ends_with("</svg>"), "{name}");
        // Balanced elements: every opening tag closed (a minimal XML well-formedness check).
        let opens = svg.matches('<').count();
        let closes = svg.matches('>').count();
        assert_eq!(opens, closes, "{name}");
    }
    let budget = &a.iter().find(|(n, _)| n == "noise_budget.svg").unwrap().1;
    for series in [
        "modal: total",
        "classic: total",
        "modal: sensor M1_X",
        "modal: seismic",
    ] {
        assert!(budget.contains(series), "missing series {series}");
    }
    assert!(budget.matches("<polyline").count() >= 8);
}

/// A sweep point at the design's own (R1, R2) re-designs the estimator (DARE) and must
/// reproduce the analysis of the generated controller.
#[test]
fn sweep_point_at_the_design_weights_reproduces_the_analysis() {
    use modalgen::analysis::sweep;
    let g = generate("triple_xp");
    let r1 = g.design.estimator.measurement_weight;
    let r2 = g.design.estimator.measurement_ratios[1];
    let s = sweep::run(
        &g,
        &sweep::Options {
            r1: vec![r1],
            r2: vec![r2, 2.0 * r2],
            trials: 0,
            seed: 1,
        },
    )
    .unwrap();
    let a = report::analyze(&g, &report::AnalyzeOptions::default()).unwrap();
    let p = &s.points[0];
    assert_eq!(p.settling_modes, a.modal.settling.modes);
    assert_eq!(p.settling_target, a.modal.settling.target);
    let n20 = a
        .modal
        .target_noise_asd
        .iter()
        .find(|n| n.frequency_hz == 20.0)
        .unwrap();
    for (x, y) in p.noise_20hz.iter().zip(&n20.sensors) {
        assert!((x - y).abs() <= 1e-9 * y, "{x} vs {y}");
    }
    assert!(p.meets_requirement);
    assert_eq!(sweep::parse_grid("0.01:0.1:3").unwrap().len(), 3);
    assert!(sweep::parse_grid("0:1:3").is_err());
}

#[test]
fn headline_figures_for_the_report() {
    let g = generate("triple_x");
    let h = report::headline(&g).unwrap();
    assert_eq!(h.montecarlo.len(), 3);
    assert_eq!(h.montecarlo[0].trials, report::HEADLINE_TRIALS);
    assert!(h.modal_settling.worst().is_some_and(|t| t <= 10.0));
    assert_eq!(h.transmission_20hz.len(), 1);
    println!(
        "triple_x headline: {:?}",
        h.montecarlo
            .iter()
            .map(|m| (m.spread, m.unstable_fraction))
            .collect::<Vec<_>>()
    );
}
