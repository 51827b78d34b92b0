//! Resource limits (`modalgen::limits`, README "Resource limits"): every oversized request is
//! refused before any work, with an error naming the limit, and quickly.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use modalgen::analysis::{montecarlo, sweep};
use modalgen::design;
use modalgen::limits;

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("limits");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Run the CLI; (exit code, stderr, elapsed).
fn cli(args: &[&str]) -> (Option<i32>, String, Duration) {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t.elapsed(),
    )
}

#[test]
fn oversized_design_files_are_refused_without_reading_them_whole() {
    let big = tmp("big.json");
    let size = usize::try_from(limits::MAX_DESIGN_BYTES).unwrap() + 1;
    std::fs::write(&big, vec![b' '; size]).unwrap();
    let e = design::load(&big).expect_err("too large");
    assert_eq!(e.kind, design::DesignErrorKind::Io);
    assert!(e.message.contains("at most 4194304 bytes"), "{e}");
    assert!(e.message.contains(&format!("found {size} bytes")), "{e}");
    // A character device that never ends: at most the limit + 1 byte is read.
    let t = Instant::now();
    let e = design::load(Path::new("/dev/zero")).expect_err("too large");
    assert!(
        e.message.contains("reading stopped after 4194305 bytes"),
        "{e}"
    );
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
}

#[test]
fn a_byte_order_mark_is_ignored_and_not_hashed() {
    let text = std::fs::read_to_string("designs/triple_x.json").unwrap();
    let plain = design::parse(&text, "plain.json").unwrap();
    let path = tmp("bom.json");
    std::fs::write(&path, format!("\u{feff}{text}")).unwrap();
    let (with_bom, read) = design::load_with_text(&path).unwrap();
    assert_eq!(with_bom.sha256, plain.sha256);
    assert_eq!(read, text);
}

#[test]
fn a_plant_too_large_for_the_banks_is_refused_at_validation_quickly() {
    let n = 200;
    let coordinates: Vec<String> = (0..n).map(|i| format!("\"x{i}\"")).collect();
    let row = |i: usize, diag: f64, off: f64| -> String {
        let v: Vec<String> = (0..n)
            .map(|j| {
                if i == j {
                    diag.to_string()
                } else if i.abs_diff(j) == 1 {
                    off.to_string()
                } else {
                    "0".to_string()
                }
            })
            .collect();
        format!("[{}]", v.join(","))
    };
    let mass: Vec<String> = (0..n).map(|i| row(i, 1.0, 0.0)).collect();
    let stiffness: Vec<String> = (0..n).map(|i| row(i, 200.0, -100.0)).collect();
    let modes = vec!["{\"gain\": 1}"; n].join(",");
    let mut ground = vec!["0"; n];
    ground[0] = "100";
    let text = format!(
        r#"{{"name": "big", "sample_rate_hz": 16384,
  "plant": {{"modal_damping_ratio": 0.001, "matrices": {{"coordinates": [{}], "mass": [{}],
    "stiffness": [{}], "ground_input": [{}]}}}},
  "sensors": [{{"name": "S", "coordinate": "x0"}}], "actuators": [{{"name": "A", "coordinate": "x0"}}],
  "target": "x199", "control": {{"modes": [{modes}]}}, "estimator": {{"measurement_weight": 0.01}}}}"#,
        coordinates.join(","),
        mass.join(","),
        stiffness.join(","),
        ground.join(",")
    );
    let path = tmp("m200.json");
    std::fs::write(&path, text).unwrap();
    let (code, stderr, elapsed) = cli(&[
        path.to_str().unwrap(),
        "--out",
        tmp("out").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("plant.matrices.coordinates: must list at most 10 coordinates"),
        "{stderr}"
    );
    // Process start included; the validation itself takes a few milliseconds.
    assert!(elapsed < Duration::from_secs(2), "{elapsed:?}");
    let t = Instant::now();
    design::load(&path).expect_err("too many coordinates");
    assert!(
        t.elapsed() < Duration::from_millis(100),
        "{:?}",
        t.elapsed()
    );
}

#[test]
fn trial_thread_and_grid_arguments_are_refused_by_the_parser() {
    for args in [
        &[
            "montecarlo",
            "designs/triple_x.json",
            "--trials",
            "18446744073709551615",
        ][..],
        &[
            "montecarlo",
            "designs/triple_x.json",
            "--trials",
            "100000000000",
        ],
        &["montecarlo", "designs/triple_x.json", "--trials", "1000001"],
        &[
            "analyze",
            "designs/triple_x.json",
            "--trials",
            "100000000000",
        ],
        &["montecarlo", "designs/triple_x.json", "--threads", "0"],
        &[
            "montecarlo",
            "designs/triple_x.json",
            "--threads",
            "100000000",
        ],
        &["tune", "designs/triple_x.json", "--threads", "0"],
        &[
            "sweep",
            "designs/triple_x.json",
            "--r1",
            "1:2:1000000000",
            "--r2",
            "1:2:2",
        ],
        &[
            "sweep",
            "designs/triple_x.json",
            "--mode",
            "1",
            "--gain",
            "1:2:18446744073709551615",
        ],
    ] {
        let (code, stderr, elapsed) = cli(args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("must be") || stderr.contains("1 ≤ N ≤ 1000"),
            "{args:?}: {stderr}"
        );
        assert!(elapsed < Duration::from_secs(2), "{args:?}: {elapsed:?}");
    }
    // The whole grid, before the design is generated.
    for args in [
        &[
            "sweep",
            "designs/triple_x.json",
            "--r1",
            "1:2:1000",
            "--r2",
            "1:2:1000",
        ][..],
        &[
            "sweep",
            "designs/triple_x.json",
            "--r1",
            "1:2:100",
            "--r2",
            "1:2:100",
            "--trials",
            "1000",
        ],
    ] {
        let (code, stderr, elapsed) = cli(args);
        assert_eq!(code, Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains("at most 1000000") || stderr.contains("1 to 10000 grid points"),
            "{stderr}"
        );
        assert!(elapsed < Duration::from_secs(2), "{args:?}: {elapsed:?}");
    }
}

#[test]
fn the_library_checks_the_limits_too() {
    assert!(sweep::parse_grid("1:2:1000000000").is_err());
    assert!(sweep::parse_grid("1:2:18446744073709551615").is_err());
    assert_eq!(sweep::parse_grid("1:2:1000").unwrap().len(), 1000);
    let d = design::load(Path::new("designs/triple_x.json")).unwrap();
    let g = modalgen::generate(&d, Default::default()).unwrap();
    let t = Instant::now();
    for (trials, threads) in [(usize::MAX, None), (100_000_000_000, None), (10, Some(0))] {
        let e = montecarlo::run(&g, &montecarlo::Options::new(trials, 0.1, 1), threads)
            .expect_err("over the limit");
        assert!(e.to_string().contains("must be"), "{e}");
    }
    let options = sweep::Options {
        r1: vec![0.01; 1000],
        r2: vec![1.0; 1000],
        trials: 0,
        seed: 1,
    };
    assert!(sweep::run(&g, &options).is_err());
    assert!(
        t.elapsed() < Duration::from_millis(100),
        "{:?}",
        t.elapsed()
    );
}
