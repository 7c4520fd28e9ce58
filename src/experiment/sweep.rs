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
//! over K1 × K3 with one panel per K2 and the two constants it selects outlined (the
//! best constant in black, the best single stiffness in red).

use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::config::{
    EVAL_EPISODES, EVAL_SEED, ExperimentConfig, SELECTION_EPISODES, SELECTION_SEED,
};
use crate::draw::{HeatCell, HeatMap, HeatPanel, Outline, heat_map_figure};
use crate::env::Outcome;
use crate::error::{Error, Result};
use crate::experiment::run::run;
use crate::experiment::shard::Shard;
use crate::io::write_atomic;
use crate::store::claim::claim_beside;
use crate::store::layout::{
    CONFIG, DONE, FolderKind, HELD_OUT_CSV, SWEEP_CSV, SWEEP_FIGURE, SWEEP_OUT_DIR, SWEEP_PARTIAL,
    SWEEP_PARTIAL_DEPENDS,
};
use crate::store::manifest::{self, Depends, Trust};
use crate::store::record::{EpisodeRecord, Table, read_csv as read_rows_of, require_finite};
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
    sweep_cells(&on_eval_starts, &[best.stiffness(), uniform.stiffness()], &|_| Ok(()))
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

/// The heat map of the sweep: mean reward over K1 (columns) × K3 (rows), a panel per K2,
/// each cell's mean reward and success rate written in it. The two constants the sweep
/// selects are outlined, the best constant in black and the best single stiffness in red
/// (both when they are one): the baseline Table 3 and `check` score on the held-out
/// starts. An outline of the cells that fail in some episodes would mark nearly every cell
/// of a sweep, and tell a reader nothing the success rate in the cell does not.
pub fn heat_map(rows: &[SweepRow]) -> HeatMap {
    let grid = grid_of(rows);
    let find =
        |k1: f64, k2: f64, k3: f64| rows.iter().find(|r| r.k1 == k1 && r.k2 == k2 && r.k3 == k3);
    let chosen = |r: Option<&SweepRow>| r.map(SweepRow::stiffness);
    let (best, uniform) = (chosen(best(rows)), chosen(best_uniform(rows)));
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
                                outline: match (
                                    best == Some(r.stiffness()),
                                    uniform == Some(r.stiffness()),
                                ) {
                                    (true, true) => Outline::Both,
                                    (true, false) => Outline::Primary,
                                    (false, true) => Outline::Secondary,
                                    (false, false) => Outline::None,
                                },
                            },
                            None => HeatCell {
                                value: f64::NAN,
                                label: String::new(),
                                outline: Outline::None,
                            },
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
        outline_legend: "black outline: the best constant; red outline: the best single \
                         stiffness (chosen here, scored on the held-out starts: held_out.csv)"
            .to_string(),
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
        overlay::require_no_experiment(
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
    /// Resolve, check, and run the sweep into its folder ([`run_sweep`]: an interrupted sweep
    /// of the same configuration resumes); the folder and what ran. `progress` is called
    /// once per constant run.
    pub fn run(&self, progress: &(dyn Fn() + Sync)) -> Result<(PathBuf, SweepRun)> {
        let (cfg, grid) = self.resolve()?;
        let out = self.out_dir();
        crate::io::prepare_out_dir(&out)?;
        let run = run_sweep(&out, &cfg, &grid, self.replace, progress)?;
        Ok((out, run))
    }

    /// How many constants of this sweep its folder already holds finished, which [`run`]
    /// will not run again ([`finished_cells`]).
    ///
    /// [`run`]: SweepOptions::run
    pub fn finished_cells(&self) -> Result<usize> {
        let (cfg, grid) = self.resolve()?;
        Ok(finished_cells(&self.out_dir(), &cfg, &grid, self.replace))
    }
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions::new()
    }
}

/// What a sweep folder holds, before a sweep of a configuration and its constants is
/// written there ([`found`]).
#[derive(Debug, Clone, PartialEq)]
enum Found {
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
fn found(dir: &Path, cfg: &ExperimentConfig, cells: &[[f64; 3]]) -> Found {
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
fn finished(
    dir: &Path,
    cfg: &ExperimentConfig,
    cells: &[[f64; 3]],
) -> std::result::Result<Vec<SweepRow>, String> {
    let m = match manifest::trust(dir) {
        Trust::Intact(m) => m,
        Trust::Damaged(why) => return Err(format!("whose files fail its manifest: {why}")),
        _ => return Err("whose DONE is not a manifest to check its files against".into()),
    };
    if m.depends != Depends::current() {
        return Err(format!(
            "written under another dependency set ({:?}; this machine: {:?})",
            m.depends,
            Depends::current()
        ));
    }
    same_config(dir, cfg).map_err(|why| format!("of {why}"))?;
    let rows =
        read_csv(&dir.join(SWEEP_CSV)).map_err(|e| format!("whose table is refused: {e}"))?;
    let there: Vec<[f64; 3]> = rows.iter().map(SweepRow::stiffness).collect();
    if there != cells {
        return Err(format!(
            "of another grid: {} there, {} now",
            grid_text(&grid_of(&rows)),
            grid_text(&grid_of_cells(cells))
        ));
    }
    read_held_out(&dir.join(HELD_OUT_CSV), &rows)
        .map_err(|e| format!("whose held-out scores are refused: {e}"))?;
    Ok(rows)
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
struct PartialRecord {
    pegrl: String,
    #[serde(default)]
    rows: Vec<String>,
    depends: Depends,
}

impl PartialRecord {
    /// The record of `rows`, computed now by this build on this machine.
    fn of(rows: Vec<String>) -> Self {
        PartialRecord {
            pegrl: env!("CARGO_PKG_VERSION").to_string(),
            rows,
            depends: Depends::current(),
        }
    }

    fn text(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::format(SWEEP_PARTIAL_DEPENDS, e.to_string()))
    }
}

/// SHA-256 of `row` as a sweep CSV holds it (header and line): what
/// [`SWEEP_PARTIAL_DEPENDS`] records of each row it vouches for.
fn row_digest(row: &SweepRow) -> Result<String> {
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

/// The settings in which `there` and `now` differ, `a.b = x there, y now`, the first few.
fn config_differences(there: &ExperimentConfig, now: &ExperimentConfig) -> String {
    fn flat(prefix: &str, value: &toml::Value, out: &mut Vec<(String, String)>) {
        match value {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    flat(&key, v, out);
                }
            }
            v => out.push((prefix.to_string(), v.to_string())),
        }
    }
    let table = |c: &ExperimentConfig| {
        let mut out = Vec::new();
        if let Ok(v) = toml::from_str::<toml::Value>(&c.to_toml()) {
            flat("", &v, &mut out);
        }
        out
    };
    let (a, b) = (table(there), table(now));
    let value = |list: &[(String, String)], key: &str| {
        list.iter().find(|(k, _)| k == key).map_or("(none)".to_string(), |(_, v)| v.clone())
    };
    let mut keys: Vec<&String> = a.iter().chain(&b).map(|(k, _)| k).collect();
    keys.sort();
    keys.dedup();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| value(&a, k) != value(&b, k))
        .map(|k| format!("{k} = {} there, {} now", value(&a, k), value(&b, k)))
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

/// How many of the constants of the sweep of `cfg` over `grid` in `dir` [`run_sweep`] (with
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
fn in_place_lock(dir: &Path) -> Result<Option<crate::io::FolderLock>> {
    crate::store::claim::remove_stale_beside(dir);
    if !dir.is_dir() {
        return Ok(None);
    }
    crate::store::claim::lock(dir).map(Some)
}

/// Refuse `dir` when it holds anything pegrl does not write in a sweep folder
/// ([`crate::store::claim::refuse_foreign`]), without removing pegrl's own files (an
/// interrupted sweep's rows are resumed from).
fn refuse_foreign(dir: &Path) -> Result<()> {
    crate::store::claim::refuse_foreign(dir, FolderKind::Sweep)
}

/// The rows of the constants `cells` of the sweep of `cfg` in `dir`, in that order: `done`
/// (rows of some of them, already finished) and the others run now, in parallel, each
/// row written to `sweep.partial.csv` (with all finished before it) as it finishes, so
/// that an interruption loses only the constants running then.
fn resume_cells(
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
fn write_folder(dir: &Path, cfg: &ExperimentConfig, rows: &[SweepRow], whole: bool) -> Result<()> {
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
        std::fs::write(&path, SweepRow::csv(&rows, &path).unwrap()).unwrap();
        assert_eq!(read_csv(&path).unwrap(), rows);
        std::fs::write(&path, SweepRow::csv(&rows[..7], &path).unwrap()).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("full") && e.contains("sweep.csv"), "{e}");
    }

    /// A sweep small enough for a test: one episode per constant over the grid {1, 2}.
    fn small() -> (ExperimentConfig, Vec<f64>) {
        (base_config(None, 1, SELECTION_SEED).unwrap(), vec![1.0, 2.0])
    }

    fn bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| {
                (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())
            })
            .collect();
        files.sort();
        files
    }

    #[test]
    fn an_interrupted_sweep_resumes_its_unfinished_constants_only_to_the_same_bytes() {
        let (cfg, grid) = small();
        let tmp = tempfile::tempdir().unwrap();
        let whole = tmp.path().join("whole");
        let run = run_sweep(&whole, &cfg, &grid, false, &|| {}).unwrap();
        assert_eq!((run.resumed, run.rows.len()), (0, 8));
        // What a sweep killed after three constants leaves: its configuration and the rows
        // of the three, in the order they finished.
        let cut = tmp.path().join("cut");
        std::fs::create_dir(&cut).unwrap();
        std::fs::write(cut.join(CONFIG), cfg.to_toml()).unwrap();
        let partial = cut.join(SWEEP_PARTIAL);
        let finished = [run.rows[5].clone(), run.rows[0].clone(), run.rows[2].clone()];
        std::fs::write(&partial, SweepRow::csv(&finished, &partial).unwrap()).unwrap();
        // Rows without the record of the build and machine they ran on, or of another
        // build, are never mixed with this one's.
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("cannot be resumed") && e.contains(SWEEP_PARTIAL_DEPENDS), "{e}");
        let depends = cut.join(SWEEP_PARTIAL_DEPENDS);
        let mut other = PartialRecord::of(Vec::new());
        other.pegrl = "0.0.1".into();
        std::fs::write(&depends, toml::to_string(&other).unwrap()).unwrap();
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("its rows ran under pegrl 0.0.1"), "{e}");
        // A record of this build that does not vouch for the rows: refused too.
        std::fs::write(&depends, partial_record_text(&finished[..2]).unwrap()).unwrap();
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("is not one this sweep wrote"), "{e}");
        std::fs::write(&depends, partial_record_text(&finished).unwrap()).unwrap();
        assert_eq!(finished_cells(&cut, &cfg, &grid, false), 3);
        let ran = std::sync::atomic::AtomicUsize::new(0);
        let tick = || {
            ran.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        };
        let resumed = run_sweep(&cut, &cfg, &grid, false, &tick).unwrap();
        assert_eq!(ran.into_inner(), 5, "the three finished constants are not run again");
        assert_eq!(resumed.resumed, 3);
        assert!(!cut.join(SWEEP_PARTIAL).exists() && !depends.exists());
        assert_eq!(bytes(&cut), bytes(&whole), "every file, DONE included, as if never cut");
        // Into the finished folder again: nothing runs, nothing is written.
        let again = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran a constant")).unwrap();
        assert!(again.already_finished);
        assert_eq!(again.rows, run.rows);
    }

    #[test]
    fn a_sweep_of_other_settings_into_a_sweep_folder_is_refused_naming_what_differs() {
        let (cfg, grid) = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        run_sweep(&dir, &cfg, &grid, false, &|| {}).unwrap();
        let before = bytes(&dir);
        let other_episodes = constant_config(&cfg, cfg.constant.stiffness, 2, cfg.run.seed);
        for (c, g, needle) in [
            (&cfg, vec![1.0, 4.0], "of another grid: 1,2 there, 1,4 now"),
            (&other_episodes, grid.clone(), "run.episodes = 1 there, 2 now"),
        ] {
            let e = run_sweep(&dir, c, &g, false, &|| panic!("ran a constant")).unwrap_err();
            assert!(matches!(
                e,
                Error::Refused { remedy: Some(crate::error::Remedy::Replace), .. }
            ));
            let e = e.to_string();
            assert!(e.contains(&dir.display().to_string()) && e.contains(needle), "{e}");
        }
        assert_eq!(bytes(&dir), before, "a refusal touches nothing");
        // An interrupted sweep of another seed, or with a constant outside the grid, is no
        // sweep to resume either.
        std::fs::remove_file(dir.join(DONE)).unwrap();
        let other_seed = constant_config(&cfg, cfg.constant.stiffness, 1, cfg.run.seed + 1);
        let e = run_sweep(&dir, &other_seed, &grid, false, &|| {}).unwrap_err().to_string();
        assert!(e.contains("cannot be resumed") && e.contains("run.seed = 2000000 there"), "{e}");
        let e = run_sweep(&dir, &cfg, &[1.0], false, &|| {}).unwrap_err().to_string();
        assert!(e.contains("constant [1.0, 1.0, 2.0], outside the grid 1 asked for"), "{e}");
        // --force starts over.
        let replaced = run_sweep(&dir, &cfg, &[1.0], true, &|| {}).unwrap();
        assert_eq!(replaced.rows.len(), 1);
    }

    #[test]
    fn the_heat_map_outlines_the_two_selected_constants_only() {
        let grid = [0.1, 1.0, 4.0];
        // Most constants fail in some episodes, as in a real sweep: that is no outline.
        let rows: Vec<SweepRow> = cells(&grid)
            .into_iter()
            .map(|k| {
                let reward = if k == [4.0, 1.0, 0.1] { -1.0 } else { -5.0 - k[0] - k[1] - k[2] };
                row(k, if k == [1.0; 3] { -2.0 } else { reward }, 0.5)
            })
            .collect();
        let map = heat_map(&rows);
        let outlined: Vec<(usize, usize, usize, Outline)> = map
            .panels
            .iter()
            .enumerate()
            .flat_map(|(p, panel)| {
                panel.cells.iter().enumerate().flat_map(move |(r, row)| {
                    row.iter().enumerate().map(move |(c, cell)| (p, r, c, cell.outline))
                })
            })
            .filter(|(.., o)| *o != Outline::None)
            .collect();
        // Panels are K2, rows K3, columns K1.
        assert_eq!(outlined, [(1, 0, 2, Outline::Primary), (1, 1, 1, Outline::Secondary)]);
        assert!(map.outline_legend.contains("best constant"), "{}", map.outline_legend);
        // One constant both: one cell, both outlines.
        let uniform_best: Vec<SweepRow> = rows
            .iter()
            .map(|r| {
                if r.stiffness() == [4.0, 1.0, 0.1] {
                    row(r.stiffness(), -9.0, 0.5)
                } else {
                    r.clone()
                }
            })
            .collect();
        let both = heat_map(&uniform_best);
        let marks: Vec<Outline> = both
            .panels
            .iter()
            .flat_map(|p| p.cells.iter().flatten().map(|c| c.outline))
            .filter(|o| *o != Outline::None)
            .collect();
        assert_eq!(marks, [Outline::Both]);
    }
}
