//! `pegrl animate`: one episode drawn as the side view of [`crate::env::render`], an
//! animated GIF with one frame per adjustment step, into a folder of its own (written once,
//! with its manifest, like every folder pegrl writes).
//!
//! The episode is the one a run or an evaluation records: episode K of `pegrl run
//! constant|fuzzy --seed S`, or of `pegrl eval --policy P --seed S`, with the same
//! configuration, start pose, sensor noise and actions. The sensor noise is one stream per
//! run that goes on across episodes, so the episodes before K are run too, undrawn.

use crate::agents::sarsa::Sarsa;
use crate::config::ExperimentConfig;
use crate::config::envs::{PegTask, continuous_env, peg_env};
use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::env::peg::PegAction;
use crate::env::render::{Frame, SIZE_RANGE, SideView};
use crate::env::runner::{ConstantAgent, run_episode};
use crate::env::tasks::FuzzyAgent;
use crate::env::{Agent, Outcome};
use crate::error::{Error, Result};
use crate::experiment::options::{EvalOptions, SETTINGS};
use crate::experiment::run::qtable_env;
use crate::fuzzy::controller::FuzzyStiffness;
use crate::io::write_atomic;
use crate::seeding::{self, Stream};
use crate::store::claim::claim_beside;
use crate::store::layout::{
    ANIMATION_FRAME, ANIMATION_GIF, CONFIG, FolderKind, default_animation_dir,
};
use crate::store::manifest;
use crate::store::policy::{Policy, policy_sha256};
use std::path::PathBuf;

/// The frame delays a GIF holds, ms: GIF counts in 10 ms, and a minute per step is already
/// a still.
pub const DELAY_RANGE_MS: (u32, u32) = (10, 60_000);

/// What is animated.
#[derive(Debug, Clone, PartialEq)]
pub enum AnimationSource {
    /// A controller that does not learn: `constant` or `fuzzy`, as `pegrl run` runs it.
    Experiment(ExperimentKind),
    /// A saved policy (`policy.qtable`, `actor.txt`, or a run folder holding one), run
    /// greedily as `pegrl eval --policy` runs it.
    Policy(PathBuf),
}

impl AnimationSource {
    /// An experiment's name, else the path of a saved policy or of a run folder.
    ///
    /// # Errors
    /// [`Error::Argument`] `source` when `text` names neither an experiment nor an existing
    /// file or folder.
    pub fn parse(text: &str) -> Result<Self> {
        if let Ok(kind) = text.parse::<ExperimentKind>() {
            return Ok(AnimationSource::Experiment(kind));
        }
        let path = PathBuf::from(text);
        if path.exists() {
            Ok(AnimationSource::Policy(path))
        } else {
            Err(Error::argument(
                "source",
                format!(
                    "`{text}` is neither an experiment (constant, fuzzy) nor an existing policy \
                     file (policy.qtable, actor.txt) or run folder"
                ),
            ))
        }
    }
}

/// What `pegrl animate` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct AnimateOptions {
    /// The controller or the saved policy.
    pub source: AnimationSource,
    /// The episode, from 1.
    pub episode: usize,
    /// The run seed (default: the configuration's for an experiment, the held-out
    /// evaluation seed for a policy, as `pegrl eval`).
    pub seed: Option<u64>,
    /// An experiment file laid over the defaults (for a policy: instead of the
    /// `config.toml` beside it).
    pub overlay: Option<PathBuf>,
    /// Frame size, px (width, height), each side within [`SIZE_RANGE`].
    pub size: (u32, u32),
    /// Time each frame is shown, ms, within [`DELAY_RANGE_MS`].
    pub delay_ms: u32,
    /// Also write the frame after this adjustment step (0: the start) as `frame.png`.
    pub frame: Option<usize>,
    /// The folder (default [`default_animation_dir`]).
    pub out: Option<PathBuf>,
    /// Replace an animation already in the folder (only the files pegrl wrote there).
    pub replace: bool,
}

/// A finished animation.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// The folder written.
    pub out: PathBuf,
    /// Frames of the GIF: the start and one per adjustment step.
    pub frames: usize,
    /// How the episode ended.
    pub outcome: Outcome,
    /// The files written, `DONE` last.
    pub files: Vec<PathBuf>,
}

/// The resolved request: the configuration of the run whose episode is drawn, and the
/// policy, if one acts.
struct Resolved {
    config: ExperimentConfig,
    policy: Option<Policy>,
}

impl AnimateOptions {
    /// The configuration whose episode is drawn (`run.episodes` is the episode, so that its
    /// `config.toml` repeats the run that holds it), and the policy.
    fn resolve(&self) -> Result<Resolved> {
        if self.episode == 0 {
            return Err(Error::argument("episode", "episodes count from 1, got 0"));
        }
        let (lo, hi) = SIZE_RANGE;
        for (side, v) in [("width", self.size.0), ("height", self.size.1)] {
            if !(lo..=hi).contains(&v) {
                return Err(Error::argument(
                    "size",
                    format!("the {side} must be in [{lo}, {hi}] px, got {v}"),
                ));
            }
        }
        let (lo, hi) = DELAY_RANGE_MS;
        if !(lo..=hi).contains(&self.delay_ms) {
            return Err(Error::argument(
                "delay_ms",
                format!("must be in [{lo}, {hi}] ms, got {}", self.delay_ms),
            ));
        }
        match &self.source {
            AnimationSource::Experiment(kind) if kind.learns() => Err(Error::argument(
                "source",
                format!(
                    "the {kind} experiment learns as it goes: animate its saved policy instead \
                     (a run folder such as runs/{kind}/seed-1, or its policy file)"
                ),
            )),
            AnimationSource::Experiment(kind) => {
                let mut config = overlay::resolve(Some(*kind), self.overlay.as_deref())?;
                config.run.episodes = self.episode;
                if let Some(seed) = self.seed {
                    config.run.seed = seed;
                }
                config.validate(SETTINGS)?;
                Ok(Resolved { config, policy: None })
            }
            AnimationSource::Policy(path) => {
                let evaluation = EvalOptions {
                    policy: path.clone(),
                    episodes: self.episode,
                    seed: self.seed,
                    overlay: self.overlay.clone(),
                    tilt_deg: None,
                    offset_mm: None,
                    out: None,
                    replace: false,
                }
                .resolve()?;
                Ok(Resolved { config: evaluation.config, policy: Some(evaluation.policy) })
            }
        }
    }

    /// Resolve, claim the folder, run the episodes up to the one drawn, and write its
    /// `config.toml`, `animation.gif`, `frame.png` when asked, then `DONE`.
    ///
    /// # Errors
    /// [`Error::Argument`] `episode`, `size`, `delay_ms`, `frame` or `source` for a value
    /// out of range (`frame` past the episode's last step is found only once it has run, and
    /// nothing is written then); what the configuration, the policy or the folder's claim
    /// refuse.
    pub fn run(&self) -> Result<Animation> {
        let Resolved { config, policy } = self.resolve()?;
        let kind = config.run.experiment;
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| default_animation_dir(kind, config.run.seed, self.episode));
        let claimed = claim_beside(&out, FolderKind::Animation, self.replace, None)?;
        let dir = claimed.dir().to_path_buf();
        crate::io::prepare_out_dir(&dir)?;
        let (frames, outcome, view) = match &policy {
            None if kind == ExperimentKind::Fuzzy => {
                let agent = FuzzyAgent(FuzzyStiffness::new(config.fuzzy.clone()));
                self.episode_frames(&mut peg_env(&config)?, agent, &config, true)?
            }
            None => {
                let [k_xy, k_z, k_rot] = config.constant.stiffness;
                let agent = ConstantAgent(PegAction::Stiffness { k_xy, k_z, k_rot });
                self.episode_frames(&mut peg_env(&config)?, agent, &config, true)?
            }
            Some(Policy::QTable(table)) => {
                let agent = Sarsa::from_table(table.clone(), config.sarsa.clone(), config.run.seed);
                self.episode_frames(&mut qtable_env(&config, table)?, agent, &config, false)?
            }
            Some(Policy::Actor(actor)) => {
                let agent = (**actor).clone();
                self.episode_frames(&mut continuous_env(&config)?, agent, &config, false)?
            }
        };
        let still = match self.frame {
            Some(k) => Some((
                k,
                frames.get(k).ok_or_else(|| {
                    Error::argument(
                        "frame",
                        format!(
                            "the episode has {} adjustment steps: the frame must be in 0..={} \
                             (0 is the start)",
                            frames.len() - 1,
                            frames.len() - 1
                        ),
                    )
                })?,
            )),
            None => None,
        };
        let mut files = vec![out.join(CONFIG), out.join(ANIMATION_GIF)];
        write_atomic(&dir.join(CONFIG), config.to_toml().as_bytes())?;
        view.write_gif(&frames, self.delay_ms, &dir.join(ANIMATION_GIF))?;
        if let Some((_, frame)) = still {
            files.push(out.join(ANIMATION_FRAME));
            view.write_png(frame, &dir.join(ANIMATION_FRAME))?;
        }
        let hash = policy.as_ref().map(policy_sha256).transpose()?;
        manifest::write(&dir, FolderKind::Animation, hash)?;
        claimed.commit()?;
        files.push(out.join(crate::store::layout::DONE));
        Ok(Animation { out, frames: frames.len(), outcome, files })
    }

    /// Run episodes 1 to K − 1 of `agent` on `env` undrawn, then episode K captured: its
    /// frames, its outcome and the view to draw them with. `train` as the run or the
    /// evaluation that holds the episode steps it.
    fn episode_frames<E: PegTask, A: Agent<E>>(
        &self,
        env: &mut E,
        mut agent: A,
        config: &ExperimentConfig,
        train: bool,
    ) -> Result<(Vec<Frame>, Outcome, SideView)> {
        let seed = |k: usize| seeding::derive(config.run.seed, Stream::InitialPose, k as u64);
        for k in 0..self.episode - 1 {
            run_episode(env, &mut agent, seed(k), train)?;
        }
        let view = SideView::of(env.peg(), self.size)?;
        // The loop of env::runner::run_episode, with a frame after every step.
        let mut observation = env.reset(seed(self.episode - 1));
        agent.begin_episode();
        let mut frames = vec![Frame::capture(env.peg(), None)];
        let outcome = loop {
            let action = agent.act(&observation, train);
            let step = env.step(&action)?;
            if train {
                agent.learn(&observation, &action, &step);
            }
            let applied = env.peg_action(&action);
            frames.push(Frame::capture(env.peg(), applied.as_ref().map(|a| (&step.info, a))));
            if step.done() {
                break step.info.outcome.unwrap_or(Outcome::StepLimit);
            }
            observation = step.observation;
        };
        agent.end_episode();
        Ok((frames, outcome, view))
    }
}
