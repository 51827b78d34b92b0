//! The crate's one error type: every stage's failure as a value with a message a user can
//! act on (what was wrong, where, what is allowed).

use num_complex::Complex64;

use crate::design;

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
    /// The robustness gate refused the design (`analysis::robustness`); the message gives
    /// the unstable fraction, its interval, the most sensitive parameters and what to do.
    #[error("{message}")]
    Fragile { message: String },
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// An error while working on the design file `file` (shown as the user typed it).
    #[error("{file}: {source}")]
    InDesign { file: String, source: Box<Error> },
    /// A command-line value the option does not accept.
    #[error("{option}: {source}")]
    Argument {
        option: &'static str,
        source: crate::limits::ValueError,
    },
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
