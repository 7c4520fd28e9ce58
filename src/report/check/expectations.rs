//! The expectations file (`experiments/expectations.toml`, `experiments/regression.toml`):
//! how many seeds the reproduction behind a check runs, and bounds on named metrics.
//!
//! A bound names its metric as `"<experiment>.<quantity>"`, e.g. `"sarsa.success_rate"`,
//! or, for an ordering between experiments, as the difference of two such,
//! `{ difference = ["fuzzy.steps_after_convergence", "sarsa.steps_after_convergence"] }`
//! (the first minus the second). Both are read into [`Metric`] when the file is read, so a
//! misspelt experiment or quantity is an error naming the bound before anything runs.

use crate::config::kind::ExperimentKind;
use crate::error::{Error, Result};
use crate::experiment::reproduce::MAX_SEEDS;
use crate::experiment::robustness::{CONDITIONS, Condition, Method};
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// A quantity of one experiment over its seeds, as [`crate::report::check::metric_value`] computes it. Those
/// that Table 3 also shows are read from its row ([`crate::report::table3::OurRow`]), so the two never disagree.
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
                    Condition::keys().join(", ")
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
pub(crate) fn number(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    let r = (x * 1e4).round() / 1e4;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(e.bounds.len(), 24);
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
