//! Writing outputs, the only module that does (with `main.rs`). Three ways, by what is
//! written (and the reads that go with them: [`read_filter_file`], the file
//! [`replace_file`] replaces; [`check_up_to_date`], `--check`'s comparison):
//! * [`publish_dir`]: a design's whole output set (`generated/<name>/`), published by one
//!   directory swap, so that a reader or a killed run never sees a mix of old and new files;
//!   what a killed run leaves is repaired by the next one and reported by `--check`
//!   ([`interrupted_write`]).
//! * [`replace_file`]: a site's filter file (`install`): only if it still holds what the
//!   merge was computed from, with a timestamped backup, keeping owner, group and mode.
//! * [`write_all`]: files into a directory the user names (`tune --out`, `sweep --plots`):
//!   each to a temporary beside it, renamed into place only when all are written and
//!   synced; if a rename fails, the files already replaced are put back from hard-linked
//!   copies of the previous versions. Files whose content is unchanged are not rewritten. A
//!   file name may contain `/`-separated sub-directories (`plots/noise_budget.svg`): they
//!   are created first, and each file's temporary sits next to it, so every rename stays
//!   within one directory.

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
    let mut staged: Vec<Staged> = Vec::new();
    for (name, content) in files {
        match stage_file(dir, name, content) {
            Ok(Some(s)) => staged.push(s),
            Ok(None) => {}
            Err(e) => {
                discard(&staged);
                return Err(e);
            }
        }
    }
    rename_staged(&staged)?;
    for s in &staged {
        if let Some(p) = &s.previous {
            let _ = fs::remove_file(p);
        }
    }
    sync_parents(dir, &staged);
    Ok(staged.into_iter().map(|s| s.target).collect())
}

/// Step 1 of [`write_all`] for one file: its content in a synced temporary beside it, and a
/// hard link to its previous version (to put back if a later rename fails); `None` when the
/// file already holds `content`. On an error, what this call created is removed (the caller
/// discards what earlier calls staged).
fn stage_file(dir: &Path, name: &str, content: &str) -> Result<Option<Staged>, Error> {
    let target = dir.join(name);
    let parent = target.parent().unwrap_or(dir).to_path_buf();
    let leaf = target
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !is_relative_name(name) || leaf.is_empty() {
        return Err(io(
            &target,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "output names must be relative paths without `..`",
            ),
        ));
    }
    fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
    if fs::read(&target)
        .map(|old| old == content.as_bytes())
        .unwrap_or(false)
    {
        return Ok(None);
    }
    remove_dead_temporaries(&parent, &leaf);
    let pid = std::process::id();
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
            return Err(io(&tmp, e));
        }
        Ok(()) if target.is_file() => match fs::hard_link(&target, &previous) {
            Ok(()) => Some(previous),
            Err(e) => {
                let _ = fs::remove_file(&tmp);
                return Err(io(&previous, e));
            }
        },
        Ok(()) => None,
    };
    Ok(Some(Staged {
        tmp,
        target,
        previous,
    }))
}

/// Remove the temporaries and previous-version links of `staged` (nothing renamed yet).
fn discard(staged: &[Staged]) {
    for s in staged {
        let _ = fs::remove_file(&s.tmp);
        if let Some(p) = &s.previous {
            let _ = fs::remove_file(p);
        }
    }
}

/// Step 2 of [`write_all`]: every temporary renamed over its file. If a rename fails, the
/// files already replaced are put back from their previous versions (a file that was new is
/// removed again) and the rest discarded, so the directory is as it was.
fn rename_staged(staged: &[Staged]) -> Result<(), Error> {
    for (k, s) in staged.iter().enumerate() {
        if let Err(e) = fs::rename(&s.tmp, &s.target) {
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
    Ok(())
}

/// Step 3 of [`write_all`]: the renames made durable, by syncing each directory that
/// received a file, and `dir`.
fn sync_parents(dir: &Path, staged: &[Staged]) {
    let mut parents: Vec<&Path> = staged.iter().filter_map(|s| s.target.parent()).collect();
    parents.sort();
    parents.dedup();
    for p in parents.into_iter().chain(std::iter::once(dir)) {
        if let Ok(d) = fs::File::open(p) {
            let _ = d.sync_all();
        }
    }
}

/// One file the user named (`tune --out`, `--report`, `--pareto-svg`), written by
/// [`write_all`] into its directory (the current one for a bare name).
pub fn write_file(path: &Path, content: String) -> Result<(), Error> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let file = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Error::Io {
            path: path.display().to_string(),
            message: "not a file name".into(),
        })?;
    write_all(dir, &[(file, content)])?;
    Ok(())
}

/// Remove `.<leaf>.tmp-<pid>` and `.<leaf>.old-<pid>` in `dir` left by runs of
/// [`write_all`] that were killed (their process is gone).
fn remove_dead_temporaries(dir: &Path, leaf: &str) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let stems = [format!(".{leaf}.tmp-"), format!(".{leaf}.old-")];
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let dead = stems
            .iter()
            .any(|stem| debris_pid(&name, stem).is_some_and(|p| !process_alive(p)));
        if dead {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Whether process `pid` may still be running. On Linux `/proc/<pid>` answers it; where
/// there is no `/proc` every process is taken to be gone (debris is then always cleaned).
fn process_alive(pid: u32) -> bool {
    pid == std::process::id()
        || (Path::new("/proc/self").exists() && Path::new(&format!("/proc/{pid}")).exists())
}

/// The pid at the end of a debris name `<stem><pid>`, if `name` is one.
fn debris_pid(name: &str, stem: &str) -> Option<u32> {
    name.strip_prefix(stem)?.parse().ok()
}

/// Names of the two siblings of an output directory `<leaf>` used by [`publish_dir`]:
/// `.<leaf>.staging-<pid>` (the new set being written) and `.<leaf>.previous-<pid>` (the
/// old set while the new one is renamed into place).
fn sibling_stems(leaf: &str) -> (String, String) {
    (format!(".{leaf}.staging-"), format!(".{leaf}.previous-"))
}

/// What an interrupted run left next to or inside `dir`, of runs no longer running:
/// staging and previous directories beside it, `.<file>.tmp-<pid>` / `.<file>.old-<pid>`
/// files inside it (from single-file writes). Sorted.
fn debris(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let (Some(parent), Some(leaf)) = (dir.parent(), dir.file_name()) else {
        return found;
    };
    let parent = if parent.as_os_str().is_empty() {
        Path::new(".")
    } else {
        parent
    };
    let (staging, previous) = sibling_stems(&leaf.to_string_lossy());
    if let Ok(entries) = fs::read_dir(parent) {
        for e in entries.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            let pid = debris_pid(&name, &staging).or_else(|| debris_pid(&name, &previous));
            if pid.is_some_and(|p| !process_alive(p)) {
                found.push(e.path());
            }
        }
    }
    let mut inside = Vec::new();
    files_below(dir, "", &mut inside);
    for name in inside {
        let leaf = name.rsplit('/').next().unwrap_or(&name);
        let is_temporary = leaf.starts_with('.')
            && [".tmp-", ".old-"].iter().any(|mark| {
                leaf.rsplit_once(mark)
                    .and_then(|(_, pid)| pid.parse::<u32>().ok())
                    .is_some_and(|p| !process_alive(p))
            });
        if is_temporary {
            found.push(dir.join(&name));
        }
    }
    found.sort();
    found
}

/// For `--check`: a description of what an interrupted run left behind in or beside `dir`
/// (see [`publish_dir`]), or `None`. The next [`publish_dir`] cleans it up.
pub fn interrupted_write(dir: &Path) -> Option<String> {
    let found = debris(dir);
    if found.is_empty() {
        return None;
    }
    let names: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
    Some(names.join(", "))
}

/// Finish or roll back what an interrupted [`publish_dir`] left: a previous set whose
/// replacement never arrived is put back (the directory is then the complete old set),
/// every other staging or previous directory and every left-over temporary is removed.
fn recover(dir: &Path) -> Result<(), Error> {
    let leaf = dir
        .file_name()
        .map(|l| l.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (_, previous_stem) = sibling_stems(&leaf);
    for path in debris(dir) {
        let is_previous = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(&previous_stem));
        if is_previous && !dir.exists() {
            // Killed between the two renames: the previous set is the last complete one.
            fs::rename(&path, dir).map_err(|e| io(&path, e))?;
        } else if path.is_dir() {
            fs::remove_dir_all(&path).map_err(|e| io(&path, e))?;
        } else {
            fs::remove_file(&path).map_err(|e| io(&path, e))?;
        }
    }
    Ok(())
}

/// Write `files` (name, content) as the whole content of `dir`, published by one rename:
/// the set is written into a staging directory beside `dir` (files `dir` holds that the
/// design does not produce are carried over as hard links or copies, and replaced files keep
/// their permissions), synced, and swapped in (`dir` → `.<dir>.previous-<pid>`, staging →
/// `dir`, previous removed). At every instant `dir` holds either the complete old set or the
/// complete new set (between the two renames it is briefly absent, the old set beside it);
/// a run killed at any point leaves debris that the next call, or [`recover`], turns back
/// into one complete set, and that `--check` reports ([`interrupted_write`]). Nothing is
/// written when every file is unchanged. Returns the names of the files that changed.
pub fn publish_dir(dir: &Path, files: &[(&str, String)]) -> Result<Vec<String>, Error> {
    for (name, _) in files {
        if !is_relative_name(name) {
            return Err(io(
                &dir.join(name),
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "output names must be relative paths without `..`",
                ),
            ));
        }
    }
    // Work on the real directory when `dir` is a symbolic link to it.
    let dir = match fs::canonicalize(dir) {
        Ok(real) => real,
        Err(_) => dir.to_path_buf(),
    };
    let dir = dir.as_path();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
    recover(dir)?;
    let changed = differing(dir, files);
    if changed.is_empty() {
        return Ok(changed);
    }
    let leaf = dir
        .file_name()
        .map(|l| l.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (staging_stem, previous_stem) = sibling_stems(&leaf);
    let pid = std::process::id();
    let staging = parent.join(format!("{staging_stem}{pid}"));
    let previous = parent.join(format!("{previous_stem}{pid}"));
    let staged = stage(dir, &staging, files);
    if let Err(e) = staged {
        let _ = fs::remove_dir_all(&staging);
        return Err(e);
    }
    if dir.exists() {
        fs::rename(dir, &previous).map_err(|e| {
            let _ = fs::remove_dir_all(&staging);
            io(dir, e)
        })?;
        if let Err(e) = fs::rename(&staging, dir) {
            let _ = fs::rename(&previous, dir);
            let _ = fs::remove_dir_all(&staging);
            return Err(io(dir, e));
        }
        sync_dir(&parent);
        fs::remove_dir_all(&previous).map_err(|e| io(&previous, e))?;
    } else {
        fs::rename(&staging, dir).map_err(|e| {
            let _ = fs::remove_dir_all(&staging);
            io(dir, e)
        })?;
    }
    sync_dir(&parent);
    Ok(changed)
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Fill `staging` with `files` and with every other file of `dir` (carried over: hard link,
/// or a copy where links are not possible), each synced; replaced files keep the
/// permissions of their previous version, and the directory those of `dir`.
fn stage(dir: &Path, staging: &Path, files: &[(&str, String)]) -> Result<(), Error> {
    let _ = fs::remove_dir_all(staging);
    fs::create_dir_all(staging).map_err(|e| io(staging, e))?;
    if let Ok(meta) = fs::metadata(dir) {
        fs::set_permissions(staging, meta.permissions()).map_err(|e| io(staging, e))?;
    }
    let mut subdirs: Vec<PathBuf> = vec![staging.to_path_buf()];
    for (name, content) in files {
        let target = staging.join(name);
        if let Some(p) = target.parent() {
            fs::create_dir_all(p).map_err(|e| io(p, e))?;
            subdirs.push(p.to_path_buf());
        }
        let mut f = fs::File::create(&target).map_err(|e| io(&target, e))?;
        f.write_all(content.as_bytes())
            .map_err(|e| io(&target, e))?;
        if let Ok(meta) = fs::metadata(dir.join(name)) {
            f.set_permissions(meta.permissions())
                .map_err(|e| io(&target, e))?;
        }
        f.sync_all().map_err(|e| io(&target, e))?;
    }
    let mut present = Vec::new();
    files_below(dir, "", &mut present);
    for name in present {
        if files.iter().any(|(n, _)| *n == name) {
            continue;
        }
        let (from, to) = (dir.join(&name), staging.join(&name));
        if let Some(p) = to.parent() {
            fs::create_dir_all(p).map_err(|e| io(p, e))?;
            subdirs.push(p.to_path_buf());
        }
        if fs::hard_link(&from, &to).is_err() {
            fs::copy(&from, &to).map_err(|e| io(&from, e))?;
        }
    }
    subdirs.sort();
    subdirs.dedup();
    for d in subdirs.iter().rev() {
        sync_dir(d);
    }
    Ok(())
}

/// What [`replace_file`] did.
#[derive(Debug)]
pub enum Replacement {
    /// The file now holds the new content; its previous content is in `backup`.
    Replaced { file: PathBuf, backup: PathBuf },
    /// The file no longer held the expected content when it was to be replaced (somebody
    /// saved it meanwhile): nothing was changed, no backup was kept.
    Changed,
}

/// Replace the file `path` (through symbolic links: the real file is replaced) by `new`,
/// provided it still holds `expected` — the content `new` was computed from:
/// 1. a backup of `expected` is written beside the real file as
///    `<name>.<YYYYMMDD-HHMMSS>.bak` (UTC, `now`; `-2`, `-3`, … when that name exists, so no
///    backup is ever overwritten), with the file's owner, group and mode (where the owner
///    cannot be kept, owner-only access: never more readable than the original);
/// 2. the new content goes to a temporary beside it, with the file's owner, group and mode
///    (refused, nothing changed, when the owner cannot be kept), and is synced;
/// 3. the file is read again: if it no longer holds `expected`, the temporary and the backup
///    are removed and [`Replacement::Changed`] returned;
/// 4. the temporary is renamed over the file.
///
/// The window between 3 and 4 is a rename away; foton does not lock its files, so no tool
/// can close it completely.
pub fn replace_file(
    path: &Path,
    expected: &[u8],
    new: &[u8],
    now: std::time::SystemTime,
) -> Result<Replacement, Error> {
    let real = fs::canonicalize(path).map_err(|e| io(path, e))?;
    let meta = fs::metadata(&real).map_err(|e| io(&real, e))?;
    if !meta.is_file() {
        return Err(io(
            &real,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file"),
        ));
    }
    let dir = match real.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = real
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let backup = write_backup(&dir, &name, expected, &meta, now)?;
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let _ = fs::remove_file(&tmp);
        write_new_file(&tmp, new)?;
        keep_owner(&tmp, &meta).map_err(|e| {
            io(
                &real,
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "cannot keep the file's owner and group ({e}); run install as its \
                         owner or as root; nothing was changed"
                    ),
                ),
            )
        })?;
        fs::set_permissions(&tmp, meta.permissions()).map_err(|e| io(&tmp, e))?;
        fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| io(&tmp, e))?;
        let now_there = fs::read(&real).map_err(|e| io(&real, e))?;
        if now_there != expected {
            return Ok(false);
        }
        fs::rename(&tmp, &real).map_err(|e| io(&real, e))?;
        sync_dir(&dir);
        Ok(true)
    })();
    match result {
        Ok(true) => Ok(Replacement::Replaced { file: real, backup }),
        Ok(false) => {
            let _ = fs::remove_file(&tmp);
            let _ = fs::remove_file(&backup);
            Ok(Replacement::Changed)
        }
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            let _ = fs::remove_file(&backup);
            Err(e)
        }
    }
}

/// A new file with owner-only access (widened to the original's mode by the caller).
fn write_new_file(path: &Path, content: &[u8]) -> Result<(), Error> {
    let mut options = fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut f = options.open(path).map_err(|e| io(path, e))?;
    f.write_all(content).map_err(|e| io(path, e))?;
    f.sync_all().map_err(|e| io(path, e))
}

/// Give `path` the owner and group of `like` (a no-op where they already match).
fn keep_owner(path: &Path, like: &fs::Metadata) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let mine = fs::metadata(path)?;
        if mine.uid() != like.uid() || mine.gid() != like.gid() {
            std::os::unix::fs::chown(path, Some(like.uid()), Some(like.gid()))?;
        }
    }
    #[cfg(not(unix))]
    let _ = (path, like);
    Ok(())
}

/// The backup of [`replace_file`]: a new file, never an existing one.
fn write_backup(
    dir: &Path,
    name: &str,
    content: &[u8],
    original: &fs::Metadata,
    now: std::time::SystemTime,
) -> Result<PathBuf, Error> {
    let stamp = utc_stamp(now);
    for n in 1..=1000 {
        let path = if n == 1 {
            dir.join(format!("{name}.{stamp}.bak"))
        } else {
            dir.join(format!("{name}.{stamp}-{n}.bak"))
        };
        match write_new_file(&path, content) {
            Ok(()) => {
                let permissions = if keep_owner(&path, original).is_ok() {
                    original.permissions()
                } else {
                    owner_only(original.permissions())
                };
                fs::set_permissions(&path, permissions).map_err(|e| io(&path, e))?;
                return Ok(path);
            }
            Err(Error::Io { .. }) if path.exists() => continue,
            Err(e) => return Err(e),
        }
    }
    Err(io(
        &dir.join(name),
        std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            format!("1000 backups named {name}.{stamp}*.bak exist already"),
        ),
    ))
}

fn owner_only(p: fs::Permissions) -> fs::Permissions {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        fs::Permissions::from_mode(p.mode() & 0o700)
    }
    #[cfg(not(unix))]
    p
}

/// `YYYYMMDD-HHMMSS` of `t` in UTC (times before 1970 print as 1970-01-01).
pub fn utc_stamp(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The proleptic Gregorian date of day `days` after 1970-01-01 (H. Hinnant's
/// `civil_from_days`: eras of 400 years = 146 097 days, years starting on 1 March so that
/// the leap day is the last day of the year).
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z % 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + u64::from(m <= 2);
    (y, m, d)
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

/// The names of `files` whose content differs from the file of that name in `dir`, or that
/// `dir` lacks.
fn differing(dir: &Path, files: &[(&str, String)]) -> Vec<String> {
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

/// What `--check` reports for `dir`: files whose content differs from `files` or that are
/// missing, and files in `dir` or its sub-directories (`plots/`) that this design does not
/// produce (left over, e.g. after a change of `output.module_prefix`).
pub fn stale_files(dir: &Path, files: &[(&str, String)]) -> Vec<String> {
    let mut stale = differing(dir, files);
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

/// `--check` of one design's output directory: `Ok` when `dir` holds exactly `files`; else
/// an error naming what an interrupted run left, or the stale, missing and extra files, and
/// the command that regenerates them (`regenerate`).
pub fn check_up_to_date(
    dir: &Path,
    files: &[(&str, String)],
    regenerate: &str,
) -> Result<(), Error> {
    if let Some(debris) = interrupted_write(dir) {
        return Err(Error::Io {
            path: dir.display().to_string(),
            message: format!(
                "interrupted write (a run was killed while publishing; left: {debris}): \
                 rerun `{regenerate}` to finish it"
            ),
        });
    }
    let stale = stale_files(dir, files);
    if stale.is_empty() {
        return Ok(());
    }
    Err(Error::Io {
        path: dir.display().to_string(),
        message: format!(
            "stale or missing: {}; regenerate with `{regenerate}` and commit the result",
            stale.join(", ")
        ),
    })
}

/// At most `max_bytes` + 1 bytes of the file `path` (one more than allowed, so that the
/// reader can tell a file that is too large).
pub fn read_capped(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    fs::File::open(path).and_then(|f| f.take(max_bytes + 1).read_to_end(&mut bytes))?;
    Ok(bytes)
}

/// The site's filter file that `install` merges into and [`replace_file`] replaces, as bytes
/// (what `replace_file` expects to find) and decoded ([`crate::foton::decode`]: UTF-8, or
/// Latin-1 when only comment lines hold other bytes, so that they are written back as they
/// were).
pub fn read_filter_file(path: &Path) -> Result<(Vec<u8>, crate::foton::Decoded), Error> {
    let meta = fs::metadata(path).map_err(|e| io(path, e))?;
    if !meta.is_file() {
        return Err(Error::Io {
            path: path.display().to_string(),
            message: "not a regular file: --filter-file takes the site's foton filter file \
                      (e.g. chans/L1SUSMC1.txt)"
                .into(),
        });
    }
    let bytes = read_capped(path, crate::foton::MAX_FILE_BYTES as u64).map_err(|e| io(path, e))?;
    let decoded = crate::foton::decode(&bytes).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok((bytes, decoded))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_match_known_dates() {
        let at = |s: u64| utc_stamp(std::time::UNIX_EPOCH + std::time::Duration::from_secs(s));
        assert_eq!(at(0), "19700101-000000");
        // 2000-02-29 (a leap day of a century year divisible by 400).
        assert_eq!(at(951_782_400), "20000229-000000");
        // 2100-03-01: 2100 is not a leap year.
        assert_eq!(at(4_107_542_400), "21000301-000000");
        assert_eq!(at(1_700_000_000), "20231114-221320");
        assert_eq!(at(86_399), "19700101-235959");
    }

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
