//! CI's regression guard: bounds on named metrics of a reproduction, read from an
//! expectations file (`experiments/expectations.toml`, `experiments/regression.toml`), and
//! checked against the run summaries Table 3 is made from ([`crate::report::collect`]).
//!
//! A bound names its metric as `"<experiment>.<quantity>"`, e.g. `"sarsa.success_rate"`,
//! or, for an ordering between experiments, as the difference of two such,
//! `{ difference = ["fuzzy.steps_after_convergence", "sarsa.steps_after_convergence"] }`
//! (the first minus the second). Both are read into [`Metric`] when the file is read, so a
//! misspelt experiment or quantity is an error naming the bound before anything runs.

use crate::error::{Error, Result};
use crate::experiment::ExperimentKind;
use crate::experiment::reproduce::{self, ReproduceOptions};
use crate::experiment::robustness::{CONDITIONS, Method};
use crate::experiment::{self, ExperimentConfig, files};
use crate::report::robustness::{RobustnessRow, find};
use crate::report::stats::median;
use crate::report::table3::{
    Baseline, OurRow, RunSummary, censored_quantile, collect, evaluation_of, read_runs,
    require_runs, run_dir,
};
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// A quantity of one experiment over its seeds, as [`metric_value`] computes it. Those
/// that Table 3 also shows are read from its row ([`OurRow`]), so the two never disagree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Mean over seeds of the fraction of all episodes that succeeded.
    SuccessRate,
    /// Mean over seeds of the mean steps of the last 5 episodes (Table 3's column).
    StepsAfterConvergence,
    /// Fraction of seeds converged (strict reading) by the bound's `by_episode`.
    ConvergedFraction,
    /// Mean over the converged seeds of the success rate from the converged episode on.
    SuccessFromConverged,
    /// Median over seeds of each run's median adjustment steps.
    MedianSteps,
    /// Mean over seeds of the mean cumulative reward of the last 5 episodes.
    RewardAfterConvergence,
    /// Mean over seeds of the success rate of the saved policy run greedily.
    PolicySuccess,
    /// (ddpg) Median over seeds of the episode by which the replay memory was full.
    MemoryFullEpisode,
    /// Mean over seeds of the mean reward of the saved policy run greedily.
    PolicyReward,
    /// (sarsa, ddpg) [`Quantity::PolicyReward`] minus the mean reward of the best constant
    /// stiffness of the sweep on the same starts: for SARSA the best single stiffness on
    /// every axis, for DDPG the best of the grid. Positive: the learner beats the constant.
    PolicyRewardMinusBestConstant,
    /// (sarsa, ddpg, fuzzy, constant) The success rate of the robustness table's row at a
    /// condition, an index into [`CONDITIONS`]: `success_at.<condition key>`, e.g.
    /// `ddpg.success_at.tilt_10_15`; `constant` is the sweep's best constant.
    SuccessAt(usize),
    /// The mean reward of the same row: `reward_at.<condition key>`.
    RewardAt(usize),
}

/// The prefixes of the quantities of the robustness table, `<prefix>.<condition key>`.
const SUCCESS_AT: &str = "success_at";
const REWARD_AT: &str = "reward_at";

impl Quantity {
    /// Every quantity, in the order the expectations files document them.
    pub const ALL: [Quantity; 10] = [
        Quantity::SuccessRate,
        Quantity::StepsAfterConvergence,
        Quantity::ConvergedFraction,
        Quantity::SuccessFromConverged,
        Quantity::MedianSteps,
        Quantity::RewardAfterConvergence,
        Quantity::PolicySuccess,
        Quantity::MemoryFullEpisode,
        Quantity::PolicyReward,
        Quantity::PolicyRewardMinusBestConstant,
    ];

    /// The name written in an expectations file.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::SuccessRate => "success_rate",
            Quantity::StepsAfterConvergence => "steps_after_convergence",
            Quantity::ConvergedFraction => "converged_fraction",
            Quantity::SuccessFromConverged => "success_from_converged",
            Quantity::MedianSteps => "median_steps",
            Quantity::RewardAfterConvergence => "reward_after_convergence",
            Quantity::PolicySuccess => "policy_success",
            Quantity::MemoryFullEpisode => "memory_full_episode",
            Quantity::PolicyReward => "policy_reward",
            Quantity::PolicyRewardMinusBestConstant => "policy_reward_minus_best_constant",
            Quantity::SuccessAt(_) => SUCCESS_AT,
            Quantity::RewardAt(_) => REWARD_AT,
        }
    }

    /// Whether the quantity is read from the robustness table.
    pub fn needs_robustness(self) -> bool {
        matches!(self, Quantity::SuccessAt(_) | Quantity::RewardAt(_))
    }

    /// How the per-run figures are combined over the seeds, as a check line names it.
    pub fn statistic(self) -> &'static str {
        match self {
            Quantity::StepsAfterConvergence
            | Quantity::SuccessRate
            | Quantity::SuccessFromConverged
            | Quantity::RewardAfterConvergence
            | Quantity::PolicySuccess
            | Quantity::PolicyReward
            | Quantity::PolicyRewardMinusBestConstant
            | Quantity::SuccessAt(_)
            | Quantity::RewardAt(_) => "mean",
            Quantity::MedianSteps | Quantity::MemoryFullEpisode => "median",
            Quantity::ConvergedFraction => "fraction",
        }
    }
}

impl fmt::Display for Quantity {
    /// As written in an expectations file: `success_rate`, `success_at.tilt_10_15`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Quantity::SuccessAt(c) | Quantity::RewardAt(c) => {
                write!(f, "{}.{}", self.name(), CONDITIONS[c].key())
            }
            _ => f.write_str(self.name()),
        }
    }
}

impl FromStr for Quantity {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if let Some((prefix, key)) = s.split_once('.')
            && [SUCCESS_AT, REWARD_AT].contains(&prefix)
        {
            let c = CONDITIONS.iter().position(|c| c.key() == key).ok_or_else(|| {
                format!(
                    "unknown robustness condition `{key}` in `{s}`, expected one of {}",
                    crate::experiment::robustness::Condition::keys().join(", ")
                )
            })?;
            return Ok(if prefix == SUCCESS_AT {
                Quantity::SuccessAt(c)
            } else {
                Quantity::RewardAt(c)
            });
        }
        Quantity::ALL.into_iter().find(|q| q.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Quantity::ALL.iter().map(|q| q.name()).collect();
            format!(
                "unknown metric `{s}`, expected one of {}, {SUCCESS_AT}.<condition>, \
                 {REWARD_AT}.<condition>",
                names.join(", ")
            )
        })
    }
}

/// One experiment's quantity, written `"<experiment>.<quantity>"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Term {
    /// The experiment whose runs are summarised.
    pub experiment: ExperimentKind,
    /// What is computed over them.
    pub quantity: Quantity,
}

impl FromStr for Term {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let (experiment, quantity) = text.trim().split_once('.').ok_or_else(|| {
            format!(
                "a metric reads `<experiment>.<metric>`, e.g. `sarsa.success_rate`, got `{text}`"
            )
        })?;
        let experiment = experiment.parse().map_err(|e| format!("`{text}`: {e}"))?;
        let quantity: Quantity = quantity.parse().map_err(|e| format!("`{text}`: {e}"))?;
        if quantity.needs_robustness() && Method::of_kind(experiment).is_none() {
            return Err(format!(
                "`{text}`: the robustness table has sarsa, ddpg, fuzzy and constant (the \
                 sweep's best), not {experiment}"
            ));
        }
        Ok(Term { experiment, quantity })
    }
}

impl TryFrom<String> for Term {
    type Error = String;

    fn try_from(text: String) -> std::result::Result<Self, String> {
        text.parse()
    }
}

impl From<Term> for String {
    fn from(term: Term) -> Self {
        term.to_string()
    }
}

impl fmt::Display for Term {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.experiment, self.quantity)
    }
}

/// What a bound constrains: one experiment's quantity, or the difference of two.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// `"sarsa.success_rate"`.
    Of(Term),
    /// `{ difference = ["a", "b"] }`: a − b, for orderings between experiments.
    Difference(Term, Term),
}

impl Metric {
    /// The terms, one or two.
    pub fn terms(&self) -> Vec<Term> {
        match *self {
            Metric::Of(t) => vec![t],
            Metric::Difference(a, b) => vec![a, b],
        }
    }

    /// Whether the metric is read from the robustness table.
    pub fn needs_robustness(&self) -> bool {
        self.terms().iter().any(|t| t.quantity.needs_robustness())
    }

    /// Whether the metric needs a bound's `by_episode` (it involves `converged_fraction`).
    pub fn needs_episode(&self) -> bool {
        self.terms().iter().any(|t| t.quantity == Quantity::ConvergedFraction)
    }
}

impl fmt::Display for Metric {
    /// As a check line prints it: `sarsa.success_rate`, `a - b`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Metric::Of(t) => write!(f, "{t}"),
            Metric::Difference(a, b) => write!(f, "{a} - {b}"),
        }
    }
}

/// The table form of [`Metric::Difference`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DifferenceFile {
    difference: (Term, Term),
}

impl Serialize for Metric {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Metric::Of(t) => serializer.serialize_str(&t.to_string()),
            Metric::Difference(a, b) => {
                let mut map = serializer.serialize_map(Some(1))?;
                map.serialize_entry("difference", &(a, b))?;
                map.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Metric {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        struct Form;
        impl<'de> Visitor<'de> for Form {
            type Value = Metric;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "\"<experiment>.<metric>\" or { difference = [\"<experiment>.<metric>\", \
                     \"<experiment>.<metric>\"] }",
                )
            }

            fn visit_str<E: de::Error>(self, text: &str) -> std::result::Result<Metric, E> {
                text.parse().map(Metric::Of).map_err(E::custom)
            }

            fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<Metric, A::Error> {
                let file = DifferenceFile::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(Metric::Difference(file.difference.0, file.difference.1))
            }
        }
        deserializer.deserialize_any(Form)
    }
}

/// One bound of an expectations file.
///
/// At least one of `min`, `max` (inclusive), `above`, `below` (strict) must be given. A
/// metric involving `converged_fraction` needs `by_episode`; no other takes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bound {
    /// The metric.
    pub metric: Metric,
    /// For `converged_fraction`: the episode by which a seed must have converged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub by_episode: Option<usize>,
    /// The value must be ≥ this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The value must be ≤ this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The value must be > this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    /// The value must be < this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// Why the bound is what it is (the issue or paper figure it encodes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// The file format of `experiments/expectations.toml`: how many seeds the reproduction
/// behind the check runs, and the bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectations {
    /// Seeds the reproduction runs (1 … seeds) before the check.
    pub seeds: usize,
    /// The bounds, checked in order.
    #[serde(default, rename = "bound")]
    pub bounds: Vec<Bound>,
}

/// Most seeds an expectations file may ask for.
const MAX_SEEDS: usize = 10_000;

impl Expectations {
    /// Parse the TOML `text` of `file` and validate it.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let e: Expectations = toml::from_str(text).map_err(|e| {
            Error::format(file, format!("not a valid expectations file: {}", e.to_string().trim()))
        })?;
        e.validate(file)?;
        Ok(e)
    }

    /// Whether a bound reads the robustness table (so `pegrl check` must make it).
    pub fn needs_robustness(&self) -> bool {
        self.bounds.iter().any(|b| b.metric.needs_robustness())
    }

    /// Read and validate `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Expectations::parse(&text, &path.display().to_string())
    }

    /// Check the seed count and every bound, naming `bound[i].<field>`.
    pub fn validate(&self, file: &str) -> Result<()> {
        if !(1..=MAX_SEEDS).contains(&self.seeds) {
            return Err(Error::config(
                file,
                "seeds",
                format!("must be in [1, {MAX_SEEDS}], got {}", self.seeds),
            ));
        }
        for (i, b) in self.bounds.iter().enumerate() {
            let field = |f: &str| format!("bound[{i}].{f}");
            match (b.metric.needs_episode(), b.by_episode) {
                (true, None) => {
                    return Err(Error::config(
                        file,
                        field("by_episode"),
                        format!(
                            "`{}` needs by_episode, the episode by which a seed must converge",
                            b.metric
                        ),
                    ));
                }
                (false, Some(_)) => {
                    return Err(Error::config(
                        file,
                        field("by_episode"),
                        format!("only converged_fraction takes by_episode, not `{}`", b.metric),
                    ));
                }
                (true, Some(0)) => {
                    return Err(Error::config(
                        file,
                        field("by_episode"),
                        "must be at least 1, got 0",
                    ));
                }
                _ => {}
            }
            let limits = [("min", b.min), ("max", b.max), ("above", b.above), ("below", b.below)];
            if limits.iter().all(|(_, v)| v.is_none()) {
                return Err(Error::config(
                    file,
                    field("metric"),
                    format!("`{}` has no min, max, above or below", b.metric),
                ));
            }
            for (name, v) in limits {
                if let Some(v) = v
                    && !v.is_finite()
                {
                    return Err(Error::config(
                        file,
                        field(name),
                        format!("must be a finite number, got {v}"),
                    ));
                }
            }
            let lower = b.min.into_iter().chain(b.above).fold(f64::NEG_INFINITY, f64::max);
            let upper = b.max.into_iter().chain(b.below).fold(f64::INFINITY, f64::min);
            if lower > upper {
                return Err(Error::config(
                    file,
                    field("metric"),
                    format!(
                        "`{}`: the bounds admit no value (lower {lower} > upper {upper})",
                        b.metric
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Bound {
    /// Whether `value` satisfies the bound (NaN never does).
    pub fn holds(&self, value: f64) -> bool {
        !value.is_nan()
            && self.min.is_none_or(|m| value >= m)
            && self.max.is_none_or(|m| value <= m)
            && self.above.is_none_or(|m| value > m)
            && self.below.is_none_or(|m| value < m)
    }

    /// The metric as printed: `by_episode` shown where it applies.
    pub fn label(&self) -> String {
        match self.by_episode {
            Some(n) => format!("{} (by episode {n})", self.metric),
            None => self.metric.to_string(),
        }
    }

    /// The admitted values as an interval, e.g. `[6, 9]`, `[0.95, ∞)`, `(0, ∞)`.
    pub fn interval(&self) -> String {
        // The tighter of an inclusive and a strict limit on one side decides the bracket.
        let lower = match (self.min, self.above) {
            (Some(m), Some(a)) if a >= m => Some((a, '(')),
            (Some(m), _) => Some((m, '[')),
            (None, Some(a)) => Some((a, '(')),
            (None, None) => None,
        };
        let upper = match (self.max, self.below) {
            (Some(m), Some(b)) if b <= m => Some((b, ')')),
            (Some(m), _) => Some((m, ']')),
            (None, Some(b)) => Some((b, ')')),
            (None, None) => None,
        };
        let (lo, lb) = lower.map_or(("−∞".to_string(), '('), |(v, c)| (number(v), c));
        let (hi, hb) = upper.map_or(("∞".to_string(), ')'), |(v, c)| (number(v), c));
        format!("{lb}{lo}, {hi}{hb}")
    }
}

/// A value for a check line: at most 4 decimals, no trailing zeros.
fn number(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    let r = (x * 1e4).round() / 1e4;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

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
    if per < experiment::EVAL_EPISODES {
        return Err(format!(
            "the robustness table's {} row at {key} has {per} episodes per evaluation, fewer \
             than the default evaluation's {} (made with pegrl robustness --episodes {per}; \
             run pegrl robustness without --episodes)",
            t.experiment,
            experiment::EVAL_EPISODES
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
    // A figure of the saved policy's evaluation, which every run must have.
    let evaluated = |present: usize, value: f64| {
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
    };
    let with_evaluation = rs.iter().filter(|r| r.policy_success.is_some()).count();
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
            if t.quantity == Quantity::PolicyRewardMinusBestConstant
                && !matches!(t.experiment, ExperimentKind::Sarsa | ExperimentKind::Ddpg)
            {
                return Err(format!(
                    "only sarsa and ddpg choose a stiffness to compare, not {}",
                    t.experiment
                ));
            }
            let reward = evaluated(with_evaluation, row.policy_reward.mean)?;
            if t.quantity == Quantity::PolicyReward {
                reward
            } else {
                let Some(b) = baseline else {
                    return Err("no finished constant-stiffness sweep (sweep/, as pegrl \
                                reproduce writes it)"
                        .to_string());
                };
                reward - b.for_experiment(t.experiment).mean_reward
            }
        }
        Quantity::PolicySuccess => evaluated(with_evaluation, row.policy_success.mean)?,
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
///   by `pegrl reproduce` ([`crate::experiment::eval_config`]:
///   [`crate::experiment::EVAL_EPISODES`] episodes, the evaluation seed; what
///   `pegrl eval --policy <run>` gives), missing when a run has no such evaluation
///   ([`crate::report::evaluation_of`]);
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

/// Why `opts.out` is not a finished reproduction of exactly `opts` (unsharded, the default
/// sweep grid), `None` when it is. "Exactly" means: every job's run folder is finished
/// (`DONE`) under the configuration the job would run ([`reproduce::Job::config`], so the
/// same experiments, seeds, episodes, overlay and defaults), every learning run has its
/// saved policy's default evaluation, the folder holds no other finished run (no other
/// seeds), and the sweep is finished over the default grid. Such a folder is what
/// `pegrl reproduce` with `opts` would leave after running nothing, so checking it gives
/// the lines a fresh reproduction would. With `needs_robustness` (the expectations have a
/// bound on the robustness table) the table must also be current.
pub fn unfinished_reproduction(
    opts: &ReproduceOptions,
    needs_robustness: bool,
) -> Result<Option<String>> {
    let out = &opts.out;
    if !out.is_dir() {
        return Ok(Some(format!("{} does not exist", out.display())));
    }
    let all = reproduce::all_jobs(opts);
    for job in &all {
        let cfg = job.config(opts)?;
        let dir = run_dir(out, job.kind, job.seed);
        if !dir.join(files::DONE).is_file() {
            return Ok(Some(format!("{} is missing or unfinished", dir.display())));
        }
        let same = ExperimentConfig::load(&dir.join(files::CONFIG)).is_ok_and(|c| c == cfg);
        if !same {
            return Ok(Some(format!(
                "{} ran another configuration (episodes, overlay or defaults)",
                dir.display()
            )));
        }
        if experiment::policy_path(&dir, job.kind).is_some()
            && evaluation_of(&dir.join(files::EVAL_DIR), &cfg).is_none()
        {
            return Ok(Some(format!("{} has no default evaluation", dir.display())));
        }
    }
    let found: usize = read_runs(out)?.values().map(Vec::len).sum();
    if found != all.len() {
        return Ok(Some(format!(
            "{} holds {found} finished runs, not the {} of {} seeds",
            out.display(),
            all.len(),
            opts.seeds
        )));
    }
    let sweep_cfg = reproduce::sweep_config(opts)?;
    let grid =
        opts.sweep_grid.clone().unwrap_or_else(|| sweep_cfg.discrete.stiffness_actions.clone());
    let sweep_dir = out.join(reproduce::SWEEP_DIR);
    if !reproduce::sweep_finished(&sweep_dir, &sweep_cfg, &grid) {
        return Ok(Some(format!("{} is not the finished sweep", sweep_dir.display())));
    }
    // `pegrl reproduce` with `opts` makes the robustness table too; when a bound reads it, one
    // that is missing,
    // fails its manifest, is shorter than the default evaluation or stale (its evaluations
    // are not of these runs) would fail or mislead the robustness bounds.
    if needs_robustness && let Some(why) = robustness_not_current(out)? {
        return Ok(Some(why));
    }
    Ok(None)
}

/// Why the robustness table of the reproduction `out` is not the one `pegrl robustness`
/// would make of its runs now, `None` when it is: the table is there, its manifest holds,
/// every evaluation ran the default evaluation's episodes, and every run's evaluation at
/// the training condition is finished under the run's policy and configuration.
fn robustness_not_current(out: &Path) -> Result<Option<String>> {
    use crate::experiment::robustness::{self, ROBUSTNESS_DIR};
    let rows = match crate::report::robustness::read(out) {
        Ok(Some(rows)) => rows,
        Ok(None) => {
            return Ok(Some(format!(
                "{} has no robustness table (made with --no-robustness?)",
                out.display()
            )));
        }
        Err(e) => return Ok(Some(e.to_string())),
    };
    match crate::report::robustness::episodes_per_evaluation(&rows) {
        Some(n) if n >= experiment::EVAL_EPISODES => {}
        n => {
            return Ok(Some(format!(
                "its robustness table has {} episodes per evaluation, not the default {}",
                n.unwrap_or(0),
                experiment::EVAL_EPISODES
            )));
        }
    }
    let subjects = match robustness::subjects(out, experiment::EVAL_EPISODES) {
        Ok(s) => s,
        Err(e) => return Ok(Some(e.to_string())),
    };
    let training = &CONDITIONS[0];
    for s in &subjects.list {
        let dir = s.dir(&out.join(ROBUSTNESS_DIR), training);
        let cfg = ExperimentConfig::load(&dir.join(files::CONFIG)).ok();
        let policy = crate::experiment::manifest::manifest(&dir).and_then(|m| m.policy_sha256);
        if crate::experiment::manifest::damage(&dir).is_some()
            || cfg.as_ref() != Some(&s.config)
            || policy != s.policy_sha256
        {
            return Ok(Some(format!(
                "its robustness table is stale: {} is not the evaluation of the run's policy \
                 and configuration now",
                dir.display()
            )));
        }
    }
    Ok(None)
}

/// Whether every line passed (the check's exit status is 0 exactly then).
pub fn all_pass(lines: &[CheckLine]) -> bool {
    lines.iter().all(|l| l.pass)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::stats::ConvergenceRule;
    use crate::report::table3::tests::records;

    #[test]
    fn metrics_parse_into_their_terms() {
        let term = |e, q| Term { experiment: e, quantity: q };
        let e: Expectations = toml::from_str(
            "seeds = 1\n[[bound]]\nmetric = \"ddpg.memory_full_episode\"\nmax = 1\n\
             [[bound]]\nmetric = { difference = [\"fuzzy.success_rate\", \"position.success_rate\"] }\nabove = 0\n",
        )
        .unwrap();
        assert_eq!(
            e.bounds[0].metric,
            Metric::Of(term(ExperimentKind::Ddpg, Quantity::MemoryFullEpisode))
        );
        let difference = Metric::Difference(
            term(ExperimentKind::Fuzzy, Quantity::SuccessRate),
            term(ExperimentKind::Position, Quantity::SuccessRate),
        );
        assert_eq!(e.bounds[1].metric, difference);
        assert_eq!(difference.to_string(), "fuzzy.success_rate - position.success_rate");
        // Written back in the same two forms.
        let back: Expectations = toml::from_str(&toml::to_string(&e).unwrap()).unwrap();
        assert_eq!(back, e);
        for q in Quantity::ALL {
            assert_eq!(q.name().parse::<Quantity>(), Ok(q));
        }
    }

    #[test]
    fn bad_metrics_are_refused_naming_what_is_allowed() {
        let refused = |metric: &str, mentions: &[&str]| {
            let text = format!("seeds = 1\n[[bound]]\nmetric = {metric}\nmin = 0\n");
            let e = Expectations::parse(&text, "e.toml").unwrap_err().to_string();
            assert!(e.contains("e.toml"), "{e}");
            for m in mentions {
                assert!(e.contains(m), "{metric}: `{m}` missing from: {e}");
            }
        };
        refused(
            "\"sarsa.nope\"",
            &["unknown metric `nope`", "success_rate", "memory_full_episode"],
        );
        refused("\"walk.success_rate\"", &["walk", "constant, position, fuzzy, sarsa, ddpg"]);
        refused("\"sarsa\"", &["`<experiment>.<metric>`", "`sarsa`"]);
        // The old hand-written difference is no longer a metric name.
        refused(
            "\"fuzzy.success_rate - sarsa.success_rate\"",
            &["unknown metric `success_rate - sarsa.success_rate`"],
        );
        refused("{ difference = [\"fuzzy.success_rate\"] }", &["difference"]);
        refused(
            "{ difference = [\"fuzzy.success_rate\", \"sarsa.bogus\"] }",
            &["unknown metric `bogus`"],
        );
        refused("{ sum = [\"fuzzy.success_rate\", \"sarsa.success_rate\"] }", &["sum"]);
        refused("3", &["<experiment>.<metric>"]);
    }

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

    #[test]
    fn bound_interval_and_holds() {
        let b = |min, max, above, below| Bound {
            metric: Metric::Of("sarsa.success_rate".parse().unwrap()),
            by_episode: None,
            min,
            max,
            above,
            below,
            why: None,
        };
        assert_eq!(b(Some(6.0), Some(9.0), None, None).interval(), "[6, 9]");
        assert_eq!(b(Some(0.95), None, None, None).interval(), "[0.95, ∞)");
        assert_eq!(b(None, None, None, Some(0.5)).interval(), "(−∞, 0.5)");
        assert_eq!(b(None, None, Some(0.0), None).interval(), "(0, ∞)");
        assert!(b(None, None, Some(0.0), None).holds(0.1));
        assert!(!b(None, None, Some(0.0), None).holds(0.0));
        assert!(b(Some(0.0), None, None, None).holds(0.0));
        assert!(!b(Some(6.0), Some(9.0), None, None).holds(f64::NAN));
        assert!(!b(None, None, None, Some(0.5)).holds(0.5));
    }

    #[test]
    fn expectations_reject_bad_bounds() {
        let bad = |text: &str, field: &str| {
            let msg = Expectations::parse(text, "e.toml").unwrap_err().to_string();
            assert!(msg.contains(field), "{msg}");
        };
        bad("seeds = 0", "seeds");
        // A bad metric is refused while the file is read, pointing at its line.
        bad("seeds = 3\n[[bound]]\nmetric = \"sarsa.nope\"\nmin = 1", "line 3");
        bad("seeds = 3\n[[bound]]\nmetric = \"walk.success_rate\"\nmin = 1", "line 3");
        bad(
            "seeds = 3\n[[bound]]\nmetric = \"sarsa.converged_fraction\"\nmin = 0.8",
            "bound[0].by_episode",
        );
        bad(
            "seeds = 3\n[[bound]]\nmetric = \"sarsa.success_rate\"\nby_episode = 3\nmin = 0.8",
            "bound[0].by_episode",
        );
        bad("seeds = 3\n[[bound]]\nmetric = \"sarsa.success_rate\"", "bound[0].metric");
        bad(
            "seeds = 3\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 2\nmax = 1",
            "bound[0].metric",
        );
        assert!(Expectations::parse("seeds = 3\nfoo = 1", "e.toml").is_err());
        let ok = Expectations::parse(
            "seeds = 3\n[[bound]]\nmetric = { difference = [\"fuzzy.steps_after_convergence\", \"sarsa.steps_after_convergence\"] }\nabove = 0",
            "e.toml",
        )
        .unwrap();
        assert_eq!(ok.bounds.len(), 1);
    }

    #[test]
    fn shipped_expectations_parse() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/expectations.toml");
        let e = Expectations::load(&path).unwrap();
        assert_eq!(e.seeds, 10);
        assert_eq!(e.bounds.len(), 23);
        assert!(e.needs_robustness());
    }

    /// A robustness metric names its condition; it prints as it is written.
    #[test]
    fn robustness_metrics_parse_and_print() {
        for text in [
            "ddpg.success_at.tilt_10_15",
            "fuzzy.reward_at.offset_1.5_2",
            "constant.success_at.training",
        ] {
            let term: Term = text.parse().unwrap();
            assert!(term.quantity.needs_robustness());
            assert_eq!(term.to_string(), text);
        }
        assert!(!"ddpg.policy_success".parse::<Term>().unwrap().quantity.needs_robustness());
        let e = "sarsa.success_at.tilt_1_2".parse::<Term>().unwrap_err();
        assert!(e.contains("tilt_1_2") && e.contains("clearance_2.5"), "{e}");
    }

    #[test]
    fn numbers_print_with_at_most_four_decimals() {
        assert_eq!(number(5.2), "5.2");
        assert_eq!(number(1.0 / 3.0), "0.3333");
    }
}
