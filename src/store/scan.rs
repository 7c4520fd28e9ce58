//! The one walk over the run folders of a reproduction folder, `DIR/<experiment>/seed-<k>/`,
//! and the one rule of which finished ones are read: a folder whose manifest fails
//! ([`Trust::Damaged`], an empty `DONE` among them) is refused, wherever it is read. Table
//! 3, `check`, the figures, the robustness evaluations and the checker of a reproduction's
//! state ([`crate::experiment::reproduce::state`]) all find their runs here.

use crate::config::kind::ExperimentKind;
use crate::config::{EVAL_EPISODES, ExperimentConfig, eval_config};
use crate::error::{Error, Result};
use crate::store::layout::{CONFIG, EPISODES, EVAL_DIR, METHOD_FILE, seed_of_folder};
use crate::store::manifest::{Trust, trust};
use crate::store::record::{EpisodeRecord, read_episodes};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One `seed-<k>` folder of an experiment, finished or not, with what its `DONE` says.
#[derive(Debug, Clone)]
pub struct SeedFolder {
    /// The experiment whose folder holds it.
    pub kind: ExperimentKind,
    /// The seed its name gives.
    pub seed: u64,
    /// The folder.
    pub path: PathBuf,
    /// Its `DONE`, by the trust rule.
    pub trust: Trust,
}

/// Every `seed-<k>` folder of every experiment under `dir`, experiments in the order of
/// [`ExperimentKind::ALL`], seeds ascending ([`kind_folders`]).
pub fn seed_folders(dir: &Path) -> Result<Vec<SeedFolder>> {
    let mut all = Vec::new();
    for kind in ExperimentKind::ALL {
        all.extend(kind_folders(dir, kind)?);
    }
    Ok(all)
}

/// Every `seed-<k>` folder of `kind` under `dir`, seeds ascending; other names are not run
/// folders, and no folder `dir/<kind>` gives none.
pub fn kind_folders(dir: &Path, kind: ExperimentKind) -> Result<Vec<SeedFolder>> {
    let kind_dir = dir.join(kind.name());
    let Ok(entries) = std::fs::read_dir(&kind_dir) else { return Ok(Vec::new()) };
    let mut found = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&kind_dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(seed) = seed_of_folder(&name)
            && entry.path().is_dir()
        {
            found.push((seed, entry.path()));
        }
    }
    found.sort();
    Ok(found
        .into_iter()
        .map(|(seed, path)| SeedFolder { kind, seed, trust: trust(&path), path })
        .collect())
}

/// The refusal of the finished folder `path`, whose manifest fails for `why`.
pub fn damaged(path: &Path, why: &str) -> Error {
    Error::refused(
        format!(
            "{} fails its manifest ({why}): its files are not the ones pegrl wrote, so nothing \
             is read from them; run the reproduction again to replace it",
            path.display()
        ),
        None,
    )
}

/// The finished run folders of `kind` under `dir` (`DONE` present), by seed. A finished
/// folder that the trust rule refuses is an error naming it.
pub fn finished_runs(dir: &Path, kind: ExperimentKind) -> Result<Vec<(u64, PathBuf)>> {
    let mut runs = Vec::new();
    for f in kind_folders(dir, kind)? {
        if let Some(why) = f.trust.damage() {
            return Err(damaged(&f.path, why));
        }
        if f.trust.is_finished() {
            runs.push((f.seed, f.path));
        }
    }
    Ok(runs)
}

/// One finished run folder, read back.
#[derive(Debug, Clone)]
pub struct RunFolder {
    /// The seed, from the folder name `seed-<k>` (checked against `config.toml`).
    pub seed: u64,
    /// The folder.
    pub path: PathBuf,
    /// Its resolved configuration.
    pub config: ExperimentConfig,
    /// Its episodes, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// The episodes of its saved policy's default evaluation (`eval/`), as
    /// [`evaluation_of`] reads them.
    pub evaluation: Option<Vec<EpisodeRecord>>,
    /// The method's name for Table 3 from the folder's `method.toml` (`label = "…"`), which
    /// runs written by other tools carry (e.g. `pegrl.RunRecorder` for Stable-Baselines3).
    pub label: Option<String>,
}

#[derive(serde::Deserialize)]
struct MethodFile {
    label: String,
    #[serde(default)]
    #[allow(dead_code)]
    producer: Option<String>,
}

/// The label of `dir/method.toml`, if the file exists.
fn method_label(dir: &Path) -> Result<Option<String>> {
    let path = dir.join(METHOD_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let file: MethodFile = toml::from_str(&text)
        .map_err(|e| Error::format(&path, format!("expected `label = \"…\"`: {}", e.message())))?;
    let label = file.label.trim();
    if label.is_empty() || label.contains(['|', '\n', '\r']) {
        return Err(Error::format(
            &path,
            "field `label`: must be a non-empty line without `|` (it names a Markdown table row)",
        ));
    }
    Ok(Some(label.to_string()))
}

/// Read the finished run folder `path` of `kind` and `seed` back.
fn read_run(path: PathBuf, kind: ExperimentKind, seed: u64) -> Result<RunFolder> {
    let config = ExperimentConfig::load(&path.join(CONFIG))?;
    if config.run.experiment != kind || config.run.seed != seed {
        return Err(Error::format(
            path.join(CONFIG),
            format!(
                "holds experiment `{}` seed {}, but its folder says `{kind}` seed {seed}",
                config.run.experiment, config.run.seed
            ),
        ));
    }
    let episodes = read_episodes(&path.join(EPISODES))?;
    let evaluation = evaluation_of(&path.join(EVAL_DIR), &config);
    let label = method_label(&path)?;
    Ok(RunFolder { seed, path, config, episodes, evaluation, label })
}

/// Every finished run folder under `dir`, per experiment, by seed ([`finished_runs`]).
/// Unfinished folders are left out, and experiments without a finished run have no entry.
/// A folder whose `config.toml` names another experiment or seed than its place is an
/// error, and so are runs of one experiment that differ in anything but the seed, or that
/// name different methods, since one row of Table 3 must not mix configurations.
pub fn read_runs(dir: &Path) -> Result<BTreeMap<ExperimentKind, Vec<RunFolder>>> {
    if !dir.is_dir() {
        return Err(Error::io(
            dir,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such reproduction folder"),
        ));
    }
    let mut all = BTreeMap::new();
    for kind in ExperimentKind::ALL {
        let runs = finished_runs(dir, kind)?
            .into_iter()
            .map(|(seed, path)| read_run(path, kind, seed))
            .collect::<Result<Vec<_>>>()?;
        check_one_configuration(&runs)?;
        if !runs.is_empty() {
            all.insert(kind, runs);
        }
    }
    Ok(all)
}

/// Refuse runs of one experiment that differ in more than the seed, or in their method.
fn check_one_configuration(runs: &[RunFolder]) -> Result<()> {
    let Some(first) = runs.first() else { return Ok(()) };
    for r in &runs[1..] {
        let mut same_seed = r.config.clone();
        same_seed.run.seed = first.config.run.seed;
        if r.label != first.label {
            return Err(Error::Other(format!(
                "{} and {} name different methods ({METHOD_FILE}): a row of Table 3 is one \
                 method",
                first.path.display(),
                r.path.display()
            )));
        }
        if same_seed != first.config {
            return Err(Error::Other(format!(
                "{} and {} differ in more than the seed: a row of Table 3 must not mix \
                 configurations (remove one, or use another folder)",
                first.path.display(),
                r.path.display()
            )));
        }
    }
    Ok(())
}

/// The episodes of the evaluation folder `dir` if it is the default evaluation of the run
/// configured by `run`: finished and trusted, under [`eval_config`] of the run (its task,
/// [`EVAL_EPISODES`] episodes, the evaluation seed) and holding that many episodes.
/// Anything else is not this run's evaluation and gives `None`: an unfinished or damaged
/// one, one that another evaluation wrote over with another seed, start distribution or
/// episode count, or unreadable files. A reproduction evaluates such a run again.
pub fn evaluation_of(dir: &Path, run: &ExperimentConfig) -> Option<Vec<EpisodeRecord>> {
    if !matches!(trust(dir), Trust::Intact(_)) {
        return None;
    }
    let config = ExperimentConfig::load(&dir.join(CONFIG)).ok()?;
    if config != eval_config(run) {
        return None;
    }
    let episodes = read_episodes(&dir.join(EPISODES)).ok()?;
    (episodes.len() == EVAL_EPISODES).then_some(episodes)
}
