//! Self-checks of a generation, each comparing two independent computations (reported in
//! report.md and asserted by the tests).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::banks::{Bank, Channel, Role};
use crate::discrete::ZZpk;
use crate::pipeline::Generated;
use crate::realise;
use crate::sos::Cascade;

/// 200 log-spaced frequencies from 0.01 Hz to 0.45·fs (the bank-check grid).
pub fn check_frequencies(sample_rate_hz: f64) -> Vec<f64> {
    let (lo, hi) = (0.01f64.ln(), (0.45 * sample_rate_hz).ln());
    (0..200)
        .map(|k| (lo + (hi - lo) * k as f64 / 199.0).exp())
        .collect()
}

#[derive(Clone, Debug)]
pub struct BankCheck {
    pub name: String,
    /// max over the grid of |H_sos − H_ref| / |H_ref|.
    pub worst_relative_error: f64,
    pub worst_frequency_hz: f64,
}

#[derive(Clone, Debug)]
pub struct Checks {
    /// max |ΦᵀMΦ − I|.
    pub mass_orthonormality: f64,
    /// max |ΦᵀKΦ − Ω²| / max ω².
    pub stiffness_diagonality: f64,
    /// ‖L − A M‖_F / ‖L‖_F.
    pub predictor_filter_gain_mismatch: f64,
    /// Per bank: SOS cascade against its origin (estimator banks: the state-space channel;
    /// controllers and classic filters: the z-plane zpk before grouping).
    pub banks: Vec<BankCheck>,
    /// max over the grid of ‖K_banks − K_direct‖_F / ‖K_direct‖_F (y → u).
    pub assembled_relative_error: f64,
    /// Spectral radius of the controller on its own, loop open (`realise::controller_alone`).
    pub controller_alone_spectral_radius: f64,
    /// Spectral radius of the controller with outputs off, fed the applied drive (0)
    /// (`realise::outputs_off_spectral_radius`).
    pub outputs_off_spectral_radius: f64,
}

/// `gain · Π(1 − z_k z⁻¹)/Π(1 − p_k z⁻¹)` at `z⁻¹ = 1 + w`, each factor as
/// `(1 − r) − r w` so that nothing cancels for roots near z = 1.
fn zzpk_response(z: &ZZpk, frequency_hz: f64, fs: f64) -> Complex64 {
    let w = crate::sos::w_at(frequency_hz, fs);
    let factor = |r: &Complex64| (1.0 - r) - r * w;
    let num = z
        .zeros
        .iter()
        .fold(Complex64::new(z.gain, 0.0), |a, r| a * factor(r));
    z.poles.iter().fold(num, |a, r| a / factor(r))
}

pub fn run(g: &Generated) -> Checks {
    let (mass_orthonormality, stiffness_diagonality) = mode_identities(g);
    let est = &g.estimator;
    let predictor_filter_gain_mismatch = (&est.l - &est.model.a * &est.m).norm() / est.l.norm();
    let freqs = check_frequencies(g.design.sample_rate_hz);
    let banks = g
        .controller
        .banks
        .iter()
        .map(|b| bank_check(g, b, &freqs))
        .collect();
    let cascades = g.controller_cascades();
    let alone = realise::controller_alone(est, &cascades, &g.controller.drive);
    let controller_alone_spectral_radius = realise::closed_loop_poles(&alone)
        .map(|p| crate::numerics::spectral_radius(&p))
        .unwrap_or(f64::NAN);
    Checks {
        controller_alone_spectral_radius,
        outputs_off_spectral_radius: realise::outputs_off_spectral_radius(&g.controller),
        mass_orthonormality,
        stiffness_diagonality,
        predictor_filter_gain_mismatch,
        banks,
        assembled_relative_error: assembled_error(g, &cascades, &freqs),
    }
}

/// max |ΦᵀMΦ − I| and max |ΦᵀKΦ − Ω²| / ω²max.
fn mode_identities(g: &Generated) -> (f64, f64) {
    let phi = &g.modes.shapes;
    let ptmp = phi.transpose() * &g.plant.mass * phi;
    let n = ptmp.nrows();
    let mass_orthonormality = (ptmp - DMatrix::<f64>::identity(n, n)).amax();
    let w2: Vec<f64> = g.modes.frequencies_rad_s.iter().map(|w| w * w).collect();
    let w2max = w2.iter().fold(0.0f64, |m, v| m.max(*v));
    let ptkp =
        phi.transpose() * &g.plant.stiffness * phi - DMatrix::from_diagonal(&w2.clone().into());
    (mass_orthonormality, ptkp.amax() / w2max)
}

/// The response a bank must have: its estimator channel in state space, its modal
/// controller's or classic entry's z-plane zpk. NaN when a classic entry has no reference
/// (the row stays, reported, never skipped).
fn bank_reference<'a>(g: &'a Generated, b: &Bank) -> Box<dyn Fn(f64) -> Complex64 + 'a> {
    let fs = g.design.sample_rate_hz;
    match b.role {
        Role::EstimatorSensor | Role::EstimatorDrive => {
            let ch = Channel::of_estimator(&g.estimator, b.role, b.output_index, b.input_index);
            Box::new(move |f| {
                ch.response(crate::sos::z_minus_one_at(f, fs))
                    .unwrap_or(Complex64::new(f64::NAN, 0.0))
            })
        }
        Role::ModalController => {
            let z = g.controllers[b.output_index].clone();
            Box::new(move |f| zzpk_response(&z, f, fs))
        }
        Role::Classic => {
            let k = g
                .design
                .classic
                .iter()
                .position(|c| Some(&c.design) == b.design.as_ref());
            let z = k.and_then(|k| {
                crate::discrete::foton_bilinear(&g.design.classic[k].filter, fs).ok()
            });
            match z {
                Some(z) => Box::new(move |f| zzpk_response(&z, f, fs)),
                None => Box::new(|_| Complex64::new(f64::NAN, 0.0)),
            }
        }
    }
}

/// The bank's SOS cascade against its reference on `freqs`: the worst relative error and
/// where.
fn bank_check(g: &Generated, b: &Bank, freqs: &[f64]) -> BankCheck {
    let fs = g.design.sample_rate_hz;
    let reference = bank_reference(g, b);
    let (mut worst, mut at) = (0.0f64, 0.0);
    for &f in freqs {
        let h_ref = reference(f);
        let h = b.cascade.response(f, fs);
        // A bank and reference that are both exactly zero (a modal gain of 0) agree.
        let e = if h == h_ref {
            0.0
        } else {
            (h - h_ref).norm() / h_ref.norm()
        };
        if e.is_nan() || e > worst {
            worst = e;
            at = f;
        }
    }
    BankCheck {
        name: b.name.clone(),
        worst_relative_error: worst,
        worst_frequency_hz: at,
    }
}

/// The assembled controller y → u against the state-space estimator + controllers: the
/// worst relative error on `freqs` (infinite where either cannot be computed).
fn assembled_error(g: &Generated, cascades: &[Cascade], freqs: &[f64]) -> f64 {
    let mut worst = 0.0f64;
    for &f in freqs {
        let k_banks = g.controller.response(f);
        let k_direct = realise::direct_response(&g.estimator, cascades, &g.controller.drive, f);
        let e = match (k_banks, k_direct) {
            (Some(a), Some(b)) => (&a - &b).norm() / b.norm(),
            _ => f64::INFINITY,
        };
        if e.is_nan() || e > worst {
            worst = e;
        }
    }
    worst
}

impl Checks {
    pub fn worst_bank(&self) -> Option<&BankCheck> {
        self.banks
            .iter()
            .fold(None, |best: Option<&BankCheck>, b| match best {
                Some(x) if x.worst_relative_error >= b.worst_relative_error => Some(x),
                _ => Some(b),
            })
    }
}
