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

/// A real estimator bank (triple_xp's first, 6 sections with poles within 1.5e-5 of z = 1)
/// and a controller bank, in fixed point.
fn triple_xp_banks(bits: u32, form: Form) -> Vec<(FixedBank, Cascade)> {
    let text = include_str!("../../examples/designs/triple_xp.json");
    let d = crate::design::parse(text, "examples/designs/triple_xp.json").unwrap();
    let g = crate::pipeline::generate(&d, Default::default()).unwrap();
    let layout = Layout::new(&g.controller);
    [layout.sensor_banks.start, layout.controller_banks.start]
        .iter()
        .map(|&k| {
            let b = &layout.banks[k];
            let c = Cascade {
                gain: b.gain,
                sections: b.sos.clone(),
            };
            (FixedBank::new(&b.name, &c, 1.0, bits, form), c)
        })
        .collect()
}

/// The paths from every node to the output, from one run of the transposed cascade, against
/// a second algorithm: a unit injected into the node of the stored recursion itself and its
/// response summed over 40 time constants.
#[test]
fn transposed_paths_equal_the_responses_to_an_injection() {
    let mut worst = (0.0f64, 0.0f64);
    for (bank, _) in triple_xp_banks(32, Form::OffsetBiquad) {
        let sections: Vec<shadow::ShadowSection> = bank
            .sections
            .iter()
            .map(shadow::ShadowSection::of)
            .collect();
        let maps: Vec<SectionMap> = sections.iter().map(SectionMap::read).collect();
        let p = paths(&maps, samples_for(bank.time_constant, 5.0));
        let long = samples_for(bank.time_constant, 40.0);
        // Inject at section k: into state entry `entry`, or at its output node (None).
        let direct = |k: usize, entry: Option<usize>| {
            let mut st = vec![[0.0f64; 2]; sections.len()];
            let mut sum = 0.0;
            for n in 0..long {
                let mut v = 0.0;
                for (i, (s, x)) in sections.iter().zip(&mut st).enumerate() {
                    v = s.step(x, v);
                    if n == 0 && i == k {
                        match entry {
                            Some(j) => x[j] += 1.0,
                            None => v += 1.0,
                        }
                    }
                }
                sum += v.abs();
            }
            sum
        };
        for k in 0..sections.len() {
            let out = direct(k, None);
            let state = direct(k, Some(0)).max(direct(k, Some(1)));
            for (what, bound, truth) in [("output", p.output[k], out), ("state", p.state[k], state)]
            {
                let ratio = bound / truth;
                let w = if what == "output" {
                    &mut worst.0
                } else {
                    &mut worst.1
                };
                *w = w.max(ratio);
                assert!(
                    ratio >= 1.0 - 1e-9,
                    "{} section {k} {what}: {bound} < {truth}",
                    bank.name
                );
            }
        }
    }
    // The tails of the transposed cascade are bounded section by section (as in
    // `l1_norms`): measured at most 1.026× the true norm on the output paths and 4.78× on
    // the state paths (whose tails pass every downstream section's bound); the state paths
    // carry rounding ~2^−62 of a node's scale, so their slack costs nothing visible.
    println!(
        "worst path bound / injected response: output nodes {:.3}, states {:.3}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1.1 && worst.1 < 6.0, "{worst:?}");
}

/// The stored recursion evaluated accurately in f64: the offset structure (its pole offsets
/// are the stored values themselves, or `2 + a1` and `1 + a1 + a2` of the stored direct-form
/// values, exact in f64), whatever form the bank uses. (Direct form II in f64 would itself
/// lose ~1e-10 of the output to rounding near z = 1, more than the integer code's rounding.)
fn accurate_shadow(bank: &FixedBank) -> Vec<Sos> {
    bank.sections
        .iter()
        .map(|s| {
            let [c0, c1, c2, c3] = s.coefs().map(Coef::value);
            match s {
                FixedSection::Offset { .. } => {
                    // α = −(2 + a1), β = −(1 + a1 + a2), γ = b1 − a1, ν = 1 + b1 + b2.
                    let a1 = -c0 - 2.0;
                    let a2 = -c1 - 1.0 - a1;
                    let b1 = c2 + a1;
                    Sos {
                        a1,
                        a2,
                        b1,
                        b2: c3 - 1.0 - b1,
                    }
                }
                FixedSection::Direct { .. } => Sos {
                    a1: c0,
                    a2: c1,
                    b1: c2,
                    b2: c3,
                },
            }
        })
        .collect()
}

/// The rounding bound holds for any input: the integer bank against its stored recursion
/// evaluated accurately, driven by a pseudo-random walk within full scale, at every sample;
/// and it is not vacuous (within 20× of the largest difference seen).
#[test]
fn the_rounding_bound_holds_for_arbitrary_inputs() {
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for bits in [32, 20] {
        for form in [Form::OffsetBiquad, Form::Direct] {
            for (bank, _) in triple_xp_banks(bits, form) {
                let r = bank_rounding(&bank, samples_for(bank.time_constant, 5.0));
                if !r.output.is_finite() {
                    continue; // a 20-bit direct form may be unstable: no bound claimed
                }
                let exact = accurate_shadow(&bank);
                let quads: Vec<Biquad> = exact.iter().map(Biquad::from_sos).collect();
                let mut st_x = vec![[0.0f64; 2]; exact.len()];
                let mut st = bank.new_state();
                let mut sat = 0u64;
                let mut worst = 0.0f64;
                // Slow random walk within full scale (a white input would mostly excite
                // nothing near the sub-Hz poles).
                let mut level = 0.0f64;
                for _ in 0..200_000 {
                    level = (level + 0.01 * next()).clamp(-0.9, 0.9);
                    let counts = bank.input_counts(level);
                    let x = f64::from(counts) * 2f64.powi(bank.input_exp);
                    let mut y = bank.gain.value() * x;
                    for (q, s) in quads.iter().zip(&mut st_x) {
                        y = q.step(s, y);
                    }
                    let yi = bank.output_value(bank.step(&mut st, counts, &mut sat));
                    worst = worst.max((yi - y).abs());
                }
                assert_eq!(sat, 0, "{}", bank.name);
                println!(
                    "{} {bits} bits {form:?}: rounding bound {:.3e}, largest seen {:.3e}",
                    bank.name, r.output, worst
                );
                assert!(
                    worst <= r.output * (1.0 + 1e-6),
                    "{} {bits} {form:?}: {worst} > {}",
                    bank.name,
                    r.output
                );
                assert!(
                    r.output <= 20.0 * worst,
                    "{}: {} vs {worst}",
                    bank.name,
                    r.output
                );
            }
        }
    }
}

/// The difference recursion is the difference of the two recursions: δ against the stored
/// coefficients' shadow minus the designed bank, both run directly (at 16 bits, so that δ
/// stands well above the f64 rounding of the subtraction).
#[test]
fn the_difference_recursion_is_the_difference_of_the_recursions() {
    for form in [Form::OffsetBiquad, Form::Direct] {
        for (bank, cascade) in triple_xp_banks(16, form) {
            let mut run = delta::DeltaBank::new(&bank, &cascade);
            let stored: Vec<shadow::ShadowSection> = bank
                .sections
                .iter()
                .map(shadow::ShadowSection::of)
                .collect();
            let mut st_q = vec![[0.0f64; 2]; stored.len()];
            let quads: Vec<Biquad> = cascade.sections.iter().map(Biquad::from_sos).collect();
            let mut st_d = vec![[0.0f64; 2]; stored.len()];
            let (mut worst, mut peak) = (0.0f64, 0.0f64);
            for _ in 0..20_000 {
                let (_, dy) = run.step(0.5, 0.0);
                let mut q = bank.gain.value() * 0.5;
                for (s, x) in stored.iter().zip(&mut st_q) {
                    q = s.step(x, q);
                }
                let mut d = cascade.gain * 0.5;
                for (i, x) in st_d.iter_mut().enumerate() {
                    d = shadow_step(form, &quads[i], &cascade.sections[i], x, d);
                }
                worst = worst.max((dy - (q - d)).abs());
                peak = peak.max(dy.abs());
            }
            assert!(
                peak > 0.0 && worst <= 1e-6 * peak,
                "{} {form:?}: {worst} vs {peak}",
                bank.name
            );
        }
    }
}

/// The plain-addition path gives the saturating path's values, sample for sample (states,
/// outputs and saturation counts), at 32 and 16 bits in both forms, on inputs up to twice
/// full scale (the input clamp saturates, the sections do not).
#[test]
fn narrow_sections_step_exactly_as_the_saturating_ones() {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    };
    for bits in [32, 16] {
        for form in [Form::OffsetBiquad, Form::Direct] {
            for (bank, _) in triple_xp_banks(bits, form) {
                assert!(bank.narrow, "{} {bits} {form:?}", bank.name);
                let mut wide = bank.clone();
                wide.use_saturating_sums();
                let (mut a, mut b) = (bank.new_state(), wide.new_state());
                let (mut sa, mut sb) = (0u64, 0u64);
                for _ in 0..20_000 {
                    let x = bank.input_counts(next());
                    assert_eq!(bank.step(&mut a, x, &mut sa), wide.step(&mut b, x, &mut sb));
                    assert_eq!(a, b);
                }
                assert_eq!(sa, sb);
            }
        }
    }
}

/// A step beyond full scale: the integer bank clamps it (one saturation per sample, as
/// [`bank_step_simulated`] counts), so the bound's check fails the bank instead of
/// bounding a linear recursion the integers do not run.
#[test]
fn a_step_beyond_full_scale_is_counted_as_saturating() {
    let (bank, cascade) = triple_xp_banks(32, Form::OffsetBiquad).remove(1);
    let over = bank_step(&bank, &cascade, Role::ModalController, 1.5);
    let sim = bank_step_simulated(&bank, &cascade, Role::ModalController, 1.5);
    assert_eq!(over.saturations, sim.saturations);
    assert_eq!(over.saturations, over.samples as u64);
    assert!(!over.passes(1e-3));
    let within = bank_step(&bank, &cascade, Role::ModalController, 0.5);
    assert_eq!(within.saturations, 0);
}
