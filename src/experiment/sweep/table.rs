//! The sweep's table: one row per constant (`sweep.csv`, `held_out.csv`, a shard's part),
//! its checks, and the grid and cells the rows are of.

use crate::env::Outcome;
use crate::error::Error;
use crate::error::Result;
use crate::store::record::EpisodeRecord;
use crate::store::record::Table;
use crate::store::record::require_finite;
use serde::Deserialize;
use serde::Serialize;
use std::path::Path;

/// The columns of `sweep.csv`.
pub const SWEEP_CSV_HEADER: [&str; 11] = [
    "k1",
    "k2",
    "k3",
    "episodes",
    "success_rate",
    "mean_steps",
    "mean_reward",
    "force_limit",
    "bottomed",
    "step_limit",
    "max_force_n",
];

/// One constant of the sweep: its stiffness and how it did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// K1 (x, y), N/mm.
    pub k1: f64,
    /// K2 (z), N/mm.
    pub k2: f64,
    /// K3 (rotation about x and y), N·m/rad.
    pub k3: f64,
    /// Episodes run.
    pub episodes: usize,
    /// Share of successful episodes.
    pub success_rate: f64,
    /// Mean adjustment steps per episode.
    pub mean_steps: f64,
    /// Mean cumulative reward per episode.
    pub mean_reward: f64,
    /// Episodes that ended over the failure force.
    pub force_limit: usize,
    /// Episodes that ended pressed on the floor.
    pub bottomed: usize,
    /// Episodes that ran out of steps.
    pub step_limit: usize,
    /// Mean over episodes of the largest contact force, N.
    pub max_force_n: f64,
}

impl SweepRow {
    /// The row of constant `k` from its episodes.
    pub(crate) fn from_episodes(k: [f64; 3], episodes: &[EpisodeRecord]) -> Self {
        let n = episodes.len().max(1) as f64;
        let count = |o: Outcome| episodes.iter().filter(|e| e.outcome == o).count();
        SweepRow {
            k1: k[0],
            k2: k[1],
            k3: k[2],
            episodes: episodes.len(),
            success_rate: count(Outcome::Success) as f64 / n,
            mean_steps: episodes.iter().map(|e| e.steps as f64).sum::<f64>() / n,
            mean_reward: episodes.iter().map(|e| e.reward).sum::<f64>() / n,
            force_limit: count(Outcome::ForceLimit),
            bottomed: count(Outcome::Bottomed),
            step_limit: count(Outcome::StepLimit),
            max_force_n: episodes.iter().map(|e| e.max_force_n).sum::<f64>() / n,
        }
    }

    /// The stiffness [K1, K2, K3].
    pub fn stiffness(&self) -> [f64; 3] {
        [self.k1, self.k2, self.k3]
    }

    /// Whether this constant sets one stiffness on every axis (SARSA's kind of action).
    pub fn is_uniform(&self) -> bool {
        self.k1 == self.k2 && self.k2 == self.k3
    }
}

/// The stiffness grid of sweep rows: their distinct K1 values, increasing.
pub fn grid_of(rows: &[SweepRow]) -> Vec<f64> {
    let mut grid: Vec<f64> = rows.iter().map(|r| r.k1).collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
}

/// Every constant of the grid A³, K1 outermost, K3 innermost: the order of the rows.
pub fn cells(grid: &[f64]) -> Vec<[f64; 3]> {
    let mut combos = Vec::with_capacity(grid.len().pow(3));
    for &k1 in grid {
        for &k2 in grid {
            for &k3 in grid {
                combos.push([k1, k2, k3]);
            }
        }
    }
    combos
}

/// The rows of a `sweep.csv`, or of a shard's part of one ([`Table::read`]).
impl Table for SweepRow {
    const HEADER: &'static [&'static str] = &SWEEP_CSV_HEADER;
    const ROW: &'static str = "constant";

    /// Every row: finite values, `success_rate` in [0, 1], successes plus the failures
    /// adding up to `episodes`, `mean_steps` ≥ 1, `max_force_n` ≥ 0, one episode count for
    /// every row.
    fn check(rows: &[Self], path: &Path) -> Result<()> {
        for (i, row) in rows.iter().enumerate() {
            check_row(path, i + 1, row, rows[0].episodes)?;
        }
        Ok(())
    }
}

/// The checks of one row (`n`, from 1) of a sweep's table; `episodes` is row 1's count.
fn check_row(path: &Path, n: usize, row: &SweepRow, episodes: usize) -> Result<()> {
    let values = [
        ("k1", row.k1),
        ("k2", row.k2),
        ("k3", row.k3),
        ("success_rate", row.success_rate),
        ("mean_steps", row.mean_steps),
        ("mean_reward", row.mean_reward),
        ("max_force_n", row.max_force_n),
    ];
    require_finite(path, n, &values)?;
    let refused = |message: String| Err(Error::format(path, format!("row {n}: {message}")));
    if row.episodes == 0 {
        return refused("field `episodes` is 0: a constant runs at least one episode".into());
    }
    let outcomes = row.force_limit + row.bottomed + row.step_limit;
    let successes = row.success_rate * row.episodes as f64;
    if !(0.0..=1.0).contains(&row.success_rate)
        || outcomes > row.episodes
        || (successes + outcomes as f64 - row.episodes as f64).abs() > 1e-6 * row.episodes as f64
        || row.mean_steps < 1.0
        || row.max_force_n < 0.0
    {
        return refused(format!(
            "success_rate in [0, 1], and successes plus force_limit, bottomed and step_limit \
             must add up to episodes ({}), mean_steps ≥ 1, max_force_n ≥ 0",
            row.episodes
        ));
    }
    if row.episodes != episodes {
        return refused(format!(
            "{} episodes, row 1 has {episodes}: one sweep, one episode count",
            row.episodes
        ));
    }
    Ok(())
}

/// Read `sweep.csv` (its rows read as a [`Table`]), checking too that the rows form the full cube of
/// their grid, each cell exactly once. Every reader of a whole sweep's `sweep.csv` goes
/// through it.
pub fn read_csv(path: &Path) -> Result<Vec<SweepRow>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_csv(&bytes, path)
}

/// [`read_csv`] of the bytes of a file, `path` naming it in errors (what the fuzzer calls).
pub fn parse_csv(bytes: &[u8], path: &Path) -> Result<Vec<SweepRow>> {
    let rows = SweepRow::parse(bytes, path)?;
    let grid = grid_of(&rows);
    if rows.len() != grid.len().pow(3) {
        return Err(Error::format(
            path,
            format!("{} rows do not form a full K1 × K2 × K3 grid", rows.len()),
        ));
    }
    // Every cell of the grid once: as many rows as cells can still repeat one and miss
    // another.
    let index = |k: f64| grid.binary_search_by(|g| g.total_cmp(&k));
    let mut seen = vec![false; rows.len()];
    for (i, row) in rows.iter().enumerate() {
        let cell = match (index(row.k1), index(row.k2), index(row.k3)) {
            (Ok(a), Ok(b), Ok(c)) => (a * grid.len() + b) * grid.len() + c,
            _ => {
                return Err(Error::format(
                    path,
                    format!("row {}: K2 or K3 is not a K1 value of the grid {grid:?}", i + 1),
                ));
            }
        };
        if std::mem::replace(&mut seen[cell], true) {
            return Err(Error::format(
                path,
                format!(
                    "row {}: the cell ({}, {}, {}) appears twice",
                    i + 1,
                    row.k1,
                    row.k2,
                    row.k3
                ),
            ));
        }
    }
    Ok(rows)
}
