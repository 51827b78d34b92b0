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

//!
//! `cheby1("LowPass", n, r, f)`: the order-n Chebyshev type I low-pass with r dB of ripple
//! in the pass band up to f Hz. Unlike `butter`'s, its poles have different magnitudes, and
//! foton does *not* prewarp them one by one: it designs the analog prototype at the
//! prewarped edge ω′ = 2fs·tan(πf/fs) and maps it with the plain bilinear transform (the
//! usual digital design; the three `cheby1("LowPass",4,1,800)` sections of L1ISIHAM4.txt
//! at 4096 Hz match this to 1e-16 and not the per-root prewarp, whose first row is 8 % off).
//! With ε = √(10^{r/10} − 1), a = asinh(1/ε)/n, θ_k = π(2k − 1)/(2n):
//! p_k = ω′·(−sinh a·sin θ_k + i·cosh a·cos θ_k), gain Π|p_k| for odd n and
//! Π|p_k|/√(1 + ε²) for even n (the pass band's peaks at 1, its troughs at −r dB).
//! So that the discretisation's per-root prewarp lands each pole exactly on p_k, the poles
//! are written "unwarped", r_k = p_k·2fs·atan(|p_k|/2fs)/|p_k|, and the gain divided by the
//! factor the prewarp will multiply it by.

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

/// The order-`n` Chebyshev type I low-pass with `ripple_db` of pass-band ripple up to
/// `f_hz`, for a filter at `sample_rate_hz` (module doc).
pub(super) fn cheby1_lowpass(n: usize, ripple_db: f64, f_hz: f64, sample_rate_hz: f64) -> SZpk {
    let two_fs = 2.0 * sample_rate_hz;
    let edge = two_fs * (PI * f_hz / sample_rate_hz).tan();
    let eps = (10f64.powf(ripple_db / 10.0) - 1.0).sqrt();
    let a = (1.0 / eps).asinh() / n as f64;
    let prototype = |k: usize| {
        let theta = PI * (2 * k - 1) as f64 / (2 * n) as f64;
        Complex64::new(
            -edge * a.sinh() * theta.sin(),
            edge * a.cosh() * theta.cos(),
        )
    };
    let mut poles = Vec::with_capacity(n);
    for k in 1..=n / 2 {
        let p = prototype(k);
        poles.push(p);
        poles.push(p.conj());
    }
    if n % 2 == 1 {
        poles.push(Complex64::new(prototype(n / 2 + 1).re, 0.0));
    }
    let mut gain = if n.is_multiple_of(2) {
        1.0 / (1.0 + eps * eps).sqrt()
    } else {
        1.0
    };
    for p in &mut poles {
        let m = p.norm();
        let unwarped = two_fs * (m / two_fs).atan();
        gain *= unwarped;
        *p *= unwarped / m;
    }
    SZpk {
        zeros: Vec::new(),
        poles,
        gain,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// After the per-root prewarp the poles are the prototype's at the prewarped edge, and
    /// the prototype's |H(iω)|² = 1/(1 + ε²T_n²(ω/ω′)) (T_n the Chebyshev polynomial) holds
    /// there: at DC, at the edge (−r dB) and beyond it, orders 1–6.
    #[test]
    fn chebyshev_poles_and_magnitudes_are_the_closed_forms() {
        let fs = 4096.0;
        for n in 1..=6 {
            for (r, f) in [(1.0, 800.0), (0.5, 30.0)] {
                let s_zpk = cheby1_lowpass(n, r, f, fs);
                // Undo the unwarping: the prewarp of crate::discrete.
                let two_fs = 2.0 * fs;
                let mut warped = s_zpk.clone();
                for p in &mut warped.poles {
                    let g = (two_fs / p.norm()) * (p.norm() / two_fs).tan();
                    *p *= g;
                    warped.gain *= g;
                }
                let edge = two_fs * (PI * f / fs).tan();
                let eps = (10f64.powf(r / 10.0) - 1.0).sqrt();
                let chebyshev = |x: f64| {
                    if x <= 1.0 {
                        (n as f64 * x.acos()).cos()
                    } else {
                        (n as f64 * x.acosh()).cosh()
                    }
                };
                for x in [0.0, 0.3, 1.0, 2.0] {
                    let h = warped
                        .response_at_s(Complex64::new(0.0, x * edge))
                        .norm_sqr();
                    let want = 1.0 / (1.0 + eps * eps * chebyshev(x).powi(2));
                    assert!(
                        (h - want).abs() <= 1e-9 * want,
                        "n {n} r {r} x {x}: {h} vs {want}"
                    );
                }
                assert!(warped.poles.iter().all(|p| p.re < 0.0));
            }
        }
    }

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
