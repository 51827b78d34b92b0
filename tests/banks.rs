//! Filter banks against the state-space channels they came from, and the assembled
//! controller against the state-space estimator (docs/method.md, "The estimator as filter
//! banks").
//!
//! Figures printed here (run with `-- --show-output`) are the ones quoted in the notes.

mod common;

use common::generate;
use modalgen::banks::{Channel, Role};
use modalgen::checks::check_frequencies;
use modalgen::realise;
use modalgen::sos::{self, Cascade};
use num_complex::Complex64;

/// One ulp of x: the error of computing a coefficient from its roots and storing it as f64
/// (half an ulp from the final rounding, up to half an ulp more from the arithmetic).
fn ulp(x: f64) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let next = f64::from_bits(x.abs().to_bits() + 1);
    next - x.abs()
}

/// First-order bound on the relative response change caused by rounding every stored
/// coefficient of the cascade to f64: Σ_sections (δb1 + δb2)/|N| + (δa1 + δa2)/|D| + δg/|g|.
fn rounding_floor(c: &Cascade, w: Complex64) -> f64 {
    let quad = |c1: f64, c2: f64| {
        (Complex64::new((1.0 + c1) + c2, 0.0) + w * ((c1 + 2.0 * c2) + w * c2)).norm()
    };
    c.sections
        .iter()
        .fold(ulp(c.gain) / c.gain.abs(), |acc, s| {
            acc + (ulp(s.b1) + ulp(s.b2)) / quad(s.b1, s.b2)
                + (ulp(s.a1) + ulp(s.a2)) / quad(s.a1, s.a2)
        })
}

#[test]
fn every_estimator_bank_matches_its_state_space_channel() {
    for name in &common::shipped() {
        let g = generate(name);
        let est = &g.estimator;
        let fs = g.design.sample_rate_hz;
        let freqs = check_frequencies(fs);
        let (mut worst, mut worst_bank, mut worst_f, mut floor_at_worst) =
            (0.0f64, String::new(), 0.0, 0.0);
        let mut worst_roots = 0.0f64;
        let mut worst_excess = 0.0f64;
        let root_tolerance = 1e-8;
        for b in &g.controller.banks {
            let column = match b.role {
                Role::EstimatorSensor => est.l.column(b.input_index).into_owned(),
                Role::EstimatorDrive => est.model.b.column(b.input_index).into_owned(),
                _ => continue,
            };
            let ch = Channel::estimator(&est.f_minus_identity, b.output_index, column.clone());
            let (zeros, poles) = ch.zpk_offsets().unwrap();
            for &f in &freqs {
                // Reference: e_iᵀ z (zI − F)⁻¹ b, the definition (not the d + c(zI − F)⁻¹b
                // form the bank was built from).
                let dz = sos::z_minus_one_at(f, fs);
                let n = column.len();
                let m = nalgebra::DMatrix::from_fn(n, n, |i, j| {
                    (if i == j { dz } else { Complex64::new(0.0, 0.0) })
                        - est.f_minus_identity[(i, j)]
                });
                let x = m
                    .lu()
                    .solve(&column.map(|v| Complex64::new(v, 0.0)))
                    .unwrap();
                let h_ref = (dz + 1.0) * x[2 * b.output_index];
                let h = b.cascade.response(f, fs);
                let e = (h - h_ref).norm() / h_ref.norm();
                // The factorisation before the coefficients are rounded: d Π(1 − z_k z⁻¹)/Π(1 − p_k z⁻¹)
                // in offset form, 1 − (1 + δ)(1 + w) = −(δ + w + δw).
                let w = sos::w_at(f, fs);
                let fac = |d: &Complex64| -(d + w + d * w);
                let h_roots = zeros
                    .iter()
                    .fold(Complex64::new(ch.d, 0.0), |a, z| a * fac(z))
                    / poles
                        .iter()
                        .fold(Complex64::new(1.0, 0.0), |a, p| a * fac(p));
                worst_roots = worst_roots.max((h_roots - h_ref).norm() / h_ref.norm());
                let floor = rounding_floor(&b.cascade, w);
                worst_excess = worst_excess.max(e / (root_tolerance + floor));
                if e > worst {
                    worst = e;
                    worst_bank = b.name.clone();
                    worst_f = f;
                    floor_at_worst = floor;
                }
            }
        }
        println!(
            "{name}: estimator banks vs state space: worst relative error {worst:.2e} ({worst_bank} at {worst_f:.4} Hz, where one ulp per coefficient allows {floor_at_worst:.2e}); \
             unrounded roots {worst_roots:.2e}; worst error / (root tolerance + rounding floor) = {worst_excess:.2}"
        );
        // The poles and zeros themselves (eig(F − I), QZ on the Rosenbrock pencil, the exact
        // zero at z = 0) are accurate to better than 1e-8 …
        assert!(
            worst_roots < root_tolerance,
            "{name}: roots {worst_roots:e}"
        );
        // … and what remains is the rounding of the stored f64 coefficients: near the lightly
        // damped plant modes (ζ = 0.001, zeros ~4e-6 from the unit circle) a half-ulp change of
        // b1 or b2 moves the response by up to ~1e-7 relative on this grid.
        assert!(
            worst_excess < 1.0,
            "{name}: error exceeds the coefficient-rounding floor ({worst_excess})"
        );
        assert!(worst < 3e-7, "{name}: {worst:e}");
    }
}

#[test]
fn controller_banks_are_the_discretised_controllers() {
    // The cascade equals its z-plane zpk (before grouping) and, at low frequency where the
    // warp is negligible, the continuous C_i(jω) = g jω / (1 − ω²/ω_p² + jω/(Q ω_p)).
    let g = generate("triple_xp");
    let fs = g.design.sample_rate_hz;
    for (i, c) in g.controller_cascades().iter().enumerate() {
        let mc = g.design.control.modes[i].clone();
        let wp = mc.pole_ratio * g.modes.frequencies_rad_s[i];
        for f in [0.01, 0.1, 1.0] {
            let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
            let analog = mc.gain * s / (s * s / (wp * wp) + s / (mc.pole_q * wp) + 1.0);
            let digital = c.response(f, fs);
            // Bilinear error at f ≪ fs: O((ωT)²) relative.
            assert!(
                (digital - analog).norm() < 1e-6 * analog.norm(),
                "mode {} at {f} Hz",
                i + 1
            );
        }
    }
}

#[test]
fn assembled_controller_matches_the_state_space_estimator_and_controllers() {
    for name in &common::shipped() {
        let g = generate(name);
        let fs = g.design.sample_rate_hz;
        let cascades = g.controller_cascades();
        let mut worst = 0.0f64;
        for f in check_frequencies(fs) {
            let k_banks = g.controller.response(f).unwrap();
            let k_direct =
                realise::direct_response(&g.estimator, &cascades, &g.controller.drive, f).unwrap();
            worst = worst.max((&k_banks - &k_direct).norm() / k_direct.norm());
        }
        println!(
            "{name}: assembled controller y→u vs direct state space: worst relative error {worst:.2e}"
        );
        assert!(worst < 1e-7, "{name}: {worst:e}");
    }
}

#[test]
fn closed_loop_of_every_shipped_design_is_stable_and_contains_the_estimator_poles() {
    for name in &common::shipped() {
        let g = generate(name);
        let radius = g.closed_loop_spectral_radius();
        println!(
            "{name}: closed-loop spectral radius {radius:.12} ({} poles)",
            g.closed_loop_poles.len()
        );
        assert!(radius < 1.0, "{name}");
        // Separation principle (paper Eq. 5.6): the estimator's poles are closed-loop poles.
        for p in &g.estimator.poles {
            let nearest = g
                .closed_loop_poles
                .iter()
                .map(|q| (q - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1e-6 * (p - 1.0).norm(),
                "{name}: estimator pole {p} missing ({nearest:e})"
            );
        }
    }
}

#[test]
fn direct_form_simulation_agrees_with_the_cascade_response() {
    // Time-domain check of the foton convention: the DF-II run of a controller bank, driven by
    // a sinusoid, settles to |H| · amplitude.
    let g = generate("triple_x");
    let fs = g.design.sample_rate_hz;
    let c = &g.controller_cascades()[2];
    let f = 50.0;
    let n = (fs * 4.0) as usize;
    let x: Vec<f64> = (0..n)
        .map(|k| (2.0 * std::f64::consts::PI * f * k as f64 / fs).sin())
        .collect();
    let y = c.filter(&x);
    let tail = &y[n - (fs as usize) / 10..];
    let amp = tail.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let h = c.response(f, fs).norm();
    assert!((amp - h).abs() < 1e-3 * h, "{amp} vs {h}");
}

#[test]
fn controller_alone_growth_matches_a_simulation_of_the_emitted_banks() {
    // The report's "controller on its own" spectral radius (a small state-space model) against
    // the envelope growth of the bank-level reference simulation with the loop open.
    for name in ["triple_xp", "triple_x"] {
        let g = generate(name);
        let checks = modalgen::checks::run(&g);
        let fs = g.design.sample_rate_hz;
        let rate = checks.controller_alone_spectral_radius.ln() * fs; // 1/s
        let mut rt = modalgen::simulate::RtController::new(&g.controller);
        let ny = g.controller.sensor_count;
        let window = (5.0 * fs) as usize;
        let mut peaks = [0.0f64; 4];
        let mut y = vec![0.0; ny];
        y[0] = 1.0;
        for k in 0..4 * window {
            let u = rt.step(&y);
            y.iter_mut().for_each(|v| *v = 0.0);
            let m = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            peaks[k / window] = peaks[k / window].max(m);
        }
        let measured = (peaks[3] / peaks[2]).ln() / 5.0;
        println!(
            "{name}: controller alone: growth rate {rate:.4}/s from its poles, {measured:.4}/s simulated (5 s windows)"
        );
        // Other poles still contribute after 15 s, hence 10 %.
        assert!(
            (measured - rate).abs() < 0.1 * rate.abs(),
            "{name}: {measured} vs {rate}"
        );
    }
}
