//! The fixed-point realisation (`modalgen::fixed`, issue 4): the step check of every bank
//! on triple_xp, direct form against the offset biquad form, saturation, the closed-loop
//! check of the whole controller, and the table of step errors for 16, 24 and 32 bits.

mod common;

use modalgen::fixed::{self, FixedBank, FixedConfig, Form};
use modalgen::sos::Cascade;
use rayon::prelude::*;

fn config(name: &str) -> (modalgen::Generated, FixedConfig) {
    let g = common::generate(name);
    let cfg = FixedConfig::from_design(&g.design);
    (g, cfg)
}

#[test]
fn triple_xp_32_bit_offset_form_passes_the_step_check_on_every_bank() {
    let (g, cfg) = config("triple_xp");
    assert_eq!(cfg.coefficient_bits, 32);
    assert_eq!(cfg.form, Form::OffsetBiquad);
    let t0 = std::time::Instant::now();
    let report = fixed::step_check(&g, &cfg).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "triple_xp step check (32 bits, offset biquad): {:?}",
        t0.elapsed()
    );
    // Every bank of the real-time controller (the classic baseline runs in foton, not here).
    let rt_banks = g
        .controller
        .banks
        .iter()
        .filter(|b| b.role != modalgen::banks::Role::Classic)
        .count();
    assert_eq!(report.banks.len(), rt_banks);
    for b in &report.banks {
        assert!(b.settled, "{}: run shorter than 5 time constants", b.name);
        assert_eq!(b.saturations, 0, "{}", b.name);
        assert!(b.max_error < 1e-6, "{}: {:e}", b.name, b.max_error);
    }
    let worst = report.worst().unwrap();
    println!(
        "worst bank {}: max error {:.2e}, final error {:.2e} over {} samples",
        worst.name, worst.max_error, worst.final_error, worst.samples
    );
}

/// The step check's figures are bounds (`fixed::bank_step`: the quantisation response
/// simulated as a difference plus the rigorous rounding bound), so on every bank of every
/// shipped design (the emitted form, 32 bits) they must lie at or above what the integers
/// themselves produce (`fixed::bank_step_simulated`, i128 arithmetic against the f64
/// biquad form), and close to it: measured 1.0–2.99× on triple_x and triple_xp_robust,
/// 34.6× at worst on quad_xp_robust (SUS_QUAD_EST_MODE5_TOP_X, whose rounding paths pass
/// poles within 2e-6 of z = 1). Direct form II (triple_x) too, where the quantisation
/// dominates and the two agree to a few digits.
#[test]
fn bank_bounds_hold_against_the_integer_simulation_and_are_tight() {
    let mut worst = (0.0f64, String::new());
    for name in common::shipped() {
        let (g, cfg) = config(&name);
        let forms: &[Form] = if name == "triple_x" {
            &[Form::OffsetBiquad, Form::Direct]
        } else {
            &[Form::OffsetBiquad]
        };
        for &form in forms {
            let cfg = cfg.with(cfg.coefficient_bits, form);
            let layout = modalgen::simulate::Layout::new(&g.controller);
            let banks = fixed::fixed_banks(&g, &cfg);
            let rows: Vec<(f64, String)> = layout
                .banks
                .par_iter()
                .zip(&banks)
                .map(|(b, fb)| {
                    let c = Cascade {
                        gain: b.gain,
                        sections: b.sos.clone(),
                    };
                    let step = cfg.step_fraction * fb.input_full_scale;
                    let bound = fixed::bank_step(fb, &c, b.role, step);
                    let sim = fixed::bank_step_simulated(fb, &c, b.role, step);
                    let what = format!("{name} {form:?} {}", b.name);
                    assert_eq!((bound.saturations, sim.saturations), (0, 0), "{what}");
                    assert_eq!(bound.samples, sim.samples, "{what}");
                    assert!(
                        bound.max_error >= sim.max_error && bound.final_error >= sim.final_error,
                        "{what}: bound {bound:?} below the simulation {sim:?}"
                    );
                    // A bank that outputs nothing (an uncontrolled mode's gain-0 filter)
                    // has no error to be tight against.
                    let ratio = if sim.max_error > 0.0 {
                        bound.max_error / sim.max_error
                    } else {
                        assert_eq!(b.gain, 0.0, "{what}: no simulated error");
                        0.0
                    };
                    (ratio, what)
                })
                .collect();
            for r in rows {
                if r.0 > worst.0 {
                    worst = r;
                }
            }
        }
    }
    println!(
        "worst bound / simulated step error: {:.2} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 < 50.0, "{worst:?}");
}

#[test]
fn direct_form_fails_where_the_offset_form_passes_at_32_bits() {
    let (g, cfg) = config("triple_xp");
    let direct = fixed::step_report(&g, &cfg.with(32, Form::Direct));
    let offset = fixed::step_report(&g, &cfg.with(32, Form::OffsetBiquad));
    let (d, o) = (direct.worst().unwrap(), offset.worst().unwrap());
    let message = format!(
        "triple_xp, 32-bit coefficients, step tolerance {:e}: direct form II fails {} of {} \
         banks (worst {} with max error {:.2e}); the offset biquad form passes all (worst {} \
         with {:.2e})",
        cfg.step_tolerance,
        direct.failures().len(),
        direct.banks.len(),
        d.name,
        d.max_error,
        o.name,
        o.max_error
    );
    println!("{message}");
    assert!(!direct.failures().is_empty(), "{message}");
    assert!(offset.failures().is_empty(), "{message}");
    let e = fixed::step_check(&g, &cfg.with(32, Form::Direct)).expect_err("direct form must fail");
    let text = e.to_string();
    assert!(
        text.contains(&d.name) && text.contains("coefficient_bits"),
        "{text}"
    );
}

#[test]
fn input_beyond_full_scale_saturates_and_recovers() {
    let (g, cfg) = config("triple_xp");
    let bank = &g.controller.banks[0];
    assert!(bank.name.ends_with("EST_MODE1_M1_X"), "{}", bank.name);
    let fs = cfg.sensor_full_scale[0];
    let fb = FixedBank::new(&bank.name, &bank.cascade, fs, 32, Form::OffsetBiquad);
    let n = 40_000;
    let over = 2000;
    let run = |level: f64| {
        let mut st = fb.new_state();
        let mut sat = 0u64;
        let out: Vec<i32> = (0..n)
            .map(|k| {
                let x = if k < over { level } else { 0.25 * fs };
                fb.step(&mut st, fb.input_counts(x), &mut sat)
            })
            .collect();
        (out, sat)
    };
    // 1.9 × full scale still fits an i32 input (full scale is at most 2^30 counts).
    let (beyond, sat_beyond) = run(1.9 * fs);
    let (at_fs, sat_fs) = run(fs);
    assert_eq!(
        sat_beyond, over as u64,
        "one saturation per clipped input sample"
    );
    assert_eq!(sat_fs, 0);
    assert_eq!(
        beyond, at_fs,
        "clipped to full scale, then identical: no wrap, recovered"
    );
    // And that is the f64 response to the clipped input (no wrap-around anywhere).
    let x: Vec<f64> = (0..n)
        .map(|k| if k < over { fs } else { 0.25 * fs })
        .map(|v| f64::from(fb.input_counts(v)) * 2f64.powi(fb.input_exp))
        .collect();
    let reference = Cascade::filter(&bank.cascade, &x);
    let peak = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = beyond
        .iter()
        .zip(&reference)
        .map(|(&y, r)| (fb.output_value(y) - r).abs())
        .fold(0.0f64, f64::max);
    println!(
        "saturation: {over} samples at 1.9 × full scale clipped ({sat_beyond} saturations), \
         response equals the full-scale one; error vs f64 {:.2e} of peak",
        err / peak
    );
    assert!(err < 1e-6 * peak, "{err} vs peak {peak}");
    // The whole controller: a sensor beyond full scale is clamped and counted.
    let fc = fixed::FixedController::new(&g, &cfg);
    let mut st = fc.new_state();
    let mut u = vec![0i32; fc.actuator_count];
    fc.step_into(&mut st, &[i32::MAX, i32::MIN], &mut u);
    assert_eq!(st.saturations, 2);
    let mut clean = fc.new_state();
    let limits = [fc.sensor_limit[0], -fc.sensor_limit[1]];
    let mut u2 = vec![0i32; fc.actuator_count];
    fc.step_into(&mut clean, &limits, &mut u2);
    for _ in 0..1000 {
        fc.step_into(&mut st, &[1000, -1000], &mut u);
        fc.step_into(&mut clean, &[1000, -1000], &mut u2);
    }
    assert_eq!(
        (st.eta.clone(), st.sections.clone()),
        (clean.eta, clean.sections)
    );
    assert_eq!(u, u2);
}

#[test]
fn whole_controller_in_closed_loop_matches_f64() {
    // triple_xp and triple_x (quad_xp's 8-mode loop takes longer: covered by the same code).
    for name in ["triple_xp", "triple_x"] {
        let (g, cfg) = config(name);
        let t0 = std::time::Instant::now();
        let pairs = fixed::controller_step(&g, &cfg);
        println!("{name}: closed-loop step check {:?}", t0.elapsed());
        assert_eq!(
            pairs.len(),
            g.design.sensors.len() * g.design.actuators.len()
        );
        for p in &pairs {
            println!(
                "{name} {} -> {}: step {:.3e}, max error {:.2e}, final error {:.2e}, peak \
                 {:.3e}, {} samples, {} saturations",
                p.sensor,
                p.actuator,
                p.step,
                p.max_error,
                p.final_error,
                p.peak,
                p.samples,
                p.saturations
            );
            assert_eq!(p.saturations, 0);
            assert!(p.max_error < 1e-4 && p.final_error < 1e-4, "{p:?}");
        }
    }
}

#[test]
fn table_of_step_errors_triple_xp() {
    let (g, base) = config("triple_xp");
    let bits = [16, 24, 32];
    let mut reports = Vec::new();
    for b in bits {
        for form in [Form::Direct, Form::OffsetBiquad] {
            reports.push(fixed::step_report(&g, &base.with(b, form)));
        }
    }
    println!("Step error max|y_fixed − y_f64|/max|y_f64|, triple_xp, step of half full scale:");
    println!();
    println!(
        "| bank | samples | DF-II 16 | offset 16 | DF-II 24 | offset 24 | DF-II 32 | offset 32 |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (k, b) in reports[0].banks.iter().enumerate() {
        let cells: Vec<String> = reports
            .iter()
            .map(|r| {
                let s = &r.banks[k];
                let flag = if s.saturations > 0 { " (sat)" } else { "" };
                format!("{:.1e}{flag}", s.max_error)
            })
            .collect();
        println!("| {} | {} | {} |", b.name, b.samples, cells.join(" | "));
    }
    let fails: Vec<String> = reports
        .iter()
        .map(|r| format!("{}/{}", r.failures().len(), r.banks.len()))
        .collect();
    println!("| banks failing 1e-3 | | {} |", fails.join(" | "));
    // The claims of README.md ("Fixed point"), checked on the measurements themselves:
    let at = |bits: u32, form: Form| {
        reports
            .iter()
            .find(|r| r.coefficient_bits == bits && r.form == form)
            .unwrap()
    };
    let worst = |r: &fixed::StepReport| r.worst().unwrap().max_error;
    // 1. The offset form passes every bank at every word length, and its error is the
    //    coefficient quantisation: 8 more bits shrink the worst error bound by ~2^8 from 16
    //    to 24 bits; at 32 bits it is far below the tolerance (< 1e-6: measured 3.4e-7, the
    //    rounding bound of SUS_TRIPLE_EST_MODE6_M1_X, whose integer simulation gives 3.9e-8).
    for b in bits {
        let r = at(b, Form::OffsetBiquad);
        assert!(
            r.failures().is_empty(),
            "offset form at {b} bits: {:?}",
            r.failures()
        );
    }
    let gain = worst(at(16, Form::OffsetBiquad)) / worst(at(24, Form::OffsetBiquad));
    println!("offset form, worst bound 16 bits / 24 bits: {gain:.0}");
    assert!((50.0..2000.0).contains(&gain), "16 → 24 bits: {gain}");
    assert!(worst(at(32, Form::OffsetBiquad)) < 1e-6);
    // 2. Direct form II at 32 bits fails exactly the banks with sub-Hz poles (slowest time
    //    constant above 10^4 samples, 0.6 s: every estimator bank) and passes the modal
    //    controllers (poles at twice the mode frequencies).
    let direct32 = at(32, Form::Direct);
    for s in &direct32.banks {
        let b = g
            .controller
            .banks
            .iter()
            .find(|b| b.name == s.name)
            .unwrap();
        let slow = fixed::slowest_time_constant(&b.cascade.sections) > 1e4;
        assert_eq!(
            !s.passes(base.step_tolerance),
            slow,
            "{}: max error {:e}",
            s.name,
            s.max_error
        );
    }
    // 3. At 24 bits direct form fails all but at most one bank, at 16 bits every bank, and
    //    every estimator bank saturates (its quantised poles are unstable or so misplaced
    //    that the ℓ1 headroom of the true filter is exceeded).
    assert!(at(24, Form::Direct).failures().len() + 1 >= at(24, Form::Direct).banks.len());
    let direct16 = at(16, Form::Direct);
    assert_eq!(direct16.failures().len(), direct16.banks.len());
    for s in &direct16.banks {
        if s.role != modalgen::banks::Role::ModalController {
            assert!(s.saturations > 0, "{}", s.name);
        }
    }
}

#[test]
fn assess_is_independent_of_the_thread_count_and_fails_with_a_tight_tolerance() {
    let (g, cfg) = config("triple_x");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| fixed::assess(&g, &cfg).unwrap());
    let many = fixed::assess(&g, &cfg).unwrap();
    assert_eq!(one.banks, many.banks);
    assert_eq!(one.direct, many.direct);
    assert_eq!(one.pairs, many.pairs);
    assert_eq!(one.controller, many.controller);
    many.check().unwrap_or_else(|e| panic!("{e}"));
    // 16 bits against 1e-5: the worst bank is named first, with its measured errors.
    let tight = FixedConfig {
        step_tolerance: 1e-5,
        ..cfg.with(16, Form::OffsetBiquad)
    };
    let report = fixed::assess(&g, &tight).unwrap();
    let worst = report.banks.worst().unwrap();
    assert!(worst.max_error > 1e-5, "{worst:?}");
    let text = report.check().expect_err("16 bits miss 1e-5").to_string();
    let first = text.split(": ").nth(2).unwrap_or_default();
    assert!(
        first.starts_with(&format!(
            "{} (max error {:.3e}",
            worst.name, worst.max_error
        )),
        "{text}"
    );
}

mod bit_exact {
    //! The emitted fixed-point code (`<name>_step_fixed` in C, `ControllerFixed` in Rust),
    //! compiled and run on 100 000 samples of an impulse, a step and a seeded random input
    //! (in counts: half the sensor's full scale, random in ±full scale), against
    //! `fixed::FixedController`: every output count identical.

    use std::path::PathBuf;
    use std::process::Command;

    use modalgen::fixed::{FixedConfig, FixedController};
    use modalgen::simulate::Stimulus;

    const SAMPLES: usize = 100_000;

    fn run(cmd: &mut Command) -> String {
        let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
        assert!(
            out.status.success(),
            "{cmd:?} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    }

    /// `harness INPUT [phases]`: with a second argument, the two-phase schedule of
    /// `common::phases_fixed` instead of `step`.
    fn c_harness(name: &str) -> String {
        let upper = name.to_uppercase();
        let (dis, eng) = (
            super::common::PHASE_DISENGAGE_AT,
            super::common::PHASE_ENGAGE_AT,
        );
        format!(
            r#"#include <stdint.h>
#include <stdio.h>
#include "{name}.h"

int main(int argc, char **argv)
{{
    {name}_fixed_state s;
    int32_t y[{upper}_N_SENSORS];
    int32_t u[{upper}_N_ACTUATORS];
    FILE *in;
    unsigned int k, j;
    if (argc < 2 || argc > 3 || (in = fopen(argv[1], "rb")) == NULL) {{
        return 2;
    }}
    {name}_init_fixed(&s);
    for (k = 0u; k < 1000u; k++) {{
        for (j = 0u; j < {upper}_N_SENSORS; j++) {{
            y[j] = (int32_t)(k * 7919u + j) - 4000;
        }}
        {name}_step_fixed(&s, y, u);
    }}
    {name}_init_fixed(&s);
    k = 0u;
    while (fread(y, sizeof y[0], {upper}_N_SENSORS, in) == {upper}_N_SENSORS) {{
        if (argc == 3) {{
            int32_t applied[{upper}_N_ACTUATORS];
            if (k == {dis}u) {{
                {name}_disengage_fixed(&s);
            }}
            if (k == {eng}u) {{
                {name}_engage_fixed(&s);
            }}
            {name}_output_fixed(&s, y, u);
            for (j = 0u; j < {upper}_N_ACTUATORS; j++) {{
                applied[j] = k % 3u == 0u ? u[j] / 2 : u[j];
            }}
            {name}_update_fixed(&s, applied);
        }} else {{
            {name}_step_fixed(&s, y, u);
        }}
        k++;
        for (j = 0u; j < {upper}_N_ACTUATORS; j++) {{
            printf("%ld%c", (long)u[j], j + 1u < {upper}_N_ACTUATORS ? ' ' : '\n');
        }}
    }}
    printf("saturations %llu\n", (unsigned long long)s.saturations);
    fclose(in);
    return 0;
}}
"#
        )
    }

    fn rust_harness(name: &str) -> String {
        let (dis, eng) = (
            super::common::PHASE_DISENGAGE_AT,
            super::common::PHASE_ENGAGE_AT,
        );
        format!(
            r#"#[path = "{name}.rs"]
#[allow(dead_code)]
mod ctl;
use std::io::Write;
fn main() {{
    let path = std::env::args().nth(1).expect("usage: harness INPUT");
    let bytes = std::fs::read(path).unwrap();
    let mut c = ctl::ControllerFixed::new();
    for k in 0..1000u32 {{
        let mut y = [0i32; ctl::N_SENSORS];
        for (j, v) in y.iter_mut().enumerate() {{
            *v = (k.wrapping_mul(7919) as i32) + j as i32 - 4000;
        }}
        c.step(&y);
    }}
    c.reset();
    let phases = std::env::args().nth(2).is_some();
    let out = std::io::stdout();
    let mut out = std::io::BufWriter::new(out.lock());
    for (k, chunk) in bytes.chunks_exact(4 * ctl::N_SENSORS).enumerate() {{
        let mut y = [0i32; ctl::N_SENSORS];
        for (j, v) in y.iter_mut().enumerate() {{
            *v = i32::from_ne_bytes(chunk[4 * j..4 * j + 4].try_into().unwrap());
        }}
        let u = if phases {{
            if k == {dis} {{
                c.disengage();
            }}
            if k == {eng} {{
                c.engage();
            }}
            let u = c.output(&y);
            let mut applied = u;
            if k % 3 == 0 {{
                for v in &mut applied {{
                    *v /= 2;
                }}
            }}
            c.update(&applied);
            u
        }} else {{
            c.step(&y)
        }};
        let line: Vec<String> = u.iter().map(|v| v.to_string()).collect();
        writeln!(out, "{{}}", line.join(" ")).unwrap();
    }}
    writeln!(out, "saturations {{}}", c.saturations()).unwrap();
}}
"#
        )
    }

    fn check(name: &str) {
        let g = super::common::generate(name);
        let cfg = FixedConfig::from_design(&g.design);
        let fc = FixedController::new(&g, &cfg);
        let path = format!("designs/{name}.json");
        let (header, source) = modalgen::emit::c::render_c(&g, &path).unwrap();
        let rust = modalgen::emit::rust::render_rust(&g, &path).unwrap();
        assert!(source.contains(&format!("void {name}_step_fixed(")));
        assert!(rust.contains("pub struct ControllerFixed"));
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join("fixed_point")
            .join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(format!("{name}.h")), &header).unwrap();
        std::fs::write(dir.join(format!("{name}.c")), &source).unwrap();
        std::fs::write(dir.join(format!("{name}.rs")), &rust).unwrap();
        std::fs::write(dir.join("harness.c"), c_harness(name)).unwrap();
        std::fs::write(dir.join("harness.rs"), rust_harness(name)).unwrap();
        let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
        let c_exe = dir.join("harness_c");
        run(Command::new(&cc)
            .args([
                "-std=c99",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
            ])
            .args([
                "-Wshadow",
                "-Wconversion",
                "-Wcast-qual",
                "-Wstrict-prototypes",
            ])
            .args(["-Wmissing-prototypes", "-Wundef", "-fsanitize=undefined"])
            .args(["-fno-sanitize-recover=all", "-I"])
            .arg(&dir)
            .arg(dir.join("harness.c"))
            .arg(dir.join(format!("{name}.c")))
            .arg("-o")
            .arg(&c_exe));
        let rs_exe = dir.join("harness_rs");
        let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
        run(Command::new(rustc)
            .args([
                "--edition",
                "2021",
                "-C",
                "opt-level=3",
                "-C",
                "debug-assertions=on",
            ])
            .arg("-o")
            .arg(&rs_exe)
            .arg(dir.join("harness.rs")));
        let (ny, nu) = (fc.sensor_count, fc.actuator_count);
        for (label, stim) in [
            ("impulse", Stimulus::Impulse),
            ("step", Stimulus::Step),
            ("random", Stimulus::Random { seed: 0x5eed_1234 }),
        ] {
            // Counts: half full scale for the impulse and the step, ±full scale at random.
            let scale = if label == "random" { 1.0 } else { 0.5 };
            let y: Vec<i32> = stim
                .samples(ny, SAMPLES)
                .iter()
                .enumerate()
                .map(|(k, v)| (v * scale * f64::from(fc.sensor_limit[k % ny])).round() as i32)
                .collect();
            let input = dir.join(format!("{label}.bin"));
            let bytes: Vec<u8> = y.iter().flat_map(|v| v.to_ne_bytes()).collect();
            std::fs::write(&input, bytes).unwrap();
            let mut st = fc.new_state();
            let mut u = vec![0i32; nu];
            let mut want = String::new();
            for yk in y.chunks_exact(ny) {
                fc.step_into(&mut st, yk, &mut u);
                let line: Vec<String> = u.iter().map(|v| v.to_string()).collect();
                want.push_str(&line.join(" "));
                want.push('\n');
            }
            want.push_str(&format!("saturations {}\n", st.saturations));
            let got_c = run(Command::new(&c_exe).arg(&input));
            let got_rs = run(Command::new(&rs_exe).arg(&input));
            let want_phases = super::common::phases_fixed(&fc, &y);
            let phases_c = run(Command::new(&c_exe).arg(&input).arg("phases"));
            let phases_rs = run(Command::new(&rs_exe).arg(&input).arg("phases"));
            for (lang, got, want) in [
                ("C", &got_c, &want),
                ("Rust", &got_rs, &want),
                ("C phases", &phases_c, &want_phases),
                ("Rust phases", &phases_rs, &want_phases),
            ] {
                if got != want {
                    let line = got
                        .lines()
                        .zip(want.lines())
                        .position(|(a, b)| a != b)
                        .unwrap_or(0);
                    panic!(
                        "{name} {label}: {lang} differs from the model at sample {line}: {:?} vs {:?}",
                        got.lines().nth(line),
                        want.lines().nth(line)
                    );
                }
            }
            println!(
                "{name} {label}: model, C and Rust identical over {SAMPLES} samples ({})",
                want.lines().last().unwrap()
            );
        }
    }

    #[test]
    fn emitted_fixed_point_code_is_bit_exact_on_every_shipped_design() {
        // One thread per design: each is mostly a compiler and a 100 000-sample run.
        let names = super::common::shipped();
        std::thread::scope(|scope| {
            for name in &names {
                scope.spawn(move || check(name));
            }
        });
    }
}

/// `fixed::check` (what `modalgen tune` runs on confirmed candidates) gives generation's
/// verdict: triple_xp passes; triple_xp with the knobs of a ±20 %-robust candidate that an
/// earlier `tune` returned fails in the closed-loop pairs, with the same message as
/// `assess(..).check()`. That candidate's first mode has `pole_q` 0.5: its controller's ℓ1
/// bound puts the modal force's full scale at 1.4e5 (triple_xp_robust: 552), so the
/// force's 32-bit word resolves it ~250× more coarsely.
#[test]
fn check_agrees_with_generation_and_rejects_a_coarse_force_word() {
    let (g, cfg) = config("triple_xp");
    fixed::check(&g, &cfg).unwrap_or_else(|e| panic!("{e}"));

    let text = std::fs::read_to_string(common::design_path("triple_xp")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // (A JSON string: the knob values as `tune` wrote them.)
    v["control"]["modes"] = serde_json::from_str(
        r#"[{"gain": 2.442, "pole_q": 0.5},
            {"gain": 0.006425, "pole_ratio": 1.414, "pole_q": 4.0},
            {"gain": 3.142, "pole_q": 2.828},
            {"gain": 2.498, "pole_q": 0.841},
            {"gain": 0.003548, "pole_q": 4.0},
            {"gain": 0.005271, "pole_ratio": 2.828, "pole_q": 4.0}]"#,
    )
    .unwrap();
    v["estimator"] = serde_json::json!({
        "state_weight": [1.253, 304.4, 0.3083, 11.53, 67.05, 210.8],
        "measurement_weight": 0.04,
        "measurement_ratios": [1.0, 707.1]
    });
    let d = common::parse(&v.to_string());
    let g = modalgen::generate(&d, Default::default()).unwrap();
    let cfg = FixedConfig::from_design(&g.design);
    let fc = fixed::FixedController::new(&g, &cfg);
    assert!(fc.force_full_scale[0] > 1e5, "{:?}", fc.force_full_scale);
    let quick = fixed::check(&g, &cfg).expect_err("the coarse force word fails the pairs");
    let full = fixed::assess(&g, &cfg).unwrap().check().unwrap_err();
    assert_eq!(quick.to_string(), full.to_string());
    assert!(quick.to_string().contains("M1_P → M1_X"), "{quick}");
}
