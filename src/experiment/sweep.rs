//! `pegrl sweep`: every constant stiffness (K1, K2, K3) on a grid, so that a learned
//! variable stiffness can be judged against the best fixed one, chosen out of sample.
//!
//! Each constant is the `constant` experiment with `[constant] stiffness = [K1, K2, K3]`,
//! run for `episodes` episodes ([`SELECTION_EPISODES`] by default) on the selection starts
//! ([`SELECTION_SEED`] by default). The
//! best constant of the grid and the best single stiffness are chosen there, then scored
//! on the held-out evaluation starts ([`EVAL_SEED`], [`EVAL_EPISODES`] episodes): exactly
//! what `pegrl eval` runs a saved policy on (the same calibration, the same start pose of
//! episode k). A learner's evaluation and the baseline's score therefore differ only in the
//! stiffness, and the baseline is not chosen on the episodes it is judged on (choosing the
//! maximum of 125 noisy scores on the scoring episodes flatters it).
//!
//! Outputs: `sweep.csv` (columns [`SWEEP_CSV_HEADER`], the selection scores),
//! `held_out.csv` (the same columns: the best constant, then the best single stiffness, on
//! the evaluation starts) and `sweep.png`/`.svg`, a heat map of the selection's mean reward
//! over K1 × K3 with one panel per K2 and the constants that fail in some episodes
//! outlined.

use crate::env::Outcome;
use crate::error::{Error, Result};
use crate::experiment::config::{
    EVAL_EPISODES, EVAL_SEED, ExperimentConfig, SELECTION_EPISODES, SELECTION_SEED,
};
use crate::experiment::config_file;
use crate::experiment::kind::ExperimentKind;
use crate::experiment::layout::{
    CONFIG, FolderKind, HELD_OUT_CSV, SWEEP_CSV, SWEEP_FIGURE, SWEEP_OUT_DIR,
};
use crate::experiment::manifest::{self, Depends, Trust};
use crate::experiment::plot::{HeatCell, HeatMap, HeatPanel, heat_map_figure};
use crate::experiment::record::{
    EpisodeRecord, csv_bytes, read_csv as read_rows_of, require_finite,
};
use crate::experiment::reproduce::shard::Shard;
use crate::experiment::run::run;
use crate::io::write_atomic;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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

/// The stiffness grid of sweep rows: their distinct K1 values, increasing.
pub fn grid_of(rows: &[SweepRow]) -> Vec<f64> {
    let mut grid: Vec<f64> = rows.iter().map(|r| r.k1).collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
}

/// The configuration a sweep runs under: the `constant` experiment's defaults with the
/// overlay at `overlay` laid over them, `episodes` episodes per constant and seed `seed`,
/// validated (errors name the overlay). `pegrl sweep` and `pegrl reproduce` both build it.
pub fn base_config(overlay: Option<&Path>, episodes: usize, seed: u64) -> Result<ExperimentConfig> {
    let base = config_file::resolve(Some(ExperimentKind::Constant), overlay)?;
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
    sweep_cells(base, &cells(grid), progress)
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

/// The rows of the constants `cells` of the sweep of `base` (in parallel, in that order):
/// what [`sweep`] runs for the whole grid, and a shard of a reproduction for its part.
pub fn sweep_cells(
    base: &ExperimentConfig,
    cells: &[[f64; 3]],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepRow>> {
    let (episodes, seed) = (base.run.episodes, base.run.seed);
    cells
        .par_iter()
        .map(|&k| {
            let config = constant_config(base, k, episodes, seed);
            config.validate("<sweep>")?;
            let result = run(&config, &mut |_, _| {})?;
            progress();
            Ok(SweepRow::from_episodes(k, &result.episodes))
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

/// The best row by mean reward (ties: higher success, then fewer steps, then the grid order).
pub fn best<'a>(rows: impl IntoIterator<Item = &'a SweepRow>) -> Option<&'a SweepRow> {
    let mut best: Option<&SweepRow> = None;
    for row in rows {
        let better = match best {
            None => true,
            Some(b) => {
                (row.mean_reward, row.success_rate, -row.mean_steps)
                    > (b.mean_reward, b.success_rate, -b.mean_steps)
            }
        };
        if better {
            best = Some(row);
        }
    }
    best
}

/// The best row with one stiffness on every axis (SARSA's kind of action), as [`best`].
pub fn best_uniform(rows: &[SweepRow]) -> Option<&SweepRow> {
    best(rows.iter().filter(|r| r.is_uniform()))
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
    sweep_cells(&on_eval_starts, &[best.stiffness(), uniform.stiffness()], &|| {})
}

/// Read `held_out.csv` of the sweep whose `sweep.csv` rows are `rows`: two rows of
/// [`EVAL_EPISODES`] episodes, the constants [`best`] and [`best_uniform`] choose from
/// `rows`, in that order. Anything else is refused: a held-out score of another constant
/// than the selection's would be a baseline chosen on its own scoring episodes.
pub fn read_held_out(path: &Path, rows: &[SweepRow]) -> Result<[SweepRow; 2]> {
    let held: Vec<SweepRow> = read_rows_of(path, &SWEEP_CSV_HEADER, "constant")?;
    for (i, row) in held.iter().enumerate() {
        check_row(path, i + 1, row, EVAL_EPISODES)?;
    }
    let chosen = [best(rows).map(SweepRow::stiffness), best_uniform(rows).map(SweepRow::stiffness)];
    let found: Vec<Option<[f64; 3]>> = held.iter().map(|r| Some(r.stiffness())).collect();
    if found.as_slice() != chosen.as_slice() {
        return Err(Error::format(
            path,
            format!(
                "its constants {found:?} are not the best and the best single stiffness of \
                 sweep.csv, {chosen:?}, in that order"
            ),
        ));
    }
    let [a, b] = <[SweepRow; 2]>::try_from(held).expect("two rows, checked above");
    Ok([a, b])
}

/// The CSV text of the sweep.
pub fn to_csv(rows: &[SweepRow], path: &Path) -> Result<Vec<u8>> {
    csv_bytes(path, &SWEEP_CSV_HEADER, rows)
}

/// Read the rows of a `sweep.csv`, checking the header and every row: finite values,
/// `success_rate` in [0, 1], successes plus the failures adding up to `episodes`,
/// `mean_steps` ≥ 1, `max_force_n` ≥ 0, one episode count for every row. A shard's part
/// of a sweep is read with it.
pub fn read_rows(path: &Path) -> Result<Vec<SweepRow>> {
    let rows: Vec<SweepRow> = read_rows_of(path, &SWEEP_CSV_HEADER, "constant")?;
    for (i, row) in rows.iter().enumerate() {
        check_row(path, i + 1, row, rows[0].episodes)?;
    }
    Ok(rows)
}

/// The checks of one row (`n`, from 1) of [`read_rows`]; `episodes` is row 1's count.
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

/// Read `sweep.csv` ([`read_rows`]), checking too that the rows form the full cube of
/// their grid, each cell exactly once.
pub fn read_csv(path: &Path) -> Result<Vec<SweepRow>> {
    let rows = read_rows(path)?;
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

/// Write `sweep.csv` and the heat map into `dir`.
pub fn write(dir: &Path, rows: &[SweepRow]) -> Result<()> {
    let csv_path = dir.join(SWEEP_CSV);
    write_atomic(&csv_path, &to_csv(rows, &csv_path)?)?;
    heat_map_figure(&heat_map(rows), &dir.join(SWEEP_FIGURE))
}

/// The heat map of the sweep: mean reward over K1 (columns) × K3 (rows), a panel per K2.
pub fn heat_map(rows: &[SweepRow]) -> HeatMap {
    let grid = grid_of(rows);
    let find =
        |k1: f64, k2: f64, k3: f64| rows.iter().find(|r| r.k1 == k1 && r.k2 == k2 && r.k3 == k3);
    let ticks: Vec<String> = grid.iter().map(|k| format!("{k}")).collect();
    let panels = grid
        .iter()
        .map(|&k2| HeatPanel {
            caption: format!("K2 (z) = {k2} N/mm"),
            cells: grid
                .iter()
                .map(|&k3| {
                    grid.iter()
                        .map(|&k1| match find(k1, k2, k3) {
                            Some(r) => HeatCell {
                                value: r.mean_reward,
                                label: format!(
                                    "{:.2}\n{:.0} %",
                                    r.mean_reward,
                                    100.0 * r.success_rate
                                ),
                                flagged: r.success_rate < 1.0,
                            },
                            None => {
                                HeatCell { value: f64::NAN, label: String::new(), flagged: false }
                            }
                        })
                        .collect()
                })
                .collect(),
        })
        .collect();
    HeatMap {
        title: "Constant stiffness sweep: mean reward (and success) on the selection starts"
            .to_string(),
        x_label: "K1 (x, y), N/mm".to_string(),
        x_ticks: ticks.clone(),
        y_label: "K3 (rotation), N·m/rad".to_string(),
        y_ticks: ticks,
        panels,
        scale_label: "mean reward".to_string(),
    }
}

/// What `pegrl sweep` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// The stiffness grid (default: the configuration's `discrete.stiffness_actions`).
    pub grid: Option<Vec<f64>>,
    /// Episodes per constant.
    pub episodes: usize,
    /// Seed of the start poses and the sensor on which the constants are compared and the
    /// best chosen (the held-out scores always use [`EVAL_SEED`]).
    pub seed: u64,
    /// An experiment file whose physics and task the constants run under.
    pub overlay: Option<PathBuf>,
    /// The sweep folder (default `runs/sweep`).
    pub out: Option<PathBuf>,
    /// Replace a sweep already in the folder (only the files pegrl wrote there).
    pub replace: bool,
}

impl SweepOptions {
    /// The default grid, [`SELECTION_EPISODES`] episodes on the selection starts
    /// ([`SELECTION_SEED`]).
    pub fn new() -> Self {
        SweepOptions {
            grid: None,
            episodes: SELECTION_EPISODES,
            seed: SELECTION_SEED,
            overlay: None,
            out: None,
            replace: false,
        }
    }

    /// The sweep folder.
    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from(SWEEP_OUT_DIR))
    }

    /// The configuration and the grid, both checked before anything is written.
    pub fn resolve(&self) -> Result<(ExperimentConfig, Vec<f64>)> {
        config_file::require_no_experiment(
            self.overlay.as_deref(),
            "a sweep runs the constant experiment (its physics and task are taken from the file)",
        )?;
        let cfg = base_config(self.overlay.as_deref(), self.episodes, self.seed)?;
        let grid = self.grid.clone().unwrap_or_else(|| cfg.discrete.stiffness_actions.clone());
        validate_grid(&grid, &cfg, "grid")?;
        Ok((cfg, grid))
    }
}

impl SweepOptions {
    /// Resolve, check, and run the sweep into its folder ([`run_sweep`]); the folder and
    /// the rows. `progress` is called once per constant.
    pub fn run(&self, progress: &(dyn Fn() + Sync)) -> Result<(PathBuf, Vec<SweepRow>)> {
        let (cfg, grid) = self.resolve()?;
        let out = self.out_dir();
        crate::io::prepare_out_dir(&out)?;
        let rows = run_sweep(&out, &cfg, &grid, self.replace, progress)?;
        Ok((out, rows))
    }
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions::new()
    }
}

/// Whether `dir` holds the finished sweep of `cfg` over `grid`: intact, written under this
/// machine's [`Depends`], of the same configuration and grid.
pub fn sweep_finished(dir: &Path, cfg: &ExperimentConfig, grid: &[f64]) -> bool {
    let Trust::Intact(m) = manifest::trust(dir) else { return false };
    let same_config = ExperimentConfig::load(&dir.join(CONFIG)).is_ok_and(|c| c == *cfg);
    let same_grid = read_csv(&dir.join(SWEEP_CSV)).is_ok_and(|rows| {
        grid_of(&rows) == grid && rows.iter().all(|r| r.episodes == cfg.run.episodes)
    });
    let held_out = read_csv(&dir.join(SWEEP_CSV))
        .and_then(|rows| read_held_out(&dir.join(HELD_OUT_CSV), &rows))
        .is_ok();
    m.depends == Depends::current() && same_config && same_grid && held_out
}

/// Run the sweep of `cfg` over `grid` into `dir`: `config.toml`, `sweep.csv`, the heat map,
/// then the `DONE` manifest. `dir` is claimed first ([`crate::experiment::claim::claim`]):
/// files pegrl does not write in a sweep folder are refused, and a sweep already there is
/// replaced only when `replace`. `progress` is called once per constant.
pub fn run_sweep(
    dir: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    replace: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepRow>> {
    crate::experiment::claim::claim(dir, FolderKind::Sweep, replace, None)?;
    let rows = sweep(cfg, grid, progress)?;
    write_folder(dir, cfg, &rows, true)?;
    Ok(rows)
}

/// Write a sweep folder: `config.toml`, `sweep.csv` (with the heat map and the held-out
/// scores of its best constants when `whole`: a shard's part has neither), then `DONE`.
fn write_folder(dir: &Path, cfg: &ExperimentConfig, rows: &[SweepRow], whole: bool) -> Result<()> {
    write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    if whole {
        write(dir, rows)?;
        let held = held_out(cfg, rows)?;
        let path = dir.join(HELD_OUT_CSV);
        write_atomic(&path, &to_csv(&held, &path)?)?;
    } else {
        let csv_path = dir.join(SWEEP_CSV);
        write_atomic(&csv_path, &to_csv(rows, &csv_path)?)?;
    }
    manifest::write(dir, FolderKind::Sweep, None)?;
    Ok(())
}

/// The constants of the sweep over `grid` that `shard` runs: those at positions p of
/// [`cells`] with p mod N = I − 1, as for the jobs.
pub fn part_cells(grid: &[f64], shard: Shard) -> Vec<[f64; 3]> {
    let cells = cells(grid);
    cells.into_iter().enumerate().filter(|(p, _)| shard.contains(*p)).map(|(_, k)| k).collect()
}

/// The folder of `shard`'s part of the sweep inside the reproduction folder `out`.
pub fn part_dir(out: &Path, shard: Shard) -> PathBuf {
    crate::experiment::layout::sweep_part_dir(out, shard.index, shard.count)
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
    let rows = read_rows(&dir.join(SWEEP_CSV)).ok()?;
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
    crate::experiment::claim::claim(&dir, FolderKind::Sweep, true, None)?;
    let rows = sweep_cells(cfg, &part_cells(grid, shard), progress)?;
    write_folder(&dir, cfg, &rows, false)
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
    crate::experiment::claim::claim(dir, FolderKind::Sweep, true, None)?;
    write_folder(dir, cfg, &rows, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: [f64; 3], reward: f64, success: f64) -> SweepRow {
        SweepRow {
            k1: k[0],
            k2: k[1],
            k3: k[2],
            episodes: 10,
            success_rate: success,
            mean_steps: 5.0,
            mean_reward: reward,
            force_limit: 0,
            bottomed: 0,
            step_limit: 0,
            max_force_n: 1.0,
        }
    }

    #[test]
    fn best_is_the_highest_mean_reward() {
        let rows = [row([1.0; 3], -3.0, 1.0), row([4.0; 3], -2.0, 0.9), row([0.1; 3], -2.5, 1.0)];
        assert_eq!(best(&rows).unwrap().k1, 4.0);
        assert!(best(&[]).is_none());
    }

    #[test]
    fn bad_grids_are_named_errors() {
        let base = ExperimentConfig::defaults(ExperimentKind::Constant);
        for (grid, needle) in [
            (vec![], "empty"),
            (vec![1.0, 0.5], "increasing"),
            (vec![1.0, 1.0], "increasing"),
            (vec![0.01], "outside"),
            (vec![f64::NAN], "outside"),
            (vec![9.0], "outside"),
        ] {
            let e = validate_grid(&grid, &base, "grid").unwrap_err();
            assert!(matches!(e, Error::Argument { argument: "grid", .. }), "{e:?}");
            assert!(e.to_string().contains(needle), "{grid:?}: {e}");
        }
        validate_grid(&[0.1, 1.0, 4.0], &base, "grid").unwrap();
    }

    #[test]
    fn csv_round_trips_and_a_partial_grid_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(SWEEP_CSV);
        let grid = [0.1, 1.0];
        let mut rows = Vec::new();
        for &a in &grid {
            for &b in &grid {
                for &c in &grid {
                    rows.push(row([a, b, c], -a - b - c, 1.0));
                }
            }
        }
        std::fs::write(&path, to_csv(&rows, &path).unwrap()).unwrap();
        assert_eq!(read_csv(&path).unwrap(), rows);
        std::fs::write(&path, to_csv(&rows[..7], &path).unwrap()).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("full") && e.contains("sweep.csv"), "{e}");
    }
}
