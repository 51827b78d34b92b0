//! Continuous-time zero-pole-gain models and the foton design-string parser.
//!
//! OWNED BY HELPER B (in progress): `parse_design` is to be implemented.

use num_complex::Complex64;

/// Continuous-time zpk model in the s-plane, roots in rad/s:
/// `H(s) = gain · Π (s − zᵢ) / Π (s − pⱼ)`. Complex roots come in conjugate pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct SZpk {
    pub zeros: Vec<Complex64>,
    pub poles: Vec<Complex64>,
    pub gain: f64,
}

/// A design string that could not be parsed: byte position in the string and what was wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("at character {position}: {message}")]
pub struct ZpkParseError {
    pub position: usize,
    pub message: String,
}
