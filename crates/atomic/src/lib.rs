//! `ipp-atomic`: crash-safe writes of files and folders.
//!
//! This crate's one job is the file-system policy every ipp command shares
//! (and [`read_text`], reads bounded in size), above all the durability
//! policy of every writer:
//! a file is written under a temporary name in its own folder, flushed to
//! disk (`fsync`), renamed over the target, and the folder is flushed so
//! that the rename itself survives a crash. Readers see the old file or the
//! new one, never a part. A folder (a training checkpoint) is written the
//! same way as a whole ([`replace_dir`]).
//!
//! Temporary names are `.<name>.tmp<pid>_<random>` with `<name>`'s
//! extension kept at the end (`.model.bpk.tmp4242_9f3c...bpk`), so writers
//! that choose a format by extension (plotters) or add one (burn) still
//! work. A temporary is created exclusively (`O_CREAT | O_EXCL`: never
//! through a symlink planted at its name, never over another file), with a
//! name no other process can predict. A process killed mid-write leaves
//! such a file behind: [`remove_stale`] removes the ones of processes that
//! no longer run, and every ipp command that writes into a folder calls it
//! first.
//!
//! Only regular files are replaced: a target that exists as anything else
//! (`/dev/null`, a folder, a symlink, a FIFO) is refused with an error,
//! and nothing is written.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("ipp-atomic-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("table.csv");
//! ipp_atomic::write(&path, b"a,b\n1,2\n").unwrap();
//! assert_eq!(std::fs::read(&path).unwrap(), b"a,b\n1,2\n");
//! // A writer that takes a path (here a closure standing in for one).
//! ipp_atomic::write_with(&path, |tmp| std::fs::write(tmp, "a,b\n")).unwrap();
//! assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n");
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A write that failed: the file the caller asked for (never the
/// temporary) and the cause. Nothing was replaced.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct AtomicError {
    /// The target file or folder.
    pub path: PathBuf,
    /// The cause.
    #[source]
    pub source: std::io::Error,
}

fn err(path: &Path, source: std::io::Error) -> AtomicError {
    AtomicError {
        path: path.to_path_buf(),
        source,
    }
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// 64 unpredictable bits: std's per-process random hash keys, mixed with a
/// counter and the clock (no dependency, no seeded RNG: temporary names
/// change no output).
fn unpredictable() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    h.write_u128(nanos);
    h.finish()
}

/// A fresh temporary name for `path`, in the same folder:
/// `.<name>.tmp<pid>_<random hex>[.<ext>]`.
pub fn tmp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!(
        ".{name}.tmp{}_{:016x}{ext}",
        std::process::id(),
        unpredictable()
    ))
}

/// Refuses a target that exists and is not a regular file (a device, a
/// folder, a symlink, a FIFO): only regular files are replaced.
pub fn check_target(path: &Path) -> Result<(), AtomicError> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_file() => Ok(()),
        Ok(m) => {
            let what = if m.file_type().is_symlink() {
                "a symbolic link"
            } else if m.is_dir() {
                "a folder"
            } else {
                "not a regular file (a device, FIFO or socket)"
            };
            Err(err(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    format!("exists and is {what}; ipp only replaces regular files"),
                ),
            ))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(err(path, e)),
    }
}

/// Creates the temporary `tmp` exclusively (fails if anything, a symlink
/// included, is already there).
fn create_exclusive(tmp: &Path) -> std::io::Result<File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
}

/// The process id in a temporary name made by [`tmp_path`] (or by the
/// temporary-name schemes ipp used before it, `.<name>.tmp<pid>[.<ext>]`);
/// `None` for any other name.
pub fn tmp_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?;
    let at = rest.rfind(".tmp")?;
    let digits: String = rest[at + 4..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    let after = &rest[at + 4 + digits.len()..];
    let tail_ok = after.is_empty()
        || after.starts_with('.')
        || after
            .strip_prefix('_')
            .is_some_and(|t| t.starts_with(|c: char| c.is_ascii_hexdigit()));
    if at == 0 || digits.is_empty() || !tail_ok {
        return None;
    }
    digits.parse().ok()
}

fn alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        // Without a cheap liveness check, only our own temporaries are kept
        // out of the way of a concurrent writer: another process's are
        // treated as stale.
        false
    }
}

/// Removes the temporaries (files or folders) that processes no longer
/// running left in `dir` (a kill mid-write); returns what it removed. A
/// backup of a folder swap ([`replace_dir`]) whose folder is complete is
/// removed too; one whose folder is missing (a kill between the swap's
/// renames) is renamed back. A missing `dir` has none.
pub fn remove_stale(dir: &Path) -> Result<Vec<PathBuf>, AtomicError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(err(dir, e)),
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some((pid, original)) = backup_owner(&name) {
            if alive(pid) {
                continue;
            }
            let (p, orig) = (e.path(), dir.join(original));
            if std::fs::symlink_metadata(&orig).is_ok() {
                std::fs::remove_dir_all(&p).map_err(|e| err(&p, e))?;
                removed.push(p);
            } else {
                // Killed between the two renames of a swap: the old folder
                // is the only complete one.
                std::fs::rename(&p, &orig).map_err(|e| err(&orig, e))?;
            }
            continue;
        }
        let Some(pid) = tmp_owner(&name) else {
            continue;
        };
        if alive(pid) {
            continue;
        }
        let p = e.path();
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| err(&p, e))?;
        removed.push(p);
    }
    Ok(removed)
}

/// Flushes a folder's entries (a rename in it) to disk; a no-op where
/// folders cannot be opened (Windows).
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let d = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        File::open(d)?.sync_all()?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

fn parent(path: &Path) -> &Path {
    path.parent().unwrap_or(Path::new("."))
}

/// Moves the finished temporary file `tmp` over `path`: fsync of `tmp`,
/// rename, fsync of the folder. On error `tmp` is removed.
pub fn commit(tmp: &Path, path: &Path) -> Result<(), AtomicError> {
    let r = File::open(tmp)
        .and_then(|f| f.sync_all())
        .and_then(|()| std::fs::rename(tmp, path))
        .and_then(|()| sync_dir(parent(path)));
    if r.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    r.map_err(|e| err(path, e))
}

/// Writes `bytes` to `path` atomically and durably.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), AtomicError> {
    check_target(path)?;
    let tmp = tmp_path(path);
    let written = create_exclusive(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.flush()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(path, e));
    }
    commit(&tmp, path)
}

/// Lets `fill` write the temporary file (a library that takes a path:
/// burn's weights, plotters' PNGs), then [`commit`]s it over `path`. An
/// error of `fill` leaves `path` as it was and removes the temporary.
pub fn write_with<E: std::fmt::Display>(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), AtomicError> {
    check_target(path)?;
    let tmp = tmp_path(path);
    // Claimed exclusively before the library opens (and truncates) it.
    create_exclusive(&tmp).map_err(|e| err(path, e))?;
    if let Err(e) = fill(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(path, std::io::Error::other(e.to_string())));
    }
    commit(&tmp, path)
}

/// Writes several files so that none is replaced unless all could be
/// written: every temporary first, then the renames, then one fsync of
/// each folder.
pub fn write_all(files: &[(PathBuf, Vec<u8>)]) -> Result<(), AtomicError> {
    for (path, _) in files {
        check_target(path)?;
    }
    let mut tmps = Vec::with_capacity(files.len());
    let staged = (|| {
        for (path, bytes) in files {
            let tmp = tmp_path(path);
            let mut f = create_exclusive(&tmp).map_err(|e| err(path, e))?;
            tmps.push(tmp.clone());
            f.write_all(bytes)
                .and_then(|()| f.sync_all())
                .map_err(|e| err(path, e))?;
        }
        Ok(())
    })();
    if let Err(e) = staged {
        for t in &tmps {
            let _ = std::fs::remove_file(t);
        }
        return Err(e);
    }
    for ((path, _), tmp) in files.iter().zip(&tmps) {
        std::fs::rename(tmp, path).map_err(|e| err(path, e))?;
    }
    for (path, _) in files {
        sync_dir(parent(path)).map_err(|e| err(path, e))?;
    }
    Ok(())
}

/// A fresh, empty temporary folder for `dir` (see [`replace_dir`]),
/// created exclusively.
pub fn tmp_dir(dir: &Path) -> Result<PathBuf, AtomicError> {
    let tmp = tmp_path(dir);
    std::fs::create_dir(&tmp).map_err(|e| err(dir, e))?;
    Ok(tmp)
}

/// Moves the finished temporary folder `tmp` (from [`tmp_dir`]) over
/// `dir`, so that readers see the old folder or the new one, never a mix:
/// fsync of every file in it (subfolders included) and of the folder; an
/// old `dir` is first renamed aside to a backup (`.<name>.old<pid>_<hex>`),
/// `tmp` renamed to `dir`, the parent flushed, and the backup removed. A
/// crash between the two renames leaves the backup and no `dir`: the next
/// [`remove_stale`] of the parent renames it back. On error `tmp` is
/// removed and the old `dir` is left as it was.
pub fn replace_dir(tmp: &Path, dir: &Path) -> Result<(), AtomicError> {
    if let Ok(m) = std::fs::symlink_metadata(dir)
        && !m.is_dir()
    {
        let _ = std::fs::remove_dir_all(tmp);
        return Err(err(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists and is not a folder; ipp only replaces folders it wrote",
            ),
        ));
    }
    let r = (|| -> std::io::Result<Option<PathBuf>> {
        sync_tree(tmp)?;
        if std::fs::symlink_metadata(dir).is_ok() {
            let old = backup_path(dir);
            std::fs::rename(dir, &old)?;
            if let Err(e) = std::fs::rename(tmp, dir) {
                let _ = std::fs::rename(&old, dir);
                return Err(e);
            }
            sync_dir(parent(dir))?;
            Ok(Some(old))
        } else {
            std::fs::rename(tmp, dir)?;
            sync_dir(parent(dir))?;
            Ok(None)
        }
    })();
    match r {
        Ok(old) => {
            if let Some(old) = old {
                // A failure here leaves a stale backup beside a complete
                // `dir`: the next remove_stale deletes it.
                let _ = std::fs::remove_dir_all(old);
            }
            Ok(())
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(tmp);
            Err(err(dir, e))
        }
    }
}

/// fsync of every regular file under `dir` and of every folder in it.
fn sync_tree(dir: &Path) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let t = e.file_type()?;
        if t.is_file() {
            File::open(e.path())?.sync_all()?;
        } else if t.is_dir() {
            sync_tree(&e.path())?;
        }
    }
    sync_dir(dir)
}

/// The backup name an old folder is renamed to while [`replace_dir`]
/// swaps: `.<name>.old<pid>_<random hex>`.
fn backup_path(dir: &Path) -> PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.with_file_name(format!(
        ".{name}.old{}_{:016x}",
        std::process::id(),
        unpredictable()
    ))
}

/// The process id and the original name in a backup name made by
/// [`replace_dir`] (`.<name>.old<pid>_<hex>`); `None` for any other name.
pub fn backup_owner(file_name: &str) -> Option<(u32, &str)> {
    let rest = file_name.strip_prefix('.')?;
    let at = rest.rfind(".old")?;
    let (pid, hex) = rest[at + 4..].split_once('_')?;
    let ok = at > 0
        && !pid.is_empty()
        && pid.bytes().all(|b| b.is_ascii_digit())
        && !hex.is_empty()
        && hex.bytes().all(|b| b.is_ascii_hexdigit());
    if !ok {
        return None;
    }
    Some((pid.parse().ok()?, &rest[..at]))
}

/// Links (or, where a hard link fails, copies) every entry of the folder
/// `from` into the folder `to` that `to` does not have and `skip` does not
/// name, recursing into subfolders: the files a folder replacement
/// ([`replace_dir`]) should keep that its writer does not own (a dataset's
/// `raw/` sources). Symbolic links are recreated as links. Temporaries,
/// backups and lock files are never carried. A missing `from` has none.
pub fn carry_over(from: &Path, to: &Path, skip: &dyn Fn(&str) -> bool) -> Result<(), AtomicError> {
    let entries = match std::fs::read_dir(from) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(err(from, e)),
    };
    for e in entries {
        let e = e.map_err(|e| err(from, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if skip(&name)
            || name == LOCK_FILE
            || tmp_owner(&name).is_some()
            || backup_owner(&name).is_some()
        {
            continue;
        }
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if std::fs::symlink_metadata(&dst).is_ok() {
            continue;
        }
        let t = e.file_type().map_err(|e| err(&src, e))?;
        let r = if t.is_dir() {
            std::fs::create_dir(&dst)
                .map_err(|e| err(&dst, e))
                .and_then(|()| carry_over(&src, &dst, &|_| false))
        } else if t.is_symlink() {
            copy_link(&src, &dst).map_err(|e| err(&dst, e))
        } else {
            std::fs::hard_link(&src, &dst)
                .or_else(|_| std::fs::copy(&src, &dst).map(|_| ()))
                .map_err(|e| err(&dst, e))
        };
        r?;
    }
    Ok(())
}

#[cfg(unix)]
fn copy_link(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(std::fs::read_link(src)?, dst)
}

#[cfg(not(unix))]
fn copy_link(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::fs::copy(src, dst).map(|_| ())
}

/// Reads the text file `path`, at most `max_bytes` of it: a larger file,
/// or an endless one (`/dev/urandom`, `/dev/zero` given as a config), is an
/// error of kind `InvalidData` saying so, as is text that is not UTF-8.
/// Every ipp reader of a user's file reads through it (configs, cards,
/// checkpoint states, datasets' metadata and sources).
pub fn read_text(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let f = File::open(path)?;
    let mut bytes = Vec::new();
    f.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than the limit of {max_bytes} bytes for this file"),
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text ({e})"),
        )
    })
}

/// The limit of [`read_text`] for small files a user writes or edits:
/// configs, model cards, checkpoint states (16 MB).
pub const MAX_SMALL_FILE: u64 = 16 << 20;

/// The limit of [`read_text`] for data files (the raw log, CSV sources,
/// `meta.json`): 4 GB.
pub const MAX_DATA_FILE: u64 = 4 << 30;

/// Checks that the folder `dir` may be replaced as a whole ([`replace_dir`])
/// by a writer whose folders always hold the file `marker`: `dir` is
/// missing, empty (but for a lock file and temporaries), or holds
/// `marker`. Anything but a folder, or a folder of other files (`--out ~`),
/// is refused, so that a swap never removes what ipp did not write.
pub fn check_replaceable(dir: &Path, marker: &str) -> Result<(), AtomicError> {
    let m = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(err(dir, e)),
    };
    let refuse = |msg: String| {
        err(
            dir,
            std::io::Error::new(std::io::ErrorKind::AlreadyExists, msg),
        )
    };
    if !m.is_dir() {
        return Err(refuse(
            "exists and is not a folder; ipp writes a folder there".into(),
        ));
    }
    let foreign = std::fs::read_dir(dir)
        .map_err(|e| err(dir, e))?
        .flatten()
        .any(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n != LOCK_FILE && tmp_owner(&n).is_none() && backup_owner(&n).is_none()
        });
    if foreign && !dir.join(marker).is_file() {
        return Err(refuse(format!(
            "holds files but no {marker}, so ipp did not write it; ipp replaces this folder as a whole: give a new or empty folder"
        )));
    }
    Ok(())
}

/// The name of a folder's lock file.
pub const LOCK_FILE: &str = ".ipp.lock";

/// An advisory lock on an output folder (a results or run folder): the
/// file `.ipp.lock` in it, created exclusively and naming the holder's
/// process id and command. A second ipp process that writes there is
/// refused while the holder runs; a lock whose holder no longer runs (a
/// kill) is taken over. Released when dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl FolderLock {
    /// Locks the existing folder `dir` for `what` (e.g. `"ipp eval"`).
    pub fn acquire(dir: &Path, what: &str) -> Result<FolderLock, AtomicError> {
        let path = dir.join(LOCK_FILE);
        for _ in 0..2 {
            match create_exclusive(&path) {
                Ok(mut f) => {
                    let note = format!("{} {what}\n", std::process::id());
                    f.write_all(note.as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(|e| err(&path, e))?;
                    return Ok(FolderLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let holder: Option<u32> =
                        text.split_whitespace().next().and_then(|p| p.parse().ok());
                    match holder {
                        Some(pid) if pid == std::process::id() || alive(pid) => {
                            return Err(err(
                                dir,
                                std::io::Error::new(
                                    std::io::ErrorKind::WouldBlock,
                                    format!(
                                        "in use by process {pid} ({}); wait for it, or remove {} if that process is gone",
                                        text.split_once(' ').map_or("ipp", |x| x.1.trim()),
                                        path.display()
                                    ),
                                ),
                            ));
                        }
                        // A holder that no longer runs, or a lock file that
                        // names none: taken over.
                        _ => std::fs::remove_file(&path).map_err(|e| err(&path, e))?,
                    }
                }
                Err(e) => return Err(err(&path, e)),
            }
        }
        Err(err(
            &path,
            std::io::Error::other("could not take over a stale lock"),
        ))
    }
}

impl Drop for FolderLock {
    /// Removes the lock file if it is still this process's (a folder
    /// swapped in since holds none, or another process's).
    fn drop(&mut self) {
        let ours = std::fs::read_to_string(&self.path)
            .is_ok_and(|t| t.split_whitespace().next() == Some(&std::process::id().to_string()));
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ipp-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn temporary_names_keep_the_extension_and_name_their_owner() {
        let t = tmp_path(Path::new("/x/model.bpk"));
        let name = t.file_name().unwrap().to_str().unwrap().to_string();
        assert!(
            name.starts_with(".model.bpk.tmp") && name.ends_with(".bpk"),
            "{name}"
        );
        assert_eq!(tmp_owner(&name), Some(std::process::id()));
        // The schemes before this crate.
        assert_eq!(tmp_owner(".ckpt-000000000096.tmp77"), Some(77));
        assert_eq!(tmp_owner(".fig.png.tmp12.png"), Some(12));
        for other in [
            "model.bpk",
            ".hidden",
            ".tmp12",
            ".a.tmp",
            ".a.tmpx1",
            ".a.tmp1x",
        ] {
            assert_eq!(tmp_owner(other), None, "{other}");
        }
    }

    #[test]
    fn stale_temporaries_of_dead_processes_go_and_live_ones_stay() {
        let d = scratch("stale");
        // pid 0 never names a running user process; u32::MAX neither.
        let dead = d.join(format!(".train.csv.tmp{}", u32::MAX));
        let dead_dir = d.join(format!(".ckpt-000000000001.tmp{}", u32::MAX - 1));
        let ours = tmp_path(&d.join("x.csv"));
        let keep = d.join("train.csv");
        for f in [&dead, &ours, &keep] {
            std::fs::write(f, "x").unwrap();
        }
        std::fs::create_dir_all(dead_dir.join("inner")).unwrap();
        let mut removed = remove_stale(&d).unwrap();
        removed.sort();
        let mut want = vec![dead_dir, dead];
        want.sort();
        assert_eq!(removed, want);
        assert!(ours.exists() && keep.exists());
        assert!(remove_stale(&d.join("missing")).unwrap().is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn failed_writes_replace_nothing_and_leave_no_temporary() {
        let d = scratch("fail");
        let p = d.join("a.txt");
        write(&p, b"old").unwrap();
        let e = write_with(&p, |_| Err("the writer failed")).unwrap_err();
        assert_eq!(e.path, p);
        assert!(e.to_string().contains("the writer failed"));
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        // A folder that does not exist: the error names the target.
        let e = write(&d.join("no/such/b.txt"), b"x").unwrap_err();
        assert!(e.path.ends_with("no/such/b.txt"));
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn only_regular_files_are_replaced_and_temporaries_follow_no_symlink() {
        let d = scratch("special");
        // A device: refused, left as it is.
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt as _;
            let e = write(Path::new("/dev/null"), b"x").unwrap_err();
            assert!(e.to_string().contains("only replaces regular files"), "{e}");
            let t = std::fs::symlink_metadata("/dev/null").unwrap().file_type();
            assert!(t.is_char_device());
        }
        // A folder and a symlink: refused, untouched.
        std::fs::create_dir_all(d.join("folder")).unwrap();
        assert!(write(&d.join("folder"), b"x").is_err());
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "keep").unwrap();
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&victim, d.join("link.txt")).unwrap();
            assert!(write(&d.join("link.txt"), b"x").is_err());
            assert!(write_with(&d.join("link.txt"), |_| Ok::<(), String>(())).is_err());
        }
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        // Temporary names are not predictable from the target and the pid.
        let (a, b) = (tmp_path(&victim), tmp_path(&victim));
        assert_ne!(a, b);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_locked_folder_is_refused_until_released_and_stale_locks_are_taken_over() {
        let d = scratch("lock");
        let lock = FolderLock::acquire(&d, "ipp eval").unwrap();
        let e = FolderLock::acquire(&d, "ipp eval").unwrap_err();
        assert!(e.to_string().contains("in use by process"), "{e}");
        drop(lock);
        assert!(!d.join(LOCK_FILE).exists());
        // The lock of a process that no longer runs.
        std::fs::write(d.join(LOCK_FILE), format!("{} ipp train\n", u32::MAX)).unwrap();
        let again = FolderLock::acquire(&d, "ipp train").unwrap();
        drop(again);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn folders_and_file_sets_are_replaced_whole() {
        let d = scratch("dir");
        let target = d.join("ckpt");
        std::fs::create_dir_all(&target).unwrap();
        std::fs::write(target.join("old"), "1").unwrap();
        let tmp = tmp_dir(&target).unwrap();
        std::fs::write(tmp.join("new"), "2").unwrap();
        replace_dir(&tmp, &target).unwrap();
        assert!(!target.join("old").exists() && target.join("new").is_file());
        assert!(!tmp.exists());
        let files = vec![(d.join("a"), b"1".to_vec()), (d.join("b"), b"2".to_vec())];
        write_all(&files).unwrap();
        assert_eq!(std::fs::read(d.join("b")).unwrap(), b"2");
        // One target in a missing folder: neither is written.
        let files = vec![
            (d.join("c"), b"1".to_vec()),
            (d.join("no/d"), b"2".to_vec()),
        ];
        assert!(write_all(&files).is_err());
        assert!(!d.join("c").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_folder_swap_killed_between_its_renames_is_undone_and_backups_go() {
        let d = scratch("swap");
        let target = d.join("results");
        std::fs::create_dir_all(target.join("sub")).unwrap();
        std::fs::write(target.join("sub/old.csv"), "old").unwrap();
        // A kill after the old folder was renamed aside, before the new one
        // took its place: the backup is restored.
        let backup = d.join(format!(".results.old{}_00ff", u32::MAX));
        std::fs::rename(&target, &backup).unwrap();
        let tmp = d.join(format!(".results.tmp{}_00ff", u32::MAX));
        std::fs::create_dir_all(&tmp).unwrap();
        assert_eq!(backup_owner(".results.old12_00ff"), Some((12, "results")));
        assert_eq!(backup_owner(".results.old12"), None);
        remove_stale(&d).unwrap();
        assert_eq!(
            std::fs::read_to_string(target.join("sub/old.csv")).unwrap(),
            "old"
        );
        assert!(!backup.exists() && !tmp.exists());
        // A backup beside a complete folder (a kill before its removal) goes.
        std::fs::create_dir_all(&backup).unwrap();
        remove_stale(&d).unwrap();
        assert!(!backup.exists() && target.is_dir());
        // A whole swap replaces subfolders too and leaves no backup.
        let tmp = tmp_dir(&target).unwrap();
        std::fs::create_dir_all(tmp.join("sub")).unwrap();
        std::fs::write(tmp.join("sub/new.csv"), "new").unwrap();
        replace_dir(&tmp, &target).unwrap();
        assert!(target.join("sub/new.csv").is_file() && !target.join("sub/old.csv").exists());
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn carried_entries_are_linked_and_owned_names_skipped() {
        let d = scratch("carry");
        let (from, to) = (d.join("from"), d.join("to"));
        std::fs::create_dir_all(from.join("raw")).unwrap();
        std::fs::create_dir_all(&to).unwrap();
        std::fs::write(from.join("raw/a.csv"), "a").unwrap();
        std::fs::write(from.join("meta.json"), "old").unwrap();
        std::fs::write(from.join(LOCK_FILE), "1 x").unwrap();
        std::fs::write(from.join(".meta.json.tmp1_ab"), "t").unwrap();
        std::fs::write(to.join("meta.json"), "new").unwrap();
        carry_over(&from, &to, &|n| n == "meta.json").unwrap();
        assert_eq!(std::fs::read_to_string(to.join("raw/a.csv")).unwrap(), "a");
        assert_eq!(
            std::fs::read_to_string(to.join("meta.json")).unwrap(),
            "new"
        );
        let mut names: Vec<_> = std::fs::read_dir(&to)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["meta.json", "raw"]);
        carry_over(&d.join("missing"), &to, &|_| false).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }
}
