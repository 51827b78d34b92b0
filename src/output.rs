//! Writing outputs atomically: every file goes to a temporary file in the target directory;
//! only when all of them are written and synced are they renamed into place. If a rename
//! fails, the files already replaced are put back from hard-linked copies of the previous
//! versions, so a failed run leaves the earlier outputs as they were. Files whose content is
//! unchanged are not rewritten.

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
        if fs::read(&target)
            .map(|old| old == content.as_bytes())
            .unwrap_or(false)
        {
            continue;
        }
        let tmp = dir.join(format!(".{name}.tmp-{pid}"));
        let written = fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(content.as_bytes())?;
            // A replaced file keeps its permissions (a site's filter file may be group-writable
            // or read-only to others on purpose).
            if let Ok(meta) = fs::metadata(&target) {
                f.set_permissions(meta.permissions())?;
            }
            f.sync_all()
        });
        let previous = dir.join(format!(".{name}.old-{pid}"));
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
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(staged.into_iter().map(|s| s.target).collect())
}

/// What `--check` reports for `dir`: files whose content differs from `files` or that are
/// missing, and files in `dir` that this design does not produce (left over, e.g. after a
/// change of `output.module_prefix`).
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
    if let Ok(entries) = fs::read_dir(dir) {
        let mut extra: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().map(|t| t.is_file()).unwrap_or(false))
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !files.iter().any(|(name, _)| name == n))
            .map(|n| format!("{n} (not produced by this design)"))
            .collect();
        extra.sort();
        stale.extend(extra);
    }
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
}
