//! foton's zpk → SOS discretisation (docs/conventions.md, "Discretisation") against reference values.
//!
//! * The four test vectors of docs/foton-file.md (each matches a real foton-written file
//!   or the GDS `foton.py` docstring), to 1e-13 relative in gain and every coefficient
//!   (exact values 0, ±1, 2: 1e-15 absolute).
//! * The "s"-plane example of docs/foton-file.md, to its printed digits.
//! * Sections copied from the real foton-written file L1ISIHAM4.txt (terrencetec/seibot,
//!   MIT; copy `tests/data/foton/L1ISIHAM4.txt`, line numbers quoted), to
//!   1e-13 relative + 5e-16 absolute (`%.16f` prints to 5e-17; foton agrees with the model
//!   to 1–2 ulp, docs/foton-file.md).
//! * Independent properties: the prewarp maps the analogue −3 dB frequency of a real pole
//!   and the peak of a resonance exactly onto the digital ones; the DC gain of "n" designs
//!   is k; the digital response equals the prewarped analogue response at the
//!   bilinear-warped frequency.
//!
//! Run with `--nocapture` to see the worst relative error per test vector.

// Reference values are copied verbatim from the sources (foton's `%.24e` gains and `%.16f`
// coefficients), digits beyond f64 included, so that they can be checked against the file.
#![allow(clippy::excessive_precision)]

use std::f64::consts::{PI, TAU};

use modalgen::discrete::{
    DiscretiseError, Improper, RootKind, ZZpk, foton_bilinear, foton_bilinear_with, foton_cascade,
    foton_cascade_factors, foton_cascade_with, foton_sections,
};
use modalgen::foton::{parse_design, parse_design_factors};
use modalgen::sos::{Cascade, Sos};
use modalgen::zpk::SZpk;
use num_complex::Complex64;

fn cascade(design: &str, fs: f64) -> Cascade {
    let s = parse_design(design).unwrap_or_else(|e| panic!("{design}: {e}"));
    foton_cascade(&s, fs).unwrap_or_else(|e| panic!("{design}: {e}"))
}

/// Compare gain and rows; returns the worst relative error over the non-exact values.
/// `exact_abs`: tolerance for expected values that are exactly 0, ±1 or 2.
fn compare(
    label: &str,
    got: &Cascade,
    gain: f64,
    rows: &[[f64; 4]],
    rel: f64,
    abs: f64,
    exact_abs: f64,
) -> f64 {
    assert_eq!(
        got.sections.len(),
        rows.len(),
        "{label}: number of sections"
    );
    let mut worst = 0.0f64;
    let mut check = |what: String, g: f64, w: f64| {
        if [0.0, 1.0, -1.0, 2.0].contains(&w) {
            assert!(
                (g - w).abs() <= exact_abs,
                "{label} {what}: {g:e} vs exact {w}"
            );
        } else {
            let e = (g - w).abs() / w.abs();
            worst = worst.max(e);
            assert!(
                (g - w).abs() <= rel * w.abs() + abs,
                "{label} {what}: {g:.17e} vs {w:.17e} (rel {e:.2e})"
            );
        }
    };
    check("gain".into(), got.gain, gain);
    for (k, (s, r)) in got.sections.iter().zip(rows).enumerate() {
        for (name, g, w) in [
            ("a1", s.a1, r[0]),
            ("a2", s.a2, r[1]),
            ("b1", s.b1, r[2]),
            ("b2", s.b2, r[3]),
        ] {
            check(format!("SOS {k} {name}"), g, w);
        }
    }
    println!("{label}: worst relative error {worst:.2e}");
    worst
}

/// A test vector of docs/foton-file.md: 1e-13 relative, exact values 1e-15 absolute.
fn test_vector(design: &str, fs: f64, gain: f64, rows: &[[f64; 4]]) -> f64 {
    compare(design, &cascade(design, fs), gain, rows, 1e-13, 0.0, 1e-15)
}

/// A section of L1ISIHAM4.txt (see the module docs for the tolerance).
fn file_section(label: &str, got: &Cascade, gain: f64, rows: &[[f64; 4]]) -> f64 {
    compare(label, got, gain, rows, 1e-13, 5e-16, 1e-15)
}

// ---------------------------------------------------------------------------------------
// Test vectors (docs/foton-file.md)
// ---------------------------------------------------------------------------------------

#[test]
fn vector_1_n_plane_two_real_zeros_pole_at_zero() {
    test_vector(
        "zpk([4;40],[0;10],1,\"n\")",
        16384.0,
        6.290589126146019e-02,
        &[[
            -1.9961723827035120,
            0.9961723827035119,
            -1.9832438497541216,
            0.9832671841798742,
        ]],
    );
}

#[test]
fn vector_1_matches_gdspy_docstring() {
    // GDSPY `foton.py` docstring, scipy sos form
    // [b0, b1, b2, 1, a1, a2] = [g, g·b1, g·b2, 1, a1, a2], printed to 8 decimals: compare to
    // half a unit in the last printed digit.
    let c = cascade("zpk([4;40],[0;10],1,\"n\")", 16384.0);
    let s = c.sections[0];
    let got = [c.gain, c.gain * s.b1, c.gain * s.b2, 1.0, s.a1, s.a2];
    let want = [
        0.06290589,
        -0.12475772,
        0.0618533,
        1.0,
        -1.99617238,
        0.99617238,
    ];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= 5e-9, "{got:?} vs {want:?}");
    }
}

#[test]
fn vector_2_pole_at_zero_and_impulse_response() {
    let design = "zpk([4],[0],4,\"n\")";
    test_vector(
        design,
        16384.0,
        1.000766794302513e+00,
        &[[-1.0, 0.0, -0.9984671945585939, 0.0]],
    );
    // GDSPY docstring impulse response: 1.00076679, 0.00153398, … (8 decimals).
    let c = cascade(design, 16384.0);
    let mut x = vec![0.0; 4];
    x[0] = 1.0;
    let y = c.filter(&x);
    assert!((y[0] - 1.00076679).abs() <= 5e-9, "{y:?}");
    assert!((y[1] - 0.00153398).abs() <= 5e-9, "{y:?}");
    // A pole at z = 1 integrates: y[n] = y[1] for n ≥ 1.
    assert!((y[2] - y[1]).abs() <= 1e-18 && (y[3] - y[1]).abs() <= 1e-18);
}

#[test]
fn vector_3_real_file_first_order() {
    // L1ISIHAM4.txt line 1805 (HAM4_CPSINF_H1 section 0; the design is written with spaces).
    test_vector(
        "zpk([1.5916], [0.1447], 30.5176, \"n\")",
        4096.0,
        2.777578901428052748912023e+00,
        &[[-0.9997780576110270, 0.0, -0.9975614917559178, 0.0]],
    );
}

#[test]
fn vector_4_f_plane_complex_pair() {
    test_vector(
        "zpk([],[-50-i*100;-50+i*100],5e5,\"f\")",
        4096.0,
        6.905298848536372061102107e-03,
        &[[-1.8309162124620628, 0.8581772396246035, 2.0, 1.0]],
    );
}

// ---------------------------------------------------------------------------------------
// The "s"-plane example (docs/foton-file.md) and further real foton-written sections
// ---------------------------------------------------------------------------------------

#[test]
fn s_plane_example_gain_to_printed_digits() {
    // docs/foton-file.md: gain 1.2206887899459e-4 (14 significant digits printed).
    let c = cascade(
        "zpk([-0.00550118],[-0.050850+i*0.279879;-0.050850-i*0.279879],1,\"s\")",
        4096.0,
    );
    assert!(
        (c.gain - 1.2206887899459e-4).abs() <= 0.5e-17,
        "{:e}",
        c.gain
    );
    // The same section in L1ISIHAM4.txt line 943 (HAM4_BLND_X_SUPERSENS7_INERT_HI section 4,
    // written with the `re+i*-im` form).
    let c2 = cascade(
        "zpk([-0.00550118],[-0.050850+i*0.279879;-0.050850+i*-0.279879],1,\"s\")",
        4096.0,
    );
    assert_eq!(c, c2);
    file_section(
        "L1ISIHAM4.txt:943 HAM4_BLND_X_SUPERSENS7_INERT_HI 4",
        &c,
        1.220688789945926860068537e-04,
        &[[
            -1.9999751663836682,
            0.9999751712066957,
            0.0000013430606214,
            -0.9999986569393786,
        ]],
    );
}

#[test]
fn real_file_single_pole_low_pass() {
    // L1ISIHAM4.txt line 1806, HAM4_CPSINF_H1 section 5: zpk([], [0.8], 1, "n").
    file_section(
        "L1ISIHAM4.txt:1806 HAM4_CPSINF_H1 5",
        &cascade("zpk([], [0.8], 1, \"n\")", 4096.0),
        6.132161274086619408285603e-04,
        &[[-0.9987735677451828, 0.0, 1.0, 0.0]],
    );
}

#[test]
fn real_file_zeros_at_exactly_nyquist() {
    // L1ISIHAM4.txt lines 2532-2535 (DESIGN, joined) and 2553-2557, HAM4_ISO_X section 1:
    // "n" zeros at +2048 and −2048 Hz at fs = 4096 map to z = −1; the real zeros pair in
    // design order (198.453 with 2048, then −2048 alone).
    let design = "zpk([0.65+i*1.12583;0.65-i*1.12583;6.68456+i*95.5936;6.68456-i*95.5936;\
                  4.7905+i*143.635;4.7905-i*143.635;198.453;2048;-2048],\
                  [24.8019-i*92.5618;24.8019+i*92.5618;70.5725+i*70.5725;70.5725-i*70.5725;\
                  16.5158+i*117.516;16.5158-i*117.516;9.58101+i*143.395;9.58101-i*143.395;0.02],\
                  -104.918,\"n\")";
    file_section(
        "L1ISIHAM4.txt:2553 HAM4_ISO_X 1",
        &cascade(design, 4096.0),
        -5.008800850113019897946742e-01,
        &[
            [
                -1.9061702414194650,
                0.9269516326111522,
                -1.9980038399257409,
                0.9980078126812409,
            ],
            [
                -1.7842076101093458,
                0.8053238954169349,
                -1.9584214306260814,
                0.9797724699527911,
            ],
            [
                -1.9186133602354516,
                0.9508479448453950,
                -1.9374731970786094,
                0.9855271838900742,
            ],
            [
                -1.9235536419811221,
                0.9712622953076732,
                0.2659932363083384,
                -0.7340067636916616,
            ],
            [-0.9999693208548519, 0.0, 1.0, 0.0],
        ],
    );
}

#[test]
fn real_file_empty_vector_element_is_skipped() {
    // L1ISIHAM4.txt lines 1228-1232 and 1246-1251, HAM4_BLND_Y_SUPERSENS4_INERT_HI section 1:
    // the zeros contain `;;`, and foton's 6 sections hold 11 zeros, none at z = 1.
    let design = "zpk([0.00142918;0.000814+i*0.002909;0.000814+i*-0.002909;0.00373252;0.011054;\
                  0.0129013;0.010973+i*0.012274;0.010973+i*-0.012274;0.009827+i*-0.017632;\
                  0.009827+i*0.017632;;58.6909],[0.0110046;0.0111267;0.0127279;0.0130337;\
                  0.009807+i*-0.017513;0.009807+i*0.017513;0.009828+i*-0.017781;0.009828+i*0.017781;\
                  0.0462702;0.038419+i*0.040381;0.038419+i*-0.040381],0.00025129,\"n\")";
    file_section(
        "L1ISIHAM4.txt:1246 HAM4_BLND_Y_SUPERSENS4_INERT_HI 1",
        &cascade(design, 4096.0),
        2.831486080063696370023862e-03,
        &[
            [
                -1.9999699120054462,
                0.9999699129534533,
                -1.9999975026609240,
                0.9999975026823957,
            ],
            [
                -1.9999698475569658,
                0.9999698485282003,
                -1.9999663351864658,
                0.9999663358242804,
            ],
            [
                -1.9998821316205830,
                0.9998821389303888,
                -1.9999698506372976,
                0.9999698515960698,
            ],
            [
                -1.9999660512991282,
                0.9999660515872478,
                -1.9999920820701618,
                0.9999920820827142,
            ],
            [
                -1.9999604825909989,
                0.9999604829813503,
                -1.9999632533696201,
                0.9999632537051913,
            ],
            [-0.9999290249209390, 0.0, -0.9137917441829806, 0.0],
        ],
    );
}

#[test]
fn real_file_product_is_sectioned_per_factor() {
    // L1ISIHAM4.txt lines 2005 and 2021-2023, HAM4_FF_X section 0: foton sections each
    // factor of the product on its own and concatenates the rows.
    let design = "zpk([0;33],[0.005;0.05;500;500],1,\"n\")gain(638.715)zpk([1],[1],0.0653,\"n\")";
    let fs = 4096.0;
    let gain = 2.676770391464608112746561e-05;
    let rows = [
        [
            -1.9999156340273008,
            0.9999156346155502,
            -1.9506179809669799,
            0.9506179809669799,
        ],
        [-0.8500763142529506, 0.1806574350134703, 2.0, 1.0],
        [-0.9984671945585939, 0.0, -0.9984671945585939, 0.0],
    ];
    let factors = parse_design_factors(design).unwrap();
    assert_eq!(factors.len(), 3);
    let per_factor = foton_cascade_factors(&factors, fs).unwrap();
    file_section(
        "L1ISIHAM4.txt:2021 HAM4_FF_X 0 (per factor)",
        &per_factor,
        gain,
        &rows,
    );
    // The merged product has the same transfer function and gain, grouped differently.
    let merged = cascade(design, fs);
    assert!((merged.gain - gain).abs() <= 1e-14 * gain);
    assert_eq!(merged.sections.len(), 3);
    assert_ne!(merged.sections, per_factor.sections);
    for f in [0.1, 1.0, 10.0, 100.0, 1000.0] {
        let (a, b) = (merged.response(f, fs), per_factor.response(f, fs));
        assert!((a - b).norm() <= 1e-10 * b.norm(), "{f} Hz: {a} vs {b}");
    }
}

// ---------------------------------------------------------------------------------------
// Independent properties
// ---------------------------------------------------------------------------------------

/// `|z − 1|`-safe magnitude of a cascade at `f` (Cascade::response is cancellation-free).
fn mag(c: &Cascade, f: f64, fs: f64) -> f64 {
    c.response(f, fs).norm()
}

#[test]
fn prewarp_maps_the_minus_3db_frequency_of_a_real_pole_exactly() {
    // zpk([],[f0],1,"n") = 1/(1 + s/ω0): |H|² = 1/2 at f0. The per-root prewarp moves the
    // analogue pole to 2fs·tan(ω0/(2fs)), which the bilinear transform maps back to f0, so
    // the digital filter has |H(e^{jω0T})|² = 1/2 exactly (up to rounding).
    let mut worst = 0.0f64;
    for fs in [4096.0, 16384.0] {
        for f0 in [0.1, 1.0, 10.0, 100.0, 1000.0, 0.3 * fs, 0.45 * fs] {
            let c = cascade(&format!("zpk([],[{f0}],1,\"n\")"), fs);
            let e = (mag(&c, f0, fs).powi(2) - 0.5).abs() / 0.5;
            worst = worst.max(e);
            assert!(e < 1e-11, "fs {fs} f0 {f0}: {e:e}");
            // Without the prewarp (plain bilinear) the −3 dB point would move: check that the
            // test can tell, at high f0.
            if f0 > 0.25 * fs {
                let w0 = TAU * f0;
                let plain = (1.0 / (2.0 * fs + w0)) * w0; // K_d of 1/(1+s/ω0), no prewarp
                let p = (2.0 * fs - w0) / (2.0 * fs + w0);
                let unwarped = Cascade {
                    gain: plain,
                    sections: vec![Sos {
                        a1: -p,
                        a2: 0.0,
                        b1: 1.0,
                        b2: 0.0,
                    }],
                };
                assert!((mag(&unwarped, f0, fs).powi(2) - 0.5).abs() > 0.01);
            }
        }
    }
    println!("-3 dB mapping: worst relative error of |H|² {worst:.2e}");
}

#[test]
fn prewarp_keeps_the_resonance_frequency_and_q() {
    // Poles f0/(2Q) ± i·f0·√(1 − 1/4Q²) in "n" (Hz): H(s) = ω0²/(s² + sω0/Q + ω0²) with unit
    // DC gain; |H(jω0)| = Q. The prewarp scales |p| (keeps the phase, so Q), so the digital
    // |H| at f0 is Q as well.
    let fs = 16384.0;
    let mut worst = 0.0f64;
    for f0 in [0.5f64, 5.0, 50.0, 500.0, 3000.0] {
        for q in [0.6f64, 3.0, 30.0] {
            let (re, im) = (f0 / (2.0 * q), f0 * (1.0 - 1.0 / (4.0 * q * q)).sqrt());
            let c = cascade(
                &format!("zpk([],[{re:e}+i*{im:e};{re:e}-i*{im:e}],1,\"n\")"),
                fs,
            );
            let e = (mag(&c, f0, fs) - q).abs() / q;
            worst = worst.max(e);
            assert!(e < 1e-10, "f0 {f0} Q {q}: |H| {} ({e:e})", mag(&c, f0, fs));
        }
    }
    println!("resonance |H(f0)| = Q: worst relative error {worst:.2e}");
}

#[test]
fn dc_gain_of_n_designs_equals_k() {
    // "n" gain k is the DC gain when all roots are stable (positive "n" real part) and
    // non-zero (docs/foton-file.md); prewarping keeps every factor's DC value.
    let fs = 16384.0;
    let designs = [
        ("zpk([],[5],2.5,\"n\")", 2.5),
        ("zpk([1.5916],[0.1447],30.5176,\"n\")", 30.5176),
        ("zpk([4;40],[1;10;100],-0.25,\"n\")", -0.25),
        (
            "zpk([3+i*4;3-i*4;20],[1+i*2;1-i*2;50;6000;0.7+i*900;0.7-i*900],7e3,\"n\")",
            7e3,
        ),
        (
            "zpk([2.5],[1+i*30;1-i*30;300],1,\"n\")gain(6,\"dB\")",
            10f64.powf(0.3),
        ),
    ];
    // Conditioning: a section's DC value 1 + c1 + c2 (= |1 − r|² for a pair) is carried by
    // coefficients rounded to ≈ ε·(1 + |c1| + |c2|) absolute, so the relative DC error can
    // reach Σ ε·(1 + |c1| + |c2|)/|1 + c1 + c2| over numerators and denominators (≈ 1e-10
    // for the 1 Hz pole pair below). Allow 4× that bound.
    let condition = |c: &Cascade| -> f64 {
        let part =
            |c1: f64, c2: f64| f64::EPSILON * (1.0 + c1.abs() + c2.abs()) / (1.0 + c1 + c2).abs();
        c.sections
            .iter()
            .map(|s| part(s.a1, s.a2) + part(s.b1, s.b2))
            .sum()
    };
    let mut worst = 0.0f64;
    for (d, k) in designs {
        let c = cascade(d, fs);
        let dc = c.response(0.0, fs);
        let e = (dc.re - k).abs() / k.abs();
        let bound = 4.0 * condition(&c);
        worst = worst.max(e);
        assert!(
            e <= bound && dc.im == 0.0,
            "{d}: DC {dc} vs {k} ({e:e}, bound {bound:e})"
        );
        println!("{d}: DC relative error {e:.2e} (conditioning bound {bound:.1e})");
    }
    println!("DC gain of \"n\" designs: worst relative error {worst:.2e}");
}

#[test]
fn digital_response_equals_prewarped_analogue_response() {
    // The bilinear transform maps s = j·2fs·tan(πf/fs) to z = e^{j2πf/fs}, so the digital
    // response at f must equal the *prewarped* analogue filter (each root r → g·r, gain
    // K·Π_poles g / Π_zeros g, g = tan(|r|/2fs)/(|r|/2fs)) evaluated at that s. Independent
    // of the bilinear root map, the |2fs − r| gain rule, the grouping and the SOS formulas.
    let fs = 16384.0;
    let s = parse_design(
        "zpk([4;1+i*3;1-i*3;0],[0.5;10;2+i*7;2-i*7;300;40+i*3000;40-i*3000],3.5,\"n\")",
    )
    .unwrap();
    let g = |r: &Complex64| {
        let w = r.norm() / (2.0 * fs);
        if w == 0.0 { 1.0 } else { w.tan() / w }
    };
    let warped = SZpk {
        zeros: s.zeros.iter().map(|r| r * g(r)).collect(),
        poles: s.poles.iter().map(|r| r * g(r)).collect(),
        gain: s.gain * s.poles.iter().map(g).product::<f64>()
            / s.zeros.iter().map(g).product::<f64>(),
    };
    let c = foton_cascade(&s, fs).unwrap();
    let mut worst = 0.0f64;
    for f in [
        0.01, 0.3, 2.0, 9.0, 77.0, 299.0, 1234.5, 2999.0, 6000.0, 8000.0,
    ] {
        let analogue = warped.response_at_s(Complex64::new(0.0, 2.0 * fs * (PI * f / fs).tan()));
        let digital = c.response(f, fs);
        let e = (digital - analogue).norm() / analogue.norm();
        worst = worst.max(e);
        assert!(e < 1e-9, "{f} Hz: {digital} vs {analogue} ({e:e})");
    }
    println!("digital vs prewarped analogue response: worst relative error {worst:.2e}");
}

#[test]
fn bilinear_keeps_design_order_and_pads_with_minus_one() {
    let s = parse_design("zpk([10;1],[3;2;1],1,\"n\")").unwrap();
    let z = foton_bilinear(&s, 4096.0).unwrap();
    assert_eq!(z.zeros.len(), 3);
    assert!(
        z.zeros[0].re < z.zeros[1].re,
        "design order kept: {:?}",
        z.zeros
    );
    assert_eq!(z.zeros[2], Complex64::new(-1.0, 0.0));
    // Sections: poles ascending |s| (1, 2 | 3), zeros in design order (10, 1 | −1).
    let c = foton_sections(&z);
    let expect = [
        Sos::from_roots(&z.zeros[0..2], &[z.poles[2], z.poles[1]]),
        Sos::from_roots(&z.zeros[2..3], &z.poles[0..1]),
    ];
    for (got, want) in c.sections.iter().zip(expect) {
        let d = [
            got.a1 - want.a1,
            got.a2 - want.a2,
            got.b1 - want.b1,
            got.b2 - want.b2,
        ];
        assert!(d.iter().all(|x| x.abs() < 1e-15), "{got:?} vs {want:?}");
    }
}

#[test]
fn gain_only_designs_give_one_identity_section() {
    for (d, k) in [
        ("zpk([],[],1.000000000000000,\"n\")", 1.0),
        ("zpk([],[],23.3333,\"n\")", 23.3333),
        ("gain(-3)", -3.0),
        ("gain(0)", 0.0),
    ] {
        let c = cascade(d, 16384.0);
        assert_eq!(
            c,
            Cascade {
                gain: k,
                sections: vec![Sos::IDENTITY]
            },
            "{d}"
        );
    }
}

#[test]
fn discretisation_errors() {
    let fs = 4096.0;
    let s = parse_design("zpk([0;0;0],[0.707214+i*0.707;0.707214-i*0.707],6.28,\"n\")").unwrap();
    let e = foton_bilinear(&s, fs).unwrap_err();
    assert_eq!(e, DiscretiseError::Improper { zeros: 3, poles: 2 });
    assert!(
        e.to_string()
            .contains("improper design: 3 zeros but only 2 poles"),
        "{e}"
    );

    let s = parse_design("zpk([],[2100],1,\"n\")").unwrap();
    let e = foton_bilinear(&s, fs).unwrap_err();
    assert!(
        matches!(
            e,
            DiscretiseError::AboveNyquist {
                kind: RootKind::Pole,
                index: 0,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(msg.contains("2100 Hz"), "{msg}");
    assert!(
        msg.contains("Nyquist frequency 2048 Hz of fs = 4096 Hz"),
        "{msg}"
    );

    // foton check completes one excess zero as foton does; two stay an error.
    let two = parse_design("zpk([0;0;0],[1],1,\"n\")").unwrap();
    assert_eq!(
        foton_bilinear_with(&two, fs, Improper::Complete).unwrap_err(),
        DiscretiseError::Improper { zeros: 3, poles: 1 }
    );

    // A product whose factor is improper.
    let f = parse_design_factors("zpk([1;2],[],1,\"n\")zpk([],[3;4],1,\"n\")").unwrap();
    let e = foton_cascade_factors(&f, fs).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("in factor 0 (0-based) of the product: improper"),
        "{e}"
    );
    // … while the merged product is proper.
    assert!(foton_cascade(&SZpk::product(&f), fs).is_ok());
}

#[test]
fn parse_and_discretise_never_panic_on_mutated_designs() {
    // Parsed mutations of valid designs must discretise to Ok or Err, never panic.
    let valid = [
        "zpk([4;40],[0;10],1,\"n\")",
        "zpk([],[-50-i*100;-50+i*100],5e5,\"f\")gain(3)",
        "zpk([0.65+i*1.12583;0.65-i*1.12583;2048;-2048],[24.8-i*92.5;24.8+i*92.5;0.02;1],-104.9,\"n\")",
    ];
    let alphabet: Vec<char> = "0123456789.e+-*i;[]() \"nfs".chars().collect();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut next = |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let (mut parsed, mut discretised) = (0, 0);
    for v in valid {
        for _ in 0..3000 {
            let mut chars: Vec<char> = v.chars().collect();
            for _ in 0..1 + next(3) {
                let at = next(chars.len());
                let ch = alphabet[next(alphabet.len())];
                if next(2) == 0 {
                    chars[at] = ch;
                } else {
                    chars.insert(at, ch);
                }
            }
            let text: String = chars.into_iter().collect();
            if let Ok(s) = parse_design(&text) {
                parsed += 1;
                for fs in [4096.0, 16384.0] {
                    if let Ok(z) = foton_bilinear(&s, fs) {
                        discretised += 1;
                        let c: Cascade = foton_sections(&z);
                        assert!(!c.sections.is_empty());
                        let _: &ZZpk = &z;
                    }
                }
                let _ = foton_cascade_factors(&parse_design_factors(&text).unwrap(), 4096.0);
            }
        }
    }
    assert!(
        parsed > 500 && discretised > 500,
        "{parsed} parsed, {discretised} discretised"
    );
}

/// An improper design (one zero more than poles) completed as foton does
/// (`Improper::Complete`: a pole at s = −2·fs rad/s with the factor −2fs/(s + 2fs))
/// reproduces the coefficients foton wrote for it into L1ISIHAM4.txt (line 150,
/// `HAM4_BLND_RX_SUPERSENS1_INERT_HI` section 1): the gain and both rows, to 1e-12.
#[test]
fn an_improper_design_is_completed_as_foton_does() {
    let fs = 4096.0;
    let s = parse_design("zpk([0;0;0],[0.707214+i*0.707;0.707214-i*0.707],6.28,\"n\")").unwrap();
    let c = foton_cascade_with(&s, fs, Improper::Complete).unwrap();
    let file_gain = -4.980826046394592594879214e+03;
    assert!(
        (c.gain - file_gain).abs() <= 1e-12 * file_gain.abs(),
        "gain {}",
        c.gain
    );
    let rows = [
        [-1.9978302961830647, 0.9978326467311737, -2.0, 1.0],
        [0.2179580984608620, 0.0, -1.0, 0.0],
    ];
    assert_eq!(c.sections.len(), 2);
    for (got, want) in c.sections.iter().zip(rows) {
        for (g, w) in [got.a1, got.a2, got.b1, got.b2].into_iter().zip(want) {
            assert!((g - w).abs() <= 1e-12, "{got:?} against {want:?}");
        }
    }
    // The completing pole: where the prewarp (×tan 1) and the bilinear map put −2·fs.
    let t = 1f64.tan();
    assert!((-(1.0 - t) / (1.0 + t) - rows[1][0]).abs() < 1e-15);
}
