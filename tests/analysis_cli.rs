//! The `analyze`, `montecarlo` and `sweep` subcommands.

use std::process::Command;

fn run(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn analyze_montecarlo_and_sweep_print_json() {
    let a = run(&[
        "analyze",
        "examples/designs/triple_xp.json",
        "--json",
        "--montecarlo-spreads",
        "0.05",
        "--trials",
        "16",
    ]);
    assert_eq!(a["schema"], "modalgen/analysis/v1");
    assert_eq!(a["montecarlo"][0]["trials"], 16);
    assert!(a["montecarlo"][0]["wilson95"][1].is_f64());
    assert!(
        a["classic"]["settling_s"]["target"].is_f64()
            || a["classic"]["settling_s"]["target"].is_null()
    );
    let m = run(&[
        "montecarlo",
        "examples/designs/triple_xp.json",
        "--trials",
        "16",
        "--spread",
        "0",
        "--seed",
        "3",
        "--json",
    ]);
    assert_eq!(m["montecarlo"][0]["unstable"], 0);
    let s = run(&[
        "sweep",
        "designs/triple_x.json",
        "--r1",
        "0.01:0.02:2",
        "--r2",
        "1:1:1",
        "--trials",
        "0",
        "--json",
    ]);
    assert_eq!(s["points"].as_array().unwrap().len(), 2);
}

#[test]
fn montecarlo_rejects_unknown_parameters() {
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "montecarlo",
            "examples/designs/triple_xp.json",
            "--parameters",
            "colour",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown parameter"));
}

/// `sweep --mode I --gain A:B:N`: one point per gain, each regenerated with that gain; the
/// design's own gain reproduces `analyze`'s settling of the generated controller.
#[test]
fn gain_sweep_of_one_mode() {
    let design: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/triple_x.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let g1 = design["control"]["modes"][0]["gain"].as_f64().unwrap();
    let grid = format!("{g1}:{}:2", 4.0 * g1);
    let s = run(&[
        "sweep",
        "designs/triple_x.json",
        "--mode",
        "1",
        "--gain",
        &grid,
        "--trials",
        "0",
        "--json",
    ]);
    assert_eq!(s["schema"], "modalgen/gain_sweep/v1");
    assert_eq!(s["mode"], 1);
    let points = s["points"].as_array().unwrap();
    assert_eq!(points.len(), 2);
    assert!((points[0]["gain"].as_f64().unwrap() - g1).abs() <= 1e-12 * g1);
    let a = run(&["analyze", "designs/triple_x.json", "--json"]);
    assert_eq!(
        points[0]["settling_s"]["modes"],
        a["modal"]["settling_s"]["modes"]
    );
    // More gain on mode 1 changes its settling.
    assert_ne!(
        points[1]["settling_s"]["modes"][0],
        points[0]["settling_s"]["modes"][0]
    );
    // Bad mode numbers are errors with the allowed range.
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "sweep",
            "designs/triple_x.json",
            "--mode",
            "9",
            "--gain",
            "1:2:2",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("modes 1 to 3"));
}

/// `sweep --plots DIR` writes the two sweep maps.
#[test]
fn sweep_writes_its_maps() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("sweep_maps");
    let _ = std::fs::remove_dir_all(&dir);
    run(&[
        "sweep",
        "designs/triple_x.json",
        "--r1",
        "0.01:0.02:2",
        "--r2",
        "1:1:1",
        "--trials",
        "0",
        "--json",
        "--plots",
        dir.to_str().unwrap(),
    ]);
    for f in ["sweep_noise.svg", "sweep_settling.svg"] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(
            text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{f}"
        );
    }
}

/// The progress bar is for terminals only: piped stderr carries no bar.
#[test]
fn montecarlo_prints_no_progress_bar_when_stderr_is_not_a_terminal() {
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "montecarlo",
            "designs/triple_x.json",
            "--trials",
            "2000",
            "--spread",
            "0.05",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains('\r') && !err.contains("[#"), "{err}");
}
