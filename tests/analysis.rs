//! The analysis tools (docs/method.md, "Analysis definitions"), each figure checked by an
//! independent route.

mod common;

use common::generate;
use modalgen::analysis::{self, closed_loop, settling};

#[test]
fn fast_settling_matches_the_16khz_simulation() {
    for name in &common::shipped() {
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
        // Every shipped modal design meets 10 s in the 16 kHz simulation (every mode but
        // those the design exempts, control.modes[i].settling_exempt, and the target).
        let exempt = g.design.control.settling_exempt();
        assert!(sim.meets(&exempt, 10.0), "{name}: {sim:?}");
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

/// A cascade run sample by sample in the RCG direct form II (docs/conventions.md).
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
/// settling as docs/method.md defines it, against the fast method on the classic `LoopSystem`.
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
        let samples = (modalgen::limits::SETTLING_WINDOW_S * fs).round() as usize + 1;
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
        if name == "triple_xp" {
            // Issue 5: the shipped classic baseline meets the 10 s requirement (the sample-by-
            // sample simulation, not the fast method, decides).
            for t in sim_modes.iter().chain([&sim_target]) {
                assert!(t.is_some_and(|t| t <= 10.0), "triple_xp classic: {t:?}");
            }
        }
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
    // The end points are exact at k = 0 and k = n, not merely close.
    assert_eq!(modalgen::analysis::montecarlo::wilson(0, 2000).0, 0.0);
    assert_eq!(modalgen::analysis::montecarlo::wilson(2000, 2000).1, 1.0);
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
    let modalgen::design::PlantSpec::Pendulum(p) = &g.design.plant else {
        panic!()
    };
    let f = montecarlo::draw_factors(7, 3, p, 0.05);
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
        let f = montecarlo::draw_factors(3, t, nominal, 0.05);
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
    // The paper's model perturbs stage parameters, which a matrices plant does not have.
    let e = montecarlo::run(&g, &montecarlo::Options::new(4, 0.1, 1), None).unwrap_err();
    assert!(
        e.to_string().contains("no pendulum stage parameters"),
        "{e}"
    );
    // The design's model is the calibrations and the delay (robustness.parameters
    // defaults): it runs.
    assert_eq!(
        g.design.robustness.parameters,
        modalgen::design::Parameter::NON_STAGE.to_vec()
    );
    let (s, _) = montecarlo::run(
        &g,
        &montecarlo::Options::for_design(&g.design, 4, 0.1, 1),
        None,
    )
    .unwrap();
    assert_eq!(s.trials, 4);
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

/// The text contents of an SVG document, trimmed (plotters writes each on its own line).
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split('<')
        .filter_map(|part| part.split_once('>').map(|(_, t)| t.trim().to_string()))
        .filter(|t| !t.is_empty())
        .collect()
}

/// A minimal XML well-formedness check (XML 1.0 §2: one root element, properly nested and
/// matching start/end tags, quoted attribute values without `<`, only the predefined or
/// numeric entities, comments and the `<?xml …?>` declaration). Returns the element names in
/// document order, or what is wrong.
fn xml_elements(text: &str) -> Result<Vec<String>, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut roots = 0;
    let mut rest = text;
    let check_text = |t: &str| -> Result<(), String> {
        let mut s = t;
        while let Some(i) = s.find('&') {
            let end = s[i..]
                .find(';')
                .ok_or(format!("unterminated entity in {t:?}"))?;
            let e = &s[i + 1..i + end];
            let ok = matches!(e, "amp" | "lt" | "gt" | "quot" | "apos")
                || e.strip_prefix("#x")
                    .is_some_and(|h| u32::from_str_radix(h, 16).is_ok())
                || e.strip_prefix('#')
                    .is_some_and(|d| d.parse::<u32>().is_ok());
            if !ok {
                return Err(format!("unknown entity &{e};"));
            }
            s = &s[i + end + 1..];
        }
        Ok(())
    };
    while let Some(i) = rest.find('<') {
        let before = &rest[..i];
        if stack.is_empty() && !before.trim().is_empty() {
            return Err(format!("text outside the root: {before:?}"));
        }
        check_text(before)?;
        rest = &rest[i..];
        if let Some(r) = rest.strip_prefix("<!--") {
            let end = r.find("-->").ok_or("unterminated comment")?;
            rest = &r[end + 3..];
            continue;
        }
        if let Some(r) = rest.strip_prefix("<?") {
            let end = r.find("?>").ok_or("unterminated declaration")?;
            rest = &r[end + 2..];
            continue;
        }
        // A tag: up to the first '>' outside quotes.
        let mut quote = None;
        let mut end = None;
        for (k, c) in rest.char_indices().skip(1) {
            match (quote, c) {
                (None, '"' | '\'') => quote = Some(c),
                (Some(q), c) if c == q => quote = None,
                (Some(_), '<') => return Err("'<' in an attribute value".into()),
                (None, '>') => {
                    end = Some(k);
                    break;
                }
                (None, '<') => return Err("'<' inside a tag".into()),
                _ => {}
            }
        }
        let end = end.ok_or("unterminated tag")?;
        let tag = &rest[1..end];
        rest = &rest[end + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack
                .pop()
                .ok_or(format!("</{name}> without a start tag"))?;
            if open != name.trim() {
                return Err(format!("<{open}> closed by </{name}>"));
            }
            continue;
        }
        let self_closing = tag.ends_with('/');
        let body = tag.trim_end_matches('/');
        let name: String = body.chars().take_while(|c| !c.is_whitespace()).collect();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_alphanumeric() || "-_:.".contains(c))
        {
            return Err(format!("bad element name in <{tag}>"));
        }
        // Attributes: name="value" pairs.
        let mut attrs = body[name.len()..].trim();
        while !attrs.is_empty() {
            let eq = attrs
                .find('=')
                .ok_or(format!("attribute without a value in <{tag}>"))?;
            let q = attrs[eq + 1..]
                .chars()
                .next()
                .ok_or("attribute without a value")?;
            if q != '"' && q != '\'' {
                return Err(format!("unquoted attribute in <{tag}>"));
            }
            let close = attrs[eq + 2..].find(q).ok_or("unterminated attribute")?;
            check_text(&attrs[eq + 2..eq + 2 + close])?;
            attrs = attrs[eq + 2 + close + 1..].trim_start();
        }
        if stack.is_empty() {
            roots += 1;
        }
        names.push(name.clone());
        if !self_closing {
            stack.push(name);
        }
    }
    if !rest.trim().is_empty() {
        return Err(format!("text after the root: {rest:?}"));
    }
    if let Some(open) = stack.pop() {
        return Err(format!("<{open}> never closed"));
    }
    if roots != 1 {
        return Err(format!("{roots} root elements"));
    }
    Ok(names)
}

#[test]
fn the_xml_check_rejects_malformed_documents() {
    assert!(xml_elements("<svg><g></g><path d=\"M 0 0\"/></svg>").is_ok());
    for bad in [
        "<svg><g></svg>",
        "<svg></svg><svg></svg>",
        "<svg a=b></svg>",
        "<svg>&nbsp;</svg>",
        "<svg><text>a < b</text></svg>",
        "<svg>",
        "x<svg></svg>",
    ] {
        assert!(xml_elements(bad).is_err(), "{bad}");
    }
}

/// Every plot of every shipped design is well-formed XML with an `<svg>` root, deterministic,
/// and carries its expected series (legend texts) and one polyline per line series.
#[test]
fn plots_are_well_formed_deterministic_svg_with_the_expected_series() {
    for name in ["triple_xp", "quad_xp"] {
        let g = generate(name);
        let a = analysis::plots::plots(&g).unwrap();
        let b = analysis::plots::plots(&g).unwrap();
        assert_eq!(a, b, "{name}: plots differ between two runs");
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
        for (file, svg) in &a {
            std::fs::write(dir.join(format!("{name}_{file}")), svg).unwrap();
            let elements = xml_elements(svg).unwrap_or_else(|e| panic!("{name} {file}: {e}"));
            assert_eq!(elements[0], "svg", "{name} {file}");
        }
        let get = |f: &str| {
            &a.iter()
                .find(|(n, _)| n == f)
                .unwrap_or_else(|| panic!("{name}: no {f}"))
                .1
        };
        let sensors: Vec<&str> = g.design.sensors.iter().map(|s| s.name.as_str()).collect();
        let has_classic = !g.design.classic.is_empty();
        let budget = get("noise_budget.svg");
        let mut series = vec!["modal: total".to_string(), "modal: seismic".to_string()];
        for s in &sensors {
            series.push(format!("modal: sensor {s}"));
            if has_classic {
                series.push(format!("classic: sensor {s}"));
            }
        }
        if has_classic {
            series.push("classic: total".into());
        }
        for s in &series {
            assert!(
                svg_texts(budget).contains(s),
                "{name}: noise budget lacks {s}"
            );
        }
        assert!(budget.matches("<polyline").count() >= series.len());
        let bode = get("bode_controllers.svg");
        for b in g.controller.banks.iter().filter(|b| {
            matches!(
                b.role,
                modalgen::banks::Role::ModalController | modalgen::banks::Role::Classic
            )
        }) {
            assert!(
                svg_texts(bode).contains(&b.name),
                "{name}: Bode lacks {}",
                b.name
            );
        }
        let n_ctrl = g.modes.len() + g.design.classic.len();
        // Magnitude and phase per bank, plus the legend samples.
        assert!(bode.matches("<polyline").count() >= 2 * n_ctrl, "{name}");
        let est = get("bode_estimator.svg");
        let n_est = g
            .controller
            .banks
            .iter()
            .filter(|b| {
                !matches!(
                    b.role,
                    modalgen::banks::Role::ModalController | modalgen::banks::Role::Classic
                )
            })
            .count();
        assert!(est.matches("<polyline").count() >= 2 * n_est, "{name}");
        let imp = get("impulse_responses.svg");
        for i in 1..=g.modes.len() {
            assert!(
                svg_texts(imp)
                    .iter()
                    .any(|t| t.starts_with(&format!("mode {i} ("))),
                "{name}: impulse lacks mode {i}"
            );
        }
        let texts = svg_texts(imp);
        assert!(
            texts.iter().any(|t| t == "target") && texts.iter().any(|t| t == "10 s requirement")
        );
        let poles = get("montecarlo_poles.svg");
        let texts = svg_texts(poles);
        assert!(texts.iter().any(|t| t == "nominal") && texts.iter().any(|t| t == "stable trials"));
        assert!(
            poles.matches("<circle").count() > 100,
            "{name}: pole map nearly empty"
        );
    }
}

/// The sweep maps (paper Fig. 19/20): one line per R1 (noise against R2) and per R2
/// (settling against R1), well-formed.
#[test]
fn sweep_maps_have_one_line_per_weight() {
    let g = generate("triple_x");
    let s = common::small_sweep(&g);
    let maps = analysis::plots::sweep_maps(&g, &s).unwrap();
    let get = |f: &str| &maps.iter().find(|(n, _)| n == f).unwrap().1;
    for (_, svg) in &maps {
        xml_elements(svg).unwrap();
    }
    let noise = get("sweep_noise.svg");
    let settling = get("sweep_settling.svg");
    for r1 in [0.005, 0.01, 0.02] {
        assert!(svg_texts(noise).contains(&format!("R1 = {r1:.3e}")), "{r1}");
    }
    for r2 in [1.0, 10.0] {
        assert!(
            svg_texts(settling).contains(&format!("R2 = {r2:.3e}")),
            "{r2}"
        );
    }
    assert!(svg_texts(settling).iter().any(|t| t == "10 s requirement"));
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
    let h = report::headline(&g, modalgen::analysis::robustness::assess(&g).unwrap()).unwrap();
    assert_eq!(h.montecarlo.len(), 3);
    assert_eq!(h.montecarlo[0].trials, modalgen::limits::HEADLINE_TRIALS);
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

/// White Gaussian samples (Box–Muller on ChaCha8 uniforms), unit variance.
fn gaussian(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand::RngExt;
    let u1: f64 = rng.random();
    let u2: f64 = rng.random();
    (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Welch estimates at the bins `bins_hz` (segments of `seg` samples with the window
/// sin⁴(πn/N), 50 % overlap, one-sided, DFT evaluated only at the wanted bins):
/// (S_zz, S_vv, S_vz) per bin. sin⁴ (Hann squared) is smooth to the third derivative, so
/// its side lobes fall as 1/k⁵ (Hann: 1/k³): the closed loop's low-frequency response is
/// ~10⁹ above its 20 Hz response and would otherwise leak into the 20 Hz bins.
fn welch(v: &[f64], z: &[f64], fs: f64, seg: usize, bins_hz: &[f64]) -> Vec<(f64, f64, Complex64)> {
    let w: Vec<f64> = (0..seg)
        .map(|n| (std::f64::consts::PI * n as f64 / seg as f64).sin().powi(4))
        .collect();
    let norm = 2.0 / (fs * w.iter().map(|x| x * x).sum::<f64>());
    let mut out = Vec::new();
    for &f in bins_hz {
        let kernel: Vec<Complex64> = (0..seg)
            .map(|n| {
                w[n] * Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f * n as f64 / fs)
            })
            .collect();
        let (mut szz, mut svv, mut svz, mut count) = (0.0, 0.0, Complex64::new(0.0, 0.0), 0);
        let mut start = 0;
        while start + seg <= v.len() {
            let (mut vs, mut zs) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            for n in 0..seg {
                vs += kernel[n] * v[start + n];
                zs += kernel[n] * z[start + n];
            }
            szz += zs.norm_sqr();
            svv += vs.norm_sqr();
            svz += vs.conj() * zs;
            count += 1;
            start += seg / 2;
        }
        let c = norm / count as f64;
        out.push((szz * c, svv * c, svz * c));
    }
    out
}

/// Sensor-noise transmission by an independent route (docs/method.md, paper Eq. 5.1): a long
/// simulation with white Gaussian noise (unit variance per sample, one-sided PSD 2/fs) on one
/// sensor at a time, the emitted banks (`RtController` for the modal loop, the classic banks
/// in RCG direct form II for the classic loop) around the ZOH plant; the target's spectrum
/// by Welch (sin⁴ window, 4 s segments = 0.25 Hz bins, 50 % overlap, 40 segments after a
/// 20 s settle-in), against the closed-loop frequency response of the minimal state-space
/// loop. The target signal is pre-whitened by three first differences, `D(z) = (1 − z⁻¹)³`
/// (|D| = (2 sin(πf/fs))³, known exactly and applied to the prediction too), which lowers
/// the 0.65 Hz resonance by another 3·10⁴ relative to 20 Hz before windowing.
///
/// Tolerances. (1) Output spectrum: the mean of S_zz over the 17 bins 18–22 Hz against the
/// mean of |T D|²·2/fs; 40 overlapped segments × ~9 independent bins (the window's noise
/// bandwidth is ≈ 1.9 bins) give ~350 degrees of freedom, a relative standard deviation of
/// ≈ 5.3 % in power, 2.7 % in amplitude: tolerance 10 % in amplitude (3.7 σ). (2) The
/// cross-spectral (H1) estimate |S_vz/S_vv| at 20 Hz: the loop is noise-free and linear
/// (coherence 1), so only leakage and segment-edge effects are left: tolerance 1 %.
#[test]
fn noise_transmission_matches_a_welch_spectrum_of_a_long_noise_simulation() {
    use rand_chacha::rand_core::SeedableRng;
    let g = generate("triple_xp");
    let p = &g.estimator.model;
    let fs = g.design.sample_rate_hz;
    let n = p.state_count();
    let ny = p.c.nrows();
    let nu = p.b.ncols();
    // Dense row-major plant matrices for a tight loop.
    let ami: Vec<f64> = (0..n * n)
        .map(|k| p.a_minus_identity[(k / n, k % n)])
        .collect();
    let bm: Vec<f64> = (0..n * nu).map(|k| p.b[(k / nu, k % nu)]).collect();
    let cm: Vec<f64> = (0..ny * n).map(|k| p.c[(k / n, k % n)]).collect();
    let ct: Vec<f64> = (0..n).map(|k| p.c_target[k]).collect();
    let seg = (4.0 * fs) as usize;
    let settle = (20.0 * fs) as usize;
    let samples = settle + 41 * seg / 2;
    let bins: Vec<f64> = (0..17).map(|k| 18.0 + 0.25 * k as f64).collect();
    let classic_banks: Vec<_> = g
        .controller
        .banks
        .iter()
        .filter(|b| b.role == modalgen::banks::Role::Classic)
        .collect();
    let modal_sys = closed_loop::nominal_modal(&g);
    let classic_sys = closed_loop::classic_loop(p, &g).unwrap();
    let mut asd_20 = [[0.0; 2]; 2];
    for (l, sys) in [&modal_sys, &classic_sys].into_iter().enumerate() {
        for j in 0..ny {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11 + j as u64);
            let mut rt = RtController::new(&g.controller);
            let mut filters: Vec<Df2> =
                classic_banks.iter().map(|b| Df2::new(&b.cascade)).collect();
            let mut x = vec![0.0; n];
            let mut dx = vec![0.0; n];
            let mut y = vec![0.0; ny];
            let mut u = vec![0.0; nu];
            let (mut vs, mut zs) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
            for k in 0..samples {
                let v = gaussian(&mut rng);
                for (s, ys) in y.iter_mut().enumerate() {
                    *ys = (0..n).map(|q| cm[s * n + q] * x[q]).sum();
                }
                y[j] += v;
                if k + 3 >= settle {
                    vs.push(v);
                    zs.push((0..n).map(|q| ct[q] * x[q]).sum::<f64>());
                }
                if l == 0 {
                    rt.step_into(&y, &mut u);
                } else {
                    u.iter_mut().for_each(|a| *a = 0.0);
                    for (b, f) in classic_banks.iter().zip(filters.iter_mut()) {
                        u[b.output_index] += f.step(y[b.input_index]);
                    }
                }
                for r in 0..n {
                    let mut acc: f64 = (0..n).map(|q| ami[r * n + q] * x[q]).sum();
                    acc += (0..nu).map(|a| bm[r * nu + a] * u[a]).sum::<f64>();
                    dx[r] = acc;
                }
                for r in 0..n {
                    x[r] += dx[r];
                }
            }
            // Three first differences of z (v loses its first three samples to stay aligned).
            for _ in 0..3 {
                zs = zs.windows(2).map(|w| w[1] - w[0]).collect();
            }
            let vs = &vs[3..];
            let est = welch(vs, &zs, fs, seg, &bins);
            let d3 = |f: f64| (2.0 * (std::f64::consts::PI * f / fs).sin()).powi(3);
            let t: Vec<f64> = bins
                .iter()
                .map(|&f| sys.response(f).unwrap().sensor[j].norm() * d3(f))
                .collect();
            let predicted =
                (t.iter().map(|t| t * t).sum::<f64>() / t.len() as f64 * 2.0 / fs).sqrt();
            let measured = (est.iter().map(|e| e.0).sum::<f64>() / est.len() as f64).sqrt();
            let rel_asd = measured / predicted - 1.0;
            let (_, svv, svz) = est[8];
            let h1 = (svz / svv).norm();
            let rel_h1 = h1 / t[8] - 1.0;
            println!(
                "{} loop, noise on sensor {j}: |T(20 Hz)| {:.5e}; Welch H1 {:.5e} ({rel_h1:+.2e}); \
                 output ASD 18–22 Hz {:.4e} vs predicted {:.4e} ({rel_asd:+.3})",
                sys.kind.as_str(),
                t[8] / d3(20.0),
                h1 / d3(20.0),
                measured / d3(20.0),
                predicted / d3(20.0),
            );
            assert!(
                rel_asd.abs() < 0.10,
                "{:?} sensor {j}: ASD {rel_asd}",
                sys.kind
            );
            assert!(
                rel_h1.abs() < 0.01,
                "{:?} sensor {j}: H1 {rel_h1}",
                sys.kind
            );
            asd_20[l][j] = measured / d3(20.0);
        }
    }
    for (j, (c, m)) in asd_20[1].iter().zip(&asd_20[0]).enumerate() {
        println!(
            "sensor {j}: classic/modal output ASD ratio 18–22 Hz (simulation) {:.1}",
            c / m
        );
    }
}

/// The eigen-coordinates settling (`settling::modal_settling_times`, used by `loop_settling`)
/// against the exact-power method (`settling::settling_times`) on both loops of every shipped
/// design: the decomposition passes its own check and the times agree; it may refuse itself
/// (generation then uses the exact powers) only on a loop with repeated poles, which the
/// same shaping in several modal controllers gives (`triple_xp_notch`).
#[test]
fn eigen_settling_matches_exact_powers() {
    for name in &common::shipped() {
        let g = generate(name);
        let fs = g.design.sample_rate_hz;
        let loops: Vec<_> = std::iter::once(closed_loop::nominal_modal(&g))
            .chain(closed_loop::classic_loop(&g.estimator.model, &g))
            .collect();
        for sys in &loops {
            let poles = sys.poles().unwrap();
            let grid = settling::grid_step(&poles, fs);
            let eig = settling::EigenLoop::new(&sys.a_minus_identity).expect("decomposition");
            let n = sys.state_count();
            let nm = g.modes.len();
            let mut x0 = nalgebra::DVector::zeros(n);
            for i in 0..nm {
                x0[2 * i + 1] = g.modal.ground_input[i];
            }
            let mut rows = sys.c_modes.clone().insert_row(nm, 0.0);
            rows.row_mut(nm).copy_from(&sys.c_target);
            let t0 = std::time::Instant::now();
            let exact = settling::settling_times(&sys.a_minus_identity, &x0, &rows, fs, grid);
            let t_exact = t0.elapsed();
            let t0 = std::time::Instant::now();
            let modal =
                settling::modal_settling_times(&eig, &sys.a_minus_identity, &x0, &rows, fs, grid);
            let t_modal = t0.elapsed();
            // The decomposition may refuse itself only where the loop has a cluster of
            // repeated poles (the same shaping in several modal controllers: identical
            // notch poles, most of them unobservable through two actuators), whose
            // eigenvectors are ill-conditioned; generation then uses the exact powers.
            let cluster = poles.iter().enumerate().any(|(i, a)| {
                poles[i + 1..]
                    .iter()
                    .any(|b| (a - b).norm() <= 1e-6 * (a - 1.0).norm())
            });
            let Some(modal) = modal else {
                assert!(
                    cluster && g.design.control.modes.iter().any(|m| m.extra.is_some()),
                    "{name} {}: the decomposition fails its check without repeated poles",
                    sys.kind.as_str()
                );
                println!(
                    "{name} {}: repeated poles, exact powers only",
                    sys.kind.as_str()
                );
                continue;
            };
            println!(
                "{name} {}: exact powers {t_exact:?}, eigen {t_modal:?}: {modal:?}",
                sys.kind.as_str()
            );
            for (a, b) in exact.iter().zip(&modal) {
                match (a, b) {
                    (Some(a), Some(b)) => assert!((a - b).abs() <= 1.5 / fs, "{name}: {a} vs {b}"),
                    (None, None) => {}
                    _ => panic!("{name}: {a:?} vs {b:?}"),
                }
            }
        }
    }
}
