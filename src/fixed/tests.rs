use super::*;

#[test]
fn rounding_is_half_away_from_zero() {
    assert_eq!(round_shift(5, 1), 3); // 2.5 → 3
    assert_eq!(round_shift(-5, 1), -3); // −2.5 → −3
    assert_eq!(round_shift(7, 2), 2); // 1.75 → 2
    assert_eq!(round_shift(-6, 2), -2); // −1.5 → −2
    assert_eq!(round_shift(-5, 2), -1); // −1.25 → −1
    assert_eq!(round_shift(3, -2), 12);
    assert_eq!(round_shift(1 << 100, 127), 0);
    assert_eq!(round_shift(i128::MAX / 2, -4), i128::MAX);
    assert_eq!(round_shift(-(i128::MAX / 2), -4), -i128::MAX);
}

/// The right shift equals the definition (round half away from zero, by the sign-split
/// formula) on edge cases and on 200 000 pseudo-random products of the sizes the banks
/// form.
#[test]
fn rounding_equals_the_definition_on_bank_sized_products() {
    let definition = |x: i128, k: u32| {
        let half = 1i128 << (k - 1);
        if x >= 0 {
            (x + half) >> k
        } else {
            -((half - x) >> k)
        }
    };
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut cases: Vec<(i128, i32)> = Vec::new();
    for k in [1, 2, 31, 62, 63, 64, 100, 126] {
        for x in [
            0i128,
            1,
            -1,
            2,
            -2,
            3,
            -3,
            1 << 40,
            -(1 << 40),
            (1 << 94) - 1,
            -(1 << 94),
        ] {
            cases.push((x, k));
            cases.push((x + (1i128 << (k - 1)), k));
            cases.push((x - (1i128 << (k - 1)), k));
        }
    }
    for _ in 0..200_000 {
        let m = i128::from(next() as i32);
        let v = i128::from(next() as i64);
        let k = (next() % 126 + 1) as i32;
        cases.push((m * v, k));
    }
    for (x, k) in cases {
        assert_eq!(round_shift(x, k), definition(x, k as u32), "{x} >> {k}");
    }
}

#[test]
fn saturation_never_wraps() {
    let mut sat = 0;
    assert_eq!(sat64(i128::from(i64::MAX) + 1, &mut sat), i64::MAX);
    assert_eq!(sat64(i128::from(i64::MIN) - 1, &mut sat), i64::MIN);
    assert_eq!(sat_to(1 << 40, 1000, &mut sat), 1000);
    assert_eq!(sat_to(-(1 << 40), 1000, &mut sat), -1000);
    assert_eq!(sat_to(999, 1000, &mut sat), 999);
    assert_eq!(sat, 4);
}

#[test]
fn coefficients_keep_b_minus_1_significant_bits_at_any_magnitude() {
    for bits in [16, 24, 32] {
        for c in [1.0, -2.0, 1.999_999, -1e-10, 3.7e-9, 0.5, -0.75, 6.1e-8] {
            let q = Coef::quantise(c, bits);
            let top = 1i64 << (bits - 1);
            assert!(i64::from(q.m).abs() < top && i64::from(q.m).abs() >= top / 2);
            let rel = (q.value() - c).abs() / c.abs();
            assert!(rel <= 2f64.powi(1 - bits as i32), "{c} {bits}: {rel}");
        }
    }
    assert_eq!(Coef::quantise(0.0, 16), Coef { m: 0, s: 0 });
}

#[test]
fn time_constant_of_a_pole_near_one() {
    // A real pole at 1 − 1e-5: τ = −1/ln(1 − 1e-5) ≈ 1e5 samples.
    let s = Sos {
        a1: -(1.0 - 1e-5),
        a2: 0.0,
        b1: 0.0,
        b2: 0.0,
    };
    let tau = slowest_time_constant(&[s]);
    assert!((tau - 99_999.5).abs() < 1.0, "{tau}");
    // A pair with |p|² = a2 = 1 − 2e-4: τ = −2/ln(a2) ≈ 1e4.
    let pair = Sos {
        a1: -1.99,
        a2: 1.0 - 2e-4,
        b1: 0.0,
        b2: 0.0,
    };
    let tau = slowest_time_constant(&[pair]);
    assert!((tau - 9999.5).abs() < 1.0, "{tau}");
}

/// Brute-force Σ|s_m| of the section recurrence over `n` terms (a lower bound of the
/// infinite sum, equal to it up to the neglected tail).
fn brute(a1: f64, a2: f64, s0: f64, s1: f64, n: usize) -> f64 {
    let (mut x0, mut x1, mut sum) = (s0, s1, s0.abs() + s1.abs());
    for _ in 2..n {
        let x2 = -a1 * x1 - a2 * x0;
        sum += x2.abs();
        (x0, x1) = (x1, x2);
    }
    sum
}

fn sos(a1: f64, a2: f64) -> Sos {
    Sos {
        a1,
        a2,
        b1: 0.0,
        b2: 0.0,
    }
}

#[test]
fn recurrence_bound_against_closed_forms() {
    // A real pole p: s_m = p^m, Σ = 1/(1 − p) exactly; the modal bound is exact.
    let p = 1.0 - 3e-5;
    let poles = SectionPoles::of(&sos(-p, 0.0));
    let b = recurrence_l1_bound(&poles, 1.0, p);
    let exact = 1.0 / (1.0 - p);
    assert!(b >= exact && b <= exact * (1.0 + 1e-8), "{b} vs {exact}");
    // A repeated real pole: s_m = (m + 1) p^m, Σ = 1/(1 − p)²; only the generic bound
    // applies, (1 + 2p²)/(1 − p)², within a factor 3.
    let p = 0.999;
    let poles = SectionPoles::of(&sos(-2.0 * p, p * p));
    let b = recurrence_l1_bound(&poles, 1.0, 2.0 * p);
    let exact = 1.0 / ((1.0 - p) * (1.0 - p));
    assert!(b >= exact && b <= 3.0 * exact, "{b} vs {exact}");
    // A lightly damped pair r e^{±iθ} (2 Hz at 16384 Hz, |z| = 1 − 1e-4): the sum of
    // |r^m cos(mθ)| is (2/π)/(1 − r) to within a few per cent; the bound 1/(1 − r)
    // is above it and within π/2 (+2 %).
    let (r, th) = (1.0 - 1e-4, 2.0 * std::f64::consts::PI * 2.0 / 16384.0);
    let (a1, a2) = (-2.0 * r * th.cos(), r * r);
    let poles = SectionPoles::of(&sos(a1, a2));
    let (s0, s1) = (1.0, r * th.cos());
    let b = recurrence_l1_bound(&poles, s0, s1);
    let sum = brute(a1, a2, s0, s1, 400_000);
    let ratio = b / sum;
    assert!(
        (1.0..=std::f64::consts::FRAC_PI_2 * 1.02).contains(&ratio),
        "{b} vs {sum}: {ratio}"
    );
    // Two distinct real poles with a cancelling start: still an upper bound.
    let (p1, p2) = (0.9999, 0.99);
    let poles = SectionPoles::of(&sos(-(p1 + p2), p1 * p2));
    for (s0, s1) in [(1.0, 0.5), (0.0, 1.0), (1.0, -1.0), (-2.0, 1.9999)] {
        let b = recurrence_l1_bound(&poles, s0, s1);
        let sum = brute(-(p1 + p2), p1 * p2, s0, s1, 400_000);
        assert!(b >= sum && b <= 2.0 * sum, "{s0} {s1}: {b} vs {sum}");
    }
    // Unstable: no finite bound.
    let poles = SectionPoles::of(&sos(-2.0, 1.0));
    assert_eq!(recurrence_l1_bound(&poles, 1.0, 1.0), f64::INFINITY);
}

#[test]
fn l1_bounds_of_every_triple_xp_bank_hold_and_are_tight() {
    // The bound from a head of three time constants + analytic tail, against the same
    // computation over 30 time constants (its tail bound is below 1e-9 of the sum: the
    // true norm). Measured on triple_xp: at most 26 % above (a third of a bit of
    // headroom); with a head of one time constant it would be up to 4500×, with five
    // 0.4 %.
    let text = include_str!("../../examples/designs/triple_xp.json");
    let d = crate::design::parse(text, "examples/designs/triple_xp.json").unwrap();
    let g = crate::pipeline::generate(&d, Default::default()).unwrap();
    let layout = Layout::new(&g.controller);
    let mut worst = (0.0f64, String::new());
    for b in &layout.banks {
        let c = Cascade {
            gain: b.gain,
            sections: b.sos.clone(),
        };
        let tau = slowest_time_constant(&c.sections);
        let head = l1_head(tau);
        let long = samples_for(tau, 30.0);
        for form in [Form::OffsetBiquad, Form::Direct] {
            let bound = l1_norms(&c, form, head);
            let truth = l1_norms(&c, form, long);
            for (i, (bd, tr)) in bound.iter().zip(&truth).enumerate() {
                for (x, y) in [(bd.0, tr.0), (bd.1, tr.1)] {
                    // The long run's own tail bound is below 1e-9 of it.
                    assert!(x >= y * (1.0 - 1e-9), "{} {form:?} {i}: {x} < {y}", b.name);
                    let ratio = x / y;
                    if ratio > worst.0 {
                        worst = (ratio, format!("{} {form:?} section {}", b.name, i + 1));
                    }
                }
            }
        }
    }
    println!("worst ℓ1 bound / true norm: {:.4} ({})", worst.0, worst.1);
    assert!(worst.0 < 1.5, "{worst:?}");
}
