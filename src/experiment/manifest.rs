//! The manifest of a finished folder, and who may write into a folder.
//!
//! A folder pegrl writes (a run, an evaluation, a sweep, a calibration) is finished when its
//! `DONE` file exists, written last. `DONE` is a TOML manifest ([`Manifest`]): every file
//! pegrl wrote there with its size and SHA-256, the pegrl version, and what the bytes
//! depend on besides the configuration and the seed ([`Depends`]). A finished folder whose
//! files no longer match is damaged ([`damage`]); `reproduce` runs it again, `compare`,
//! `check` and `merge` refuse it ([`verify_reproduction`]). An empty `DONE` is what other
//! tools (e.g. `pegrl.RunRecorder`) and pegrl before manifests wrote: `compare` and `check`
//! read such a folder as before, `reproduce` runs its own jobs again.
//!
//! A folder is written once ([`claim`]): a command refuses a folder that holds files pegrl
//! does not write there, and one that holds a finished folder of pegrl unless told to
//! replace it, and it then removes only the files pegrl writes there. docs/run-folders.md
//! describes both.

use crate::error::{Error, Result};
use crate::experiment::{QTABLE_FILE, files};
use crate::io::{create_dir_all, remove_stale_temporaries, temp_file_pid, write_atomic};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The `format` field of every manifest.
pub const FORMAT: &str = "pegrl-manifest";

/// The version of the manifest's layout.
pub const VERSION: u32 = 1;

/// What a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FolderKind {
    /// A training run (`pegrl run`, a job of `pegrl reproduce`).
    Run,
    /// The evaluation of a saved policy (`pegrl eval`, a run's `eval/`).
    Evaluation,
    /// A constant-stiffness sweep.
    Sweep,
    /// A gravity-compensation calibration (`pegrl calibrate`).
    Calibration,
}

impl FolderKind {
    /// The folder's contents in a message.
    fn what(self) -> &'static str {
        match self {
            FolderKind::Run => "training run",
            FolderKind::Evaluation => "evaluation",
            FolderKind::Sweep => "constant-stiffness sweep",
            FolderKind::Calibration => "calibration",
        }
    }

    /// The names of the files pegrl writes in a folder of this kind (`DONE` included).
    fn files(self) -> &'static [&'static str] {
        match self {
            FolderKind::Run => &[
                files::CONFIG,
                files::EPISODES,
                files::STEPS,
                "figure.png",
                "figure.svg",
                QTABLE_FILE,
                crate::agents::ddpg::ACTOR_FILE,
                files::DONE,
            ],
            FolderKind::Evaluation => &[
                files::CONFIG,
                files::EPISODES,
                files::STEPS,
                "figure.png",
                "figure.svg",
                "schedule.png",
                "schedule.svg",
                files::DONE,
            ],
            FolderKind::Sweep => {
                &[files::CONFIG, "sweep.csv", "sweep.png", "sweep.svg", files::DONE]
            }
            FolderKind::Calibration => &[
                "calibration.csv",
                "fig11-gravity-compensation.png",
                "fig11-gravity-compensation.svg",
                files::DONE,
            ],
        }
    }

    /// The sub-folder pegrl writes inside a folder of this kind, and its kind.
    fn sub_folder(self) -> Option<(&'static str, FolderKind)> {
        match self {
            FolderKind::Run => Some((files::EVAL_DIR, FolderKind::Evaluation)),
            _ => None,
        }
    }
}

/// What the bytes of a folder depend on besides its configuration and seed. Two folders
/// whose `Depends` differ may hold other numbers for the same configuration, so a
/// reproduction never mixes them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Depends {
    /// `std::env::consts::ARCH`, e.g. `x86_64`.
    pub arch: String,
    /// `std::env::consts::OS`, e.g. `linux`.
    pub os: String,
    /// The target's C library (`gnu`, `musl`, … or empty), whose `exp`, `sin` … the
    /// simulator calls.
    pub target_env: String,
    /// Float-relevant CPU features the binary was compiled to assume
    /// (`cfg!(target_feature = …)`), e.g. `fma` with `-C target-cpu=native`.
    pub compiled_features: Vec<String>,
    /// The CPU features found at run time among those that choose `matrixmultiply`'s
    /// matrix kernel (AVX-512, AVX2 + FMA, AVX, NEON, or its portable one), which sums the
    /// networks' products in another order, and so to other bytes, per kernel.
    pub cpu_features: Vec<String>,
}

impl Depends {
    /// Those of this process.
    pub fn current() -> Self {
        let mut compiled = Vec::new();
        macro_rules! compiled {
            ($($f:literal),*) => { $( if cfg!(target_feature = $f) { compiled.push($f.to_string()); } )* };
        }
        compiled!("sse2", "sse3", "ssse3", "sse4.1", "sse4.2", "avx", "avx2", "fma", "avx512f");
        compiled!("neon");
        #[allow(unused_mut)]
        let mut cpu: Vec<String> = Vec::new();
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        {
            macro_rules! detected {
                ($($f:tt),*) => { $( if std::is_x86_feature_detected!($f) { cpu.push($f.to_string()); } )* };
            }
            detected!("avx", "avx2", "fma", "avx512f");
        }
        #[cfg(target_arch = "aarch64")]
        if std::arch::is_aarch64_feature_detected!("neon") {
            cpu.push("neon".to_string());
        }
        Depends {
            arch: std::env::consts::ARCH.to_string(),
            os: std::env::consts::OS.to_string(),
            target_env: target_env().to_string(),
            compiled_features: compiled,
            cpu_features: cpu,
        }
    }
}

fn target_env() -> &'static str {
    if cfg!(target_env = "gnu") {
        "gnu"
    } else if cfg!(target_env = "musl") {
        "musl"
    } else if cfg!(target_env = "msvc") {
        "msvc"
    } else {
        ""
    }
}

impl std::fmt::Display for Depends {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}-{}-{}, compiled for [{}], CPU features [{}]",
            self.arch,
            self.os,
            self.target_env,
            self.compiled_features.join(", "),
            self.cpu_features.join(", ")
        )
    }
}

/// One file of a finished folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Its name inside the folder.
    pub path: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// SHA-256 of its bytes, lower-case hex.
    pub sha256: String,
}

/// The contents of `DONE`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// What the folder holds.
    pub kind: FolderKind,
    /// The version of pegrl that wrote it.
    pub pegrl: String,
    /// SHA-256 of the saved policy's text: the run's own policy, or the evaluated one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_sha256: Option<String>,
    /// What its bytes depend on besides configuration and seed.
    pub depends: Depends,
    /// Every file pegrl wrote there, `DONE` and sub-folders aside, by name.
    pub files: Vec<FileEntry>,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

fn file_entry(path: &Path, name: &str) -> Result<FileEntry> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(FileEntry { path: name.to_string(), bytes: bytes.len() as u64, sha256: sha256_hex(&bytes) })
}

/// Write `dir/DONE`, the manifest of the files of a `kind` folder that are there now. It is
/// the last file written: its presence marks the folder finished.
pub fn write(dir: &Path, kind: FolderKind, policy_sha256: Option<String>) -> Result<Manifest> {
    let mut entries = Vec::new();
    for name in kind.files() {
        let path = dir.join(name);
        if *name != files::DONE && path.is_file() {
            entries.push(file_entry(&path, name)?);
        }
    }
    entries.sort_by(|a, b| a.path.cmp(&b.path));
    let manifest = Manifest {
        format: FORMAT.to_string(),
        version: VERSION,
        kind,
        pegrl: env!("CARGO_PKG_VERSION").to_string(),
        policy_sha256,
        depends: Depends::current(),
        files: entries,
    };
    let text = toml::to_string(&manifest)
        .map_err(|e| Error::format(dir.join(files::DONE), e.to_string()))?;
    let header = "# pegrl manifest: this folder is finished, and these are its files \
                  (docs/run-folders.md).\n";
    write_atomic(&dir.join(files::DONE), format!("{header}{text}").as_bytes())?;
    Ok(manifest)
}

/// What a folder's `DONE` says.
#[derive(Debug, Clone, PartialEq)]
pub enum Done {
    /// No `DONE`: not finished.
    Missing,
    /// An empty `DONE`: finished, by another tool or a pegrl before manifests; nothing to
    /// verify against.
    Unrecorded,
    /// A manifest.
    Manifest(Box<Manifest>),
}

/// Read `dir/DONE`. A `DONE` that is neither empty nor a manifest is an error naming it.
pub fn read(dir: &Path) -> Result<Done> {
    let path = dir.join(files::DONE);
    if !path.exists() {
        return Ok(Done::Missing);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    if text.trim().is_empty() {
        return Ok(Done::Unrecorded);
    }
    let manifest: Manifest = toml::from_str(&text).map_err(|e| {
        Error::format(&path, format!("not a pegrl manifest: {}", e.message().trim()))
    })?;
    if manifest.format != FORMAT || manifest.version != VERSION {
        return Err(Error::format(
            &path,
            format!(
                "field `format`/`version`: expected {FORMAT} version {VERSION}, got {} version {}",
                manifest.format, manifest.version
            ),
        ));
    }
    Ok(Done::Manifest(Box::new(manifest)))
}

/// How the files of `dir` differ from `manifest`, one line per file; empty when intact.
pub fn problems(dir: &Path, manifest: &Manifest) -> Vec<String> {
    let mut out = Vec::new();
    for entry in &manifest.files {
        let path = dir.join(&entry.path);
        match std::fs::read(&path) {
            Err(e) => out.push(format!("{}: {e}", entry.path)),
            Ok(bytes) if bytes.len() as u64 != entry.bytes => out.push(format!(
                "{}: {} bytes, the manifest says {}",
                entry.path,
                bytes.len(),
                entry.bytes
            )),
            Ok(bytes) if sha256_hex(&bytes) != entry.sha256 => out.push(format!(
                "{}: its SHA-256 differs from the manifest's (same size, other bytes)",
                entry.path
            )),
            Ok(_) => {}
        }
    }
    for name in manifest.kind.files() {
        if *name != files::DONE
            && dir.join(name).is_file()
            && !manifest.files.iter().any(|e| e.path == *name)
        {
            out.push(format!("{name}: not in the manifest (written after the folder finished)"));
        }
    }
    out
}

/// Why the finished folder `dir` cannot be trusted as pegrl's own, or `None` when its
/// manifest holds: a missing or empty `DONE`, an unreadable manifest, or files that
/// differ from it. What `reproduce` runs again.
pub fn damage(dir: &Path) -> Option<String> {
    match read(dir) {
        Ok(Done::Missing) => Some("unfinished (no DONE)".into()),
        Ok(Done::Unrecorded) => {
            Some("its DONE is empty, with no manifest to check the files against".into())
        }
        Ok(Done::Manifest(m)) => {
            let p = problems(dir, &m);
            (!p.is_empty()).then(|| p.join("; "))
        }
        Err(e) => Some(e.to_string()),
    }
}

/// The manifest of `dir`, if it has one.
pub fn manifest(dir: &Path) -> Option<Manifest> {
    match read(dir) {
        Ok(Done::Manifest(m)) => Some(*m),
        _ => None,
    }
}

/// Refuse a reproduction folder whose results cannot be read as its reproduction, naming
/// every problem: finished folders that do not match their manifests or whose manifests
/// record different [`Depends`]; a finished learning run whose `eval/` is not the default
/// evaluation of its policy (another `pegrl eval` replaced it), which Table 3 would
/// otherwise leave out; and, when `dir/reproduction.toml` exists, what [`merge`]
/// refuses: a job of the record missing or unfinished (a shard not run, or still
/// running), a run of another configuration than the record's `config_sha256`, a
/// learning job without its default evaluation, a finished run outside the job list, and
/// a sweep the record has but `sweep/` does not hold. Folders with an empty `DONE` (other
/// tools) are read as before. What `compare` and `check` run before reading the results.
///
/// [`merge`]: crate::experiment::reproduce::merge
pub fn verify_reproduction(dir: &Path) -> Result<()> {
    use crate::experiment::ExperimentConfig;
    use crate::experiment::reproduce::{self, Reproduction};
    if !dir.is_dir() {
        return Ok(());
    }
    let record = Reproduction::read(dir)?;
    let mut folders = Vec::new();
    let mut lines = Vec::new();
    let mut finished = std::collections::BTreeSet::new();
    for kind in crate::experiment::ExperimentKind::ALL {
        let Ok(entries) = std::fs::read_dir(dir.join(kind.name())) else { continue };
        let mut runs: Vec<(u64, PathBuf)> = entries
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let seed = name.strip_prefix("seed-")?.parse::<u64>().ok()?;
                e.path().join(files::DONE).is_file().then(|| (seed, e.path()))
            })
            .collect();
        runs.sort();
        for (seed, run) in runs {
            finished.insert((kind, seed));
            let eval = run.join(files::EVAL_DIR);
            // The default evaluation is what Table 3 reads; a record needs it for every
            // learning job, a folder without one only when an eval/ is there at all.
            let config = ExperimentConfig::load(&run.join(files::CONFIG));
            if kind.learns()
                && (record.is_some() || eval.join(files::DONE).is_file())
                && let Ok(config) = &config
                && crate::report::evaluation_of(&eval, config).is_none()
            {
                lines.push(format!(
                    "{}: not the default evaluation of the run's saved policy (missing, \
                     unfinished, or replaced by a `pegrl eval` with other options), which \
                     Table 3 reads",
                    eval.display()
                ));
            }
            if let Some(record) = &record
                && let Ok(config) = &config
                && (record.config_sha256.get(kind.name()) != Some(&reproduce::config_hash(config))
                    || config.run.seed != seed)
            {
                lines.push(format!(
                    "{}: a run of another configuration than {} records",
                    run.display(),
                    reproduce::RECORD_FILE
                ));
            }
            folders.push(run);
            if eval.join(files::DONE).is_file() {
                folders.push(eval);
            }
        }
    }
    let sweep = dir.join(reproduce::SWEEP_DIR);
    if sweep.join(files::DONE).is_file() {
        folders.push(sweep.clone());
    }
    if let Some(record) = &record {
        let jobs = record.jobs();
        for (position, job) in jobs.iter().enumerate() {
            if finished.contains(&(job.kind, job.seed)) {
                continue;
            }
            let run = crate::report::run_dir(dir, job.kind, job.seed);
            let state = if run.is_dir() { "unfinished (no DONE)" } else { "missing" };
            let shard = match record.shards {
                0 | 1 => String::new(),
                n => format!(" (shard {}/{n})", position % n + 1),
            };
            lines.push(format!(
                "{}: a job of {} {state}{shard}",
                run.display(),
                reproduce::RECORD_FILE
            ));
        }
        for (kind, seed) in &finished {
            if !jobs.iter().any(|j| j.kind == *kind && j.seed == *seed) {
                lines.push(format!(
                    "{}: a finished run outside the job list of {}, which Table 3 would count",
                    crate::report::run_dir(dir, *kind, *seed).display(),
                    reproduce::RECORD_FILE
                ));
            }
        }
        let recorded = record.config_sha256.get(reproduce::SWEEP_DIR);
        let whole = sweep.join(files::DONE).is_file()
            && ExperimentConfig::load(&sweep.join(files::CONFIG))
                .is_ok_and(|c| recorded == Some(&sha256_hex(c.to_toml().as_bytes())));
        if !record.sweep_grid.is_empty() && !whole {
            lines.push(format!(
                "{}: the sweep of {} is missing, unfinished or of another configuration \
                 (a sharded reproduction's sweep is assembled by `pegrl merge`)",
                sweep.display(),
                reproduce::RECORD_FILE
            ));
        }
    }
    let mut depends: Vec<(Depends, PathBuf)> = Vec::new();
    for folder in &folders {
        match read(folder) {
            Ok(Done::Manifest(m)) => {
                for p in problems(folder, &m) {
                    lines.push(format!("{}: {p}", folder.display()));
                }
                if !depends.iter().any(|(d, _)| *d == m.depends) {
                    depends.push((m.depends, folder.clone()));
                }
            }
            Ok(_) => {}
            Err(e) => lines.push(e.to_string()),
        }
    }
    if depends.len() > 1 {
        let list: Vec<String> =
            depends.iter().map(|(d, p)| format!("{} (e.g. {})", d, p.display())).collect();
        lines.push(format!(
            "the runs were written under {} different dependency sets, whose numbers may \
             differ: {}",
            depends.len(),
            list.join("; ")
        ));
    }
    if lines.is_empty() {
        return Ok(());
    }
    let options = if record.is_some() {
        format!("the options of its {}", reproduce::RECORD_FILE)
    } else {
        "its options".to_string()
    };
    Err(Error::Other(format!(
        "{} holds results that cannot be trusted as one reproduction (missing or unfinished \
         jobs, folders that fail their manifest (DONE), or runs of another configuration):\n  \
         - {}\nRun `pegrl reproduce` on the folder with {options} (`--shard I/N` for a shard \
         named, then `pegrl merge`) to run the missing or damaged jobs and evaluate the saved \
         policies again; move runs of other configurations elsewhere",
        dir.display(),
        lines.join("\n  - ")
    )))
}

/// Make `dir` ready for a `kind` folder, written once. Refused, with the folder untouched:
/// - files or folders pegrl does not write in such a folder, named (never removed);
/// - for an evaluation, a training run (even when `replace`);
/// - unless `replace`, any file pegrl writes there (a finished or an interrupted folder),
///   but for an evaluation of the same policy under the same configuration
///   ([`claim_evaluation`]): `replace` is `--force`, or a reproduction rerunning its own
///   job.
///
/// Then the files pegrl writes there are removed (sub-folder included), with the stale
/// temporary files of killed processes, and `dir` is created if missing.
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
/// by hand, or by another tool) need `replace` (`pegrl eval --force`).
pub fn claim_evaluation(
    dir: &Path,
    replace: bool,
    policy_sha256: &str,
    config: &crate::experiment::ExperimentConfig,
) -> Result<()> {
    claim_with(dir, FolderKind::Evaluation, replace, Some((policy_sha256, Some(config))))
}

fn claim_with(
    dir: &Path,
    kind: FolderKind,
    replace: bool,
    evaluation: Option<(&str, Option<&crate::experiment::ExperimentConfig>)>,
) -> Result<()> {
    if !dir.exists() {
        return create_dir_all(dir);
    }
    if !dir.is_dir() {
        return Err(Error::io(
            dir,
            std::io::Error::new(std::io::ErrorKind::AlreadyExists, "exists and is not a folder"),
        ));
    }
    let mut owned = Vec::new();
    let mut foreign = Vec::new();
    classify(dir, kind, &mut owned, &mut foreign)?;
    let mut same_evaluation = false;
    if kind == FolderKind::Evaluation {
        let policy_file = [QTABLE_FILE, crate::agents::ddpg::ACTOR_FILE]
            .into_iter()
            .find(|f| dir.join(f).exists());
        let done = read(dir);
        let is_run = matches!(&done, Ok(Done::Manifest(m)) if m.kind != FolderKind::Evaluation);
        if policy_file.is_some() || is_run {
            return Err(Error::Usage(format!(
                "{} holds a training run{}: an evaluation would overwrite its results; \
                 choose another --out (by default `pegrl eval` writes to <run>/eval)",
                dir.display(),
                policy_file.map(|f| format!(" (its policy {f})")).unwrap_or_default()
            )));
        }
        let policy_sha256 = evaluation.map(|(p, _)| p);
        let config = evaluation.and_then(|(_, c)| c);
        let why = match &done {
            Ok(Done::Missing) => None,
            Ok(Done::Manifest(m)) if m.policy_sha256.as_deref() != policy_sha256 => {
                Some("the evaluation of another policy".to_string())
            }
            Ok(Done::Manifest(m)) if !problems(dir, m).is_empty() => {
                Some("an evaluation whose files no longer match its manifest (DONE)".to_string())
            }
            Ok(Done::Manifest(_)) => {
                let written = crate::experiment::ExperimentConfig::load(&dir.join(files::CONFIG));
                match (config, written) {
                    (Some(c), Ok(w)) if w == *c => {
                        same_evaluation = true;
                        None
                    }
                    _ => {
                        let default = dir.ends_with(files::EVAL_DIR)
                            && dir.parent().is_some_and(|p| p.join(files::DONE).is_file());
                        Some(format!(
                            "an evaluation of the same policy under another configuration \
                             (episodes, seed, start ranges or physics){}",
                            if default {
                                ", the run's default evaluation that Table 3 and `pegrl \
                                 check` read"
                            } else {
                                ""
                            }
                        ))
                    }
                }
            }
            Ok(Done::Unrecorded) | Err(_) => {
                Some("an evaluation whose DONE names no policy".to_string())
            }
        };
        if let Some(why) = why
            && !replace
        {
            return Err(Error::Usage(format!(
                "{} holds {why}: choose another --out, or pass --force to replace it (pegrl \
                 then removes the files it wrote there, and only those)",
                dir.display()
            )));
        }
    }
    if !foreign.is_empty() {
        return Err(Error::Usage(format!(
            "{} holds files that pegrl does not write in a {} folder: {}; pegrl never \
             removes or overwrites them: move them, or choose another folder",
            dir.display(),
            kind.what(),
            foreign.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        )));
    }
    if !owned.is_empty() && !replace && !same_evaluation {
        let state = if dir.join(files::DONE).is_file() { "a finished" } else { "an unfinished" };
        let how = if dir.join(files::DONE).is_file() {
            ""
        } else {
            " (no DONE: interrupted, or files written by hand)"
        };
        return Err(Error::Usage(format!(
            "{} holds {state} {}{how} (its files: {}): pass --force to replace it (pegrl then \
             removes the files it wrote there, and only those), or choose another folder",
            dir.display(),
            kind.what(),
            owned
                .iter()
                .map(|p| p.strip_prefix(dir).unwrap_or(p).display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    // DONE first, so that a folder is never left looking finished with files missing.
    owned.sort_by_key(|p| !p.ends_with(files::DONE));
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

/// Sort the entries of `dir` into the files pegrl writes in a `kind` folder (its
/// sub-folder's included) and the rest; pegrl's temporary files are neither.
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
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && temp_file_pid(&name).is_some() {
            continue;
        }
        match kind.sub_folder() {
            Some((sub, sub_kind)) if name == sub && path.is_dir() => {
                classify(&path, sub_kind, owned, foreign)?;
                continue;
            }
            _ => {}
        }
        if is_file && kind.files().contains(&name.as_str()) {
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

    #[test]
    fn a_manifest_round_trips_and_names_a_changed_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(files::EPISODES), b"episode\n1\n2\n").unwrap();
        std::fs::write(dir.path().join(files::CONFIG), b"x").unwrap();
        let written = write(dir.path(), FolderKind::Run, Some("ab".into())).unwrap();
        assert_eq!(written.files.len(), 2);
        assert_eq!(read(dir.path()).unwrap(), Done::Manifest(Box::new(written.clone())));
        assert_eq!(damage(dir.path()), None);
        std::fs::write(dir.path().join(files::EPISODES), b"episode\n1\n").unwrap();
        let why = damage(dir.path()).unwrap();
        assert!(why.contains("episodes.csv") && why.contains("bytes"), "{why}");
        std::fs::write(dir.path().join(files::EPISODES), b"episode\n1\n3\n").unwrap();
        assert!(damage(dir.path()).unwrap().contains("SHA-256"));
        std::fs::write(dir.path().join(files::EPISODES), b"episode\n1\n2\n").unwrap();
        std::fs::write(dir.path().join(files::STEPS), b"late").unwrap();
        assert!(damage(dir.path()).unwrap().contains("steps.csv: not in the manifest"));
    }

    #[test]
    fn claim_refuses_foreign_files_and_replaces_only_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("r");
        claim(&run, FolderKind::Run, false, None).unwrap();
        std::fs::write(run.join(files::EPISODES), b"e").unwrap();
        std::fs::create_dir(run.join(files::EVAL_DIR)).unwrap();
        std::fs::write(run.join(files::EVAL_DIR).join(files::STEPS), b"s").unwrap();
        let e = claim(&run, FolderKind::Run, false, None).unwrap_err().to_string();
        assert!(e.contains("--force") && e.contains("unfinished"), "{e}");
        std::fs::write(run.join("notes.txt"), b"mine").unwrap();
        let e = claim(&run, FolderKind::Run, true, None).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        assert!(run.join(files::EPISODES).exists());
        std::fs::remove_file(run.join("notes.txt")).unwrap();
        claim(&run, FolderKind::Run, true, None).unwrap();
        assert_eq!(std::fs::read_dir(&run).unwrap().count(), 0, "eval/ removed too");
    }
}
