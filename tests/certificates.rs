//! Section certificates (issue 16) on the shipped designs: every emitted section's realised
//! roots are roots of its stored coefficients and lie within what rounding the coefficients
//! to f64 can do, and coefficients.json carries a certificate for every section.
//!
//! The checks here do not reuse the certificate's own arithmetic: a realised root is
//! checked by the residual of the stored quadratic written in δ = z − 1 (p = 2 + c1,
//! q = (1 + c1) + c2, exact near z = 1), and the bound on its distance from the intended
//! root is derived here from first principles (below).

mod common;

use modalgen::certificate::{self, Method, Origin};
use num_complex::Complex64;

/// The stated bound on every root's distance, from the perturbation of a quadratic's roots:
/// with each stored coefficient within `ULPS` ulp of the value the stage meant
/// (|Δc| ≤ ULPS·ε·|c|), the polynomial at the intended root r changes by at most
/// κ = ULPS·ε·(|c1||r| + |c2|); a root r + x of the perturbed quadratic then has
/// |x|·|x + r − r'| ≤ κ, so |x| ≤ (√(s² + 4κ) − s)/2 with s = |r − r'| the intended roots'
/// separation (κ/s apart, √κ for a double root). `ULPS` = 4 is twice what the stages round
/// (foton's pair coefficient ≤ 1.6 ulp, `Sos::from_root_offsets` about 1 ulp), so a
/// failure means a section is further from its roots than its rounding explains.
const ULPS: f64 = 4.0;

/// Relative distance no shipped section exceeds (measured worst: 1.1e-6, the classic
/// filters' double pole at 15 Hz, where √κ / |1 − z| ≈ 1e-6; every other section ≤ 3e-8).
const RELATIVE_BOUND: f64 = 2e-6;

fn bound(c1: f64, c2: f64, r: Complex64, other: Complex64) -> f64 {
    bound_with(c1, c2, r, other, 0.0)
}

/// [`bound`] with each coefficient moved by up to `absolute` more (the `%21.16f` rows: half
/// a unit of the 16th decimal, 5e-17): κ gains `absolute · (|z| + 1)`.
fn bound_with(c1: f64, c2: f64, r: Complex64, other: Complex64, absolute: f64) -> f64 {
    let z = (r + 1.0).norm();
    let kappa = ULPS * f64::EPSILON * (c1.abs() * z + c2.abs()) + absolute * (z + 1.0);
    let s = (r - other).norm();
    0.5 * ((s * s + 4.0 * kappa).sqrt() - s)
}

/// |δ² + pδ + q| relative to its terms' size: 0 up to rounding for a root of the quadratic.
fn residual(c1: f64, c2: f64, d: Complex64) -> f64 {
    let (p, q) = (2.0 + c1, (1.0 + c1) + c2);
    let value = d * d + d * p + q;
    let size = d.norm_sqr() + p.abs() * d.norm() + q.abs();
    if size == 0.0 {
        0.0
    } else {
        value.norm() / size
    }
}

#[test]
fn every_shipped_section_is_within_its_rounding_bound() {
    let mut worst_relative = (0.0f64, String::new());
    let mut printed_rows = 0;
    for name in common::shipped() {
        let g = common::generate(&name);
        let certs = certificate::certify(&g).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(certs.len(), g.controller.banks.len());
        for (bank, cert) in g.controller.banks.iter().zip(&certs) {
            assert_eq!(
                cert.sections.len(),
                bank.cascade.sections.len(),
                "{}",
                bank.name
            );
            let estimator = matches!(
                bank.role,
                modalgen::banks::Role::EstimatorSensor | modalgen::banks::Role::EstimatorDrive
            );
            let want = if estimator {
                Method::ZohStateSpace
            } else {
                Method::Bilinear
            };
            assert_eq!(cert.method, want, "{}", bank.name);
            for (k, (sos, s)) in bank.cascade.sections.iter().zip(&cert.sections).enumerate() {
                let at = format!("{name} {} section {}", bank.name, k + 1);
                assert!(s.reproduced, "{at}: not reproduced from its intended roots");
                // Where the foton file's `%21.16f` rows do not read back as the stored
                // doubles (a coefficient below 0.5 keeps only 16 decimals), the rows the
                // front end runs must still hold the intended roots, within the bound widened
                // by the half unit of the 16th decimal each printed coefficient may move.
                if let Some(p) = &s.printed {
                    for (quad, pairs) in [
                        ((p.sos.b1, p.sos.b2), &p.realisation.zeros),
                        ((p.sos.a1, p.sos.a2), &p.realisation.poles),
                    ] {
                        for (i, root) in pairs.iter().enumerate() {
                            let (d, d_other) =
                                (root.intended.z_minus_one, pairs[1 - i].intended.z_minus_one);
                            let realised = root.realised.z_minus_one;
                            assert!(residual(quad.0, quad.1, realised) < 1e-14, "{at}: printed");
                            let widened = bound_with(quad.0, quad.1, d, d_other, 5e-17);
                            let dist = (realised - d).norm();
                            assert!(
                                dist <= widened,
                                "{at}: printed |Δz| = {dist:e} > {widened:e}"
                            );
                            assert!(root.relative <= RELATIVE_BOUND, "{at}: printed");
                        }
                    }
                    printed_rows += 1;
                }
                for (quad, pairs) in [
                    ((sos.b1, sos.b2), &s.realisation.zeros),
                    ((sos.a1, sos.a2), &s.realisation.poles),
                ] {
                    for (i, p) in pairs.iter().enumerate() {
                        let (d, d_other) =
                            (p.intended.z_minus_one, pairs[1 - i].intended.z_minus_one);
                        let realised = p.realised.z_minus_one;
                        assert!(
                            residual(quad.0, quad.1, realised) < 1e-14,
                            "{at}: {realised} is no root of the stored quadratic {quad:?}"
                        );
                        let dist = (realised - d).norm();
                        assert_eq!(p.distance, dist, "{at}");
                        let b = bound(quad.0, quad.1, d, d_other);
                        assert!(
                            dist <= b,
                            "{at}: |Δz| = {dist:e} > bound {b:e} ({d} vs {realised})"
                        );
                        assert!(
                            p.relative <= RELATIVE_BOUND,
                            "{at}: relative {:e}",
                            p.relative
                        );
                        if p.relative > worst_relative.0 {
                            worst_relative = (p.relative, at.clone());
                        }
                        // A root the design puts at z = 1 exactly stays there.
                        if d == Complex64::new(0.0, 0.0) {
                            assert_eq!(realised, d, "{at}");
                        }
                        if let Origin::DesignRoot { s_rad_s } = p.origin {
                            assert!(
                                s_rad_s.norm() < std::f64::consts::PI * g.design.sample_rate_hz
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "worst relative root distance {:.2e} ({}); {printed_rows} section(s) whose %21.16f \
         rows differ from the stored doubles",
        worst_relative.0, worst_relative.1
    );
    // docs/conventions.md names them: two estimator sections of quad_all (b1 = 1.4e-4 and
    // −2.1e-3); every other coefficient below 0.5 of the shipped designs reads back exactly.
    assert_eq!(printed_rows, 2, "update docs/conventions.md");
}

#[test]
fn committed_coefficient_files_certify_every_section() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in common::shipped_files() {
        let path = root.join("generated").join(&name).join("coefficients.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        // A file of several families holds one one-family object per family.
        let objects: Vec<&serde_json::Value> = match v["families"].as_array() {
            Some(families) => families.iter().collect(),
            None => vec![&v],
        };
        assert_eq!(
            objects.len(),
            common::shipped_file(&name).designs.len(),
            "{name}"
        );
        let banks = objects
            .iter()
            .flat_map(|o| o["banks"].as_array().expect("banks"));
        let mut sections = 0;
        for bank in banks {
            let n = bank["sections"].as_array().expect("sections").len();
            for (k, s) in bank["sections"].as_array().unwrap().iter().enumerate() {
                let at = format!("{name} {} section {}", bank["name"], k + 1);
                let c = &s["certificate"];
                assert!(c.is_object(), "{at}: no certificate");
                for field in [
                    "method",
                    "reproduced",
                    "distance",
                    "relative_distance",
                    "rounding_ratio",
                    "foton_rows_exact",
                ] {
                    assert!(!c[field].is_null(), "{at}: no {field}");
                }
                assert_eq!(c["source"]["section"], k + 1, "{at}");
                assert_eq!(c["source"]["sections"], n, "{at}");
                assert!(c["source"]["description"].is_string(), "{at}");
                let role = bank["role"].as_str().unwrap();
                let method = c["method"].as_str().unwrap();
                match role {
                    "estimator_sensor" | "estimator_drive" => {
                        assert_eq!(method, "ZOH state-space factorisation", "{at}");
                        assert!(
                            c["source"]["mode"].is_u64() && c["source"]["input"].is_string(),
                            "{at}"
                        );
                        let channel = if role == "estimator_sensor" {
                            "sensor"
                        } else {
                            "drive"
                        };
                        assert_eq!(c["source"]["channel"], channel, "{at}");
                    }
                    "modal_controller" => {
                        assert_eq!(method, "per-root prewarp + bilinear", "{at}");
                        assert!(c["source"]["mode"].is_u64(), "{at}");
                    }
                    _ => {
                        assert_eq!(method, "per-root prewarp + bilinear", "{at}");
                        assert_eq!(c["source"]["design"], bank["design"], "{at}");
                        assert!(c["source"]["factor"].is_u64(), "{at}");
                    }
                }
                let mut worst = 0.0f64;
                for kind in ["zeros", "poles"] {
                    let roots = c[kind].as_array().unwrap_or_else(|| panic!("{at}: {kind}"));
                    assert_eq!(roots.len(), 2, "{at}: {kind}");
                    for r in roots {
                        for side in ["intended", "realised"] {
                            for part in ["z", "z_minus_one"] {
                                let pair = r[side][part]
                                    .as_array()
                                    .unwrap_or_else(|| panic!("{at}: {kind} {side}.{part}"));
                                assert_eq!(pair.len(), 2, "{at}");
                            }
                        }
                        assert!(
                            r["origin"].is_string() && r["rounding_bound"].is_f64(),
                            "{at}"
                        );
                        worst = worst.max(r["distance"].as_f64().unwrap());
                    }
                }
                assert_eq!(c["distance"].as_f64(), Some(worst), "{at}");
                sections += 1;
            }
        }
        assert!(sections > 0, "{name}");
    }
}

/// A classic product design: each section names the factor it implements, the design roots
/// its roots map, foton's z = −1 zero of each excess pole, and the z = 0 of a first-order
/// section; a root-less factor gives no section. Estimator banks have exactly one advance
/// zero (z = 0) each.
#[test]
fn sources_and_origins_follow_the_design() {
    use modalgen::certificate::Source;
    let path = common::design_path("triple_x");
    let text = std::fs::read_to_string(&path).expect("triple_x.json");
    let product = r#"zpk([0],[10;10],-18.85,\"n\")*zpk([],[30],1,\"n\")*gain(2)"#;
    let text = text.replace(r#"zpk([0],[10;10],-18.85,\"n\")"#, product);
    assert!(text.contains("gain(2)"), "the classic design was replaced");
    let g = modalgen::generate(&common::parse(&text), Default::default()).expect("generate");
    let certs = certificate::certify(&g).expect("certify");
    let (bank, cert) = g
        .controller
        .banks
        .iter()
        .zip(&certs)
        .find(|(b, _)| b.role == modalgen::banks::Role::Classic)
        .expect("a classic bank");
    assert_eq!(bank.cascade.sections.len(), 2);
    let factors: Vec<Option<usize>> = cert
        .sections
        .iter()
        .map(|s| match &s.source {
            Source::Classic {
                factor, factors, ..
            } => {
                assert_eq!(*factors, 3);
                *factor
            }
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(factors, [Some(0), Some(1)]);
    let tau = std::f64::consts::TAU;
    // Section 1: zeros s = 0 (z = 1) and foton's z = −1; poles the double pole at 10 Hz.
    let s1 = &cert.sections[0].realisation;
    assert_eq!(
        s1.zeros[0].origin,
        Origin::DesignRoot {
            s_rad_s: Complex64::new(0.0, 0.0)
        }
    );
    assert_eq!(s1.zeros[1].origin, Origin::ExcessPoleZero);
    assert_eq!(s1.zeros[1].intended.z, Complex64::new(-1.0, 0.0));
    for p in &s1.poles {
        match p.origin {
            Origin::DesignRoot { s_rad_s } => assert!((s_rad_s.re + tau * 10.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }
    // Section 2, first order: zero z = −1 and the filler z = 0; pole at 30 Hz and z = 0.
    let s2 = &cert.sections[1].realisation;
    assert_eq!(s2.zeros[0].origin, Origin::ExcessPoleZero);
    assert_eq!(s2.zeros[1].origin, Origin::FirstOrder);
    assert_eq!(s2.poles[1].origin, Origin::FirstOrder);
    assert_eq!(s2.poles[1].realised.z, Complex64::new(0.0, 0.0));
    match s2.poles[0].origin {
        Origin::DesignRoot { s_rad_s } => assert!((s_rad_s.re + tau * 30.0).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    // The 30 Hz pole, z = (2fs − w)/(2fs + w) with foton's prewarped w = 2fs·tan(w₀/2fs).
    let fs = g.design.sample_rate_hz;
    let w = 2.0 * fs * (tau * 30.0 / (2.0 * fs)).tan();
    let z = (2.0 * fs - w) / (2.0 * fs + w);
    assert!(
        (s2.poles[0].intended.z.re - z).abs() < 4.0 * f64::EPSILON,
        "{}",
        s2.poles[0].intended.z
    );
    for (bank, cert) in g.controller.banks.iter().zip(&certs) {
        let advance = cert
            .sections
            .iter()
            .flat_map(|s| &s.realisation.zeros)
            .filter(|z| z.origin == Origin::AdvanceZero)
            .count();
        let estimator = cert.method == Method::ZohStateSpace;
        assert_eq!(advance, usize::from(estimator), "{}", bank.name);
    }
}

/// A non-finite stored coefficient gives a certificate (non-finite roots), never a panic,
/// and coefficients.json refuses it.
#[test]
fn non_finite_coefficients_are_certified_without_panic() {
    let mut g = common::generate("triple_x");
    g.controller.banks[0].cascade.sections[0].a2 = f64::NAN;
    let certs = certificate::certify(&g).expect("certify");
    let section = &certs[0].sections[0];
    assert!(section.realisation.distance().is_nan(), "{section:?}");
    assert!(certs[0].max(|s| s.realisation.relative()).is_nan());
    assert!(!section.reproduced);
    let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
    if let Ok(step) = modalgen::fixed::StepCheck::skipped(&g, &cfg) {
        let e = modalgen::emit::coefficients_json(&g, &step, "designs/triple_x.json");
        assert!(e.is_err_and(|e| e.to_string().contains("not a finite number")));
    }
}
