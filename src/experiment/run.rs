//! One experiment run end to end: the resolved configuration, the episode loop, and the run
//! folder (`config.toml`, `episodes.csv`, `steps.csv`, the paper-style figure and the saved
//! policy).
//!
//! Resolution order: built-in defaults (the paper's values, written out in
//! `experiments/defaults.toml`), then the `--config` file (an overlay such as
//! `experiments/<name>.toml`, [`crate::experiment::config_file`]), then command-line
//! flags. The run folder keeps the full resolved configuration, so
//! `pegrl run --config <run>/config.toml` repeats a run byte for byte.

use crate::agents::ddpg::{ACTOR_FILE, Actor, Ddpg, DdpgConfig};
use crate::agents::sarsa::{QTable, Sarsa, SarsaConfig};
use crate::env::Outcome;
use crate::env::peg::{ControlConfig, PegAction, PegEnvConfig, PegInHole, PegInfo, TaskConfig};
use crate::env::reward::RewardConfig;
use crate::env::runner::{ConstantAgent, run_episode};
use crate::env::tasks::{ContinuousPeg, DepthBins, FuzzyAgent, ObservationScale};
use crate::env::{Agent, Environment};
use crate::error::{Error, Result, require, require_count};
use crate::experiment::manifest::{self, FolderKind};
use crate::experiment::record::{EpisodeRecord, StepRecord};
use crate::fuzzy::controller::{FuzzyControlConfig, FuzzyStiffness};
use crate::io::{create_dir_all, write_atomic, write_atomic_with};
use crate::seeding::{self, Stream};
use crate::sim::calibrate::CalibrationConfig;
use crate::sim::contact::ContactConfig;
use crate::sim::geometry::GeometryConfig;
use crate::sim::sensor::SensorConfig;
use crate::sim::servo::RobotConfig;
use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The experiments of the paper, plus the constant-admittance baseline.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, ValueEnum,
)]
#[serde(rename_all = "lowercase")]
#[value(rename_all = "lowercase")]
pub enum ExperimentKind {
    /// Constant admittance (Table 1 stiffness on every axis), no learning.
    Constant,
    /// SARSA(λ) moving x directly, other axes constant admittance (paper §3.2).
    Position,
    /// Mamdani fuzzy stiffness controller (paper §3.3).
    Fuzzy,
    /// SARSA(λ) variable stiffness (paper §3.4).
    Sarsa,
    /// DDPG variable stiffness (paper §3.5).
    Ddpg,
}

impl ExperimentKind {
    /// Every experiment, in the paper's order, the baseline first.
    pub const ALL: [ExperimentKind; 5] = [
        ExperimentKind::Constant,
        ExperimentKind::Position,
        ExperimentKind::Fuzzy,
        ExperimentKind::Sarsa,
        ExperimentKind::Ddpg,
    ];

    /// The name used on the command line and in folders.
    pub fn name(self) -> &'static str {
        match self {
            ExperimentKind::Constant => "constant",
            ExperimentKind::Position => "position",
            ExperimentKind::Fuzzy => "fuzzy",
            ExperimentKind::Sarsa => "sarsa",
            ExperimentKind::Ddpg => "ddpg",
        }
    }

    /// The paper's figure for this experiment.
    pub fn figure_title(self) -> &'static str {
        match self {
            ExperimentKind::Constant => "Constant admittance (Table 1 stiffness)",
            ExperimentKind::Position => "Fig. 7: assembly using position control",
            ExperimentKind::Fuzzy => "Fig. 8: compliance assembly using fuzzy control",
            ExperimentKind::Sarsa => "Fig. 9: variable stiffness using SARSA",
            ExperimentKind::Ddpg => "Fig. 12: variable stiffness using DDPG",
        }
    }

    /// Episodes of the paper's figure (the default of `--episodes`).
    pub fn default_episodes(self) -> usize {
        match self {
            ExperimentKind::Ddpg => 50,
            _ => 30,
        }
    }

    /// Whether the experiment learns (and so saves a policy).
    pub fn learns(self) -> bool {
        matches!(self, ExperimentKind::Position | ExperimentKind::Sarsa | ExperimentKind::Ddpg)
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ExperimentKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ExperimentKind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            Error::Usage(format!(
                "unknown experiment `{s}`: expected one of constant, position, fuzzy, sarsa, ddpg"
            ))
        })
    }
}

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
        require_count(file, "run.episodes", self.run.episodes, 1, 1_000_000)?;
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
        let k_env = self.contact.stiffness_n_per_mm;
        crate::sim::admittance::check_contact_stability(
            file,
            "control.translation",
            &self.control.translation,
            "contact.stiffness_n_per_mm",
            k_env,
        )?;
        // The rotation axes meet the contact through lever arms the geometry sets, so only
        // their damping's sign is a rule of the configuration alone.
        let b_rot = self.control.rotation.damping;
        require(
            file,
            "control.rotation.damping",
            b_rot.is_finite() && b_rot > 0.0,
            format!(
                "must be > 0 N·m·s/rad (an undamped admittance is unstable against any contact), \
                 got {b_rot}"
            ),
        )?;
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
        for (i, k) in self.constant.stiffness.iter().enumerate() {
            require(
                file,
                "constant.stiffness",
                k.is_finite() && lo <= *k && *k <= hi,
                format!("K{} must be in continuous.stiffness_range [{lo}, {hi}], got {k}", i + 1),
            )?;
        }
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
        )?;
        self.continuous.observation_scale.validate(file)?;
        self.sarsa.validate(file)?;
        self.ddpg.validate(file)?;
        self.fuzzy.validate(file)?;
        Ok(())
    }

    /// The TOML text of this configuration.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every field of the configuration serialises")
    }
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// One record per episode.
    pub episodes: Vec<EpisodeRecord>,
    /// One record per adjustment step.
    pub steps: Vec<StepRecord>,
    /// The learned policy, when the experiment learns.
    pub policy: Option<Policy>,
}

/// A learned policy, ready to save.
#[derive(Debug, Clone)]
pub enum Policy {
    /// A SARSA Q-table (position or sarsa experiment).
    QTable(QTable),
    /// A DDPG actor.
    Actor(Box<Actor>),
}

/// Progress of a run: called after each episode with (episodes done, successes so far).
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize);

/// Turn the steps of one episode into rows.
fn records(
    episode: usize,
    steps: &[crate::env::Step<impl Clone, PegInfo>],
) -> (EpisodeRecord, Vec<StepRecord>) {
    let mut rows = Vec::with_capacity(steps.len());
    let mut total = 0.0;
    let mut max_force: f64 = 0.0;
    for s in steps {
        total += s.reward;
        max_force = max_force.max(s.info.max_force_n);
        let w = &s.info.wrench;
        rows.push(StepRecord {
            episode,
            step: s.info.step,
            depth_mm: s.info.depth_mm,
            fx: w.force.x,
            fy: w.force.y,
            fz: w.force.z,
            mx: w.torque.x,
            my: w.torque.y,
            theta_x_deg: s.info.tilt.0.to_degrees(),
            theta_y_deg: s.info.tilt.1.to_degrees(),
            action: s.info.action.clone(),
            reward: s.reward,
        });
    }
    let last = steps.last().expect("an episode has at least one step");
    let outcome = last.info.outcome.unwrap_or(Outcome::StepLimit);
    let record = EpisodeRecord {
        episode,
        reward: total,
        steps: steps.len(),
        depth_mm: last.info.depth_mm,
        success: outcome == Outcome::Success,
        max_force_n: max_force,
        outcome,
    };
    (record, rows)
}

/// Run `agent` for `episodes` episodes on `env`, episode k starting from the seed
/// `seeding::derive(seed, InitialPose, k)`.
fn drive<E, A>(
    env: &mut E,
    agent: &mut A,
    episodes: usize,
    seed: u64,
    train: bool,
    progress: Progress<'_>,
) -> Result<(Vec<EpisodeRecord>, Vec<StepRecord>)>
where
    E: Environment<Info = PegInfo>,
    A: Agent<E>,
{
    let mut eps = Vec::with_capacity(episodes);
    let mut rows = Vec::new();
    let mut successes = 0;
    for k in 0..episodes {
        let steps =
            run_episode(env, agent, seeding::derive(seed, Stream::InitialPose, k as u64), train)?;
        let (record, mut step_rows) = records(k + 1, &steps);
        successes += usize::from(record.success);
        eps.push(record);
        rows.append(&mut step_rows);
        progress(k + 1, successes);
    }
    Ok((eps, rows))
}

fn stiffness_labels(values: &[f64]) -> Vec<String> {
    values.iter().map(|v| format!("{v}")).collect()
}

/// The peg-in-hole environment of `config`: what the constant and fuzzy experiments act
/// on, and what the learners' views wrap.
fn peg_env(config: &ExperimentConfig) -> Result<PegInHole> {
    PegInHole::new(config.env_config(), config.run.seed)
}

/// The depth-state view of the position and sarsa experiments, with the depth edges
/// `bins` and one action per value of `values`: a stiffness on every axis (sarsa) or an
/// x displacement in mm (position). Training passes the configuration's sets, evaluation
/// the sets a Q-table was trained on.
fn depth_bins_env(config: &ExperimentConfig, bins: Vec<f64>, values: &[f64]) -> Result<DepthBins> {
    let actions = match config.run.experiment {
        ExperimentKind::Sarsa => values.iter().map(|&k| PegAction::uniform(k)).collect(),
        ExperimentKind::Position => {
            values.iter().map(|&dx| PegAction::PositionX { dx_mm: dx }).collect()
        }
        other => {
            return Err(Error::Other(format!(
                "a Q-table is the policy of position or sarsa, not of the {other} experiment"
            )));
        }
    };
    DepthBins::new(peg_env(config)?, bins, actions)
}

/// The continuous view of the ddpg experiment.
fn continuous_env(config: &ExperimentConfig) -> Result<ContinuousPeg> {
    if config.run.experiment != ExperimentKind::Ddpg {
        return Err(Error::Other(format!(
            "an actor is the policy of ddpg, not of the {} experiment",
            config.run.experiment
        )));
    }
    ContinuousPeg::new(
        peg_env(config)?,
        config.continuous.observation_scale.clone(),
        config.continuous.stiffness_range,
    )
}

/// The action values of a discrete experiment's configuration.
fn discrete_values(config: &ExperimentConfig) -> &[f64] {
    match config.run.experiment {
        ExperimentKind::Position => &config.discrete.position_actions_mm,
        _ => &config.discrete.stiffness_actions,
    }
}

/// Run the experiment described by `config` (validated), training where it learns.
pub fn run(config: &ExperimentConfig, progress: Progress<'_>) -> Result<RunResult> {
    let seed = config.run.seed;
    let episodes = config.run.episodes;
    match config.run.experiment {
        ExperimentKind::Constant => {
            let mut env = peg_env(config)?;
            let [k_xy, k_z, k_rot] = config.constant.stiffness;
            let mut agent = ConstantAgent(PegAction::Stiffness { k_xy, k_z, k_rot });
            let (episodes, steps) = drive(&mut env, &mut agent, episodes, seed, true, progress)?;
            Ok(RunResult { episodes, steps, policy: None })
        }
        ExperimentKind::Fuzzy => {
            let mut env = peg_env(config)?;
            let mut agent = FuzzyAgent(FuzzyStiffness::new(config.fuzzy.clone()));
            let (episodes, steps) = drive(&mut env, &mut agent, episodes, seed, true, progress)?;
            Ok(RunResult { episodes, steps, policy: None })
        }
        kind @ (ExperimentKind::Sarsa | ExperimentKind::Position) => {
            let bins = &config.discrete.depth_bins_mm;
            let values = discrete_values(config);
            let mut env = depth_bins_env(config, bins.clone(), values)?;
            let mut table = QTable::with_labels(stiffness_labels(bins), stiffness_labels(values))?;
            table.set_meta("experiment", kind.name())?;
            let mut agent = Sarsa::from_table(table, config.sarsa.clone(), seed);
            let (episodes, steps) = drive(&mut env, &mut agent, episodes, seed, true, progress)?;
            Ok(RunResult { episodes, steps, policy: Some(Policy::QTable(agent.into_table())) })
        }
        ExperimentKind::Ddpg => {
            let mut env = continuous_env(config)?;
            let mut agent = Ddpg::for_env(&env, &config.ddpg, seed)?;
            let (episodes, steps) = drive(&mut env, &mut agent, episodes, seed, true, progress)?;
            Ok(RunResult { episodes, steps, policy: Some(Policy::Actor(Box::new(agent.actor()))) })
        }
    }
}

/// Evaluate a saved policy greedily (no exploration, no learning) under `config`'s task.
/// `config.run.experiment` is the experiment the policy was trained in: it chooses the
/// environment, and a Q-table must have been saved by that experiment.
pub fn evaluate(
    config: &ExperimentConfig,
    policy: &Policy,
    progress: Progress<'_>,
) -> Result<RunResult> {
    check_policy(policy, config)?;
    let seed = config.run.seed;
    let result = match policy {
        Policy::QTable(table) => {
            let parse = |labels: &[String], what: &str| -> Result<Vec<f64>> {
                labels
                    .iter()
                    .map(|l| {
                        l.parse::<f64>().map_err(|_| {
                            Error::Other(format!("Q-table {what} label `{l}` is not a number"))
                        })
                    })
                    .collect()
            };
            let bins = parse(table.state_labels(), "state")?;
            let values = parse(table.action_labels(), "action")?;
            let mut env = depth_bins_env(config, bins, &values)?;
            let mut agent = Sarsa::from_table(table.clone(), config.sarsa.clone(), seed);
            let (episodes, steps) =
                drive(&mut env, &mut agent, config.run.episodes, seed, false, progress)?;
            RunResult { episodes, steps, policy: Some(Policy::QTable(agent.into_table())) }
        }
        Policy::Actor(actor) => {
            let mut env = continuous_env(config)?;
            let mut agent = (**actor).clone();
            let (episodes, steps) =
                drive(&mut env, &mut agent, config.run.episodes, seed, false, progress)?;
            RunResult { episodes, steps, policy: Some(Policy::Actor(Box::new(agent))) }
        }
    };
    // A finite policy can still overflow (an actor with weights near f32::MAX gives NaN
    // actions): such an evaluation is refused rather than written as a finished run.
    if let Some(e) = result
        .episodes
        .iter()
        .find(|e| !e.reward.is_finite() || !e.max_force_n.is_finite() || !e.depth_mm.is_finite())
    {
        return Err(Error::Other(format!(
            "the policy gave a non-finite result in episode {} (reward {}, depth {} mm, \
             largest force {} N): it is not a usable policy",
            e.episode, e.reward, e.depth_mm, e.max_force_n
        )));
    }
    Ok(result)
}

/// File name of a saved SARSA Q-table in a run folder.
pub const QTABLE_FILE: &str = "policy.qtable";

/// Load a policy: a Q-table file, a DDPG actor file, or a run folder holding either
/// (`policy.qtable` or `actor.txt`), checked as [`parse_policy`] checks it.
pub fn load_policy(path: &Path) -> Result<Policy> {
    let file = if path.is_dir() {
        let found =
            [QTABLE_FILE, ACTOR_FILE].map(|f| path.join(f)).into_iter().find(|p| p.exists());
        found.ok_or_else(|| {
            Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!("a folder without a saved policy ({QTABLE_FILE} or {ACTOR_FILE})"),
                ),
            )
        })?
    } else {
        path.to_path_buf()
    };
    if !file.exists() {
        return Err(Error::io(
            &file,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such policy file"),
        ));
    }
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    parse_policy(&text, &file)
}

/// Parse a saved policy (a Q-table or an actor file) from its text; `path` only names the
/// file in errors.
///
/// Beyond each format's own checks (`agents::sarsa::qtable`, `agents::ddpg`), a Q-table
/// must be one of an experiment that saves one: `meta.experiment`, when present, is
/// `position` or `sarsa`; its state labels are depth edges in mm, finite and strictly
/// increasing (the rule of `discrete.depth_bins_mm`); its action labels are finite numbers,
/// and stiffnesses (sarsa, the default) are > 0. An actor's action bounds are finite.
/// Whether the policy fits a configuration is [`check_policy`]'s question.
///
/// # Errors
/// [`Error::Format`] naming `path` and the field.
pub fn parse_policy(text: &str, path: &Path) -> Result<Policy> {
    if text.trim().is_empty() {
        // Named after what the file's name says it should be, not after every format.
        let qtable = "a pegrl-qtable file (the Q-table SARSA saves as policy.qtable)";
        let actor = "a pegrl-ddpg-actor file (the actor DDPG saves as actor.txt)";
        let wanted = match path.file_name().and_then(|n| n.to_str()) {
            Some(n) if n.ends_with(".qtable") => qtable.to_string(),
            Some(ACTOR_FILE) => actor.to_string(),
            _ => format!("a saved policy: {qtable} or {actor}"),
        };
        return Err(Error::format(
            path,
            format!("the file is empty ({} bytes); expected {wanted}", text.len()),
        ));
    }
    let format = crate::agents::policy_format(text, path)?;
    if format == crate::agents::ddpg::ACTOR_FORMAT {
        let actor = Actor::from_text(text, path)?;
        for (name, bounds) in
            [("action_low", actor.action_low()), ("action_high", actor.action_high())]
        {
            if let Some(i) = bounds.iter().position(|b| !b.is_finite()) {
                return Err(Error::format(
                    path,
                    format!("field `{name}[{i}]`: {} is not a finite stiffness", bounds[i]),
                ));
            }
        }
        return Ok(Policy::Actor(Box::new(actor)));
    }
    let table = QTable::parse(text, path)?;
    let kind = match table.meta_value("experiment") {
        None => ExperimentKind::Sarsa,
        Some(name) => match name.parse::<ExperimentKind>() {
            Ok(kind @ (ExperimentKind::Sarsa | ExperimentKind::Position)) => kind,
            _ => {
                return Err(Error::format(
                    path,
                    format!(
                        "field `meta.experiment`: `{name}` does not save a Q-table; a Q-table is \
                         the policy of position or sarsa"
                    ),
                ));
            }
        },
    };
    let numbers = |name: &str, labels: &[String]| -> Result<Vec<f64>> {
        labels
            .iter()
            .enumerate()
            .map(|(i, l)| match l.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(Error::format(
                    path,
                    format!("field `{name}[{i}]`: `{l}` is not a finite number"),
                )),
            })
            .collect()
    };
    let bins = numbers("state_labels", table.state_labels())?;
    if let Some(i) = bins.windows(2).position(|w| w[0] >= w[1]) {
        return Err(Error::format(
            path,
            format!(
                "field `state_labels[{}]`: the depth edges (mm) must be strictly increasing, \
                 got {} after {}",
                i + 1,
                bins[i + 1],
                bins[i]
            ),
        ));
    }
    let values = numbers("action_labels", table.action_labels())?;
    if kind == ExperimentKind::Sarsa
        && let Some(i) = values.iter().position(|&k| k <= 0.0)
    {
        return Err(Error::format(
            path,
            format!(
                "field `action_labels[{i}]`: a sarsa action is a stiffness in N/mm and must be \
                 > 0, got {}",
                values[i]
            ),
        ));
    }
    Ok(Policy::QTable(table))
}

/// Check that `policy` (as [`parse_policy`] returns it) fits the environment of `config`,
/// before any episode runs: a Q-table's state labels are `discrete.depth_bins_mm` and its
/// action labels the experiment's action set (`discrete.stiffness_actions`, or
/// `discrete.position_actions_mm`), value for value; an actor reads the 8-dimensional
/// observation, outputs K1, K2, K3, and its action bounds lie inside
/// `continuous.stiffness_range`.
///
/// # Errors
/// [`Error::Other`] naming the policy's field and the configuration's.
pub fn check_policy(policy: &Policy, config: &ExperimentConfig) -> Result<()> {
    let kind = config.run.experiment;
    match policy {
        Policy::QTable(table) => {
            if let Some(saved) = table.meta_value("experiment")
                && saved.parse::<ExperimentKind>().ok() != Some(kind)
            {
                return Err(Error::Other(format!(
                    "a Q-table of the {saved} experiment cannot be evaluated as {kind}"
                )));
            }
            if !matches!(kind, ExperimentKind::Sarsa | ExperimentKind::Position) {
                return Err(Error::Other(format!(
                    "a Q-table is the policy of position or sarsa, not of the {kind} experiment"
                )));
            }
            let same = |labels: &[String], values: &[f64]| {
                labels.len() == values.len()
                    && labels.iter().zip(values).all(|(l, v)| l.parse::<f64>().ok() == Some(*v))
            };
            let bins = &config.discrete.depth_bins_mm;
            if !same(table.state_labels(), bins) {
                return Err(Error::Other(format!(
                    "the Q-table's {} states (state_labels {:?}) are not the configuration's \
                     discrete.depth_bins_mm {bins:?} ({} states): evaluate it with the \
                     configuration it was trained with (--config <run>/config.toml)",
                    table.n_states(),
                    table.state_labels(),
                    bins.len()
                )));
            }
            let values = discrete_values(config);
            let field = match kind {
                ExperimentKind::Position => "discrete.position_actions_mm",
                _ => "discrete.stiffness_actions",
            };
            if !same(table.action_labels(), values) {
                return Err(Error::Other(format!(
                    "the Q-table's {} actions (action_labels {:?}) are not the configuration's \
                     {field} {values:?}: evaluate it with the configuration it was trained with \
                     (--config <run>/config.toml)",
                    table.n_actions(),
                    table.action_labels()
                )));
            }
        }
        Policy::Actor(actor) => {
            let env = continuous_env(config)?;
            let crate::env::Space::Box { low, .. } = env.observation_space() else {
                return Err(Error::Other("the ddpg observation is a box".into()));
            };
            let observations = low.len();
            let net = actor.network();
            if net.input_dim() != observations || net.output_dim() != 3 {
                return Err(Error::Other(format!(
                    "the actor's network maps {} inputs to {} outputs, but the ddpg experiment's \
                     observation has {observations} components and its action 3 (K1, K2, K3)",
                    net.input_dim(),
                    net.output_dim()
                )));
            }
            let [lo, hi] = config.continuous.stiffness_range;
            let inside = |v: &f64| lo <= *v && *v <= hi;
            if !actor.action_low().iter().chain(actor.action_high()).all(inside) {
                return Err(Error::Other(format!(
                    "the actor's action bounds action_low {:?}, action_high {:?} leave the \
                     configuration's continuous.stiffness_range [{lo}, {hi}]",
                    actor.action_low(),
                    actor.action_high()
                )));
            }
        }
    }
    Ok(())
}

/// Serialise rows to CSV bytes.
pub fn csv_bytes<T: Serialize>(rows: &[T], path: &Path) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| Error::format(path, e.to_string()))?;
    }
    w.into_inner().map_err(|e| Error::format(path, e.to_string()))
}

/// Read `episodes.csv` ([`parse_episodes`]), and when the run folder holding it has its
/// `config.toml`, check that it holds exactly that configuration's `run.episodes` rows: a
/// file cut at a line boundary is refused, not read as a shorter run.
///
/// # Errors
/// [`Error::Io`] or [`Error::Format`] naming the file: what [`parse_episodes`] refuses, an
/// invalid `config.toml` beside it, or another row count than the configuration's.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeRecord>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let rows = parse_episodes(&bytes, path)?;
    let config_path = path.with_file_name(files::CONFIG);
    if config_path.is_file() {
        let expected = ExperimentConfig::load(&config_path)?.run.episodes;
        if rows.len() != expected {
            return Err(Error::format(
                path,
                format!(
                    "{} episode rows, but {} says run.episodes = {expected}: the file is \
                     incomplete or not this run's",
                    rows.len(),
                    config_path.display()
                ),
            ));
        }
    }
    Ok(rows)
}

/// Parse the bytes of an `episodes.csv`; `path` only names the file in errors.
///
/// The header is the one pegrl writes, and there is at least one row. Row i (from 1) is
/// episode i, with a finite reward, depth and largest force (≥ 0), at least one step, and
/// `success` true exactly when the outcome is `success`.
///
/// # Errors
/// [`Error::Format`] naming the file, the row and the field.
pub fn parse_episodes(bytes: &[u8], path: &Path) -> Result<Vec<EpisodeRecord>> {
    let rows: Vec<EpisodeRecord> = parse_csv(bytes, path, EPISODES_HEADER, "episode")?;
    for (i, e) in rows.iter().enumerate() {
        let row = |message: String| Error::format(path, format!("row {}: {message}", i + 1));
        if e.episode != i + 1 {
            return Err(row(format!("field `episode` is {}, expected {}", e.episode, i + 1)));
        }
        for (name, v) in
            [("reward", e.reward), ("depth_mm", e.depth_mm), ("max_force_n", e.max_force_n)]
        {
            if !v.is_finite() {
                return Err(row(format!("field `{name}` is {v}, not a finite number")));
            }
        }
        if e.max_force_n < 0.0 {
            return Err(row(format!("field `max_force_n` is {}, must be ≥ 0", e.max_force_n)));
        }
        if e.steps == 0 {
            return Err(row("field `steps` is 0: an episode has at least one step".into()));
        }
        if e.success != (e.outcome == Outcome::Success) {
            return Err(row(format!(
                "field `success` is {} but `outcome` is {}",
                e.success,
                e.outcome.as_str()
            )));
        }
    }
    Ok(rows)
}

/// Read `steps.csv` ([`parse_steps`]), and when the run folder holding it has its
/// `episodes.csv`, check that every episode has exactly the steps that file gives it: a
/// file cut short is refused, not drawn as a shorter trajectory.
///
/// # Errors
/// [`Error::Io`] or [`Error::Format`] naming the file: what [`parse_steps`] refuses, what
/// [`read_episodes`] refuses for the `episodes.csv` beside it, or steps that disagree with
/// it.
pub fn read_steps(path: &Path) -> Result<Vec<StepRecord>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let rows = parse_steps(&bytes, path)?;
    let episodes_path = path.with_file_name(files::EPISODES);
    if episodes_path.is_file() {
        let episodes = read_episodes(&episodes_path)?;
        let expected: usize = episodes.iter().map(|e| e.steps).sum();
        let mismatch = episodes
            .iter()
            .find(|e| rows.iter().filter(|s| s.episode == e.episode).count() != e.steps);
        if rows.len() != expected || mismatch.is_some() {
            let which = mismatch.map_or(String::new(), |e| {
                format!(" (episode {} should have {} steps)", e.episode, e.steps)
            });
            return Err(Error::format(
                path,
                format!(
                    "{} step rows, but {} gives {expected}{which}: the file is incomplete or \
                     not this run's",
                    rows.len(),
                    episodes_path.display()
                ),
            ));
        }
    }
    Ok(rows)
}

/// Parse the bytes of a `steps.csv`; `path` only names the file in errors.
///
/// The header is the one pegrl writes, and there is at least one row. Episodes start at 1
/// and never decrease; within an episode the steps count 1, 2, 3 …; every number is
/// finite.
///
/// # Errors
/// [`Error::Format`] naming the file, the row and the field.
pub fn parse_steps(bytes: &[u8], path: &Path) -> Result<Vec<StepRecord>> {
    let rows: Vec<StepRecord> = parse_csv(bytes, path, STEPS_HEADER, "step")?;
    let mut previous: Option<&StepRecord> = None;
    for (i, s) in rows.iter().enumerate() {
        let row = |message: String| Error::format(path, format!("row {}: {message}", i + 1));
        let expected = match previous {
            Some(p) if p.episode == s.episode => (p.episode, p.step + 1),
            Some(p) if s.episode > p.episode => (s.episode, 1),
            Some(p) => {
                return Err(row(format!(
                    "field `episode` is {} after {}: episodes never decrease",
                    s.episode, p.episode
                )));
            }
            None => (s.episode.max(1), 1),
        };
        if (s.episode, s.step) != expected {
            return Err(row(format!(
                "episode {} step {}, expected episode {} step {} (episodes from 1, steps 1, 2, \
                 3 … within each)",
                s.episode, s.step, expected.0, expected.1
            )));
        }
        let values = [
            ("depth_mm", s.depth_mm),
            ("fx", s.fx),
            ("fy", s.fy),
            ("fz", s.fz),
            ("mx", s.mx),
            ("my", s.my),
            ("theta_x_deg", s.theta_x_deg),
            ("theta_y_deg", s.theta_y_deg),
            ("reward", s.reward),
        ];
        if let Some((name, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
            return Err(row(format!("field `{name}` is {v}, not a finite number")));
        }
        previous = Some(s);
    }
    Ok(rows)
}

/// The header of `episodes.csv`: the fields of [`EpisodeRecord`].
const EPISODES_HEADER: &[&str] =
    &["episode", "reward", "steps", "depth_mm", "success", "max_force_n", "outcome"];
/// The header of `steps.csv`: the fields of [`StepRecord`].
const STEPS_HEADER: &[&str] = &[
    "episode",
    "step",
    "depth_mm",
    "fx",
    "fy",
    "fz",
    "mx",
    "my",
    "theta_x_deg",
    "theta_y_deg",
    "action",
    "reward",
];

/// The rows of a CSV file with exactly `header`, at least one; `what` names a row in
/// messages.
fn parse_csv<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    path: &Path,
    header: &[&str],
    what: &str,
) -> Result<Vec<T>> {
    let expected = header.join(",");
    if bytes.is_empty() {
        return Err(Error::format(
            path,
            format!(
                "the file is empty (0 bytes); expected the header `{expected}` and one row per {what}"
            ),
        ));
    }
    let mut r = csv::Reader::from_reader(bytes);
    let found = r.headers().map_err(|e| Error::format(path, e.to_string()))?.clone();
    if found.iter().ne(header.iter().copied()) {
        return Err(Error::format(
            path,
            format!(
                "the header must be `{expected}`, got `{}`",
                found.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let rows: Vec<T> = r
        .deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| Error::format(path, format!("row {}: {e}", i + 1))))
        .collect::<Result<_>>()?;
    if rows.is_empty() {
        return Err(Error::format(
            path,
            format!("the header `{expected}` and no {what} rows: expected at least one"),
        ));
    }
    Ok(rows)
}

/// Names of the files in a run folder.
pub mod files {
    /// The resolved configuration.
    pub const CONFIG: &str = "config.toml";
    /// One row per episode.
    pub const EPISODES: &str = "episodes.csv";
    /// One row per adjustment step.
    pub const STEPS: &str = "steps.csv";
    /// The paper-style figure (`figure.png`, `figure.svg`).
    pub const FIGURE_STEM: &str = "figure";
    /// Written last, the manifest of the folder ([`crate::experiment::manifest`]): its
    /// presence marks a complete run folder.
    pub const DONE: &str = "DONE";
    /// The evaluation of a run's saved policy, itself a run folder inside the run folder
    /// (`pegrl eval`'s default output; `pegrl reproduce` writes it for every learned policy).
    pub const EVAL_DIR: &str = "eval";
}

/// Episodes of a saved policy's evaluation: `pegrl eval`'s default, and what `pegrl
/// reproduce` runs for the policy of every learning run (the DDPG issue's "100 episodes").
pub const EVAL_EPISODES: usize = 100;

/// The seed of every default evaluation and of `pegrl sweep`: one held-out set of start
/// poses (and one calibration) on which every saved policy and every constant stiffness is
/// judged, so their figures compare like with like. It lies beyond any training seed
/// (`reproduce --seeds` stops at 10 000), so no training episode started from these poses.
pub const EVAL_SEED: u64 = 1_000_000;

/// The default seed of the evaluation of a run of seed `run_seed`: [`EVAL_SEED`], whatever
/// the run's seed.
pub fn eval_seed(_run_seed: u64) -> u64 {
    EVAL_SEED
}

/// The configuration of the default evaluation of the run configured by `run`: its task,
/// [`EVAL_EPISODES`] episodes, seed [`EVAL_SEED`]. `pegrl eval --policy <run>` without
/// options and `pegrl reproduce` evaluate under it.
pub fn eval_config(run: &ExperimentConfig) -> ExperimentConfig {
    let mut cfg = run.clone();
    cfg.run.episodes = EVAL_EPISODES;
    cfg.run.seed = eval_seed(run.run.seed);
    cfg
}

/// The saved policy in a run folder of `kind`: `policy.qtable` (position, SARSA),
/// `actor.txt` (DDPG), none for the experiments that do not learn.
pub fn policy_path(dir: &Path, kind: ExperimentKind) -> Option<PathBuf> {
    match kind {
        ExperimentKind::Position | ExperimentKind::Sarsa => Some(dir.join(QTABLE_FILE)),
        ExperimentKind::Ddpg => Some(dir.join(ACTOR_FILE)),
        ExperimentKind::Constant | ExperimentKind::Fuzzy => None,
    }
}

/// [`evaluate`] `policy` under `config` and write the result to the run folder `out`
/// without a policy file: the evaluated policy is the loaded one, unchanged. `out` is
/// claimed first ([`manifest::claim_evaluation`]): a folder holding a training run, files
/// pegrl does not write there, or any evaluation but an intact one of the same policy and
/// configuration is refused before any episode runs.
pub fn write_evaluation(
    out: &Path,
    config: &ExperimentConfig,
    policy: &Policy,
    progress: Progress<'_>,
) -> Result<RunResult> {
    write_evaluation_into(out, config, policy, progress, false)
}

/// [`write_evaluation`]; `replace` (`pegrl eval --force`, or a reproduction rerunning
/// its own job) replaces whatever evaluation `out` holds, and only the files pegrl writes
/// there.
pub fn write_evaluation_into(
    out: &Path,
    config: &ExperimentConfig,
    policy: &Policy,
    progress: Progress<'_>,
    replace: bool,
) -> Result<RunResult> {
    let hash = policy_sha256(policy)?;
    manifest::claim_evaluation(out, replace, &hash, config)?;
    prepare_out_dir(out)?;
    let result = RunResult { policy: None, ..evaluate(config, policy, progress)? };
    write_schedule(out, config, policy, &result)?;
    write_files(out, config, &result)?;
    manifest::write(out, FolderKind::Evaluation, Some(hash))?;
    Ok(result)
}

/// SHA-256 of a policy's text, as its file holds it: what names the policy of an
/// evaluation in its manifest.
pub fn policy_sha256(policy: &Policy) -> Result<String> {
    let text = match policy {
        Policy::QTable(t) => t.to_text(),
        Policy::Actor(a) => a.to_text()?,
    };
    Ok(manifest::sha256_hex(text.as_bytes()))
}

/// Stem of the "what was learned" figure of an evaluation (`schedule.png`, `.svg`).
pub const SCHEDULE_FIGURE: &str = "schedule";

/// The "what was learned" figure of a stiffness policy's evaluation: the stiffness chosen
/// against depth along the greedy episodes, with SARSA's greedy stiffness per depth bin
/// from its Q-table. Position control's Q-table moves x and has no schedule.
fn write_schedule(
    out: &Path,
    config: &ExperimentConfig,
    policy: &Policy,
    result: &RunResult,
) -> Result<()> {
    let (schedule, title) = match (policy, config.run.experiment) {
        (Policy::QTable(_), ExperimentKind::Position) => return Ok(()),
        (Policy::QTable(table), _) => {
            // State i holds the depths in (edge i−1, edge i] (crate::env::tasks::depth_state);
            // the first starts at the mouth, and the last also holds everything deeper, drawn
            // to the floor.
            let edges: Vec<f64> =
                table.state_labels().iter().map(|l| l.parse::<f64>().unwrap_or(f64::NAN)).collect();
            let mut corners = Vec::new();
            for (i, &edge) in edges.iter().enumerate() {
                let lo = if i == 0 { 0.0 } else { edges[i - 1] };
                let hi = if i + 1 == edges.len() {
                    config.geometry.hole_depth_mm.max(edge)
                } else {
                    edge
                };
                let k = table.action_labels()[table.greedy(i)].parse::<f64>().unwrap_or(f64::NAN);
                corners.push((lo, k));
                corners.push((hi, k));
            }
            (Some(corners), "What SARSA learned: greedy stiffness against depth")
        }
        (Policy::Actor(_), _) => (None, "What DDPG learned: K1, K2, K3 against depth"),
    };
    crate::report::plot::schedule_figure(
        &result.steps,
        schedule.as_deref(),
        title,
        &out.join(SCHEDULE_FIGURE),
    )
}

/// Check that `dir` can be used for results (created if missing) before any work is done.
/// The probe is a temporary file of pegrl's naming ([`crate::io::TEMP_PREFIX`]), created
/// anew, so no file of that name is ever overwritten or removed.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    create_dir_all(dir)?;
    tempfile::Builder::new()
        .prefix(&format!("{}{}-", crate::io::TEMP_PREFIX, std::process::id()))
        .suffix("-write-test")
        .tempfile_in(dir)
        .map_err(|e| Error::io(dir, e))?;
    Ok(())
}

/// Write a run folder: configuration, CSVs, figure, policy, then the `DONE` manifest
/// ([`manifest::write`]). Every file is written atomically; a folder without `DONE` is
/// incomplete. The folder is expected to be claimed ([`manifest::claim`]) by the caller:
/// this writes its own files and removes nothing.
pub fn write_run(dir: &Path, config: &ExperimentConfig, result: &RunResult) -> Result<()> {
    create_dir_all(dir)?;
    write_files(dir, config, result)?;
    let hash = result.policy.as_ref().map(policy_sha256).transpose()?;
    manifest::write(dir, FolderKind::Run, hash)?;
    Ok(())
}

/// The files of [`write_run`], without `DONE`.
fn write_files(dir: &Path, config: &ExperimentConfig, result: &RunResult) -> Result<()> {
    if dir.join(files::DONE).exists() {
        return Err(Error::Other(format!(
            "{} is finished (DONE): a finished folder is never written over",
            dir.display()
        )));
    }
    write_atomic(&dir.join(files::CONFIG), config.to_toml().as_bytes())?;
    let ep_path = dir.join(files::EPISODES);
    write_atomic(&ep_path, &csv_bytes(&result.episodes, &ep_path)?)?;
    let st_path = dir.join(files::STEPS);
    write_atomic(&st_path, &csv_bytes(&result.steps, &st_path)?)?;
    crate::report::plot::episode_figure_with_success_depth(
        &result.episodes,
        config.run.experiment.figure_title(),
        &dir.join(files::FIGURE_STEM),
        config.task.success_depth_mm,
    )?;
    match &result.policy {
        Some(Policy::QTable(t)) => t.save(&dir.join(QTABLE_FILE))?,
        Some(Policy::Actor(a)) => {
            let path = dir.join(ACTOR_FILE);
            let text = a.to_text()?;
            write_atomic_with(&path, |tmp| {
                std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(tmp, e))
            })?
        }
        None => {}
    }
    Ok(())
}

/// The default run folder of an experiment: `runs/<experiment>/seed-<seed>`.
pub fn default_out_dir(kind: ExperimentKind, seed: u64) -> PathBuf {
    PathBuf::from("runs").join(kind.name()).join(format!("seed-{seed}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The experiment of the configuration chooses the environment, and a policy of
    /// another experiment is refused before any episode runs.
    #[test]
    fn a_policy_is_evaluated_only_in_its_own_experiment() {
        let labels = |values: &[f64]| stiffness_labels(values);
        let mut table = QTable::with_labels(labels(&[5.0, 30.0]), labels(&[-1.0, 1.0])).unwrap();
        table.set_meta("experiment", "position").unwrap();
        let policy = Policy::QTable(table);
        let mut sarsa = ExperimentConfig::defaults(ExperimentKind::Sarsa);
        sarsa.run.episodes = 1;
        let e = evaluate(&sarsa, &policy, &mut |_, _| {}).unwrap_err().to_string();
        assert!(e.contains("position") && e.contains("sarsa"), "{e}");
        let mut ddpg = ExperimentConfig::defaults(ExperimentKind::Ddpg);
        ddpg.run.episodes = 1;
        assert!(evaluate(&ddpg, &policy, &mut |_, _| {}).is_err());
        let mut position = ExperimentConfig::defaults(ExperimentKind::Position);
        position.run.episodes = 1;
        // The table's states and actions must be the configuration's (check_policy).
        assert!(evaluate(&position, &policy, &mut |_, _| {}).is_err());
        position.discrete.depth_bins_mm = vec![5.0, 30.0];
        position.discrete.position_actions_mm = vec![-1.0, 1.0];
        let result = evaluate(&position, &policy, &mut |_, _| {}).unwrap();
        assert_eq!(result.episodes.len(), 1);
        assert!(result.steps.iter().all(|s| s.action.starts_with('x')), "{:?}", result.steps[0]);
    }

    #[test]
    fn defaults_validate() {
        for kind in ExperimentKind::ALL {
            ExperimentConfig::defaults(kind).validate("<defaults>").unwrap();
        }
    }
}
