//! report.md's verdict, the failed requirements on stderr, `--strict`, and the plausibility
//! warnings (masses typed in grams).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn modalgen(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

/// triple_x with every mass × 1000 (typed in grams): the same modes (an x pendulum's
/// frequencies depend on mass ratios and lengths only), 1000× less loop gain.
fn grams_design(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(common::design_path("triple_x")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for s in v["plant"]["pendulum"]["stages"].as_array_mut().unwrap() {
        let m = s["mass_kg"].as_f64().unwrap();
        s["mass_kg"] = serde_json::Value::from(1000.0 * m);
    }
    v["name"] = "grams".into();
    let path = dir.join("grams.json");
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

#[test]
fn a_slow_design_is_written_with_its_failures_on_stderr_and_refused_with_strict() {
    let dir = scratch("verdict-grams");
    let design = grams_design(&dir);
    let out = dir.join("out");
    let args = [
        design.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--skip-step-check",
    ];
    let o = modalgen(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    println!("{stderr}");
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("requirement not met: settling within 10 s: too slow"),
        "{stderr}"
    );
    // Engaged after 10 s with the outputs off, it does not settle within 10 s either.
    assert!(
        stderr.contains("requirement not met: engage, saturation and trip: settles"),
        "{stderr}"
    );
    assert!(
        stderr.contains("requirement not met: fixed-point step check"),
        "{stderr}"
    );
    assert!(
        stderr.contains("plant.pendulum.stages[0].mass_kg = 3000 kg is outside the usual range"),
        "{stderr}"
    );
    let report = std::fs::read_to_string(out.join("grams/report.md")).unwrap();
    let verdict = report
        .find("## Verdict: **requirements not met**")
        .expect("verdict");
    let description = report.find("## The design").expect("the design section");
    assert!(verdict < description, "the verdict comes first");
    assert!(
        report.contains("| settling within 10 s | **NOT MET** |"),
        "{report}"
    );
    // --strict: an error, nothing written.
    let strict_out = dir.join("strict");
    let o = modalgen(&[
        design.to_str().unwrap(),
        "--out",
        strict_out.to_str().unwrap(),
        "--skip-step-check",
        "--strict",
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--strict: 3 requirement(s) not met"),
        "{stderr}"
    );
    assert!(!strict_out.exists());
}

/// Every shipped design meets every requirement: report.md's verdict, or in a file of
/// several families each family's verdict (one per family, none failed).
#[test]
fn every_shipped_design_meets_every_requirement() {
    for name in common::shipped_files() {
        let report = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("generated/{name}/report.md")),
        )
        .unwrap();
        let file = common::shipped_file(&name);
        let (heading, count) = if file.several {
            ("### Verdict: every requirement met", file.designs.len())
        } else {
            ("## Verdict: every requirement met", 1)
        };
        assert_eq!(
            report.matches(heading).count(),
            count,
            "{name}: {}",
            &report[..report.len().min(2000)]
        );
        assert!(!report.contains("NOT MET"), "{name}");
        assert!(!report.contains("requirements not met"), "{name}");
    }
}

#[test]
fn plausibility_names_the_field_and_its_range() {
    let g = common::generate("triple_x");
    let frequencies: Vec<f64> = (0..g.modes.len())
        .map(|i| g.modes.frequency_hz(i))
        .collect();
    assert!(modalgen::analysis::verdict::plausibility(&g.design, &frequencies).is_empty());
    let mut d = g.design.clone();
    if let modalgen::design::PlantSpec::Pendulum(p) = &mut d.plant {
        p.stages[1].wire_length_m = 230.0; // millimetres typed as metres
    }
    let w = modalgen::analysis::verdict::plausibility(&d, &[0.001]);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].starts_with("plant.pendulum.stages[1].wire_length_m = 230 m"),
        "{}",
        w[0]
    );
    assert!(w[1].starts_with("mode 1 at 0.0010 Hz"), "{}", w[1]);
}
