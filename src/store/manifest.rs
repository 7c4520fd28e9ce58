//! The manifest of a finished folder, `DONE`, and the one rule of which finished folders
//! are trusted ([`trust`]).
//!
//! A folder pegrl writes (a run, an evaluation, a sweep, a calibration, a robustness table)
//! is finished when its `DONE` file exists, written last. `DONE` is a TOML manifest
//! ([`Manifest`]): every file pegrl wrote there with its size and SHA-256, the pegrl
//! version, and what the bytes depend on besides the configuration and the seed
//! ([`Depends`]). A finished folder whose files no longer match (a file changed, missing,
//! or added after the folder finished), or whose `DONE` is not a manifest, is damaged:
//! every reader refuses it, and `reproduce` runs its own job again. Every folder pegrl
//! writes carries a manifest, so an empty `DONE` is damage wherever it is: an emptied
//! manifest cannot be told from the empty `DONE` of a pegrl before manifests (or of a
//! `pegrl.RunRecorder` before it wrote them), and trusting one anywhere would let an
//! emptied `DONE` switch every check off. Who may write into a folder is
//! [`crate::store::claim`]'s; docs/run-folders.md describes both.

use crate::error::{Error, Result};
use crate::io::{is_transient, write_atomic};
use crate::store::layout::{DONE, FolderKind};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// The `format` field of every manifest.
pub const FORMAT: &str = "pegrl-manifest";

/// The version of the manifest's layout.
pub const VERSION: u32 = 1;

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
        let path = dir.join(&name);
        if name != DONE && path.is_file() {
            entries.push(file_entry(&path, &name)?);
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
    let text =
        toml::to_string(&manifest).map_err(|e| Error::format(dir.join(DONE), e.to_string()))?;
    let header = match kind {
        FolderKind::Robustness => {
            "# pegrl manifest: the robustness table and its figure are finished, and these are \
             their files (docs/run-folders.md).\n"
        }
        _ => {
            "# pegrl manifest: this folder is finished, and these are its files \
              (docs/run-folders.md).\n"
        }
    };
    write_atomic(&dir.join(DONE), format!("{header}{text}").as_bytes())?;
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
    let path = dir.join(DONE);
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

/// How the files of `dir` differ from `manifest`, one line per file; empty when intact. A
/// file (or folder) the manifest does not list is a difference too, whatever its name:
/// the folder is what pegrl wrote and nothing else. Not counted: `DONE`, the sub-folders
/// of the kind ([`FolderKind::holds_folder`], each with a manifest of its own) and pegrl's
/// own passing entries ([`is_transient`]: a temporary file, a staging folder, which the
/// next command into the folder removes).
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
    let Ok(entries) = std::fs::read_dir(dir) else { return out };
    let mut added: Vec<(String, bool)> = entries
        .flatten()
        .filter_map(|entry| {
            let name = entry.file_name().to_string_lossy().into_owned();
            let folder = entry.file_type().is_ok_and(|t| t.is_dir());
            let listed = name == DONE
                || is_transient(&name)
                || manifest.files.iter().any(|e| e.path == name)
                || (folder && manifest.kind.holds_folder(&name));
            (!listed).then_some((name, folder))
        })
        .collect();
    added.sort();
    for (name, folder) in added {
        out.push(match (folder, manifest.kind.owns(&name)) {
            (false, true) => {
                format!("{name}: not in the manifest (written after the folder finished)")
            }
            (false, false) => format!(
                "{name}: not in the manifest, and pegrl writes no such file there (added after \
                 the folder finished)"
            ),
            (true, _) => format!(
                "{name}/: a folder pegrl does not write there (added after the folder \
                 finished)"
            ),
        });
    }
    out
}

/// The manifest of `dir`, if it has one.
pub fn manifest(dir: &Path) -> Option<Manifest> {
    match read(dir) {
        Ok(Done::Manifest(m)) => Some(*m),
        _ => None,
    }
}

/// What a folder's `DONE` says of it, by the one rule every reader applies.
#[derive(Debug, Clone, PartialEq)]
pub enum Trust {
    /// No `DONE`: not finished (interrupted, still running, or never started).
    Unfinished,
    /// A manifest that its files match.
    Intact(Box<Manifest>),
    /// A `DONE` that is not a manifest (an empty one included), or files that differ from
    /// it (one line per file, joined): refused wherever the folder is read.
    Damaged(String),
}

impl Trust {
    /// Whether the folder has a `DONE`, damaged or not.
    pub fn is_finished(&self) -> bool {
        !matches!(self, Trust::Unfinished)
    }

    /// The manifest, when it holds.
    pub fn manifest(&self) -> Option<&Manifest> {
        match self {
            Trust::Intact(m) => Some(m),
            _ => None,
        }
    }

    /// What is wrong with a damaged folder.
    pub fn damage(&self) -> Option<&str> {
        match self {
            Trust::Damaged(why) => Some(why),
            _ => None,
        }
    }
}

/// What is wrong with a folder whose `DONE` is empty.
pub const EMPTY_DONE: &str = "DONE is empty, so its files cannot be checked: pegrl writes \
    every finished folder with a manifest of its files, and an empty DONE is one emptied, or \
    the DONE of a pegrl before manifests (run the folder again to get one)";

/// The verdict on `dir` ([`Trust`]): the one rule of which finished folders are read.
pub fn trust(dir: &Path) -> Trust {
    match read(dir) {
        Ok(Done::Missing) => Trust::Unfinished,
        Ok(Done::Unrecorded) => Trust::Damaged(EMPTY_DONE.to_string()),
        Ok(Done::Manifest(m)) => {
            let p = problems(dir, &m);
            if p.is_empty() { Trust::Intact(m) } else { Trust::Damaged(p.join("; ")) }
        }
        Err(e) => Trust::Damaged(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::layout::{CONFIG, EPISODES, STEPS};

    #[test]
    fn a_manifest_round_trips_and_names_a_changed_file() {
        let dir = tempfile::tempdir().unwrap();
        let damage = |d: &Path| trust(d).damage().map(str::to_string);
        std::fs::write(dir.path().join(EPISODES), b"episode\n1\n2\n").unwrap();
        std::fs::write(dir.path().join(CONFIG), b"x").unwrap();
        let written = write(dir.path(), FolderKind::Run, Some("ab".into())).unwrap();
        assert_eq!(written.files.len(), 2);
        assert_eq!(read(dir.path()).unwrap(), Done::Manifest(Box::new(written.clone())));
        assert_eq!(trust(dir.path()), Trust::Intact(Box::new(written)));
        std::fs::write(dir.path().join(EPISODES), b"episode\n1\n").unwrap();
        let why = damage(dir.path()).unwrap();
        assert!(why.contains("episodes.csv") && why.contains("bytes"), "{why}");
        std::fs::write(dir.path().join(EPISODES), b"episode\n1\n3\n").unwrap();
        assert!(damage(dir.path()).unwrap().contains("SHA-256"));
        std::fs::write(dir.path().join(EPISODES), b"episode\n1\n2\n").unwrap();
        std::fs::write(dir.path().join(STEPS), b"late").unwrap();
        assert!(damage(dir.path()).unwrap().contains("steps.csv: not in the manifest"));
        std::fs::remove_file(dir.path().join(STEPS)).unwrap();
        // Any file or folder it does not list, whatever its name; not pegrl's temporaries.
        std::fs::write(dir.path().join(".pegrl-tmp-4194305-x-steps.csv"), b"half").unwrap();
        std::fs::create_dir(dir.path().join(crate::store::layout::EVAL_DIR)).unwrap();
        assert_eq!(damage(dir.path()), None);
        std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
        std::fs::create_dir(dir.path().join("extra")).unwrap();
        let why = damage(dir.path()).unwrap();
        assert!(why.contains("notes.txt: not in the manifest, and pegrl writes no"), "{why}");
        assert!(why.contains("extra/: a folder pegrl does not write there"), "{why}");
        std::fs::remove_file(dir.path().join("notes.txt")).unwrap();
        std::fs::remove_dir(dir.path().join("extra")).unwrap();
        std::fs::write(dir.path().join(DONE), b"").unwrap();
        assert_eq!(damage(dir.path()).as_deref(), Some(EMPTY_DONE));
        std::fs::write(dir.path().join(DONE), b"not = [a manifest").unwrap();
        assert!(damage(dir.path()).unwrap().contains("not a pegrl manifest"));
    }

    #[test]
    fn the_robustness_table_is_a_kind_of_its_own() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("robustness.csv"), b"t").unwrap();
        let m = write(dir.path(), FolderKind::Robustness, None).unwrap();
        assert_eq!(m.files.len(), 1);
        let text = std::fs::read_to_string(dir.path().join(DONE)).unwrap();
        assert!(
            text.contains("kind = \"robustness\"")
                && text.starts_with("# pegrl manifest: the robustness table")
        );
    }
}
