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
//! Whether a seed beats the constant, and the table and figure made of the rows, are
//! [`crate::report::budget`]'s: `budget.csv`, `budget.md` and `budget.png`/`.svg` in `DIR`.

use crate::config::EVAL_EPISODES;
use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::error::{Error, Remedy, Result};
use crate::experiment::reproduce::{self, ReproduceOptions};
use crate::experiment::sweep::SweepRow;
use crate::report::budget::{
    self as report, BUDGET_CSV, BUDGET_FIGURE, BUDGET_MD, BudgetRow, LEARNERS,
};
use crate::report::table3::Baseline;
use crate::store::layout::{EPISODES, EVAL_DIR, run_dir};
use crate::store::record::read_episodes;
use crate::workflow::Stages;
use std::path::{Path, PathBuf};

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
            rows.push(report::row(learner, episodes, seed, &policy, constant));
        }
    }
    let markdown = report::markdown(&rows, &opts.baseline, &baseline, opts.seeds);
    report::write(&opts.out, &rows, &markdown)?;
    Ok(BudgetOutcome { rows, markdown })
}

#[cfg(test)]
mod tests {
    use super::*;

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
