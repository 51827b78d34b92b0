//! The emitted C99 controller, compiled and run: for every design in
//! `designs/`, `<name>.h`/`<name>.c` are compiled with `-std=c99 -Wall -Wextra -Werror
//! -pedantic -ffp-contract=off` (and again with `-fsanitize=undefined,address`) into a small
//! harness, which runs 100 000 samples of an impulse, a step and a seeded random input;
//! every output must be bit-identical to `simulate::RtController`. The model itself is
//! checked against the assembled controller's frequency response (`Controller::response`,
//! the coefficient file's banks and drive matrix).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::DMatrix;
use num_complex::Complex64;

use modalgen::Generated;
use modalgen::simulate::{RtController, Stimulus};
use modalgen::sos::Biquad;

const SAMPLES: usize = 100_000;

const STIMULI: [(&str, Stimulus); 3] = [
    ("impulse", Stimulus::Impulse),
    ("step", Stimulus::Step),
    ("random", Stimulus::Random { seed: 0x5eed_1234 }),
];

/// Warnings beyond the required set, so that the code also builds in stricter projects.
const WARNINGS: [&str; 11] = [
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wstrict-prototypes",
    "-Wmissing-prototypes",
    "-Wcast-qual",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wundef",
];

/// The harness: `harness INPUT [phases]` reads samples × N_SENSORS native doubles, prints
/// each sample's drives as `%016llx` bit patterns; with `phases` it runs the two-phase
/// schedule of `common::phases_float` instead of `step`. Before the run it steps 1000 samples of junk
/// and calls init again, so a reset that forgets any state shows as a mismatch.
fn harness_source(name: &str) -> String {
    let upper = name.to_uppercase();
    let (dis, eng) = (common::PHASE_DISENGAGE_AT, common::PHASE_ENGAGE_AT);
    format!(
        r#"#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "{name}.h"

int main(int argc, char **argv)
{{
    {name}_state s;
    double y[{upper}_N_SENSORS];
    double u[{upper}_N_ACTUATORS];
    FILE *in;
    unsigned int k, j;
    int phases;
    if (argc < 2 || argc > 3 || (in = fopen(argv[1], "rb")) == NULL) {{
        fprintf(stderr, "usage: harness INPUT [phases]\n");
        return 2;
    }}
    phases = argc == 3 && strcmp(argv[2], "phases") == 0;
    {name}_init(&s);
    for (k = 0u; k < 1000u; k++) {{
        for (j = 0u; j < {upper}_N_SENSORS; j++) {{
            y[j] = 1.0 + (double)(k % 7u) - (double)j;
        }}
        {name}_step(&s, y, u);
    }}
    {name}_init(&s);
    k = 0u;
    while (fread(y, sizeof y[0], {upper}_N_SENSORS, in) == {upper}_N_SENSORS) {{
        if (phases) {{
            double applied[{upper}_N_ACTUATORS];
            if (k == {dis}u) {{
                {name}_disengage(&s);
            }}
            if (k == {eng}u) {{
                {name}_engage(&s);
            }}
            {name}_output(&s, y, u);
            for (j = 0u; j < {upper}_N_ACTUATORS; j++) {{
                applied[j] = k % 3u == 0u ? 0.5 * u[j] : u[j];
            }}
            {name}_update(&s, applied);
        }} else {{
            {name}_step(&s, y, u);
        }}
        k++;
        for (j = 0u; j < {upper}_N_ACTUATORS; j++) {{
            uint64_t bits;
            memcpy(&bits, &u[j], sizeof bits);
            printf("%016llx%c", (unsigned long long)bits, j + 1u < {upper}_N_ACTUATORS ? ' ' : '\n');
        }}
    }}
    fclose(in);
    return 0;
}}
"#
    )
}

fn cc() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{cmd:?}: {e} (is a C compiler installed?)"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn write_doubles(path: &Path, v: &[f64]) {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

fn parse_bits(text: &str) -> Vec<u64> {
    text.split_ascii_whitespace()
        .map(|w| u64::from_str_radix(w, 16).unwrap())
        .collect()
}

/// Model output for a stimulus, as bit patterns.
fn model_bits(g: &Generated, y: &[f64]) -> Vec<u64> {
    RtController::new(&g.controller)
        .run(y)
        .iter()
        .map(|x| x.to_bits())
        .collect()
}

/// First mismatch, if any, as (sample, actuator, got, want).
fn first_mismatch(got: &[u64], want: &[u64], nu: usize) -> Option<(usize, usize, f64, f64)> {
    assert_eq!(got.len(), want.len(), "output length");
    got.iter().zip(want).position(|(a, b)| a != b).map(|i| {
        (
            i / nu,
            i % nu,
            f64::from_bits(got[i]),
            f64::from_bits(want[i]),
        )
    })
}

fn check_design(name: &str) {
    let g = common::generate(name);
    let design_path = format!("designs/{name}.json");
    let (header, source) = modalgen::emit::c::render_c(&g, &design_path).unwrap();
    let (h_name, c_name) = modalgen::emit::c::file_names(&g);
    assert_eq!(
        (h_name.as_str(), c_name.as_str()),
        (&*format!("{name}.h"), &*format!("{name}.c"))
    );
    // The hash once per file: in the source's notice, in the header's DESIGN_SHA256.
    let hash = format!("(sha256 {})", g.design.sha256);
    for (text, provenance) in [
        (&header, "(its sha256: DESIGN_SHA256 below)"),
        (&source, hash.as_str()),
    ] {
        let notice = format!(
            "/* Generated by modalgen {} from design {name} {provenance}; do not edit.\n * \
             Regenerate with: modalgen {design_path} */\n",
            env!("CARGO_PKG_VERSION"),
        );
        assert!(text.starts_with(&notice), "{}", &text[..300]);
        assert_eq!(text.matches(&g.design.sha256).count(), 1, "the hash once");
        assert!(!text.contains(env!("CARGO_MANIFEST_DIR")), "absolute path");
    }
    assert_eq!(
        modalgen::emit::c::render_c(&g, &design_path).unwrap(),
        (header.clone(), source.clone()),
        "rendering is deterministic"
    );

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("emit_c")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(&h_name), &header).unwrap();
    std::fs::write(dir.join(&c_name), &source).unwrap();
    std::fs::write(dir.join("harness.c"), harness_source(name)).unwrap();
    let build = |exe: &str, extra: &[&str]| {
        let exe = dir.join(exe);
        run(Command::new(cc())
            .args(["-std=c99", "-ffp-contract=off"])
            .args(WARNINGS)
            .args(extra)
            .arg("-I")
            .arg(&dir)
            .arg(dir.join("harness.c"))
            .arg(dir.join(&c_name))
            .arg("-o")
            .arg(&exe));
        exe
    };
    let optimised = build("harness", &["-O2"]);
    let sanitized = build(
        "harness_sanitized",
        &[
            "-O1",
            "-g",
            "-fsanitize=undefined,address",
            "-fno-sanitize-recover=all",
        ],
    );

    let ny = g.controller.sensor_count;
    let nu = g.controller.actuator_count;
    for (label, stimulus) in STIMULI {
        let y = stimulus.samples(ny, SAMPLES);
        let input = dir.join(format!("{label}.bin"));
        write_doubles(&input, &y);
        let want = model_bits(&g, &y);
        for exe in [&optimised, &sanitized] {
            let got = parse_bits(&run(Command::new(exe).arg(&input)));
            if let Some((k, l, a, b)) = first_mismatch(&got, &want, nu) {
                panic!(
                    "{name} {label} ({}): sample {k}, actuator {l}: C {a:e}, model {b:e}",
                    exe.display()
                );
            }
        }
        // The two-phase API through engage, disengage and a drive fed back that differs
        // from the output.
        let want_phases = common::phases_float(&g, &y);
        for exe in [&optimised, &sanitized] {
            let got = parse_bits(&run(Command::new(exe).arg(&input).arg("phases")));
            if let Some((k, l, a, b)) = first_mismatch(&got, &want_phases, nu) {
                panic!(
                    "{name} {label} phases ({}): sample {k}, actuator {l}: C {a:e}, model {b:e}",
                    exe.display()
                );
            }
        }
        let peak = want
            .iter()
            .map(|b| f64::from_bits(*b).abs())
            .fold(0.0, f64::max);
        println!(
            "{name}: C -O2 and -O1 sanitized = model, bit for bit, {SAMPLES} samples of {label} \
             (max |u| = {peak:.3e}), by step and by the two-phase schedule"
        );
    }
}

#[test]
fn emitted_c_is_bit_identical_to_the_model_on_every_design() {
    let names = common::shipped();
    std::thread::scope(|s| {
        let handles: Vec<_> = names
            .iter()
            .map(|n| s.spawn(move || check_design(n)))
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    });
}

#[test]
fn non_finite_coefficients_are_refused() {
    let mut g = common::generate("triple_x");
    g.controller.banks[1].cascade.sections[0].b1 = f64::NAN;
    let e = modalgen::emit::c::render_c(&g, "designs/triple_x.json").unwrap_err();
    let name = &g.controller.banks[1].name;
    assert!(
        e.to_string()
            .contains(&format!("triple_x.c: a coefficient of bank {name}"))
            && e.to_string().contains("not a finite number"),
        "{e}"
    );
}

#[test]
fn header_names_the_channels_and_counts() {
    let g = common::generate("triple_xp");
    let (header, _) = modalgen::emit::c::render_c(&g, "examples/designs/triple_xp.json").unwrap();
    for line in [
        "#define TRIPLE_XP_N_SENSORS 2",
        "#define TRIPLE_XP_N_ACTUATORS 2",
        "#define TRIPLE_XP_N_MODES 6",
        "#define TRIPLE_XP_SAMPLE_RATE_HZ 1.6384e4",
        "#define TRIPLE_XP_SENSOR_M1_X 0",
        "#define TRIPLE_XP_SENSOR_1 \"M1_P\"",
        "#define TRIPLE_XP_ACTUATORS { \"M1_X\", \"M1_P\" }",
        "void triple_xp_step(triple_xp_state *s, const double y[TRIPLE_XP_N_SENSORS], double u[TRIPLE_XP_N_ACTUATORS]);",
    ] {
        assert!(header.contains(line), "missing {line:?} in\n{header}");
    }
}

/// Check frequencies (Hz), rounded to multiples of fs/2¹⁶ so that `e^{−jωk}` repeats exactly
/// (a table, no phase drift over millions of samples). Between and beyond the modes
/// (0.3–5.7 Hz): |K| there is 2e-2…1.3e3, not tiny.
const CHECK_FREQUENCIES_HZ: [f64; 7] = [0.25, 0.75, 1.75, 3.5, 8.0, 32.0, 128.0];
const PERIOD: usize = 1 << 16;
/// Closed-loop samples, at least: the triples' slowest closed-loop pole (|z| ≈ 0.9999857)
/// decays by e^{-28}. A slower loop runs until its slowest pole has decayed as much
/// ([`closed_loop_samples`]): a mode the design leaves undamped (quad_all's y_roll and z,
/// |z| ≈ 0.999995) would otherwise leave 1e-4 of its response out of the DFT.
const CLOSED_LOOP_SAMPLES: usize = 2_000_000;

/// The samples after which the slowest closed-loop pole (spectral radius `radius`) has
/// decayed by e^{-28}, at least [`CLOSED_LOOP_SAMPLES`].
fn closed_loop_samples(radius: f64) -> usize {
    let needed = (28.0 / -radius.ln()).ceil();
    if needed.is_finite() {
        (needed as usize).max(CLOSED_LOOP_SAMPLES)
    } else {
        CLOSED_LOOP_SAMPLES
    }
}

/// The model's MIMO response y → u, measured in closed loop with the design's ZOH plant
/// model: the controller alone is unstable on triple_xp and quad_xp (its impulse response
/// grows), so its own impulse response has no DFT. With a unit impulse added to sensor j at
/// k = 0, the closed loop's y and u decay, and their DFTs satisfy U = K Y for every j, so
/// `K = [U_1 … U_ny] [Y_1 … Y_ny]⁻¹`.
fn measured_response(g: &Generated, frequencies: &[(usize, f64)]) -> Vec<DMatrix<Complex64>> {
    let plant = &g.estimator.model;
    let (ny, nu) = (g.controller.sensor_count, g.controller.actuator_count);
    let n = plant.a.nrows();
    let a_minus_i: Vec<Vec<f64>> = plant
        .a_minus_identity
        .row_iter()
        .map(|r| r.iter().copied().collect())
        .collect();
    let b: Vec<Vec<f64>> = plant
        .b
        .row_iter()
        .map(|r| r.iter().copied().collect())
        .collect();
    let c: Vec<Vec<f64>> = plant
        .c
        .row_iter()
        .map(|r| r.iter().copied().collect())
        .collect();
    let twiddle: Vec<Complex64> = (0..PERIOD)
        .map(|i| Complex64::from_polar(1.0, -std::f64::consts::TAU * i as f64 / PERIOD as f64))
        .collect();
    // K is the linear response: without the drive clamp (`output.actuator_limits`), which a
    // unit sensor impulse may reach (quad_all y_roll's first drives exceed its 1 N).
    let mut linear = g.controller.clone();
    linear.actuator_limits = None;
    let mut ys = vec![DMatrix::<Complex64>::zeros(ny, ny); frequencies.len()];
    let mut us = vec![DMatrix::<Complex64>::zeros(nu, ny); frequencies.len()];
    for j in 0..ny {
        let mut model = RtController::new(&linear);
        let mut x = vec![0.0; n];
        let mut dx = vec![0.0; n];
        let mut y = vec![0.0; ny];
        let mut u = vec![0.0; nu];
        for k in 0..closed_loop_samples(g.closed_loop_spectral_radius()) {
            for (s, row) in c.iter().enumerate() {
                y[s] = row.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
            }
            if k == 0 {
                y[j] += 1.0;
            }
            model.step_into(&y, &mut u);
            // x[k+1] = x + ((A − I) x + B u), accurate for the slow plant poles.
            for (i, d) in dx.iter_mut().enumerate() {
                *d = a_minus_i[i].iter().zip(&x).map(|(a, b)| a * b).sum::<f64>()
                    + b[i].iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
            }
            for (xi, d) in x.iter_mut().zip(&dx) {
                *xi += d;
            }
            for (q, &(m, _)) in frequencies.iter().enumerate() {
                let z = twiddle[(m * k) % PERIOD];
                for s in 0..ny {
                    ys[q][(s, j)] += z * y[s];
                }
                for l in 0..nu {
                    us[q][(l, j)] += z * u[l];
                }
            }
        }
    }
    ys.into_iter()
        .zip(us)
        .map(|(y, u)| u * y.try_inverse().expect("closed-loop Y(f) invertible"))
        .collect()
}

fn check_model_response(name: &str) -> f64 {
    let g = common::generate(name);
    let (ny, nu) = (g.controller.sensor_count, g.controller.actuator_count);
    let fs = g.design.sample_rate_hz;
    // The one-sample delay: u[0] sees no input; an impulse shows from k = 1 on.
    let u = RtController::new(&g.controller).run(&Stimulus::Impulse.samples(ny, 2));
    assert!(
        u[..nu].iter().all(|&v| v == 0.0),
        "{name}: u[0] = {:?}",
        &u[..nu]
    );
    assert!(u[nu..].iter().any(|&v| v != 0.0), "{name}: u[1] = 0");

    let frequencies: Vec<(usize, f64)> = CHECK_FREQUENCIES_HZ
        .iter()
        .map(|f| {
            let m = (f * PERIOD as f64 / fs).round().max(1.0) as usize;
            (m, m as f64 * fs / PERIOD as f64)
        })
        .collect();
    let measured = measured_response(&g, &frequencies);
    let mut worst = 0.0f64;
    for (k, &(_, f)) in measured.iter().zip(&frequencies) {
        let want = g.controller.response(f).expect("response");
        let err = (k - &want).norm() / want.norm();
        // Entry by entry too (the cross-couplings of triple_xp_robust are down to 1e-3 |K|),
        // each relative to itself, to 1e-8: measured worst 4.9e-12 on triple_xp_robust,
        // 1.9e-9 on quad_xp_robust (at 128 Hz, an entry of 7e-3 |K|), whose whole-matrix
        // error is 2.6e-11 against 7e-14 for the triples; its closed loop decays more
        // slowly (max |z| 0.9999892 against 0.9999857), which a simulated response
        // resolves less well.
        let entry = k
            .iter()
            .zip(want.iter())
            .map(|(a, b)| (a - b).norm() / b.norm())
            .fold(0.0, f64::max);
        let smallest = want.iter().map(|b| b.norm()).fold(f64::INFINITY, f64::min) / want.norm();
        println!(
            "{name}: model vs Controller::response at {f} Hz: |K| = {:.3e}, relative error \
             {err:.2e} (worst entry {entry:.2e}; smallest entry {smallest:.1e} |K|)",
            want.norm()
        );
        assert!(err < 1e-9, "{name} at {f} Hz: {err:e}");
        worst = worst.max(err).max(entry);
    }
    assert!(worst < 1e-8, "{name}: {worst:e}");
    worst
}

#[test]
fn model_matches_the_assembled_frequency_response() {
    let names = common::shipped();
    std::thread::scope(|s| {
        let handles: Vec<_> = names
            .iter()
            .map(|n| s.spawn(move || check_model_response(n)))
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    });
}

/// `(s, e)` with `s = fl(a + b)` and `a + b = s + e` exactly (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

#[test]
fn biquad_constants_round_once() {
    // `Biquad::from_sos`'s claim: where D₁ = (1 + a1) + a2 or N₁ = (1 + b1) + b2 is small
    // (a root near z = 1, where the digits matter), both of its sums are exact, so
    // a12 = −D₁ and c2 = N₁ − D₁ are rounded once; RCG's left-to-right c2 is not.
    let exact = |x: f64, y: f64| two_sum(x, y).1 == 0.0;
    let (mut sections, mut near_one, mut rcg_differs) = (0, 0, 0);
    for name in common::shipped() {
        let g = common::generate(&name);
        let layout = modalgen::simulate::Layout::new(&g.controller);
        for bank in &layout.banks {
            for s in &bank.sos {
                for (c1, c2) in [(s.a1, s.a2), (s.b1, s.b2)] {
                    if ((1.0 + c1) + c2).abs() < 1e-3 {
                        near_one += 1;
                        assert!(
                            exact(1.0, c1) && exact(1.0 + c1, c2),
                            "{}: {s:?}",
                            bank.name
                        );
                    }
                }
                let q = Biquad::from_sos(s);
                assert_eq!(q.a11.to_bits(), (-s.a1 - 1.0).to_bits(), "a11 is RCG's");
                assert_eq!(q.c1.to_bits(), (s.b1 - s.a1).to_bits(), "c1 is RCG's");
                let rcg = s.b2 - s.a2 + s.b1 - s.a1;
                rcg_differs += usize::from(rcg.to_bits() != q.c2.to_bits());
                sections += 1;
            }
        }
    }
    assert!(
        near_one > sections,
        "most sections have poles and zeros near z = 1"
    );
    println!(
        "{sections} emitted sections, {near_one} near-z=1 numerators/denominators summed \
         exactly; RCG's left-to-right c2 differs in {rcg_differs} sections"
    );
}
