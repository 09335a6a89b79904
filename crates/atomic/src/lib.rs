//! `ipp-atomic`: crash-safe writes of files and folders.
//!
//! This crate's one job is the file-system policy every ipp command shares
//! (and [`read_text`] / [`read_bytes`], bounded reads of regular files
//! only), above all the durability policy of every writer:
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
//! name no other process can predict.
//!
//! **Only what ipp can prove it made is ever removed.** A name alone proves
//! nothing (a user's `.notes.tmp99999` looks like one of ours), so every
//! temporary carries an owner lock (`flock`, held by the writing process
//! while it lives, released by the kernel when it dies, also across PID
//! namespaces, containers and, on file systems with locks, hosts):
//! a temporary file is locked itself; a temporary folder, and a folder
//! renamed aside during a swap, holds the marker file [`OWNER_FILE`] that
//! names the random token of its folder's name and is locked. A process
//! killed mid-write leaves such a file behind: [`remove_stale`] (in a
//! folder ipp owns: a run folder, a results folder) and
//! [`remove_stale_swaps`] (beside an output folder: only the swap entries
//! of that one folder, only with a matching, unlocked marker) remove what
//! dead writers left, and nothing else. Entries they cannot remove are left
//! in place (their names are random, so they are in nobody's way).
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

use std::fs::{File, OpenOptions};
use std::io::{Read as _, Write as _};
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

fn invalid(msg: impl Into<String>) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidData, msg.into())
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

/// `O_NONBLOCK` (a FIFO opens without waiting for a writer) and, with
/// `nofollow`, `O_NOFOLLOW` (a symlink at the final component is refused).
fn special_flags(o: &mut OpenOptions, nofollow: bool) -> &mut OpenOptions {
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        let mut f = libc::O_NONBLOCK;
        if nofollow {
            f |= libc::O_NOFOLLOW;
        }
        o.custom_flags(f);
    }
    #[cfg(not(unix))]
    let _ = nofollow;
    o
}

/// Creates the temporary `tmp` exclusively (fails if anything, a symlink
/// included, is already there) and takes its owner lock.
fn create_exclusive(tmp: &Path) -> std::io::Result<File> {
    let f = OpenOptions::new().write(true).create_new(true).open(tmp)?;
    take_owner_lock(&f)?;
    Ok(f)
}

/// The owner lock of a fresh file of ours: an exclusive `flock`, held
/// while the file stays open. A file system without locks gets none (its
/// temporaries then look stale to a cleanup, which runs only in folders
/// that [`FolderLock`] keeps to one writer).
fn take_owner_lock(f: &File) -> std::io::Result<()> {
    match f.try_lock() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => Err(std::io::Error::new(
            std::io::ErrorKind::WouldBlock,
            "a fresh temporary is locked by another process",
        )),
        Err(std::fs::TryLockError::Error(_)) => Ok(()),
    }
}

/// True when nobody holds the owner lock of the open file `f` (its writer
/// is gone). A shared probe, so that a read-only descriptor can ask where
/// locks are emulated by `fcntl` (NFS).
fn unlocked(f: &File) -> bool {
    match f.try_lock_shared() {
        Ok(()) => {
            let _ = f.unlock();
            true
        }
        Err(_) => false,
    }
}

/// What a name of ipp's temporary or backup scheme says: the kind, the
/// original name and the token (`<pid>_<hex>`, or a bare pid for the
/// schemes before this one).
#[derive(Debug, PartialEq, Eq)]
struct Owned<'a> {
    backup: bool,
    original: &'a str,
    token: &'a str,
}

fn parse_owned(file_name: &str) -> Option<Owned<'_>> {
    if let Some((_, original)) = backup_owner(file_name) {
        let token = &file_name[original.len() + 5..];
        return Some(Owned {
            backup: true,
            original,
            token,
        });
    }
    tmp_owner(file_name)?;
    let rest = &file_name[1..];
    let at = rest.rfind(".tmp")?;
    let tail = &rest[at + 4..];
    let end = tail
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_hexdigit() || c == '_'))
        .map_or(tail.len(), |(i, _)| i);
    Some(Owned {
        backup: false,
        original: &rest[..at],
        token: &tail[..end],
    })
}

/// The process id in a temporary name made by [`tmp_path`] (or by the
/// temporary-name schemes ipp used before it, `.<name>.tmp<pid>[.<ext>]`);
/// `None` for any other name. A name is no proof of ownership: see
/// [`remove_stale`].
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

/// The marker file in a temporary folder of ipp's, and in a folder renamed
/// aside by a swap: `ipp <token>` (the token of the folder's name), held
/// under an exclusive lock by the process that made it while it lives.
pub const OWNER_FILE: &str = ".ipp-owner";

/// Marks `folder` as ours under `token`: the marker is written and locked
/// under a staging name, then renamed into place, so that a marker is
/// never seen unlocked while its writer lives. Returns the locked file
/// (keep it open).
fn mark(folder: &Path, token: &str) -> std::io::Result<File> {
    let staging = folder.join(".ipp-owner.new");
    let mut f = special_flags(
        OpenOptions::new().write(true).create(true).truncate(true),
        true,
    )
    .open(&staging)?;
    if !f.metadata()?.is_file() {
        return Err(invalid(format!(
            "{} is not a regular file",
            staging.display()
        )));
    }
    take_owner_lock(&f)?;
    f.write_all(format!("ipp {token}\n").as_bytes())?;
    f.sync_all()?;
    std::fs::rename(&staging, folder.join(OWNER_FILE))?;
    Ok(f)
}

/// True when `folder` holds a marker of ours for `token` that no live
/// process holds: a dead writer's folder, provably ours.
fn stale_marked(folder: &Path, token: &str) -> bool {
    let p = folder.join(OWNER_FILE);
    let Ok(f) = special_flags(OpenOptions::new().read(true), true).open(&p) else {
        return false;
    };
    if !f.metadata().is_ok_and(|m| m.is_file()) {
        return false;
    }
    let mut text = String::new();
    if (&f).take(256).read_to_string(&mut text).is_err() || text != format!("ipp {token}\n") {
        return false;
    }
    unlocked(&f)
}

/// True when `p` is a regular file (not a link) whose owner lock nobody
/// holds.
fn stale_file(p: &Path) -> bool {
    if !std::fs::symlink_metadata(p).is_ok_and(|m| m.is_file()) {
        return false;
    }
    special_flags(OpenOptions::new().read(true), true)
        .open(p)
        .is_ok_and(|f| unlocked(&f))
}

/// Undoes or finishes what a dead writer left at the folder entry `p` of
/// `dir`: a stale temporary folder is removed; a backup of a swap is
/// renamed back when its folder is missing, else removed. Anything that
/// is not provably ours (no marker, a live owner) is left alone.
fn clean_folder_entry(dir: &Path, p: &Path, o: &Owned<'_>, removed: &mut Vec<PathBuf>) {
    if !std::fs::symlink_metadata(p).is_ok_and(|m| m.is_dir()) || !stale_marked(p, o.token) {
        return;
    }
    let orig = dir.join(o.original);
    if o.backup && std::fs::symlink_metadata(&orig).is_err() {
        // Killed between the two renames of a swap: the old folder is the
        // only complete one.
        if std::fs::rename(p, &orig).is_ok() {
            let _ = std::fs::remove_file(orig.join(OWNER_FILE));
        }
        return;
    }
    if std::fs::remove_dir_all(p).is_ok() {
        removed.push(p.to_path_buf());
    }
}

/// Removes what dead writers left in the folder `dir`, which ipp owns (a
/// run folder, a results folder): temporary files whose owner lock is
/// free, and temporary folders and swap backups with a marker of ours
/// ([`OWNER_FILE`]) that is free; a backup whose folder is missing (a kill
/// between a swap's renames) is renamed back. Returns what it removed.
/// Entries it cannot remove, and everything it cannot prove its own, stay.
/// A missing `dir` has none.
pub fn remove_stale(dir: &Path) -> Result<Vec<PathBuf>, AtomicError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(err(dir, e)),
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(o) = parse_owned(&name) else {
            continue;
        };
        let p = e.path();
        if !o.backup && stale_file(&p) {
            if std::fs::remove_file(&p).is_ok() {
                removed.push(p);
            }
            continue;
        }
        clean_folder_entry(dir, &p, &o, &mut removed);
    }
    Ok(removed)
}

/// Removes what dead writers left beside the output folder `target`: in
/// its parent, only the temporary folders and swap backups of `target`
/// itself (`.<name>.tmp…`, `.<name>.old…`) that hold a free marker of ours
/// ([`OWNER_FILE`]); a backup whose folder is missing is renamed back.
/// Nothing else in the parent is looked at. Returns what it removed.
pub fn remove_stale_swaps(target: &Path) -> Result<Vec<PathBuf>, AtomicError> {
    let up = parent(target);
    let Some(want) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Ok(Vec::new());
    };
    let entries = match std::fs::read_dir(up) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(err(up, e)),
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(o) = parse_owned(&name) else {
            continue;
        };
        if o.original == want {
            clean_folder_entry(up, &e.path(), &o, &mut removed);
        }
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
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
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
    let mut f = match create_exclusive(&tmp) {
        Ok(f) => f,
        Err(e) => return Err(err(path, e)),
    };
    if let Err(e) = f.write_all(bytes).and_then(|()| f.flush()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(path, e));
    }
    // The owner lock is held (f open) until the rename.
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
    // Claimed exclusively (and its owner lock held) before the library
    // opens (and truncates) it.
    let _owner = create_exclusive(&tmp).map_err(|e| err(path, e))?;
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
    let mut owners = Vec::with_capacity(files.len());
    let staged = (|| {
        for (path, bytes) in files {
            let tmp = tmp_path(path);
            let mut f = create_exclusive(&tmp).map_err(|e| err(path, e))?;
            tmps.push(tmp.clone());
            f.write_all(bytes)
                .and_then(|()| f.sync_all())
                .map_err(|e| err(path, e))?;
            owners.push(f);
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
    drop(owners);
    Ok(())
}

/// A temporary folder of ipp's (see [`tmp_dir`]): its path, and the owner
/// lock of its marker, held while this value lives. Dropped without
/// [`replace_dir`], the folder is removed.
#[derive(Debug)]
pub struct TmpDir {
    path: PathBuf,
    owner: Option<File>,
}

impl TmpDir {
    /// The folder's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl std::ops::Deref for TmpDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for TmpDir {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl Drop for TmpDir {
    fn drop(&mut self) {
        if self.owner.take().is_some() {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// The token of a name made by [`tmp_path`] or [`backup_path`].
fn token_of(p: &Path) -> String {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    parse_owned(&name)
        .map(|o| o.token.to_string())
        .unwrap_or_default()
}

/// A fresh, empty temporary folder for `dir` (see [`replace_dir`]),
/// created exclusively, beside it; it holds only its owner marker
/// ([`OWNER_FILE`], which [`replace_dir`] removes).
pub fn tmp_dir(dir: &Path) -> Result<TmpDir, AtomicError> {
    let tmp = tmp_path(dir);
    std::fs::create_dir(&tmp).map_err(|e| err(dir, e))?;
    match mark(&tmp, &token_of(&tmp)) {
        Ok(owner) => Ok(TmpDir {
            path: tmp,
            owner: Some(owner),
        }),
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(err(dir, e))
        }
    }
}

/// Moves the finished temporary folder `tmp` (from [`tmp_dir`]) over
/// `dir`, so that readers see the old folder or the new one, never a mix:
/// fsync of every file in it (subfolders included) and of the folder; an
/// old `dir` is first marked as ours and renamed aside to a backup
/// (`.<name>.old<pid>_<hex>`), `tmp` renamed to `dir`, the parent flushed,
/// and the backup removed. A crash between the two renames leaves the
/// backup and no `dir`: the next [`remove_stale_swaps`] of `dir` renames it
/// back. On error `tmp` is removed and the old `dir` is left as it was.
pub fn replace_dir(mut tmp: TmpDir, dir: &Path) -> Result<(), AtomicError> {
    if let Ok(m) = std::fs::symlink_metadata(dir)
        && !m.is_dir()
    {
        return Err(err(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists and is not a folder; ipp only replaces folders it wrote",
            ),
        ));
    }
    let path = tmp.path.clone();
    let r = (|| -> std::io::Result<Option<PathBuf>> {
        // The marker goes before the rename (its lock stays held): a
        // cleanup leaves a folder without one alone.
        std::fs::remove_file(path.join(OWNER_FILE))?;
        sync_tree(&path)?;
        if std::fs::symlink_metadata(dir).is_ok() {
            let old = backup_path(dir);
            let _backup_owner = mark(dir, &token_of(&old))?;
            if let Err(e) = std::fs::rename(dir, &old) {
                let _ = std::fs::remove_file(dir.join(OWNER_FILE));
                return Err(e);
            }
            if let Err(e) = std::fs::rename(&path, dir) {
                if std::fs::rename(&old, dir).is_ok() {
                    let _ = std::fs::remove_file(dir.join(OWNER_FILE));
                }
                return Err(e);
            }
            sync_dir(parent(dir))?;
            Ok(Some(old))
        } else {
            std::fs::rename(&path, dir)?;
            sync_dir(parent(dir))?;
            Ok(None)
        }
    })();
    match r {
        Ok(old) => {
            // Swapped in: nothing of `tmp` is left to remove on drop.
            tmp.owner = None;
            if let Some(old) = old {
                // A failure here leaves a stale backup beside a complete
                // `dir`: the next remove_stale_swaps deletes it.
                let _ = std::fs::remove_dir_all(old);
            }
            Ok(())
        }
        Err(e) => Err(err(dir, e)),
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
/// backups, markers and lock files are never carried. A missing `from` has
/// none.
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
            || name == OWNER_FILE
            || name == ".ipp-owner.new"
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

/// Opens the file `path` for reading if it is a regular file (a symlink to
/// one is followed) of at most `max_bytes`: a FIFO, a device
/// (`/dev/zero`), a socket or a folder is refused before it is read (and a
/// FIFO never blocks the open), and so is a regular file over the limit,
/// by its size, before a byte of it is read.
pub fn open_regular(path: &Path, max_bytes: u64) -> std::io::Result<File> {
    let m = std::fs::metadata(path)?;
    let check = |m: &std::fs::Metadata| -> std::io::Result<()> {
        if m.is_dir() {
            return Err(invalid("is a folder, not a file"));
        }
        if !m.is_file() {
            return Err(invalid(
                "is not a regular file (a FIFO, device or socket); ipp reads only regular files",
            ));
        }
        if m.len() > max_bytes {
            return Err(invalid(format!(
                "is {} bytes, larger than the limit of {max_bytes} bytes for this file",
                m.len()
            )));
        }
        Ok(())
    };
    check(&m)?;
    let f = special_flags(OpenOptions::new().read(true), false).open(path)?;
    // The path may have been swapped for something else since.
    check(&f.metadata()?)?;
    Ok(f)
}

/// Reads the file `path` (a regular file, [`open_regular`]), at most
/// `max_bytes` of it (a file that grows past the limit while read is
/// refused too).
pub fn read_bytes(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let f = open_regular(path, max_bytes)?;
    let mut bytes = Vec::new();
    f.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(invalid(format!(
            "larger than the limit of {max_bytes} bytes for this file"
        )));
    }
    Ok(bytes)
}

/// Reads the text file `path`, at most `max_bytes` of it: a larger file,
/// or anything but a regular file (`/dev/urandom`, `/dev/zero` or a FIFO
/// given as a config), is an error of kind `InvalidData` saying so,
/// before it is read, as is text that is not UTF-8. Every ipp reader of a
/// user's file reads through it or [`read_bytes`] (configs, cards,
/// checkpoint states, datasets' metadata and sources).
pub fn read_text(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    let bytes = read_bytes(path, max_bytes)?;
    String::from_utf8(bytes).map_err(|e| invalid(format!("not UTF-8 text ({e})")))
}

/// The limit of [`read_text`] for small files a user writes or edits:
/// configs, model cards, checkpoint states (16 MB).
pub const MAX_SMALL_FILE: u64 = 16 << 20;

/// The limit of [`read_text`] for data files (the raw log, CSV sources,
/// run-folder CSVs, shards): 4 GB.
pub const MAX_DATA_FILE: u64 = 4 << 30;

/// The longest final name of an output folder, in bytes: its temporaries
/// and backups add up to 45 bytes, and most file systems allow 255.
pub const MAX_OUT_NAME: usize = 200;

/// Checks that the output folder `dir` is named by a final component of
/// its own: not `.` or `..` (`--out .`, `--out X/.`: a folder replaced as a
/// whole cannot be the one the command runs in), not empty, and at most
/// [`MAX_OUT_NAME`] bytes, so that the failure comes before any work.
pub fn check_out_name(dir: &Path) -> Result<(), AtomicError> {
    let text = dir.to_string_lossy();
    let trimmed = text.trim_end_matches('/');
    let last = trimmed.rsplit('/').next().unwrap_or("");
    let refuse = |msg: String| {
        err(
            dir,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, msg),
        )
    };
    if last.is_empty() || last == "." || last == ".." {
        return Err(refuse(
            "name the output folder itself (e.g. results/run), not '.', '..' or '/'".into(),
        ));
    }
    if last.len() > MAX_OUT_NAME {
        return Err(refuse(format!(
            "the folder name is {} bytes, at most {MAX_OUT_NAME}",
            last.len()
        )));
    }
    Ok(())
}

/// Checks that the folder `dir` may be written (replaced as a whole by
/// [`replace_dir`], or written into) by a writer whose folders always hold
/// the file `marker`: `dir` is
/// missing, empty (but for a lock file and temporaries), or holds
/// `marker`. Anything but a folder, or a folder of other files (`--out ~`),
/// is refused, so that a swap never removes what ipp did not write.
pub fn check_replaceable(dir: &Path, marker: &str) -> Result<(), AtomicError> {
    check_out_name(dir)?;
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
    if !is_empty_but_ours(dir)? && !dir.join(marker).is_file() {
        return Err(refuse(format!(
            "holds files but no {marker}, so ipp did not write it; give a new or empty folder"
        )));
    }
    Ok(())
}

/// True when the folder `dir` holds nothing but a lock file and names of
/// ipp's temporaries.
pub fn is_empty_but_ours(dir: &Path) -> Result<bool, AtomicError> {
    Ok(!std::fs::read_dir(dir)
        .map_err(|e| err(dir, e))?
        .flatten()
        .any(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n != LOCK_FILE && tmp_owner(&n).is_none() && backup_owner(&n).is_none()
        }))
}

/// The name of a folder's lock file.
pub const LOCK_FILE: &str = ".ipp.lock";

/// The limit on the note read from a lock file.
const MAX_LOCK_NOTE: u64 = 4096;

/// An advisory lock on an output folder (a results or run folder): an
/// exclusive `flock` on the file `.ipp.lock` in it, which names the
/// holder's process id, host and command. The kernel holds the lock for as
/// long as the holder lives and drops it when it dies (a kill included),
/// so liveness never rests on a process id: a holder in another PID
/// namespace (a container) is seen, and so, on file systems with locks
/// (NFS with its lock manager), is one on another host. A second ipp
/// process that writes there is refused while the holder runs; the lock
/// file of a holder that is gone is taken over. A lock file that is a
/// symlink, a FIFO or a device is refused, never opened to block or read
/// without end. Released (the file removed) when dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    file: File,
}

/// True when the open file `f` is what `path` names now (the same inode).
fn same_file(f: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        match (f.metadata(), std::fs::symlink_metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (f, path);
        true
    }
}

/// This machine's host name (for lock notes), or `?`.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().replace(char::is_whitespace, "_"))
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "?".into())
}

impl FolderLock {
    /// Locks the existing folder `dir` for `what` (e.g. `"ipp eval"`).
    pub fn acquire(dir: &Path, what: &str) -> Result<FolderLock, AtomicError> {
        let path = dir.join(LOCK_FILE);
        let refuse = |kind, msg: String| err(&path, std::io::Error::new(kind, msg));
        for _ in 0..16 {
            if let Ok(m) = std::fs::symlink_metadata(&path)
                && !m.is_file()
            {
                return Err(refuse(
                    std::io::ErrorKind::InvalidInput,
                    "is not a regular file (a symlink, FIFO, device or folder), so it is no lock of ipp's; remove it".into(),
                ));
            }
            let mut f = special_flags(OpenOptions::new().read(true).write(true).create(true), true)
                .open(&path)
                .map_err(|e| err(&path, e))?;
            if !f.metadata().is_ok_and(|m| m.is_file()) {
                continue;
            }
            match f.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut note = String::new();
                    let _ = (&f).take(MAX_LOCK_NOTE).read_to_string(&mut note);
                    let note = note.replace(char::is_control, " ");
                    let mut w = note.split_whitespace();
                    let (pid, host) = (w.next().unwrap_or("?"), w.next().unwrap_or("?"));
                    let cmd = w.collect::<Vec<_>>().join(" ");
                    return Err(err(
                        dir,
                        std::io::Error::new(
                            std::io::ErrorKind::WouldBlock,
                            format!(
                                "in use by process {pid} on {host} ({}); wait for it to finish",
                                if cmd.is_empty() { "ipp" } else { &cmd }
                            ),
                        ),
                    ));
                }
                Err(std::fs::TryLockError::Error(e)) => {
                    return Err(refuse(
                        e.kind(),
                        format!("cannot be locked ({e}); ipp needs a file system with file locks"),
                    ));
                }
            }
            // The holder before us may have removed the file between our
            // open and our lock: only the file the path names counts.
            if !same_file(&f, &path) {
                continue;
            }
            let note = format!("{} {} {what}\n", std::process::id(), host_name());
            f.set_len(0)
                .and_then(|()| f.write_all(note.as_bytes()))
                .and_then(|()| f.sync_all())
                .map_err(|e| err(&path, e))?;
            return Ok(FolderLock { path, file: f });
        }
        Err(err(
            &path,
            std::io::Error::other("could not take the lock (it kept changing)"),
        ))
    }
}

impl Drop for FolderLock {
    /// Removes the lock file if it is still this lock's (a folder swapped
    /// in since holds none), then releases the lock.
    fn drop(&mut self) {
        if same_file(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
        let _ = self.file.unlock();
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

    /// A marker of ours for the folder `p`, as a writer that died left it.
    fn dead_marker(p: &Path) {
        let name = p.file_name().unwrap().to_str().unwrap();
        let token = parse_owned(name).unwrap().token.to_string();
        std::fs::write(p.join(OWNER_FILE), format!("ipp {token}\n")).unwrap();
    }

    #[test]
    fn stale_temporaries_of_dead_processes_go_and_live_ones_stay() {
        let d = scratch("stale");
        let dead = d.join(format!(".train.csv.tmp{}", u32::MAX));
        let dead_dir = d.join(format!(".ckpt-000000000001.tmp{}_00ff", u32::MAX - 1));
        // Ours and alive: its owner lock is held (the pid in its name is
        // not what counts).
        let ours = tmp_path(&d.join("x.csv"));
        let _held = create_exclusive(&ours).unwrap();
        let keep = d.join("train.csv");
        for f in [&dead, &keep] {
            std::fs::write(f, "x").unwrap();
        }
        std::fs::create_dir_all(dead_dir.join("inner")).unwrap();
        dead_marker(&dead_dir);
        // A folder named like ours without our marker, one whose marker
        // names another token, and a live one: all stay.
        let foreign = d.join(".thesis.tmp99998");
        std::fs::create_dir_all(foreign.join("chapter")).unwrap();
        let forged = d.join(".x.tmp5_00aa");
        std::fs::create_dir_all(&forged).unwrap();
        std::fs::write(forged.join(OWNER_FILE), "ipp 5_00bb\n").unwrap();
        let live = tmp_dir(&d.join("live")).unwrap();
        let mut removed = remove_stale(&d).unwrap();
        removed.sort();
        let mut want = vec![dead_dir, dead];
        want.sort();
        assert_eq!(removed, want);
        assert!(ours.exists() && keep.exists() && foreign.join("chapter").is_dir());
        assert!(forged.is_dir() && live.is_dir());
        assert!(remove_stale(&d.join("missing")).unwrap().is_empty());
        drop(live);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn cleanup_beside_an_output_folder_touches_only_that_folders_own_swaps() {
        // The reliability issue's case: `--out P/res` must not remove or
        // rename a user's files in P that merely look like ours.
        let d = scratch("swaps");
        let res = d.join("res");
        std::fs::create_dir_all(&res).unwrap();
        std::fs::write(d.join(".notes.tmp99999"), "mine").unwrap();
        std::fs::create_dir_all(d.join(".thesis.tmp99998")).unwrap();
        std::fs::write(d.join(".thesis.tmp99998/ch1.tex"), "mine").unwrap();
        std::fs::create_dir_all(d.join(".photos.old99997_ab")).unwrap();
        // Named like res's own swap but without our marker: stays too.
        std::fs::create_dir_all(d.join(".res.tmp99996_ab")).unwrap();
        // res's own, from a writer that died: goes.
        let dead = d.join(format!(".res.tmp{}_00ff", u32::MAX));
        std::fs::create_dir_all(&dead).unwrap();
        dead_marker(&dead);
        let removed = remove_stale_swaps(&res).unwrap();
        assert_eq!(removed, vec![dead]);
        assert_eq!(
            std::fs::read_to_string(d.join(".notes.tmp99999")).unwrap(),
            "mine"
        );
        assert!(d.join(".thesis.tmp99998/ch1.tex").is_file());
        assert!(d.join(".photos.old99997_ab").is_dir() && !d.join("photos").exists());
        assert!(d.join(".res.tmp99996_ab").is_dir());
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
        assert!(e.to_string().contains("ipp eval"), "{e}");
        drop(lock);
        assert!(!d.join(LOCK_FILE).exists());
        // A lock file left by a holder that is gone: no lock is held on it,
        // whatever pid it names (here a live one, pid 1, as a holder in
        // another PID namespace would be named): taken over.
        std::fs::write(d.join(LOCK_FILE), "1 otherhost ipp train\n").unwrap();
        let again = FolderLock::acquire(&d, "ipp train").unwrap();
        drop(again);
        // A holder known only by its lock (another namespace or host: its
        // pid means nothing here) is seen.
        std::fs::write(d.join(LOCK_FILE), "4242 box ipp train\n").unwrap();
        let other = File::open(d.join(LOCK_FILE)).unwrap();
        other.try_lock().unwrap();
        let e = FolderLock::acquire(&d, "ipp eval").unwrap_err();
        assert!(
            e.to_string().contains("in use by process 4242 on box"),
            "{e}"
        );
        drop(other);
        drop(FolderLock::acquire(&d, "ipp eval").unwrap());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn lock_files_that_are_links_or_fifos_are_refused_without_blocking() {
        let d = scratch("lockodd");
        std::os::unix::fs::symlink("/dev/zero", d.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&d, "ipp eval").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        std::fs::remove_file(d.join(LOCK_FILE)).unwrap();
        let made = std::process::Command::new("mkfifo")
            .arg(d.join(LOCK_FILE))
            .status()
            .is_ok_and(|s| s.success());
        if made {
            let e = FolderLock::acquire(&d, "ipp eval").unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
            // Readers refuse FIFOs and devices before reading.
            let e = read_text(&d.join(LOCK_FILE), 10).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let e = read_text(Path::new("/dev/zero"), 10).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        // A regular file over the limit is refused by its size.
        std::fs::write(d.join("big"), vec![b'x'; 100]).unwrap();
        let e = read_bytes(&d.join("big"), 10).unwrap_err();
        assert!(e.to_string().contains("100 bytes"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn folders_and_file_sets_are_replaced_whole() {
        let d = scratch("dir");
        let target = d.join("ckpt");
        std::fs::create_dir_all(&target).unwrap();
        std::fs::write(target.join("old"), "1").unwrap();
        let tmp = tmp_dir(&target).unwrap();
        let tmp_path = tmp.path().to_path_buf();
        std::fs::write(tmp.join("new"), "2").unwrap();
        replace_dir(tmp, &target).unwrap();
        assert!(!target.join("old").exists() && target.join("new").is_file());
        assert!(!target.join(OWNER_FILE).exists());
        assert!(!tmp_path.exists());
        // A temporary folder dropped unused is removed.
        let unused = tmp_dir(&target).unwrap();
        let unused_path = unused.path().to_path_buf();
        drop(unused);
        assert!(!unused_path.exists());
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
        dead_marker(&backup);
        let tmp = d.join(format!(".results.tmp{}_00ff", u32::MAX));
        std::fs::create_dir_all(&tmp).unwrap();
        dead_marker(&tmp);
        assert_eq!(backup_owner(".results.old12_00ff"), Some((12, "results")));
        assert_eq!(backup_owner(".results.old12"), None);
        remove_stale_swaps(&target).unwrap();
        assert!(!target.join(OWNER_FILE).exists());
        assert_eq!(
            std::fs::read_to_string(target.join("sub/old.csv")).unwrap(),
            "old"
        );
        assert!(!backup.exists() && !tmp.exists());
        // A backup beside a complete folder (a kill before its removal) goes.
        std::fs::create_dir_all(&backup).unwrap();
        dead_marker(&backup);
        remove_stale_swaps(&target).unwrap();
        assert!(!backup.exists() && target.is_dir());
        // A whole swap replaces subfolders too and leaves no backup.
        let tmp = tmp_dir(&target).unwrap();
        std::fs::create_dir_all(tmp.join("sub")).unwrap();
        std::fs::write(tmp.join("sub/new.csv"), "new").unwrap();
        replace_dir(tmp, &target).unwrap();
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
