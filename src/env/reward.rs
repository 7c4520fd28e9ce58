//! The paper's fuzzy reward r = R_t + R_p (paper §2.2.2, docs/model.md §4), shared by SARSA,
//! DDPG and the reporting of all four experiments.
//!
//! R_t, the process reward of one adjustment step, is a Mamdani inference
//! ([`crate::fuzzy::mamdani`]) over the insertion depth h before the step and the depth change Δh
//! of the step. Its output lies in [−1, 0]: at equal h a larger Δh scores higher, and at
//! equal Δh a larger previous h scores higher (the paper's two monotonicity statements),
//! so a fast, steady insertion collects little negative reward and a stalled or
//! retreating peg near the mouth collects nearly −1 per step. R_p punishes a failed
//! episode once, on its last step: a force-limit, bottomed or step-limit penalty, all ≤ 0 and
//! large enough to dominate the process reward of a whole normal episode.
//!
//! The default rule table is additive: depth set i (mouth … bottom) and depth-change set
//! j (back … fast) conclude the output set `R{i + j}`, `R0` ≈ −0.95 … `R8` ≈ −0.03. With
//! it, a steady insertion of 30 mm collects −1.1 in 4 steps, −2.4 in 7 steps (≈ 4.3 mm
//! each), −4.3 in 10, −8.0 in 16 (≈ 1.9 mm each) and −16 in 30 steps; the paper reports
//! ≈ −2.8 for 7-step SARSA and ≈ −10 for the 16-step fuzzy controller. A failure costs
//! −10 on top.
//!
//! The first input of `process` is the previous depth h (mm), the second the depth change
//! Δh (mm per adjustment step), whatever their names; values outside a range are clamped
//! to it. The output range must lie in (−∞, 0] so that R_t ≤ 0.
//!
//! # File format
//!
//! The `[reward]` table of an experiment file (abridged; see [`crate::fuzzy::mamdani`] for the
//! system format and `toml::to_string(&RewardConfig::default())` for the full default):
//!
//! ```toml
//! [reward]
//! force_limit_penalty = -10.0
//! step_limit_penalty = -10.0
//! bottomed_penalty = -10.0
//!
//! [[reward.process.inputs]]
//! name = "depth"
//! range = [0.0, 35.0]
//! sets = [
//!     { name = "mouth", shape = "triangle", points = [0.0, 0.0, 8.0] },
//!     { name = "shallow", shape = "triangle", points = [0.0, 8.0, 16.0] },
//!     # … middle, deep …
//!     { name = "bottom", shape = "trapezoid", points = [24.0, 30.0, 35.0, 35.0] },
//! ]
//!
//! [[reward.process.inputs]]
//! name = "depth_change"
//! range = [-5.0, 10.0]
//! sets = [
//!     { name = "back", shape = "trapezoid", points = [-5.0, -5.0, -1.0, 0.0] },
//!     # … stall, slow, good …
//!     { name = "fast", shape = "trapezoid", points = [4.0, 6.0, 10.0, 10.0] },
//! ]
//!
//! [reward.process.output]
//! name = "process_reward"
//! range = [-1.0, 0.0]
//! sets = [
//!     { name = "R0", shape = "triangle", points = [-0.98, -0.95, -0.92] },
//!     # … R1 … R7 …
//!     { name = "R8", shape = "triangle", points = [-0.06, -0.03, 0.0] },
//! ]
//!
//! [reward.process.rules]   # rows: depth sets; columns: depth_change = back … fast
//! mouth = ["R0", "R1", "R2", "R3", "R4"]
//! # … shallow, middle, deep …
//! bottom = ["R4", "R5", "R6", "R7", "R8"]
//! ```

use crate::env::Outcome;
use crate::error::{Error, Result};
use crate::fuzzy::mamdani::{FuzzySet, FuzzyVariable, MamdaniSystem, Rule};
use serde::{Deserialize, Serialize};

/// Configuration of the reward.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// R_p of an episode that ends because the contact force exceeded its limit (≤ 0).
    pub force_limit_penalty: f64,
    /// R_p of an episode that ends because the step budget ran out (≤ 0).
    pub step_limit_penalty: f64,
    /// R_p of an episode that ends with the peg pressing the hole's floor (≤ 0). Absent
    /// from a file written before this outcome existed, it takes the force-limit default.
    #[serde(default = "default_bottomed_penalty")]
    pub bottomed_penalty: f64,
    /// The process reward R_t: inputs previous depth h (mm) and depth change Δh (mm per
    /// adjustment step), output in [−1, 0].
    pub process: MamdaniSystem,
}

fn default_bottomed_penalty() -> f64 {
    -10.0
}

/// Names of the default input sets, from worst to best.
const DEPTH_SETS: [&str; 5] = ["mouth", "shallow", "middle", "deep", "bottom"];
const CHANGE_SETS: [&str; 5] = ["back", "stall", "slow", "good", "fast"];

/// Centres of the default output sets `R0` (worst) … `R8` (best), in hundredths so that
/// the written points are round numbers. The rule for depth set i and depth-change set j
/// concludes `R{i + j}`: the table strictly increases along every row and column. A
/// merely non-decreasing table is not enough, because with max aggregation two
/// neighbouring rules that share a conclusion let the lower set gain weight while the
/// inputs improve, and the centroid dips.
const LEVEL_CENTRES: [i32; 9] = [-95, -85, -72, -58, -45, -32, -20, -10, -3];

/// Half-width of the default output triangles, in hundredths. They are narrow, symmetric
/// and disjoint, so that a set's clip level changes its weight in the centroid but never
/// its position.
const LEVEL_HALF_WIDTH: i32 = 3;

impl Default for RewardConfig {
    fn default() -> Self {
        let depth = FuzzyVariable {
            name: "depth".into(),
            range: [0.0, 35.0],
            sets: vec![
                FuzzySet::triangle("mouth", 0.0, 0.0, 8.0),
                FuzzySet::triangle("shallow", 0.0, 8.0, 16.0),
                FuzzySet::triangle("middle", 8.0, 16.0, 24.0),
                FuzzySet::triangle("deep", 16.0, 24.0, 30.0),
                FuzzySet::trapezoid("bottom", 24.0, 30.0, 35.0, 35.0),
            ],
        };
        // ≈ 4–5 mm per step is what a good controller achieves (30 mm in ≈ 7 steps).
        let depth_change = FuzzyVariable {
            name: "depth_change".into(),
            range: [-5.0, 10.0],
            sets: vec![
                FuzzySet::trapezoid("back", -5.0, -5.0, -1.0, 0.0),
                FuzzySet::triangle("stall", -1.0, 0.0, 2.0),
                FuzzySet::triangle("slow", 0.0, 2.0, 4.0),
                FuzzySet::triangle("good", 2.0, 4.0, 6.0),
                FuzzySet::trapezoid("fast", 4.0, 6.0, 10.0, 10.0),
            ],
        };
        let output = FuzzyVariable {
            name: "process_reward".into(),
            range: [-1.0, 0.0],
            sets: LEVEL_CENTRES
                .iter()
                .enumerate()
                .map(|(level, &centre)| {
                    let at = |hundredths: i32| f64::from(hundredths) / 100.0;
                    let w = LEVEL_HALF_WIDTH;
                    FuzzySet::triangle(
                        &format!("R{level}"),
                        at(centre - w),
                        at(centre),
                        at(centre + w),
                    )
                })
                .collect(),
        };
        let mut rules = Vec::new();
        for (i, depth_set) in DEPTH_SETS.iter().enumerate() {
            for (j, change_set) in CHANGE_SETS.iter().enumerate() {
                let then = format!("R{}", i + j);
                rules.push(Rule::new(&[("depth", depth_set), ("depth_change", change_set)], &then));
            }
        }
        RewardConfig {
            force_limit_penalty: -10.0,
            step_limit_penalty: -10.0,
            bottomed_penalty: default_bottomed_penalty(),
            process: MamdaniSystem {
                default: None,
                inputs: vec![depth, depth_change],
                output,
                rules,
            },
        }
    }
}

/// The most negative reward of one step that a configuration may give, as a penalty or as
/// the process reward's lower bound: 10⁵ times the paper's penalty (−10). A return sums
/// up to `task.max_steps` (at most 10⁴) rewards, and SARSA's Q-values and DDPG's critic
/// (which learns in single precision) hold such sums: bounded so, a return stays within
/// ±2·10¹⁰, where every sum is finite and Table 3 prints it in a few digits; −1e308 gave a
/// Q-value of −inf part-way through training.
pub const REWARD_MIN: f64 = -1e6;

impl RewardConfig {
    /// Checks the penalties and the process system; fields are named under `reward.`. Each
    /// penalty and the process reward's lower bound must lie in [[`REWARD_MIN`], 0].
    pub fn validate(&self, file: &str) -> Result<()> {
        let why = "so that a return of up to task.max_steps steps stays finite; the paper's \
                   penalties are -10";
        for (field, value) in [
            ("reward.force_limit_penalty", self.force_limit_penalty),
            ("reward.step_limit_penalty", self.step_limit_penalty),
            ("reward.bottomed_penalty", self.bottomed_penalty),
        ] {
            if !(value.is_finite() && (REWARD_MIN..=0.0).contains(&value)) {
                return Err(Error::config(
                    file,
                    field,
                    format!("must be in [{REWARD_MIN:e}, 0] ({why}), got {value}"),
                ));
            }
        }
        self.process.validate(file, "reward.process")?;
        if self.process.inputs.len() != 2 {
            return Err(Error::config(
                file,
                "reward.process.inputs",
                format!(
                    "must be exactly 2 variables (previous depth in mm, depth change in mm), \
                     got {}",
                    self.process.inputs.len()
                ),
            ));
        }
        let [lo, hi] = self.process.output.range;
        if hi > 0.0 || lo < REWARD_MIN {
            return Err(Error::config(
                file,
                "reward.process.output.range",
                format!(
                    "must lie in [{REWARD_MIN:e}, 0], so that the process reward is <= 0 and a \
                     return of up to task.max_steps steps stays finite, got [{lo}, {hi}]"
                ),
            ));
        }
        Ok(())
    }
}

/// The reward function.
#[derive(Debug, Clone)]
pub struct Reward {
    config: RewardConfig,
}

impl Reward {
    /// A reward from its configuration (validate it first with [`RewardConfig::validate`]).
    pub fn new(config: RewardConfig) -> Self {
        Reward { config }
    }

    /// The configuration.
    pub fn config(&self) -> &RewardConfig {
        &self.config
    }

    /// R_t of a step that started at depth `previous_depth_mm` and changed the depth by
    /// `depth_change_mm`; in the output range, so ≤ 0.
    pub(crate) fn process_reward(&self, previous_depth_mm: f64, depth_change_mm: f64) -> f64 {
        self.config.process.infer(&[previous_depth_mm, depth_change_mm])
    }

    /// R_p for how the episode ended on this step (`None`: it goes on; success: 0).
    pub fn penalty(&self, outcome: Option<Outcome>) -> f64 {
        match outcome {
            None | Some(Outcome::Success) => 0.0,
            Some(Outcome::ForceLimit) => self.config.force_limit_penalty,
            Some(Outcome::Bottomed) => self.config.bottomed_penalty,
            Some(Outcome::StepLimit) => self.config.step_limit_penalty,
        }
    }

    /// r = R_t + R_p of a step from `previous_depth_mm` to `depth_mm` that ended the
    /// episode with `outcome` (or not, with `None`).
    pub fn reward(&self, previous_depth_mm: f64, depth_mm: f64, outcome: Option<Outcome>) -> f64 {
        self.process_reward(previous_depth_mm, depth_mm - previous_depth_mm) + self.penalty(outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::mamdani::grid;

    #[test]
    fn default_config_validates_and_round_trips_through_toml() {
        let config = RewardConfig::default();
        config.validate("<defaults>").unwrap();
        let text = toml::to_string(&config).unwrap();
        let back: RewardConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, config);
        assert!(text.contains("bottom = [\"R4\", \"R5\", \"R6\", \"R7\", \"R8\"]"), "{text}");
        assert!(text.contains("points = [-0.98, -0.95, -0.92]"), "{text}");
    }

    #[test]
    fn larger_depth_change_scores_higher_at_equal_depth() {
        let reward = Reward::new(RewardConfig::default());
        for h in grid(-1.0, 36.0, 148) {
            let mut last = f64::NEG_INFINITY;
            for dh in grid(-6.0, 11.0, 340) {
                let r = reward.process_reward(h, dh);
                assert!(r >= last - 1e-9, "h = {h}, dh = {dh}: {r} < {last}");
                last = r;
            }
        }
    }

    #[test]
    fn larger_previous_depth_scores_higher_at_equal_change() {
        let reward = Reward::new(RewardConfig::default());
        for dh in grid(-6.0, 11.0, 170) {
            let mut last = f64::NEG_INFINITY;
            for h in grid(-1.0, 36.0, 370) {
                let r = reward.process_reward(h, dh);
                assert!(r >= last - 1e-9, "dh = {dh}, h = {h}: {r} < {last}");
                last = r;
            }
        }
    }

    #[test]
    fn process_reward_is_never_positive_and_spans_its_range() {
        let reward = Reward::new(RewardConfig::default());
        let (mut worst, mut best) = (f64::INFINITY, f64::NEG_INFINITY);
        for h in grid(0.0, 35.0, 70) {
            for dh in grid(-5.0, 10.0, 60) {
                let r = reward.process_reward(h, dh);
                assert!((-1.0..=0.0).contains(&r), "h = {h}, dh = {dh}: {r}");
                worst = worst.min(r);
                best = best.max(r);
            }
        }
        // Backing out at the mouth is nearly the worst; a big step at the bottom ≈ 0.
        assert!(worst < -0.85, "{worst}");
        assert!(best > -0.05, "{best}");
        assert!(reward.process_reward(0.0, -3.0) < -0.85);
        assert!(reward.process_reward(30.0, 6.0) > -0.05);
        assert!(reward.process_reward(27.0, 5.0) > -0.15);
    }

    /// Cumulative process reward of a steady insertion to 30 mm in `steps` equal steps.
    fn steady_episode(reward: &Reward, steps: usize) -> f64 {
        let dh = 30.0 / steps as f64;
        (0..steps).map(|k| reward.reward(k as f64 * dh, (k + 1) as f64 * dh, None)).sum()
    }

    #[test]
    fn fewer_steps_score_higher_and_penalties_dominate() {
        let config = RewardConfig::default();
        let reward = Reward::new(config.clone());
        let fast = steady_episode(&reward, 7);
        let slow = steady_episode(&reward, 16);
        assert!(fast > slow, "7 steps {fast}, 16 steps {slow}");
        assert!((-3.0..-0.5).contains(&fast), "7 steps: {fast}");
        assert!((-10.0..-4.0).contains(&slow), "16 steps: {slow}");
        // A failure must cost more than the slowest successful insertion.
        assert!(config.force_limit_penalty < slow && config.step_limit_penalty < slow);
        assert!(config.bottomed_penalty < slow);

        assert_eq!(reward.penalty(None), 0.0);
        assert_eq!(reward.penalty(Some(Outcome::Success)), 0.0);
        assert_eq!(reward.penalty(Some(Outcome::ForceLimit)), config.force_limit_penalty);
        assert_eq!(reward.penalty(Some(Outcome::StepLimit)), config.step_limit_penalty);
        assert_eq!(reward.penalty(Some(Outcome::Bottomed)), config.bottomed_penalty);
        let r_t = reward.process_reward(12.0, 3.0);
        assert_eq!(reward.reward(12.0, 15.0, None), r_t);
        assert_eq!(reward.reward(12.0, 15.0, Some(Outcome::Success)), r_t);
        assert_eq!(
            reward.reward(12.0, 15.0, Some(Outcome::ForceLimit)),
            r_t + config.force_limit_penalty
        );
        assert_eq!(
            reward.reward(12.0, 15.0, Some(Outcome::StepLimit)),
            r_t + config.step_limit_penalty
        );
    }

    #[test]
    fn a_reward_table_written_before_the_bottomed_outcome_still_loads() {
        let text = toml::to_string(&RewardConfig::default()).unwrap();
        let old: String = text
            .lines()
            .filter(|l| !l.starts_with("bottomed_penalty"))
            .map(|l| l.to_owned() + "\n")
            .collect();
        assert_ne!(old, text);
        let parsed: RewardConfig = toml::from_str(&old).unwrap();
        assert_eq!(parsed.bottomed_penalty, -10.0);
        assert_eq!(parsed, RewardConfig::default());
    }

    #[test]
    fn validation_names_the_field() {
        let field_of = |config: &RewardConfig| match config.validate("exp.toml") {
            Err(Error::Config { field, .. }) => field,
            other => panic!("expected a config error, got {other:?}"),
        };
        let config = RewardConfig { force_limit_penalty: 1.0, ..RewardConfig::default() };
        assert_eq!(field_of(&config), "reward.force_limit_penalty");
        let config = RewardConfig { step_limit_penalty: f64::NAN, ..RewardConfig::default() };
        assert_eq!(field_of(&config), "reward.step_limit_penalty");
        let config = RewardConfig { bottomed_penalty: 0.5, ..RewardConfig::default() };
        assert_eq!(field_of(&config), "reward.bottomed_penalty");
        for penalty in [REWARD_MIN, 0.0] {
            let config = RewardConfig { bottomed_penalty: penalty, ..RewardConfig::default() };
            config.validate("exp.toml").unwrap();
        }
        let config = RewardConfig { step_limit_penalty: -1.5e6, ..RewardConfig::default() };
        assert_eq!(field_of(&config), "reward.step_limit_penalty");
        let mut config = RewardConfig::default();
        config.process.output.range = [-1.0, 0.5];
        assert_eq!(field_of(&config), "reward.process.output.range");
        config.process.output.range = [-2e6, 0.0];
        assert_eq!(field_of(&config), "reward.process.output.range");
        let mut config = RewardConfig::default();
        config.process.rules[3].then = "great".into();
        assert_eq!(field_of(&config), "reward.process.rules.mouth[3]");
        let mut config = RewardConfig::default();
        config.process.inputs.truncate(1);
        config.process.rules.iter_mut().for_each(|rule| rule.conditions.truncate(1));
        assert_eq!(field_of(&config), "reward.process.inputs");
    }
}
