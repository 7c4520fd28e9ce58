//! The resolved configuration of a run: the file format of `experiments/defaults.toml` and
//! of a run folder's `config.toml`, its validation, and the configuration of a saved
//! policy's default evaluation.
//!
//! Resolution order: built-in defaults (the paper's values, written out in
//! `experiments/defaults.toml`), then the `--config` file (an overlay such as
//! `experiments/<name>.toml`, [`crate::config::overlay`]), then the caller's
//! settings. The run folder keeps the full resolved configuration, so a run resolved from
//! `<run>/config.toml` repeats it byte for byte.
//!
//! The layer holds what a run is asked, before any file is written: the experiments
//! ([`kind`]), this resolved configuration, the overlays of experiment files ([`overlay`]) and
//! the environment each experiment's configuration builds ([`envs`]).

pub mod envs;
pub mod kind;
pub mod overlay;

use crate::agents::ddpg::DdpgConfig;
use crate::agents::sarsa::SarsaConfig;
use crate::config::kind::ExperimentKind;
use crate::env::peg::{ControlConfig, PegEnvConfig, TaskConfig};
use crate::env::reward::RewardConfig;
use crate::env::tasks::ObservationScale;
use crate::error::{Error, Result, require, require_count};
use crate::fuzzy::controller::FuzzyControlConfig;
use crate::sim::calibrate::CalibrationConfig;
use crate::sim::contact::ContactConfig;
use crate::sim::geometry::GeometryConfig;
use crate::sim::sensor::SensorConfig;
use crate::sim::servo::RobotConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The most episodes a run may have: `run.episodes`, and every episode count a command
/// takes, lie in `1..=MAX_EPISODES`.
pub const MAX_EPISODES: usize = 1_000_000;

/// The largest seed a configuration holds: `i64::MAX`, the largest integer TOML stores
/// (every `--seed` flag is limited to it too).
pub const MAX_SEED: u64 = i64::MAX as u64;

/// Which experiment, how long, which seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The experiment.
    pub experiment: ExperimentKind,
    /// Number of episodes (≥ 1).
    pub episodes: usize,
    /// Seed of every random stream of the run.
    pub seed: u64,
}

/// The discrete state and action sets of the SARSA experiments (paper §3.2, §3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiscreteConfig {
    /// Depth state edges S, mm: state i holds depths in (S\[i−1\], S\[i\]\].
    pub depth_bins_mm: Vec<f64>,
    /// Stiffness action set A of the sarsa experiment (applied to every axis).
    pub stiffness_actions: Vec<f64>,
    /// x displacement action set A1 of the position experiment, mm.
    pub position_actions_mm: Vec<f64>,
}

impl Default for DiscreteConfig {
    fn default() -> Self {
        DiscreteConfig {
            depth_bins_mm: vec![5.0, 10.0, 15.0, 22.0, 26.0, 28.0, 30.0],
            stiffness_actions: vec![0.1, 1.0, 1.5, 2.0, 4.0],
            position_actions_mm: vec![-1.0, -0.5, 0.0, 0.5, 1.0],
        }
    }
}

/// The continuous action box of the DDPG experiment and its state scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContinuousConfig {
    /// Range of K1, K2, K3 (paper: 0.1 … 4).
    #[serde(deserialize_with = "crate::error::arrays::range")]
    pub stiffness_range: [f64; 2],
    /// Scaling of the 8-dimensional state.
    pub observation_scale: ObservationScale,
}

impl Default for ContinuousConfig {
    fn default() -> Self {
        ContinuousConfig { stiffness_range: [0.1, 4.0], observation_scale: Default::default() }
    }
}

/// The `constant` baseline's stiffness: K1 on x and y, K2 on z, K3 on rotation about x and
/// y, as DDPG's action (N/mm, N/mm, N·m/rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConstantConfig {
    /// [K1, K2, K3]; Table 1's K = 1 on every axis by default.
    #[serde(deserialize_with = "crate::error::arrays::stiffness")]
    pub stiffness: [f64; 3],
}

impl Default for ConstantConfig {
    fn default() -> Self {
        ConstantConfig { stiffness: [1.0; 3] }
    }
}

/// Everything one run needs: the file format of `experiments/defaults.toml` and of a run
/// folder's `config.toml` (an overlay holds any part of it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Experiment, episodes, seed.
    pub run: RunConfig,
    /// Start distribution, success and failure.
    #[serde(default)]
    pub task: TaskConfig,
    /// Peg and hole.
    #[serde(default)]
    pub geometry: GeometryConfig,
    /// Contact material.
    #[serde(default)]
    pub contact: ContactConfig,
    /// Inner admittance loop.
    #[serde(default)]
    pub control: ControlConfig,
    /// The robot arm that follows the admittance's command.
    #[serde(default)]
    pub robot: RobotConfig,
    /// F/T sensor.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Gravity-compensation calibration.
    #[serde(default)]
    pub calibration: CalibrationConfig,
    /// Fuzzy reward.
    #[serde(default)]
    pub reward: RewardConfig,
    /// SARSA states and actions.
    #[serde(default)]
    pub discrete: DiscreteConfig,
    /// SARSA(λ) hyper-parameters (Table 1).
    #[serde(default)]
    pub sarsa: SarsaConfig,
    /// DDPG action box and state scaling.
    #[serde(default)]
    pub continuous: ContinuousConfig,
    /// The constant baseline's stiffness.
    #[serde(default)]
    pub constant: ConstantConfig,
    /// DDPG hyper-parameters (Table 2).
    #[serde(default)]
    pub ddpg: DdpgConfig,
    /// Fuzzy controller.
    #[serde(default)]
    pub fuzzy: FuzzyControlConfig,
}

/// One setting in which two configurations differ ([`ExperimentConfig::differing`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The setting's TOML key, `section.field` (`run.episodes`).
    pub key: String,
    /// Its value in the first configuration, as TOML writes it; `None` where it has none.
    pub ours: Option<String>,
    /// Its value in the second.
    pub theirs: Option<String>,
}

impl ExperimentConfig {
    /// The built-in defaults of `kind`: the paper's values.
    pub fn defaults(kind: ExperimentKind) -> Self {
        ExperimentConfig {
            run: RunConfig { experiment: kind, episodes: kind.default_episodes(), seed: 1 },
            task: Default::default(),
            geometry: Default::default(),
            contact: Default::default(),
            control: Default::default(),
            robot: Default::default(),
            sensor: Default::default(),
            calibration: Default::default(),
            reward: Default::default(),
            discrete: Default::default(),
            sarsa: Default::default(),
            continuous: Default::default(),
            constant: Default::default(),
            ddpg: Default::default(),
            fuzzy: Default::default(),
        }
    }

    /// Read and validate a complete experiment file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let file = path.display().to_string();
        let config: ExperimentConfig = toml::from_str(&text).map_err(|e| {
            Error::format(path, format!("not a valid experiment file: {}", e.to_string().trim()))
        })?;
        config.validate(&file)?;
        Ok(config)
    }

    /// The environment's part of the configuration.
    pub fn env_config(&self) -> PegEnvConfig {
        PegEnvConfig {
            task: self.task.clone(),
            geometry: self.geometry.clone(),
            contact: self.contact.clone(),
            control: self.control.clone(),
            robot: self.robot.clone(),
            sensor: self.sensor.clone(),
            calibration: self.calibration.clone(),
            reward: self.reward.clone(),
        }
    }

    /// Check every section, naming `file`, the field and the allowed range.
    pub fn validate(&self, file: &str) -> Result<()> {
        require_count(file, "run.episodes", self.run.episodes, 1, MAX_EPISODES)?;
        // A TOML integer is an i64: a larger seed would write a config.toml that no reader
        // (this one included) accepts, so the run could be neither repeated nor evaluated.
        require(
            file,
            "run.seed",
            self.run.seed <= MAX_SEED,
            format!(
                "must be in [0, {MAX_SEED}] (what a TOML file can hold), got {}",
                self.run.seed
            ),
        )?;
        self.env_config().validate(file)?;
        self.validate_control(file)?;
        self.validate_actions(file)?;
        self.continuous.observation_scale.validate(file)?;
        self.sarsa.validate(file)?;
        self.ddpg.validate(file)?;
        self.fuzzy.validate(file)?;
        Ok(())
    }

    /// The admittance loop against the contact: the translation's stability rule and the
    /// rotation's (k_env·r²·T < B_rot).
    fn validate_control(&self, file: &str) -> Result<()> {
        let k_env = self.contact.stiffness_n_per_mm;
        crate::sim::admittance::check_contact_stability(
            file,
            "control.translation",
            &self.control.translation,
            "contact.stiffness_n_per_mm",
            k_env,
        )?;
        // The rotation axes meet the contact through the lever arms of the geometry.
        let g = &self.geometry;
        let lever_mm = g.peg_length_mm.hypot(0.5 * g.peg_diameter_mm);
        crate::sim::admittance::check_torque_stability(
            file,
            &self.control.rotation,
            k_env,
            lever_mm,
        )
    }

    /// The learners' state and action sets and the constant's stiffness.
    fn validate_actions(&self, file: &str) -> Result<()> {
        let d = &self.discrete;
        let bins = &d.depth_bins_mm;
        require(
            file,
            "discrete.depth_bins_mm",
            !bins.is_empty()
                && bins.windows(2).all(|w| w[0] < w[1])
                && bins.iter().all(|v| v.is_finite()),
            format!("must be a non-empty, strictly increasing list of mm, got {bins:?}"),
        )?;
        let [lo, hi] = self.continuous.stiffness_range;
        require(
            file,
            "continuous.stiffness_range",
            lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi,
            format!("must be [low, high] with 0 < low < high, got [{lo}, {hi}]"),
        )?;
        self.constant_stiffness_problem(&self.constant.stiffness)
            .map_or(Ok(()), |why| Err(Error::config(file, "constant.stiffness", why)))?;
        let stiffness = &d.stiffness_actions;
        require(
            file,
            "discrete.stiffness_actions",
            !stiffness.is_empty() && stiffness.iter().all(|k| k.is_finite() && *k > 0.0),
            format!("must be a non-empty list of stiffnesses > 0, got {stiffness:?}"),
        )?;
        let lateral = self.control.max_lateral_step_mm;
        let moves = &d.position_actions_mm;
        require(
            file,
            "discrete.position_actions_mm",
            !moves.is_empty() && moves.iter().all(|x| x.is_finite() && x.abs() <= lateral),
            format!(
                "must be a non-empty list of displacements within ±control.max_lateral_step_mm ({lateral}), got {moves:?}"
            ),
        )
    }

    /// Why `k` cannot be the constant baseline's stiffness under this configuration, or
    /// `None`: each of K1, K2, K3 lies in `continuous.stiffness_range`. The one rule of
    /// `constant.stiffness`, whether a file or a caller sets it.
    pub fn constant_stiffness_problem(&self, k: &[f64; 3]) -> Option<String> {
        let [lo, hi] = self.continuous.stiffness_range;
        k.iter().enumerate().find(|(_, v)| !(v.is_finite() && lo <= **v && **v <= hi)).map(
            |(i, v)| {
                format!("K{} must be in continuous.stiffness_range [{lo}, {hi}], got {v}", i + 1)
            },
        )
    }

    /// The settings in which `self` and `other` differ, in the order of `self`'s TOML text
    /// and then those only `other` has: the one walk over two configurations, which each
    /// refusal words its own way ([`Self::differences`], a sweep folder's).
    pub fn differing(&self, other: &Self) -> Vec<Difference> {
        fn walk(
            prefix: &str,
            a: Option<&toml::Value>,
            b: Option<&toml::Value>,
            out: &mut Vec<Difference>,
        ) {
            match (a, b) {
                (Some(toml::Value::Table(ta)), Some(toml::Value::Table(tb))) => {
                    for k in ta.keys().chain(tb.keys().filter(|k| !ta.contains_key(*k))) {
                        let path =
                            if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                        walk(&path, ta.get(k), tb.get(k), out);
                    }
                }
                (a, b) if a == b => {}
                (a, b) => out.push(Difference {
                    key: prefix.to_string(),
                    ours: a.map(toml::Value::to_string),
                    theirs: b.map(toml::Value::to_string),
                }),
            }
        }
        // The values serde writes, as the TOML text holds them, without the text between.
        let value = |c: &Self| toml::Value::try_from(c).ok();
        let mut out = Vec::new();
        walk("", value(self).as_ref(), value(other).as_ref(), &mut out);
        out
    }

    /// The fields in which `self` and `other` differ ([`Self::differing`]), as
    /// `section.field: A against B` (at most `limit`, and how many more): what a refusal of
    /// a folder of another configuration names instead of a guess.
    pub fn differences(&self, other: &Self, limit: usize) -> Vec<String> {
        let mut out: Vec<String> = self
            .differing(other)
            .into_iter()
            .map(|d| {
                let value = |v: Option<String>| v.unwrap_or_else(|| "nothing".to_string());
                format!("{}: {} against {}", d.key, value(d.ours), value(d.theirs))
            })
            .collect();
        if out.len() > limit {
            let more = out.len() - limit;
            out.truncate(limit);
            out.push(format!("and {more} more"));
        }
        out
    }

    /// The TOML text of this configuration.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every field of the configuration serialises")
    }
}

/// Episodes of a saved policy's evaluation: `pegrl eval`'s default, and what `pegrl
/// reproduce` runs for the policy of every learning run (the DDPG issue's "100 episodes").
pub const EVAL_EPISODES: usize = 100;

/// The seed of every default evaluation and of `pegrl sweep`: one held-out set of start
/// poses (and one calibration) on which every saved policy and every constant stiffness is
/// judged, so their figures compare like with like. It lies beyond any training seed
/// (a reproduction's seeds stop at [`crate::experiment::reproduce::MAX_SEEDS`]), so no
/// training episode started from these poses.
pub const EVAL_SEED: u64 = 1_000_000;

/// The seed of the selection starts: the start poses (and calibration) on which the
/// constant-stiffness sweep chooses the best constant, and on which docs/model.md §6
/// identifies the numbers the paper leaves open from the fixed controllers. Held out from
/// [`EVAL_SEED`], on which the chosen constant is then scored beside every saved policy, so
/// that the baseline is not chosen on the episodes it is judged on.
pub const SELECTION_SEED: u64 = 2_000_000;

/// Episodes per constant of the sweep's selection: enough to rank the constants (the
/// winner is then scored on [`EVAL_EPISODES`] held-out episodes, so the noise of the
/// ranking cannot flatter it, only make it a little worse than the true best), at under a
/// third of the cost of scoring all 125 on 100 episodes, which was most of a
/// reproduction's time (docs/measurements.md, "Settled steps").
pub const SELECTION_EPISODES: usize = 30;

/// The default seed of the evaluation of a run of seed `run_seed`: [`EVAL_SEED`], whatever
/// the run's seed.
pub fn eval_seed(_run_seed: u64) -> u64 {
    EVAL_SEED
}

/// The configuration of the default evaluation of the run configured by `run`: its task,
/// [`EVAL_EPISODES`] episodes, seed [`EVAL_SEED`]. An evaluation of a run's policy without
/// other settings, and every reproduction, evaluate under it.
pub fn eval_config(run: &ExperimentConfig) -> ExperimentConfig {
    let mut cfg = run.clone();
    cfg.run.episodes = EVAL_EPISODES;
    cfg.run.seed = eval_seed(run.run.seed);
    cfg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        for kind in ExperimentKind::ALL {
            ExperimentConfig::defaults(kind).validate("<defaults>").unwrap();
        }
    }

    #[test]
    fn a_constant_stiffness_outside_the_range_names_its_component() {
        let cfg = ExperimentConfig::defaults(ExperimentKind::Constant);
        assert_eq!(cfg.constant_stiffness_problem(&[1.0, 4.0, 0.1]), None);
        let why = cfg.constant_stiffness_problem(&[1.0, 9.0, 0.1]).unwrap();
        assert!(why.contains("K2") && why.contains("[0.1, 4]") && why.contains('9'), "{why}");
        let mut bad = cfg.clone();
        bad.constant.stiffness = [f64::NAN, 1.0, 1.0];
        let e = bad.validate("f.toml").unwrap_err().to_string();
        assert!(
            e.contains("f.toml") && e.contains("constant.stiffness") && e.contains("K1"),
            "{e}"
        );
    }
}
