//! Discrete modal model and LQ estimator (paper Eq. 4.6–4.11; docs/conventions.md, "Estimator").

mod common;

use common::generate;
use modalgen::estimator::{self, zoh_mode_block};
use modalgen::numerics;
use nalgebra::DMatrix;
use num_complex::Complex64;

#[test]
fn zoh_closed_form_matches_the_matrix_exponential() {
    // Van Loan: exp([[A, b], [0, 0]] T) = [[e^{AT}, Γ], [0, 1]], here with nalgebra's Padé exp,
    // at a sample rate low enough that nothing in the comparison cancels.
    for (omega, zeta, t) in [
        (2.0 * std::f64::consts::PI * 0.65, 0.001, 0.05),
        (30.0, 0.3, 0.01),
        (5.0, 0.0, 0.2),
    ] {
        let aug = DMatrix::from_row_slice(
            3,
            3,
            &[
                0.0,
                1.0,
                0.0,
                -omega * omega,
                -2.0 * zeta * omega,
                1.0,
                0.0,
                0.0,
                0.0,
            ],
        ) * t;
        let e = aug.exp();
        let (phi_mi, gamma) = zoh_mode_block(omega, zeta, t);
        for r in 0..2 {
            for c in 0..2 {
                let want = e[(r, c)] - if r == c { 1.0 } else { 0.0 };
                assert!(
                    (phi_mi[r][c] - want).abs() < 1e-13 * (1.0 + omega * omega * t),
                    "{r}{c}: {} vs {want}",
                    phi_mi[r][c]
                );
            }
            assert!(
                (gamma[r] - e[(r, 2)]).abs() < 1e-14 * t,
                "Γ{r}: {} vs {}",
                gamma[r],
                e[(r, 2)]
            );
        }
    }
    // At 16384 Hz the η entry of Γ is ≈ T²/2 and must keep its relative digits:
    // Γ₁ = ∫ e^{−aτ} sin(ω_d τ)/ω_d dτ = T²/2 − aT³/3 + (4a² − ω²) T⁴/24 + O(T⁵), a = ζω.
    let (omega, zeta, t) = (2.0 * std::f64::consts::PI * 0.65, 0.001, 1.0 / 16384.0);
    let (phi_mi, gamma) = zoh_mode_block(omega, zeta, t);
    let a = zeta * omega;
    let series =
        t * t / 2.0 - a * t.powi(3) / 3.0 + (4.0 * a * a - omega * omega) * t.powi(4) / 24.0;
    assert!(
        (gamma[0] - series).abs() < 1e-11 * series,
        "{} vs {series}",
        gamma[0]
    );
    // e^{AT} − I, η row: −ω²T²/2 + O(T³) keeps its digits too.
    let want = -omega * omega * t * t / 2.0;
    assert!((phi_mi[0][0] - want).abs() < 1e-6 * want.abs());
}

#[test]
fn dare_residual_stability_and_gains_on_every_shipped_design() {
    for name in &common::shipped() {
        let g = generate(name);
        let e = &g.estimator;
        println!(
            "{name}: DARE residual {:.2e} in {} doubling steps, max |eig(A−LC)| = {:.12}, ‖L − A M‖/‖L‖ = {:.1e}",
            e.dare_relative_residual,
            e.doubling_steps,
            e.spectral_radius(),
            (&e.l - &e.model.a * &e.m).norm() / e.l.norm()
        );
        assert!(e.dare_relative_residual < 1e-10, "{name}");
        // The residual the estimator reports is recomputed here from its definition.
        let r = estimator::filter_dare_residual(&e.model.a, &e.model.c, &e.q1, &e.q2, &e.p);
        assert!(r < 1e-10);
        assert!(e.spectral_radius() < 1.0);
        // Recompute the poles from F itself (not F − I) as an independent check.
        let direct = numerics::eigenvalues(&e.f()).unwrap();
        assert!(numerics::spectral_radius(&direct) < 1.0);
        assert!(
            (&e.l - &e.model.a * &e.m).norm() <= 1e-12 * e.l.norm(),
            "{name}: L ≠ A M"
        );
        // P symmetric positive definite.
        assert!((&e.p - e.p.transpose()).amax() <= 1e-12 * e.p.amax());
        assert!(numerics::cholesky_lower(&e.p).is_ok());
    }
}

#[test]
fn estimator_poles_equal_the_stable_eigenvalues_of_the_symplectic_pencil() {
    // Second algorithm: for the filter DARE, the dual control pencil
    // [[Aᵀ, 0], [−Q1, I]] − λ [[I, G], [0, A]], G = Cᵀ Q2⁻¹ C, has the closed-loop poles
    // eig(A − L C) as its eigenvalues inside the unit circle (QZ, no Riccati solution used).
    let g = generate("triple_xp");
    let e = &g.estimator;
    let n = e.model.state_count();
    let at = e.model.a.transpose();
    let gm = e.model.c.transpose() * e.q2.clone().try_inverse().unwrap() * &e.model.c;
    let mut l = DMatrix::zeros(2 * n, 2 * n);
    l.view_mut((0, 0), (n, n)).copy_from(&at);
    l.view_mut((n, 0), (n, n)).copy_from(&(-&e.q1));
    l.view_mut((n, n), (n, n)).fill_with_identity();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).fill_with_identity();
    m.view_mut((0, n), (n, n)).copy_from(&gm);
    m.view_mut((n, n), (n, n)).copy_from(&e.model.a);
    let mut stable: Vec<Complex64> = numerics::finite_pencil_eigenvalues(&l, &m)
        .unwrap()
        .into_iter()
        .filter(|z| z.norm() < 1.0)
        .collect();
    assert_eq!(stable.len(), n);
    numerics::sort_complex(&mut stable);
    let mut worst = 0.0f64;
    for p in &e.poles {
        let nearest = stable
            .iter()
            .map(|s| (s - p).norm())
            .fold(f64::INFINITY, f64::min);
        // Relative to the distance from z = 1 (the poles sit ~1e-4 from it).
        worst = worst.max(nearest / (p - 1.0).norm());
    }
    println!(
        "triple_xp: estimator poles vs symplectic-pencil QZ: worst relative distance {worst:.1e}"
    );
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn weights_are_continuous_time_intensities() {
    // Q1 = Q1c·T, Q2 = R1·diag(r)/T (docs/method.md, "The estimator weights").
    let g = generate("triple_xp");
    let t = 1.0 / g.design.sample_rate_hz;
    let r1 = g.design.estimator.measurement_weight;
    assert_eq!(g.design.estimator.measurement_ratios, vec![1.0, 500.0]);
    assert!((g.estimator.q1[(0, 0)] - t).abs() < 1e-20);
    assert!((g.estimator.q2[(0, 0)] - r1 / t).abs() < 1e-9 * r1 / t);
    assert!((g.estimator.q2[(1, 1)] - r1 * 500.0 / t).abs() < 1e-9 * r1 * 500.0 / t);
}

/// The coefficient file's `estimator.a_minus_identity` lets a reader re-derive the plant and
/// estimator poles to full precision. The decay rate per sample, 1 − |z| = −(2 Re δ + |δ|²) /
/// (1 + |1 + δ|) with δ = z − 1, is ~2.5e-7 for the plant's ζ = 0.001 modes; from the rounded
/// `a` (diagonal 1 − 3e-8 … 1e-5, one ulp = 1.1e-16) it was off by 7.6e-11 relative when
/// measured, from `a_minus_identity` by 1.9e-15.
#[test]
fn coefficient_file_a_minus_identity_reproduces_the_poles() {
    let g = generate("triple_xp");
    let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
    let step = modalgen::fixed::StepCheck::skipped(&g, &cfg).expect("fixed point");
    let text = modalgen::emit::coefficients_json(&g, &step, "examples/designs/triple_xp.json")
        .expect("json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("parse");
    let matrix = |name: &str| {
        let rows = v["estimator"][name].as_array().expect(name);
        let r = rows.len();
        let c = rows[0].as_array().unwrap().len();
        DMatrix::from_fn(r, c, |i, j| rows[i][j].as_f64().unwrap())
    };
    let (a, ami, c, l) = (
        matrix("a"),
        matrix("a_minus_identity"),
        matrix("c"),
        matrix("l"),
    );
    let n = a.nrows();
    let a_offset = &a - DMatrix::<f64>::identity(n, n); // exact (Sterbenz)
    assert!(
        (&a_offset - &ami).amax() <= f64::EPSILON,
        "a = I + (A − I), rounded once"
    );
    // Decay rates 1 − |z| of eig(offset matrix) + 1, sorted.
    let decay = |m: &DMatrix<f64>| {
        let mut d: Vec<f64> = numerics::eigenvalues(m)
            .unwrap()
            .into_iter()
            .map(|delta| {
                -(2.0 * delta.re + delta.norm_sqr())
                    / (1.0 + (Complex64::new(1.0, 0.0) + delta).norm())
            })
            .collect();
        d.sort_by(f64::total_cmp);
        d
    };
    let worst = |x: &[f64], r: &[f64]| {
        x.iter()
            .zip(r)
            .map(|(x, r)| (x - r).abs() / r.abs())
            .fold(0.0f64, f64::max)
    };
    // Estimator: against modalgen's own F − I (not serialised).
    let est_reference = decay(&g.estimator.f_minus_identity);
    let est_exact = worst(&decay(&(&ami - &l * &c)), &est_reference);
    let est_rounded = worst(&decay(&(&a_offset - &l * &c)), &est_reference);
    // Plant: against the closed form 1 − e^{−ζωT} per mode.
    let t = 1.0 / g.design.sample_rate_hz;
    let mut plant_reference: Vec<f64> = (0..g.modes.len())
        .flat_map(|i| {
            let w = 2.0 * std::f64::consts::PI * g.modes.frequency_hz(i);
            let x = -(-g.design.modal_damping_ratio * w * t).exp_m1();
            [x, x]
        })
        .collect();
    plant_reference.sort_by(f64::total_cmp);
    let plant_exact = worst(&decay(&ami), &plant_reference);
    let plant_rounded = worst(&decay(&a_offset), &plant_reference);
    println!(
        "decay rate 1 − |z|, worst relative error: plant from a_minus_identity {plant_exact:.2e}, \
         from a {plant_rounded:.2e}; estimator from a_minus_identity {est_exact:.2e}, from a \
         {est_rounded:.2e}"
    );
    assert!(
        plant_exact < 1e-12 && est_exact < 1e-12,
        "{plant_exact} {est_exact}"
    );
}
