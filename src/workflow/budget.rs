//! `pegrl budget`: does learning beat the best constant, and from what budget?
//!
//! SARSA and DDPG are trained at the paper's budgets (the experiments' default episodes,
//! 30 and 50) and at multiples of them (3× and 10× by default), for seeds 1 … N, each in a
//! reproduction folder of its own (`DIR/<learner>-<episodes>/`, resumable as any
//! reproduction). Every saved policy is scored by its default evaluation (`eval/`: 100
//! greedy episodes on the held-out starts, seed 1 000 000) and set beside the best constant
//! of a finished reproduction's sweep, chosen on the selection starts and scored on those
//! same held-out starts (`sweep/held_out.csv`): SARSA beside the best single stiffness,
//! DDPG beside the best of A³.
//!
//! A seed *beats* the constant when its policy's mean reward exceeds the constant's by at
//! least [`MARGIN`] of the constant's reward magnitude, at no less than the constant's
//! success rate minus [`SUCCESS_SLACK`]. The claim holds at a budget when at least
//! [`SEEDS_BEATING`] of the seeds beat it (issue 19's test of the paper's claim).
//!
//! Outputs in `DIR`: `budget.csv` (one row per learner, budget and seed), `budget.md` (the
//! table per learner and budget) and `budget.png`/`.svg` (reward and success against the
//! budget, each seed a dot, the mean a line, the constant dashed).

use crate::config::EVAL_EPISODES;
use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::error::{Error, Remedy, Result};
use crate::experiment::plot::{BudgetSeries, budget_figure};
use crate::experiment::reproduce::{self, ReproduceOptions};
use crate::experiment::sweep::SweepRow;
use crate::io::write_atomic;
use crate::report::stats::mean;
use crate::report::table3::Baseline;
use crate::store::layout::{EPISODES, EVAL_DIR, run_dir};
use crate::store::record::{csv_bytes, read_episodes};
use crate::workflow::Stages;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How much better than the constant a policy's mean reward must be, as a share of the
/// constant's reward magnitude (issue 19: "by ≥ 10 % of reward").
pub const MARGIN: f64 = 0.10;
/// How far below the constant's success rate a beating policy may be (2 points).
pub const SUCCESS_SLACK: f64 = 0.02;
/// The share of seeds that must beat the constant for the claim to hold (8 of 10).
pub const SEEDS_BEATING: f64 = 0.8;

/// The learners of the budget curves.
pub const LEARNERS: [ExperimentKind; 2] = [ExperimentKind::Sarsa, ExperimentKind::Ddpg];

/// Names of the files `pegrl budget` writes in its folder, besides its reproductions.
pub const BUDGET_CSV: &str = "budget.csv";
/// The table.
pub const BUDGET_MD: &str = "budget.md";
/// Stem of the figure.
pub const BUDGET_FIGURE: &str = "budget";

/// What `pegrl budget` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetOptions {
    /// Seeds 1 … `seeds` at every budget.
    pub seeds: usize,
    /// Multiples of each learner's default episodes (its paper budget), increasing.
    pub multiples: Vec<usize>,
    /// The folder of the budget's reproductions, table and figure.
    pub out: PathBuf,
    /// A finished reproduction whose sweep gives the best constants.
    pub baseline: PathBuf,
    /// An experiment file laid over both learners' defaults (as `pegrl reproduce
    /// --config`); the baseline's sweep must have run under the same task and physics.
    pub overlay: Option<PathBuf>,
}

/// One saved policy at one budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BudgetRow {
    /// `sarsa` or `ddpg`.
    pub learner: String,
    /// Training episodes.
    pub episodes: usize,
    /// Run seed.
    pub seed: u64,
    /// Success rate of the saved policy's evaluation.
    pub policy_success: f64,
    /// Mean adjustment steps of the evaluation's episodes.
    pub policy_steps: f64,
    /// Mean cumulative reward of the evaluation's episodes.
    pub policy_reward: f64,
    /// The constant compared with: K1, K2, K3.
    pub constant_k1: f64,
    /// K2.
    pub constant_k2: f64,
    /// K3.
    pub constant_k3: f64,
    /// The constant's held-out success rate.
    pub constant_success: f64,
    /// The constant's held-out mean reward.
    pub constant_reward: f64,
    /// Whether this policy beats the constant ([`beats`]).
    pub beats: bool,
}

/// The columns of `budget.csv`.
pub const BUDGET_CSV_HEADER: [&str; 12] = [
    "learner",
    "episodes",
    "seed",
    "policy_success",
    "policy_steps",
    "policy_reward",
    "constant_k1",
    "constant_k2",
    "constant_k3",
    "constant_success",
    "constant_reward",
    "beats",
];

/// Whether a policy of mean reward `reward` and success rate `success` beats a constant of
/// `constant_reward` and `constant_success` ([`MARGIN`], [`SUCCESS_SLACK`]).
pub fn beats(reward: f64, success: f64, constant_reward: f64, constant_success: f64) -> bool {
    reward >= constant_reward + MARGIN * constant_reward.abs()
        && success >= constant_success - SUCCESS_SLACK - 1e-12
}

/// What [`budget`] made.
#[derive(Debug, Clone)]
pub struct BudgetOutcome {
    /// Every saved policy's row, learner by learner, budget by budget, seed by seed.
    pub rows: Vec<BudgetRow>,
    /// The table as Markdown (also in `budget.md`).
    pub markdown: String,
}

impl BudgetOptions {
    /// Check the options before anything runs.
    pub fn validate(&self) -> Result<()> {
        if !(1..=reproduce::MAX_SEEDS).contains(&self.seeds) {
            return Err(Error::argument(
                "seeds",
                format!("must be in [1, {}], got {}", reproduce::MAX_SEEDS, self.seeds),
            ));
        }
        if self.multiples.is_empty()
            || self.multiples.contains(&0)
            || self.multiples.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(Error::argument(
                "multiples",
                format!(
                    "give positive, strictly increasing multiples of the paper's budget, like \
                     1,3,10; got {:?}",
                    self.multiples
                ),
            ));
        }
        if self.multiples.iter().any(|&m| m > 100) {
            return Err(Error::argument("multiples", "at most 100× the paper's budget"));
        }
        overlay::require_no_experiment(
            self.overlay.as_deref(),
            "a budget lays the file over both learners",
        )
    }

    /// The reproduction of `learner` at `episodes` episodes.
    fn reproduction(&self, learner: ExperimentKind, episodes: usize) -> ReproduceOptions {
        let mut opts =
            ReproduceOptions::new(self.out.join(format!("{}-{episodes}", learner.name())));
        opts.seeds = self.seeds;
        opts.episodes = Some(episodes);
        opts.experiments = vec![learner];
        opts.overlay = self.overlay.clone();
        opts.sweep_grid = Some(Vec::new());
        opts
    }
}

/// The paper's budget of `learner` under `overlay`: its default episodes.
fn paper_budget(learner: ExperimentKind, overlay: Option<&Path>) -> Result<usize> {
    Ok(overlay::resolve(Some(learner), overlay)?.run.episodes)
}

/// Refuse an output folder holding anything but what a budget writes there.
fn claim_out(opts: &BudgetOptions, budgets: &[(ExperimentKind, usize)]) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(&opts.out) else { return Ok(()) };
    let mut own: Vec<String> = budgets.iter().map(|(l, e)| format!("{}-{e}", l.name())).collect();
    own.extend([BUDGET_CSV, BUDGET_MD].map(String::from));
    own.extend(["png", "svg"].map(|x| format!("{BUDGET_FIGURE}.{x}")));
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&opts.out, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !own.contains(&name) {
            return Err(Error::refused(
                format!(
                    "{} holds {name}, which `pegrl budget` does not write (it writes \
                     <learner>-<episodes>/ reproductions, {BUDGET_CSV}, {BUDGET_MD} and the \
                     figure)",
                    opts.out.display()
                ),
                Some(Remedy::OtherFolder),
            ));
        }
    }
    Ok(())
}

/// Train, evaluate and compare every learner at every budget of `opts`; write the table and
/// the figure. Finished runs of an earlier call are reused, as by `pegrl reproduce`.
pub fn budget(opts: &BudgetOptions, stages: &dyn Stages) -> Result<BudgetOutcome> {
    opts.validate()?;
    let baseline = Baseline::read(&opts.baseline)?.ok_or_else(|| {
        Error::refused(
            format!(
                "{} has no finished constant-stiffness sweep: the budget curves compare with \
                 its best constants (run `pegrl reproduce --out {}` first, or name another \
                 reproduction with --baseline)",
                opts.baseline.display(),
                opts.baseline.display()
            ),
            None,
        )
    })?;
    let mut budgets = Vec::new();
    for learner in LEARNERS {
        let paper = paper_budget(learner, opts.overlay.as_deref())?;
        budgets.extend(opts.multiples.iter().map(|m| (learner, m * paper)));
    }
    // The baseline must have run the task and physics the learners run.
    if let Some(sweep) = &baseline.config {
        for &(learner, episodes) in &budgets {
            let job = reproduce::Job { kind: learner, seed: 1 };
            let cfg = job.config(&opts.reproduction(learner, episodes))?;
            if cfg.env_config() != sweep.env_config() {
                return Err(Error::refused(
                    format!(
                        "the sweep of {} ran under another task or physics than {} here: it \
                         cannot be its baseline (give the same --config to both)",
                        opts.baseline.display(),
                        learner.name()
                    ),
                    None,
                ));
            }
        }
    }
    claim_out(opts, &budgets)?;
    crate::io::prepare_out_dir(&opts.out)?;
    let jobs: usize = budgets.len() * opts.seeds;
    stages.stage("budget", jobs);
    let mut done = 0;
    let mut rows = Vec::new();
    for &(learner, episodes) in &budgets {
        let repro = opts.reproduction(learner, episodes);
        let base = done;
        reproduce::reproduce(&repro, &|d, _| stages.advance(base + d, jobs))?;
        done += opts.seeds;
        let constant = baseline.for_experiment(learner);
        for seed in 1..=opts.seeds as u64 {
            let eval = run_dir(&repro.out, learner, seed).join(EVAL_DIR).join(EPISODES);
            let episodes_of = read_episodes(&eval)?;
            if episodes_of.len() != EVAL_EPISODES {
                return Err(Error::format(
                    &eval,
                    format!(
                        "{} episodes, not the default evaluation's {EVAL_EPISODES}",
                        episodes_of.len()
                    ),
                ));
            }
            // The policy's evaluation summarised as a sweep summarises a constant's.
            let policy = SweepRow::from_episodes([f64::NAN; 3], &episodes_of);
            rows.push(row(learner, episodes, seed, &policy, constant));
        }
    }
    let markdown = markdown(&rows, opts, &baseline);
    let csv_path = opts.out.join(BUDGET_CSV);
    write_atomic(&csv_path, &csv_bytes(&csv_path, &BUDGET_CSV_HEADER, &rows)?)?;
    write_atomic(&opts.out.join(BUDGET_MD), markdown.as_bytes())?;
    budget_figure(&series(&rows), &opts.out.join(BUDGET_FIGURE))?;
    Ok(BudgetOutcome { rows, markdown })
}

fn row(
    learner: ExperimentKind,
    episodes: usize,
    seed: u64,
    policy: &SweepRow,
    constant: &SweepRow,
) -> BudgetRow {
    let (success, reward) = (policy.success_rate, policy.mean_reward);
    BudgetRow {
        learner: learner.name().to_string(),
        episodes,
        seed,
        policy_success: success,
        policy_steps: policy.mean_steps,
        policy_reward: reward,
        constant_k1: constant.k1,
        constant_k2: constant.k2,
        constant_k3: constant.k3,
        constant_success: constant.success_rate,
        constant_reward: constant.mean_reward,
        beats: beats(reward, success, constant.mean_reward, constant.success_rate),
    }
}

/// The rows of one learner and budget, in `rows`' order.
fn groups(rows: &[BudgetRow]) -> Vec<(&str, usize, Vec<&BudgetRow>)> {
    let mut out: Vec<(&str, usize, Vec<&BudgetRow>)> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some((l, e, members)) if *l == r.learner && *e == r.episodes => members.push(r),
            _ => out.push((&r.learner, r.episodes, vec![r])),
        }
    }
    out
}

/// The table: per learner and budget, the policies' mean success, steps and reward (and
/// their range over seeds), the constant's, the seeds that beat it and whether the claim
/// holds.
fn markdown(rows: &[BudgetRow], opts: &BudgetOptions, baseline: &Baseline) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Budget curves: saved policies against the best constant\n");
    let _ = writeln!(
        out,
        "Each saved policy runs greedily for {EVAL_EPISODES} episodes on the held-out starts \
         (seed 1 000 000). The constants were chosen by the sweep of `{}` on its selection \
         starts (seed {}) and scored on the same held-out starts. A seed beats the constant \
         when its mean reward is higher by at least {:.0} % of the constant's reward \
         magnitude, at no less than the constant's success − {:.0} points; the claim holds at \
         a budget when at least {:.0} % of the seeds beat it. Seeds 1 … {}.\n",
        opts.baseline.display(),
        baseline.seed().map_or("unknown".into(), |s| s.to_string()),
        100.0 * MARGIN,
        100.0 * SUCCESS_SLACK,
        100.0 * SEEDS_BEATING,
        opts.seeds
    );
    let _ = writeln!(
        out,
        "| learner | episodes | policy success | policy steps | policy reward (min … max) | \
         constant | constant success | constant reward | seeds beating | claim |"
    );
    out.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for (learner, episodes, members) in groups(rows) {
        let first = members[0];
        let rewards: Vec<f64> = members.iter().map(|r| r.policy_reward).collect();
        let lo = rewards.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rewards.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let beating = members.iter().filter(|r| r.beats).count();
        let holds = beating as f64 >= SEEDS_BEATING * members.len() as f64 - 1e-9;
        let _ = writeln!(
            out,
            "| {learner} | {episodes} | {:.0} % | {:.1} | {:.2} ({lo:.2} … {hi:.2}) | [{}, {}, {}] \
             | {:.0} % | {:.2} | {beating}/{} | {} |",
            100.0 * mean(&members.iter().map(|r| r.policy_success).collect::<Vec<_>>()),
            mean(&members.iter().map(|r| r.policy_steps).collect::<Vec<_>>()),
            mean(&rewards),
            first.constant_k1,
            first.constant_k2,
            first.constant_k3,
            100.0 * first.constant_success,
            first.constant_reward,
            members.len(),
            if holds { "holds" } else { "does not hold" },
        );
    }
    out
}

/// The figure's series: one per learner.
fn series(rows: &[BudgetRow]) -> Vec<BudgetSeries> {
    LEARNERS
        .iter()
        .filter_map(|l| {
            let of: Vec<&BudgetRow> = rows.iter().filter(|r| r.learner == l.name()).collect();
            let first = of.first()?;
            Some(BudgetSeries {
                learner: l.name().to_uppercase(),
                seeds: of
                    .iter()
                    .map(|r| (r.episodes as f64, r.policy_reward, r.policy_success))
                    .collect(),
                constant: format!(
                    "[{}, {}, {}]",
                    first.constant_k1, first.constant_k2, first.constant_k3
                ),
                constant_reward: first.constant_reward,
                constant_success: first.constant_success,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beating_needs_the_margin_and_the_success() {
        // Constant: reward −5, success 90 %. A policy must reach −4.5 at ≥ 88 %.
        assert!(beats(-4.5, 0.88, -5.0, 0.90));
        assert!(!beats(-4.6, 1.0, -5.0, 0.90), "short of the 10 % margin");
        assert!(!beats(-1.0, 0.87, -5.0, 0.90), "3 points less successful");
        // A positive constant reward: the margin is on its magnitude still.
        assert!(beats(1.1, 1.0, 1.0, 1.0) && !beats(1.05, 1.0, 1.0, 1.0));
    }

    #[test]
    fn bad_multiples_and_seeds_are_named() {
        let opts = |multiples: Vec<usize>, seeds| BudgetOptions {
            seeds,
            multiples,
            out: PathBuf::from("x"),
            baseline: PathBuf::from("y"),
            overlay: None,
        };
        for m in [vec![], vec![0, 1], vec![3, 1], vec![1, 1], vec![1, 101]] {
            let e = opts(m.clone(), 10).validate().unwrap_err();
            assert!(matches!(e, Error::Argument { argument: "multiples", .. }), "{m:?}: {e}");
        }
        let e = opts(vec![1], 0).validate().unwrap_err();
        assert!(matches!(e, Error::Argument { argument: "seeds", .. }), "{e}");
        opts(vec![1, 3, 10], 10).validate().unwrap();
    }
}
