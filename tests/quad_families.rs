//! The aLIGO ETM quad of `quadopt.m` ("QUAD file version 14", K. Strain, C. Torrie,
//! N. Robertson, NAR May 2005) in the families `y_roll`, `yaw` and `z`
//! (`examples/designs/quad_y_roll.json`, `quad_yaw.json`, `quad_z.json`), against the
//! closed-form stiffness matrices of M. Barton's Mathematica quad model (`symbexport4.m`,
//! which `ssmake4pv2eMB2.m` builds its state space from), evaluated with `quadopt.m`'s
//! numbers (docs/pendulum-model.md §11). The reference numbers below are that evaluation,
//! to 17 significant digits, in this model's coordinate order (y₁, roll₁, …, y₄, roll₄; the
//! published model orders roll before y and has the same roll sign).
//!
//! - transverse–roll: the published K with its blade tips held rigid (its `xmtr`; this
//!   model has no blades in `y_roll`, docs/pendulum-model.md §9);
//! - yaw: the published K (`xmy`) plus the wires' own torsion n c² G J / l, which the
//!   published model leaves out;
//! - vertical: the published K with the blade tips condensed out (`xmv − cqxmvᵀ qm⁻¹
//!   cqxmv`), the blades given by `quadopt.m`'s uncoupled frequencies `ufcn`, `ufc1`,
//!   `ufc2` converted to this model's definition (k_b = m_below (2π f_b)², against the
//!   published k_b = m_stage (2π ufc)²).

use modalgen::design::{PendulumSpec, PlantSpec};
use modalgen::{modes, plant};
use nalgebra::DMatrix;
use std::f64::consts::PI;

const TR_K: [[f64; 8]; 8] = [
    [
        348581.3312655164,
        115865.75399632612,
        -228946.39058274176,
        -26319.08887928165,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        115865.75399632612,
        41354.961563248566,
        -88722.39729013073,
        -10407.11364942544,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -228946.39058274176,
        -88722.39729013073,
        239992.27896429485,
        14850.090294731366,
        -11045.888381553126,
        14459.501860742914,
        0.0,
        0.0,
    ],
    [
        -26319.08887928165,
        -10407.11364942544,
        14850.090294731366,
        18207.757026900115,
        11468.998584550287,
        -19000.273097130215,
        0.0,
        0.0,
    ],
    [
        0.0,
        0.0,
        -11045.888381553126,
        11468.998584550287,
        11693.348381553124,
        -14458.854400742914,
        -647.4600000000003,
        0.6474600000000003,
    ],
    [
        0.0,
        0.0,
        14459.501860742914,
        -19000.273097130215,
        -14458.854400742914,
        25651.204524889632,
        -0.6474600000000003,
        -1718.7946850568428,
    ],
    [
        0.0,
        0.0,
        0.0,
        0.0,
        -647.4600000000003,
        -0.6474600000000003,
        647.4600000000003,
        -0.6474600000000003,
    ],
    [
        0.0,
        0.0,
        0.0,
        0.0,
        0.6474600000000003,
        -1718.7946850568428,
        -0.6474600000000003,
        1719.184455976843,
    ],
];
const TR_BW: [f64; 8] = [
    119634.94068277469,
    27143.35670619541,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
];
const TR_HZ: [f64; 8] = [
    0.5167620247179082,
    0.8792722223467234,
    1.3909233280889783,
    3.1898820222227937,
    8.30823370699824,
    10.628560665873312,
    42.56922116026023,
    55.474047673364666,
];
const TR_BLADES_HZ: [f64; 8] = [
    0.46710375329811843,
    0.7593733424835428,
    1.0485425909287625,
    2.1009095084026805,
    2.628619015884617,
    3.2905363053744807,
    5.551053340416893,
    12.466725420862286,
];
const YAW_K: [[f64; 4]; 4] = [
    [110.95368173915766, -45.401304499212046, 0.0, 0.0],
    [
        -45.401304499212046,
        102.0249670780779,
        -56.623662578865854,
        0.0,
    ],
    [
        0.0,
        -56.623662578865854,
        75.74603110126586,
        -19.12236852240001,
    ],
    [0.0, 0.0, -19.12236852240001, 19.12236852240001],
];
const YAW_BW: [f64; 4] = [65.55237723994561, 0.0, 0.0, 0.0];
const YAW_HZ: [f64; 4] = [
    0.5902583560181168,
    1.3357489759116357,
    2.3834455070303378,
    3.0133051654417455,
];
const Z_K: [[f64; 4]; 4] = [
    [10022.33224275359, -5311.908201853512, 0.0, 0.0],
    [
        -5311.908201853512,
        10233.566040157108,
        -4921.657838303479,
        0.0,
    ],
    [
        0.0,
        -4921.657838303479,
        63564.72070531291,
        -58643.06286700948,
    ],
    [0.0, 0.0, -58643.06286700948, 58643.06286700948],
];
const Z_BW: [f64; 4] = [4710.424040899961, -0.0, -0.0, -0.0];
const Z_HZ: [f64; 4] = [
    0.6711863190181553,
    2.5071517656680875,
    4.233108806539919,
    8.762080636410742,
];

/// `quadopt.m`: masses `mn`, `m1`, `m2`, `m3`; roll inertias `Inx`, `I1x`, `I2x = m2 ir²/2`,
/// `I3x`; yaw inertias `Inz`, `I1z`, `I2z = m2 (ir²/4 + ix²/12)`, `I3z` (ir = 0.17, ix = 0.2).
const MASS: [f64; 4] = [22.11, 22.011, 39.6, 39.6];
const ROLL_INERTIA: [f64; 4] = [0.4558, 0.5174, 0.57222, 0.57222];
const YAW_INERTIA: [f64; 4] = [0.4547, 0.5205, 0.41811, 0.41811];
/// Blade uncoupled frequencies `ufcn` (suspension point, carrying the TOP wires), `ufc1`
/// (on TOP, carrying the UIM wires), `ufc2` (on UIM, carrying the PUM wires); the
/// test-mass fibres have none.
const UFC_HZ: [f64; 3] = [2.33, 2.48, 1.78];

fn example(name: &str) -> PendulumSpec {
    let path = format!(
        "{}/examples/designs/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    match modalgen::design::load(std::path::Path::new(&path))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .plant
    {
        PlantSpec::Pendulum(p) => p,
        PlantSpec::Matrices(_) => panic!("{name}: not a pendulum"),
    }
}

/// Largest |ΔK_ij| / √(K_ii K_jj) between `k` and the reference.
fn distance<const N: usize>(k: &DMatrix<f64>, reference: &[[f64; N]; N]) -> f64 {
    assert_eq!(k.shape(), (N, N));
    let mut worst: f64 = 0.0;
    for i in 0..N {
        for j in 0..N {
            let scale = (reference[i][i] * reference[j][j]).sqrt();
            worst = worst.max((k[(i, j)] - reference[i][j]).abs() / scale);
        }
    }
    worst
}

/// Mode frequencies (Hz, ascending) of the model's M and K.
fn frequencies_hz(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let pl = plant::Plant {
        coordinates: (0..n).map(|i| format!("S{i}.q")).collect(),
        mass: m.clone(),
        stiffness: k.clone(),
        ground_input: nalgebra::DVector::zeros(n),
        actuator_input: DMatrix::zeros(n, 0),
        sensor_output: DMatrix::zeros(0, n),
        target_output: nalgebra::RowDVector::zeros(n),
    };
    let modes = modes::decompose(&pl).unwrap();
    modes
        .frequencies_rad_s
        .iter()
        .map(|w| w / (2.0 * PI))
        .collect()
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tolerance: f64) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tolerance * w.abs(),
            "{what}[{i}]: {g} vs the reference {w}"
        );
    }
}

#[test]
fn the_examples_carry_the_parameter_file_values() {
    let (r, y, z) = (
        example("quad_y_roll"),
        example("quad_yaw"),
        example("quad_z"),
    );
    for i in 0..4 {
        for p in [&r, &y, &z] {
            assert_eq!(p.stages[i].mass_kg, MASS[i]);
        }
        assert!((r.stages[i].roll_inertia_kg_m2 - ROLL_INERTIA[i]).abs() < 1e-12);
        assert!((y.stages[i].yaw_inertia_kg_m2 - YAW_INERTIA[i]).abs() < 1e-12);
    }
    // Blades: quadopt.m's ufc is the bounce of the stage mass it carries directly
    // (opt.m's "uncoupled mass", m/2 per blade), this model's f_b that of everything below,
    // so f_b = ufc √(m_i / m_below,i); the test mass hangs from its fibres without blades.
    for i in 0..3 {
        let below: f64 = MASS[i..].iter().sum();
        let want = UFC_HZ[i] * (MASS[i] / below).sqrt();
        let got = z.stages[i].blade_frequency_hz.expect("blade");
        assert!(
            (got - want).abs() < 1e-14 * want,
            "stage {i}: {got} vs {want}"
        );
    }
    assert_eq!(z.stages[3].blade_frequency_hz, None);
}

#[test]
fn y_roll_is_the_published_transverse_roll_block_with_rigid_blades() {
    let mut p = example("quad_y_roll");
    for s in &mut p.stages {
        s.blade_frequency_hz = None;
    }
    let (m, k, bw) = plant::pendulum_matrices(&p);
    for i in 0..4 {
        assert_eq!(m[(2 * i, 2 * i)], MASS[i]);
        assert!((m[(2 * i + 1, 2 * i + 1)] - ROLL_INERTIA[i]).abs() < 1e-12);
    }
    let d = distance(&k, &TR_K);
    assert!(d < 1e-12, "K differs from the reference by {d:e}");
    for (i, (g, w)) in bw.iter().zip(TR_BW).enumerate() {
        assert!((g - w).abs() <= 1e-12 * TR_BW[0], "B_w[{i}] {g} vs {w}");
    }
    assert_close("y_roll modes (Hz)", &frequencies_hz(&m, &k), &TR_HZ, 1e-9);
}

#[test]
fn y_roll_with_the_blades_is_the_published_transverse_roll_model() {
    // The published model with its blade tips (massless, vertical) condensed out, against
    // this model's y_roll with each side's wires on a blade (docs/pendulum-model.md §7).
    let p = example("quad_y_roll");
    let z = example("quad_z");
    for (s, b) in p.stages.iter().zip(&z.stages) {
        assert_eq!(s.blade_frequency_hz, b.blade_frequency_hz, "{}", s.name);
    }
    let (m, k, _) = plant::pendulum_matrices(&p);
    let hz = frequencies_hz(&m, &k);
    println!("y_roll with blades (Hz): {hz:?}");
    assert_close("y_roll modes with blades (Hz)", &hz, &TR_BLADES_HZ, 1e-9);
}

#[test]
fn yaw_is_the_published_yaw_block_plus_the_wires_own_torsion() {
    let p = example("quad_yaw");
    let (m, k, bw) = plant::pendulum_matrices(&p);
    for i in 0..4 {
        assert!((m[(i, i)] - YAW_INERTIA[i]).abs() < 1e-12);
    }
    // The wires' own torsion, n c² G J / l per stage on Δψ = ψ_{i−1} − ψ_i, from the stage
    // fields (G = E / (2 (1 + ν)), J = π r⁴ / 2, c from the transverse half-separations).
    let mut torsion = [[0.0; 4]; 4];
    let mut top_torsion = 0.0;
    for (i, s) in p.stages.iter().enumerate() {
        let sigma = (s.wire_half_separation_y_top_m.unwrap()
            - s.wire_half_separation_y_bottom_m.unwrap())
            / s.wire_length_m;
        let g = s.wire_youngs_modulus_pa / (2.0 * (1.0 + s.wire_poisson_ratio));
        let j = PI * s.wire_radius_m.powi(4) / 2.0;
        let kt = f64::from(s.wire_count) * (1.0 - sigma * sigma) * g * j / s.wire_length_m;
        torsion[i][i] += kt;
        if i > 0 {
            torsion[i - 1][i - 1] += kt;
            torsion[i - 1][i] -= kt;
            torsion[i][i - 1] -= kt;
        } else {
            top_torsion = kt;
        }
    }
    let mut reference = YAW_K;
    for i in 0..4 {
        for j in 0..4 {
            reference[i][j] += torsion[i][j];
        }
    }
    let d = distance(&k, &reference);
    assert!(d < 1e-12, "K differs from reference + torsion by {d:e}");
    assert!((bw[0] - (YAW_BW[0] + top_torsion)).abs() < 1e-12 * bw[0]);
    assert!(bw.iter().skip(1).all(|b| *b == 0.0));
    // The torsion raises every yaw mode, by less than 3e-4 of its frequency.
    let ours = frequencies_hz(&m, &k);
    for (i, (o, b)) in ours.iter().zip(YAW_HZ).enumerate() {
        assert!(
            o > &b && (o - b) / b < 3e-4,
            "yaw mode {}: {o} vs {b}",
            i + 1
        );
    }
}

#[test]
fn z_is_the_published_vertical_block_with_the_blades_condensed() {
    let p = example("quad_z");
    let (m, k, bw) = plant::pendulum_matrices(&p);
    for i in 0..4 {
        assert_eq!(m[(i, i)], MASS[i]);
    }
    let d = distance(&k, &Z_K);
    assert!(d < 1e-12, "K differs from the reference by {d:e}");
    assert!((bw[0] - Z_BW[0]).abs() < 1e-12 * Z_BW[0], "B_w {bw}");
    assert!(bw.iter().skip(1).all(|b| *b == 0.0));
    assert_close("z modes (Hz)", &frequencies_hz(&m, &k), &Z_HZ, 1e-9);
}

/// `designs/quad_all.json`'s loops are those of the one-family designs it names
/// (their control, estimator, channels, noise and classic filters, compared field by field).
#[test]
fn quad_all_holds_the_one_family_loops() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("designs/quad_all.json");
    for (family, one) in [
        ("x_pitch", "designs/quad_xp_robust.json"),
        ("y_roll", "examples/designs/quad_y_roll.json"),
        ("yaw", "examples/designs/quad_yaw.json"),
        ("z", "examples/designs/quad_z.json"),
    ] {
        let d = modalgen::design::load_family(&path, Some(family)).unwrap();
        let e = modalgen::design::load(&root.join(one)).unwrap();
        let loops = |d: &modalgen::design::Design| {
            format!(
                "{:?} {:?} {:?} {:?} {:?} {:?}",
                d.sensors, d.actuators, d.control, d.estimator, d.noise, d.classic
            )
        };
        assert_eq!(loops(&d), loops(&e), "{family}");
    }
}

/// `designs/quad_all.json` is the quad of the one-family examples: each family's
/// plant is that example's to the bit (y_roll, yaw, z), and x_pitch is `quad_xp_robust`'s
/// but for the splay cosines, which quad_all takes from the transverse half-separations
/// (0.93313… against the three digits 0.933…): its modes move by at most 1.7e-4 (mode 5,
/// 1.5051 against 1.5049 Hz).
#[test]
fn quad_all_holds_the_one_family_plants() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/quad_all.json");
    for (family, one) in [
        ("y_roll", "quad_y_roll"),
        ("yaw", "quad_yaw"),
        ("z", "quad_z"),
    ] {
        let d = modalgen::design::load_family(&path, Some(family)).unwrap();
        let PlantSpec::Pendulum(p) = &d.plant else {
            panic!("{family}: not a pendulum")
        };
        assert_eq!(
            plant::pendulum_matrices(p),
            plant::pendulum_matrices(&example(one)),
            "{family}"
        );
    }
    let d = modalgen::design::load_family(&path, Some("x_pitch")).unwrap();
    let PlantSpec::Pendulum(p) = &d.plant else {
        panic!("x_pitch: not a pendulum")
    };
    let shipped =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("designs/quad_xp_robust.json");
    let PlantSpec::Pendulum(q) = modalgen::design::load(&shipped).unwrap().plant else {
        panic!("quad_xp_robust: not a pendulum")
    };
    let (m, k, _) = plant::pendulum_matrices(p);
    let (mq, kq, _) = plant::pendulum_matrices(&q);
    let (ours, theirs) = (frequencies_hz(&m, &k), frequencies_hz(&mq, &kq));
    let worst = ours
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs() / b)
        .fold(0.0, f64::max);
    println!("quad_all x_pitch modes against quad_xp_robust's: {worst:.2e}");
    assert!(worst < 2e-4, "x_pitch modes differ by {worst:e}");
}
