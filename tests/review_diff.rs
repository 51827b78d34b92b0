//! A small design change is a small review diff: changing one modal gain of triple_xp
//! touches at most 50 lines of the outputs a reviewer reads (everything but the plots,
//! which `.gitattributes` keeps out of diffs), outside the changed bank's own lines (its
//! foton block, its table rows in C, Rust and report.md, its objects in coefficients.json).
//!
//! The count is a line diff (the `similar` crate's Myers diff) of two complete CLI runs:
//! every line changed, deleted or inserted counts once.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

/// The bank whose gain the change alters.
const BANK: &str = "SUS_TRIPLE_CTRL_MODE1";
/// The change: mode 1's modal gain 4.6965 → 4.7 (+0.07 %).
const BEFORE: &str = "\"gain\": 4.6965";
const AFTER: &str = "\"gain\": 4.7";
const MAX_LINES: usize = 50;

/// Run `modalgen designs/triple_xp.json` in `dir` (a copy of the design there, with `edit`
/// applied) and return the output directory.
fn generate(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    std::fs::create_dir_all(dir.join("designs")).unwrap();
    let text = std::fs::read_to_string(common::design_path("triple_xp")).unwrap();
    std::fs::write(dir.join("designs/triple_xp.json"), edit(text)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(dir)
        .args(["designs/triple_xp.json", "--allow-fragile", "--out", "out"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.join("out/triple_xp")
}

/// Which lines of a file are the changed bank's own.
fn own_lines(file: &str, lines: &[&str]) -> Vec<bool> {
    let mut own = vec![false; lines.len()];
    if file.ends_with(".txt") {
        // A foton module block: from its banner to the next banner.
        let mut in_block = false;
        for (k, l) in lines.iter().enumerate() {
            let t = l.trim_end();
            if t.starts_with("### ") && t.ends_with("###") && t.len() > 7 {
                let name = t[3..t.len() - 3].trim();
                if !name.is_empty() {
                    in_block = name == BANK;
                }
            }
            own[k] = in_block;
        }
    } else if file.ends_with(".json") {
        // The objects that carry `"name": BANK` (the bank and its fixed-point entry), by
        // the indentation serde_json's pretty printer writes.
        let indent = |l: &str| l.len() - l.trim_start().len();
        for (k, l) in lines.iter().enumerate() {
            if l.trim() != format!("\"name\": \"{BANK}\",") {
                continue;
            }
            let depth = indent(l);
            let start = (0..k)
                .rev()
                .find(|&i| indent(lines[i]) < depth)
                .unwrap_or(0);
            let end = (k..lines.len())
                .find(|&i| indent(lines[i]) < depth)
                .unwrap_or(lines.len() - 1);
            own[start..=end].iter_mut().for_each(|o| *o = true);
        }
    } else {
        // C, Rust, report.md: the lines that name the bank (its table rows and the comments
        // of its C entries; a Rust table row sits under a comment naming the bank, so it
        // counts as outside: stricter).
        for (k, l) in lines.iter().enumerate() {
            own[k] = l.contains(BANK);
        }
    }
    own
}

#[test]
fn a_one_gain_change_touches_few_lines_outside_the_changed_bank() {
    // Outside the repository: inside it, the outputs would name the design by its path
    // from the repository's root (a/… and b/…), which is not what a user's diff shows.
    let root = std::env::temp_dir().join(format!("modalgen-review-diff-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| generate(&root.join("a"), |t| t));
        let b = s.spawn(|| {
            generate(&root.join("b"), |t| {
                assert_eq!(t.matches(BEFORE).count(), 1, "the gain to change");
                t.replace(BEFORE, AFTER)
            })
        });
        (a.join().unwrap(), b.join().unwrap())
    });
    let mut files: Vec<String> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f != "plots")
        .collect();
    files.sort();
    assert_eq!(files.len(), 6, "{files:?}");
    let (mut outside, mut inside) = (0, 0);
    let mut table = Vec::new();
    for f in &files {
        let old = std::fs::read_to_string(a.join(f)).unwrap();
        let new = std::fs::read_to_string(b.join(f)).unwrap();
        let (old_lines, new_lines): (Vec<&str>, Vec<&str>) =
            (old.lines().collect(), new.lines().collect());
        let (own_old, own_new) = (own_lines(f, &old_lines), own_lines(f, &new_lines));
        let diff = similar::TextDiff::from_lines(&old, &new);
        let (mut out_f, mut in_f) = (0, 0);
        let mut count = |mine: &bool| {
            if *mine {
                in_f += 1;
            } else {
                out_f += 1;
            }
        };
        for op in diff.ops() {
            // Each touched line once: a changed line (a deletion and an insertion) counts
            // once, by its new side; lines only deleted or only inserted count too.
            match *op {
                similar::DiffOp::Equal { .. } => {}
                similar::DiffOp::Delete {
                    old_index, old_len, ..
                } => own_old[old_index..old_index + old_len]
                    .iter()
                    .for_each(&mut count),
                similar::DiffOp::Insert {
                    new_index, new_len, ..
                } => own_new[new_index..new_index + new_len]
                    .iter()
                    .for_each(&mut count),
                similar::DiffOp::Replace {
                    old_index,
                    old_len,
                    new_index,
                    new_len,
                } => {
                    own_new[new_index..new_index + new_len]
                        .iter()
                        .for_each(&mut count);
                    let extra = old_len.saturating_sub(new_len);
                    own_old[old_index + old_len - extra..old_index + old_len]
                        .iter()
                        .for_each(&mut count);
                }
            }
        }
        table.push(format!("{f}: {out_f} outside, {in_f} the bank's own"));
        outside += out_f;
        inside += in_f;
    }
    println!("one-gain change of triple_xp: {}", table.join("; "));
    assert!(inside > 0, "the change shows in the bank's own lines");
    assert!(
        outside <= MAX_LINES,
        "{outside} lines touched outside {BANK} (at most {MAX_LINES}): {}",
        table.join("; ")
    );
    // The plots are kept out of review diffs.
    let attributes =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(".gitattributes"))
            .unwrap();
    assert!(
        attributes
            .lines()
            .any(|l| l.trim() == "generated/**/*.svg -diff")
    );
    let _ = std::fs::remove_dir_all(&root);
}
