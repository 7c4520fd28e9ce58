//! Table 3, read from run folders.
//!
//! A reproduction folder holds one run folder per experiment and seed,
//! `DIR/<experiment>/seed-<k>/` (see [`crate::experiment::write_run`]). [`read_runs`] reads
//! every such folder that has its `DONE` marker, whichever process or shard wrote it, so
//! merging the folders of several shards needs no step of its own.
//!
//! Per run, [`RunSummary`] condenses the episodes with the one convergence definition of
//! docs/model.md §5 ([`ConvergenceRule`]), read strictly: a run whose first qualifying episode is
//! the trivial last window (k = n − window + 1, where the only window compares with itself)
//! has not demonstrably converged and counts as not converged. [`Table3`] aggregates the
//! runs per experiment (means with 95 % percentile bootstrap intervals, medians and IQR over
//! seeds) and sets the paper's rows beside ours. The regression guard built on the same
//! summaries is [`mod@crate::report::check`].

use crate::error::{Error, Result};
use crate::experiment::record::EpisodeRecord;
use crate::experiment::sweep::{self, SweepRow};
use crate::experiment::{self, EVAL_EPISODES, ExperimentConfig, ExperimentKind, files};
use crate::io::write_atomic;
use crate::report::stats::{ConvergenceRule, bootstrap_ci, mean, median, quantile};
use crate::seeding::{self, Stream};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of Table 3 as Markdown in a reproduction folder.
pub const TABLE3_MD: &str = "table3.md";

/// File name of Table 3 as CSV in a reproduction folder.
pub const TABLE3_CSV: &str = "table3.csv";

/// Bootstrap resamples behind every interval of Table 3.
pub const TABLE_RESAMPLES: usize = 2000;

/// Confidence of every interval of Table 3.
pub const TABLE_CONFIDENCE: f64 = 0.95;

/// The generator of bootstrap stream `purpose` ([`Stream::Bootstrap`] of run seed 0). Each
/// table cell and figure has its own `purpose`, so adding one never shifts the others.
pub fn bootstrap_rng(purpose: u64) -> seeding::Rng {
    seeding::rng(0, Stream::Bootstrap, purpose)
}

/// Position of `kind` in [`ExperimentKind::ALL`], for stream indices.
pub(crate) fn kind_index(kind: ExperimentKind) -> u64 {
    ExperimentKind::ALL.iter().position(|&k| k == kind).unwrap_or(0) as u64
}

/// The run folder of `kind` and `seed` inside a reproduction folder `dir`:
/// `dir/<experiment>/seed-<seed>`.
pub fn run_dir(dir: &Path, kind: ExperimentKind, seed: u64) -> PathBuf {
    dir.join(kind.name()).join(format!("seed-{seed}"))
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
    /// The episodes of its saved policy's evaluation (`eval/`, written by `pegrl
    /// reproduce` for every learning run), as [`evaluation_of`] reads them.
    pub evaluation: Option<Vec<EpisodeRecord>>,
    /// The method's name for Table 3 from the folder's `method.toml` (`label = "…"`), which
    /// runs written by other tools carry (e.g. `pegrl.RunRecorder` for Stable-Baselines3).
    pub label: Option<String>,
}

/// File a run folder may hold to name its method in Table 3.
pub const METHOD_FILE: &str = "method.toml";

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

/// Every finished run folder (`DONE` present) under `dir`, per experiment, by seed. Folders
/// without `DONE` (interrupted runs) are left out; experiments without a finished run have
/// no entry. A folder whose `config.toml` names another experiment or seed than its place
/// is an error, and so are runs of one experiment that differ in anything but the seed,
/// since one row of Table 3 must not mix configurations.
pub fn read_runs(dir: &Path) -> Result<BTreeMap<ExperimentKind, Vec<RunFolder>>> {
    if !dir.is_dir() {
        return Err(Error::io(
            dir,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such reproduction folder"),
        ));
    }
    let mut all = BTreeMap::new();
    for kind in ExperimentKind::ALL {
        let exp_dir = dir.join(kind.name());
        if !exp_dir.is_dir() {
            continue;
        }
        let mut runs = Vec::new();
        for entry in std::fs::read_dir(&exp_dir).map_err(|e| Error::io(&exp_dir, e))? {
            let entry = entry.map_err(|e| Error::io(&exp_dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(seed) = name.strip_prefix("seed-").and_then(|s| s.parse::<u64>().ok()) else {
                continue;
            };
            let path = entry.path();
            if !path.join(files::DONE).is_file() {
                continue;
            }
            let config = ExperimentConfig::load(&path.join(files::CONFIG))?;
            if config.run.experiment != kind || config.run.seed != seed {
                return Err(Error::format(
                    path.join(files::CONFIG),
                    format!(
                        "holds experiment `{}` seed {}, but its folder says `{kind}` seed {seed}",
                        config.run.experiment, config.run.seed
                    ),
                ));
            }
            let episodes = experiment::read_episodes(&path.join(files::EPISODES))?;
            let evaluation = evaluation_of(&path.join(files::EVAL_DIR), &config);
            let label = method_label(&path)?;
            runs.push(RunFolder { seed, path, config, episodes, evaluation, label });
        }
        runs.sort_by_key(|r| r.seed);
        if let Some(first) = runs.first() {
            let reference = &first.config;
            for r in &runs[1..] {
                let mut same_seed = r.config.clone();
                same_seed.run.seed = reference.run.seed;
                if r.label != first.label {
                    return Err(Error::Other(format!(
                        "{} and {} name different methods ({METHOD_FILE}): a row of Table 3 is \
                         one method",
                        first.path.display(),
                        r.path.display()
                    )));
                }
                if same_seed != *reference {
                    return Err(Error::Other(format!(
                        "{} and {} differ in more than the seed: a row of Table 3 must not mix \
                         configurations (remove one, or use another folder)",
                        first.path.display(),
                        r.path.display()
                    )));
                }
            }
            all.insert(kind, runs);
        }
    }
    Ok(all)
}

/// The episodes of the evaluation folder `dir` if it is the default evaluation of the run
/// configured by `run`: finished (`DONE`), under [`experiment::eval_config`] of the run
/// (its task, [`EVAL_EPISODES`] episodes, the evaluation seed) and holding that many
/// episodes. Anything else is not this run's evaluation and gives `None`: an unfinished
/// one, one that `pegrl eval` wrote over it with another seed, start distribution or
/// episode count, or unreadable files. `pegrl reproduce` evaluates such a run again.
pub fn evaluation_of(dir: &Path, run: &ExperimentConfig) -> Option<Vec<EpisodeRecord>> {
    if !dir.join(files::DONE).is_file() {
        return None;
    }
    let config = ExperimentConfig::load(&dir.join(files::CONFIG)).ok()?;
    if config != experiment::eval_config(run) {
        return None;
    }
    let episodes = experiment::read_episodes(&dir.join(files::EPISODES)).ok()?;
    (episodes.len() == EVAL_EPISODES).then_some(episodes)
}

/// What one run contributes to Table 3 and to the check.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// The run's seed.
    pub seed: u64,
    /// Episodes of the run.
    pub episodes: usize,
    /// Clearance D − d of the run's geometry, mm.
    pub clearance_mm: f64,
    /// The converged episode (1-based) under the strict reading: `None` if the rule is never
    /// met, or met only at the trivial last window (see the module documentation).
    pub converged_episode: Option<usize>,
    /// The converged episode as the rule gives it, the trivial last window included.
    pub rule_episode: Option<usize>,
    /// Mean adjustment steps over the last `window` episodes (the reference of the rule):
    /// the adjustment steps after convergence.
    pub steps_after_convergence: f64,
    /// Median adjustment steps over all episodes.
    pub median_steps: f64,
    /// Fraction of the episodes from the converged episode on that succeeded; `None` when
    /// the run did not converge.
    pub success_from_converged: Option<f64>,
    /// Fraction of all episodes that succeeded.
    pub success_rate: f64,
    /// Mean cumulative reward over the last `window` episodes.
    pub reward_after: f64,
    /// Fraction of the episodes of the saved policy's evaluation that succeeded; `None`
    /// without an evaluation (no policy, or a folder written before evaluations were).
    pub policy_success: Option<f64>,
    /// The method's name from the folder's `method.toml`, if any.
    pub label: Option<String>,
    /// Mean cumulative reward of the saved policy's evaluation; `None` without one.
    pub policy_reward: Option<f64>,
    /// Mean adjustment steps of the saved policy's evaluation; `None` without one.
    pub policy_steps: Option<f64>,
    /// DDPG: the episode (1-based) by whose end the replay memory was full, one transition
    /// per adjustment step (paper §3.5: "approximately 14 episodes needed to fill the memory
    /// pool"); `None` for other experiments or a memory that never filled.
    pub memory_full_episode: Option<usize>,
}

impl RunSummary {
    /// Summarise one run's episodes under `rule`. `clearance_mm` comes from its geometry.
    pub fn of(
        seed: u64,
        episodes: &[EpisodeRecord],
        clearance_mm: f64,
        rule: &ConvergenceRule,
    ) -> Self {
        let n = episodes.len();
        let rule_episode = rule.converged_episode_of(episodes);
        let trivial = n + 1 - rule.window.min(n);
        let converged_episode = rule_episode.filter(|&k| k < trivial);
        let tail = &episodes[n - rule.window.min(n)..];
        let steps: Vec<f64> = episodes.iter().map(|r| r.steps as f64).collect();
        let successes = |rs: &[EpisodeRecord]| {
            if rs.is_empty() {
                f64::NAN
            } else {
                rs.iter().filter(|r| r.success).count() as f64 / rs.len() as f64
            }
        };
        RunSummary {
            seed,
            episodes: n,
            clearance_mm,
            converged_episode,
            rule_episode,
            steps_after_convergence: mean(&tail.iter().map(|r| r.steps as f64).collect::<Vec<_>>()),
            median_steps: median(&steps),
            success_from_converged: converged_episode.map(|k| successes(&episodes[k - 1..])),
            success_rate: successes(episodes),
            reward_after: mean(&tail.iter().map(|r| r.reward).collect::<Vec<_>>()),
            policy_success: None,
            policy_reward: None,
            policy_steps: None,
            label: None,
            memory_full_episode: None,
        }
    }

    /// The same summary with the episode by which a replay memory of `capacity`
    /// transitions was full, one transition stored per adjustment step.
    pub fn with_memory(self, episodes: &[EpisodeRecord], capacity: usize) -> Self {
        let mut stored = 0;
        let full = episodes.iter().position(|r| {
            stored += r.steps;
            stored >= capacity
        });
        RunSummary { memory_full_episode: full.map(|i| i + 1), ..self }
    }

    /// The same summary with the success rate of the saved policy's evaluation.
    pub fn with_evaluation(self, evaluation: &[EpisodeRecord]) -> Self {
        let ok = evaluation.iter().filter(|r| r.success).count();
        let rate =
            if evaluation.is_empty() { f64::NAN } else { ok as f64 / evaluation.len() as f64 };
        let n = evaluation.len() as f64;
        let reward = evaluation.iter().map(|r| r.reward).sum::<f64>() / n;
        let steps = evaluation.iter().map(|r| r.steps as f64).sum::<f64>() / n;
        RunSummary {
            policy_success: Some(rate),
            policy_reward: Some(reward),
            policy_steps: Some(steps),
            ..self
        }
    }

    /// Summarise a run folder under the default rule (docs/model.md §5).
    pub fn of_folder(run: &RunFolder) -> Self {
        let summary = RunSummary::of(
            run.seed,
            &run.episodes,
            run.config.geometry.clearance_mm(),
            &ConvergenceRule::default(),
        );
        let summary = match &run.evaluation {
            Some(evaluation) => summary.with_evaluation(evaluation),
            None => summary,
        };
        let summary = RunSummary { label: run.label.clone(), ..summary };
        match run.config.run.experiment {
            ExperimentKind::Ddpg => summary.with_memory(&run.episodes, run.config.ddpg.memory_size),
            _ => summary,
        }
    }

    /// Whether the rule was met only at the trivial last window (counted as not converged).
    pub fn converged_only_trivially(&self) -> bool {
        self.rule_episode.is_some() && self.converged_episode.is_none()
    }
}

/// [`RunSummary`] of every finished run under `dir`, per experiment, by seed.
pub fn collect(dir: &Path) -> Result<BTreeMap<ExperimentKind, Vec<RunSummary>>> {
    Ok(read_runs(dir)?
        .into_iter()
        .map(|(kind, runs)| (kind, runs.iter().map(RunSummary::of_folder).collect()))
        .collect())
}

/// A mean with its 95 % percentile bootstrap interval (NaN where none can be formed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The mean over seeds.
    pub mean: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end of the interval.
    pub hi: f64,
}

impl Estimate {
    /// The mean of `sample` with its bootstrap interval drawn from stream `purpose`.
    fn of(sample: &[f64], purpose: u64) -> Self {
        let (lo, hi) = bootstrap_ci(
            sample,
            mean,
            TABLE_RESAMPLES,
            TABLE_CONFIDENCE,
            &mut bootstrap_rng(purpose),
        )
        .unwrap_or((f64::NAN, f64::NAN));
        Estimate { mean: mean(sample), lo, hi }
    }
}

/// The `q` quantile (as in [`quantile`]) of converged episodes, a run that never converged
/// counting as +∞; NaN for no runs.
///
/// Interpolating with ∞ directly gives ∞ − ∞ = NaN between two censored runs, so censored
/// runs enter as a finite stand-in above every real episode, and any result above the
/// largest real episode (it involved a censored run) is reported as ∞.
pub(crate) fn censored_quantile(episodes: &[Option<usize>], q: f64) -> f64 {
    const CENSORED: f64 = 1e300;
    let values: Vec<f64> = episodes.iter().map(|e| e.map_or(CENSORED, |k| k as f64)).collect();
    let largest = episodes.iter().flatten().max().map_or(0.0, |&k| k as f64);
    let v = quantile(&values, q);
    if v > largest { f64::INFINITY } else { v }
}

/// Our row of Table 3: one experiment over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct OurRow {
    /// The experiment.
    pub experiment: ExperimentKind,
    /// Clearance D − d, mm.
    pub clearance_mm: f64,
    /// Seeds (finished runs).
    pub seeds: usize,
    /// Seeds whose run converged (strict reading).
    pub converged_seeds: usize,
    /// Seeds whose run met the rule only at the trivial last window.
    pub trivially_converged_seeds: usize,
    /// Median over seeds of the converged episode, a seed that never converged counting as
    /// +∞ (so the median is ∞ when fewer than half converged).
    pub episodes_to_converge_median: f64,
    /// 0.25 quantile of the same (∞ counted likewise).
    pub episodes_to_converge_q1: f64,
    /// 0.75 quantile of the same.
    pub episodes_to_converge_q3: f64,
    /// Adjustment steps after convergence (mean of the last 5 episodes), over all seeds.
    pub steps_after_convergence: Estimate,
    /// Success rate over all episodes, over all seeds.
    pub success_rate: Estimate,
    /// Success rate from the converged episode on, over the converged seeds only (NaN when
    /// none converged).
    pub success_after_convergence: Estimate,
    /// Cumulative reward after convergence (mean of the last 5 episodes), over all seeds.
    pub reward_after_convergence: Estimate,
    /// Success rate of the saved policy run greedily (`eval/`), over the seeds that have
    /// one (NaN when none has: no policy, or runs written before evaluations were).
    pub policy_success: Estimate,
    /// Mean cumulative reward of the saved policy run greedily, over the seeds with an
    /// evaluation.
    pub policy_reward: Estimate,
    /// Mean adjustment steps of the same.
    pub policy_steps: Estimate,
    /// Seeds whose run has its saved policy's default evaluation.
    pub evaluated_seeds: usize,
    /// The method's name from the runs' `method.toml`; ours when `None`.
    pub label: Option<String>,
    /// The seeds, ascending.
    pub seed_list: Vec<u64>,
}

impl OurRow {
    /// The row's method name: its runs' `method.toml` label, else ours.
    pub fn method(&self) -> &str {
        self.label.as_deref().unwrap_or(our_method(self.experiment))
    }

    /// Aggregate the summaries of one experiment's runs (at least one).
    pub fn of(experiment: ExperimentKind, runs: &[RunSummary]) -> Self {
        let stream = |cell: u64| kind_index(experiment) * 100 + cell;
        let field = |f: fn(&RunSummary) -> f64| runs.iter().map(f).collect::<Vec<f64>>();
        let to_converge: Vec<Option<usize>> = runs.iter().map(|r| r.converged_episode).collect();
        let after: Vec<f64> = runs.iter().filter_map(|r| r.success_from_converged).collect();
        let evaluated: Vec<f64> = runs.iter().filter_map(|r| r.policy_success).collect();
        OurRow {
            experiment,
            clearance_mm: runs.first().map_or(f64::NAN, |r| r.clearance_mm),
            seeds: runs.len(),
            converged_seeds: runs.iter().filter(|r| r.converged_episode.is_some()).count(),
            trivially_converged_seeds: runs.iter().filter(|r| r.converged_only_trivially()).count(),
            episodes_to_converge_median: censored_quantile(&to_converge, 0.5),
            episodes_to_converge_q1: censored_quantile(&to_converge, 0.25),
            episodes_to_converge_q3: censored_quantile(&to_converge, 0.75),
            steps_after_convergence: Estimate::of(&field(|r| r.steps_after_convergence), stream(1)),
            success_rate: Estimate::of(&field(|r| r.success_rate), stream(2)),
            success_after_convergence: Estimate::of(&after, stream(3)),
            reward_after_convergence: Estimate::of(&field(|r| r.reward_after), stream(4)),
            policy_success: Estimate::of(&evaluated, stream(5)),
            policy_reward: Estimate::of(
                &runs.iter().filter_map(|r| r.policy_reward).collect::<Vec<_>>(),
                stream(6),
            ),
            policy_steps: Estimate::of(
                &runs.iter().filter_map(|r| r.policy_steps).collect::<Vec<_>>(),
                stream(7),
            ),
            evaluated_seeds: evaluated.len(),
            label: runs.first().and_then(|r| r.label.clone()),
            seed_list: runs.iter().map(|r| r.seed).collect(),
        }
    }
}

/// A row of Table 3 as the paper reports it. Ranges are `(low, high)`, a single value has
/// low = high; `None` where the paper gives no number.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperRow {
    /// The method, as the paper names it.
    pub method: &'static str,
    /// Our experiment it corresponds to, if any (the references \[13\], \[15\] have none).
    pub experiment: Option<ExperimentKind>,
    /// Clearance, mm.
    pub clearance_mm: f64,
    /// Episodes to converge.
    pub episodes_to_converge: Option<f64>,
    /// Adjustment steps after convergence.
    pub steps: Option<(f64, f64)>,
    /// Success rate (fraction) of the trained or fixed controller.
    pub success: Option<(f64, f64)>,
    /// Cumulative reward per episode after convergence (read off the paper's figures).
    pub reward: Option<f64>,
    /// What the paper says where it gives words instead of numbers.
    pub note: &'static str,
}

/// The paper's rows (Table 3 and the text of §3.2–3.5; docs/model.md §5).
pub fn paper_rows() -> Vec<PaperRow> {
    use ExperimentKind::*;
    vec![
        PaperRow {
            method: "Position control (paper)",
            experiment: Some(Position),
            clearance_mm: 3.0,
            episodes_to_converge: None,
            steps: None,
            success: None,
            reward: None,
            note: "failures in the first 3 steps, no convergence, very low success, reward oscillating",
        },
        PaperRow {
            method: "Fuzzy control (paper)",
            experiment: Some(Fuzzy),
            clearance_mm: 3.0,
            episodes_to_converge: None,
            steps: Some((16.0, 16.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-10.0),
            note: "no learning; steps and reward approximate (Fig. 8)",
        },
        PaperRow {
            method: "Fuzzy SARSA (paper)",
            experiment: Some(Sarsa),
            clearance_mm: 3.0,
            episodes_to_converge: Some(23.0),
            steps: Some((7.0, 8.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-2.8),
            note: "Table 3; the text says convergence begins at the 6th episode; reward approximate (Fig. 9)",
        },
        PaperRow {
            method: "Fuzzy DDPG (paper)",
            experiment: Some(Ddpg),
            clearance_mm: 3.0,
            episodes_to_converge: Some(25.0),
            steps: Some((7.0, 8.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-0.2),
            note: "Table 3; replay memory fills in about 14 episodes; reward approximate (Fig. 12)",
        },
        PaperRow {
            method: "Fuzzy Q-learning [13]",
            experiment: None,
            clearance_mm: 1.0,
            episodes_to_converge: Some(160.0),
            steps: Some((26.0, 26.0)),
            success: Some((1.0, 1.0)),
            reward: None,
            note: "reference method of Table 3",
        },
        PaperRow {
            method: "PPO, asymmetric impedance [15]",
            experiment: None,
            clearance_mm: 2.5,
            episodes_to_converge: None,
            steps: None,
            success: Some((0.79, 0.94)),
            reward: None,
            note: "reference method of Table 3",
        },
    ]
}

/// Table 3: our rows, the paper's rows beside them, and the definition it rests on.
#[derive(Debug, Clone, PartialEq)]
pub struct Table3 {
    /// Our rows, in the order of [`ExperimentKind::ALL`].
    pub ours: Vec<OurRow>,
    /// The paper's rows.
    pub paper: Vec<PaperRow>,
    /// The convergence definition used.
    pub rule: ConvergenceRule,
    /// The constant-stiffness sweep on the held-out start poses, when the folder has one.
    pub baseline: Option<Baseline>,
}

/// The honest baseline of Table 3: the best constant stiffnesses of the sweep
/// (`<dir>/sweep/`, [`crate::experiment::sweep`]), on the start poses of every saved policy's
/// evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The best constant of the whole grid (K1, K2, K3 free): DDPG's comparison.
    pub best: SweepRow,
    /// The best constant with one stiffness on every axis: SARSA's comparison (its action).
    pub best_uniform: SweepRow,
    /// Constants swept.
    pub constants: usize,
    /// Episodes per constant.
    pub episodes: usize,
    /// The stiffness grid.
    pub grid: Vec<f64>,
    /// The sweep's configuration (task and physics of every constant, its seed), when it
    /// was read from a sweep folder.
    pub config: Option<ExperimentConfig>,
}

impl Baseline {
    /// The baseline of the sweep in `dir/sweep/`, if it is finished; an unreadable
    /// `sweep.csv` under a `DONE` is an error.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let sweep_dir = dir.join(crate::experiment::reproduce::SWEEP_DIR);
        if !sweep_dir.join(files::DONE).is_file() {
            return Ok(None);
        }
        let rows = sweep::read_csv(&sweep_dir.join(sweep::SWEEP_CSV))?;
        let config = ExperimentConfig::load(&sweep_dir.join(files::CONFIG))?;
        Ok(Self::of(&rows).map(|b| Baseline { config: Some(config), ..b }))
    }

    /// Refuse a sweep whose task or physics differ from the runs it is compared with (all
    /// but the run section, the constant's own stiffness and the learners' settings).
    pub fn check_matches(&self, runs: &BTreeMap<ExperimentKind, Vec<RunFolder>>) -> Result<()> {
        let Some(sweep) = &self.config else { return Ok(()) };
        for folders in runs.values() {
            let Some(run) = folders.first() else { continue };
            if run.config.env_config() != sweep.env_config() {
                return Err(Error::Other(format!(
                    "the sweep in {} ran under another task or physics than the run {}: \
                     it cannot be their baseline (run the sweep again, or remove it)",
                    crate::experiment::reproduce::SWEEP_DIR,
                    run.path.display()
                )));
            }
        }
        Ok(())
    }

    /// The baseline of sweep rows (none for no rows).
    pub fn of(rows: &[SweepRow]) -> Option<Self> {
        let best = sweep::best(rows)?.clone();
        let best_uniform = sweep::best(rows.iter().filter(|r| r.is_uniform()))?.clone();
        Some(Baseline {
            best,
            best_uniform,
            constants: rows.len(),
            episodes: rows[0].episodes,
            grid: sweep::grid_of(rows),
            config: None,
        })
    }

    /// The seed of the sweep's start poses, when its configuration is known.
    pub fn seed(&self) -> Option<u64> {
        self.config.as_ref().map(|c| c.run.seed)
    }

    /// The comparison constant of `kind`'s saved policy: the best uniform one for SARSA
    /// (one stiffness on every axis, as its action), the best of the grid otherwise.
    pub fn for_experiment(&self, kind: ExperimentKind) -> &SweepRow {
        match kind {
            ExperimentKind::Sarsa => &self.best_uniform,
            _ => &self.best,
        }
    }
}

/// The line `pegrl compare` prints after Table 3 when `dir` holds a robustness table.
pub fn robustness_pointer(dir: &Path) -> Option<String> {
    let md = crate::report::robustness::md_path(dir);
    md.is_file().then(|| {
        format!(
            // The path on its own line: a compact table on a terminal keeps to its width.
            "Robustness under shifted starts and physics, with the paper's claims:\n{}",
            md.display()
        )
    })
}

/// Refuse a reproduction folder `dir` in which `found` finished runs were found (none).
pub fn require_runs(dir: &Path, found: usize) -> Result<()> {
    if found > 0 {
        return Ok(());
    }
    let names: Vec<&str> = ExperimentKind::ALL.iter().map(|k| k.name()).collect();
    Err(Error::Other(format!(
        "{}: no finished run: looked for <experiment>/seed-<k>/ folders holding a `{}` marker, \
         <experiment> one of {} (is this a reproduction folder, and has it finished?)",
        dir.display(),
        files::DONE,
        names.join(", ")
    )))
}

/// Table 3 from the finished run folders under `dir` (all seeds found, shards merged). A
/// folder without any finished run is an error.
pub fn table3(dir: &Path) -> Result<Table3> {
    let runs = read_runs(dir)?;
    require_runs(dir, runs.values().map(Vec::len).sum())?;
    let baseline = Baseline::read(dir)?;
    if let Some(b) = &baseline {
        b.check_matches(&runs)?;
    }
    let summaries =
        runs.iter().map(|(&k, f)| (k, f.iter().map(RunSummary::of_folder).collect())).collect();
    Ok(Table3::from_summaries(&summaries).with_baseline(baseline))
}

/// `text` broken into lines of at most `width` characters, at spaces (a longer word keeps
/// its own line).
fn wrap(text: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = 0;
    for word in text.split_whitespace() {
        let n = word.chars().count();
        if line > 0 && line + 1 + n > width {
            out.push('\n');
            line = 0;
        }
        if line > 0 {
            out.push(' ');
            line += 1;
        }
        out.push_str(word);
        line += n;
    }
    out.push('\n');
    out
}

/// A number for a table cell: `decimals` decimals, `–` for NaN, `∞` for infinity.
fn cell(x: f64, decimals: usize) -> String {
    if x.is_nan() {
        "–".into()
    } else if x.is_infinite() {
        if x > 0.0 { "∞".into() } else { "−∞".into() }
    } else {
        let s = format!("{x:.decimals$}");
        // Typographic minus, and no "−0.0".
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s.replacen('-', "−", 1)
        }
    }
}

/// Our saved-policy success cell: `mean [lo, hi]`, with `(n/N)` when only n of the N seeds
/// have an evaluation.
fn policy_cell(row: &OurRow) -> String {
    let cell = estimate_cell(&row.policy_success, 1, 100.0, " %");
    if row.evaluated_seeds > 0 && row.evaluated_seeds < row.seeds {
        format!("{cell} ({}/{})", row.evaluated_seeds, row.seeds)
    } else {
        cell
    }
}

/// `mean [lo, hi]`.
fn estimate_cell(e: &Estimate, decimals: usize, scale: f64, unit: &str) -> String {
    if e.mean.is_nan() {
        return "–".into();
    }
    let m = cell(e.mean * scale, decimals);
    if e.lo.is_nan() || e.hi.is_nan() {
        return format!("{m}{unit}");
    }
    format!("{m}{unit} [{}, {}]", cell(e.lo * scale, decimals), cell(e.hi * scale, decimals))
}

/// A paper range: `a` or `a–b`.
fn range_cell(r: Option<(f64, f64)>, decimals: usize, scale: f64, unit: &str) -> String {
    match r {
        None => "–".into(),
        Some((a, b)) if a == b => format!("{}{unit}", cell(a * scale, decimals)),
        Some((a, b)) => {
            format!("{}–{}{unit}", cell(a * scale, decimals), cell(b * scale, decimals))
        }
    }
}

/// A CSV number: shortest round-trip form, empty for NaN or none.
fn csv_num(x: Option<f64>) -> String {
    match x {
        Some(v) if !v.is_nan() => v.to_string(),
        _ => String::new(),
    }
}

/// Column names of `table3.csv`.
pub const TABLE3_CSV_HEADER: [&str; 28] = [
    "source",
    "method",
    "experiment",
    "clearance_mm",
    "seeds",
    "converged_seeds",
    "trivially_converged_seeds",
    "episodes_to_converge_median",
    "episodes_to_converge_q1",
    "episodes_to_converge_q3",
    "steps_after_convergence",
    "steps_after_convergence_lo",
    "steps_after_convergence_hi",
    "success_rate",
    "success_rate_lo",
    "success_rate_hi",
    "success_after_convergence",
    "success_after_convergence_lo",
    "success_after_convergence_hi",
    "reward_after_convergence",
    "reward_after_convergence_lo",
    "reward_after_convergence_hi",
    "policy_success",
    "policy_success_lo",
    "policy_success_hi",
    "evaluated_seeds",
    "note",
    "seed_list",
];

/// Column headers of the Markdown table. The statistic over seeds is named in the notes
/// and, for the columns a check bound reads too, in the header.
const MARKDOWN_HEADER: [&str; 8] = [
    "Method",
    "Clearance (mm)",
    "Episodes to converge, median [IQR] (seeds converged)",
    "Adjustment steps after convergence, mean",
    "Success rate, all episodes",
    "Success rate after convergence",
    "Cumulative reward after convergence",
    "Saved policy success (eval)",
];

/// The same columns, short, for a terminal.
const COMPACT_HEADER: [&str; 8] = [
    "Method",
    "Clear. (mm)",
    "Episodes to converge (median)",
    "Steps after conv. (mean)",
    "Success, all",
    "Success after conv.",
    "Reward after conv.",
    "Saved policy success",
];

/// Column headers of the honest-baseline table.
const BASELINE_HEADER: [&str; 6] =
    ["Method", "Stiffness", "Success", "Mean steps", "Mean reward", "Reward minus best constant"];

/// The method name of our row.
fn our_method(kind: ExperimentKind) -> &'static str {
    match kind {
        ExperimentKind::Constant => "Constant admittance (ours)",
        ExperimentKind::Position => "Position control (ours)",
        ExperimentKind::Fuzzy => "Fuzzy control (ours)",
        ExperimentKind::Sarsa => "Fuzzy SARSA (ours)",
        ExperimentKind::Ddpg => "Fuzzy DDPG (ours)",
    }
}

impl Table3 {
    /// The table of the given summaries (experiments with no runs are left out).
    pub fn from_summaries(runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>) -> Self {
        let ours = ExperimentKind::ALL
            .into_iter()
            .filter_map(|k| runs.get(&k).filter(|r| !r.is_empty()).map(|r| OurRow::of(k, r)))
            .collect();
        Table3 { ours, paper: paper_rows(), rule: ConvergenceRule::default(), baseline: None }
    }

    /// The same table with the sweep's baseline.
    pub fn with_baseline(self, baseline: Option<Baseline>) -> Self {
        Table3 { baseline, ..self }
    }

    /// The honest-baseline section's introduction (Markdown) and rows: each saved policy
    /// beside the best constant stiffness on the same held-out starts.
    fn baseline_rows(&self) -> Option<(String, Vec<Vec<String>>)> {
        let b = self.baseline.as_ref()?;
        let k = |r: &SweepRow| format!("[{}, {}, {}]", r.k1, r.k2, r.k3);
        let intro = format!(
            "The saved policies run greedily (`eval/`: {EVAL_EPISODES} episodes, seed {}), \
             the constants by `pegrl sweep` ({} episodes each, seed {}; {} constants \
             [K1 (x, y), K2 (z), K3 (rotation)] over the grid {:?}); the same seed gives the \
             same start poses. SARSA is compared with the best constant it could choose \
             itself (one stiffness on every axis), DDPG with the best of the whole grid. The \
             best constant is chosen on the same episodes it is scored on, which flatters it \
             a little.",
            crate::experiment::EVAL_SEED,
            b.episodes,
            b.seed().map_or("unknown".to_string(), |s| s.to_string()),
            b.constants,
            b.grid
        );
        let mut rows = Vec::new();
        for (name, r) in [
            ("Best constant admittance (ours, swept)", &b.best),
            ("Best single-stiffness constant (ours, swept)", &b.best_uniform),
        ] {
            rows.push(vec![
                name.to_string(),
                k(r),
                format!("{} %", cell(100.0 * r.success_rate, 0)),
                cell(r.mean_steps, 1),
                cell(r.mean_reward, 2),
                "–".to_string(),
            ]);
        }
        for row in self.ours.iter().filter(|r| r.evaluated_seeds > 0) {
            if !matches!(row.experiment, ExperimentKind::Sarsa | ExperimentKind::Ddpg) {
                continue;
            }
            let reference = b.for_experiment(row.experiment);
            let margin = row.policy_reward.mean - reference.mean_reward;
            rows.push(vec![
                format!("{} saved policy ({} seeds)", row.method(), row.evaluated_seeds),
                "learned".to_string(),
                estimate_cell(&row.policy_success, 0, 100.0, " %"),
                estimate_cell(&row.policy_steps, 1, 1.0, ""),
                estimate_cell(&row.policy_reward, 2, 1.0, ""),
                format!("{} vs {}", cell(margin, 2), k(reference)),
            ]);
        }
        Some((intro, rows))
    }

    /// The honest-baseline section of the Markdown.
    fn baseline_markdown(&self, out: &mut String) {
        let Some((intro, rows)) = self.baseline_rows() else { return };
        let _ =
            writeln!(out, "\n### Saved policies against the best constant stiffness\n\n{intro}\n");
        let _ = writeln!(out, "| {} |", BASELINE_HEADER.join(" | "));
        out.push_str("|---|---|---|---|---|---|\n");
        for row in rows {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
    }

    /// The cells of the main table, row by row: each of our rows followed by the paper's
    /// row for the same method, the two reference methods last.
    fn rows(&self) -> Vec<Vec<String>> {
        let paper_row = |p: &PaperRow| {
            let steps = range_cell(p.steps, 0, 1.0, "");
            let success = range_cell(p.success, 0, 100.0, " %");
            // The paper's success figures are those of the converged (or fixed) controller.
            let (all, after) = match p.experiment {
                Some(ExperimentKind::Fuzzy) => (success, "–".to_string()),
                Some(ExperimentKind::Position) => ("very low".to_string(), "–".to_string()),
                _ => ("–".to_string(), success),
            };
            let episodes = match (p.experiment, p.episodes_to_converge) {
                (_, Some(e)) => cell(e, 0),
                (Some(ExperimentKind::Position), None) => "no convergence".into(),
                (Some(ExperimentKind::Fuzzy), None) => "(no learning)".into(),
                _ => "–".into(),
            };
            let reward = match (p.experiment, p.reward) {
                (_, Some(r)) => format!("≈ {}", cell(r, 1)),
                (Some(ExperimentKind::Position), None) => "oscillating".into(),
                _ => "–".into(),
            };
            vec![
                p.method.to_string(),
                cell(p.clearance_mm, 1),
                episodes,
                steps,
                all,
                after,
                reward,
                "–".to_string(),
            ]
        };
        let mut rows = Vec::new();
        for row in &self.ours {
            let episodes = if !row.experiment.learns() {
                "(no learning)".to_string()
            } else if row.episodes_to_converge_median.is_infinite() {
                format!("not converged ({}/{})", row.converged_seeds, row.seeds)
            } else {
                format!(
                    "{} [{}–{}] ({}/{})",
                    cell(row.episodes_to_converge_median, 1),
                    cell(row.episodes_to_converge_q1, 1),
                    cell(row.episodes_to_converge_q3, 1),
                    row.converged_seeds,
                    row.seeds
                )
            };
            rows.push(vec![
                row.method().to_string(),
                cell(row.clearance_mm, 1),
                episodes,
                estimate_cell(&row.steps_after_convergence, 1, 1.0, ""),
                estimate_cell(&row.success_rate, 0, 100.0, " %"),
                estimate_cell(&row.success_after_convergence, 0, 100.0, " %"),
                estimate_cell(&row.reward_after_convergence, 2, 1.0, ""),
                policy_cell(row),
            ]);
            for p in self.paper.iter().filter(|p| p.experiment == Some(row.experiment)) {
                rows.push(paper_row(p));
            }
        }
        for p in &self.paper {
            let shown = p.experiment.is_some_and(|k| self.ours.iter().any(|r| r.experiment == k));
            if !shown {
                rows.push(paper_row(p));
            }
        }
        rows
    }

    /// The seed count line: `Seeds: 10 per method.` or each method's count.
    fn seeds_line(&self) -> String {
        let counts: Vec<usize> = self.ours.iter().map(|r| r.seeds).collect();
        if !counts.is_empty() && counts.iter().all(|&c| c == counts[0]) {
            format!("Seeds: {} per method.", counts[0])
        } else {
            let seeds: Vec<String> =
                self.ours.iter().map(|r| format!("{} {}", r.experiment, r.seeds)).collect();
            format!("Seeds: {}.", seeds.join(", "))
        }
    }

    /// The table for a terminal `width` columns wide: the same cells as [`Table3::markdown`]
    /// with short headers, wrapped to fit, and two lines of notes instead of five
    /// paragraphs (those are in `table3.md`).
    pub fn compact(&self, width: u16) -> String {
        let table = |header: &[&str], rows: Vec<Vec<String>>| {
            let mut t = comfy_table::Table::new();
            t.load_style(comfy_table::presets::UTF8_FULL_CONDENSED)
                .set_content_arrangement(comfy_table::ContentArrangement::Dynamic)
                .set_width(width)
                .set_header(header.to_vec());
            for row in rows {
                t.add_row(row);
            }
            t.trim_fmt()
        };
        let mut out = table(&COMPACT_HEADER, self.rows());
        out.push('\n');
        if let Some((_, rows)) = self.baseline_rows() {
            out.push_str("\nSaved policies against the best constant stiffness, on the same held-out starts:\n");
            out.push_str(&table(&BASELINE_HEADER, rows));
            out.push('\n');
        }
        let notes = format!(
            "Ours: mean over seeds [95 % bootstrap interval]; episodes to converge: median \
             [IQR] over seeds (seeds converged); steps and reward after convergence: the last \
             {} episodes. {}",
            self.rule.window,
            self.seeds_line()
        );
        out.push('\n');
        out.push_str(&wrap(&notes, width.into()));
        out
    }

    /// The table as Markdown: each of our rows followed by the paper's row for the same
    /// method, the two reference methods last, then the notes, the convergence definition
    /// and the seed count.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "| {} |", MARKDOWN_HEADER.join(" | "));
        out.push_str("|---|---|---|---|---|---|---|---|\n");
        for row in self.rows() {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        self.baseline_markdown(&mut out);
        let w = self.rule.window;
        out.push('\n');
        let _ = writeln!(
            out,
            "Ours: mean over seeds with its 95 % percentile bootstrap interval in brackets \
             ({TABLE_RESAMPLES} resamples). Episodes to converge: median over seeds with the \
             interquartile range, a seed that never converged counting as ∞; in parentheses the \
             seeds that converged. Adjustment steps and cumulative reward after convergence: the \
             mean of the last {w} episodes of every seed, converged or not. Success rate after \
             convergence: the episodes from the converged episode on, over the converged seeds. \
             Saved policy success: each run's saved policy run greedily, without exploration or \
             learning, for {EVAL_EPISODES} episodes from other start poses than its training's \
             (`pegrl eval`, the run's `eval/` folder), over the seeds that have one (their count \
             in parentheses when some have none)."
        );
        let trivial: usize = self.ours.iter().map(|r| r.trivially_converged_seeds).sum();
        let _ = writeln!(
            out,
            "\nA run that meets the rule only at k = n − {} (its last {w} episodes, where the \
             only window is the reference itself) counts as not converged{}.",
            w - 1,
            if trivial > 0 {
                format!(" ({trivial} run{} here)", if trivial == 1 { "" } else { "s" })
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            out,
            "\nPaper: Table 3 and §3.2–3.5; rewards read off Figs 8, 9 and 12. The paper's \
             success rates are those of the converged (or fixed) controller."
        );
        let _ = writeln!(out, "\n{}", self.rule.describe());
        let _ = writeln!(out, "\n{}", self.seeds_line());
        out
    }

    /// The table as CSV, columns [`TABLE3_CSV_HEADER`]: our rows (`source` = `ours`) then the
    /// paper's (`paper`, or `reference` for \[13\] and \[15\]). Numbers in Rust's shortest
    /// round-trip form, `inf` for an infinite episode count, empty where there is none; for
    /// the paper's rows the `_lo`/`_hi` columns hold a reported range, not an interval.
    pub fn to_csv(&self) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut write = |row: Vec<String>| {
            w.write_record(&row).expect("writing CSV to memory cannot fail");
        };
        write(TABLE3_CSV_HEADER.iter().map(|s| s.to_string()).collect());
        let est = |e: &Estimate| [csv_num(Some(e.mean)), csv_num(Some(e.lo)), csv_num(Some(e.hi))];
        for r in &self.ours {
            let mut row = vec![
                "ours".to_string(),
                r.method().to_string(),
                r.experiment.name().to_string(),
                csv_num(Some(r.clearance_mm)),
                r.seeds.to_string(),
                r.converged_seeds.to_string(),
                r.trivially_converged_seeds.to_string(),
                csv_num(Some(r.episodes_to_converge_median)),
                csv_num(Some(r.episodes_to_converge_q1)),
                csv_num(Some(r.episodes_to_converge_q3)),
            ];
            row.extend(est(&r.steps_after_convergence));
            row.extend(est(&r.success_rate));
            row.extend(est(&r.success_after_convergence));
            row.extend(est(&r.reward_after_convergence));
            row.extend(est(&r.policy_success));
            row.push(r.evaluated_seeds.to_string());
            row.push(if r.experiment.learns() { String::new() } else { "no learning".into() });
            let seeds: Vec<String> = r.seed_list.iter().map(u64::to_string).collect();
            row.push(seeds.join(" "));
            write(row);
        }
        if let Some(b) = &self.baseline {
            for (name, r) in [
                ("Best constant admittance (ours, swept)", &b.best),
                ("Best single-stiffness constant (ours, swept)", &b.best_uniform),
            ] {
                let mut row = vec!["sweep".to_string(), name.to_string(), "constant".to_string()];
                let clearance = self.ours.first().map_or(f64::NAN, |o| o.clearance_mm);
                row.push(csv_num(Some(clearance)));
                row.extend(std::iter::repeat_n(String::new(), 6));
                let one = |x: f64| [csv_num(Some(x)), String::new(), String::new()];
                row.extend(one(r.mean_steps));
                row.extend(one(r.success_rate));
                row.extend(one(f64::NAN));
                row.extend(one(r.mean_reward));
                row.extend(one(f64::NAN));
                row.push(String::new());
                row.push(format!(
                    "constant [{}; {}; {}] on the held-out starts, {} episodes",
                    r.k1, r.k2, r.k3, r.episodes
                ));
                row.push(String::new());
                write(row);
            }
        }
        for p in &self.paper {
            let range = |r: Option<(f64, f64)>| match r {
                Some((a, b)) if a == b => [csv_num(Some(a)), csv_num(Some(a)), csv_num(Some(a))],
                Some((a, b)) => [String::new(), csv_num(Some(a)), csv_num(Some(b))],
                None => Default::default(),
            };
            let mut row = vec![
                if p.experiment.is_some() { "paper" } else { "reference" }.to_string(),
                p.method.to_string(),
                p.experiment.map(|k| k.name().to_string()).unwrap_or_default(),
                csv_num(Some(p.clearance_mm)),
                String::new(),
                String::new(),
                String::new(),
                csv_num(p.episodes_to_converge),
                String::new(),
                String::new(),
            ];
            row.extend(range(p.steps));
            if p.experiment == Some(ExperimentKind::Fuzzy) {
                row.extend(range(p.success));
                row.extend(range(None));
            } else {
                row.extend(range(None));
                row.extend(range(p.success));
            }
            row.extend([csv_num(p.reward), String::new(), String::new()]);
            row.extend(range(None));
            row.push(String::new());
            row.push(p.note.to_string());
            row.push(String::new());
            write(row);
        }
        let bytes = w.into_inner().expect("flushing CSV to memory cannot fail");
        String::from_utf8(bytes).expect("the CSV is built from UTF-8 strings")
    }

    /// Write `table3.md` and `table3.csv` into `dir`, atomically. Returns their paths.
    pub fn write(&self, dir: &Path) -> Result<(PathBuf, PathBuf)> {
        let md = dir.join(TABLE3_MD);
        let csv = dir.join(TABLE3_CSV);
        write_atomic(&md, self.markdown().as_bytes())?;
        write_atomic(&csv, self.to_csv().as_bytes())?;
        Ok((md, csv))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::env::Outcome;

    /// Episodes of `steps` adjustment steps, successful where `success` says: reward
    /// −steps/2, depth 31 mm on success and 20 mm (a force-limit failure) otherwise.
    pub(crate) fn records(steps: &[usize], success: &[bool]) -> Vec<EpisodeRecord> {
        steps
            .iter()
            .zip(success)
            .enumerate()
            .map(|(i, (&s, &ok))| EpisodeRecord {
                episode: i + 1,
                reward: -(s as f64) / 2.0,
                steps: s,
                depth_mm: if ok { 31.0 } else { 20.0 },
                success: ok,
                max_force_n: 3.0,
                outcome: if ok { Outcome::Success } else { Outcome::ForceLimit },
            })
            .collect()
    }

    #[test]
    fn trivial_last_window_counts_as_not_converged() {
        // Oscillating steps, all successes: the rule gives k = 26 = n − 4 only.
        let steps: Vec<usize> = (0..30).map(|i| if i % 2 == 0 { 4 } else { 12 }).collect();
        let s = RunSummary::of(1, &records(&steps, &[true; 30]), 3.0, &ConvergenceRule::default());
        assert_eq!(s.rule_episode, Some(26));
        assert_eq!(s.converged_episode, None);
        assert!(s.converged_only_trivially());
        assert_eq!(s.success_from_converged, None);
        // Last 5 (episodes 26–30): 12 4 12 4 12 → 8.8 steps; reward −steps/2.
        assert!((s.steps_after_convergence - 8.8).abs() < 1e-12);
        assert!((s.reward_after + 4.4).abs() < 1e-12);
        assert_eq!(s.median_steps, 8.0);
    }

    #[test]
    fn converged_run_summary() {
        // 10 long failing episodes, then 20 successes at 7 steps: converges at 11.
        let mut steps = vec![20; 10];
        steps.extend([7; 20]);
        let success: Vec<bool> = (0..30).map(|i| i >= 10).collect();
        let s = RunSummary::of(3, &records(&steps, &success), 3.0, &ConvergenceRule::default());
        assert_eq!(s.converged_episode, Some(11));
        assert_eq!(s.success_from_converged, Some(1.0));
        assert!((s.success_rate - 20.0 / 30.0).abs() < 1e-12);
        assert_eq!(s.steps_after_convergence, 7.0);
    }

    #[test]
    fn censored_quantiles() {
        assert_eq!(censored_quantile(&[None, None], 0.5), f64::INFINITY);
        assert_eq!(censored_quantile(&[Some(4), Some(2)], 0.5), 3.0);
        assert_eq!(censored_quantile(&[Some(4), None], 0.5), f64::INFINITY);
        assert_eq!(censored_quantile(&[Some(4), None], 0.0), 4.0);
        // Sorted 2 4 ∞ ∞: q1 at h = 0.75 → 3.5; median between 4 and ∞.
        let e = [None, Some(2), None, Some(4)];
        assert_eq!(censored_quantile(&e, 0.25), 3.5);
        assert_eq!(censored_quantile(&e, 0.5), f64::INFINITY);
        assert!(censored_quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn cells_format() {
        assert_eq!(cell(-2.75, 1), "−2.8");
        assert_eq!(cell(-0.01, 1), "0.0");
        assert_eq!(cell(f64::INFINITY, 0), "∞");
        assert_eq!(cell(f64::NAN, 0), "–");
        assert_eq!(range_cell(Some((0.79, 0.94)), 0, 100.0, " %"), "79–94 %");
    }
}
