//! Snapshot tests over every design in `designs/`: a readable summary (modes, banks and their
//! sections) and the coefficient file, so that a coefficient change shows as a reviewable
//! snapshot diff. Each design's snapshots are named after its file
//! (`snapshots__summary@triple_x.json.snap`).
//!
//! After an intended change: `INSTA_UPDATE=always cargo test --test snapshots` (or
//! `cargo insta review`) and commit `tests/snapshots/`.

use std::fmt::Write;

fn summary(g: &modalgen::Generated) -> String {
    let mut s = String::new();
    let d = &g.design;
    let _ = writeln!(
        s,
        "design {} at {} Hz, {} modes",
        d.name,
        d.sample_rate_hz,
        g.modes.len()
    );
    for i in 0..g.modes.len() {
        let _ = writeln!(
            s,
            "mode{:<2} {:>10.6} Hz  {:<6} gain {:e}",
            i + 1,
            g.modes.frequency_hz(i),
            g.modes.characters[i],
            d.control.modes[i].gain
        );
    }
    let _ = writeln!(
        s,
        "estimator max |eig(A−LC)| {:.12}",
        g.estimator.spectral_radius()
    );
    let _ = writeln!(
        s,
        "closed loop max |z| {:.12}",
        g.closed_loop_spectral_radius()
    );
    for b in &g.controller.banks {
        let _ = writeln!(
            s,
            "{:<40} {:<16} {:>8} -> {:<12} {:>2} SOS  gain {:e}",
            b.name,
            b.role.as_str(),
            b.input,
            b.output,
            b.cascade.sections.len(),
            b.cascade.gain
        );
    }
    s
}

#[test]
fn every_design_snapshots() {
    let designs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("designs");
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(&designs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 3, "the shipped designs: {paths:?}");
    for path in &paths {
        // A file of several families (quad_all) is guarded by its committed outputs
        // (`--check` in tests/cli.rs), by the suites, which run each of its families, and by
        // tests/quad_families.rs (its loops and plants are the one-family designs'); it has
        // no snapshot of its own.
        if modalgen::design::load_file(path).unwrap().several {
            continue;
        }
        let mut settings = insta::Settings::clone_current();
        settings.set_snapshot_suffix(path.file_name().unwrap().to_str().unwrap());
        settings.set_input_file(path);
        let _bound = settings.bind_to_scope();
        let design = modalgen::design::load(path).unwrap();
        let g = modalgen::generate(&design, Default::default()).unwrap();
        insta::assert_snapshot!("summary", summary(&g));
        // The fixed-point structure (exponents, ℓ1 bounds) without the step measurements:
        // those are in generated/ (checked by `--check` in tests/cli.rs) and tests/fixed_point.rs.
        let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
        let step = modalgen::fixed::StepCheck::skipped(&g, &cfg).unwrap();
        let json =
            modalgen::emit::coefficients_json(&g, &step, &format!("designs/{}.json", design.name))
                .unwrap();
        let value: serde_json::Value = serde_json::from_str(&json).unwrap();
        insta::assert_json_snapshot!("coefficients", value);
    }
}
