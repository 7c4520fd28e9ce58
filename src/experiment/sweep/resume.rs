//! What a sweep folder already holds: finished, resumable (its partial record of finished
//! constants), or another configuration's, with why.

use super::finished::read_finished;
use super::table::{SweepRow, cells, grid_of};
use crate::config::ExperimentConfig;
use crate::error::Error;
use crate::error::Result;
use crate::store::layout::CONFIG;
use crate::store::layout::DONE;
use crate::store::layout::FolderKind;
use crate::store::layout::SWEEP_CSV;
use crate::store::layout::SWEEP_PARTIAL;
use crate::store::layout::SWEEP_PARTIAL_DEPENDS;
use crate::store::manifest;
use crate::store::manifest::Depends;
use crate::store::record::Table;
use std::path::Path;

/// What a sweep folder holds, before a sweep of a configuration and its constants is
/// written there ([`found`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Found {
    /// No file pegrl writes in a sweep folder.
    Nothing,
    /// The finished sweep of the same configuration and constants, intact, written under
    /// this machine's [`Depends`], with its held-out scores: its rows.
    Same(Vec<SweepRow>),
    /// An interrupted sweep of the same configuration: the rows of the constants it
    /// finished (`sweep.partial.csv`, or a whole `sweep.csv` not yet sealed by `DONE`), each
    /// one of the constants asked for, each once.
    Resumable(Vec<SweepRow>),
    /// Anything else pegrl writes there: what it is, and how it differs.
    Other(String),
}

/// What `dir` holds, against the sweep of `cfg` over the constants `cells`.
pub(super) fn found(dir: &Path, cfg: &ExperimentConfig, cells: &[[f64; 3]]) -> Found {
    let owned = std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| FolderKind::Sweep.owns(&e.file_name().to_string_lossy()))
    });
    if !owned {
        return Found::Nothing;
    }
    if dir.join(DONE).exists() {
        return match finished(dir, cfg, cells) {
            Ok(rows) => Found::Same(rows),
            Err(why) => Found::Other(format!("a finished constant-stiffness sweep {why}")),
        };
    }
    match unfinished(dir, cfg, cells) {
        Ok(rows) => Found::Resumable(rows),
        Err(why) => Found::Other(format!(
            "an unfinished constant-stiffness sweep (no DONE) that cannot be resumed: {why}"
        )),
    }
}

/// The rows of the finished sweep in `dir` if it is the sweep of `cfg` over `cells`; else
/// how it differs, as the end of "a finished sweep …".
pub(super) fn finished(
    dir: &Path,
    cfg: &ExperimentConfig,
    cells: &[[f64; 3]],
) -> std::result::Result<Vec<SweepRow>, String> {
    let sweep = match read_finished(dir) {
        Ok(Some(sweep)) => sweep,
        Ok(None) => return Err("whose DONE went missing while it was read".into()),
        Err(e) => return Err(format!("that is refused: {e}")),
    };
    if sweep.manifest.depends != Depends::current() {
        return Err(format!(
            "written under another dependency set ({:?}; this machine: {:?})",
            sweep.manifest.depends,
            Depends::current()
        ));
    }
    if sweep.config != *cfg {
        return Err(format!(
            "of another configuration: {}",
            config_differences(&sweep.config, cfg)
        ));
    }
    let there: Vec<[f64; 3]> = sweep.rows.iter().map(SweepRow::stiffness).collect();
    if there != cells {
        return Err(format!(
            "of another grid: {} there, {} now",
            grid_text(&grid_of(&sweep.rows)),
            grid_text(&grid_of_cells(cells))
        ));
    }
    Ok(sweep.rows)
}

/// The rows finished by the interrupted sweep in `dir` if it is one of `cfg` over (a part
/// of) `cells`; else why it cannot be resumed. The rows (of `sweep.partial.csv`, or of a
/// `sweep.csv` written whole but not yet sealed by `DONE`) are resumed only when
/// `sweep.partial.toml` vouches for each ([`row_digest`]), as a manifest vouches for a
/// finished folder's files: a row edited after it was written is refused, naming it. A
/// `sweep.csv` with no record left (a sweep killed between removing the record and writing
/// `DONE`) has no row that can be checked: if its constants are those asked for, none is
/// resumed (they run again), else it is refused as any other sweep.
fn unfinished(
    dir: &Path,
    cfg: &ExperimentConfig,
    cells: &[[f64; 3]],
) -> std::result::Result<Vec<SweepRow>, String> {
    same_config(dir, cfg)?;
    let Some(path) =
        [SWEEP_PARTIAL, SWEEP_CSV].into_iter().map(|name| dir.join(name)).find(|p| p.is_file())
    else {
        return Ok(Vec::new());
    };
    let record = match read_partial_record(dir) {
        Err(_) if !path.ends_with(SWEEP_PARTIAL) => None,
        record => Some(record?),
    };
    let rows = SweepRow::read(&path).map_err(|e| e.to_string())?;
    let vouched = |row: &SweepRow, record: &PartialRecord| {
        row_digest(row).is_ok_and(|digest| record.rows.contains(&digest))
    };
    if let Some(record) = &record
        && let Some(row) = rows.iter().find(|row| !vouched(row, record))
    {
        return Err(format!(
            "the row of the constant {:?} in {} is not one this sweep wrote ({} records no \
             such row): it was edited after it was written",
            row.stiffness(),
            path.display(),
            SWEEP_PARTIAL_DEPENDS
        ));
    }
    let mut seen = Vec::new();
    for row in &rows {
        let k = row.stiffness();
        if !cells.contains(&k) {
            return Err(format!(
                "it finished the constant {k:?}, outside the grid {} asked for now",
                grid_text(&grid_of_cells(cells))
            ));
        }
        if seen.contains(&k) {
            return Err(format!("it lists the constant {k:?} twice"));
        }
        seen.push(k);
    }
    Ok(if record.is_some() { rows } else { Vec::new() })
}

/// What [`SWEEP_PARTIAL_DEPENDS`] records: the rows' build and machine, and the SHA-256 of
/// every row written to [`SWEEP_PARTIAL`] ([`row_digest`]), in the order they finished.
#[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PartialRecord {
    pub(super) pegrl: String,
    #[serde(default)]
    rows: Vec<String>,
    depends: Depends,
}

impl PartialRecord {
    /// The record of `rows`, computed now by this build on this machine.
    pub(super) fn of(rows: Vec<String>) -> Self {
        PartialRecord {
            pegrl: env!("CARGO_PKG_VERSION").to_string(),
            rows,
            depends: Depends::current(),
        }
    }

    pub(super) fn text(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::format(SWEEP_PARTIAL_DEPENDS, e.to_string()))
    }
}

/// SHA-256 of `row` as a sweep CSV holds it (header and line): what
/// [`SWEEP_PARTIAL_DEPENDS`] records of each row it vouches for.
pub(super) fn row_digest(row: &SweepRow) -> Result<String> {
    SweepRow::csv(std::slice::from_ref(row), Path::new(SWEEP_PARTIAL))
        .map(|b| manifest::sha256_hex(&b))
}

/// The text of [`SWEEP_PARTIAL_DEPENDS`] this build writes on this machine for the finished
/// rows `rows`: what a partial sweep's rows must have been computed under, and each row as
/// it was written, to be resumed.
pub fn partial_record_text(rows: &[SweepRow]) -> Result<String> {
    PartialRecord::of(rows.iter().map(row_digest).collect::<Result<_>>()?).text()
}

/// The record of the partial rows of `dir` when they were computed by this build on a
/// machine of this dependency set; else why they cannot be resumed.
fn read_partial_record(dir: &Path) -> std::result::Result<PartialRecord, String> {
    let path = dir.join(SWEEP_PARTIAL_DEPENDS);
    let there: PartialRecord = std::fs::read_to_string(&path)
        .map_err(|e| format!("{SWEEP_PARTIAL_DEPENDS}, which says what its rows ran on: {e}"))
        .and_then(|t| {
            toml::from_str(&t).map_err(|e| format!("{SWEEP_PARTIAL_DEPENDS}: {}", e.message()))
        })?;
    let now = PartialRecord::of(Vec::new());
    if (&there.pegrl, &there.depends) == (&now.pegrl, &now.depends) {
        return Ok(there);
    }
    Err(format!(
        "its rows ran under pegrl {} on {}; this is pegrl {} on {}",
        there.pegrl, there.depends, now.pegrl, now.depends
    ))
}

/// `Ok` when `dir`'s `config.toml` is `cfg`; else what differs ("another configuration:
/// run.episodes = 5 there, 30 now").
fn same_config(dir: &Path, cfg: &ExperimentConfig) -> std::result::Result<(), String> {
    let path = dir.join(CONFIG);
    let there =
        ExperimentConfig::load(&path).map_err(|e| format!("an unreadable {CONFIG}: {e}"))?;
    if there == *cfg {
        return Ok(());
    }
    Err(format!("another configuration: {}", config_differences(&there, cfg)))
}

/// The settings in which `there` and `now` differ ([`ExperimentConfig::differing`]),
/// `a.b = x there, y now`, the first few.
fn config_differences(there: &ExperimentConfig, now: &ExperimentConfig) -> String {
    let value = |v: Option<String>| v.unwrap_or_else(|| "(none)".to_string());
    let differing: Vec<String> = there
        .differing(now)
        .into_iter()
        .map(|d| format!("{} = {} there, {} now", d.key, value(d.ours), value(d.theirs)))
        .collect();
    const SHOWN: usize = 4;
    match differing.len() {
        0 => "the same settings, written differently".to_string(),
        n if n <= SHOWN => differing.join(", "),
        n => format!("{}, and {} more settings", differing[..SHOWN].join(", "), n - SHOWN),
    }
}

/// The grid of a list of constants: their distinct K1 values, increasing.
fn grid_of_cells(cells: &[[f64; 3]]) -> Vec<f64> {
    let mut grid: Vec<f64> = cells.iter().map(|k| k[0]).collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
}

/// A grid as `--grid` takes it: `0.1,1,4`.
fn grid_text(grid: &[f64]) -> String {
    grid.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(",")
}

/// Whether `dir` holds the finished sweep of `cfg` over `grid`: intact, written under this
/// machine's [`Depends`], of the same configuration and grid, with its held-out scores.
pub fn sweep_finished(dir: &Path, cfg: &ExperimentConfig, grid: &[f64]) -> bool {
    matches!(found(dir, cfg, &cells(grid)), Found::Same(_))
}

/// How many of the constants of the sweep of `cfg` over `grid` in `dir` [`super::run_sweep`] (with
/// `replace`) will not run again: those an interrupted sweep of the same configuration
/// finished, all of them for this finished sweep unless `replace`, else none.
pub fn finished_cells(dir: &Path, cfg: &ExperimentConfig, grid: &[f64], replace: bool) -> usize {
    match found(dir, cfg, &cells(grid)) {
        Found::Same(rows) if !replace => rows.len(),
        Found::Resumable(rows) => rows.len(),
        Found::Nothing | Found::Same(_) | Found::Other(_) => 0,
    }
}

/// How many of the constants `cells` (a shard's part) an interrupted part of the sweep of
/// `cfg` in `dir` finished.
pub(crate) fn finished_of(dir: &Path, cfg: &ExperimentConfig, cells: &[[f64; 3]]) -> usize {
    match found(dir, cfg, cells) {
        Found::Resumable(rows) => rows.len(),
        Found::Nothing | Found::Same(_) | Found::Other(_) => 0,
    }
}
