//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use modalgen::Generated;
use modalgen::design::Design;

pub const SHIPPED: [&str; 4] = ["triple_xp", "triple_x", "quad_xp", "triple_xp_robust"];

pub fn design_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("designs")
        .join(format!("{name}.json"))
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
