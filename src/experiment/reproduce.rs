//! `pegrl reproduce`: every experiment for seeds 1 … N, in parallel, then the paper's
//! aggregate figures, the gravity-compensation figure and Table 3.
//!
//! Layout of the output folder `DIR`:
//! - `DIR/<experiment>/seed-<k>/`: one run folder per job ([`crate::experiment::write_run`]);
//! - `DIR/figures/aggregate-<experiment>.{png,svg}`: mean over seeds with a 95 % bootstrap
//!   band (Figs 7–9, 12 style);
//! - `DIR/figures/trajectory-<experiment>.{png,svg}`: force and depth against adjustment
//!   step for the last episode of the lowest seed;
//! - `DIR/figures/fig11-gravity-compensation.{png,svg}` and `DIR/calibration.csv`: raw and
//!   compensated free-space force (Fig. 11);
//! - `DIR/sweep/`: every constant stiffness of the action grid A³ on the held-out start
//!   poses that every saved policy is evaluated on ([`crate::experiment::sweep`]): the
//!   honest baseline of Table 3 and of `check`'s `policy_reward_minus_best_constant`;
//! - `DIR/table3.md`, `DIR/table3.csv`: Table 3 ([`crate::report`]).
//!
//! - `DIR/reproduction.toml`: the job list, written when the reproduction starts
//!   ([`Reproduction`]).
//!
//! Restartable: a run folder whose `DONE` manifest holds ([`crate::experiment::manifest`])
//! is skipped (after checking that its `config.toml` is the one the job would write and
//! that it was written under the same [`Depends`]), one without `DONE` or whose files no
//! longer match it is run again, and every file is written atomically, so an interrupted
//! reproduction never leaves a half-written file.
//!
//! Scale-out: the jobs are every (experiment, seed) pair in a fixed order; shard I/N runs
//! the jobs at positions p with p mod N = I − 1, and the sweep's constants at positions
//! p with p mod N = I − 1 into `DIR/sweep-shards/I-of-N/`. A sharded invocation makes no
//! figures and no table: [`merge`] (`pegrl merge`) assembles the sweep and makes them from
//! the shards' folder once every job of `reproduction.toml` is finished, and never trains.

use crate::error::{Error, Result};
use crate::experiment::manifest::{self, Depends, FolderKind};
use crate::experiment::{self, ExperimentConfig, ExperimentKind, files};
use crate::experiment::{config_file, sweep};
use crate::io::{create_dir_all, remove_stale_temporaries};
use crate::report::plot;
use crate::report::{self, Table3, bootstrap_rng, kind_index, run_dir};
use crate::sim::calibrate::{CalibrationConfig, run_calibration};
use crate::sim::sensor::SensorConfig;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Folder of the constant-stiffness sweep inside the output folder.
pub const SWEEP_DIR: &str = "sweep";

/// Folder of the parts of the sweep that the shards of a sharded reproduction run, one
/// sub-folder `<I>-of-<N>` per shard, which [`merge`] assembles into [`SWEEP_DIR`].
pub const SWEEP_SHARDS_DIR: &str = "sweep-shards";

/// Folder of the aggregate figures inside the output folder.
pub const FIGURES_DIR: &str = "figures";

/// File name of the calibration series behind Fig. 11 inside the output folder.
pub const CALIBRATION_CSV: &str = "calibration.csv";

/// Stem of the gravity-compensation figure inside [`FIGURES_DIR`].
pub const FIG11_STEM: &str = "fig11-gravity-compensation";

/// Seed of the calibration behind Fig. 11.
pub const CALIBRATION_SEED: u64 = 1;

/// Most seeds one reproduction accepts.
pub const MAX_SEEDS: usize = 10_000;

/// Bootstrap stream purposes of the aggregate figures: `FIGURE_STREAM + experiment index`,
/// clear of the Table 3 cells (`experiment index × 100 + cell`, below 500).
const FIGURE_STREAM: u64 = 10_000;

/// One slice of the job list: shard `index` of `count`, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, 1 … count.
    pub index: usize,
    /// How many slices.
    pub count: usize,
}

impl Shard {
    /// Shard `index` of `count`; `Error::Usage` unless 1 ≤ index ≤ count.
    pub fn new(index: usize, count: usize) -> Result<Self> {
        if count == 0 || index == 0 || index > count {
            return Err(Error::Usage(format!(
                "--shard {index}/{count}: needs 1 ≤ I ≤ N (I/N, e.g. 2/3 for the second of three)"
            )));
        }
        Ok(Shard { index, count })
    }

    /// Whether the job at `position` (0-based, in the fixed job order) belongs to this shard.
    pub fn contains(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// The shard of a Slurm array task: `SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` + 1
    /// of `SLURM_ARRAY_TASK_COUNT` (so `--array=1-8` and `--array=0-7` both give 1/8 …
    /// 8/8), read through `var`. An array with a step (`--array=1-8:2`) is refused: its
    /// task ids do not number the shards.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> std::result::Result<Self, String> {
        let get = |name: &str| -> std::result::Result<usize, String> {
            let text = var(name).ok_or_else(|| {
                format!("`slurm` reads {name}, which is not set: run it inside `sbatch --array`")
            })?;
            text.trim().parse::<usize>().map_err(|_| format!("{name} = `{text}` is not a count"))
        };
        let (id, count) = (get("SLURM_ARRAY_TASK_ID")?, get("SLURM_ARRAY_TASK_COUNT")?);
        let min = get("SLURM_ARRAY_TASK_MIN").unwrap_or(1);
        let max = get("SLURM_ARRAY_TASK_MAX").ok();
        if id < min || max.is_some_and(|max| max + 1 - min != count) {
            return Err(format!(
                "`slurm` needs an array of consecutive task ids (e.g. --array=1-8), got \
                 SLURM_ARRAY_TASK_ID {id}, MIN {min}, MAX {max:?}, COUNT {count}"
            ));
        }
        if count == 1 && id != 1 {
            // A task resubmitted alone (`--array=3`) is no longer numbered among its shards.
            return Err(format!(
                "`slurm`: a one-task array (task {id}) does not say how many shards there \
                 are: pass --shard {id}/N with the reproduction's shard count"
            ));
        }
        Shard::new(id - min + 1, count).map_err(|e| e.to_string())
    }
}

impl FromStr for Shard {
    /// The message alone: the command line's parser puts the flag's name before it.
    type Err = String;
    /// Parse `I/N`, e.g. `2/3`, or `slurm` for [`Shard::from_slurm`] of the environment.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.trim() == "slurm" {
            return Shard::from_slurm(|name| std::env::var(name).ok());
        }
        let usage = || format!("expected I/N with 1 ≤ I ≤ N, e.g. 2/3, or slurm, got `{s}`");
        let (i, n) = s.split_once('/').ok_or_else(usage)?;
        let i = i.trim().parse::<usize>().map_err(|_| usage())?;
        let n = n.trim().parse::<usize>().map_err(|_| usage())?;
        Shard::new(i, n).map_err(|_| usage())
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What `pegrl reproduce` does.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceOptions {
    /// Seeds 1 … `seeds` for every experiment.
    pub seeds: usize,
    /// The output folder.
    pub out: PathBuf,
    /// Run only this slice of the jobs (no figures, no table).
    pub shard: Option<Shard>,
    /// Episodes of every experiment instead of each one's default (quick runs, tests).
    pub episodes: Option<usize>,
    /// The experiments; the job order follows [`ExperimentKind::ALL`] whatever the order
    /// given here, and duplicates count once.
    pub experiments: Vec<ExperimentKind>,
    /// An experiment file laid over every experiment's defaults
    /// ([`crate::experiment::config_file::resolve`]), e.g. to break the learners on purpose. It must not
    /// name `run.experiment`; its `run.seed` is replaced by each job's seed, and its
    /// `run.episodes` by `episodes` when that is given.
    pub overlay: Option<PathBuf>,
    /// The stiffness grid of the sweep: `None` for the configuration's
    /// `discrete.stiffness_actions` (A³ = 125 constants by default), an empty grid for no
    /// sweep (quick runs, tests).
    pub sweep_grid: Option<Vec<f64>>,
}

impl ReproduceOptions {
    /// All experiments, 10 seeds, the default episodes, unsharded, into `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        ReproduceOptions {
            seeds: 10,
            out: out.into(),
            shard: None,
            episodes: None,
            experiments: ExperimentKind::ALL.to_vec(),
            overlay: None,
            sweep_grid: None,
        }
    }

    /// Check the options; errors are `Error::Usage` naming the flag.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SEEDS).contains(&self.seeds) {
            return Err(Error::Usage(format!(
                "--seeds must be in [1, {MAX_SEEDS}], got {}",
                self.seeds
            )));
        }
        if self.episodes == Some(0) {
            return Err(Error::Usage("--episodes must be at least 1, got 0".into()));
        }
        if self.experiments.is_empty() {
            return Err(Error::Usage("no experiment to reproduce".into()));
        }
        Ok(())
    }
}

/// One (experiment, seed) pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// The experiment.
    pub kind: ExperimentKind,
    /// The run seed.
    pub seed: u64,
}

impl Job {
    /// The job's resolved configuration: the built-in defaults of its experiment, with
    /// `opts.overlay` laid over them, its seed and, if given, `opts.episodes`. Validated.
    pub fn config(&self, opts: &ReproduceOptions) -> Result<ExperimentConfig> {
        let mut cfg = config_file::resolve(Some(self.kind), opts.overlay.as_deref())?;
        cfg.run.seed = self.seed;
        if let Some(n) = opts.episodes {
            cfg.run.episodes = n;
        }
        let file =
            opts.overlay.as_ref().map_or("<defaults>".to_string(), |p| p.display().to_string());
        cfg.validate(&file)?;
        Ok(cfg)
    }
}

/// The configuration of the reproduction's sweep: the `constant` experiment's defaults with
/// `opts.overlay`, run like every saved policy's evaluation ([`experiment::EVAL_EPISODES`]
/// episodes, seed [`experiment::EVAL_SEED`]). Its grid is `discrete.stiffness_actions`.
pub fn sweep_config(opts: &ReproduceOptions) -> Result<ExperimentConfig> {
    sweep::base_config(opts.overlay.as_deref(), experiment::EVAL_EPISODES, experiment::EVAL_SEED)
}

/// Whether `dir` holds the finished sweep of `cfg` over `grid`.
pub fn sweep_finished(dir: &Path, cfg: &ExperimentConfig, grid: &[f64]) -> bool {
    let same_config = std::fs::read_to_string(dir.join(files::CONFIG))
        .ok()
        .and_then(|t| toml::from_str::<ExperimentConfig>(&t).ok())
        .is_some_and(|written| written == *cfg);
    let same_grid = sweep::read_csv(&dir.join(sweep::SWEEP_CSV)).is_ok_and(|rows| {
        sweep::grid_of(&rows) == grid && rows.iter().all(|r| r.episodes == cfg.run.episodes)
    });
    dir.join(files::DONE).is_file()
        && manifest::damage(dir).is_none()
        && manifest::manifest(dir).is_some_and(|m| m.depends == Depends::current())
        && same_config
        && same_grid
}

/// Run the sweep of `cfg` over `grid` into `dir`: `config.toml`, `sweep.csv`, the heat map,
/// then the `DONE` manifest. `dir` is claimed first ([`manifest::claim`]): files pegrl does
/// not write in a sweep folder are refused, and a sweep already there is replaced only when
/// `replace`. `progress` is called once per constant.
pub fn run_sweep(
    dir: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    replace: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<sweep::SweepRow>> {
    manifest::claim(dir, FolderKind::Sweep, replace, None)?;
    let rows = sweep::sweep(cfg, grid, progress)?;
    crate::io::write_atomic(&dir.join(files::CONFIG), cfg.to_toml().as_bytes())?;
    sweep::write(dir, &rows)?;
    manifest::write(dir, FolderKind::Sweep, None)?;
    Ok(rows)
}

/// The folder of shard `shard`'s part of the sweep.
pub fn sweep_part_dir(out: &Path, shard: Shard) -> PathBuf {
    out.join(SWEEP_SHARDS_DIR).join(format!("{}-of-{}", shard.index, shard.count))
}

/// The constants of the sweep over `grid` that `shard` runs: those at positions p of
/// [`sweep::cells`] with p mod N = I − 1, as for the jobs.
pub fn sweep_part_cells(grid: &[f64], shard: Shard) -> Vec<[f64; 3]> {
    let cells = sweep::cells(grid);
    cells.into_iter().enumerate().filter(|(p, _)| shard.contains(*p)).map(|(_, k)| k).collect()
}

/// The rows of a part of the sweep in `dir`, if it is finished, intact, of `cfg` and of
/// exactly the constants `cells`.
fn sweep_part(
    dir: &Path,
    cfg: &ExperimentConfig,
    cells: &[[f64; 3]],
) -> Option<Vec<sweep::SweepRow>> {
    if !dir.join(files::DONE).is_file() || manifest::damage(dir).is_some() {
        return None;
    }
    let config = ExperimentConfig::load(&dir.join(files::CONFIG)).ok()?;
    if config != *cfg {
        return None;
    }
    let mut reader = csv::Reader::from_path(dir.join(sweep::SWEEP_CSV)).ok()?;
    let rows: Vec<sweep::SweepRow> =
        reader.deserialize().collect::<std::result::Result<_, _>>().ok()?;
    let same =
        rows.len() == cells.len() && rows.iter().zip(cells).all(|(r, k)| r.stiffness() == *k);
    same.then_some(rows)
}

/// Run shard `shard`'s part of the sweep of `cfg` over `grid` into its folder: `config.toml`,
/// `sweep.csv` with its rows only, the `DONE` manifest.
fn run_sweep_part(
    out: &Path,
    cfg: &ExperimentConfig,
    grid: &[f64],
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<()> {
    let dir = sweep_part_dir(out, shard);
    manifest::claim(&dir, FolderKind::Sweep, true, None)?;
    let rows = sweep::sweep_cells(cfg, &sweep_part_cells(grid, shard), progress)?;
    crate::io::write_atomic(&dir.join(files::CONFIG), cfg.to_toml().as_bytes())?;
    let csv_path = dir.join(sweep::SWEEP_CSV);
    crate::io::write_atomic(&csv_path, &sweep::to_csv(&rows, &csv_path)?)?;
    manifest::write(&dir, FolderKind::Sweep, None)?;
    Ok(())
}

/// Every job of `opts`, unsharded, in the fixed order: experiments as in
/// [`ExperimentKind::ALL`], seeds 1 … N within each.
pub fn all_jobs(opts: &ReproduceOptions) -> Vec<Job> {
    ExperimentKind::ALL
        .into_iter()
        .filter(|k| opts.experiments.contains(k))
        .flat_map(|kind| (1..=opts.seeds as u64).map(move |seed| Job { kind, seed }))
        .collect()
}

/// The jobs of `opts`'s shard (all jobs when unsharded), in the fixed order.
pub fn jobs(opts: &ReproduceOptions) -> Vec<Job> {
    all_jobs(opts)
        .into_iter()
        .enumerate()
        .filter(|(p, _)| opts.shard.is_none_or(|s| s.contains(*p)))
        .map(|(_, j)| j)
        .collect()
}

/// What a reproduction did.
#[derive(Debug, Clone)]
pub struct ReproduceSummary {
    /// Jobs of this invocation (its shard).
    pub jobs: usize,
    /// Jobs run now.
    pub ran: usize,
    /// Jobs skipped because their run folder was complete.
    pub skipped: usize,
    /// Of the skipped jobs, those whose saved policy was evaluated again because the run's
    /// `eval/` was missing, unfinished or not its default evaluation.
    pub evaluated: usize,
    /// Whether the constant-stiffness sweep ran now (not when sharded or already finished).
    pub swept: bool,
    /// The aggregation, when it ran (unsharded invocations only).
    pub aggregate: Option<Aggregate>,
    /// Finished folders of this invocation's jobs whose files no longer matched their
    /// manifest, with what differed: run again (or evaluated again, for an `eval/`).
    pub damaged: Vec<(PathBuf, String)>,
}

/// What [`aggregate`] wrote.
#[derive(Debug, Clone)]
pub struct Aggregate {
    /// Figure stems written (each as `.png` and `.svg`).
    pub figures: Vec<PathBuf>,
    /// The calibration series of Fig. 11.
    pub calibration_csv: PathBuf,
    /// `table3.md` and `table3.csv`.
    pub table_files: (PathBuf, PathBuf),
    /// Table 3 itself.
    pub table: Table3,
}

/// What a job's folder holds.
enum State {
    /// Nothing finished: run it.
    Unfinished,
    /// Finished, but its files do not match its manifest (or it has none): run it again.
    Damaged(String),
    /// Finished, intact, of this job's configuration and dependencies.
    Finished,
}

/// The state of the job folder `dir` of configuration `cfg`. A finished run of another
/// configuration, or one written under other [`Depends`], is an error: skipping it would mix
/// configurations or numbers, rerunning it would destroy a result.
fn state(dir: &Path, cfg: &ExperimentConfig) -> Result<State> {
    if !dir.join(files::DONE).is_file() {
        return Ok(State::Unfinished);
    }
    if let Some(why) = manifest::damage(dir) {
        return Ok(State::Damaged(why));
    }
    if let Some(m) = manifest::manifest(dir) {
        refuse_other_depends(dir, &m.depends)?;
    }
    let path = dir.join(files::CONFIG);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    // Compared as configurations, not as text, so that a folder written before a change of
    // the file's layout (e.g. rule blocks before rule matrices) still counts as the same run.
    let same = toml::from_str::<ExperimentConfig>(&text).is_ok_and(|written| written == *cfg);
    if !same {
        return Err(Error::Usage(format!(
            "{} holds a finished run of another configuration than this reproduction's \
             (different episodes, or older defaults): remove it or choose another --out",
            dir.display()
        )));
    }
    Ok(State::Finished)
}

/// Refuse to go on with results of `dir`, written under `depends`, unless they are this
/// process's: a resumed reproduction must not mix numbers of two dependency sets.
fn refuse_other_depends(dir: &Path, depends: &Depends) -> Result<()> {
    let current = Depends::current();
    if *depends == current {
        return Ok(());
    }
    Err(Error::Usage(format!(
        "{} was written under another dependency set than this pegrl's, so its numbers may \
         differ from what this machine computes and a reproduction would mix the two:\n  \
         written under: {depends}\n  this pegrl:    {current}\nresume on a machine of the \
         first kind, or reproduce into another --out",
        dir.display()
    )))
}

/// Run one job, configured by `cfg`, into its folder, replacing what pegrl wrote there.
fn run_job(out: &Path, job: &Job, cfg: &ExperimentConfig) -> Result<()> {
    let dir = run_dir(out, job.kind, job.seed);
    manifest::claim(&dir, FolderKind::Run, true, None)?;
    let result = experiment::run(cfg, &mut |_, _| {})?;
    // The saved policy's evaluation is written before the run's `DONE`, so a finished run
    // has it: it is what `pegrl eval --policy <run>` gives by default.
    if let Some(policy) = &result.policy {
        evaluate(&dir, cfg, policy)?;
    }
    experiment::write_run(&dir, cfg, &result)
}

/// Write the default evaluation of `policy`, the policy of the run in `dir` configured by
/// `cfg`, into `dir/eval/`, replacing the evaluation there.
fn evaluate(dir: &Path, cfg: &ExperimentConfig, policy: &experiment::Policy) -> Result<()> {
    let eval_dir = dir.join(files::EVAL_DIR);
    let eval_cfg = experiment::eval_config(cfg);
    experiment::write_evaluation_into(&eval_dir, &eval_cfg, policy, &mut |_, _| {}, true)?;
    Ok(())
}

/// What a job of this invocation still needs.
enum Work {
    /// The whole run (its evaluation included).
    Run,
    /// Only the evaluation of the finished run's saved policy, this file.
    Evaluate(PathBuf),
}

/// File name of the job list inside the output folder.
pub const RECORD_FILE: &str = "reproduction.toml";

/// The `format` field of [`RECORD_FILE`].
pub const RECORD_FORMAT: &str = "pegrl-reproduction";

/// What a reproduction is to hold, written to `DIR/reproduction.toml` when it starts (by
/// whichever shard starts first) and checked by every later invocation and by [`merge`]:
/// the jobs are every experiment of `experiments` for seeds 1 … `seeds`, in the fixed order
/// of [`all_jobs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reproduction {
    /// Always [`RECORD_FORMAT`].
    pub format: String,
    /// The version of the record's layout, 1.
    pub version: u32,
    /// The version of pegrl that started the reproduction.
    pub pegrl: String,
    /// The experiments, in the job order.
    pub experiments: Vec<ExperimentKind>,
    /// Seeds 1 … `seeds` of every experiment.
    pub seeds: usize,
    /// Number of jobs: experiments × seeds.
    pub jobs: usize,
    /// The shard count of the invocation that started it (1 unsharded): job p (0-based)
    /// belongs to shard p mod `shards` + 1.
    pub shards: usize,
    /// The sweep's stiffness grid; empty for no sweep.
    pub sweep_grid: Vec<f64>,
    /// SHA-256 of each experiment's resolved configuration with `run.seed = 0` (what
    /// every job's `config.toml` holds but its seed), and of the sweep's under `sweep`.
    pub config_sha256: BTreeMap<String, String>,
    /// What the results' bytes depend on, as every run's manifest records it.
    pub depends: Depends,
}

/// SHA-256 of `cfg` with its seed set to 0: the same for every job of one experiment.
pub(crate) fn config_hash(cfg: &ExperimentConfig) -> String {
    let mut c = cfg.clone();
    c.run.seed = 0;
    manifest::sha256_hex(c.to_toml().as_bytes())
}

impl Reproduction {
    /// The record of `opts` with sweep grid `grid` (its configuration `sweep_cfg`).
    fn of(opts: &ReproduceOptions, grid: &[f64], sweep_cfg: &ExperimentConfig) -> Result<Self> {
        let experiments: Vec<ExperimentKind> =
            ExperimentKind::ALL.into_iter().filter(|k| opts.experiments.contains(k)).collect();
        let mut config_sha256 = BTreeMap::new();
        for &kind in &experiments {
            config_sha256
                .insert(kind.name().to_string(), config_hash(&Job { kind, seed: 1 }.config(opts)?));
        }
        if !grid.is_empty() {
            config_sha256.insert(
                SWEEP_DIR.to_string(),
                manifest::sha256_hex(sweep_cfg.to_toml().as_bytes()),
            );
        }
        Ok(Reproduction {
            format: RECORD_FORMAT.to_string(),
            version: 1,
            pegrl: env!("CARGO_PKG_VERSION").to_string(),
            jobs: experiments.len() * opts.seeds,
            experiments,
            seeds: opts.seeds,
            shards: opts.shard.map_or(1, |s| s.count),
            sweep_grid: grid.to_vec(),
            config_sha256,
            depends: Depends::current(),
        })
    }

    /// Read `dir/reproduction.toml`, `None` if there is none.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(RECORD_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let record: Reproduction = toml::from_str(&text).map_err(|e| {
            Error::format(&path, format!("not a reproduction record: {}", e.message().trim()))
        })?;
        if record.format != RECORD_FORMAT || record.version != 1 {
            return Err(Error::format(
                &path,
                format!("field `format`: expected {RECORD_FORMAT} version 1"),
            ));
        }
        Ok(Some(record))
    }

    fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(RECORD_FILE);
        let text = toml::to_string(self).map_err(|e| Error::format(&path, e.to_string()))?;
        let header = "# The job list of this reproduction, written when it started \
                      (docs/run-folders.md).\n";
        crate::io::write_atomic(&path, format!("{header}{text}").as_bytes())
    }

    /// The jobs, in the fixed order.
    pub fn jobs(&self) -> Vec<Job> {
        self.experiments
            .iter()
            .flat_map(|&kind| (1..=self.seeds as u64).map(move |seed| Job { kind, seed }))
            .collect()
    }

    /// Refuse to go on in `dir`, whose record is `self`, with the reproduction `new`.
    fn check_same(&self, new: &Reproduction, dir: &Path) -> Result<()> {
        let path = dir.join(RECORD_FILE);
        if self.depends != new.depends {
            return refuse_other_depends(&path, &self.depends);
        }
        let mut what = Vec::new();
        if self.experiments != new.experiments {
            what.push("experiments");
        }
        if self.seeds != new.seeds {
            what.push("seeds");
        }
        if self.sweep_grid != new.sweep_grid {
            what.push("sweep grid");
        }
        if self.config_sha256 != new.config_sha256 {
            what.push("configuration (episodes, --config, or defaults)");
        }
        if self.pegrl != new.pegrl {
            what.push("pegrl version");
        }
        if !what.is_empty() {
            return Err(Error::Usage(format!(
                "{} records another configuration than this reproduction's (its {} differ): \
                 use the options it was started with, or another --out",
                path.display(),
                what.join(", ")
            )));
        }
        if new.shards > 1 && self.shards > 1 && new.shards != self.shards {
            return Err(Error::Usage(format!(
                "{} was started as {} shards, this invocation is one of {}: every shard of \
                 one reproduction must use the same count",
                path.display(),
                self.shards,
                new.shards
            )));
        }
        Ok(())
    }
}

/// Run the reproduction described by `opts`: every job of its shard in parallel (rayon),
/// skipping finished run folders, then, when unsharded, [`aggregate`]. A finished learning
/// run whose `eval/` is not its default evaluation (missing, unfinished, damaged, or
/// overwritten by a `pegrl eval` with other options) has its saved policy evaluated again,
/// without retraining; a finished run whose files no longer match its manifest is run
/// again (listed in [`ReproduceSummary::damaged`]). `progress` is called with (jobs
/// finished or skipped, jobs of this invocation), from worker threads, once before any job
/// and after every job. An unsharded invocation also runs the sweep, a shard its part of the
/// sweep's constants ([`sweep_part_cells`]).
///
/// Every job's configuration is resolved, the folder's `reproduction.toml` compared with
/// this one, and every finished folder checked before any job starts, so a bad overlay or
/// a folder of another configuration or dependency set stops the reproduction at once. On
/// the first failing job no new job starts; the error is returned once the running ones
/// end, and a restart resumes.
pub fn reproduce(
    opts: &ReproduceOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ReproduceSummary> {
    opts.validate()?;
    // Every input is checked before the output folder is touched.
    let sweep_cfg = sweep_config(opts)?;
    let grid =
        opts.sweep_grid.clone().unwrap_or_else(|| sweep_cfg.discrete.stiffness_actions.clone());
    if !grid.is_empty() {
        sweep::validate_grid(&grid, &sweep_cfg, "--sweep-grid")?;
    }
    for job in jobs(opts) {
        job.config(opts)?;
    }
    let record = Reproduction::of(opts, &grid, &sweep_cfg)?;
    let recorded = Reproduction::read(&opts.out)?;
    if let Some(r) = &recorded {
        r.check_same(&record, &opts.out)?;
    }
    let jobs = jobs(opts);
    let mut todo = Vec::with_capacity(jobs.len());
    let mut damaged = Vec::new();
    for job in &jobs {
        let cfg = job.config(opts)?;
        let dir = run_dir(&opts.out, job.kind, job.seed);
        match state(&dir, &cfg)? {
            State::Unfinished => todo.push((*job, cfg, Work::Run)),
            State::Damaged(why) => {
                damaged.push((dir, why));
                todo.push((*job, cfg, Work::Run));
            }
            State::Finished => {
                let Some(policy) = experiment::policy_path(&dir, job.kind) else { continue };
                let eval_dir = dir.join(files::EVAL_DIR);
                let eval_damage = eval_dir
                    .join(files::DONE)
                    .is_file()
                    .then(|| manifest::damage(&eval_dir))
                    .flatten();
                if eval_damage.is_none() && report::evaluation_of(&eval_dir, &cfg).is_some() {
                    continue;
                }
                if !policy.exists() {
                    return Err(Error::Usage(format!(
                        "{} is a finished run without its saved policy {}, so it cannot be \
                         evaluated: remove the folder to run it again",
                        dir.display(),
                        policy.display()
                    )));
                }
                if let Some(why) = eval_damage {
                    damaged.push((eval_dir, why));
                }
                todo.push((*job, cfg, Work::Evaluate(policy)));
            }
        }
    }
    experiment::prepare_out_dir(&opts.out)?;
    if recorded.is_none() {
        record.write(&opts.out)?;
    }
    // The sweep runs after the jobs, counted in the progress one constant at a time: the
    // whole of it when unsharded, this shard's part of its constants when sharded.
    let sweep_dir = opts.out.join(SWEEP_DIR);
    let sweep_todo = !grid.is_empty()
        && match opts.shard {
            None => !sweep_finished(&sweep_dir, &sweep_cfg, &grid),
            Some(shard) => {
                let cells = sweep_part_cells(&grid, shard);
                !cells.is_empty()
                    && sweep_part(&sweep_part_dir(&opts.out, shard), &sweep_cfg, &cells).is_none()
            }
        };
    let cells = match (sweep_todo, opts.shard) {
        (false, _) => 0,
        (true, None) => grid.len().pow(3),
        (true, Some(shard)) => sweep_part_cells(&grid, shard).len(),
    };
    let jobs_total = jobs.len();
    let total = jobs_total + cells;
    let evaluated = todo.iter().filter(|(_, _, w)| matches!(w, Work::Evaluate(_))).count();
    let ran = todo.len() - evaluated;
    let skipped = jobs_total - ran;
    let done = AtomicUsize::new(jobs_total - todo.len());
    progress(jobs_total - todo.len(), total);
    todo.par_iter().try_for_each(|(job, cfg, work)| {
        match work {
            Work::Run => run_job(&opts.out, job, cfg)?,
            Work::Evaluate(policy) => {
                let dir = run_dir(&opts.out, job.kind, job.seed);
                evaluate(&dir, cfg, &experiment::load_policy(policy)?)?;
            }
        }
        progress(done.fetch_add(1, Ordering::SeqCst) + 1, total);
        Ok::<(), Error>(())
    })?;
    if sweep_todo {
        let tick = || {
            progress(done.fetch_add(1, Ordering::SeqCst) + 1, total);
        };
        match opts.shard {
            None => drop(run_sweep(&sweep_dir, &sweep_cfg, &grid, true, &tick)?),
            Some(shard) => run_sweep_part(&opts.out, &sweep_cfg, &grid, shard, &tick)?,
        }
    }
    let aggregate = match opts.shard {
        Some(_) => None,
        None => Some(aggregate(&opts.out)?),
    };
    Ok(ReproduceSummary {
        jobs: jobs_total,
        ran,
        skipped,
        evaluated,
        swept: sweep_todo,
        aggregate,
        damaged,
    })
}

/// Most missing jobs a refusal of [`merge`] lists one by one.
const MERGE_LIST: usize = 20;

/// Make the figures and Table 3 of the reproduction in `dir` from its shards' run folders
/// ([`aggregate`]), running no training and no evaluation. Refused, naming what is
/// missing and the shard it belongs to, unless every job of `dir/reproduction.toml` is
/// finished with its manifest intact, of the recorded configuration, with its saved
/// policy's evaluation, and so is the sweep if the record has one (whole, or every shard's
/// part, which merge then assembles into `sweep/` as an unsharded sweep writes it), all
/// under one [`Depends`];
/// finished runs outside the job list are refused as well, since Table 3 would count them.
pub fn merge(dir: &Path) -> Result<Aggregate> {
    let record = Reproduction::read(dir)?.ok_or_else(|| {
        Error::Usage(format!(
            "{} has no {RECORD_FILE}: merge needs the job list that `pegrl reproduce` writes \
             when it starts (a reproduction made before it can be finished with an unsharded \
             `pegrl reproduce` of the same options)",
            dir.display()
        ))
    })?;
    let mut missing: Vec<String> = Vec::new();
    let mut depends: Vec<(Depends, PathBuf)> = Vec::new();
    let mut note_depends = |folder: &Path| {
        if let Some(m) = manifest::manifest(folder)
            && !depends.iter().any(|(d, _)| *d == m.depends)
        {
            depends.push((m.depends, folder.to_path_buf()));
        }
    };
    for (position, job) in record.jobs().iter().enumerate() {
        let shard = position % record.shards.max(1) + 1;
        let run = run_dir(dir, job.kind, job.seed);
        let name = format!("{}/seed-{}", job.kind, job.seed);
        let why = if !run.is_dir() {
            Some("missing (no folder)".to_string())
        } else if !run.join(files::DONE).is_file() {
            Some("unfinished (no DONE: still running, or killed)".to_string())
        } else if let Some(why) = manifest::damage(&run) {
            Some(format!("damaged: {why}"))
        } else {
            note_depends(&run);
            let config = ExperimentConfig::load(&run.join(files::CONFIG))?;
            let eval = run.join(files::EVAL_DIR);
            if record.config_sha256.get(job.kind.name()) != Some(&config_hash(&config))
                || config.run.seed != job.seed
            {
                Some("of another configuration than the record's".to_string())
            } else if job.kind.learns() && report::evaluation_of(&eval, &config).is_none() {
                Some("its saved policy's evaluation (eval/) is missing or unfinished".to_string())
            } else if job.kind.learns()
                && let Some(why) = manifest::damage(&eval)
            {
                Some(format!("eval/ damaged: {why}"))
            } else {
                None
            }
        };
        if let Some(why) = why {
            missing.push(format!("shard {shard}/{}: {name}: {why}", record.shards));
        }
    }
    // The sweep: whole already (an unsharded pass ran it), or assembled from its parts.
    let mut assemble: Option<(ExperimentConfig, Vec<sweep::SweepRow>)> = None;
    if !record.sweep_grid.is_empty() {
        let sweep_dir = dir.join(SWEEP_DIR);
        let recorded = record.config_sha256.get(SWEEP_DIR);
        let of_record = |folder: &Path| {
            ExperimentConfig::load(&folder.join(files::CONFIG))
                .ok()
                .filter(|c| recorded == Some(&manifest::sha256_hex(c.to_toml().as_bytes())))
        };
        let whole = sweep_dir.join(files::DONE).is_file()
            && manifest::damage(&sweep_dir).is_none()
            && of_record(&sweep_dir).is_some();
        if whole {
            note_depends(&sweep_dir);
        } else {
            let mut rows = Vec::new();
            let mut config = None;
            for index in 1..=record.shards.max(1) {
                let shard = Shard { index, count: record.shards.max(1) };
                let cells = sweep_part_cells(&record.sweep_grid, shard);
                if cells.is_empty() {
                    continue;
                }
                let part = sweep_part_dir(dir, shard);
                let found =
                    of_record(&part).and_then(|c| sweep_part(&part, &c, &cells).map(|r| (c, r)));
                match found {
                    Some((c, r)) => {
                        note_depends(&part);
                        rows.extend(r);
                        config = Some(c);
                    }
                    None => missing.push(format!(
                        "shard {shard}: {SWEEP_SHARDS_DIR}/{}-of-{}/ (its {} constants of the \
                         sweep): missing, unfinished, damaged or of another configuration",
                        shard.index,
                        shard.count,
                        cells.len()
                    )),
                }
            }
            if let Some(c) = config {
                // Back in the order of the whole grid, as an unsharded sweep writes them.
                let order = sweep::cells(&record.sweep_grid);
                rows.sort_by_key(|r| order.iter().position(|k| *k == r.stiffness()));
                assemble = Some((c, rows));
            }
        }
    }
    let expected: std::collections::BTreeSet<(ExperimentKind, u64)> =
        record.jobs().iter().map(|j| (j.kind, j.seed)).collect();
    for (kind, runs) in report::read_runs(dir).unwrap_or_default() {
        for r in runs {
            if !expected.contains(&(kind, r.seed)) {
                missing.push(format!(
                    "{}: a finished run outside the job list, which Table 3 would count",
                    r.path.display()
                ));
            }
        }
    }
    if depends.len() > 1 {
        let list: Vec<String> =
            depends.iter().map(|(d, p)| format!("{d} (e.g. {})", p.display())).collect();
        missing
            .push(format!("the shards ran under different dependency sets: {}", list.join("; ")));
    }
    if !missing.is_empty() {
        let n = missing.len();
        let mut lines: Vec<String> = missing.into_iter().take(MERGE_LIST).collect();
        if n > MERGE_LIST {
            lines.push(format!("… and {} more", n - MERGE_LIST));
        }
        return Err(Error::Usage(format!(
            "{}: cannot merge, {n} of the recorded jobs are not finished and intact \
             (merge runs nothing; rerun the shards named, e.g. `pegrl reproduce --shard I/N` \
             with the options of {RECORD_FILE}):\n  - {}",
            dir.display(),
            lines.join("\n  - ")
        )));
    }
    if let Some((cfg, rows)) = assemble {
        let sweep_dir = dir.join(SWEEP_DIR);
        manifest::claim(&sweep_dir, FolderKind::Sweep, true, None)?;
        crate::io::write_atomic(&sweep_dir.join(files::CONFIG), cfg.to_toml().as_bytes())?;
        sweep::write(&sweep_dir, &rows)?;
        manifest::write(&sweep_dir, FolderKind::Sweep, None)?;
    }
    aggregate(dir)
}

/// Draw the figures and write Table 3 from every finished run under `out` (whichever shard
/// wrote it): `figures/aggregate-<exp>`, `figures/trajectory-<exp>` (last episode of the
/// lowest seed), `figures/fig11-gravity-compensation` with `calibration.csv` (default sensor
/// and calibration, seed [`CALIBRATION_SEED`]), `table3.md` and `table3.csv`.
pub fn aggregate(out: &Path) -> Result<Aggregate> {
    let runs = report::read_runs(out)?;
    let fig_dir = out.join(FIGURES_DIR);
    create_dir_all(&fig_dir)?;
    // Only the aggregation writes here, so the temporary files of a killed one are its own.
    remove_stale_temporaries(&fig_dir);
    remove_stale_temporaries(out);
    let mut figures = Vec::new();
    for (&kind, folders) in &runs {
        let Some(first) = folders.first() else { continue };
        let success_depth = first.config.task.success_depth_mm;
        let series: Vec<_> = folders.iter().map(|r| r.episodes.clone()).collect();
        let stem = fig_dir.join(format!("aggregate-{kind}"));
        let title = format!("{} — mean of {} seeds", kind.figure_title(), folders.len());
        let mut rng = bootstrap_rng(FIGURE_STREAM + kind_index(kind));
        plot::aggregate_figure_with_success_depth(&series, &title, &stem, success_depth, &mut rng)?;
        figures.push(stem);

        let steps = experiment::read_steps(&first.path.join(files::STEPS))?;
        if let Some(last) = steps.last().map(|s| s.episode) {
            let episode: Vec<_> = steps.into_iter().filter(|s| s.episode == last).collect();
            let stem = fig_dir.join(format!("trajectory-{kind}"));
            let title = format!("{} — seed {}, episode {last}", kind.figure_title(), first.seed);
            plot::trajectory_figure_with_success_depth(&episode, &title, &stem, success_depth)?;
            figures.push(stem);
        }
    }
    let calibration =
        run_calibration(&SensorConfig::default(), &CalibrationConfig::default(), CALIBRATION_SEED)?;
    let calibration_csv = out.join(CALIBRATION_CSV);
    calibration.write_csv(&calibration_csv)?;
    let force = |w: &[f64; 6]| [w[0], w[1], w[2]];
    let raw: Vec<[f64; 3]> = calibration.raw.iter().map(force).collect();
    let compensated: Vec<[f64; 3]> = calibration.compensated.iter().map(force).collect();
    let stem = fig_dir.join(FIG11_STEM);
    plot::calibration_figure(
        &raw,
        &compensated,
        "Fig. 11: gravity compensation of the F/T sensor",
        &stem,
    )?;
    figures.push(stem);

    let summaries = runs
        .iter()
        .map(|(&k, folders)| (k, folders.iter().map(report::RunSummary::of_folder).collect()))
        .collect();
    let baseline = report::Baseline::read(out)?;
    if let Some(b) = &baseline {
        b.check_matches(&runs)?;
    }
    let table = Table3::from_summaries(&summaries).with_baseline(baseline);
    let table_files = table.write(out)?;
    Ok(Aggregate { figures, calibration_csv, table_files, table })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parses_and_rejects() {
        assert_eq!("2/3".parse::<Shard>().unwrap(), Shard { index: 2, count: 3 });
        assert_eq!(" 1 / 1 ".trim().parse::<Shard>().unwrap(), Shard { index: 1, count: 1 });
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "1/2/3", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("1 ≤ I ≤ N") && e.contains(&format!("`{bad}`")), "{bad}: {e}");
        }
    }

    #[test]
    fn a_slurm_array_numbers_the_shards_from_its_first_task() {
        fn env<'a>(vars: &'a [(&str, &str)]) -> impl Fn(&str) -> Option<String> + 'a {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        }
        let zero_based = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ];
        assert_eq!(Shard::from_slurm(env(&zero_based)), Ok(Shard { index: 1, count: 8 }));
        let last = [("SLURM_ARRAY_TASK_ID", "8"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        assert_eq!(Shard::from_slurm(env(&last)), Ok(Shard { index: 8, count: 8 }));
        let beyond = [("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        assert!(Shard::from_slurm(env(&beyond)).is_err());
        let below = [("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        let e = Shard::from_slurm(env(&below)).unwrap_err();
        assert!(e.contains("got SLURM_ARRAY_TASK_ID 0, MIN 1"), "one space, no indentation: {e}");
        let alone = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "1"),
        ];
        assert!(Shard::from_slurm(env(&alone)).unwrap_err().contains("--shard 3/N"));
    }

    #[test]
    fn shards_partition_the_jobs_in_order() {
        let mut opts = ReproduceOptions::new("x");
        opts.seeds = 4;
        opts.experiments =
            vec![ExperimentKind::Sarsa, ExperimentKind::Constant, ExperimentKind::Sarsa];
        let all = all_jobs(&opts);
        // ALL order regardless of the order given, duplicates once.
        assert_eq!(all.len(), 8);
        assert_eq!(all[0], Job { kind: ExperimentKind::Constant, seed: 1 });
        assert_eq!(all[7], Job { kind: ExperimentKind::Sarsa, seed: 4 });
        let mut union = Vec::new();
        for i in 1..=3 {
            opts.shard = Some(Shard::new(i, 3).unwrap());
            let part = jobs(&opts);
            assert_eq!(part.len(), if i < 3 { 3 } else { 2 });
            union.extend(part);
        }
        union.sort_by_key(|j| all.iter().position(|a| a == j).unwrap());
        assert_eq!(union, all);
    }

    #[test]
    fn options_validate() {
        let mut o = ReproduceOptions::new("x");
        assert!(o.validate().is_ok());
        o.seeds = 0;
        assert!(o.validate().unwrap_err().to_string().contains("--seeds"));
        o.seeds = 2;
        o.episodes = Some(0);
        assert!(o.validate().unwrap_err().to_string().contains("--episodes"));
        o.episodes = None;
        o.experiments.clear();
        assert!(o.validate().is_err());
    }
}
