//! The shards' parts of a sweep: each shard runs its slice of the cells into a folder of
//! its own, and the whole sweep is assembled from them.

use super::resume::{Found, found};
use super::run::{in_place_lock, refuse_foreign, resume_cells, write_folder};
use super::table::{SweepRow, cells};
use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::experiment::shard::Shard;
use crate::store::claim::claim_beside;
use crate::store::layout::CONFIG;
use crate::store::layout::FolderKind;
use crate::store::layout::SWEEP_CSV;
use crate::store::manifest;
use crate::store::manifest::Trust;
use crate::store::record::Table;
use std::path::Path;
use std::path::PathBuf;

/// The constants of the sweep over `grid` that `shard` runs: those at positions p of
/// [`cells`] with p mod N = I − 1, as for the jobs.
pub fn part_cells(grid: &[f64], shard: Shard) -> Vec<[f64; 3]> {
    let cells = cells(grid);
    cells.into_iter().enumerate().filter(|(p, _)| shard.contains(*p)).map(|(_, k)| k).collect()
}

/// The folder of `shard`'s part of the sweep inside the reproduction folder `out`.
pub fn part_dir(out: &Path, shard: Shard) -> PathBuf {
    crate::store::layout::sweep_part_dir(out, shard.index, shard.count)
}

/// The rows of the part of the sweep in `dir` if it is finished with its manifest intact
/// (a part is pegrl's own, so an empty `DONE` is not enough), of `cfg` and of exactly the
/// constants `cells`.
pub fn read_part(dir: &Path, cfg: &ExperimentConfig, cells: &[[f64; 3]]) -> Option<Vec<SweepRow>> {
    if !matches!(manifest::trust(dir), Trust::Intact(_)) {
        return None;
    }
    if ExperimentConfig::load(&dir.join(CONFIG)).ok()? != *cfg {
        return None;
    }
    let rows = SweepRow::read(&dir.join(SWEEP_CSV)).ok()?;
    let same =
        rows.len() == cells.len() && rows.iter().zip(cells).all(|(r, k)| r.stiffness() == *k);
    same.then_some(rows)
}

/// Run `shard`'s part of the sweep of `cfg` over `grid` into its folder of the reproduction
/// folder `out`: `config.toml`, `sweep.csv` with its rows only, the `DONE` manifest.
pub fn run_part(
    out: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<()> {
    let dir = part_dir(out, shard);
    let cells = part_cells(grid, shard);
    let lock = in_place_lock(&dir)?;
    // A reproduction owns its parts' folders: what is not an interrupted part of the same
    // configuration is replaced.
    let done = match found(&dir, cfg, &cells) {
        Found::Resumable(rows) => {
            refuse_foreign(&dir)?;
            rows
        }
        _ => {
            drop(lock);
            let claimed = claim_beside(&dir, FolderKind::Sweep, true, None)?;
            let rows = resume_cells(claimed.dir(), cfg, &cells, Vec::new(), progress)?;
            write_folder(claimed.dir(), cfg, &rows, false)?;
            return claimed.commit();
        }
    };
    let rows = resume_cells(&dir, cfg, &cells, done, progress)?;
    write_folder(&dir, cfg, &rows, false)?;
    drop(lock);
    Ok(())
}

/// Write the whole sweep of `cfg` into `dir` from the rows of its parts, put back in the
/// order of the whole grid `grid`: the same bytes as an unsharded sweep.
pub fn assemble(
    dir: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    mut rows: Vec<SweepRow>,
) -> Result<()> {
    let order = cells(grid);
    rows.sort_by_key(|r| order.iter().position(|k| *k == r.stiffness()));
    let claimed = claim_beside(dir, FolderKind::Sweep, true, None)?;
    write_folder(claimed.dir(), cfg, &rows, true)?;
    claimed.commit()
}
