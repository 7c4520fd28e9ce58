//! Who may write into a folder: every folder is written once.
//!
//! A command claims its output folder before any work ([`claim`], [`claim_beside`]): it
//! locks it ([`FolderLock`]: a second command into the same folder is refused at once),
//! refuses a folder that holds files pegrl does not write there, and one that holds a
//! finished folder of pegrl unless told to replace it, and one whose files it could not
//! remove; it then removes only the files pegrl writes there, or builds the new folder
//! beside the old one. docs/run-folders.md describes the rules.

use crate::config::ExperimentConfig;
use crate::error::{Error, Remedy, Result};
use crate::io::{
    FolderLock, REPLACED_PREFIX, create_dir_all, is_transient, lock_holder,
    remove_stale_temporaries, staging_dir, swap_in,
};
use crate::store::layout::{ACTOR_FILE, CONFIG, DONE, EVAL_DIR, FolderKind, QTABLE_FILE};
use crate::store::manifest::{self, Done};
use std::path::{Path, PathBuf};

/// Make `dir` ready for a `kind` folder, written once. Refused, with the folder untouched:
/// - a folder another pegrl is writing (it holds the folder's lock);
/// - files or folders pegrl does not write in such a folder, named (never removed);
/// - for an evaluation, a training run (even when `replace`);
/// - unless `replace`, any file pegrl writes there (a finished or an interrupted folder),
///   but for an evaluation of the same policy under the same configuration
///   ([`claim_evaluation`]): `replace` is what a user asks for explicitly, or a
///   reproduction rerunning its own job;
/// - a folder whose files pegrl could not remove (a read-only one).
///
/// Then the files pegrl writes there are removed (sub-folder included), with the stale
/// temporary files of killed processes, and `dir` is created if missing. A `dir` that is a
/// symbolic link is followed ([`real_target`]). The folder is not held locked once this
/// returns: [`claim_beside`] holds it for the work.
pub fn claim(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    policy_sha256: Option<&str>,
) -> Result<()> {
    claim_with(dir, kind, replace, policy_sha256.map(|p| (p, None)))
}

/// [`claim`] for the evaluation of the policy of SHA-256 `policy_sha256` under `config`:
/// without `replace`, a finished evaluation there is replaced only when it is intact and
/// of the same policy and configuration (the same bytes again); one of another policy or
/// configuration, an unfinished one, and files of those names without a manifest (written
/// by hand, or by another tool) need `replace`.
pub fn claim_evaluation(
    dir: &Path,
    replace: bool,
    policy_sha256: &str,
    config: &ExperimentConfig,
) -> Result<()> {
    claim_with(dir, FolderKind::Evaluation, replace, Some((policy_sha256, Some(config))))
}

/// The policy and configuration an evaluation is claimed for.
type Evaluated<'a> = Option<(&'a str, Option<&'a ExperimentConfig>)>;

fn claim_with(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    evaluation: Evaluated<'_>,
) -> Result<()> {
    let (dir, _lock, owned) = lock_and_check(dir, kind, replace, evaluation)?;
    remove_owned(&dir, kind, owned)
}

/// Refuse `dir` if it holds files pegrl does not write in a `kind` folder, as [`claim`]
/// does, touching nothing but the stale temporary files of killed processes beside and in
/// it: for a command that checks every folder it will write before writing any. A missing
/// folder holds none.
pub fn refuse_foreign(dir: &Path, kind: FolderKind) -> Result<()> {
    remove_stale_beside(dir);
    if !dir.is_dir() {
        return Ok(());
    }
    let (mut owned, mut foreign) = (Vec::new(), Vec::new());
    classify(dir, kind, &mut owned, &mut foreign)?;
    match foreign.is_empty() {
        true => Ok(()),
        false => Err(foreign_files(dir, kind, &foreign)),
    }
}

/// Remove the stale temporary files and staging folders that killed commands left beside
/// `dir` (in its parent) and in it: what every claim of a folder does first, refused or
/// not, so that a killed replacement's staging folder goes with the next command into it.
pub fn remove_stale_beside(dir: &Path) {
    if let Some(parent) = dir.parent() {
        let parent = if parent.as_os_str().is_empty() { Path::new(".") } else { parent };
        remove_stale_temporaries(parent);
    }
    remove_stale_temporaries(dir);
}

/// The folder pegrl writes for `dir`: `dir` itself, or, when `dir` is a symbolic link, the
/// folder it names, which is written (and replaced) in place of the link, the link left
/// as it is: a link is how a user puts results on another disk, and it is the user's, never
/// pegrl's to replace. A link to nothing is refused, naming where it points.
pub fn real_target(dir: &Path) -> Result<PathBuf> {
    let is_link = std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink());
    if !is_link {
        return Ok(dir.to_path_buf());
    }
    std::fs::canonicalize(dir).map_err(|e| {
        let to = std::fs::read_link(dir).map(|t| t.display().to_string()).unwrap_or_default();
        Error::io(
            dir,
            std::io::Error::new(
                e.kind(),
                format!(
                    "a symbolic link to {to}, which cannot be followed ({e}): pegrl writes the \
                     folder a link names, so create that folder, or name another"
                ),
            ),
        )
    })
}

/// The claim's checks of `dir`, with the folder locked first, so that what is checked is
/// what the work then finds: the folder written (the link followed), its lock, and the
/// files pegrl wrote there, which the claim may replace.
fn lock_and_check(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    evaluation: Evaluated<'_>,
) -> Result<(PathBuf, FolderLock, Vec<PathBuf>)> {
    let dir = real_target(dir)?;
    if dir.exists() && !dir.is_dir() {
        return Err(Error::io(
            &dir,
            std::io::Error::new(std::io::ErrorKind::AlreadyExists, "exists and is not a folder"),
        ));
    }
    remove_stale_beside(&dir);
    create_dir_all(&dir)?;
    // Another writer is named first: what the folder holds is that writer's, half done.
    let lock = FolderLock::acquire(&dir)?;
    let owned = check_claim(&dir, kind, replace, evaluation)?;
    Ok((dir, lock, owned))
}

/// A folder claimed by [`claim_beside`]: the new folder is written into [`Claimed::dir`]
/// and put in place by [`Claimed::commit`] once it is whole. Until then the folder it
/// replaces is untouched, so a run that fails, panics or is interrupted loses nothing;
/// dropped without `commit`, what was written is removed. The folder stays locked until
/// this is dropped or committed.
#[derive(Debug)]
pub struct Claimed {
    target: PathBuf,
    kind: FolderKind,
    staging: Option<tempfile::TempDir>,
    _lock: FolderLock,
}

impl Claimed {
    /// Where the new folder is written: the target itself when it held nothing of pegrl's,
    /// else a staging folder beside it ([`crate::io::staging_dir`]).
    pub fn dir(&self) -> &Path {
        self.staging.as_ref().map_or(self.target.as_path(), |s| s.path())
    }

    /// The folder being written, as its readers will find it (a symbolic link followed).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Put the finished folder in place of the one it replaces, then remove the files pegrl
    /// wrote in the old one. The old folder is checked again first: one that gained a file
    /// of another since the claim, or whose files can no longer be removed, is left as it
    /// is, and the new folder is not put in place.
    pub fn commit(self) -> Result<()> {
        let Some(staging) = self.staging else { return Ok(()) };
        crate::io::hold_point("commit");
        let (kind, target) = (self.kind, self.target.as_path());
        let (mut owned, mut foreign) = (Vec::new(), Vec::new());
        classify(target, kind, &mut owned, &mut foreign)?;
        if !foreign.is_empty() {
            let names: Vec<String> = foreign.iter().map(|p| p.display().to_string()).collect();
            return Err(Error::refused(
                format!(
                    "{} gained files that pegrl does not write in a {} folder while the new \
                     one was being made: {}; the new folder was not put in place, and {} is as \
                     it was (pegrl never removes the files of others: move them, then run \
                     again)",
                    target.display(),
                    kind.what(),
                    names.join(", "),
                    target.display()
                ),
                None,
            ));
        }
        require_removable(target, kind)?;
        swap_in(staging, target, |old| {
            let removed = remove_owned(old, kind, owned_in(old, kind)?)
                .and_then(|()| std::fs::remove_dir(old).map_err(|e| Error::io(old, e)));
            removed.map_err(|e| {
                Error::Other(format!(
                    "the new {} is in place in {}, but the folder it replaced, moved aside to \
                     {}, could not be removed: {e}; remove that folder yourself",
                    kind.what(),
                    target.display(),
                    old.display()
                ))
            })
        })
    }
}

/// The files pegrl wrote in `dir`, a `kind` folder ([`classify`]).
fn owned_in(dir: &Path, kind: FolderKind) -> Result<Vec<PathBuf>> {
    let (mut owned, mut foreign) = (Vec::new(), Vec::new());
    classify(dir, kind, &mut owned, &mut foreign)?;
    Ok(owned)
}

/// [`claim`], but the folder is built beside what it replaces ([`Claimed`]): the same
/// checks and refusals, nothing removed before the new folder is whole.
pub fn claim_beside(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    policy_sha256: Option<&str>,
) -> Result<Claimed> {
    claim_beside_with(dir, kind, replace, policy_sha256.map(|p| (p, None)))
}

/// [`claim_evaluation`], built beside what it replaces ([`claim_beside`]).
pub fn claim_evaluation_beside(
    dir: &Path,
    replace: bool,
    policy_sha256: &str,
    config: &ExperimentConfig,
) -> Result<Claimed> {
    claim_beside_with(dir, FolderKind::Evaluation, replace, Some((policy_sha256, Some(config))))
}

fn claim_beside_with(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    evaluation: Evaluated<'_>,
) -> Result<Claimed> {
    let (target, lock, owned) = lock_and_check(dir, kind, replace, evaluation)?;
    let staging = if owned.is_empty() { None } else { Some(staging_dir(&target)?) };
    crate::io::hold_point("claimed");
    Ok(Claimed { target, kind, staging, _lock: lock })
}

/// Lock `dir` for a command that writes into it in place, without a claim (an interrupted
/// sweep resuming): refused while another pegrl writes it. `dir` must exist.
pub fn lock(dir: &Path) -> Result<FolderLock> {
    FolderLock::acquire(&real_target(dir)?)
}

/// The checks of a claim of the existing folder `dir`, locked: the files pegrl wrote there,
/// which the claim may replace.
fn check_claim(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    evaluation: Evaluated<'_>,
) -> Result<Vec<PathBuf>> {
    let mut owned = Vec::new();
    let mut foreign = Vec::new();
    classify(dir, kind, &mut owned, &mut foreign)?;
    let same_evaluation = match kind {
        FolderKind::Evaluation => evaluation_claim(dir, replace, evaluation)?,
        _ => false,
    };
    if !foreign.is_empty() {
        return Err(foreign_files(dir, kind, &foreign));
    }
    if !owned.is_empty() && !replace && !same_evaluation {
        return Err(occupied(dir, kind, &owned));
    }
    if let Some((sub, _)) = kind.sub_folder()
        && let Some(pid) = lock_holder(&dir.join(sub))
    {
        return Err(Error::refused(
            format!(
                "{} is being written by another pegrl (process {pid}): its {} cannot be \
                 replaced meanwhile; wait for it to end",
                dir.join(sub).display(),
                kind.what()
            ),
            Some(Remedy::OtherFolder),
        ));
    }
    if !owned.is_empty() {
        require_removable(dir, kind)?;
    }
    Ok(owned)
}

/// `Ok` when pegrl can remove the files it wrote in `dir`, a `kind` folder, and in its
/// sub-folder: a file can be created there (and is removed at once). Checked before any
/// work, and again before a swap, so that a replacement never puts its new folder in place
/// and then fails to remove the old one.
fn require_removable(dir: &Path, kind: FolderKind) -> Result<()> {
    let sub = kind.sub_folder().map(|(name, _)| dir.join(name)).filter(|s| s.is_dir());
    for folder in std::iter::once(dir.to_path_buf()).chain(sub) {
        if let Err(e) = crate::io::prepare_out_dir(&folder) {
            return Err(Error::refused(
                format!(
                    "{} cannot be replaced: pegrl could not remove the files it wrote there \
                     ({e}); make the folder writable, or choose another one",
                    dir.display()
                ),
                None,
            ));
        }
    }
    Ok(())
}

/// The refusal of `dir`, a `kind` folder holding the files of others `foreign`.
fn foreign_files(dir: &Path, kind: FolderKind, foreign: &[PathBuf]) -> Error {
    // The first few names say enough; a folder such as /proc has thousands.
    const SHOWN: usize = 5;
    let names: Vec<String> = foreign.iter().take(SHOWN).map(|p| p.display().to_string()).collect();
    let more = match foreign.len().saturating_sub(SHOWN) {
        0 => String::new(),
        n => format!(" and {n} more"),
    };
    let what = kind.what();
    let article = if what.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" };
    Error::refused(
        format!(
            "{} holds {} that pegrl does not write in {article} {what} folder: {}{more}; \
             pegrl never removes or overwrites them: move them, or choose another folder",
            dir.display(),
            if foreign.len() == 1 {
                "a file".to_string()
            } else {
                format!("{} files", foreign.len())
            },
            names.join(", ")
        ),
        None,
    )
}

/// The refusal of a folder that holds a folder of `kind` (its files `owned`).
fn occupied(dir: &Path, kind: FolderKind, owned: &[PathBuf]) -> Error {
    let finished = dir.join(DONE).is_file();
    let state = if finished { "a finished" } else { "an unfinished" };
    let how = if finished { "" } else { " (no DONE: interrupted, or files written by hand)" };
    let names: Vec<String> =
        owned.iter().map(|p| p.strip_prefix(dir).unwrap_or(p).display().to_string()).collect();
    Error::refused(
        format!(
            "{} holds {state} {}{how} (its files: {})",
            dir.display(),
            kind.what(),
            names.join(", ")
        ),
        Some(Remedy::Replace),
    )
}

/// Remove the files pegrl wrote in `dir` (`DONE` first, so that a folder is never left
/// looking finished with files missing), its sub-folder and stale temporary files.
fn remove_owned(dir: &Path, kind: FolderKind, mut owned: Vec<PathBuf>) -> Result<()> {
    owned.sort_by_key(|p| !p.ends_with(DONE));
    for path in &owned {
        std::fs::remove_file(path).map_err(|e| Error::io(path, e))?;
    }
    if let Some((sub, _)) = kind.sub_folder() {
        let sub = dir.join(sub);
        if sub.is_dir() {
            remove_stale_temporaries(&sub);
            std::fs::remove_dir(&sub).map_err(|e| Error::io(&sub, e))?;
        }
    }
    remove_stale_temporaries(dir);
    Ok(())
}

/// What an evaluation's claim of `dir` finds there: a training run is refused always, any
/// evaluation but an intact one of the same policy and configuration unless `replace`.
/// `Ok(true)` when it is that same evaluation, whose files may then be written again.
fn evaluation_claim(dir: &Path, replace: bool, evaluation: Evaluated<'_>) -> Result<bool> {
    let policy_file = [QTABLE_FILE, ACTOR_FILE].into_iter().find(|f| dir.join(f).exists());
    let done = manifest::read(dir);
    let is_run = matches!(&done, Ok(Done::Manifest(m)) if m.kind != FolderKind::Evaluation);
    if policy_file.is_some() || is_run {
        return Err(Error::refused(
            format!(
                "{} holds a training run{}: an evaluation would overwrite its results (an \
                 evaluation of a run is written to <run>/eval by default)",
                dir.display(),
                policy_file.map(|f| format!(" (its policy {f})")).unwrap_or_default()
            ),
            Some(Remedy::OtherFolder),
        ));
    }
    let (policy_sha256, config) = (evaluation.map(|(p, _)| p), evaluation.and_then(|(_, c)| c));
    let why = match &done {
        Ok(Done::Missing) => return Ok(false),
        Ok(Done::Manifest(m)) if m.policy_sha256.as_deref() != policy_sha256 => {
            "the evaluation of another policy".to_string()
        }
        Ok(Done::Manifest(m)) if !manifest::problems(dir, m).is_empty() => {
            "an evaluation whose files no longer match its manifest (DONE)".to_string()
        }
        Ok(Done::Manifest(_)) => match (config, ExperimentConfig::load(&dir.join(CONFIG))) {
            (Some(c), Ok(written)) if written == *c => return Ok(true),
            _ => other_configuration(dir),
        },
        Ok(Done::Unrecorded) | Err(_) => "an evaluation whose DONE names no policy".to_string(),
    };
    if replace {
        return Ok(false);
    }
    Err(Error::refused(format!("{} holds {why}", dir.display()), Some(Remedy::Replace)))
}

/// How an intact evaluation of the same policy under another configuration is named: the
/// default evaluation of a run is what Table 3 and `check` read.
fn other_configuration(dir: &Path) -> String {
    let default = dir.ends_with(EVAL_DIR) && dir.parent().is_some_and(|p| p.join(DONE).is_file());
    format!(
        "an evaluation of the same policy under another configuration (episodes, seed, start \
         ranges or physics){}",
        if default {
            ", the run's default evaluation that Table 3 and `pegrl check` read"
        } else {
            ""
        }
    )
}

/// Sort the entries of `dir` into the files pegrl writes in a `kind` folder (its
/// sub-folder's included) and the rest; pegrl's temporary files and staging folders are
/// neither. A symbolic link is never one of pegrl's files or folders.
fn classify(
    dir: &Path,
    kind: FolderKind,
    owned: &mut Vec<PathBuf>,
    foreign: &mut Vec<PathBuf>,
) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut entries: Vec<_> = entries.flatten().collect();
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        let file_type = entry.file_type().ok();
        let is_file = file_type.is_some_and(|t| t.is_file());
        let is_dir = file_type.is_some_and(|t| t.is_dir());
        // A folder moved aside by a swap that could not remove it holds what pegrl did not
        // write: it is the user's to look at, so it counts as foreign here.
        if is_transient(&name) && !name.starts_with(REPLACED_PREFIX) && (is_file || is_dir) {
            continue;
        }
        match kind.sub_folder() {
            Some((sub, sub_kind)) if name == sub && is_dir => {
                classify(&path, sub_kind, owned, foreign)?;
                continue;
            }
            _ => {}
        }
        if is_file && kind.owns(&name) {
            owned.push(path);
        } else {
            foreign.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::layout::{EPISODES, STEPS};

    #[test]
    fn claim_refuses_foreign_files_and_replaces_only_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("r");
        claim(&run, FolderKind::Run, false, None).unwrap();
        std::fs::write(run.join(EPISODES), b"e").unwrap();
        std::fs::create_dir(run.join(EVAL_DIR)).unwrap();
        std::fs::write(run.join(EVAL_DIR).join(STEPS), b"s").unwrap();
        let e = claim(&run, FolderKind::Run, false, None).unwrap_err();
        assert!(matches!(e, Error::Refused { remedy: Some(Remedy::Replace), .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("replace it") && e.contains("unfinished"), "{e}");
        std::fs::write(run.join("notes.txt"), b"mine").unwrap();
        let e = claim(&run, FolderKind::Run, true, None).unwrap_err().to_string();
        assert!(e.contains("holds a file that") && e.contains("notes.txt"), "{e}");
        assert!(run.join(EPISODES).exists());
        for i in 0..7 {
            std::fs::write(run.join(format!("note-{i}.txt")), b"mine").unwrap();
        }
        let e = claim(&run, FolderKind::Run, true, None).unwrap_err().to_string();
        assert!(e.contains("holds 8 files") && e.contains(" and 3 more;"), "{e}");
        assert!(!e.contains("notes.txt"), "only the first five are named: {e}");
        for i in 0..7 {
            std::fs::remove_file(run.join(format!("note-{i}.txt"))).unwrap();
        }
        std::fs::remove_file(run.join("notes.txt")).unwrap();
        claim(&run, FolderKind::Run, true, None).unwrap();
        assert_eq!(std::fs::read_dir(&run).unwrap().count(), 0, "eval/ removed too");
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        n.sort();
        n
    }

    #[test]
    fn a_replacement_is_built_beside_the_old_folder_and_swapped_in_only_when_whole() {
        let root = tempfile::tempdir().unwrap();
        let run = root.path().join("r");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(EPISODES), b"old").unwrap();
        std::fs::create_dir(run.join(EVAL_DIR)).unwrap();
        std::fs::write(run.join(EVAL_DIR).join(STEPS), b"old eval").unwrap();
        std::fs::write(run.join(DONE), b"").unwrap();

        // A replacement that fails (or panics: the same drop) part-way loses nothing.
        let claimed = claim_beside(&run, FolderKind::Run, true, None).unwrap();
        assert_ne!(claimed.dir(), run.as_path(), "built beside, not in place");
        std::fs::write(claimed.dir().join(EPISODES), b"half").unwrap();
        drop(claimed);
        assert_eq!(std::fs::read(run.join(EPISODES)).unwrap(), b"old");
        assert_eq!(std::fs::read(run.join(EVAL_DIR).join(STEPS)).unwrap(), b"old eval");
        assert_eq!(names(root.path()), ["r"], "the staging folder went with the failure");

        // A whole one takes the old one's place, and nothing of the old one is left.
        let claimed = claim_beside(&run, FolderKind::Run, true, None).unwrap();
        std::fs::write(claimed.dir().join(EPISODES), b"new").unwrap();
        std::fs::write(claimed.dir().join(DONE), b"").unwrap();
        claimed.commit().unwrap();
        assert_eq!(std::fs::read(run.join(EPISODES)).unwrap(), b"new");
        assert_eq!(names(&run), ["DONE", "episodes.csv"], "the old eval/ is gone with it");
        assert_eq!(names(root.path()), ["r"]);

        // Refusals are the same as `claim`'s, before anything is staged.
        std::fs::write(run.join("notes.txt"), b"mine").unwrap();
        let e = claim_beside(&run, FolderKind::Run, true, None).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        assert_eq!(names(root.path()), ["r"]);
    }

    #[test]
    fn a_claimed_folder_is_refused_to_a_second_claim_until_the_first_ends() {
        let root = tempfile::tempdir().unwrap();
        let run = root.path().join("r");
        let first = claim_beside(&run, FolderKind::Run, false, None).unwrap();
        // Its first file written: a second claim is told of the writer, not of a half
        // folder. The lock is held per open folder: a second claim, even of this process,
        // is another writer.
        std::fs::write(first.dir().join(EPISODES), b"e").unwrap();
        let e = claim_beside(&run, FolderKind::Run, false, None).unwrap_err().to_string();
        assert!(e.contains("is being written by another pegrl (process "), "{e}");
        let e = claim(&run, FolderKind::Run, true, None).unwrap_err().to_string();
        assert!(e.contains("is being written"), "{e}");
        first.commit().unwrap();
        assert_eq!(names(&run), ["episodes.csv"], "the lock leaves nothing in the folder");
        let second = claim_beside(&run, FolderKind::Run, true, None).unwrap();
        drop(second);
        assert_eq!(names(root.path()), ["r"]);
        assert_eq!(names(&run), ["episodes.csv"]);
    }

    #[test]
    fn a_file_added_while_a_replacement_is_made_keeps_the_old_folder() {
        let root = tempfile::tempdir().unwrap();
        let run = root.path().join("r");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(EPISODES), b"old").unwrap();
        let claimed = claim_beside(&run, FolderKind::Run, true, None).unwrap();
        std::fs::write(claimed.dir().join(EPISODES), b"new").unwrap();
        std::fs::write(run.join("notes.txt"), b"mine").unwrap();
        let e = claimed.commit().unwrap_err().to_string();
        assert!(e.contains("notes.txt") && e.contains("was not put in place"), "{e}");
        assert_eq!(std::fs::read(run.join(EPISODES)).unwrap(), b"old");
        assert_eq!(names(&run), ["episodes.csv", "notes.txt"]);
        assert_eq!(names(root.path()), ["r"], "no staging folder, nothing moved aside");
    }

    #[test]
    fn a_killed_replacements_staging_folder_is_removed_by_the_next_claim() {
        let root = tempfile::tempdir().unwrap();
        let run = root.path().join("r");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(EPISODES), b"old").unwrap();
        // pid 4194305 is above Linux's largest (2^22), so no process has it.
        let stale = root.path().join(".pegrl-tmp-4194305-abc-r");
        std::fs::create_dir(&stale).unwrap();
        std::fs::write(stale.join(EPISODES), b"half").unwrap();
        // Even a claim that is refused (the run is there, and no replacement was asked).
        let e = claim_beside(&run, FolderKind::Run, false, None).unwrap_err();
        assert!(matches!(e, Error::Refused { remedy: Some(Remedy::Replace), .. }), "{e:?}");
        assert!(!stale.exists());
        assert_eq!(names(root.path()), ["r"]);
    }
}
