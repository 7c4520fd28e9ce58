//! What each run contributes to Table 3 and to the check ([`RunSummary`]), and our row of
//! an experiment over its seeds ([`OurRow`]).
//!
//! Per run, [`RunSummary`] condenses the episodes with the one convergence definition of
//! docs/model.md §5 ([`ConvergenceRule`]), read strictly: a run whose first qualifying
//! episode is the trivial last window (k = n − window + 1, where the only window compares
//! with itself) has not demonstrably converged and counts as not converged.

use crate::config::kind::ExperimentKind;
use crate::error::Result;
use crate::report::stats::{
    ConvergenceRule, TABLE_CONFIDENCE, TABLE_RESAMPLES, bootstrap_ci, bootstrap_rng, mean, median,
    quantile,
};
use crate::store::record::EpisodeRecord;
use crate::store::scan::{RunFolder, read_runs};
use std::collections::BTreeMap;
use std::path::Path;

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

/// The method name of our row.
pub(crate) fn our_method(kind: ExperimentKind) -> &'static str {
    match kind {
        ExperimentKind::Constant => "Constant admittance (ours)",
        ExperimentKind::Position => "Position control (ours)",
        ExperimentKind::Fuzzy => "Fuzzy control (ours)",
        ExperimentKind::Sarsa => "Fuzzy SARSA (ours)",
        ExperimentKind::Ddpg => "Fuzzy DDPG (ours)",
    }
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
        let stream = |cell: u64| experiment.index() * 100 + cell;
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
}
