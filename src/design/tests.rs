use super::*;

/// A full example design (the fields of docs/design-file.md), adapted to be valid: one
/// x_pitch stage has two coordinates (`M1.x`, `M1.pitch`), hence two modes and two
/// `control.modes` entries; the target is `M1.x` (there is no `M3`).
const FULL_X_PITCH: &str = r#"{
  "name": "single_xp",
  "description": "one-stage pendulum, longitudinal + pitch",
  "sample_rate_hz": 16384,
  "plant": {
    "modal_damping_ratio": 0.001,
    "pendulum": {
      "dofs": "x_pitch",
      "gravity_m_s2": 9.81,
      "suspension_break_off_m": 0.0,
      "stages": [
        { "name": "M1", "mass_kg": 3.0, "pitch_inertia_kg_m2": 0.0045,
          "wire_length_m": 0.174, "break_off_above_m": 0.004, "break_off_below_m": 0.004,
          "wire_half_separation_m": 0.0, "wire_count": 2, "wire_radius_m": 1.5e-4,
          "wire_youngs_modulus_pa": 2.2e11, "wire_splay_cosine": 1.0 }
      ]
    }
  },
  "sensors":   [ { "name": "M1_X", "coordinate": "M1.x" }, { "name": "M1_P", "coordinate": "M1.pitch" } ],
  "actuators": [ { "name": "M1_X", "coordinate": "M1.x" }, { "name": "M1_P", "coordinate": "M1.pitch" } ],
  "target": "M1.x",
  "control": {
    "force_map": "pseudo_inverse",
    "modes": [ { "gain": 0.5, "pole_ratio": 2.5 }, { "gain": 0.25, "pole_q": 0.9, "extra": "notch(27, 4, 20)" } ]
  },
  "estimator": { "state_weight": [1.0, 3.0], "measurement_weight": 0.1, "measurement_ratios": [1.0, 500.0] },
  "noise": {
    "sensors": { "M1_X": { "frequency_hz": [0.1, 1, 10, 100], "asd": [1e-8, 1e-9, 1e-10, 1e-10] } },
    "ground":  { "frequency_hz": [0.1, 1, 10, 100], "asd": [1e-7, 1e-9, 2e-13, 1e-15] }
  },
  "classic": [ { "sensor": "M1_X", "actuator": "M1_X", "design": "zpk([0],[3+i*3;3-i*3],-1,\"n\")" } ],
  "output": { "module_prefix": "SUS_TRIPLE_M1", "sections_per_bank": 8,
              "fixed_point": { "coefficient_bits": 32, "step_tolerance": 1e-3 } }
}"#;

/// Only required fields; two x_pitch stages, the last without `break_off_below_m`.
const MINIMAL_X_PITCH: &str = r#"{
  "name": "double_xp",
  "sample_rate_hz": 4096,
  "plant": {
    "modal_damping_ratio": 0,
    "pendulum": {
      "dofs": "x_pitch", "gravity_m_s2": 9.81, "suspension_break_off_m": -0.001,
      "stages": [
        { "name": "Top", "mass_kg": 3.0, "pitch_inertia_kg_m2": 0.0045, "wire_length_m": 0.2,
          "break_off_above_m": 0.004, "break_off_below_m": -0.002, "wire_half_separation_m": 0.01,
          "wire_count": 4, "wire_radius_m": 1.5e-4, "wire_youngs_modulus_pa": 2.2e11,
          "wire_splay_cosine": 0.99 },
        { "name": "Bottom", "mass_kg": 2.0, "pitch_inertia_kg_m2": 0.003, "wire_length_m": 0.3,
          "break_off_above_m": 0.001, "wire_half_separation_m": 0.0,
          "wire_count": 2, "wire_radius_m": 1e-4, "wire_youngs_modulus_pa": 2.0e11,
          "wire_splay_cosine": 1 }
      ]
    }
  },
  "sensors": [ { "name": "TOP_X", "coordinate": "Top.x" } ],
  "actuators": [ { "name": "TOP_X", "coordinate": "Top.x" }, { "name": "TOP_P", "coordinate": "Top.pitch" } ],
  "target": "Bottom.pitch",
  "control": { "modes": [ { "gain": 1 }, { "gain": 0 }, { "gain": 2 }, { "gain": 3 } ] },
  "estimator": { "measurement_weight": 1e-3 }
}"#;

/// X only: stages give only name, mass and wire length.
const X_ONLY: &str = r#"{
  "name": "triple_x",
  "sample_rate_hz": 16384,
  "plant": {
    "modal_damping_ratio": 0.001,
    "pendulum": {
      "dofs": "x", "gravity_m_s2": 9.81,
      "stages": [
        { "name": "M1", "mass_kg": 3.0, "wire_length_m": 0.15053 },
        { "name": "M2", "mass_kg": 2.9, "wire_length_m": 0.23216, "wire_splay_cosine": 0.5 },
        { "name": "M3", "mass_kg": 2.92, "wire_length_m": 0.34759 }
      ]
    }
  },
  "sensors": [ { "name": "M1_X", "coordinate": "M1.x" } ],
  "actuators": [ { "name": "M1_X", "coordinate": "M1.x" } ],
  "target": "M3.x",
  "control": { "modes": [ { "gain": 1 }, { "gain": 1 }, { "gain": 1 } ] },
  "estimator": { "state_weight": 2, "measurement_weight": 0.5 },
  "output": { "fixed_point": { "coefficient_bits": 16, "step_tolerance": 0.01 } }
}"#;

/// A plant given by its matrices.
const MATRICES: &str = r#"{
  "name": "two_mass",
  "sample_rate_hz": 2048,
  "plant": {
    "modal_damping_ratio": 0.01,
    "matrices": {
      "coordinates": ["x1", "x2"],
      "mass": [[2.0, 0.5], [0.5, 1.0]],
      "stiffness": [[300.0, -100.0], [-100.0, 100.0]],
      "ground_input": [200.0, 0.0]
    }
  },
  "sensors": [ { "name": "S1", "coordinate": "x1" }, { "name": "S2", "coordinate": "x2" } ],
  "actuators": [ { "name": "A1", "coordinate": "x1" } ],
  "target": "x2",
  "control": { "modes": [ { "gain": 1, "pole_ratio": 3 }, { "gain": 2 } ] },
  "estimator": { "measurement_weight": 0.1, "measurement_ratios": [1, 10] },
  "noise": { "sensors": { "S2": { "frequency_hz": [1], "asd": [0] } } },
  "classic": [],
  "output": { "module_prefix": "TWO", "sections_per_bank": 2 }
}"#;

fn ok(text: &str) -> Design {
    match parse(text, "test.json") {
        Ok(d) => d,
        Err(e) => panic!("expected a valid design, got: {e}"),
    }
}

fn err(text: &str) -> DesignError {
    match parse(text, "test.json") {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

fn stages(d: &Design) -> &[StageSpec] {
    match &d.plant {
        PlantSpec::Pendulum(p) => &p.stages,
        PlantSpec::Matrices(_) => panic!("expected a pendulum"),
    }
}

/// Every field of a complete x_pitch design read back (long: one assertion per field).
#[test]
fn full_x_pitch_design() {
    let d = ok(FULL_X_PITCH);
    assert_eq!(d.name, "single_xp");
    assert_eq!(
        d.description.as_deref(),
        Some("one-stage pendulum, longitudinal + pitch")
    );
    assert_eq!(d.sha256, sha256_hex(FULL_X_PITCH.as_bytes()));
    assert_eq!(d.sample_rate_hz, 16384.0);
    assert_eq!(d.modal_damping_ratio, 0.001);
    assert_eq!(d.coordinates, ["M1.x", "M1.pitch"]);
    let PlantSpec::Pendulum(p) = &d.plant else {
        panic!("expected a pendulum")
    };
    assert_eq!(p.dofs, Dofs::XPitch);
    assert_eq!(p.gravity_m_s2, 9.81);
    assert_eq!(p.suspension_break_off_m, 0.0);
    let s = &p.stages[0];
    assert_eq!(s.name, "M1");
    assert_eq!(
        (s.mass_kg, s.pitch_inertia_kg_m2, s.wire_length_m),
        (3.0, 0.0045, 0.174)
    );
    assert_eq!(
        (
            s.break_off_above_m,
            s.break_off_below_m,
            s.wire_half_separation_m
        ),
        (0.004, 0.004, 0.0)
    );
    assert_eq!(s.wire_count, 2);
    assert_eq!(
        (
            s.wire_radius_m,
            s.wire_youngs_modulus_pa,
            s.wire_splay_cosine
        ),
        (1.5e-4, 2.2e11, 1.0)
    );

    let names = |c: &[Channel]| {
        c.iter()
            .map(|c| (c.name.clone(), c.coordinate))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        names(&d.sensors),
        [("M1_X".to_string(), 0), ("M1_P".to_string(), 1)]
    );
    assert_eq!(
        names(&d.actuators),
        [("M1_X".to_string(), 0), ("M1_P".to_string(), 1)]
    );
    assert_eq!(d.target, 0);

    assert_eq!(d.control.force_map, ForceMap::PseudoInverse);
    assert_eq!(
        d.control.modes,
        [
            ModeControl {
                gain: 0.5,
                pole_ratio: 2.5,
                pole_q: std::f64::consts::FRAC_1_SQRT_2,
                extra: None,
                settling_exempt: None,
            },
            ModeControl {
                gain: 0.25,
                pole_ratio: 2.0,
                pole_q: 0.9,
                extra: d.control.modes[1].extra.clone(),
                settling_exempt: None,
            },
        ]
    );
    // The shaping keeps its text for the DESIGN line and is one factor: a notch at 27 Hz,
    // 20 dB deep (|E(i·2π·27)| = 0.1, unit gain at DC).
    let extra = d.control.modes[1].extra.as_ref().expect("extra");
    assert_eq!(extra.design, "notch(27, 4, 20)");
    assert_eq!(extra.factors.len(), 1);
    let e = &extra.factors[0];
    assert!((e.response(27.0).norm() - 0.1).abs() < 1e-12);
    assert!((e.response(0.0).norm() - 1.0).abs() < 1e-15);
    assert_eq!(d.estimator.state_weights, [1.0, 3.0]);
    assert_eq!(d.estimator.measurement_weight, 0.1);
    assert_eq!(d.estimator.measurement_ratios, [1.0, 500.0]);

    let noise = d.noise.as_ref().expect("noise");
    assert_eq!(noise.sensors.keys().collect::<Vec<_>>(), ["M1_X"]);
    assert_eq!(noise.sensors["M1_X"].frequency_hz, [0.1, 1.0, 10.0, 100.0]);
    assert_eq!(noise.sensors["M1_X"].asd, [1e-8, 1e-9, 1e-10, 1e-10]);
    let ground = noise.ground.as_ref().expect("ground");
    assert_eq!(ground.asd, [1e-7, 1e-9, 2e-13, 1e-15]);

    assert_eq!(d.classic.len(), 1);
    let c = &d.classic[0];
    assert_eq!((c.sensor, c.actuator), (0, 0));
    assert_eq!(c.design, "zpk([0],[3+i*3;3-i*3],-1,\"n\")");
    assert_eq!(
        c.filter,
        crate::foton::parse_design(&c.design).expect("zpk")
    );
    assert_eq!((c.filter.zeros.len(), c.filter.poles.len()), (1, 2));

    assert_eq!(d.output.module_prefix, "SUS_TRIPLE_M1");
    assert_eq!(d.output.sections_per_bank, 8);
    let fp = &d.output.fixed_point;
    assert_eq!((fp.coefficient_bits, fp.step_tolerance), (32, 1e-3));
    // Fields not given take their defaults.
    assert_eq!(fp.step_fraction, 0.5);
    assert_eq!(fp.sensor_full_scale, [1.0, 1.0]);
    assert_eq!(fp.actuator_full_scale, [1.0, 1.0]);
}

#[test]
fn defaults_applied() {
    let d = ok(MINIMAL_X_PITCH);
    assert_eq!(d.description, None);
    assert_eq!(d.modal_damping_ratio, 0.0);
    assert_eq!(
        d.coordinates,
        ["Top.x", "Top.pitch", "Bottom.x", "Bottom.pitch"]
    );
    assert_eq!(d.target, 3);
    assert_eq!(d.actuators[1].coordinate, 1);
    let PlantSpec::Pendulum(p) = &d.plant else {
        panic!("expected a pendulum")
    };
    assert_eq!(p.suspension_break_off_m, -0.001);
    // Negative break-offs are allowed (they destabilise; the model handles any sign).
    assert_eq!(p.stages[0].break_off_below_m, -0.002);
    // The last stage's break_off_below_m defaults to 0.
    assert_eq!(p.stages[1].break_off_below_m, 0.0);
    assert_eq!(p.stages[1].wire_splay_cosine, 1.0);
    assert_eq!(d.control.force_map, ForceMap::Transpose);
    for m in &d.control.modes {
        assert_eq!(m.pole_ratio, 2.0);
        assert_eq!(
            m.pole_q.to_bits(),
            std::f64::consts::FRAC_1_SQRT_2.to_bits()
        );
    }
    assert_eq!(d.control.modes[1].gain, 0.0);
    assert_eq!(d.estimator.state_weights, [1.0; 4]);
    assert_eq!(d.estimator.measurement_ratios, [1.0]);
    assert!(d.noise.is_none());
    assert!(d.classic.is_empty());
    assert_eq!(d.output.module_prefix, "DOUBLE_XP");
    assert_eq!(d.output.sections_per_bank, 10);
    // No output.fixed_point: 32 bits, tolerance 1e-3, half full scale, full scales 1 (one
    // sensor, two actuators).
    assert_eq!(
        d.output.fixed_point,
        FixedPointSpec {
            coefficient_bits: 32,
            step_tolerance: 1e-3,
            step_fraction: 0.5,
            sensor_full_scale: vec![1.0],
            actuator_full_scale: vec![1.0, 1.0],
        }
    );
}

#[test]
fn x_design_with_omitted_pitch_fields() {
    let d = ok(X_ONLY);
    assert_eq!(d.coordinates, ["M1.x", "M2.x", "M3.x"]);
    assert_eq!(d.target, 2);
    let PlantSpec::Pendulum(p) = &d.plant else {
        panic!("expected a pendulum")
    };
    assert_eq!(p.dofs, Dofs::X);
    assert_eq!(p.suspension_break_off_m, 0.0);
    let s = stages(&d);
    assert_eq!(
        s.iter().map(|s| s.mass_kg).collect::<Vec<_>>(),
        [3.0, 2.9, 2.92]
    );
    assert_eq!(
        s.iter().map(|s| s.wire_length_m).collect::<Vec<_>>(),
        [0.15053, 0.23216, 0.34759]
    );
    assert_eq!(
        s.iter().map(|s| s.wire_splay_cosine).collect::<Vec<_>>(),
        [1.0, 0.5, 1.0]
    );
    for s in s {
        assert_eq!(s.pitch_inertia_kg_m2, 0.0);
        assert_eq!((s.break_off_above_m, s.break_off_below_m), (0.0, 0.0));
        assert_eq!(s.wire_half_separation_m, 0.0);
        assert_eq!(s.wire_count, 0);
        assert_eq!((s.wire_radius_m, s.wire_youngs_modulus_pa), (0.0, 0.0));
    }
    assert_eq!(d.estimator.state_weights, [2.0; 3]);
    assert_eq!(d.output.module_prefix, "TRIPLE_X");
    assert_eq!(d.output.fixed_point.coefficient_bits, 16);
    assert_eq!(d.output.fixed_point.step_tolerance, 0.01);
}

#[test]
fn x_design_checks_pitch_fields_when_given() {
    let text = X_ONLY.replace(
        r#""mass_kg": 2.9,"#,
        r#""mass_kg": 2.9, "pitch_inertia_kg_m2": -1,"#,
    );
    let e = err(&text);
    assert_eq!(e.path, "plant.pendulum.stages[1].pitch_inertia_kg_m2");
    assert_eq!(e.message, "must be > 0, found -1");
}

#[test]
fn matrices_design() {
    let d = ok(MATRICES);
    assert_eq!(d.coordinates, ["x1", "x2"]);
    let PlantSpec::Matrices(m) = &d.plant else {
        panic!("expected matrices")
    };
    assert_eq!(m.mass, DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]));
    assert_eq!(
        m.stiffness,
        DMatrix::from_row_slice(2, 2, &[300.0, -100.0, -100.0, 100.0])
    );
    assert_eq!(m.ground_input, DVector::from_vec(vec![200.0, 0.0]));
    assert_eq!(d.target, 1);
    assert_eq!(d.control.modes[0].pole_ratio, 3.0);
    assert_eq!(d.estimator.measurement_ratios, [1.0, 10.0]);
    assert_eq!(d.noise.as_ref().map(|n| n.sensors.len()), Some(1));
    assert_eq!(d.output.module_prefix, "TWO");
    assert_eq!(d.output.sections_per_bank, 2);
}

#[test]
fn matrices_within_symmetry_tolerance_are_symmetrised() {
    let text = MATRICES.replace("[[300.0, -100.0]", "[[300.0, -100.00000000001]");
    let d = ok(&text);
    let PlantSpec::Matrices(m) = &d.plant else {
        panic!("expected matrices")
    };
    assert_eq!(m.stiffness[(0, 1)], m.stiffness[(1, 0)]);
    let text = MATRICES.replace("[[300.0, -100.0]", "[[300.0, -100.000001]");
    let e = err(&text);
    assert_eq!(e.path, "plant.matrices.stiffness[0][1]");
}

#[test]
fn error_display_forms() {
    let e = err(&FULL_X_PITCH.replace(r#""pole_q": 0.9"#, r#""pole_q": -0.3"#));
    assert_eq!(e.kind, DesignErrorKind::Value);
    assert_eq!(
        e.to_string(),
        "test.json: control.modes[1].pole_q: must be > 0, found -0.3"
    );
    assert_eq!((e.line, e.column), (None, None));

    let e = err("{\n  \"name\": \"a\",\n  \"sample_rate_hz\": ,\n}");
    assert_eq!(e.kind, DesignErrorKind::Syntax);
    assert_eq!((e.line, e.column), (Some(3), Some(21)));
    assert_eq!(
        e.to_string(),
        "test.json:3:21: invalid JSON: expected value"
    );

    let e = err("[]");
    assert_eq!(e.kind, DesignErrorKind::Schema);
    assert_eq!(e.path, "");
    assert_eq!(
        e.to_string(),
        "test.json: (top level): invalid type: array, expected a design object"
    );

    let e = err(&FULL_X_PITCH.replace(r#""gain": 0.5"#, r#""gain": "high""#));
    assert_eq!(e.kind, DesignErrorKind::Schema);
    assert_eq!(e.path, "control.modes[0].gain");
    assert_eq!(
        e.message,
        "invalid type: string \"high\", expected a number"
    );
    assert!(e.line.is_some() && e.column.is_some());
}

#[test]
fn missing_and_duplicate_fields_point_at_the_field() {
    let e = err(&MINIMAL_X_PITCH.replace(r#""wire_length_m": 0.3,"#, ""));
    assert_eq!(e.path, "plant.pendulum.stages[1].wire_length_m");
    assert_eq!(e.message, "required field is missing");
    let e = err(&MINIMAL_X_PITCH.replace(r#""gain": 0 }"#, r#""gain": 0, "gain": 1 }"#));
    assert_eq!(e.path, "control.modes[1].gain");
    assert_eq!(e.message, "field is given more than once");
}

#[test]
fn non_finite_numbers_are_rejected() {
    for literal in ["NaN", "Infinity", "-Infinity", "1e999", "-1e400"] {
        let e = err(&MINIMAL_X_PITCH.replace(
            r#""measurement_weight": 1e-3"#,
            &format!(r#""measurement_weight": {literal}"#),
        ));
        assert_eq!(e.kind, DesignErrorKind::Syntax, "{literal}: {e}");
        assert_eq!(e.path, "estimator.measurement_weight", "{literal}: {e}");
        assert!(e.message.contains("finite"), "{literal}: {e}");
    }
}

#[test]
fn noise_sensor_given_twice() {
    let text = MATRICES.replace(
        r#""sensors": { "S2": { "frequency_hz": [1], "asd": [0] } }"#,
        r#""sensors": { "S2": { "frequency_hz": [1], "asd": [0] }, "S2": { "frequency_hz": [2], "asd": [0] } }"#,
    );
    let e = err(&text);
    assert_eq!(
        e.to_string(),
        "test.json: noise.sensors.S2: sensor \"S2\" is given more than once"
    );
}

#[test]
fn design_name_keywords_and_long_default_prefix() {
    for keyword in ["type", "Self", "yield", "auto", "int", "_Bool"] {
        let e = err(&MINIMAL_X_PITCH.replace(r#""double_xp""#, &format!("\"{keyword}\"")));
        assert_eq!(e.path, "name", "{keyword}");
    }
    ok(&MINIMAL_X_PITCH.replace(r#""double_xp""#, r#""typed""#));
    let e = err(&MINIMAL_X_PITCH.replace(r#""double_xp""#, r#""a_rather_long_design_name""#));
    assert_eq!(e.path, "name");
    assert!(
        e.message.starts_with("must be at most 20 characters"),
        "{e}"
    );
}

#[test]
fn load_hashes_the_exact_bytes_and_reports_io_errors() {
    let dir = std::env::temp_dir().join(format!("modalgen-design-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("d.json");
    // CRLF line endings: the hash is of the bytes as read, not of normalised text.
    let text = MATRICES.replace('\n', "\r\n");
    std::fs::write(&path, &text).expect("write");
    let d = load(&path).expect("valid");
    assert_eq!(d.sha256, sha256_hex(text.as_bytes()));
    assert_ne!(d.sha256, sha256_hex(MATRICES.as_bytes()));

    let mut bytes = MATRICES.as_bytes().to_vec();
    bytes.splice(2..2, [b'\n', 0xC3]);
    std::fs::write(&path, &bytes).expect("write");
    let e = load(&path).expect_err("not UTF-8");
    assert_eq!(e.kind, DesignErrorKind::Encoding);
    assert_eq!((e.line, e.column), (Some(3), Some(1)));

    let missing = dir.join("missing.json");
    let e = load(&missing).expect_err("missing");
    assert_eq!(e.kind, DesignErrorKind::Io);
    assert!(e.to_string().starts_with(&format!(
        "{}: cannot read the design file: ",
        missing.display()
    )));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sha256_of_known_input() {
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}

#[test]
fn number_formatting_in_messages() {
    use super::validate::num;
    assert_eq!(num(-0.3), "-0.3");
    assert_eq!(num(0.0), "0");
    assert_eq!(num(16384.0), "16384");
    assert_eq!(num(1e-300), "1e-300");
    assert_eq!(num(2.2e11), "2.2e11");
}

#[test]
fn duplicate_stage_names_are_rejected() {
    let e = err(&X_ONLY.replace(r#""name": "M3""#, r#""name": "M1""#));
    assert_eq!(
        e.to_string(),
        "test.json: plant.pendulum.stages[2].name: stage names must be unique, found \"M1\" again (first at plant.pendulum.stages[0])"
    );
}

#[test]
fn matrices_coordinates_must_be_unique_names() {
    let e = err(&MATRICES.replace(r#"["x1", "x2"]"#, r#"["x1", "x1"]"#));
    assert_eq!(e.path, "plant.matrices.coordinates[1]");
    let e = err(&MATRICES.replace(r#"["x1", "x2"]"#, r#"["x1", "x 2"]"#));
    assert_eq!(e.path, "plant.matrices.coordinates[1]");
}

/// `MINIMAL_X_PITCH` (one sensor, two actuators) with `output.fixed_point` set to `fp`.
fn with_fixed_point(fp: &str) -> String {
    MINIMAL_X_PITCH.replace(
        r#""estimator": { "measurement_weight": 1e-3 }"#,
        &format!(
            r#""estimator": {{ "measurement_weight": 1e-3 }}, "output": {{ "fixed_point": {fp} }}"#
        ),
    )
}

#[test]
fn fixed_point_fields_are_each_optional() {
    // An empty object: every default.
    let d = ok(&with_fixed_point("{}"));
    assert_eq!(d.output.fixed_point.coefficient_bits, 32);
    assert_eq!(d.output.fixed_point.step_tolerance, 1e-3);
    assert_eq!(d.output.fixed_point.step_fraction, 0.5);
    // One number applies to every channel; an array gives one per channel, design order.
    let d = ok(&with_fixed_point(
        r#"{ "coefficient_bits": 24, "step_fraction": 1, "sensor_full_scale": 2.5e-4,
             "actuator_full_scale": [0.5, 3] }"#,
    ));
    let fp = &d.output.fixed_point;
    assert_eq!(fp.coefficient_bits, 24);
    assert_eq!(fp.step_tolerance, 1e-3);
    assert_eq!(fp.step_fraction, 1.0);
    assert_eq!(fp.sensor_full_scale, [2.5e-4]);
    assert_eq!(fp.actuator_full_scale, [0.5, 3.0]);
    let d = ok(&with_fixed_point(
        r#"{ "sensor_full_scale": [7], "actuator_full_scale": 2 }"#,
    ));
    assert_eq!(d.output.fixed_point.sensor_full_scale, [7.0]);
    assert_eq!(d.output.fixed_point.actuator_full_scale, [2.0, 2.0]);
}

#[test]
fn fixed_point_fields_are_validated_with_their_paths() {
    for (fp, expected) in [
        (
            r#"{ "coefficient_bits": 33 }"#,
            "test.json: output.fixed_point.coefficient_bits: must be an integer in 16..=32, found 33",
        ),
        (
            r#"{ "step_tolerance": 0 }"#,
            "test.json: output.fixed_point.step_tolerance: must be > 0, found 0",
        ),
        (
            r#"{ "step_fraction": 1.5 }"#,
            "test.json: output.fixed_point.step_fraction: must be in (0, 1] (the step amplitude \
             as a fraction of full scale), found 1.5",
        ),
        (
            r#"{ "step_fraction": 0 }"#,
            "test.json: output.fixed_point.step_fraction: must be in (0, 1] (the step amplitude \
             as a fraction of full scale), found 0",
        ),
        (
            r#"{ "sensor_full_scale": -1 }"#,
            "test.json: output.fixed_point.sensor_full_scale: must be > 0, found -1",
        ),
        (
            r#"{ "actuator_full_scale": [1, 0] }"#,
            "test.json: output.fixed_point.actuator_full_scale[1]: must be > 0, found 0",
        ),
        (
            r#"{ "actuator_full_scale": [1, 2, 3] }"#,
            "test.json: output.fixed_point.actuator_full_scale: must be one number or an array \
             with one entry per actuator (2, in design order), found an array of 3",
        ),
        (
            r#"{ "sensor_full_scale": [] }"#,
            "test.json: output.fixed_point.sensor_full_scale: must be one number or an array \
             with one entry per sensor (1, in design order), found an array of 0",
        ),
    ] {
        assert_eq!(err(&with_fixed_point(fp)).to_string(), expected, "{fp}");
    }
    // Wrong types and unknown fields are reported at the field.
    let e = err(&with_fixed_point(r#"{ "sensor_full_scale": "big" }"#));
    assert_eq!(e.path, "output.fixed_point.sensor_full_scale", "{e}");
    let e = err(&with_fixed_point(r#"{ "full_scale": 1 }"#));
    assert!(e.to_string().contains("full_scale"), "{e}");
}

#[test]
fn r2_is_the_second_ratio_and_setting_it_scales_the_others_after_the_first() {
    let spec = |ratios: Vec<f64>| EstimatorSpec {
        state_weights: vec![1.0],
        measurement_weight: 0.04,
        measurement_ratios: ratios,
    };
    let three = spec(vec![2.0, 500.0, 100.0]);
    assert_eq!(three.r2(), 500.0);
    assert_eq!(three.with_r2(1000.0), vec![2.0, 1000.0, 200.0]);
    assert_eq!(spec(vec![1.0, 500.0]).with_r2(50.0), vec![1.0, 50.0]);
    let one = spec(vec![3.0]);
    assert_eq!(one.r2(), 1.0);
    assert_eq!(one.with_r2(7.0), vec![3.0]);
}

#[test]
fn rotations_are_pitch_roll_and_yaw() {
    for c in ["M1.pitch", "TOP.roll", "TST.yaw"] {
        assert!(Dofs::is_rotation(c), "{c}");
    }
    for c in ["M1.x", "TOP.y", "TST.z", "yaw", "M1.yawn"] {
        assert!(!Dofs::is_rotation(c), "{c}");
    }
}
