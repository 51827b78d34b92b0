//! `modalgen foton check` as scripts use it: the exit status (0 passed, 1 failed, 2 could not
//! run) and messages that name the line, on edited copies of the real foton-written
//! `tests/data/foton/L1ISIHAM4.txt` (4096 Hz; line 79 is its last `# MODULES` line, line 81
//! its `# SAMPLING RATE`, line 3691 the banner of HAM4_TEST1, the second-to-last module).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn reference() -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/foton/L1ISIHAM4.txt"))
        .expect("tests/data/foton/L1ISIHAM4.txt")
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "modalgen-foton-check-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// `bytes` written to a scratch file.
fn file_with(name: &str, bytes: &[u8]) -> PathBuf {
    let path = scratch(name).join("L1ISIHAM4.txt");
    std::fs::write(&path, bytes).expect("write the copy");
    path
}

/// The reference with `from` replaced once by `to`.
fn edited(from: &str, to: &str) -> Vec<u8> {
    let text = String::from_utf8(reference()).expect("UTF-8");
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1).into_bytes()
}

fn check(path: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(["foton", "check"])
        .arg(path)
        .args(extra)
        .output()
        .expect("run modalgen")
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_clean_file_exits_0() {
    let path = file_with("clean", &reference());
    let out = check(&path, &["--sample-rate-hz", "4096"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("passed: 0 errors"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_rate_other_than_the_models_exits_1_naming_the_line() {
    let path = file_with("rate", &reference());
    let out = check(&path, &["--sample-rate-hz", "16384"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("error: line 81: `# SAMPLING RATE 4096`")
            && stdout.contains("the model runs at 16384 Hz"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_truncated_file_exits_1_naming_the_missing_modules() {
    let full = reference();
    let text_full = String::from_utf8(full).expect("UTF-8");
    let start = text_full
        .find("### HAM4_TEST1 ")
        .expect("HAM4_TEST1's banner")
        - 81;
    let path = file_with("truncated", &text_full.as_bytes()[..start]);
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for name in ["HAM4_TEST1", "HAM4_TEST2"] {
        assert!(
            stdout.contains(&format!(
                "error: line 79: module {name} is listed in `# MODULES` but has no block"
            )),
            "{}",
            text(&out)
        );
    }
}

#[test]
fn a_duplicated_section_exits_1_naming_both_lines() {
    let line = "HAM4_CPSINF_H1 5 21 1      0      0 LP0.8      6.132161274086619408285603e-04  \
                -0.9987735677451828   0.0000000000000000   1.0000000000000000   0.0000000000000000\n";
    let path = file_with("duplicate", &edited(line, &format!("{line}{line}")));
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(
            "error: line 1807: HAM4_CPSINF_H1 section 5 is declared again (first on line 1806)"
        ),
        "{}",
        text(&out)
    );
}

#[test]
fn a_block_not_in_the_modules_list_exits_1() {
    let path = file_with(
        "unlisted",
        &edited(" HAM4_TEST1 HAM4_TEST2\n", " HAM4_TEST1\n"),
    );
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout)
            .contains("error: line 3696: module HAM4_TEST2 has a block but is not in"),
        "{}",
        text(&out)
    );
}

/// Kept behaviour (exit 1 before this change too): a coefficient that does not match its
/// DESIGN fails the check.
#[test]
fn a_coefficient_that_does_not_match_its_design_exits_1() {
    let path = file_with(
        "deviates",
        &edited(
            "2.777578901428052748912023e+00",
            "2.777578904205631649912023e+00",
        ),
    );
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout)
            .contains("line 1805: HAM4_CPSINF_H1 section 0: error: Zpk design deviates"),
        "{}",
        text(&out)
    );
}

#[test]
fn invalid_arguments_exit_2_saying_what_is_allowed() {
    let path = file_with("arguments", &reference());
    for bad in [
        "0", "-4096", "NaN", "inf", "4096.5", "2000000", "1e300", "fast",
    ] {
        let out = check(&path, &[&format!("--sample-rate-hz={bad}")]);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr)
                .contains("must be a whole number of Hz from 1 to 1000000"),
            "{bad}: {}",
            text(&out)
        );
    }
    for bad in ["0", "-1e-12", "nan", "inf"] {
        let out = check(&path, &[&format!("--tolerance={bad}")]);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("must be a finite number > 0"),
            "{bad}: {}",
            text(&out)
        );
    }
    // The help text documents the exit codes.
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(["foton", "check", "--help"])
        .output()
        .expect("run modalgen");
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("Exit status:") && help.contains("2  the check could not run"),
        "{help}"
    );
}

#[test]
fn an_unreadable_file_exits_2() {
    let dir = scratch("unreadable");
    let out = check(&dir.join("missing.txt"), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("missing.txt"),
        "{}",
        text(&out)
    );
    let out = check(&dir, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn invalid_utf8_in_a_coefficient_line_exits_1_naming_line_and_byte() {
    let mut bytes = edited("LP0.8      6.13", "LP0.8\u{1}     6.13");
    let at = bytes.iter().position(|&b| b == 1).expect("marker");
    bytes[at] = 0xE9;
    let path = file_with("utf8", &bytes);
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("line 1806: byte 42 of the line is 0xE9"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_latin1_byte_in_a_comment_is_accepted() {
    let mut bytes = edited(
        "# Computer generated file: DO NOT EDIT",
        "# Computer generated file: DO NOT EDIT \u{1}",
    );
    let at = bytes.iter().position(|&b| b == 1).expect("marker");
    bytes[at] = 0xE9;
    let path = file_with("latin1", &bytes);
    let out = check(&path, &["--sample-rate-hz", "4096"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
}

#[test]
fn a_design_file_is_not_a_filter_file() {
    let design = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/designs/triple_xp.json"),
    )
    .expect("examples/designs/triple_xp.json");
    let path = file_with("design", &design);
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("not a foton filter file: it starts with `{`"),
        "{}",
        text(&out)
    );
    assert!(!stderr.contains("characters"), "{}", text(&out));
}

#[test]
fn nul_and_control_bytes_are_never_printed_raw() {
    let path = file_with(
        "nul",
        &edited(
            "LP0.8      6.13",
            &format!("LP0.8      6.13\0\u{1b}[2J{}", "9".repeat(700)),
        ),
    );
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        !out.stderr.contains(&0) && !out.stderr.contains(&0x1b),
        "{}",
        text(&out)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("line 1806: byte 52 of the line is a NUL byte"),
        "{stderr}"
    );
    // A control byte in a comment the summary quotes (a module name) is escaped too.
    let path = file_with(
        "escape",
        &edited(
            " HAM4_TEST1 HAM4_TEST2\n",
            " HAM4_TEST1 HAM4_TEST2 HAM4_\u{1b}[2J\n",
        ),
    );
    let out = check(&path, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(!out.stdout.contains(&0x1b), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("module HAM4_\\u{1b}[2J is listed"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_closed_pipe_does_not_panic() {
    let path = file_with("pipe", &reference());
    let mut child = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .args(["foton", "check"])
        .arg(&path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run modalgen");
    // Close the reading end before modalgen writes its report (as `| head -0` would).
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(out.stderr.is_empty(), "{}", text(&out));
}
