//! The foton filter file: reader and writer against a real foton-written file, the C printf
//! formats against glibc, RCG-style errors, the rendered files of the shipped designs read
//! back, install into a real file, and the checker (docs/foton-file.md).
//!
//! `tests/data/foton/L1ISIHAM4.txt` is a real foton-written file (terrencetec/seibot, MIT;
//! see the README there). Line numbers quoted below refer to it.

// Numbers are copied from the file exactly as foton printed them (%.24e, %.16f).
#![allow(clippy::excessive_precision)]

mod common;

use modalgen::emit;
use modalgen::foton::{
    self, ChangeKind, CheckOptions, DesignKind, FotonError, Item, LineProblem, SectionOutcome,
};
use modalgen::sos::{Cascade, Sos};

fn reference() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/foton/L1ISIHAM4.txt"
    ))
    .expect("tests/data/foton/L1ISIHAM4.txt")
}

/// L1ISIHAM4.txt with its rate line changed to 16384 Hz (the shipped designs' rate).
fn reference_at_16384() -> String {
    let text = reference();
    let changed = text.replacen("# SAMPLING RATE 4096\n", "# SAMPLING RATE 16384\n", 1);
    assert_ne!(changed, text);
    changed
}

fn rendered(name: &str) -> (modalgen::Generated, String) {
    let g = common::generate(name);
    let text = emit::foton::render(&g, &format!("designs/{name}.json")).expect("render");
    (g, text)
}

fn line_problem(text: &str) -> (usize, LineProblem) {
    match foton::parse(text) {
        Err(FotonError::Line { line, problem }) => (line, problem),
        other => panic!("expected a line error, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------
// Reader and writer on L1ISIHAM4.txt

#[test]
fn l1isiham4_round_trips_byte_for_byte_from_the_rules() {
    let text = reference();
    let file = foton::parse(&text).expect("L1ISIHAM4.txt parses");
    assert_eq!(
        foton::write(&file),
        text,
        "parse → write is not the identity"
    );
    // Every element was printed from its values with foton's rules, none from kept lines:
    // the layout rules of docs/foton-file.md reproduce the file on their own.
    assert_eq!(file.verbatim_count(), 0);

    assert_eq!(file.sample_rate_hz(), Some(4096.0));
    let listed = file.listed_modules();
    let blocks: Vec<&str> = file.modules.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(listed.len(), 230);
    assert_eq!(listed, blocks, "# MODULES order = block order");
    assert!(listed.windows(2).all(|w| w[0].as_bytes() < w[1].as_bytes()));

    let sections: Vec<&foton::Section> = file.sections().map(|(_, s)| s).collect();
    let rows: usize = sections.iter().map(|s| s.rows.len()).sum();
    assert_eq!(sections.len(), 295);
    // 1,226 coefficient lines (docs/foton-file.md): 295 declarations + 931 continuations.
    assert_eq!(rows, 1226);
    assert_eq!(file.designs().count(), 295);
    // Every section is in its own module's block.
    assert!(file.sections().all(|(b, s)| b == Some(s.module.as_str())));
    // HAM4_TEST1 is an empty module: banner, separator and blank line only
    // (docs/foton-file.md#layout-foton-writes-and-modalgen-writes).
    let test1 = file.module("HAM4_TEST1").expect("HAM4_TEST1");
    assert_eq!(
        test1.items,
        vec![
            Item::Comment(foton::separator()),
            Item::Comment(String::new())
        ]
    );
    println!(
        "L1ISIHAM4.txt: {} bytes, {} modules, {} sections, {} coefficient lines, {} DESIGN \
         lines; written back byte for byte, 0 lines kept verbatim",
        text.len(),
        blocks.len(),
        sections.len(),
        rows,
        file.designs().count()
    );
}

/// Bytes that are not UTF-8 in an operator's comment: the file decodes as Latin-1, checks
/// clean, and decode → parse → write → encode gives it back byte for byte.
#[test]
fn l1isiham4_with_latin1_comments_round_trips_byte_for_byte() {
    let text = reference();
    assert_eq!(
        foton::decode(text.as_bytes()).expect("decode").encoding,
        foton::Encoding::Utf8
    );
    let mut bytes = text.into_bytes();
    // "# Computer generated file: DO NOT EDIT" → "…EDIT (modifi\xE9 \xA9 op\xE9rateur)", and
    // a comment with every byte 0x80–0xFF after the first DESIGN line of HAM4_CPSINF_H1.
    let insert = |bytes: &mut Vec<u8>, after: &[u8], what: &[u8]| {
        let at = bytes
            .windows(after.len())
            .position(|w| w == after)
            .expect("anchor")
            + after.len();
        bytes.splice(at..at, what.iter().copied());
    };
    insert(
        &mut bytes,
        b"DO NOT EDIT",
        b" (modifi\xE9 \xA9 op\xE9rateur)",
    );
    let high: Vec<u8> = [b"\n# ".as_slice(), &(0x80..=0xFFu8).collect::<Vec<u8>>()].concat();
    insert(
        &mut bytes,
        b"# DESIGN   HAM4_CPSINF_H1 0 zpk([1.5916], [0.1447], 30.5176, \"n\")",
        &high,
    );
    let decoded = foton::decode(&bytes).expect("decode");
    assert_eq!(decoded.encoding, foton::Encoding::Latin1);
    let file = foton::parse(&decoded.text).expect("parse");
    let written = foton::write(&file);
    assert_eq!(
        foton::encode(&written, decoded.encoding).expect("encode"),
        bytes
    );
    let report = foton::check(&decoded.text, &CheckOptions::default()).expect("check");
    assert!(report.passed(), "{}", report.summary());
    // Every zpk/gain design of the file (with butter, cheby1, cheby2, ellip, notch and
    // resgain factors; foton/prototypes.rs, foton/resonances.rs).
    assert_eq!(report.matching(DesignKind::Zpk), 273);

    // The same byte in a coefficient line is an error naming the line and the byte.
    let mut bad = reference().into_bytes();
    insert(&mut bad, b"Crs_Cal_V2", b"\xE9");
    match foton::decode(&bad) {
        Err(FotonError::Line {
            line: 1805,
            problem:
                LineProblem::InvalidUtf8 {
                    column: 47,
                    byte: 0xE9,
                },
        }) => {}
        other => panic!("{other:?}"),
    }
}

/// The filter files modalgen renders are ASCII, so merging them into a Latin-1 file and
/// encoding the result as Latin-1 writes exactly the rendered bytes.
#[test]
fn committed_rendered_filter_files_are_ascii() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("generated");
    let mut seen = 0;
    for dir in std::fs::read_dir(&root).expect("generated/") {
        let dir = dir.expect("entry").path();
        for f in std::fs::read_dir(&dir).expect("design folder") {
            let f = f.expect("entry").path();
            if f.extension().is_some_and(|e| e == "txt") {
                let bytes = std::fs::read(&f).expect("read");
                assert!(bytes.is_ascii(), "{} is not ASCII", f.display());
                seen += 1;
            }
        }
    }
    assert!(seen >= common::shipped_files().len(), "{seen} filter files");
}

#[test]
fn l1isiham4_known_values() {
    let file = foton::parse(&reference()).expect("parse");
    // Lines 1805-1808 (docs/foton-file.md).
    let s0 = file.section("HAM4_CPSINF_H1", 0).expect("HAM4_CPSINF_H1 0");
    assert_eq!(s0.line, 1805);
    assert_eq!(
        (s0.switching, s0.ramp, s0.timeout, s0.name.as_str()),
        (24, 300, 8192, "Crs_Cal_V2")
    );
    assert_eq!(s0.gain, 2.777578901428052748912023e+00);
    assert_eq!(
        s0.rows,
        vec![Sos {
            a1: -0.9997780576110270,
            a2: 0.0,
            b1: -0.9975614917559178,
            b2: 0.0
        }]
    );
    assert_eq!(
        file.design("HAM4_CPSINF_H1", 0).as_deref(),
        Some(r#"zpk([1.5916], [0.1447], 30.5176, "n")"#)
    );
    let s5 = file.section("HAM4_CPSINF_H1", 5).expect("section 5");
    assert_eq!(
        (s5.name.as_str(), s5.gain),
        ("LP0.8", 6.132161274086619408285603e-04)
    );
    let s6 = file.section("HAM4_CPSINF_H1", 6).expect("section 6");
    assert_eq!(s6.gain, 9.949506782221031464530370e-01);
    assert_eq!(
        s6.rows[1],
        Sos {
            a1: -1.9907353660220719,
            a2: 0.9907946918953489,
            b1: -1.9999851597705920,
            b2: 0.9999999999999999
        }
    );
    assert_eq!(s6.rows[0].b2, 1.0000000000000002);
    assert_eq!(
        file.design("HAM4_CPSINF_H1", 6).as_deref(),
        Some(r#"cheby2("BandStop",2,20,0.8,3)"#)
    );

    // A wrapped quack sos() DESIGN (lines 110-121) and its section (line 124).
    let d = file
        .designs()
        .map(|(_, d)| d)
        .find(|d| d.module == "HAM4_BLND_RX_SUPERSENS1_DISP" && d.index == 0)
        .expect("DESIGN");
    assert_eq!((d.line, d.chunks.len()), (110, 12));
    let text = d.text();
    assert!(text.starts_with("sos( 0.000000002429,   [  -1.97880140959303;   0.97885462446956;"));
    assert!(text.ends_with("0.99984819097896;  ],\"o\")"));
    let quack = file
        .section("HAM4_BLND_RX_SUPERSENS1_DISP", 0)
        .expect("section");
    assert_eq!(
        (quack.rows.len(), quack.gain),
        (6, 2.429000000000000194088582e-09)
    );
    let notch = file
        .section("HAM4_BLND_RX_SUPERSENS1_DISP", 1)
        .expect("notch");
    assert_eq!((notch.switching, notch.ramp, notch.timeout), (22, 8192, 0));

    // Line 150: the improper design, section name `Unknown`, a negative gain.
    let unknown = file
        .section("HAM4_BLND_RX_SUPERSENS1_INERT_HI", 1)
        .expect("INERT_HI 1");
    assert_eq!(unknown.line, 150);
    assert_eq!(unknown.name, "Unknown");
    assert_eq!(unknown.gain, -4.980826046394592594879214e+03);
    assert_eq!(
        unknown.rows[1],
        Sos {
            a1: 0.2179580984608620,
            a2: 0.0,
            b1: -1.0,
            b2: 0.0
        }
    );
    // Lines 357-359: a gain-only section is one all-zero SOS
    // (docs/conventions.md#sos-form-and-coefficient-order).
    let gain_only = file
        .section("HAM4_BLND_RX_SUPERSENS8_DISP", 0)
        .expect("CPS_ONLY");
    assert_eq!(gain_only.line, 359);
    assert_eq!((gain_only.name.as_str(), gain_only.gain), ("CPS_ONLY", 1.0));
    assert_eq!(gain_only.rows, vec![Sos::IDENTITY]);
}

// ---------------------------------------------------------------------------------------
// C printf formats

/// `(bits, %.24e, %21.16f, %.17g)` printed by glibc 2.x `printf` (a C program compiled
/// with `cc`, values as bit patterns; the comments are `%a`). Includes gains and
/// coefficients of L1ISIHAM4.txt, exact ties (2⁻¹⁷ and 3·2⁻¹⁶ at 16 decimals), negative
/// zero, values that round to `-0.0000000000000000`, subnormals and the extremes.
const GLIBC: &[(u64, &str, &str, &str)] = &[
    (
        0x0000000000000000, // 0x0p+0
        "0.000000000000000000000000e+00",
        "   0.0000000000000000",
        "0",
    ),
    (
        0x8000000000000000, // -0x0p+0
        "-0.000000000000000000000000e+00",
        "  -0.0000000000000000",
        "-0",
    ),
    (
        0x3ff0000000000000, // 0x1p+0
        "1.000000000000000000000000e+00",
        "   1.0000000000000000",
        "1",
    ),
    (
        0xbff0000000000000, // -0x1p+0
        "-1.000000000000000000000000e+00",
        "  -1.0000000000000000",
        "-1",
    ),
    (
        0x3fe0000000000000, // 0x1p-1
        "5.000000000000000000000000e-01",
        "   0.5000000000000000",
        "0.5",
    ),
    (
        0x4004000000000000, // 0x1.4p+1
        "2.500000000000000000000000e+00",
        "   2.5000000000000000",
        "2.5",
    ),
    (
        0x3ff4000000000000, // 0x1.4p+0
        "1.250000000000000000000000e+00",
        "   1.2500000000000000",
        "1.25",
    ),
    (
        0x3fb999999999999a, // 0x1.999999999999ap-4
        "1.000000000000000055511151e-01",
        "   0.1000000000000000",
        "0.10000000000000001",
    ),
    (
        0x3fd5555555555555, // 0x1.5555555555555p-2
        "3.333333333333333148296163e-01",
        "   0.3333333333333333",
        "0.33333333333333331",
    ),
    (
        0xbfe5555555555555, // -0x1.5555555555555p-1
        "-6.666666666666666296592325e-01",
        "  -0.6666666666666666",
        "-0.66666666666666663",
    ),
    (
        0x4006387b497d8b75, // 0x1.6387b497d8b75p+1
        "2.777578901428052748912023e+00",
        "   2.7775789014280527",
        "2.7775789014280527",
    ),
    (
        0x3f4418079b3679d4, // 0x1.418079b3679d4p-11
        "6.132161274086619408285603e-04",
        "   0.0006132161274087",
        "0.00061321612740866194",
    ),
    (
        0x3e24dd6d6fd614bd, // 0x1.4dd6d6fd614bdp-29
        "2.429000000000000194088582e-09",
        "   0.0000000024290000",
        "2.4290000000000002e-09",
    ),
    (
        0xc0b374d377c6c9c1, // -0x1.374d377c6c9c1p+12
        "-4.980826046394592594879214e+03",
        "-4980.8260463945925949",
        "-4980.8260463945926",
    ),
    (
        0x3f20047028c25161, // 0x1.0047028c25161p-13
        "1.222025788406673398479169e-04",
        "   0.0001222025788407",
        "0.00012220257884066734",
    ),
    (
        0xbfeffe2e8d965417, // -0x1.ffe2e8d965417p-1
        "-9.997780576110270045475659e-01",
        "  -0.9997780576110270",
        "-0.999778057611027",
    ),
    (
        0x3feff8d319657f9b, // 0x1.ff8d319657f9bp-1
        "9.991240974450080747359948e-01",
        "   0.9991240974450081",
        "0.99912409744500807",
    ),
    (
        0x3ff0000000000001, // 0x1.0000000000001p+0
        "1.000000000000000222044605e+00",
        "   1.0000000000000002",
        "1.0000000000000002",
    ),
    (
        0x3fefffffffffffff, // 0x1.fffffffffffffp-1
        "9.999999999999998889776975e-01",
        "   0.9999999999999999",
        "0.99999999999999989",
    ),
    (
        0x3ee0000000000000, // 0x1p-17
        "7.629394531250000000000000e-06",
        "   0.0000076293945312",
        "7.62939453125e-06",
    ),
    (
        0x3ef8000000000000, // 0x1.8p-16
        "2.288818359375000000000000e-05",
        "   0.0000228881835938",
        "2.288818359375e-05",
    ),
    (
        0xbef8000000000000, // -0x1.8p-16
        "-2.288818359375000000000000e-05",
        "  -0.0000228881835938",
        "-2.288818359375e-05",
    ),
    (
        0x3c30000000000000, // 0x1p-60
        "8.673617379884035472059622e-19",
        "   0.0000000000000000",
        "8.6736173798840355e-19",
    ),
    (
        0xbbc79ca10c924223, // -0x1.79ca10c924223p-67
        "-9.999999999999999451532715e-21",
        "  -0.0000000000000000",
        "-9.9999999999999995e-21",
    ),
    (
        0x3c8cd2b297d889bc, // 0x1.cd2b297d889bcp-55
        "4.999999999999999895488934e-17",
        "   0.0000000000000000",
        "4.9999999999999999e-17",
    ),
    (
        0xbc8cd2b297d889bc, // -0x1.cd2b297d889bcp-55
        "-4.999999999999999895488934e-17",
        "  -0.0000000000000000",
        "-4.9999999999999999e-17",
    ),
    (
        0x3c8cd2b297d889bc, // 0x1.cd2b297d889bcp-55
        "4.999999999999999895488934e-17",
        "   0.0000000000000000",
        "4.9999999999999999e-17",
    ),
    (
        0x7e37e43c8800759c, // 0x1.7e43c8800759cp+996
        "1.000000000000000052504760e+300",
        "1000000000000000052504760255204420248704468581108159154915854115511802457988908195786371375080447864043704443832883878176942523235360430575644792184786706982848387200926575803737830233794788090059368953234970799945081119038967640880074652742780142494579258788820056842838115669472196386865459400540160.0000000000000000",
        "1.0000000000000001e+300",
    ),
    (
        0x7fefffffffffffff, // 0x1.fffffffffffffp+1023
        "1.797693134862315708145274e+308",
        "179769313486231570814527423731704356798070567525844996598917476803157260780028538760589558632766878171540458953514382464234321326889464182768467546703537516986049910576551282076245490090389328944075868508455133942304583236903222948165808559332123348274797826204144723168738177180919299881250404026184124858368.0000000000000000",
        "1.7976931348623157e+308",
    ),
    (
        0x0010000000000000, // 0x1p-1022
        "2.225073858507201383090233e-308",
        "   0.0000000000000000",
        "2.2250738585072014e-308",
    ),
    (
        0x0000000000000001, // 0x0.0000000000001p-1022
        "4.940656458412465441765688e-324",
        "   0.0000000000000000",
        "4.9406564584124654e-324",
    ),
    (
        0x423cbe991a145879, // 0x1.cbe991a145879p+36
        "1.234567890123455963134766e+11",
        "123456789012.3455963134765625",
        "123456789012.3456",
    ),
    (
        0x44b52d02c7e14af6, // 0x1.52d02c7e14af6p+76
        "9.999999999999999161139200e+22",
        "99999999999999991611392.0000000000000000",
        "9.9999999999999992e+22",
    ),
    (
        0x3ee4f8b588e368f1, // 0x1.4f8b588e368f1p-17
        "1.000000000000000081803054e-05",
        "   0.0000100000000000",
        "1.0000000000000001e-05",
    ),
    (
        0x4341c37937e08000, // 0x1.1c37937e08p+53
        "1.000000000000000000000000e+16",
        "10000000000000000.0000000000000000",
        "10000000000000000",
    ),
    (
        0x4376345785d8a000, // 0x1.6345785d8ap+56
        "1.000000000000000000000000e+17",
        "100000000000000000.0000000000000000",
        "1e+17",
    ),
    (
        0x3f1a36e2eb1c432d, // 0x1.a36e2eb1c432dp-14
        "1.000000000000000047921736e-04",
        "   0.0001000000000000",
        "0.0001",
    ),
    (
        0x3ee9e0fcaf9380fc, // 0x1.9e0fcaf9380fcp-17
        "1.234000000000000043685541e-05",
        "   0.0000123400000000",
        "1.234e-05",
    ),
    (
        0x3d8ff00000000000, // 0x1.ffp-39
        "3.630873379734111949801445e-12",
        "   0.0000000000036309",
        "3.6308733797341119e-12",
    ),
    (
        0x3de1f8d31739b532, // 0x1.1f8d31739b532p-33
        "1.307632991580988178536047e-10",
        "   0.0000000001307633",
        "1.3076329915809882e-10",
    ),
    (
        0x3f43ff5dc130ec49, // 0x1.3ff5dc130ec49p-11
        "6.102760111227424665372721e-04",
        "   0.0006102760111227",
        "0.00061027601112274247",
    ),
];

#[test]
fn printf_formats_match_glibc() {
    for &(bits, e24, f21, g17) in GLIBC {
        let x = f64::from_bits(bits);
        assert_eq!(foton::format::c_exp(x, 24), e24, "%.24e of {x:e}");
        assert_eq!(foton::format::c_fixed(x, 21, 16), f21, "%21.16f of {x:e}");
        assert_eq!(foton::format::c_general(x, 17), g17, "%.17g of {x:e}");
        // %.24e and %.17g round-trip every double (docs/foton-file.md).
        assert_eq!(e24.parse::<f64>().map(f64::to_bits), Ok(bits));
        assert_eq!(g17.parse::<f64>().map(f64::to_bits), Ok(bits));
    }
}

// ---------------------------------------------------------------------------------------
// RCG-style errors (docs/foton-file.md, "What the front end reads")

const DECL: &str = "M 0 21 1 0 0 S 1.0 0.5 0 0 0";

#[test]
fn rcg_errors_name_the_line_and_the_rule() {
    let header = "# FILTERS FOR ONLINE SYSTEM\n#\n";
    let case = |line: &str| format!("{header}{line}\n");
    let long_module = "M".repeat(40);
    let long_name = "N".repeat(32);

    let (l, p) = line_problem(&case("M 0 21 1 0 0 S 1.0 0.5 0 0"));
    assert_eq!(
        (l, p.clone()),
        (
            3,
            LineProblem::FieldCount {
                found: 11,
                hint: String::new()
            }
        )
    );
    let message = FotonError::Line {
        line: l,
        problem: p,
    }
    .to_string();
    assert!(
        message.starts_with("line 3: a coefficient line needs 12 fields"),
        "{message}"
    );
    assert!(message.contains("Invalid line"), "{message}");

    for bad in ["10", "-1", "1.0", "x"] {
        let (l, p) = line_problem(&case(&format!("M {bad} 21 1 0 0 S 1.0 0.5 0 0 0")));
        assert_eq!((l, p), (3, LineProblem::Index { found: bad.into() }));
    }
    for bad in ["10", "15", "20", "31", "2l"] {
        let (_, p) = line_problem(&case(&format!("M 0 {bad} 1 0 0 S 1.0 0.5 0 0 0")));
        assert_eq!(p, LineProblem::SwitchingType { found: bad.into() });
    }
    for bad in ["0", "11", "1.5"] {
        let (_, p) = line_problem(&case(&format!("M 0 21 {bad} 0 0 S 1.0 0.5 0 0 0")));
        assert_eq!(p, LineProblem::SosCount { found: bad.into() });
    }
    let (_, p) = line_problem(&case("M 0 24 1 300.0 8192 S 1.0 0.5 0 0 0"));
    assert_eq!(
        p,
        LineProblem::NotAnInteger {
            field: 5,
            what: "ramp",
            found: "300.0".into()
        }
    );
    let (_, p) = line_problem(&case("M 0 24 1 300 -1 S 1.0 0.5 0 0 0"));
    assert_eq!(
        p,
        LineProblem::NotAnInteger {
            field: 6,
            what: "timeout",
            found: "-1".into()
        }
    );
    let (_, p) = line_problem(&case(&format!("M 0 21 1 0 0 {long_name} 1.0 0.5 0 0 0")));
    assert_eq!(
        p,
        LineProblem::SectionNameTooLong {
            name: long_name.clone(),
            length: 32
        }
    );
    let (_, p) = line_problem(&case(&format!("{long_module} 0 21 1 0 0 S 1.0 0.5 0 0 0")));
    assert_eq!(
        p,
        LineProblem::ModuleNameTooLong {
            name: long_module.clone(),
            length: 40
        }
    );
    let (_, p) = line_problem(&case("M 0 21 1 0 0 S nan 0.5 0 0 0"));
    assert_eq!(
        p,
        LineProblem::NotANumber {
            field: 8,
            what: "gain".into(),
            found: "nan".into()
        }
    );
    let (_, p) = line_problem(&case("M 0 21 1 0 0 S 1.0 0.5 0 0 1e999"));
    assert_eq!(
        p,
        LineProblem::NotANumber {
            field: 12,
            what: "b2".into(),
            found: "1e999".into()
        }
    );
    // Limits themselves are accepted: 39-character module, 31-character name, 10 SOS,
    // index 9, types 11 and 24, and more than 12 fields (the RCG ignores the rest).
    let ok = format!(
        "{} 9 11 1 0 0 {} 1.0 0.5 0 0 0 extra\n{} 0 24 10 300 8192 S 1 0 0 0 0\n{}",
        "M".repeat(39),
        "N".repeat(31),
        "M".repeat(39),
        "  0 0 0 0\n".repeat(9)
    );
    assert!(foton::parse(&ok).is_ok());

    // Continuation lines: exactly nsos − 1, comments between them skipped.
    let (l, p) = line_problem(&format!("{header}M 0 21 3 0 0 S 1 0 0 0 0\n  0 0 0 0\n"));
    assert_eq!(
        (l, p),
        (
            4,
            LineProblem::MissingContinuation {
                module: "M".into(),
                index: 0,
                declared_on: 3,
                nsos: 3,
                expected: 2,
                found: 1,
                reached: "the end of the file"
            }
        )
    );
    let next_block = format!("{}\n", foton::banner("N").join("\n"));
    let (l, p) = line_problem(&format!(
        "{header}M 0 21 2 0 0 S 1 0 0 0 0\n#\n{next_block}"
    ));
    assert_eq!(l, 5, "the banner's line");
    assert!(matches!(
        p,
        LineProblem::MissingContinuation {
            reached: "a module banner",
            ..
        }
    ));
    let (l, p) = line_problem(&format!("{header}M 0 21 2 0 0 S 1 0 0 0 0\n  0 0 0\n"));
    assert_eq!(
        (l, p),
        (
            4,
            LineProblem::ContinuationFieldCount {
                module: "M".into(),
                index: 0,
                declared_on: 3,
                row: 2,
                found: 3
            }
        )
    );
    let (l, p) = line_problem(&format!("{header}M 0 21 1 0 0 S 1 0 0 0 0\n  0 0 0 0\n"));
    assert_eq!(l, 4);
    match p {
        LineProblem::FieldCount { found: 4, hint } => {
            assert!(hint.contains("line 3 has nsos = 1"), "{hint}")
        }
        other => panic!("{other:?}"),
    }

    // Line length: 1022 characters is the longest line the RCG reads whole.
    let ok = format!("{header}#{}\n", "x".repeat(1021));
    assert!(foton::parse(&ok).is_ok());
    let (l, p) = line_problem(&format!("{header}#{}\n", "x".repeat(1022)));
    assert_eq!((l, p), (3, LineProblem::TooLong { length: 1023 }));

    // CRLF: the RCG would fail to parse the last field of every coefficient line.
    let (l, p) = line_problem(&format!("{header}{DECL}\r\n"));
    assert_eq!((l, p), (3, LineProblem::CarriageReturn));
}

#[test]
fn hand_edited_files_round_trip_too() {
    // Non-canonical spacing, tabs, CRLF comments, comments between continuation lines, a
    // shortened banner, a DESIGN with a bare `\`, an odd MODULES wrap, no final newline.
    let canonical = format!(
        "A 1 21 1      0      0 T          1.000000000000000000000000e+00{}",
        "   0.5000000000000000   0.0000000000000000   0.0000000000000000   0.0000000000000000"
    );
    let lines = [
        "# FILTERS FOR ONLINE SYSTEM\r",
        "# MODULES A",
        "# MODULES B",
        "#SAMPLING RATE 4096",
        "# SAMPLING RATE 16384.0",
        "########",
        "###   A   ###",
        "########",
        "# DESIGN A 0 zpk([1],[2],3,\"n\")\\",
        "#  gain(2)",
        "# DESIGN   A 1 sos(1,[0.5;0;0;0],\"o\")",
        "A\t0 21 2 0 0 S 1.0 0.5 0 0 0 trailing words",
        "# a comment between continuation lines",
        "\t0.25 0 0 0 more",
        &canonical,
        "",
        "   # indented comment",
        " \t ",
        "B 0 11 1 0 0 X -2 0 0 0 0",
    ];
    let text = lines.join("\n");
    let text = text.as_str();
    let file = foton::parse(text).expect("parse");
    assert_eq!(foton::write(&file), text);
    assert!(!file.final_newline);
    assert_eq!(file.listed_modules(), ["A", "B"]);
    assert_eq!(file.sample_rate_hz(), Some(16384.0));
    assert_eq!(
        file.design("A", 0).as_deref(),
        Some("zpk([1],[2],3,\"n\")gain(2)")
    );
    let a0 = file.section("A", 0).expect("A 0");
    assert_eq!(a0.rows[1].a1, 0.25);
    assert_eq!(a0.layout.rows[0].comments_before.len(), 1);
    // Module B's coefficient line sits in A's block; the reader keeps it there.
    assert_eq!(file.sections().filter(|(b, _)| *b == Some("A")).count(), 3);
    // The canonical line of section A 1 needs no verbatim copy; the others do.
    assert!(
        file.section("A", 1)
            .expect("A 1")
            .layout
            .declaration
            .is_none()
    );
    assert!(file.verbatim_count() >= 6, "{}", file.verbatim_count());
    // Empty and blank-only texts.
    for t in ["", "\n", "#", "  \n\n"] {
        assert_eq!(foton::write(&foton::parse(t).expect("parse")), t);
    }
}

// ---------------------------------------------------------------------------------------
// The rendered files of the shipped designs

#[test]
fn rendered_files_have_foton_layout_and_read_back_exactly() {
    for name in &common::shipped() {
        let (g, text) = rendered(name);
        assert_eq!(text, rendered(name).1, "{name}: deterministic");
        let file = foton::parse(&text).expect("the rendered file parses");
        assert_eq!(foton::write(&file), text);
        assert_eq!(
            file.verbatim_count(),
            0,
            "{name}: every line in foton's layout"
        );
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[..4],
            [
                "# FILTERS FOR ONLINE SYSTEM",
                "#",
                "# Computer generated file: DO NOT EDIT",
                "#"
            ]
        );
        assert!(lines[4].starts_with(&format!(
            "# Generated by modalgen {}",
            env!("CARGO_PKG_VERSION")
        )));
        assert!(lines[4].contains(&g.design.sha256));
        assert_eq!(
            lines[5],
            format!("# Regenerate with: modalgen designs/{name}.json")
        );
        assert!(
            text.ends_with("\n\n"),
            "{name}: blank line after the last block"
        );
        assert!(lines.iter().all(|l| l.len() < foton::MAX_LINE_CHARS));
        assert_eq!(file.sample_rate_hz(), Some(g.design.sample_rate_hz));
        assert!(text.contains(&format!(
            "\n# SAMPLING RATE {}\n",
            g.design.sample_rate_hz as i64
        )));

        let mut names: Vec<&str> = g.controller.banks.iter().map(|b| b.name.as_str()).collect();
        names.sort();
        let blocks: Vec<&str> = file.modules.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(file.listed_modules(), names);
        assert_eq!(blocks, names);

        let fs = g.design.sample_rate_hz;
        let (mut coefficients, mut exact, mut worst_abs, mut worst_rel) = (0, 0, 0.0f64, 0.0f64);
        let (mut worst_response, mut smallest) = (0.0f64, f64::INFINITY);
        for bank in &g.controller.banks {
            let block = file.module(&bank.name).expect("block");
            // Each block names the generator and the design; the hash is in the header only,
            // so that a design change does not rewrite every block.
            let notice = format!(
                "# Generated by modalgen {} from design {name}; regenerate with: modalgen \
                 designs/{name}.json",
                env!("CARGO_PKG_VERSION")
            );
            assert!(matches!(&block.items[0], Item::Comment(c) if *c == notice));
            assert_eq!(
                text.matches(&g.design.sha256).count(),
                1,
                "{name}: hash once"
            );
            let s = file.section(&bank.name, 0).expect("section 0");
            assert_eq!(
                file.sections()
                    .filter(|(_, x)| x.module == bank.name)
                    .count(),
                1
            );
            // Type 21 (input always on, output at once), except the modal controllers of a
            // design with an engage ramp: type 22, ramped over round(engage_ramp_s · fs).
            let ramp = (g.design.output.engage_ramp_s * fs).round() as u32;
            let want = if bank.role == modalgen::banks::Role::ModalController && ramp > 0 {
                (22, ramp, 0)
            } else {
                (21, 0, 0)
            };
            assert_eq!((s.switching, s.ramp, s.timeout), want, "{}", bank.name);
            let label = match bank.role {
                modalgen::banks::Role::ModalController => "CTRL_MODE",
                modalgen::banks::Role::Classic => "CLASSIC",
                _ => "EST_MODE",
            };
            assert!(s.name.starts_with(label), "{}", s.name);
            // The gain (%.24e) reads back bit for bit.
            assert_eq!(
                s.gain.to_bits(),
                bank.cascade.gain.to_bits(),
                "{}",
                bank.name
            );
            assert_eq!(s.rows.len(), bank.cascade.sections.len());
            for (r, b) in s.rows.iter().zip(&bank.cascade.sections) {
                for (x, y) in [(r.a1, b.a1), (r.a2, b.a2), (r.b1, b.b1), (r.b2, b.b2)] {
                    coefficients += 1;
                    if x.to_bits() == y.to_bits() || (x == 0.0 && y == 0.0) {
                        exact += 1;
                    } else {
                        // %21.16f is exact in [0.5, 2) (docs/foton-file.md).
                        assert!(
                            !(0.5..2.0).contains(&y.abs()),
                            "{}: {y:e} → {x:e}",
                            bank.name
                        );
                        worst_abs = worst_abs.max((x - y).abs());
                        worst_rel = worst_rel.max((x - y).abs() / y.abs());
                        smallest = smallest.min(y.abs());
                    }
                }
            }
            for k in 0..200 {
                let f = 0.01 * (0.45 * fs / 0.01f64).powf(k as f64 / 199.0);
                let h = bank.cascade.response(f, fs);
                worst_response =
                    worst_response.max((s.cascade().response(f, fs) - h).norm() / h.norm());
            }
            // The DESIGN line gives the bank's coefficients bit for bit: sos(...) in %.17g
            // for estimator banks, the zpk string recomputed by foton's discretisation
            // (modalgen's model of it) for controllers and classic filters.
            let design = file.design(&bank.name, 0).expect("DESIGN");
            let expected_kind = if bank.design.is_some() {
                DesignKind::Zpk
            } else {
                DesignKind::Sos
            };
            if let Some(d) = &bank.design {
                assert_eq!(&design, d);
            } else {
                assert!(
                    design.starts_with("sos(")
                        && design.ends_with(",\"o\")")
                        && !design.contains(' ')
                );
            }
            let (kind, c) = foton::evaluate_design(&design, fs).expect("design evaluates");
            assert_eq!(kind, expected_kind);
            assert_eq!(
                bits(&c),
                bits(&bank.cascade),
                "{}: DESIGN → coefficients",
                bank.name
            );
        }
        assert!(worst_abs <= 5e-17, "{name}: {worst_abs:e}");
        let coefficient_lines = if exact == coefficients {
            format!("all {coefficients} coefficients bit for bit")
        } else {
            format!(
                "{exact}/{coefficients} coefficients bit for bit, the others (all |x| < 0.5, the \
                 smallest {smallest:.1e}) off by at most {worst_abs:.2e} absolute \
                 ({worst_rel:.1e} relative)"
            )
        };
        println!(
            "{name}: {} banks; read back from the coefficient lines: gains bit for bit, \
             {coefficient_lines}, bank responses changed by at most {worst_response:.2e} \
             relative on the check grid; from the DESIGN lines: every bank bit for bit",
            g.controller.banks.len()
        );

        // The checker agrees: every section recomputed from its DESIGN, all matching, no findings.
        let report = foton::check(
            &text,
            &CheckOptions {
                expected_sample_rate_hz: Some(fs),
                ..Default::default()
            },
        )
        .expect("check");
        // The one finding a shipped file may carry: the controller bank of a mode the design
        // leaves uncontrolled (gain 0) is a gain-0 filter, and the checker says it outputs
        // nothing, which is what that mode's loop is meant to do.
        let uncontrolled: Vec<&str> = g
            .controller
            .banks
            .iter()
            .filter(|b| {
                b.role == modalgen::banks::Role::ModalController
                    && g.design.control.modes[b.output_index].gain == 0.0
            })
            .map(|b| b.name.as_str())
            .collect();
        let unexpected: Vec<_> = report
            .findings
            .iter()
            .filter(|f| {
                !uncontrolled
                    .iter()
                    .any(|b| f.message == format!("{b} section 0 has gain 0: it outputs nothing"))
            })
            .collect();
        assert!(unexpected.is_empty(), "{name}: {unexpected:?}");
        assert_eq!(
            report.findings.len() - unexpected.len(),
            uncontrolled.len(),
            "{name}: one finding per uncontrolled mode's bank"
        );
        assert!(
            report
                .sections
                .iter()
                .all(|s| matches!(&s.outcome, SectionOutcome::Compared(_, d) if d.matches(1e-12)))
        );
    }
}

fn bits(c: &Cascade) -> Vec<u64> {
    std::iter::once(c.gain)
        .chain(c.sections.iter().flat_map(|s| [s.a1, s.a2, s.b1, s.b2]))
        .map(f64::to_bits)
        .collect()
}

#[test]
fn long_gain_only_and_invalid_banks() {
    let base = common::generate("triple_x");
    let path = "designs/triple_x.json";

    // A bank of 25 sections: split over sections 0, 1, 2 of its module (10, 10, 5 SOS), the
    // gain in the first part, each part with its own sos() DESIGN.
    let mut g = base.clone();
    let bank = g.controller.banks[0].clone();
    let rows: Vec<Sos> = bank
        .cascade
        .sections
        .iter()
        .cycle()
        .take(25)
        .copied()
        .collect();
    g.controller.banks[0].cascade.sections = rows.clone();
    let text = emit::foton::render(&g, path).expect("render");
    let file = foton::parse(&text).expect("parse");
    let parts: Vec<&foton::Section> = file
        .sections()
        .map(|(_, s)| s)
        .filter(|s| s.module == bank.name)
        .collect();
    assert_eq!(
        parts
            .iter()
            .map(|s| (s.index, s.rows.len()))
            .collect::<Vec<_>>(),
        [(0, 10), (1, 10), (2, 5)]
    );
    assert_eq!(
        parts.iter().map(|s| s.gain).collect::<Vec<_>>(),
        [bank.cascade.gain, 1.0, 1.0]
    );
    let suffix = parts
        .iter()
        .map(|s| s.name.rsplit('_').next().unwrap_or(""))
        .collect::<Vec<_>>();
    assert_eq!(suffix, ["a", "b", "c"]);
    let mut joined = Vec::new();
    for s in &parts {
        let (kind, c) =
            foton::evaluate_design(&file.design(&bank.name, s.index).expect("DESIGN"), 16384.0)
                .expect("evaluate");
        assert_eq!(kind, DesignKind::Sos);
        assert_eq!(c.gain.to_bits(), s.gain.to_bits());
        joined.extend(c.sections);
    }
    assert_eq!(
        joined, rows,
        "the DESIGN lines hold the bank's rows exactly"
    );

    // A gain-only bank: one all-zero SOS, DESIGN zpk([],[],g,"n") as foton writes it
    // (docs/foton-file.md#design-lines).
    let mut g = base.clone();
    let estimator = g
        .controller
        .banks
        .iter()
        .position(|b| b.design.is_none())
        .expect("an estimator bank");
    g.controller.banks[estimator].cascade = Cascade {
        gain: -0.25,
        sections: vec![],
    };
    let name = g.controller.banks[estimator].name.clone();
    let file = foton::parse(&emit::foton::render(&g, path).expect("render")).expect("parse");
    let s = file.section(&name, 0).expect("section");
    assert_eq!((s.gain, s.rows.clone()), (-0.25, vec![Sos::IDENTITY]));
    assert_eq!(
        file.design(&name, 0).as_deref(),
        Some("zpk([],[],-0.25,\"n\")")
    );
    let (_, c) = foton::evaluate_design("zpk([],[],-0.25,\"n\")", 16384.0).expect("evaluate");
    assert_eq!(bits(&c), bits(&s.cascade()));

    // Refusals, as errors.
    let mut g = base.clone();
    g.controller.banks[0].cascade.sections = vec![Sos::IDENTITY; 101];
    assert!(emit::foton::render(&g, path).is_err_and(|e| e.to_string().contains("101 sections")));
    let mut g = base.clone();
    g.design.sample_rate_hz = 16384.5;
    assert!(emit::foton::render(&g, path).is_err_and(|e| e.to_string().contains("integer")));
    let mut g = base.clone();
    let classic = g
        .controller
        .banks
        .iter()
        .position(|b| b.design.is_some())
        .expect("a zpk bank");
    g.controller.banks[classic].design =
        Some("zpk([1],[2],3,\"n\")\nM 0 21 1 0 0 X 1 0 0 0 0".into());
    assert!(emit::foton::render(&g, path).is_err_and(|e| e.to_string().contains("line break")));
    let mut g = base.clone();
    g.controller.banks[1].name = g.controller.banks[0].name.clone();
    assert!(emit::foton::render(&g, path).is_err_and(|e| e.to_string().contains("unique")));
    let mut g = base;
    g.controller.banks[0].cascade.gain = f64::NAN;
    assert!(emit::foton::render(&g, path).is_err_and(|e| e.to_string().contains("not finite")));
}

// ---------------------------------------------------------------------------------------
// Install

/// `text` without the blocks and `# MODULES` names of `modules`.
fn without(text: &str, modules: &[String]) -> String {
    let mut file = foton::parse(text).expect("parse");
    file.modules.retain(|m| !modules.contains(&m.name));
    for item in file.header.iter_mut() {
        if let Item::Modules(list) = item {
            list.names.retain(|n| !modules.contains(n));
            list.verbatim = None;
        }
    }
    foton::write(&file)
}

#[test]
fn install_adds_replaces_and_is_idempotent() {
    let existing = reference_at_16384();
    let (g, ours) = rendered("triple_xp");
    let names: Vec<String> = foton::parse(&ours)
        .expect("ours")
        .modules
        .into_iter()
        .map(|m| m.name)
        .collect();

    let (merged, changes) = foton::install(&existing, &ours).expect("install");
    assert_eq!(changes.len(), g.controller.banks.len());
    assert!(
        changes
            .iter()
            .all(|c| c.kind == ChangeKind::Added && c.max_relative_change.is_none())
    );
    // Every other byte is unchanged: removing our modules gives the original file back.
    assert_eq!(without(&merged, &names), existing);
    let file = foton::parse(&merged).expect("merged parses");
    assert_eq!(file.verbatim_count(), 0, "still entirely in foton's layout");
    let blocks: Vec<&str> = file.modules.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(file.listed_modules(), blocks);
    assert!(
        blocks.windows(2).all(|w| w[0].as_bytes() < w[1].as_bytes()),
        "sorted"
    );
    assert_eq!(blocks.len(), 230 + names.len());
    for name in &names {
        assert_eq!(
            foton::write_block(file.module(name).expect("installed")),
            foton::write_block(
                foton::parse(&ours)
                    .expect("ours")
                    .module(name)
                    .expect("ours")
            )
        );
    }

    // Twice: nothing changes.
    let (again, changes) = foton::install(&merged, &ours).expect("install again");
    assert_eq!(again, merged);
    assert!(
        changes
            .iter()
            .all(|c| c.kind == ChangeKind::Unchanged && c.max_relative_change == Some(0.0))
    );

    // A changed design: only that module's block changes; its change is measured.
    let mut changed = foton::parse(&ours).expect("ours");
    let target = names[3].clone();
    let delta = 1.0 / 1024.0;
    // Expected: the largest delta / max(|b1|, |b1 + delta|) over the module's sections.
    let mut expected: f64 = 0.0;
    for block in changed.modules.iter_mut().filter(|m| m.name == target) {
        for item in block.items.iter_mut() {
            if let Item::Section(s) = item {
                let b1 = s.rows[0].b1;
                s.rows[0].b1 += delta;
                expected = expected.max(delta / b1.abs().max((b1 + delta).abs()));
            }
        }
    }
    let (replaced, changes) =
        foton::install(&merged, &foton::write(&changed)).expect("install changed");
    for c in &changes {
        if c.module == target {
            assert_eq!(c.kind, ChangeKind::Replaced);
            let change = c.max_relative_change.expect("measured");
            assert!(
                (change - expected).abs() < 1e-15 * expected,
                "{change} {expected}"
            );
        } else {
            assert_eq!(c.kind, ChangeKind::Unchanged, "{}", c.module);
        }
    }
    assert_eq!(
        without(&replaced, std::slice::from_ref(&target)),
        without(&merged, &[target])
    );

    // Replacing a module of the real file in place, leaving the other 229 untouched.
    let original = reference();
    let mut one = foton::parse(&original).expect("parse");
    one.modules.retain(|m| m.name == "HAM4_CPSINF_H1");
    for item in one.modules[0].items.iter_mut() {
        if let Item::Section(s) = item {
            s.gain *= 2.0;
        }
    }
    let (out, changes) = foton::install(&original, &foton::write(&one)).expect("install one");
    assert_eq!(changes.len(), 1);
    assert_eq!(changes[0].kind, ChangeKind::Replaced);
    // Gains doubled: |g − 2g| / |2g| = 1/2 exactly.
    assert_eq!(changes[0].max_relative_change, Some(0.5));
    let name = ["HAM4_CPSINF_H1".to_string()];
    assert_eq!(without(&out, &name), without(&original, &name));
    assert_ne!(out, original);
}

#[test]
fn install_refuses_with_nothing_changed() {
    let (_, ours) = rendered("triple_x");
    // The real file is for 4096 Hz, the design for 16384 Hz.
    match foton::install(&reference(), &ours) {
        Err(e @ FotonError::SampleRateMismatch { .. }) => {
            assert_eq!(
                e,
                FotonError::SampleRateMismatch {
                    existing_hz: 4096.0,
                    ours_hz: 16384.0
                }
            );
            assert!(e.to_string().contains("Nothing was changed"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let no_rate = reference_at_16384().replacen("# SAMPLING RATE 16384\n", "#\n", 1);
    assert_eq!(
        foton::install(&no_rate, &ours).map(|_| ()),
        Err(FotonError::NoSampleRate {
            which: "the filter file"
        })
    );
    // A coefficient line of one of our modules in another module's block.
    let module = foton::parse(&ours).expect("ours").modules[0].name.clone();
    // The first empty module block (HAM4_BLND_RX_SUPERSENS7_INERT_HI) gets the line.
    let sep = foton::separator();
    let stray = reference_at_16384().replacen(
        &format!("\n{sep}\n\n"),
        &format!("\n{sep}\n{module} 0 21 1 0 0 X 1 0 0 0 0\n\n"),
        1,
    );
    assert_ne!(stray, reference_at_16384());
    match foton::install(&stray, &ours) {
        Err(FotonError::StrayModuleLine {
            module: m, what, ..
        }) => {
            assert_eq!((m, what), (module, "a coefficient line"))
        }
        other => panic!("{other:?}"),
    }
    // A broken filter file: the error names the file and the line.
    let broken =
        reference_at_16384().replacen("HAM4_CPSINF_H1 5 21 1", "HAM4_CPSINF_H1 5 21 11", 1);
    let e = foton::install(&broken, &ours).expect_err("broken");
    assert!(
        e.to_string()
            .starts_with("the filter file: line 1806: field 4"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------
// Check

/// The conventions of foton's classic functions (foton/prototypes.rs) read from the
/// file's own coefficients, independently of modalgen's designs: `cheby2`'s edges are its
/// stop-band edges (−20 dB at 0.8 and 3 Hz for As = 20), `butter("BandPass",4,3,1000)` is
/// at −3.01 dB at both edges and 0 dB at the geometric centre, and the even-order
/// `ellip("LowPass",4,1,20,7)` is at −rp = −1 dB at DC and at its pass-band edge 7 Hz (the
/// design's `gain(1.122)` divided out).
#[test]
fn classic_conventions_in_the_files_coefficients() {
    let file = foton::parse(&reference()).expect("parse");
    let fs = 4096.0;
    let db = |module: &str, index: u8, f: f64, divide: f64| {
        let s = file.section(module, index).expect("section");
        20.0 * (s.cascade().response(f, fs).norm() / divide).log10()
    };
    let close = |got: f64, want: f64, tol: f64| {
        assert!((got - want).abs() <= tol, "{got} dB vs {want} dB");
    };
    for module in ["HAM4_CPSINF_H1", "HAM4_CPSINF_V3"] {
        close(db(module, 6, 0.8, 1.0), -20.0, 1e-8);
        close(db(module, 6, 3.0, 1.0), -20.0, 1e-8);
        close(db(module, 6, 1.5, 1.0), -20.036, 1e-3);
        close(db(module, 6, 1e-3, 1.0), 0.0, 1e-6);
    }
    let half_power = -10.0 * 2f64.log10();
    close(db("HAM4_OPLEV_SUM", 0, 3.0, 1.0), half_power, 1e-9);
    close(db("HAM4_OPLEV_SUM", 0, 1000.0, 1.0), half_power, 1e-9);
    close(db("HAM4_OPLEV_SUM", 0, 3000f64.sqrt(), 1.0), 0.0, 1e-9);
    close(db("HAM4_SUSINF_Y", 8, 1e-6, 1.122), -1.0, 1e-9);
    close(db("HAM4_SUSINF_Y", 8, 7.0, 1.122), -1.0, 1e-9);
}

#[test]
fn check_recomputes_l1isiham4() {
    let text = reference();
    let report = foton::check(&text, &CheckOptions::default()).expect("check");
    println!("foton check L1ISIHAM4.txt:\n{}", report.summary());
    let zpk: Vec<_> = report.compared(DesignKind::Zpk).collect();
    let sos: Vec<_> = report.compared(DesignKind::Sos).collect();
    let in_order = zpk
        .iter()
        .filter(|(_, d)| d.matches(1e-12) && d.rows_in_order.is_some_and(|r| r <= 1e-12))
        .count();
    let worst =
        |f: &dyn Fn(&foton::Deviation) -> f64| zpk.iter().map(|(_, d)| f(d)).fold(0.0, f64::max);
    println!(
        "zpk sections matching to 1e-12 relative: {} of {} recomputed ({in_order} row for row); \
         worst gain {:.1e}, worst polynomial {:.1e}; sos sections matching: {} of {}",
        report.matching(DesignKind::Zpk),
        zpk.len(),
        worst(&|d| d.gain),
        worst(&|d| d.polynomials),
        report.matching(DesignKind::Sos),
        sos.len()
    );
    assert_eq!(report.sections.len(), 295);
    assert_eq!(zpk.len(), 273);
    assert_eq!(report.matching(DesignKind::Zpk), 273);
    assert_eq!(in_order, 227);
    // 17 plain sos(…, "o"|"s") designs, three sos(g, [b1; b2; a1; a2]) without the format
    // argument (GS13INF_V1…V3 section 2: foton's default order is "s") and two
    // sos(…, "o")gain(1.02646) products (SENSCOR_Z_EQ_FILT1, SENSCOR_Z_UNCOR_FILT2).
    assert_eq!((sos.len(), report.matching(DesignKind::Sos)), (22, 22));
    for line in [2238, 2255, 2272, 3382, 3472] {
        let s = report
            .sections
            .iter()
            .find(|s| s.line == line)
            .expect("section");
        assert!(
            matches!(&s.outcome, SectionOutcome::Compared(DesignKind::Sos, d) if d.matches(1e-12)),
            "line {line}: {:?}",
            s.outcome
        );
    }
    // The five improper designs (one zero more than poles) are recomputed the way foton
    // completes them (discrete::Improper::Complete) and match too.
    // … and so are the seven zpk(…)butter("HighPass", …) products, the three
    // cheby1("LowPass",4,1,800), the six cheby2("BandStop",2,20,0.8,3) of HAM4_CPSINF_*
    // section 6, butter("BandPass",4,3,1000) of HAM4_OPLEV_SUM and the two ellip designs
    // of HAM4_SUSINF_Y (foton/prototypes.rs).
    let improper = [150, 281, 920, 933, 954];
    let butter = [2024, 2074, 2150, 2155, 2315, 2355, 2377, 2745];
    let cheby1 = [88, 96, 104];
    // … and the notches and the resgain (foton/resonances.rs): notch(3,5,20),
    // resgain(0.7,3,8), zpk(…)*notch(1,4,12)*notch(1.55,2,20), and the three
    // zpk(…)butter("HighPass", …)notch(…) products of FF_X, FF_Y and FF_Z.
    let notch = [130, 1935, 576, 2040, 2088, 2178];
    let cheby2 = [1807, 1819, 1831, 1843, 1855, 1867];
    let ellip = [3642, 3651];
    for line in improper
        .into_iter()
        .chain(butter)
        .chain(cheby1)
        .chain(notch)
        .chain(cheby2)
        .chain(ellip)
    {
        let s = report
            .sections
            .iter()
            .find(|s| s.line == line)
            .expect("section");
        assert!(
            matches!(&s.outcome, SectionOutcome::Compared(DesignKind::Zpk, d) if d.matches(1e-12)),
            "line {line}: {:?}",
            s.outcome
        );
    }
    assert!(
        !report
            .sections
            .iter()
            .any(|s| matches!(s.outcome, SectionOutcome::NotRecomputed(..))),
        "every zpk and sos design recomputed"
    );
    let unsupported = report
        .sections
        .iter()
        .filter(|s| matches!(s.outcome, SectionOutcome::Unsupported(_)))
        .count();
    // Every design of the file is read: zpk/gain products with every foton function it
    // uses (butter, cheby1, cheby2, ellip, notch, resgain) and every sos form.
    assert_eq!(unsupported, 0, "every DESIGN line read");
    // Zero gains are findings (5 CPS_ONLY sections of L1ISIHAM4.txt have gain 0).
    assert_eq!(
        report
            .findings
            .iter()
            .filter(|f| f.message.contains("gain 0"))
            .count(),
        5
    );

    // A coefficient off by 1e-9 relative is reported with that deviation.
    let perturbed = text.replacen(
        "2.777578901428052748912023e+00",
        "2.777578904205631649912023e+00",
        1,
    );
    let report = foton::check(&perturbed, &CheckOptions::default()).expect("check");
    let s = report
        .sections
        .iter()
        .find(|s| s.line == 1805)
        .expect("line 1805");
    match &s.outcome {
        SectionOutcome::Compared(DesignKind::Zpk, d) => {
            assert!(!d.matches(1e-12));
            assert!((d.gain - 1e-9).abs() < 1e-12, "{}", d.gain);
        }
        other => panic!("{other:?}"),
    }
    // An expected rate that differs is a finding.
    let report = foton::check(
        &text,
        &CheckOptions {
            expected_sample_rate_hz: Some(16384.0),
            ..Default::default()
        },
    )
    .expect("check");
    assert!(report.findings.iter().any(|f| f.message.contains("16384")));
}
