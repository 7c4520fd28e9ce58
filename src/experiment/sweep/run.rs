//! Running the sweep: the constants' configurations, their episodes in parallel, the held-out
//! scores, and the folder written, resumed or refused.

use super::choice::{best, best_uniform};
use super::figure::heat_map;
use super::resume::{Found, PartialRecord, found, row_digest};
use super::table::{SweepRow, cells};
use crate::config::EVAL_EPISODES;
use crate::config::EVAL_SEED;
use crate::config::ExperimentConfig;
use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::draw::heat_map_figure;
use crate::error::Error;
use crate::error::Result;
use crate::experiment::run::run;
use crate::io::write_atomic;
use crate::store::claim::claim_beside;
use crate::store::layout::CONFIG;
use crate::store::layout::FolderKind;
use crate::store::layout::HELD_OUT_CSV;
use crate::store::layout::SWEEP_CSV;
use crate::store::layout::SWEEP_FIGURE;
use crate::store::layout::SWEEP_PARTIAL;
use crate::store::layout::SWEEP_PARTIAL_DEPENDS;
use crate::store::manifest;
use crate::store::record::Table;
use rayon::prelude::*;
use std::path::Path;

/// Check a stiffness grid: non-empty, finite, strictly increasing, inside the config's
/// `continuous.stiffness_range`. `argument` names the grid in the error
/// ([`Error::Argument`]).
pub fn validate_grid(grid: &[f64], base: &ExperimentConfig, argument: &'static str) -> Result<()> {
    let [lo, hi] = base.continuous.stiffness_range;
    if grid.is_empty() {
        return Err(Error::argument(argument, "the grid is empty; give stiffnesses like 0.1,1,4"));
    }
    if let Some(k) = grid.iter().find(|k| !(k.is_finite() && lo <= **k && **k <= hi)) {
        return Err(Error::argument(
            argument,
            format!("{k} is outside continuous.stiffness_range [{lo}, {hi}]"),
        ));
    }
    if grid.windows(2).any(|w| w[0] >= w[1]) {
        return Err(Error::argument(
            argument,
            format!("the grid must be strictly increasing, got {grid:?}"),
        ));
    }
    Ok(())
}

/// The configuration a sweep runs under: the `constant` experiment's defaults with the
/// overlay at `overlay` laid over them, `episodes` episodes per constant and seed `seed`,
/// validated (errors name the overlay). `pegrl sweep` and `pegrl reproduce` both build it.
pub fn base_config(overlay: Option<&Path>, episodes: usize, seed: u64) -> Result<ExperimentConfig> {
    let base = overlay::resolve(Some(ExperimentKind::Constant), overlay)?;
    let cfg = constant_config(&base, base.constant.stiffness, episodes, seed);
    let file = overlay.map_or("<defaults>".to_string(), |p| p.display().to_string());
    cfg.validate(&file)?;
    Ok(cfg)
}

/// Run every (K1, K2, K3) of `grid`³ under `base` (a [`base_config`]: its task, physics,
/// reward, `run.episodes` per constant and `run.seed`), in parallel. `progress` is called
/// once per finished constant. Rows come in grid order, K1 slowest.
pub fn sweep(
    base: &ExperimentConfig,
    grid: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepRow>> {
    validate_grid(grid, base, "grid")?;
    sweep_cells(base, &cells(grid), &|_| {
        progress();
        Ok(())
    })
}

/// The rows of the constants `cells` of the sweep of `base` (in parallel, in that order):
/// what [`sweep`] runs for the whole grid, and a shard of a reproduction for its part.
/// `finished` is called with each row as its constant finishes; its error stops the sweep.
pub(crate) fn sweep_cells(
    base: &ExperimentConfig,
    cells: &[[f64; 3]],
    finished: &(dyn Fn(&SweepRow) -> Result<()> + Sync),
) -> Result<Vec<SweepRow>> {
    let (episodes, seed) = (base.run.episodes, base.run.seed);
    cells
        .par_iter()
        .map(|&k| {
            let config = constant_config(base, k, episodes, seed);
            config.validate("<sweep>")?;
            let result = run(&config, &mut |_, _| {})?;
            let row = SweepRow::from_episodes(k, &result.episodes);
            finished(&row)?;
            Ok(row)
        })
        .collect()
}

/// The `constant` experiment at stiffness `k` with `base`'s physics, `episodes` episodes and
/// seed `seed`: what one sweep cell runs.
pub fn constant_config(
    base: &ExperimentConfig,
    k: [f64; 3],
    episodes: usize,
    seed: u64,
) -> ExperimentConfig {
    let mut config = base.clone();
    config.run.experiment = ExperimentKind::Constant;
    config.run.episodes = episodes;
    config.run.seed = seed;
    config.constant.stiffness = k;
    config
}

/// The best constant of the grid and the best single stiffness of the sweep `rows` of
/// `base` (chosen on the sweep's own starts), each scored on the held-out evaluation starts:
/// [`EVAL_EPISODES`] episodes of seed [`EVAL_SEED`], with `base`'s task and physics. In
/// that order; the same constant twice when the best of the grid is uniform.
pub fn held_out(base: &ExperimentConfig, rows: &[SweepRow]) -> Result<Vec<SweepRow>> {
    let chosen = [best(rows), best_uniform(rows)];
    let [Some(best), Some(uniform)] = chosen else {
        return Err(Error::Other(
            "the sweep has no uniform constant to choose from: its grid is empty".into(),
        ));
    };
    let on_eval_starts = constant_config(base, base.constant.stiffness, EVAL_EPISODES, EVAL_SEED);
    sweep_cells(&on_eval_starts, &[best.stiffness(), uniform.stiffness()], &|_| Ok(()))
}

/// What [`run_sweep`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRun {
    /// The rows, in grid order.
    pub rows: Vec<SweepRow>,
    /// Constants found finished in the folder and not run again (all of them when the
    /// folder held this finished sweep).
    pub resumed: usize,
    /// Whether the folder already held this finished sweep (nothing was written).
    pub already_finished: bool,
}

/// Run the sweep of `cfg` over `grid` into `dir`: `config.toml`, each constant's row into
/// `sweep.partial.csv` as it finishes, then `sweep.csv`, the heat map, the held-out scores
/// and the `DONE` manifest. What `dir` holds first:
/// - files pegrl does not write in a sweep folder: refused, named
///   ([`crate::store::claim::claim_beside`]);
/// - an interrupted sweep of the same configuration: resumed, running only the constants
///   it did not finish (the same bytes as a sweep run at once);
/// - this finished sweep: kept, nothing run, unless `replace`;
/// - any other sweep (another grid, episode count, seed or setting, a damaged one, or one
///   of another dependency set): refused, naming the folder and what differs, unless
///   `replace`, which builds the new sweep beside it and swaps it in when whole (then
///   removing the files pegrl wrote in the old one).
///
/// `progress` is called once per constant run.
pub fn run_sweep(
    dir: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    replace: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepRun> {
    validate_grid(grid, cfg, "grid")?;
    let cells = cells(grid);
    // Locked before it is read: what is found is what is resumed, and a second sweep into
    // the folder meanwhile is refused at once.
    let lock = in_place_lock(dir)?;
    let done = match found(dir, cfg, &cells) {
        Found::Same(rows) if !replace => {
            return Ok(SweepRun { resumed: rows.len(), rows, already_finished: true });
        }
        Found::Resumable(rows) => {
            refuse_foreign(dir)?;
            rows
        }
        Found::Other(why) if !replace => {
            return Err(Error::refused(
                format!("{} holds {why}", dir.display()),
                Some(crate::error::Remedy::Replace),
            ));
        }
        Found::Nothing | Found::Same(_) | Found::Other(_) => {
            // A sweep it replaces stays whole until the new one is (claim_beside, which
            // locks the folder again); an empty folder is written in place, so an
            // interruption there resumes.
            drop(lock);
            let claimed = claim_beside(dir, FolderKind::Sweep, replace, None)?;
            let rows = resume_cells(claimed.dir(), cfg, &cells, Vec::new(), progress)?;
            write_folder(claimed.dir(), cfg, &rows, true)?;
            claimed.commit()?;
            return Ok(SweepRun { rows, resumed: 0, already_finished: false });
        }
    };
    let resumed = done.len();
    let rows = resume_cells(dir, cfg, &cells, done, progress)?;
    write_folder(dir, cfg, &rows, true)?;
    drop(lock);
    Ok(SweepRun { rows, resumed, already_finished: false })
}

/// The lock of the sweep folder `dir` for a sweep that may resume in place, after the
/// staging folders and temporary files killed commands left beside and in it are removed
/// (as every claim removes them); `None` when `dir` does not exist yet (a claim makes it).
pub(super) fn in_place_lock(dir: &Path) -> Result<Option<crate::io::FolderLock>> {
    crate::store::claim::remove_stale_beside(dir);
    if !dir.is_dir() {
        return Ok(None);
    }
    crate::store::claim::lock(dir).map(Some)
}

/// Refuse `dir` when it holds anything pegrl does not write in a sweep folder
/// ([`crate::store::claim::refuse_foreign`]), without removing pegrl's own files (an
/// interrupted sweep's rows are resumed from).
pub(super) fn refuse_foreign(dir: &Path) -> Result<()> {
    crate::store::claim::refuse_foreign(dir, FolderKind::Sweep)
}

/// The rows of the constants `cells` of the sweep of `cfg` in `dir`, in that order: `done`
/// (rows of some of them, already finished) and the others run now, in parallel, each
/// row written to `sweep.partial.csv` (with all finished before it) as it finishes, so
/// that an interruption loses only the constants running then.
pub(super) fn resume_cells(
    dir: &Path,
    cfg: &ExperimentConfig,
    cells: &[[f64; 3]],
    done: Vec<SweepRow>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepRow>> {
    // The configuration first: a partial file is resumed only under the configuration
    // written beside it.
    write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    let record = dir.join(SWEEP_PARTIAL_DEPENDS);
    let digests = done.iter().map(row_digest).collect::<Result<Vec<_>>>()?;
    write_atomic(&record, PartialRecord::of(digests.clone()).text()?.as_bytes())?;
    let partial = dir.join(SWEEP_PARTIAL);
    SweepRow::write(&done, &partial)?;
    let todo: Vec<[f64; 3]> =
        cells.iter().filter(|k| !done.iter().any(|r| r.stiffness() == **k)).copied().collect();
    let finished = std::sync::Mutex::new((done, digests));
    sweep_cells(cfg, &todo, &|row| {
        let mut guard = finished.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let (rows, digests) = &mut *guard;
        rows.push(row.clone());
        digests.push(row_digest(row)?);
        // The record first: killed between the two, it vouches for a row the file lacks,
        // which then simply runs again.
        write_atomic(&record, PartialRecord::of(digests.clone()).text()?.as_bytes())?;
        SweepRow::write(rows, &partial)?;
        // Held with the rows locked: no other worker writes a row while a test kills it.
        crate::io::hold_point("sweep-row");
        drop(guard);
        progress();
        Ok(())
    })?;
    let (mut rows, _) = finished.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
    rows.sort_by_key(|r| cells.iter().position(|k| *k == r.stiffness()));
    Ok(rows)
}

/// Write a sweep folder whose constants are all finished: `config.toml`, `sweep.csv` (with
/// the heat map and the held-out scores of its best constants when `whole`: a shard's part
/// has neither), then `DONE`. `sweep.partial.csv` and its record are removed last, just
/// before `DONE` lists the folder's files: until then an interruption resumes from rows
/// the record vouches for.
pub(super) fn write_folder(
    dir: &Path,
    cfg: &ExperimentConfig,
    rows: &[SweepRow],
    whole: bool,
) -> Result<()> {
    write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    let csv_path = dir.join(SWEEP_CSV);
    SweepRow::write(rows, &csv_path)?;
    if whole {
        heat_map_figure(&heat_map(rows), &dir.join(SWEEP_FIGURE))?;
        let held = held_out(cfg, rows)?;
        let path = dir.join(HELD_OUT_CSV);
        SweepRow::write(&held, &path)?;
    }
    for name in [SWEEP_PARTIAL, SWEEP_PARTIAL_DEPENDS] {
        let partial = dir.join(name);
        if partial.exists() {
            std::fs::remove_file(&partial).map_err(|e| Error::io(&partial, e))?;
        }
    }
    manifest::write(dir, FolderKind::Sweep, None)?;
    Ok(())
}
