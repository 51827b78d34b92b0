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
        "designs/triple_xp.json",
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
        "designs/triple_xp.json",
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
            "designs/triple_xp.json",
            "--parameters",
            "colour",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown parameter"));
}
