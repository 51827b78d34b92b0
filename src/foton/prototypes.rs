//! Analog prototypes of foton's classic design functions, as s-plane zero-pole-gain models
//! in rad/s (then discretised like every `zpk`, `crate::discrete::foton_bilinear`).
//!
//! `butter(type, n, f)`: the order-n Butterworth filter with its −3 dB frequency at f Hz
//! (ω_c = 2πf). Poles on the circle |s| = ω_c at s = ω_c·e^{iθ_k},
//! θ_k = π/2 + π(2k − 1)/(2n), k = 1…n (the left half-plane; a real pole at −ω_c for odd n).
//! - `"LowPass"`: H(s) = ω_c^n / Π(s − p_k), unit gain at DC.
//! - `"HighPass"`: the map s → ω_c²/s, H(s) = s^n / Π(s − p_k) (the mapped poles are the
//!   same set), unit gain at infinite frequency.
//!
//! foton prewarps every root by its own magnitude; all Butterworth poles have |s| = ω_c, so
//! that is the usual prewarp of the cutoff (factor g = (2fs/ω_c)·tan(ω_c/(2fs))), and the
//! discrete filter's −3 dB point is at f. The discretisation scales the gain by g per pole
//! (it keeps each root's DC factor, right for a zpk and for the low-pass, whose DC gain
//! stays 1); foton's high-pass keeps its gain 1 at high frequency instead, so its gain is
//! written here as g^−n, which the discretisation turns back into 1 (the file shows it: without
//! it the gains of the 7 sections below are off by n·(ω_c/2fs)²/3, 1.8e-8 to 3.1e-8).
//! Checked against the coefficients foton wrote into tests/data/foton/L1ISIHAM4.txt for
//! `zpk(…)butter("HighPass",4,0.2)` and `…butter("HighPass",4,0.15)` at 4096 Hz
//! (tests/foton_file.rs) and against the closed forms above (unit tests).

use std::f64::consts::{PI, TAU};

use num_complex::Complex64;

use crate::zpk::SZpk;

/// Which response a classic prototype has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Response {
    LowPass,
    HighPass,
}

/// The order-`n` Butterworth filter with its −3 dB frequency at `f_hz`, for a filter at
/// `sample_rate_hz` (used by the high-pass only; module doc).
pub(super) fn butter(response: Response, n: usize, f_hz: f64, sample_rate_hz: f64) -> SZpk {
    let wc = TAU * f_hz;
    let mut poles = Vec::with_capacity(n);
    // Conjugate pairs written exactly as conjugates, then the real pole of an odd order.
    for k in 1..=n / 2 {
        let theta = PI / 2.0 + PI * (2 * k - 1) as f64 / (2 * n) as f64;
        let p = Complex64::from_polar(wc, theta);
        poles.push(p);
        poles.push(p.conj());
    }
    if n % 2 == 1 {
        poles.push(Complex64::new(-wc, 0.0));
    }
    match response {
        Response::LowPass => SZpk {
            zeros: Vec::new(),
            poles,
            gain: wc.powi(n as i32),
        },
        Response::HighPass => {
            let two_fs = 2.0 * sample_rate_hz;
            let g = (two_fs / wc) * (wc / two_fs).tan();
            SZpk {
                zeros: vec![Complex64::new(0.0, 0.0); n],
                poles,
                gain: g.powi(-(n as i32)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |H(iω)|² = 1 / (1 + (ω/ω_c)^{2n}) for the low-pass and (ω/ω_c)^{2n} / (1 +
    /// (ω/ω_c)^{2n}) for the high-pass, at frequencies around the cutoff, orders 1–8.
    #[test]
    fn butterworth_magnitudes_are_the_closed_forms() {
        for n in 1..=8 {
            for f in [0.2, 3.0] {
                let wc = TAU * f;
                for x in [0.01, 0.5, 1.0, 2.0, 50.0] {
                    let s = Complex64::new(0.0, x * wc);
                    let ratio = x.powi(2 * n as i32);
                    let lp = butter(Response::LowPass, n, f, 4096.0)
                        .response_at_s(s)
                        .norm_sqr();
                    // At a rate this high the prewarp factor is 1 to 1e-25.
                    let hp = butter(Response::HighPass, n, f, 1e15)
                        .response_at_s(s)
                        .norm_sqr();
                    let want_lp = 1.0 / (1.0 + ratio);
                    let want_hp = ratio / (1.0 + ratio);
                    assert!(
                        (lp - want_lp).abs() <= 1e-12 * want_lp.max(1e-300),
                        "n {n} x {x}"
                    );
                    assert!(
                        (hp - want_hp).abs() <= 1e-12 * want_hp.max(1e-300),
                        "n {n} x {x}"
                    );
                }
            }
            let p = butter(Response::LowPass, n, 1.0, 4096.0).poles;
            assert_eq!(p.len(), n);
            assert!(p.iter().all(|r| r.re < 0.0), "left half-plane");
        }
    }
}
