//! Invalid design files and the exact errors they must give, and a no-panic sweep.
//!
//! Corpus: `tests/data/invalid/NN_short_name.json` beside `NN_short_name.expected`, which
//! holds the exact `DesignError` Display text (one line; a trailing newline is ignored).
//! Paths are relative: cargo runs integration tests from the crate root, so errors name
//! the files as `tests/data/invalid/NN_short_name.json`. To add a case, add both files.

use std::path::{Path, PathBuf};

use modalgen::design::{self, DesignErrorKind};

const CORPUS: &str = "tests/data/invalid";

fn corpus_files(extension: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(CORPUS)
        .unwrap_or_else(|e| panic!("cannot list {CORPUS}: {e}"))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == extension))
        .collect();
    files.sort();
    files
}

#[test]
fn every_invalid_design_fails_with_its_expected_message() {
    let cases = corpus_files("json");
    assert!(cases.len() >= 20, "only {} cases in {CORPUS}", cases.len());
    let mut failures = Vec::new();
    for json in &cases {
        let expected_path = json.with_extension("expected");
        let expected = match std::fs::read_to_string(&expected_path) {
            Ok(text) => text.strip_suffix('\n').unwrap_or(&text).to_string(),
            Err(e) => {
                failures.push(format!("{}: cannot read: {e}", expected_path.display()));
                continue;
            }
        };
        match design::load_file(json) {
            Ok(_) => failures.push(format!("{}: loaded without error", json.display())),
            Err(e) if e.to_string() != expected => failures.push(format!(
                "{}:\n  expected: {expected}\n  found:    {e}",
                json.display()
            )),
            Err(e) => {
                // The structured parts agree with the text.
                assert!(e.file == json.display().to_string(), "{e:?}");
                if matches!(e.kind, DesignErrorKind::Syntax | DesignErrorKind::Encoding) {
                    assert!(e.line.is_some() && e.column.is_some(), "{e:?}");
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn every_expected_file_has_a_design() {
    for expected in corpus_files("expected") {
        let json = expected.with_extension("json");
        assert!(
            json.exists(),
            "{} has no {}",
            expected.display(),
            json.display()
        );
    }
}

#[test]
fn error_parts_are_structured() {
    let e =
        design::load(Path::new("tests/data/invalid/30_pole_q_negative.json")).expect_err("invalid");
    assert_eq!(e.file, "tests/data/invalid/30_pole_q_negative.json");
    assert_eq!(e.kind, DesignErrorKind::Value);
    assert_eq!(e.path, "control.modes[1].pole_q");
    assert_eq!(e.message, "must be > 0, found -0.3");
    assert_eq!((e.line, e.column), (None, None));

    let e = design::load(Path::new("tests/data/invalid/01_syntax_missing_comma.json"))
        .expect_err("invalid");
    assert_eq!(e.kind, DesignErrorKind::Syntax);
    assert_eq!((e.line, e.column), (Some(5), Some(3)));
    assert_eq!(e.message, "expected `,` or `}`");
}

/// A valid design exercising every part of the schema (pendulum, noise, classic, output).
const VALID: &str = r#"{
  "name": "double_xp",
  "description": "two-stage pendulum, longitudinal + pitch",
  "sample_rate_hz": 16384,
  "plant": {
    "modal_damping_ratio": 0.001,
    "pendulum": {
      "dofs": "x_pitch", "gravity_m_s2": 9.81, "suspension_break_off_m": 0.0,
      "stages": [
        { "name": "M1", "mass_kg": 3.0, "pitch_inertia_kg_m2": 0.0045, "wire_length_m": 0.2,
          "break_off_above_m": 0.004, "break_off_below_m": 0.004, "wire_half_separation_m": 0.0,
          "wire_count": 2, "wire_radius_m": 1.5e-4, "wire_youngs_modulus_pa": 2.2e11,
          "wire_splay_cosine": 1.0 },
        { "name": "M2", "mass_kg": 2.9, "pitch_inertia_kg_m2": 0.004, "wire_length_m": 0.3,
          "break_off_above_m": 0.004, "wire_half_separation_m": 0.01, "wire_count": 4,
          "wire_radius_m": 1e-4, "wire_youngs_modulus_pa": 2.2e11, "wire_splay_cosine": 1.0 }
      ]
    }
  },
  "sensors": [ { "name": "M1_X", "coordinate": "M1.x" }, { "name": "M1_P", "coordinate": "M1.pitch" } ],
  "actuators": [ { "name": "M1_X", "coordinate": "M1.x" }, { "name": "M1_P", "coordinate": "M1.pitch" } ],
  "target": "M2.x",
  "control": { "force_map": "transpose",
    "modes": [ { "gain": 0.5 }, { "gain": 0.5, "pole_ratio": 2.0 }, { "gain": 1.0 }, { "gain": 1.0, "pole_q": 0.8 } ] },
  "estimator": { "state_weight": [1, 1, 2, 2], "measurement_weight": 0.1, "measurement_ratios": [1.0, 500.0] },
  "noise": {
    "sensors": { "M1_X": { "frequency_hz": [0.1, 1, 10, 100], "asd": [1e-8, 1e-9, 1e-10, 1e-10] } },
    "ground": { "frequency_hz": [0.1, 1, 10, 100], "asd": [1e-7, 1e-9, 2e-13, 1e-15] }
  },
  "classic": [ { "sensor": "M1_X", "actuator": "M1_X", "design": "zpk([0],[3+i*3;3-i*3],-1,\"n\")" } ],
  "output": { "module_prefix": "SUS_DOUBLE", "sections_per_bank": 10,
              "fixed_point": { "coefficient_bits": 32, "step_tolerance": 1e-3 } }
}
"#;

/// Parse `text`, reporting a panic as a test failure that shows the input.
fn parse_without_panic(text: &str, what: &str) -> bool {
    let outcome = std::panic::catch_unwind(|| design::parse(text, "fuzz.json").is_ok());
    match outcome {
        Ok(is_ok) => is_ok,
        Err(_) => panic!("parse panicked on {what}:\n{text}"),
    }
}

#[test]
fn valid_design_parses() {
    if let Err(e) = design::parse(VALID, "valid.json") {
        panic!("the sweep's base design must be valid: {e}");
    }
}

#[test]
fn truncated_designs_never_panic() {
    let mut accepted = 0;
    for end in 0..VALID.trim_end().len() {
        if let Some(prefix) = VALID.get(..end)
            && parse_without_panic(prefix, &format!("the first {end} bytes"))
        {
            accepted += 1;
        }
    }
    // A JSON object is incomplete until its closing brace.
    assert_eq!(accepted, 0);
}

#[test]
fn mutated_designs_never_panic() {
    // Bytes that change JSON structure, numbers, names and references.
    let replacements: &[u8] = b"{}[],:\"0-9e.x_ \\\n";
    let bytes = VALID.as_bytes();
    let mut tried = 0usize;
    for position in 0..bytes.len() {
        for &b in replacements {
            let mut mutated = bytes.to_vec();
            mutated[position] = b;
            let text = String::from_utf8_lossy(&mutated);
            parse_without_panic(
                &text,
                &format!("byte {position} replaced by {:?}", b as char),
            );
            tried += 1;
        }
        let mut deleted = bytes.to_vec();
        deleted.remove(position);
        parse_without_panic(
            &String::from_utf8_lossy(&deleted),
            &format!("byte {position} deleted"),
        );
        let mut doubled = bytes.to_vec();
        doubled.insert(position, bytes[position]);
        parse_without_panic(
            &String::from_utf8_lossy(&doubled),
            &format!("byte {position} doubled"),
        );
        tried += 2;
    }
    assert!(tried > 10_000);
}

#[test]
fn hostile_values_never_panic() {
    let edits: &[(&str, &str)] = &[
        (
            "\"wire_count\": 2,",
            "\"wire_count\": 18446744073709551616,",
        ),
        ("\"wire_count\": 2,", "\"wire_count\": -1,"),
        (
            "\"sections_per_bank\": 10",
            "\"sections_per_bank\": 18446744073709551615",
        ),
        (
            "\"coefficient_bits\": 32",
            "\"coefficient_bits\": 4294967328",
        ),
        ("\"gravity_m_s2\": 9.81", "\"gravity_m_s2\": -0.0"),
        (
            "\"state_weight\": [1, 1, 2, 2]",
            "\"state_weight\": [[1], 1, 2, 2]",
        ),
        ("\"state_weight\": [1, 1, 2, 2]", "\"state_weight\": []"),
        ("\"name\": \"M1_X\"", "\"name\": \"\""),
        ("\"name\": \"M1_X\"", "\"name\": \"\\u0000\""),
        ("\"name\": \"M1_X\"", "\"name\": \"M1\\u00e9\""),
        ("\"design\": \"zpk(", "\"design\": \"\\u00e9zpk("),
        ("\"target\": \"M2.x\"", "\"target\": \"\""),
        ("\"M1_X\": {", "\"\": {"),
        ("\"classic\": [", "\"classic\": [[], "),
        ("\"stages\": [", "\"stages\": [{}, "),
        (
            "\"plant\": {",
            "\"plant\": { \"matrices\": { \"coordinates\": [], \"mass\": [], \"stiffness\": [], \"ground_input\": [] },",
        ),
    ];
    // Each of these is invalid; none may panic.
    for (from, to) in edits {
        assert!(VALID.contains(from), "edit base not found: {from}");
        let text = VALID.replacen(from, to, 1);
        assert!(
            !parse_without_panic(&text, &format!("{from} → {to}")),
            "accepted {to}"
        );
    }
    // Extreme magnitudes are outside the documented ranges (`modalgen::limits`).
    let subnormal = VALID.replacen("\"mass_kg\": 3.0", "\"mass_kg\": 1e-320", 1);
    assert!(!parse_without_panic(&subnormal, "a subnormal mass"));
    let huge = VALID.replacen("\"mass_kg\": 3.0", "\"mass_kg\": 1.7976931348623157e308", 1);
    assert!(!parse_without_panic(&huge, "the largest finite mass"));
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    for text in [
        "",
        " ",
        "null",
        "{}",
        "[]",
        "\"x\"",
        "1e999",
        "{\"name\":",
        deep.as_str(),
    ] {
        assert!(!parse_without_panic(text, "a hostile document"));
    }
}

/// Designs that are valid field by field but cannot be built as a whole (sample rate too
/// low for the modes, an undetectable mode: checks that need the modes; the bank names'
/// length and uniqueness are checked at load, cases 114 and 115 of the invalid corpus): the command
/// line must fail with the expected message, naming the file, and write nothing.
#[test]
fn designs_that_cannot_be_built_fail_with_their_expected_message() {
    let dir = "tests/data/invalid_pipeline";
    let mut cases: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    cases.sort();
    assert!(cases.len() >= 3);
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("invalid_pipeline_out");
    for json in &cases {
        assert!(
            design::load(json).is_ok(),
            "{} must pass validation",
            json.display()
        );
        let expected = std::fs::read_to_string(json.with_extension("expected")).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_modalgen"))
            .arg(json)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{}", json.display());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            stderr.trim_end(),
            format!("error: {}", expected.trim_end()),
            "{}",
            json.display()
        );
    }
    assert!(
        !out_dir.exists(),
        "nothing may be written for a design that fails"
    );
}
