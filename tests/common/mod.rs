//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use modalgen::Generated;
use modalgen::design::Design;

/// Every shipped design: the names of `designs/*.json`, sorted. Every suite that runs "all
/// designs" takes them from here, so a design added to `designs/` is tested everywhere.
pub fn shipped() -> Vec<String> {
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

pub fn load(name: &str) -> Design {
    modalgen::design::load(&design_path(name)).unwrap_or_else(|e| panic!("{e}"))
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
