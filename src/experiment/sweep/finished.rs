//! A finished sweep folder read back: the one place its manifest is checked and its
//! tables and configuration are read, for every reader of a whole sweep (a resume, Table 3's
//! baseline, the robustness table's constant, a reproduction's state, `pegrl sweep`'s
//! summary).

use super::choice::read_held_out;
use super::table::{SweepRow, read_csv};
use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::store::layout::CONFIG;
use crate::store::layout::HELD_OUT_CSV;
use crate::store::layout::SWEEP_CSV;
use crate::store::manifest;
use crate::store::manifest::Manifest;
use crate::store::manifest::Trust;
use crate::store::scan::damaged;
use std::path::Path;

/// What a finished, intact sweep folder holds.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedSweep {
    /// `sweep.csv`: the full cube of the grid, one row per constant, in grid order.
    pub rows: Vec<SweepRow>,
    /// `held_out.csv`: the best constant and the best single stiffness of `rows`, scored on
    /// the evaluation starts, in that order.
    pub held_out: [SweepRow; 2],
    /// `config.toml`: the configuration every constant ran under.
    pub config: ExperimentConfig,
    /// `DONE`, which its files match.
    pub manifest: Box<Manifest>,
}

/// The sweep in `dir` if it is finished (`DONE` present): `None` without a `DONE`; an error
/// when its files fail the manifest or a table or the configuration is refused. A shard's
/// part is no whole sweep (no held-out scores, a slice of the grid): see
/// [`super::read_part`].
pub fn read_finished(dir: &Path) -> Result<Option<FinishedSweep>> {
    let manifest = match manifest::trust(dir) {
        Trust::Unfinished => return Ok(None),
        Trust::Damaged(why) => return Err(damaged(dir, &why)),
        Trust::Intact(m) => m,
    };
    let rows = read_csv(&dir.join(SWEEP_CSV))?;
    let held_out = read_held_out(&dir.join(HELD_OUT_CSV), &rows)?;
    let config = ExperimentConfig::load(&dir.join(CONFIG))?;
    Ok(Some(FinishedSweep { rows, held_out, config, manifest }))
}
