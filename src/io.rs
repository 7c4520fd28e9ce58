//! Result files are written atomically: into a temporary file beside the target, then
//! renamed over it, so an interrupted run never leaves a truncated CSV, figure or policy.
//!
//! Every temporary file is named `.pegrl-tmp-<pid>-<random>-<target name>`
//! ([`TEMP_PREFIX`]), so that a later run can tell its own stale ones (those of a process
//! that no longer runs, e.g. one killed with `kill -9`) from anything else, and remove only
//! those ([`remove_stale_temporaries`]).
//!
//! A folder being written is locked ([`FolderLock`]: an advisory lock on the folder), so
//! that a second command into the same folder is refused at once instead of doing all the
//! work and then finding the folder finished.

use crate::error::{Error, Remedy, Result};
use std::path::{Path, PathBuf};

/// The start of the name of every temporary file pegrl writes.
pub const TEMP_PREFIX: &str = ".pegrl-tmp-";

/// Whether `name` is one of pegrl's own passing entries in a folder, never one of its
/// results: a temporary file or staging folder ([`temp_file_pid`]), or the folder a
/// replacement moved aside ([`replaced_name`]).
pub fn is_transient(name: &str) -> bool {
    temp_file_pid(name).is_some() || name.starts_with(REPLACED_PREFIX)
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| std::fs::write(tmp, bytes).map_err(|e| Error::io(tmp, e)))
}

/// Let `write` produce the file at the temporary path it is given, then move it to `path`.
/// The temporary path ends with `path`'s file name, extension included (an encoder that
/// picks its format from the extension sees the right one). On error the temporary file is
/// removed and `path` is left as it was.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (prefix, suffix) = temp_affixes(&name);
    let tmp = temp_builder(&prefix, &suffix).tempfile_in(dir).map_err(|e| Error::io(path, e))?;
    // Dropping `tmp` on the error path removes the file.
    write(tmp.path())?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// The prefix and suffix of a temporary name of pegrl's for `name`: `.pegrl-tmp-<pid>-` and
/// `-<name>`, tempfile's random part between them.
fn temp_affixes(name: &str) -> (String, String) {
    (format!("{TEMP_PREFIX}{}-", std::process::id()), format!("-{name}"))
}

/// A builder of pegrl's temporary names ([`TEMP_PREFIX`]) ending with `-<name>`. A file it
/// makes gets the mode `File::create` would give (0o666 less the umask), not tempfile's
/// owner-only 0o600: the temporary file becomes the result, and a colleague, or a shared
/// folder of a cluster, must be able to read it as the umask allows.
fn temp_builder<'a>(prefix: &'a str, suffix: &'a str) -> tempfile::Builder<'a, 'a> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(prefix).suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder
}

/// A new, empty folder beside `target`, named as pegrl's temporary files are, in which a
/// folder replacing `target` is built whole before [`swap_in`] puts it in place. It gets
/// the mode `create_dir` would give. Dropped without `keep`, it is removed with what was
/// written into it; left behind by a killed process, [`remove_stale_temporaries`] of its
/// parent removes it.
pub fn staging_dir(target: &Path) -> Result<tempfile::TempDir> {
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    create_dir_all(parent)?;
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (prefix, suffix) = temp_affixes(&name);
    tempfile::Builder::new()
        .prefix(&prefix)
        .suffix(&suffix)
        .tempdir_in(parent)
        .map_err(|e| Error::io(target, e))
}

/// The start of the name of a folder that [`swap_in`] moved aside.
pub const REPLACED_PREFIX: &str = ".pegrl-replaced-";

/// The name beside `target` under which [`swap_in`] keeps the folder it replaces until the
/// new one is in place. Not a temporary name: nothing removes it but `swap_in` itself.
pub fn replaced_name(target: &Path) -> PathBuf {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    target.with_file_name(format!("{REPLACED_PREFIX}{}-{name}", std::process::id()))
}

/// Put the finished folder `staged` in place of `target`: `target` is renamed aside
/// ([`replaced_name`]), `staged` renamed to `target`, and the old folder is then removed by
/// `remove_old`. Until the first rename the old folder is untouched; if the second fails,
/// the old one is renamed back.
pub fn swap_in(
    staged: tempfile::TempDir,
    target: &Path,
    remove_old: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    let aside = replaced_name(target);
    let had_old = target.exists();
    if had_old {
        std::fs::rename(target, &aside).map_err(|e| Error::io(target, e))?;
    }
    let staged_path = staged.path().to_path_buf();
    if let Err(e) = std::fs::rename(&staged_path, target) {
        if had_old {
            let _ = std::fs::rename(&aside, target);
        }
        return Err(Error::io(target, e));
    }
    // The staging folder is the target now: it must not be removed with `staged`.
    let _ = staged.keep();
    if had_old { remove_old(&aside) } else { Ok(()) }
}

/// The PNG encoding of an 8-bit RGB image of `(width, height)`, in memory: a file is then
/// written from it with one checked write, never by an encoder whose last flush can fail
/// unseen.
pub fn png_bytes(rgb: &[u8], (width, height): (u32, u32)) -> std::io::Result<Vec<u8>> {
    use image::ImageEncoder as _;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(rgb, width, height, image::ColorType::Rgb8)
        .map_err(std::io::Error::other)?;
    Ok(bytes)
}

/// Create `dir` and its parents, with the error naming the folder.
pub fn create_dir_all(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Check that `dir` can be used for results (created if missing) before any work is done.
/// The probe is a temporary file of pegrl's naming ([`TEMP_PREFIX`]), created anew, so no
/// file of that name is ever overwritten or removed.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    create_dir_all(dir)?;
    let (prefix, suffix) = temp_affixes("write-test");
    temp_builder(&prefix, &suffix).tempfile_in(dir).map_err(|e| {
        // The folder and the OS error, not the probe's random name (tempfile adds it).
        // tempfile's message is "<OS error> at path <probe>".
        let text = e.to_string();
        let os = text.split(" at path ").next().unwrap_or(&text).to_string();
        Error::io(dir, std::io::Error::new(e.kind(), format!("cannot create a file in it: {os}")))
    })?;
    Ok(())
}

/// The process id in a temporary file name of pegrl's: `.pegrl-tmp-<pid>-…`, or the
/// naming of earlier versions, `.<name>.tmp-<pid>` (and `.<name>.tmp-<pid>.png` for a
/// figure being drawn). `None` for any other name, which is never pegrl's temporary file.
pub fn temp_file_pid(name: &str) -> Option<u32> {
    if let Some(rest) = name.strip_prefix(TEMP_PREFIX) {
        let (pid, _) = rest.split_once('-')?;
        return pid.parse().ok();
    }
    let rest = name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(".tmp-")?;
    let tail = tail.strip_suffix(".png").unwrap_or(tail);
    if tail.is_empty() || !tail.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    tail.parse().ok()
}

/// Whether process `pid` may still be running (and so still writing its temporary file).
/// Where `/proc` cannot tell, only this process's own files count as live.
fn may_be_running(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    proc.join("self").exists() && proc.join(pid.to_string()).exists()
}

/// Remove from `dir` (not below it) the temporary files and staging folders pegrl's naming
/// marks as its own ([`temp_file_pid`]) whose process no longer runs; returns how many.
/// Nothing else is touched, and a folder that cannot be read is left alone.
pub fn remove_stale_temporaries(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_file_pid(&name) else { continue };
        if may_be_running(pid) {
            continue;
        }
        let Ok(kind) = entry.file_type() else { continue };
        // A folder of pegrl's temporary naming is a staging folder ([`staging_dir`]) that
        // never replaced its target: only pegrl wrote into it.
        let gone = if kind.is_file() {
            std::fs::remove_file(entry.path()).is_ok()
        } else {
            kind.is_dir()
                && name.starts_with(TEMP_PREFIX)
                && std::fs::remove_dir_all(entry.path()).is_ok()
        };
        if gone {
            removed += 1;
        }
    }
    removed
}

/// The environment variable that holds a process at a named point, for tests that
/// interrupt a command part-way: `<point>:<n>:<marker>` holds the process the `n`-th time it
/// reaches `point` ([`hold_point`]). It then creates the file `marker` and waits there until
/// it is killed, or until the test removes `marker`, when it goes on: a test acts at
/// exactly that point whatever the machine's speed, instead of racing the work with a
/// timer. Unset (always, outside tests), a hold point does nothing. docs/run-folders.md
/// lists the points.
pub(crate) const HOLD_VARIABLE: &str = "PEGRL_TEST_HOLD";

/// A point at which a test may hold the process ([`HOLD_VARIABLE`]).
pub(crate) fn hold_point(point: &str) {
    static REACHED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let Some(spec) = std::env::var_os(HOLD_VARIABLE) else { return };
    let spec = spec.to_string_lossy();
    let mut parts = spec.splitn(3, ':');
    let (Some(name), Some(n), Some(marker)) = (parts.next(), parts.next(), parts.next()) else {
        return;
    };
    if name != point {
        return;
    }
    let reached = REACHED.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    if n.parse::<usize>().ok() != Some(reached) {
        return;
    }
    // The marker says "held here"; what it holds does not matter.
    if std::fs::write(marker, std::process::id().to_string()).is_err() {
        return;
    }
    while Path::new(marker).exists() {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// The lock of a folder being written: held from the claim of the folder until its writer
/// ends, so that a second pegrl claiming the same folder meanwhile is refused at once
/// ([`FolderLock::acquire`]). It is the operating system's advisory lock (`flock`) on the
/// folder itself, not a file in it: it ends with the process however that ends (a
/// `kill -9` included) and leaves nothing behind, so a killed writer's folder is exactly
/// as it left it. Where the file system keeps no such locks (some network file systems),
/// the folder is written unlocked, as before locks.
#[derive(Debug)]
pub struct FolderLock {
    _held: Option<std::fs::File>,
}

impl FolderLock {
    /// Lock the folder `dir`, which must exist.
    ///
    /// # Errors
    /// [`Error::Refused`] when another process holds the lock, naming it when the system
    /// says which; [`Error::Io`] naming `dir` when it cannot be opened.
    pub fn acquire(dir: &Path) -> Result<FolderLock> {
        loop {
            let folder = std::fs::File::open(dir).map_err(|e| Error::io(dir, e))?;
            match folder.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => return Err(busy(dir, &folder)),
                Err(std::fs::TryLockError::Error(_)) => return Ok(FolderLock { _held: None }),
            }
            // A swap may have put another folder at `dir` between the open and the lock:
            // the lock must be that of the folder found there now.
            if is_same_file(&folder, dir) {
                return Ok(FolderLock { _held: Some(folder) });
            }
        }
    }
}

/// The refusal of `dir`, whose lock another process holds (`folder`, opened).
fn busy(dir: &Path, folder: &std::fs::File) -> Error {
    let who = lock_owner(folder).map_or("another process".to_string(), |p| format!("process {p}"));
    Error::refused(
        format!(
            "{} is being written by another pegrl ({who}): two commands never write one \
             folder at once; wait for it to end",
            dir.display()
        ),
        Some(Remedy::OtherFolder),
    )
}

/// The process holding the `flock` of the open `folder`, as Linux lists it in /proc/locks
/// (`1: FLOCK  ADVISORY  WRITE <pid> <major>:<minor>:<inode> 0 EOF`); `None` elsewhere.
fn lock_owner(folder: &std::fs::File) -> Option<u32> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        let inode = folder.metadata().ok()?.ino().to_string();
        let locks = std::fs::read_to_string("/proc/locks").ok()?;
        locks.lines().find_map(|line| {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let held = fields.get(1) == Some(&"FLOCK")
                && fields.get(5).and_then(|id| id.rsplit(':').next()) == Some(inode.as_str());
            held.then(|| fields.get(4)?.parse().ok()).flatten()
        })
    }
    #[cfg(not(unix))]
    {
        let _ = folder;
        None
    }
}

/// Whether the open file `file` is the one at `path` now.
fn is_same_file(file: &std::fs::File, path: &Path) -> bool {
    let (Ok(open), Ok(named)) = (file.metadata(), std::fs::metadata(path)) else { return false };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        (open.dev(), open.ino()) == (named.dev(), named.ino())
    }
    #[cfg(not(unix))]
    {
        let _ = (open, named);
        true
    }
}

/// The process id holding the lock of the folder `dir` ([`FolderLock`]), `Some("")` when
/// the system does not say which; `None` when no process holds it.
pub fn lock_holder(dir: &Path) -> Option<String> {
    let folder = std::fs::File::open(dir).ok()?;
    match folder.try_lock_shared() {
        Err(std::fs::TryLockError::WouldBlock) => {
            Some(lock_owner(&folder).map(|p| p.to_string()).unwrap_or_default())
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.csv");
        let r = write_atomic_with(&target, |tmp| {
            assert!(tmp.to_string_lossy().ends_with("-a.csv"), "{}", tmp.display());
            std::fs::write(tmp, b"half").unwrap();
            Err(Error::Other("boom".into()))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&target, b"ok").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"ok");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_folder_that_takes_no_files_is_named_without_the_probes_name() {
        let e = prepare_out_dir(Path::new("/proc")).unwrap_err().to_string();
        assert!(e.starts_with("/proc: cannot create a file in it: "), "{e}");
        assert!(e.contains("os error") && !e.contains(TEMP_PREFIX), "{e}");
    }

    #[test]
    fn only_pegrl_temporaries_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        // pid 4194305 is above Linux's largest (2^22), so no process has it.
        let dead = [".pegrl-tmp-4194305-abc123-figure.png", ".steps.csv.tmp-4194305"];
        let own = format!(".pegrl-tmp-{}-xyz-episodes.csv", std::process::id());
        let foreign = [".steps.csv.tmp-notes", "notes.tmp-1", ".hidden", "figure.png"];
        for name in dead.iter().chain(&foreign).chain([&own.as_str()]) {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        assert_eq!(temp_file_pid(".aggregate-sarsa.png.tmp-77.png"), Some(77));
        assert_eq!(temp_file_pid("figure.png"), None);
        assert_eq!(remove_stale_temporaries(dir.path()), 2);
        let mut left: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        let mut want: Vec<String> = foreign.iter().map(|s| s.to_string()).collect();
        want.push(own);
        want.sort();
        assert_eq!(left, want);
    }
}
