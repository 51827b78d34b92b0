//! Writing outputs atomically: every file goes to a temporary file in the target directory;
//! only when all of them are written and synced are they renamed into place. If a rename
//! fails, the files already replaced are put back from hard-linked copies of the previous
//! versions, so a failed run leaves the earlier outputs as they were. Files whose content is
//! unchanged are not rewritten. A file name may contain `/`-separated sub-directories
//! (`plots/noise_budget.svg`): they are created first, and each file's temporary sits next to
//! it, so every rename stays within one directory.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::Error;

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

struct Staged {
    tmp: PathBuf,
    target: PathBuf,
    /// A hard link to the previous version of `target`, if there was one.
    previous: Option<PathBuf>,
}

/// Write `files` (name, content) into `dir`, all or nothing (see the module doc). Returns
/// the files that changed.
pub fn write_all(dir: &Path, files: &[(&str, String)]) -> Result<Vec<PathBuf>, Error> {
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let pid = std::process::id();
    let mut staged: Vec<Staged> = Vec::new();
    let discard = |staged: &[Staged]| {
        for s in staged {
            let _ = fs::remove_file(&s.tmp);
            if let Some(p) = &s.previous {
                let _ = fs::remove_file(p);
            }
        }
    };
    for (name, content) in files {
        let target = dir.join(name);
        let parent = target.parent().unwrap_or(dir).to_path_buf();
        let leaf = target
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !is_relative_name(name) || leaf.is_empty() {
            discard(&staged);
            return Err(io(
                &target,
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "output names must be relative paths without `..`",
                ),
            ));
        }
        if let Err(e) = fs::create_dir_all(&parent) {
            discard(&staged);
            return Err(io(&parent, e));
        }
        if fs::read(&target)
            .map(|old| old == content.as_bytes())
            .unwrap_or(false)
        {
            continue;
        }
        let tmp = parent.join(format!(".{leaf}.tmp-{pid}"));
        let written = fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(content.as_bytes())?;
            // A replaced file keeps its permissions (a site's filter file may be group-writable
            // or read-only to others on purpose).
            if let Ok(meta) = fs::metadata(&target) {
                f.set_permissions(meta.permissions())?;
            }
            f.sync_all()
        });
        let previous = parent.join(format!(".{leaf}.old-{pid}"));
        let _ = fs::remove_file(&previous);
        let previous = match written {
            Err(e) => {
                let _ = fs::remove_file(&tmp);
                discard(&staged);
                return Err(io(&tmp, e));
            }
            Ok(()) if target.is_file() => match fs::hard_link(&target, &previous) {
                Ok(()) => Some(previous),
                Err(e) => {
                    let _ = fs::remove_file(&tmp);
                    discard(&staged);
                    return Err(io(&previous, e));
                }
            },
            Ok(()) => None,
        };
        staged.push(Staged {
            tmp,
            target,
            previous,
        });
    }
    for (k, s) in staged.iter().enumerate() {
        if let Err(e) = fs::rename(&s.tmp, &s.target) {
            // Put back what was already replaced; a file that was new is removed again.
            for done in &staged[..k] {
                match &done.previous {
                    Some(p) => {
                        let _ = fs::rename(p, &done.target);
                    }
                    None => {
                        let _ = fs::remove_file(&done.target);
                    }
                }
            }
            discard(&staged[k..]);
            return Err(io(&s.target, e));
        }
    }
    for s in &staged {
        if let Some(p) = &s.previous {
            let _ = fs::remove_file(p);
        }
    }
    let mut parents: Vec<&Path> = staged.iter().filter_map(|s| s.target.parent()).collect();
    parents.sort();
    parents.dedup();
    for p in parents.into_iter().chain(std::iter::once(dir)) {
        if let Ok(d) = fs::File::open(p) {
            let _ = d.sync_all();
        }
    }
    Ok(staged.into_iter().map(|s| s.target).collect())
}

/// `name` is a relative path of normal components (no `..`, no root, no `.`).
fn is_relative_name(name: &str) -> bool {
    let p = Path::new(name);
    !name.is_empty()
        && p.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
}

/// Every file below `dir`, as `/`-separated relative names (sorted); sub-directories are
/// walked (hidden temporaries included: a left-over temporary is also stale).
fn files_below(dir: &Path, prefix: &str, out: &mut Vec<String>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.filter_map(|e| e.ok()) {
        let name = format!("{prefix}{}", e.file_name().to_string_lossy());
        match e.file_type() {
            Ok(t) if t.is_dir() => files_below(&e.path(), &format!("{name}/"), out),
            Ok(t) if t.is_file() => out.push(name),
            _ => {}
        }
    }
}

/// What `--check` reports for `dir`: files whose content differs from `files` or that are
/// missing, and files in `dir` or its sub-directories (`plots/`) that this design does not
/// produce (left over, e.g. after a change of `output.module_prefix`).
pub fn stale_files(dir: &Path, files: &[(&str, String)]) -> Vec<String> {
    let mut stale: Vec<String> = files
        .iter()
        .filter(|(name, content)| {
            fs::read(dir.join(name))
                .map(|old| old != content.as_bytes())
                .unwrap_or(true)
        })
        .map(|(name, _)| name.to_string())
        .collect();
    let mut present = Vec::new();
    files_below(dir, "", &mut present);
    let mut extra: Vec<String> = present
        .into_iter()
        .filter(|n| !files.iter().any(|(name, _)| name == n))
        .map(|n| format!("{n} (not produced by this design)"))
        .collect();
    extra.sort();
    stale.extend(extra);
    stale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn a_replaced_file_keeps_its_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("modalgen-perm-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.txt");
        fs::write(&f, "old").unwrap();
        fs::set_permissions(&f, fs::Permissions::from_mode(0o640)).unwrap();
        write_all(&dir, &[("a.txt", "new".into())]).unwrap();
        assert_eq!(fs::read_to_string(&f).unwrap(), "new");
        assert_eq!(
            fs::metadata(&f).unwrap().permissions().mode() & 0o777,
            0o640
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_puts_back_the_files_already_replaced() {
        let dir = std::env::temp_dir().join(format!("modalgen-output-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("a.txt"), "old a").unwrap();
        // "b" is a non-empty directory: renaming a file over it fails.
        fs::create_dir_all(dir.join("b").join("inside")).unwrap();
        let err = write_all(&dir, &[("a.txt", "new a".into()), ("b", "new b".into())]);
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(dir.join("a.txt")).unwrap(), "old a");
        let mut left: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            vec!["a.txt".to_string(), "b".to_string()],
            "no temporaries left"
        );
        // And the check mode lists extra files.
        fs::write(dir.join("stray.txt"), "x").unwrap();
        let stale = stale_files(&dir, &[("a.txt", "old a".into())]);
        assert_eq!(
            stale,
            vec!["stray.txt (not produced by this design)".to_string()]
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sub_directories_are_written_atomically_and_checked() {
        let dir = std::env::temp_dir().join(format!("modalgen-output-sub-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let files = [
            ("report.md", "r".to_string()),
            ("plots/a.svg", "<svg/>".to_string()),
        ];
        let written = write_all(&dir, &files).unwrap();
        assert_eq!(written.len(), 2);
        assert_eq!(
            fs::read_to_string(dir.join("plots/a.svg")).unwrap(),
            "<svg/>"
        );
        assert!(stale_files(&dir, &files).is_empty());
        // Unchanged: nothing rewritten.
        assert!(write_all(&dir, &files).unwrap().is_empty());
        // A changed plot, a stray plot and a missing one are all reported.
        fs::write(dir.join("plots/a.svg"), "<svg></svg>").unwrap();
        fs::write(dir.join("plots/old.svg"), "x").unwrap();
        let mut more = files.to_vec();
        more.push(("plots/b.svg", "b".to_string()));
        assert_eq!(
            stale_files(&dir, &more),
            vec![
                "plots/a.svg".to_string(),
                "plots/b.svg".to_string(),
                "plots/old.svg (not produced by this design)".to_string()
            ]
        );
        // A failure in the sub-directory (a directory where a plot goes) leaves the top-level
        // file as it was, and no temporaries.
        fs::create_dir_all(dir.join("plots/c.svg/inside")).unwrap();
        let err = write_all(
            &dir,
            &[("report.md", "new".into()), ("plots/c.svg", "c".into())],
        );
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(dir.join("report.md")).unwrap(), "r");
        let mut left = Vec::new();
        files_below(&dir, "", &mut left);
        left.sort();
        assert_eq!(left, vec!["plots/a.svg", "plots/old.svg", "report.md"]);
        assert!(write_all(&dir, &[("../x", "x".into())]).is_err());
        fs::remove_dir_all(&dir).unwrap();
    }
}
