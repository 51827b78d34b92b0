//! Writing outputs atomically: every file goes to a temporary file in the target directory
//! and is renamed into place only after all files were written, so a failed run leaves the
//! earlier outputs intact. Files whose content is unchanged are not rewritten.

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

/// Write `files` (name, content) into `dir`, all or nothing as far as the filesystem allows:
/// all temporaries are written and synced first, then renamed one by one.
pub fn write_all(dir: &Path, files: &[(&str, String)]) -> Result<Vec<PathBuf>, Error> {
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = fs::remove_file(tmp);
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
        let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
        let result = fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(content.as_bytes())?;
            f.sync_all()
        });
        if let Err(e) = result {
            cleanup(&staged);
            let _ = fs::remove_file(&tmp);
            return Err(io(&tmp, e));
        }
        staged.push((tmp, target));
    }
    let mut written = Vec::new();
    for (tmp, target) in &staged {
        fs::rename(tmp, target).map_err(|e| io(target, e))?;
        written.push(target.clone());
    }
    Ok(written)
}

/// Names of the files in `dir` whose content differs from `files` (or that are missing).
pub fn stale_files(dir: &Path, files: &[(&str, String)]) -> Vec<String> {
    files
        .iter()
        .filter(|(name, content)| {
            fs::read(dir.join(name))
                .map(|old| old != content.as_bytes())
                .unwrap_or(true)
        })
        .map(|(name, _)| name.to_string())
        .collect()
}
