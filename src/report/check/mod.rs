//! CI's regression guard: the bounds of an expectations file ([`expectations`]) checked
//! against the run summaries Table 3 is made from ([`crate::report::table3::collect`]),
//! and whether a finished reproduction can be reused for it ([`reuse`]).

pub mod expectations;
pub mod reuse;

pub use expectations::{Bound, Expectations, Metric, Quantity, Term};
pub use reuse::{Reuse, unfinished_reproduction};

use crate::config::EVAL_EPISODES;
use crate::config::kind::ExperimentKind;
use crate::error::Result;
use crate::experiment::robustness::CONDITIONS;
use crate::report::check::expectations::number;
use crate::report::robustness::{RobustnessRow, find};
use crate::report::stats::median;
use crate::report::table3::summary::censored_quantile;
use crate::report::table3::{Baseline, OurRow, RunSummary, collect, require_runs};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// The outcome of one bound.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckLine {
    /// The metric as printed ([`Bound::label`]).
    pub metric: String,
    /// Its value in the reproduction (NaN when it cannot be computed, e.g. no runs).
    pub value: f64,
    /// The admitted interval ([`Bound::interval`]).
    pub bound: String,
    /// Whether the value lies inside.
    pub pass: bool,
    /// Why the value is missing, if it is.
    pub missing: Option<String>,
    /// How the value was formed over the seeds, e.g. `mean over 10 sarsa seeds`.
    pub over: String,
}

impl fmt::Display for CheckLine {
    /// `PASS m = v within [a, b] (mean over 10 sarsa seeds)` or `FAIL m = v outside [a, b] (…)`
    /// (plus the reason a value is missing).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (tag, rel) = if self.pass { ("PASS", "within") } else { ("FAIL", "outside") };
        write!(f, "{tag} {} = {} {rel} {}", self.metric, number(self.value), self.bound)?;
        write!(f, " ({})", self.over)?;
        if let Some(why) = &self.missing {
            write!(f, " ({why})")?;
        }
        Ok(())
    }
}

/// The value of a `success_at` or `reward_at` term from the robustness table.
fn robustness_value(
    robustness: Option<&[RobustnessRow]>,
    t: Term,
) -> std::result::Result<f64, String> {
    let (Quantity::SuccessAt(c) | Quantity::RewardAt(c)) = t.quantity else {
        return Err(format!("{t} is not read from the robustness table"));
    };
    let Some(rows) = robustness else {
        return Err("no robustness table (robustness/robustness.csv, as pegrl reproduce or \
                    pegrl robustness writes it)"
            .to_string());
    };
    let key = CONDITIONS[c].key();
    let row = find(rows, t.experiment.name(), &key)
        .ok_or_else(|| format!("the robustness table has no {} row at {key}", t.experiment))?;
    // The bounds are meant for evaluations as long as the default one: a shorter table
    // (`pegrl robustness --episodes`) is too noisy to be held to them.
    let per = row.episodes / row.seeds.max(1);
    if per < EVAL_EPISODES {
        return Err(format!(
            "the robustness table's {} row at {key} has {per} episodes per evaluation, fewer \
             than the default evaluation's {EVAL_EPISODES} (a table of shorter evaluations is \
             too noisy for the bounds; make it again with the default episodes)",
            t.experiment
        ));
    }
    Ok(match t.quantity {
        Quantity::SuccessAt(_) => row.success_rate,
        _ => row.mean_reward,
    })
}

/// The value of one quantity of one experiment over its runs; `Err` says why it is missing.
fn term_value(
    runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>,
    baseline: Option<&Baseline>,
    robustness: Option<&[RobustnessRow]>,
    t: Term,
    by_episode: Option<usize>,
) -> std::result::Result<f64, String> {
    // The robustness table has its own rows; it needs no run summaries.
    if t.quantity.needs_robustness() {
        return robustness_value(robustness, t);
    }
    let Some(rs) = runs.get(&t.experiment).filter(|r| !r.is_empty()) else {
        return Err(format!("no finished {} runs", t.experiment));
    };
    let field = |f: fn(&RunSummary) -> f64| rs.iter().map(f).collect::<Vec<f64>>();
    // Table 3's row of the experiment: every mean over seeds that the table shows is taken
    // from it, so that a check line and its Table 3 cell are one number.
    let row = OurRow::of(t.experiment, rs);
    let v = match t.quantity {
        Quantity::SuccessRate => row.success_rate.mean,
        Quantity::StepsAfterConvergence => row.steps_after_convergence.mean,
        Quantity::MedianSteps => median(&field(|r| r.median_steps)),
        Quantity::RewardAfterConvergence => row.reward_after_convergence.mean,
        Quantity::ConvergedFraction => {
            let by = by_episode.unwrap_or(usize::MAX);
            rs.iter().filter(|r| r.converged_episode.is_some_and(|k| k <= by)).count() as f64
                / rs.len() as f64
        }
        Quantity::SuccessFromConverged => {
            if row.converged_seeds == 0 {
                return Err(format!("no {} seed converged", t.experiment));
            }
            row.success_after_convergence.mean
        }
        Quantity::PolicyReward | Quantity::PolicyRewardMinusBestConstant => {
            policy_reward(rs, &row, baseline, t)?
        }
        Quantity::PolicySuccess => evaluated(rs, t, row.policy_success.mean)?,
        Quantity::SuccessAt(_) | Quantity::RewardAt(_) => robustness_value(robustness, t)?,
        Quantity::MemoryFullEpisode => {
            if t.experiment != ExperimentKind::Ddpg {
                return Err(format!("only ddpg has a replay memory, not {}", t.experiment));
            }
            let full: Vec<Option<usize>> = rs.iter().map(|r| r.memory_full_episode).collect();
            censored_quantile(&full, 0.5)
        }
    };
    Ok(v)
}

/// `value`, a figure of the saved policy's evaluation, which every run of `rs` must have.
fn evaluated(rs: &[RunSummary], t: Term, value: f64) -> std::result::Result<f64, String> {
    let present = rs.iter().filter(|r| r.policy_success.is_some()).count();
    if present < rs.len() {
        return Err(format!(
            "{} of {} {} runs have no evaluation of their saved policy under their own \
             configuration (eval/, as pegrl reproduce writes it)",
            rs.len() - present,
            rs.len(),
            t.experiment
        ));
    }
    Ok(value)
}

/// `policy_reward`, or the same minus the best constant's mean reward on the same starts.
fn policy_reward(
    rs: &[RunSummary],
    row: &OurRow,
    baseline: Option<&Baseline>,
    t: Term,
) -> std::result::Result<f64, String> {
    if t.quantity == Quantity::PolicyRewardMinusBestConstant
        && !matches!(t.experiment, ExperimentKind::Sarsa | ExperimentKind::Ddpg)
    {
        return Err(format!(
            "only sarsa and ddpg choose a stiffness to compare, not {}",
            t.experiment
        ));
    }
    let reward = evaluated(rs, t, row.policy_reward.mean)?;
    if t.quantity == Quantity::PolicyReward {
        return Ok(reward);
    }
    let Some(b) = baseline else {
        return Err("no finished constant-stiffness sweep (sweep/, as pegrl reproduce writes it)"
            .to_string());
    };
    Ok(reward - b.for_experiment(t.experiment).mean_reward)
}

/// The value of a bound's metric, as [`check`] computes each [`Quantity`]:
/// - `success_rate`: mean over seeds of the fraction of all episodes that succeeded;
/// - `steps_after_convergence`: mean over seeds of the mean steps of the last 5 episodes
///   (Table 3's "adjustment steps after convergence");
/// - `converged_fraction`: fraction of seeds converged (strict reading) by `by_episode`;
/// - `success_from_converged`: mean over the converged seeds of the success rate from the
///   converged episode on (missing when none converged);
/// - `median_steps`: median over seeds of each run's median adjustment steps;
/// - `reward_after_convergence`: mean over seeds of the mean cumulative reward of the last
///   5 episodes;
/// - `policy_success`: mean over seeds of the success rate of the saved policy run greedily
///   by a reproduction ([`crate::config::eval_config`]: [`EVAL_EPISODES`]
///   episodes, the evaluation seed; what an evaluation of the run gives by default),
///   missing when a run has no such evaluation ([`crate::store::scan::evaluation_of`]);
/// - `policy_reward`: mean over seeds of the mean reward of the same evaluation;
/// - `policy_reward_minus_best_constant` (sarsa, ddpg): `policy_reward` minus the mean
///   reward of the best constant of the sweep on the same starts (SARSA: the best single
///   stiffness; DDPG: the best of the grid), missing without a finished sweep;
/// - `memory_full_episode` (ddpg only): median over seeds of the episode by which the
///   replay memory was full, a memory that never filled counting as ∞;
/// - `success_at.<condition>`, `reward_at.<condition>` (sarsa, ddpg, fuzzy, constant):
///   the success rate and mean reward of the method's row of the robustness table
///   ([`crate::report::robustness`]) at the condition, e.g. `tilt_10_15`, missing
///   without a table.
///
/// Every mean that Table 3 also shows is read from its row ([`OurRow::of`]). `Err` holds
/// why the value is missing.
pub fn metric_value(
    runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>,
    baseline: Option<&Baseline>,
    robustness: Option<&[RobustnessRow]>,
    bound: &Bound,
) -> std::result::Result<f64, String> {
    let value = |t| term_value(runs, baseline, robustness, t, bound.by_episode);
    match bound.metric {
        Metric::Of(t) => value(t),
        Metric::Difference(a, b) => Ok(value(a)? - value(b)?),
    }
}

/// Check every bound of `expectations` against the finished runs under `dir`, in the order
/// of the file. A metric that cannot be computed (no runs of its experiment, no converged
/// seed) fails.
///
/// A folder without any finished run is an error, not a list of failures.
pub fn check(dir: &Path, expectations: &Expectations) -> Result<Vec<CheckLine>> {
    let runs = collect(dir)?;
    require_runs(dir, runs.values().map(Vec::len).sum())?;
    // Read, and verified against its manifest, only when a bound needs it.
    let robustness =
        if expectations.needs_robustness() { crate::report::robustness::read(dir)? } else { None };
    Ok(check_summaries(&runs, Baseline::read(dir)?.as_ref(), robustness.as_deref(), expectations))
}

/// How `term` is formed over its seeds: `mean over 10 sarsa seeds`.
fn over(runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>, t: Term) -> String {
    if t.quantity.needs_robustness() {
        // One row per method and condition: over the seeds for a learner, over the
        // episodes of its one evaluation for fuzzy and the constant.
        return format!("{} row of the robustness table", t.experiment);
    }
    let n = runs.get(&t.experiment).map_or(0, Vec::len);
    let s = if n == 1 { "" } else { "s" };
    format!("{} over {n} {} seed{s}", t.quantity.statistic(), t.experiment)
}

/// [`check`] on summaries already collected.
pub fn check_summaries(
    runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>,
    baseline: Option<&Baseline>,
    robustness: Option<&[RobustnessRow]>,
    expectations: &Expectations,
) -> Vec<CheckLine> {
    expectations
        .bounds
        .iter()
        .map(|b| {
            let (value, missing) = match metric_value(runs, baseline, robustness, b) {
                Ok(v) => (v, None),
                Err(why) => (f64::NAN, Some(why)),
            };
            let over = match b.metric {
                Metric::Of(t) => over(runs, t),
                Metric::Difference(a, c) => format!("{} minus {}", over(runs, a), over(runs, c)),
            };
            CheckLine {
                metric: b.label(),
                value,
                bound: b.interval(),
                pass: b.holds(value),
                missing,
                over,
            }
        })
        .collect()
}

/// Whether every line passed (the check's exit status is 0 exactly then).
pub fn all_pass(lines: &[CheckLine]) -> bool {
    lines.iter().all(|l| l.pass)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::stats::ConvergenceRule;
    use crate::report::table3::summary::tests::records;

    #[test]
    fn memory_is_full_at_the_episode_whose_steps_reach_its_capacity() {
        let rs = records(&[100, 100, 99, 1, 5], &[true; 5]);
        let s = RunSummary::of(1, &rs, 3.0, &ConvergenceRule::default());
        assert_eq!(s.clone().with_memory(&rs, 300).memory_full_episode, Some(4), "299 < 300");
        assert_eq!(s.clone().with_memory(&rs, 100).memory_full_episode, Some(1));
        assert_eq!(s.with_memory(&rs, 306).memory_full_episode, None, "305 never fill 306");

        // The metric: the median over seeds, a memory that never filled counting as ∞.
        let ddpg = |full: &[Option<usize>]| {
            let runs = full
                .iter()
                .map(|&f| RunSummary {
                    memory_full_episode: f,
                    ..RunSummary::of(1, &rs, 3.0, &ConvergenceRule::default())
                })
                .collect();
            BTreeMap::from([(ExperimentKind::Ddpg, runs)])
        };
        let bound = |metric: &str| Bound {
            metric: metric.parse().map(Metric::Of).unwrap(),
            by_episode: None,
            min: None,
            max: Some(20.0),
            above: None,
            below: None,
            why: None,
        };
        let value = |full: &[Option<usize>]| {
            metric_value(&ddpg(full), None, None, &bound("ddpg.memory_full_episode"))
        };
        assert_eq!(value(&[Some(12), Some(16), Some(40)]), Ok(16.0));
        assert_eq!(value(&[Some(12), None, None]), Ok(f64::INFINITY));
        let sarsa = BTreeMap::from([(
            ExperimentKind::Sarsa,
            vec![RunSummary::of(1, &rs, 3.0, &ConvergenceRule::default())],
        )]);
        let e = metric_value(&sarsa, None, None, &bound("sarsa.memory_full_episode")).unwrap_err();
        assert!(e.contains("only ddpg has a replay memory"), "{e}");
    }
}
