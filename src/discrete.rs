//! Continuous → discrete: foton's per-root prewarp + bilinear transform (foton-format.md §3.3).
//!
//! OWNED BY HELPER B (in progress).

use num_complex::Complex64;

/// Discrete-time zpk model: `H(z) = gain · Π (1 − zₖ z⁻¹) / Π (1 − pₖ z⁻¹)` with as many zeros
/// as poles (foton pads excess poles with zeros at z = −1). Complex roots in conjugate pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct ZZpk {
    pub zeros: Vec<Complex64>,
    pub poles: Vec<Complex64>,
    pub gain: f64,
}
