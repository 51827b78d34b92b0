//! modalgen: independent modal control + LQ modal estimator → real-time filter banks.
//!
//! Modules follow the data flow (DESIGN.md §1):
//! design → plant → modes → estimator / control → discrete → sos → banks → realise →
//! pipeline (the pure whole) → emit (coefficients.json, report.md) → output (atomic writes).
//! Only `output` and `main.rs` touch the filesystem (and `design::load`, which reads).

pub mod analysis;
pub mod banks;
pub mod checks;
pub mod control;
pub mod design;
pub mod discrete;
pub mod emit;
pub mod estimator;
pub mod fixed;
pub mod foton;
pub mod limits;
pub mod modes;
pub mod numerics;
pub mod output;
pub mod pipeline;
pub mod plant;
pub mod realise;
pub mod simulate;
pub mod sos;
pub mod tune;
pub mod zpk;

use num_complex::Complex64;

/// Everything that can go wrong, as values with messages a user can act on.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Design(#[from] design::DesignError),
    #[error("{stage}: {message}")]
    Stage {
        stage: &'static str,
        message: String,
    },
    /// A design that validated field by field but cannot be built as a whole; `path` is the
    /// JSON path of the field to change.
    #[error("{path}: {message}")]
    Invalid { path: &'static str, message: String },
    #[error("{}", unstable_message(poles, *sample_rate_hz))]
    Unstable {
        poles: Vec<Complex64>,
        sample_rate_hz: f64,
    },
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

fn unstable_message(poles: &[Complex64], fs: f64) -> String {
    let list: Vec<String> = poles
        .iter()
        .map(|p| {
            let f = p.arg().abs() * fs / (2.0 * std::f64::consts::PI);
            format!("|z| = {:.9} at {:.4} Hz", p.norm(), f)
        })
        .collect();
    format!(
        "the closed loop of the assembled controller and the plant is unstable: {} pole(s) on \
         or outside the unit circle: {}; nothing was written (use --allow-unstable to emit anyway)",
        poles.len(),
        list.join(", ")
    )
}

pub use pipeline::{Generated, Options, generate};
