//! Per-mode controllers and the force map (paper §4.1 and §6,
//! docs/conventions.md#modal-controller-and-drive-matrix).
//!
//! Mode i: `C_i(s) = g_i · s / (s²/ω_p² + s/(Q_p ω_p) + 1)`, `ω_p = ρ_i ω_i`: a zero at 0 Hz
//! (phase lead, AC coupling) and a pole pair at ρ_i times the mode frequency. Input: the
//! estimated modal displacement η̂_i; output: the modal force f_i. Drives `u = −T f`.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::design::{ForceMap, ModeControl};
use crate::numerics::NumericsError;
use crate::zpk::SZpk;

/// `C_i(s)` as an s-plane zpk: `g ω_p² s / (s² + (ω_p/Q) s + ω_p²)`, poles
/// `ω_p (−1/(2Q) ± √(1/(4Q²) − 1))` (complex for Q > ½).
pub fn modal_controller(mode_frequency_rad_s: f64, control: &ModeControl) -> SZpk {
    let wp = control.pole_ratio * mode_frequency_rad_s;
    let half_bw = 1.0 / (2.0 * control.pole_q);
    let disc = half_bw * half_bw - 1.0;
    let poles = if disc < 0.0 {
        let im = (-disc).sqrt();
        vec![
            Complex64::new(-wp * half_bw, wp * im),
            Complex64::new(-wp * half_bw, -wp * im),
        ]
    } else {
        // Real pair; the product of the roots is ω_p², written so the small root keeps digits.
        let big = -wp * (half_bw + disc.sqrt());
        vec![Complex64::new(big, 0.0), Complex64::new(wp * wp / big, 0.0)]
    };
    SZpk {
        zeros: vec![Complex64::new(0.0, 0.0)],
        poles,
        gain: control.gain * wp * wp,
    }
}

/// The factors of mode i's whole controller, in the order foton discretises them: C_i(s)
/// ([`modal_controller`]), then the factors of the mode's `extra` shaping, if any.
pub fn controller_factors(mode_frequency_rad_s: f64, control: &ModeControl) -> Vec<SZpk> {
    let mut factors = vec![modal_controller(mode_frequency_rad_s, control)];
    if let Some(extra) = &control.extra {
        factors.extend(extra.factors.iter().cloned());
    }
    factors
}

/// The drive matrix `−T` (actuators × modes), `u = −T f`:
/// `transpose`: `T = B_mᵀ`; `pseudo_inverse`: `T = pinv(B_m)` (SVD, singular values below
/// 1e-12·σ_max treated as zero).
pub fn drive_matrix(
    modal_input: &DMatrix<f64>,
    map: ForceMap,
) -> Result<DMatrix<f64>, NumericsError> {
    let t = match map {
        ForceMap::Transpose => modal_input.transpose(),
        ForceMap::PseudoInverse => crate::numerics::pseudo_inverse(modal_input, 1e-12)
            .map_err(|e| NumericsError(format!("pseudo-inverse of B_m failed: {}", e.0)))?,
    };
    Ok(-t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_matches_its_defining_formula() {
        let c = ModeControl {
            gain: 3.0,
            pole_ratio: 2.0,
            pole_q: std::f64::consts::FRAC_1_SQRT_2,
            extra: None,
            settling_exempt: None,
        };
        let w = 2.0 * std::f64::consts::PI * 0.65;
        let z = modal_controller(w, &c);
        let s = Complex64::new(0.0, 1.7);
        let wp = 2.0 * w;
        let formula = 3.0 * s / (s * s / (wp * wp) + s / (c.pole_q * wp) + 1.0);
        let zpk = z.gain * (s - z.zeros[0]) / ((s - z.poles[0]) * (s - z.poles[1]));
        assert!((zpk - formula).norm() < 1e-14 * formula.norm());
        // Overdamped case: real poles, same formula.
        let c2 = ModeControl {
            pole_q: 0.3,
            ..c.clone()
        };
        let z2 = modal_controller(w, &c2);
        let f2 = 3.0 * s / (s * s / (wp * wp) + s / (0.3 * wp) + 1.0);
        let r2 = z2.gain * s / ((s - z2.poles[0]) * (s - z2.poles[1]));
        assert!((r2 - f2).norm() < 1e-14 * f2.norm());
    }

    #[test]
    fn pseudo_inverse_map_inverts_a_square_input() {
        let b = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.5, 3.0]);
        let d = drive_matrix(&b, ForceMap::PseudoInverse).unwrap();
        let prod = &b * &d;
        assert!((prod + DMatrix::identity(2, 2)).norm() < 1e-14);
    }
}
