//! The budget curves' table, verdicts and figure series, from the rows `pegrl budget`
//! collects ([`crate::workflow::budget`]).
//!
//! A seed *beats* the constant when its policy's mean reward exceeds the constant's by at
//! least [`MARGIN`] of the constant's reward magnitude, at no less than the constant's
//! success rate minus [`SUCCESS_SLACK`]. The claim holds at a budget when at least
//! [`SEEDS_BEATING`] of the seeds beat it (issue 19's test of the paper's claim).
//!
//! `budget.csv`: one row per learner, budget and seed, columns [`BUDGET_CSV_HEADER`].
//! `budget.md`: the table per learner and budget. `budget.png`/`.svg`: reward and success
//! against the budget, each seed a dot, the mean a line, the constant dashed.

use crate::config::EVAL_EPISODES;
use crate::config::kind::ExperimentKind;
use crate::error::{Error, Result};
use crate::experiment::plot::{BudgetSeries, budget_figure};
use crate::experiment::sweep::SweepRow;
use crate::io::write_atomic;
use crate::report::stats::mean;
use crate::report::table3::Baseline;
use crate::store::record::{Table, require_finite};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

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

impl Table for BudgetRow {
    const HEADER: &'static [&'static str] = &BUDGET_CSV_HEADER;
    const ROW: &'static str = "saved policy";

    fn check(rows: &[Self], path: &Path) -> Result<()> {
        for (i, r) in rows.iter().enumerate() {
            if !LEARNERS.iter().any(|l| l.name() == r.learner) {
                return Err(Error::format(
                    path,
                    format!("row {}: `{}` is not a learner of the budget curves", i + 1, r.learner),
                ));
            }
            require_finite(
                path,
                i + 1,
                &[
                    ("policy_success", r.policy_success),
                    ("policy_steps", r.policy_steps),
                    ("policy_reward", r.policy_reward),
                    ("constant_k1", r.constant_k1),
                    ("constant_k2", r.constant_k2),
                    ("constant_k3", r.constant_k3),
                    ("constant_success", r.constant_success),
                    ("constant_reward", r.constant_reward),
                ],
            )?;
        }
        Ok(())
    }
}

/// Whether a policy of mean reward `reward` and success rate `success` beats a constant of
/// `constant_reward` and `constant_success` ([`MARGIN`], [`SUCCESS_SLACK`]).
pub fn beats(reward: f64, success: f64, constant_reward: f64, constant_success: f64) -> bool {
    reward >= constant_reward + MARGIN * constant_reward.abs()
        && success >= constant_success - SUCCESS_SLACK - 1e-12
}

/// The row of `learner`'s policy of `seed` trained for `episodes`, its evaluation
/// summarised as a sweep summarises a constant's, beside `constant`.
pub(crate) fn row(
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
/// holds. `baseline_dir` is the reproduction whose sweep gave `baseline`, named as the user
/// gave it; `seeds` the seeds run at every budget.
pub(crate) fn markdown(
    rows: &[BudgetRow],
    baseline_dir: &Path,
    baseline: &Baseline,
    seeds: usize,
) -> String {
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
        baseline_dir.display(),
        baseline.seed().map_or("unknown".into(), |s| s.to_string()),
        100.0 * MARGIN,
        100.0 * SUCCESS_SLACK,
        100.0 * SEEDS_BEATING,
        seeds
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

/// Write `budget.csv`, `markdown` as `budget.md`, and the figure into `dir`.
pub(crate) fn write(dir: &Path, rows: &[BudgetRow], markdown: &str) -> Result<()> {
    BudgetRow::write(rows, &dir.join(BUDGET_CSV))?;
    write_atomic(&dir.join(BUDGET_MD), markdown.as_bytes())?;
    budget_figure(&series(rows), &dir.join(BUDGET_FIGURE))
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
    fn the_table_reads_back_and_refuses_what_pegrl_never_writes() {
        let constant =
            SweepRow { mean_reward: -3.0, ..SweepRow::from_episodes([1.0, 2.0, 3.0], &[]) };
        let policy =
            SweepRow { success_rate: 0.5, mean_steps: 7.0, mean_reward: -2.0, ..constant.clone() };
        let good = row(ExperimentKind::Ddpg, 50, 3, &policy, &constant);
        assert!(good.beats);
        let path = Path::new("budget.csv");
        let read_back = |r: BudgetRow| BudgetRow::parse(&BudgetRow::csv(&[r], path).unwrap(), path);
        assert_eq!(read_back(good.clone()).unwrap(), vec![good.clone()]);
        let fuzzy = read_back(BudgetRow { learner: "fuzzy".into(), ..good.clone() });
        assert!(fuzzy.unwrap_err().to_string().contains("`fuzzy`"));
        let nan = read_back(BudgetRow { policy_reward: f64::NAN, ..good });
        assert!(nan.unwrap_err().to_string().contains("`policy_reward`"));
    }
}
