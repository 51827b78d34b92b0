//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use modalgen::Generated;
use modalgen::design::Design;

/// The shipped design files: the names of `designs/*.json`, sorted (a file of several
/// families is one name here; its outputs are combined in `generated/<name>/`).
pub fn shipped_files() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("designs");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("designs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .filter_map(|p| Some(p.file_stem()?.to_str()?.to_string()))
        .collect();
    names.sort();
    assert!(!names.is_empty(), "no designs in {}", dir.display());
    names
}

/// The shipped design files that are of several families (`plant.pendulum.dofs` a list).
pub fn shipped_several() -> Vec<String> {
    shipped_files()
        .into_iter()
        .filter(|name| shipped_file(name).several)
        .collect()
}

/// `designs/<name>.json`, validated.
pub fn shipped_file(name: &str) -> modalgen::design::DesignFile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("designs")
        .join(format!("{name}.json"));
    modalgen::design::load_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Every shipped controller: each one-family file of `designs/` by its name, and each family
/// of a file of several by its family design's name (`<name>_<family>`, e.g.
/// `quad_all_y_roll`), in file order. Every suite that runs "all designs" takes them from
/// here, so a design added to `designs/`, or a family added to a file of several, is tested
/// everywhere; [`load`] and [`generate`] take these names.
pub fn shipped() -> Vec<String> {
    shipped_files()
        .iter()
        .flat_map(|name| shipped_file(name).designs)
        .map(|d| d.name)
        .collect()
}

/// `designs/<name>.json`, or `examples/designs/<name>.json` for the example designs that
/// are not shipped (the noise-optimal variants that fail the robustness gate).
pub fn design_path(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shipped = root.join("designs").join(format!("{name}.json"));
    if shipped.exists() {
        shipped
    } else {
        root.join("examples/designs").join(format!("{name}.json"))
    }
}

/// A one-family design by name: a file of `designs/` or `examples/designs/`, or a family of
/// a shipped file of several by its family design's name ([`shipped`]).
pub fn load(name: &str) -> Design {
    let path = design_path(name);
    if path.exists() {
        return modalgen::design::load(&path).unwrap_or_else(|e| panic!("{e}"));
    }
    shipped_several()
        .iter()
        .flat_map(|file| shipped_file(file).designs)
        .find(|d| d.name == name)
        .unwrap_or_else(|| panic!("no design file and no shipped family named {name}"))
}

pub fn generate(name: &str) -> Generated {
    modalgen::generate(&load(name), Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A design from JSON text (for hand-made plants).
pub fn parse(text: &str) -> Design {
    modalgen::design::parse(text, "test.json").unwrap_or_else(|e| panic!("{e}"))
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The two-phase schedule every compiled harness runs in its `phases` mode, against the
/// model: `disengage()` before sample `PHASE_DISENGAGE_AT`, `engage()` before
/// `PHASE_ENGAGE_AT` (the shipped designs' 2 s ramps are then partly run, both ways), and
/// on every third sample the estimator is fed half the drive (`0.5 * u` in floating point,
/// `u / 2` truncated in counts) as if a limiter downstream had cut it.
pub const PHASE_DISENGAGE_AT: usize = 200;
pub const PHASE_ENGAGE_AT: usize = 40_000;

/// The float model through the schedule: each sample's drives as bit patterns.
pub fn phases_float(g: &Generated, y: &[f64]) -> Vec<u64> {
    let mut c = modalgen::simulate::RtController::new(&g.controller);
    let (ny, nu) = (g.controller.sensor_count, g.controller.actuator_count);
    let mut u = vec![0.0; nu];
    let mut out = Vec::with_capacity(y.len() / ny * nu);
    for (k, yk) in y.chunks_exact(ny).enumerate() {
        if k == PHASE_DISENGAGE_AT {
            c.disengage();
        }
        if k == PHASE_ENGAGE_AT {
            c.engage();
        }
        c.output_into(yk, &mut u);
        let applied: Vec<f64> = u
            .iter()
            .map(|&v| if k % 3 == 0 { 0.5 * v } else { v })
            .collect();
        c.update(&applied);
        out.extend(u.iter().map(|v| v.to_bits()));
    }
    out
}

/// The fixed-point model through the schedule: the harness's text (one line of counts per
/// sample, then `saturations N`).
pub fn phases_fixed(fc: &modalgen::fixed::FixedController, y: &[i32]) -> String {
    let (ny, nu) = (fc.sensor_count, fc.actuator_count);
    let mut st = fc.new_state();
    let mut u = vec![0i32; nu];
    let mut text = String::new();
    for (k, yk) in y.chunks_exact(ny).enumerate() {
        if k == PHASE_DISENGAGE_AT {
            st.engaged = false;
        }
        if k == PHASE_ENGAGE_AT {
            st.engaged = true;
        }
        fc.output_into(&mut st, yk, &mut u);
        let applied: Vec<i32> = u
            .iter()
            .map(|&v| if k % 3 == 0 { v / 2 } else { v })
            .collect();
        fc.update(&mut st, &applied);
        let line: Vec<String> = u.iter().map(|v| v.to_string()).collect();
        text.push_str(&line.join(" "));
        text.push('\n');
    }
    text.push_str(&format!("saturations {}\n", st.saturations));
    text
}

/// A 3 × 2 sweep over (R1, R2) of `g` without Monte-Carlo trials: R1 0.005…0.02, R2 1…10
/// (the sweep-map tests).
pub fn small_sweep(g: &Generated) -> modalgen::analysis::sweep::Sweep {
    use modalgen::analysis::sweep;
    sweep::run(
        g,
        &sweep::Options {
            r1: sweep::parse_grid("0.005:0.02:3").unwrap(),
            r2: sweep::parse_grid("1:10:2").unwrap(),
            trials: 0,
            seed: 1,
        },
    )
    .unwrap()
}
