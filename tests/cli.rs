//! The command line: outputs, determinism, atomicity, refusals, the check mode.

use std::path::{Path, PathBuf};
use std::process::Command;

fn modalgen(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run modalgen")
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The one timestamped backup `NAME.YYYYMMDD-HHMMSS.bak` in `dir`, if there is one.
fn backup(dir: &Path, name: &str) -> Option<PathBuf> {
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with(&format!("{name}.")) && n.ends_with(".bak")
        })
        .collect();
    assert!(found.len() <= 1, "{found:?}");
    found.into_iter().next()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn two_runs_give_byte_identical_files() {
    let (a, b) = (scratch("run_a"), scratch("run_b"));
    for dir in [&a, &b] {
        let out = modalgen(&["designs/triple_x.json", "--out", dir.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    for f in ["coefficients.json", "report.md", "plots/noise_budget.svg"] {
        let (x, y) = (
            read(&a.join("triple_x").join(f)),
            read(&b.join("triple_x").join(f)),
        );
        assert!(!x.is_empty());
        assert_eq!(x, y, "{f} differs between two runs");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&read(&a.join("triple_x/coefficients.json"))).unwrap();
    assert_eq!(json["schema"], "modalgen/coefficients/v1");
    assert_eq!(json["design"]["name"], "triple_x");
    // 3 modes, one sensor, one actuator: 3 controllers, 3 + 3 estimator banks, 1 classic.
    assert_eq!(json["banks"].as_array().unwrap().len(), 10);
    let text = String::from_utf8(read(&a.join("triple_x/coefficients.json"))).unwrap();
    assert!(text.contains("Regenerate with: modalgen designs/triple_x.json"));
    assert!(
        !text.contains(env!("CARGO_MANIFEST_DIR")),
        "no absolute paths in outputs"
    );
}

#[test]
fn committed_outputs_are_up_to_date() {
    let mut designs: Vec<String> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("designs"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("json"))
            .map(|p| format!("designs/{}", p.file_name().unwrap().to_str().unwrap()))
            .collect();
    designs.sort();
    // One process per design, all at once: each is mostly one long closed-loop simulation,
    // so together they keep the cores busy.
    let children: Vec<_> = designs
        .iter()
        .map(|rel| {
            let child = Command::new(env!("CARGO_BIN_EXE_modalgen"))
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .args([rel.as_str(), "--check"])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            (rel, child)
        })
        .collect();
    for (rel, child) in children {
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "generated/ is stale for {rel}: {}\nrun `cargo run --release -- {rel}` and commit generated/",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_failed_run_leaves_earlier_outputs_intact_and_check_detects_staleness() {
    let dir = scratch("atomic");
    let out_dir = dir.to_str().unwrap();
    let ok = modalgen(&["designs/triple_x.json", "--out", out_dir]);
    assert!(ok.status.success());
    let before = read(&dir.join("triple_x/coefficients.json"));
    // Same name, but the banks need 3 sections and the capacity is 2: refused.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/triple_x.json"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["output"]["sections_per_bank"] = 2.into();
    let bad = dir.join("triple_x_small.json");
    std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
    let out = modalgen(&[bad.to_str().unwrap(), "--out", out_dir]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("output.sections_per_bank: must be at least the number of modes (3)"),
        "{err}"
    );
    assert_eq!(read(&dir.join("triple_x/coefficients.json")), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir.join("triple_x"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    // coefficients.json, report.md, triple_x.h, triple_x.c, triple_x.rs, SUS_TRIPLEX.txt and
    // the plots/ folder; no temporaries (in plots/ either).
    assert_eq!(leftovers.len(), 7, "{leftovers:?}");
    let plots: Vec<_> = std::fs::read_dir(dir.join("triple_x/plots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        plots
            .iter()
            .all(|p| p.ends_with(".svg") && !p.starts_with('.')),
        "{plots:?}"
    );
    // A changed design makes the check mode fail with instructions.
    v["output"]["sections_per_bank"] = 9.into();
    std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
    let out = modalgen(&[bad.to_str().unwrap(), "--out", out_dir, "--check"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("stale or missing: coefficients.json, report.md")
    );
}

#[test]
fn unstable_designs_are_refused_unless_allowed() {
    let dir = scratch("unstable");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/triple_x.json"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // Far too much gain on the top mode: the loop with the estimator goes unstable.
    v["control"]["modes"][2]["gain"] = 1e5.into();
    let design = dir.join("triple_x.json");
    std::fs::write(&design, serde_json::to_string(&v).unwrap()).unwrap();
    let out_dir = dir.join("out");
    let out = modalgen(&[design.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unstable") && err.contains("|z| = "), "{err}");
    assert!(!out_dir.join("triple_x").exists());
    let out = modalgen(&[
        design.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--allow-unstable",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(out_dir.join("triple_x/report.md")).unwrap();
    assert!(report.contains("UNSTABLE"));
}

#[test]
fn bad_input_is_an_error_message_not_a_panic() {
    let out = modalgen(&["tests/data/invalid/13_negative_mass.json"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: tests/data/invalid/13_negative_mass.json: "),
        "{err}"
    );
    let out = modalgen(&["designs/does_not_exist.json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does_not_exist.json"));
}

#[test]
fn foton_check_accepts_the_real_foton_file() {
    let out = modalgen(&["foton", "check", "tests/data/foton/L1ISIHAM4.txt"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("230"), "{stdout}");
    let out = modalgen(&[
        "foton",
        "check",
        "generated/triple_xp_robust/SUS_TRIPLE.txt",
        "--sample-rate-hz",
        "16384",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn install_merges_backs_up_is_idempotent_and_refuses_a_rate_mismatch() {
    let dir = scratch("install");
    let original = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/foton/L1ISIHAM4.txt"),
    )
    .unwrap();
    // The real file runs at 4096 Hz: installing a 16384 Hz design must be refused untouched.
    let at_4096 = dir.join("L1ISIHAM4.txt");
    std::fs::write(&at_4096, &original).unwrap();
    let out = modalgen(&[
        "install",
        "designs/triple_x.json",
        "--filter-file",
        at_4096.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("16384"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read_to_string(&at_4096).unwrap(), original);
    assert!(backup(&dir, "L1ISIHAM4.txt").is_none());
    // The same file at 16384 Hz: modules are added, a backup is kept, a second run is a no-op.
    let at_16384 = original.replace("# SAMPLING RATE 4096", "# SAMPLING RATE 16384");
    let site = dir.join("L1SUS.txt");
    std::fs::write(&site, &at_16384).unwrap();
    let out = modalgen(&[
        "install",
        "designs/triple_x.json",
        "--filter-file",
        site.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("SUS_TRIPLEX_CTRL_MODE1: Added"), "{stdout}");
    assert_eq!(
        std::fs::read_to_string(backup(&dir, "L1SUS.txt").unwrap()).unwrap(),
        at_16384
    );
    let installed = std::fs::read_to_string(&site).unwrap();
    assert!(installed.contains("### SUS_TRIPLEX_EST_MODE1_M1_X "));
    assert!(
        installed.contains(
            "HAM4_CPSINF_H1 0 24 1    300   8192 Crs_Cal_V2 2.777578901428052748912023e+00"
        )
    );
    let out = modalgen(&[
        "install",
        "designs/triple_x.json",
        "--filter-file",
        site.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("unchanged"));
    assert_eq!(std::fs::read_to_string(&site).unwrap(), installed);
}

/// triple_x with 16-bit coefficients and a step tolerance of 1e-5: the 16-bit offset form
/// reaches ~1e-5–1e-4 (README, "Fixed point"), so the step check fails.
fn triple_x_16_bits(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/triple_x.json"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["output"]["fixed_point"] =
        serde_json::json!({ "coefficient_bits": 16, "step_tolerance": 1e-5 });
    let design = dir.join("triple_x_16.json");
    std::fs::write(&design, serde_json::to_string(&v).unwrap()).unwrap();
    design
}

#[test]
fn the_step_check_fails_generation_naming_the_bank_unless_skipped() {
    let dir = scratch("step_check");
    let design = triple_x_16_bits(&dir);
    let out_dir = dir.join("out");
    let (design_s, out_s) = (design.to_str().unwrap(), out_dir.to_str().unwrap());
    let out = modalgen(&[design_s, "--out", out_s]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    for needle in [
        "triple_x_16.json: output.fixed_point: the 16-bit fixed-point realisation (offset \
         biquad) misses the step tolerance 1e-5",
        "SUS_TRIPLEX_EST_MODE1_M1_X (max error ",
        "raise output.fixed_point.coefficient_bits (now 16, at most 32)",
        "loosen output.fixed_point.step_tolerance",
        "--skip-step-check",
        "output.fixed_point.sensor_full_scale [1e0], actuator_full_scale [1e0]",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in:\n{err}");
    }
    assert!(!out_dir.exists(), "nothing may be written on failure");
    // --check fails the same way (it runs the same generation).
    let out = modalgen(&[design_s, "--out", out_s, "--check"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("misses the step tolerance"));
    // Opting out writes everything and says so.
    let out = modalgen(&[design_s, "--out", out_s, "--skip-step-check"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(out_dir.join("triple_x/report.md")).unwrap();
    assert!(report.contains("## Fixed point"), "{report}");
    assert!(
        report.contains("The step check was **not run** (`--skip-step-check`)"),
        "{report}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&read(&out_dir.join("triple_x/coefficients.json"))).unwrap();
    let fp = &json["fixed_point"];
    assert_eq!(fp["step_check"], "skipped");
    assert_eq!(fp["coefficient_bits"], 16);
    assert!(fp["banks"][0].get("step").is_none());
    assert_eq!(fp["pairs"].as_array().map(Vec::len), Some(0));
}

#[test]
fn install_runs_the_step_check_before_writing() {
    let dir = scratch("install_step_check");
    let design = triple_x_16_bits(&dir);
    let original = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/foton/L1ISIHAM4.txt"),
    )
    .unwrap()
    .replace("# SAMPLING RATE 4096", "# SAMPLING RATE 16384");
    let site = dir.join("L1SUS.txt");
    std::fs::write(&site, &original).unwrap();
    let args = [
        "install",
        design.to_str().unwrap(),
        "--filter-file",
        site.to_str().unwrap(),
    ];
    let out = modalgen(&args);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("SUS_TRIPLEX_EST_MODE1_M1_X"), "{err}");
    assert_eq!(std::fs::read_to_string(&site).unwrap(), original);
    assert!(backup(&dir, "L1SUS.txt").is_none());
    let out = modalgen(&[&args[..], &["--skip-step-check"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::read_to_string(&site)
            .unwrap()
            .contains("### SUS_TRIPLEX_EST_MODE1_M1_X ")
    );
}

#[test]
fn report_and_json_carry_the_step_check_of_every_bank_and_pair() {
    let dir = scratch("step_report");
    let out = modalgen(&["designs/triple_x.json", "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_slice(&read(&dir.join("triple_x/coefficients.json"))).unwrap();
    let fp = &json["fixed_point"];
    assert_eq!(fp["step_check"], "passed");
    assert_eq!(fp["realisation"], "offset_biquad");
    assert_eq!(
        (
            fp["coefficient_bits"].as_u64(),
            fp["step_tolerance"].as_f64()
        ),
        (Some(32), Some(1e-3))
    );
    // One entry per real-time bank (classic baselines run in foton, not in this controller),
    // each within the tolerance, each run for at least 5 of its time constants.
    let rt: Vec<&str> = json["banks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|b| b["role"] != "classic")
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    let mut fixed: Vec<&str> = fp["banks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    let mut rt_sorted = rt.clone();
    rt_sorted.sort_unstable();
    fixed.sort_unstable();
    assert_eq!(fixed, rt_sorted);
    let report = std::fs::read_to_string(dir.join("triple_x/report.md")).unwrap();
    for b in fp["banks"].as_array().unwrap() {
        let s = &b["step"];
        assert_eq!(s["passes"], true, "{b}");
        let e = s["max_error"].as_f64().unwrap();
        assert!(
            e <= 1e-3 && s["final_error"].as_f64().unwrap() <= 1e-3,
            "{b}"
        );
        assert_eq!(s["saturations"], 0);
        assert!(b["l1_bound"].as_f64().unwrap() > 0.0);
        assert!(report.contains(&format!("| {} |", b["name"].as_str().unwrap())));
    }
    // triple_x: one sensor, one actuator.
    let pairs = fp["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 1);
    assert_eq!(
        (pairs[0]["sensor"].as_str(), pairs[0]["passes"].as_bool()),
        (Some("M1_X"), Some(true))
    );
    assert!(report.contains("| M1_X → M1_X |"), "{report}");
    // The existing top-level fields are unchanged; fixed_point, the robustness gate's
    // figures and the engage block (clamp and ramp) come last.
    let keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(
        keys,
        [
            "schema",
            "notice",
            "generator",
            "design",
            "sample_rate_hz",
            "sensors",
            "actuators",
            "modes",
            "banks",
            "drive_matrix",
            "estimator",
            "fixed_point",
            "robustness",
            "engage"
        ]
    );
}

#[cfg(unix)]
#[test]
fn install_writes_through_a_symbolic_link_and_keeps_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("install-link");
    let original = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/foton/L1ISIHAM4.txt"),
    )
    .unwrap()
    .replace("# SAMPLING RATE 4096", "# SAMPLING RATE 16384");
    let real_dir = dir.join("real");
    std::fs::create_dir_all(&real_dir).unwrap();
    let real = real_dir.join("L1SUS.txt");
    std::fs::write(&real, &original).unwrap();
    std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o664)).unwrap();
    let link = dir.join("L1SUS.txt");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let out = modalgen(&[
        "install",
        "designs/triple_xp_robust.json",
        "--filter-file",
        link.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(meta.file_type().is_symlink(), "the link is still a link");
    let installed = std::fs::read_to_string(&real).unwrap();
    assert!(installed.contains("### SUS_TRIPLE_EST_MODE1_M1_X "));
    assert_eq!(
        std::fs::metadata(&real).unwrap().permissions().mode() & 0o777,
        0o664
    );
    assert_eq!(
        std::fs::read_to_string(backup(&real_dir, "L1SUS.txt").unwrap()).unwrap(),
        original,
        "the backup sits beside the real file"
    );
}

/// Gain 0 on every mode ("0 leaves the mode uncontrolled") and no classic baseline: every
/// controller bank's response is identically 0. Generation must still succeed; the empty
/// controller Bode chart is left out (and not linked), the other plots are written.
#[test]
fn a_design_with_every_gain_zero_generates_without_the_empty_plot() {
    let dir = scratch("zero_gain");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/triple_x.json"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for m in v["control"]["modes"].as_array_mut().unwrap() {
        m["gain"] = serde_json::json!(0.0);
    }
    v.as_object_mut().unwrap().remove("classic");
    let design = dir.join("zero_gain.json");
    std::fs::write(&design, serde_json::to_string(&v).unwrap()).unwrap();
    let out_dir = dir.join("out");
    let out = modalgen(&[design.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let name = v["name"].as_str().unwrap();
    let plots = out_dir.join(name).join("plots");
    assert!(!plots.join("bode_controllers.svg").exists());
    assert!(plots.join("bode_estimator.svg").exists());
    assert!(plots.join("noise_budget.svg").exists());
    let report = std::fs::read_to_string(out_dir.join(name).join("report.md")).unwrap();
    assert!(!report.contains("bode_controllers.svg"));
    assert!(report.contains("plots/bode_estimator.svg"));
}
