//! The emitted `no_std` Rust controller, compiled and run: for every design
//! in `designs/`, `<name>.rs` is wrapped in a `#![no_std]` library
//! (`rustc --edition 2021 --crate-type lib -D warnings`, also checked by clippy and under
//! edition 2024), linked into a small std harness (`rustc --extern`), and run on 100 000
//! samples of an impulse, a step and a seeded random input; every output must be
//! bit-identical to `simulate::RtController` (which tests/emit_c.rs checks against the
//! assembled frequency response).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use modalgen::simulate::{RtController, Stimulus};

const SAMPLES: usize = 100_000;

const STIMULI: [(&str, Stimulus); 3] = [
    ("impulse", Stimulus::Impulse),
    ("step", Stimulus::Step),
    ("random", Stimulus::Random { seed: 0x5eed_1234 }),
];

fn shipped_designs() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("designs");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "json").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    names.sort();
    assert!(names.len() >= 3, "{names:?}");
    names
}

fn rustc() -> String {
    std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into())
}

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

/// The firmware's view: a `#![no_std]` crate that only declares the module, and denies what
/// a careful firmware crate would (missing docs, unsafe).
fn wrapper_source(name: &str) -> String {
    format!(
        "//! Wraps the emitted controller as a `#![no_std]` library.\n\
         #![no_std]\n\
         #![forbid(unsafe_code)]\n\
         #![deny(missing_docs)]\n\n\
         /// The emitted controller of design `{name}`.\n\
         #[path = \"{name}.rs\"]\n\
         pub mod {name};\n"
    )
}

/// A front end's binary crate that declares the module as its header says and uses the
/// float controller's `step` only.
fn front_end_source(name: &str) -> String {
    format!(
        "mod {name};\n\n\
         fn main() {{\n    \
             let mut c = {name}::Controller::new();\n    \
             let u = c.step(&[0.0; {name}::N_SENSORS]);\n    \
             assert!(u.iter().all(|x| *x == 0.0));\n\
         }}\n"
    )
}

/// The harness: `harness INPUT` reads samples × N_SENSORS native doubles, prints each
/// sample's drives as 16-digit hex bit patterns. It steps 1000 samples of junk and calls
/// `reset` first, so a reset that forgets any state shows as a mismatch; the controller
/// comes from a `const` (so `new` must be a `const fn`).
fn harness_source(name: &str) -> String {
    let (dis, eng) = (common::PHASE_DISENGAGE_AT, common::PHASE_ENGAGE_AT);
    format!(
        r#"use std::io::Write;

use ctrl::{name}::{{Controller, ACTUATORS, N_ACTUATORS, N_SENSORS, SAMPLE_RATE_HZ, SENSORS}};

const AT_REST: Controller = Controller::new();

fn main() {{
    let path = std::env::args().nth(1).expect("usage: harness INPUT");
    let bytes = std::fs::read(path).expect("read input");
    assert_eq!(SENSORS.len(), N_SENSORS);
    assert_eq!(ACTUATORS.len(), N_ACTUATORS);
    assert!(SAMPLE_RATE_HZ > 0.0);
    let mut c = AT_REST;
    for k in 0..1000u32 {{
        let mut y = [0.0; N_SENSORS];
        for (j, v) in y.iter_mut().enumerate() {{
            *v = 1.0 + f64::from(k % 7) - j as f64;
        }}
        c.step(&y);
    }}
    c.reset();
    let phases = std::env::args().nth(2).is_some_and(|a| a == "phases");
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (k, sample) in bytes.chunks_exact(8 * N_SENSORS).enumerate() {{
        let mut y = [0.0; N_SENSORS];
        for (v, b) in y.iter_mut().zip(sample.chunks_exact(8)) {{
            *v = f64::from_ne_bytes(b.try_into().unwrap());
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
                    *v *= 0.5;
                }}
            }}
            c.update(&applied);
            u
        }} else {{
            c.step(&y)
        }};
        let line: Vec<String> = u.iter().map(|v| format!("{{:016x}}", v.to_bits())).collect();
        writeln!(out, "{{}}", line.join(" ")).unwrap();
    }}
}}
"#
    )
}

fn check_design(name: &str) {
    let g = common::generate(name);
    let design_path = format!("designs/{name}.json");
    let text = modalgen::emit::rust::render_rust(&g, &design_path).unwrap();
    assert_eq!(modalgen::emit::rust::file_name(&g), format!("{name}.rs"));
    let notice = format!(
        "// Generated by modalgen {} from design {name} (its sha256: DESIGN_SHA256 below); do \
         not edit.\n// Regenerate with: modalgen {design_path}\n",
        env!("CARGO_PKG_VERSION"),
    );
    assert!(text.starts_with(&notice), "{}", &text[..300]);
    assert_eq!(text.matches(&g.design.sha256).count(), 1, "the hash once");
    assert!(!text.contains(env!("CARGO_MANIFEST_DIR")), "absolute path");
    // The crate attributes prove no_std and no unsafe; this catches what they cannot (a
    // path would need a dependency; the one inner attribute is the dead-code allowance).
    let code: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect();
    let code = code.replacen("#![allow(dead_code)]", "", 1);
    for banned in ["unsafe", "std::", "alloc", "extern crate", "#!["] {
        assert!(!code.contains(banned), "{name}.rs contains {banned:?}");
    }
    assert_eq!(
        modalgen::emit::rust::render_rust(&g, &design_path).unwrap(),
        text,
        "rendering is deterministic"
    );

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("emit_rust")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("{name}.rs")), &text).unwrap();
    std::fs::write(dir.join("lib.rs"), wrapper_source(name)).unwrap();
    std::fs::write(dir.join("harness.rs"), harness_source(name)).unwrap();

    // Edition 2024, and clippy with its default and pedantic lints as errors: metadata only.
    run(Command::new(rustc())
        .args(["--edition", "2024", "--crate-type", "lib", "-D", "warnings"])
        .args(["--crate-name", "ctrl", "--emit", "metadata", "-o"])
        .arg(dir.join("libctrl2024.rmeta"))
        .arg(dir.join("lib.rs")));
    run(Command::new("clippy-driver")
        .args(["--edition", "2021", "--crate-type", "lib", "-D", "warnings"])
        .args(["-W", "clippy::pedantic"])
        .args(["--crate-name", "ctrl", "--emit", "metadata", "-o"])
        .arg(dir.join("libctrl_clippy.rmeta"))
        .arg(dir.join("lib.rs")));

    // Without its dead-code allowance, as a public module with every warning an error: the
    // allowance hides only what a front end leaves unused, not dead private helpers.
    let strict = dir.join("strict");
    std::fs::create_dir_all(&strict).unwrap();
    assert_eq!(text.matches("#![allow(dead_code)]").count(), 1);
    std::fs::write(
        strict.join(format!("{name}.rs")),
        text.replacen("#![allow(dead_code)]", "", 1),
    )
    .unwrap();
    std::fs::write(strict.join("lib.rs"), wrapper_source(name)).unwrap();
    run(Command::new(rustc())
        .args(["--edition", "2021", "--crate-type", "lib", "-D", "warnings"])
        .args(["--crate-name", "ctrl_strict", "--emit", "metadata", "-o"])
        .arg(strict.join("libctrl_strict.rmeta"))
        .arg(strict.join("lib.rs")));

    // Used as the header says, `mod <name>;` in a binary that calls only `new` and `step`:
    // no warning (the parts a front end leaves unused are not dead-code warnings).
    std::fs::write(dir.join("front_end.rs"), front_end_source(name)).unwrap();
    run(Command::new(rustc())
        .args([
            "--edition",
            "2021",
            "-D",
            "warnings",
            "--emit",
            "metadata",
            "-o",
        ])
        .arg(dir.join("front_end.rmeta"))
        .arg(dir.join("front_end.rs")));

    // Optimised, and unoptimised with debug assertions (every index is bounds-checked:
    // a panic would fail the run).
    let mut exes = Vec::new();
    for (label, flags) in [
        ("opt", &["-C", "opt-level=3"][..]),
        (
            "debug",
            &["-C", "opt-level=0", "-C", "debug-assertions=on"][..],
        ),
    ] {
        let lib = dir.join(format!("libctrl_{label}.rlib"));
        run(Command::new(rustc())
            .args(["--edition", "2021", "--crate-type", "lib", "-D", "warnings"])
            .args(["--crate-name", "ctrl"])
            .args(flags)
            .arg("-o")
            .arg(&lib)
            .arg(dir.join("lib.rs")));
        let exe = dir.join(format!("harness_{label}"));
        run(Command::new(rustc())
            .args(["--edition", "2021", "-D", "warnings"])
            .args(flags)
            .arg("--extern")
            .arg(format!("ctrl={}", lib.display()))
            .arg("-o")
            .arg(&exe)
            .arg(dir.join("harness.rs")));
        exes.push(exe);
    }

    let (ny, nu) = (g.controller.sensor_count, g.controller.actuator_count);
    for (label, stimulus) in STIMULI {
        let y = stimulus.samples(ny, SAMPLES);
        let input = dir.join(format!("{label}.bin"));
        let bytes: Vec<u8> = y.iter().flat_map(|x| x.to_ne_bytes()).collect();
        std::fs::write(&input, bytes).unwrap();
        let want: Vec<u64> = RtController::new(&g.controller)
            .run(&y)
            .iter()
            .map(|x| x.to_bits())
            .collect();
        let want_phases = common::phases_float(&g, &y);
        for (exe, phases) in exes.iter().flat_map(|e| [(e, false), (e, true)]) {
            let mut cmd = Command::new(exe);
            cmd.arg(&input);
            if phases {
                cmd.arg("phases");
            }
            let want = if phases { &want_phases } else { &want };
            let got: Vec<u64> = run(&mut cmd)
                .split_ascii_whitespace()
                .map(|w| u64::from_str_radix(w, 16).unwrap())
                .collect();
            assert_eq!(got.len(), want.len(), "{name} {label}: output length");
            if let Some(i) = got.iter().zip(want.iter()).position(|(a, b)| a != b) {
                panic!(
                    "{name} {label} ({}, phases {phases}): sample {}, actuator {}: Rust {:e}, \
                     model {:e}",
                    exe.display(),
                    i / nu,
                    i % nu,
                    f64::from_bits(got[i]),
                    f64::from_bits(want[i])
                );
            }
        }
        println!(
            "{name}: no_std Rust (opt-level 3 and 0) = model, bit for bit, {SAMPLES} samples \
             of {label}"
        );
    }
}

#[test]
fn emitted_rust_is_bit_identical_to_the_model_on_every_design() {
    let names = shipped_designs();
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
fn module_names_the_channels_and_counts() {
    let g = common::generate("triple_xp");
    let text = modalgen::emit::rust::render_rust(&g, "examples/designs/triple_xp.json").unwrap();
    for line in [
        "pub const N_SENSORS: usize = 2;",
        "pub const N_ACTUATORS: usize = 2;",
        "pub const N_MODES: usize = 6;",
        "pub const SAMPLE_RATE_HZ: f64 = 1.6384e4;",
        "pub const SENSORS: [&str; N_SENSORS] = [\"M1_X\", \"M1_P\"];",
        "pub const ACTUATOR_M1_P: usize = 1;",
        "pub const fn new() -> Self {",
        "pub fn step(&mut self, y: &[f64; N_SENSORS]) -> [f64; N_ACTUATORS] {",
        "pub fn reset(&mut self) {",
    ] {
        assert!(text.contains(line), "missing {line:?}");
    }
}

#[test]
fn non_finite_coefficients_are_refused() {
    let mut g = common::generate("triple_x");
    g.controller.drive[(0, 1)] = f64::INFINITY;
    let e = modalgen::emit::rust::render_rust(&g, "designs/triple_x.json").unwrap_err();
    assert!(
        e.to_string()
            .contains("triple_x.rs: a drive-matrix entry of M1_X is not a finite number"),
        "{e}"
    );
}
