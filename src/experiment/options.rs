//! What one run or one evaluation is asked for, resolved into its configuration and its
//! folder: the decisions behind `pegrl run` and `pegrl eval`, so that every caller makes
//! them alike.

use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::config::{ExperimentConfig, eval_seed};
use crate::error::{Error, Result};
use crate::experiment::run::{
    Progress, RunResult, check_trace_episode, run_into, write_evaluation,
};
use crate::store::layout::{CONFIG, EVAL_DIR, default_run_dir};
use crate::store::policy::{Policy, check_policy_folder, load_policy, policy_folder};
use std::path::PathBuf;

/// The source that configuration errors name for the values a caller set itself (the
/// options below), as a file's name names the values of a file: a program that fills the
/// options from its command line can say so.
pub const SETTINGS: &str = "<options>";

/// One training run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The experiment.
    pub experiment: ExperimentKind,
    /// Episodes (default: the experiment's own).
    pub episodes: Option<usize>,
    /// Seed of every random stream (default: the configuration's).
    pub seed: Option<u64>,
    /// An experiment file laid over the built-in defaults.
    pub overlay: Option<PathBuf>,
    /// The constant baseline's K1, K2, K3 (the constant experiment only).
    pub stiffness: Option<Vec<f64>>,
    /// The run folder (default `runs/<experiment>/seed-<seed>`).
    pub out: Option<PathBuf>,
    /// Replace a run already in the folder (only the files pegrl wrote there).
    pub replace: bool,
    /// The episode (from 1) whose inner cycles are written to `trace.csv` and drawn in
    /// `trace.png`/`.svg`; none by default.
    pub trace_episode: Option<usize>,
}

impl RunOptions {
    /// The resolved, validated configuration: the defaults, the overlay, then the options.
    ///
    /// # Errors
    /// [`Error::Argument`] `stiffness` when it is not three values inside
    /// `continuous.stiffness_range`, or set for an experiment that chooses its own;
    /// [`Error::Argument`] `trace_episode` when it is not an episode of the run; what
    /// [`overlay::resolve`] and [`ExperimentConfig::validate`] refuse.
    pub fn config(&self) -> Result<ExperimentConfig> {
        let kind = self.experiment;
        let mut cfg = overlay::resolve(Some(kind), self.overlay.as_deref())?;
        if let Some(e) = self.episodes {
            cfg.run.episodes = e;
        }
        if let Some(s) = self.seed {
            cfg.run.seed = s;
        }
        if let Some(k) = &self.stiffness {
            if kind != ExperimentKind::Constant {
                return Err(Error::argument(
                    "stiffness",
                    format!(
                        "sets the constant baseline's stiffness; the {kind} experiment chooses \
                         its own"
                    ),
                ));
            }
            let &[k1, k2, k3] = k.as_slice() else {
                return Err(Error::argument(
                    "stiffness",
                    format!("takes three values K1,K2,K3 (x and y, z, rotation), got {}", k.len()),
                ));
            };
            if let Some(why) = cfg.constant_stiffness_problem(&[k1, k2, k3]) {
                return Err(Error::argument("stiffness", why));
            }
            cfg.constant.stiffness = [k1, k2, k3];
        }
        cfg.validate(SETTINGS)?;
        check_trace_episode(self.trace_episode, cfg.run.episodes)?;
        Ok(cfg)
    }

    /// The run folder of the run configured by `cfg`.
    pub fn out_dir(&self, cfg: &ExperimentConfig) -> PathBuf {
        self.out.clone().unwrap_or_else(|| default_run_dir(self.experiment, cfg.run.seed))
    }

    /// Resolve, claim the folder, run and write it.
    pub fn run(&self, progress: Progress<'_>) -> Result<(PathBuf, RunResult)> {
        let cfg = self.config()?;
        let out = self.out_dir(&cfg);
        let result = run_into(&out, &cfg, self.replace, self.trace_episode, progress)?;
        Ok((out, result))
    }
}

/// One greedy evaluation of a saved policy.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// `policy.qtable`, `actor.txt`, or a run folder holding one.
    pub policy: PathBuf,
    /// Episodes.
    pub episodes: usize,
    /// Seed (default: the held-out evaluation seed).
    pub seed: Option<u64>,
    /// The experiment file (default: `config.toml` beside the policy, else the defaults).
    pub overlay: Option<PathBuf>,
    /// The start distribution's tilt range, degrees (default: the configuration's).
    pub tilt_deg: Option<[f64; 2]>,
    /// The start distribution's lateral offset range, mm.
    pub offset_mm: Option<[f64; 2]>,
    /// The evaluation folder (default: `eval/` beside the policy).
    pub out: Option<PathBuf>,
    /// Replace any evaluation in the folder (only the files pegrl wrote there).
    pub replace: bool,
}

/// An evaluation resolved: the policy, its configuration and its folder.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The loaded policy.
    pub policy: Policy,
    /// The configuration it runs under.
    pub config: ExperimentConfig,
    /// The folder it is written to.
    pub out: PathBuf,
}

impl EvalOptions {
    /// Load the policy, check the run folder that holds it ([`check_policy_folder`]), and
    /// resolve its configuration: the experiment is the policy's ([`Policy::kind`]), the
    /// file the one beside it unless another is given, then the options.
    pub fn resolve(&self) -> Result<Evaluation> {
        let policy = load_policy(&self.policy)?;
        check_policy_folder(&self.policy)?;
        let policy_dir = policy_folder(&self.policy);
        let beside = policy_dir.join(CONFIG);
        let overlay = self.overlay.clone().or_else(|| beside.exists().then_some(beside));
        let mut cfg = overlay::resolve(Some(policy.kind()), overlay.as_deref())?;
        cfg.run.episodes = self.episodes;
        cfg.run.seed = self.seed.unwrap_or_else(|| eval_seed(cfg.run.seed));
        if let Some(t) = self.tilt_deg {
            cfg.task.tilt_deg = t;
        }
        if let Some(o) = self.offset_mm {
            cfg.task.offset_mm = o;
        }
        cfg.validate(SETTINGS)?;
        let out = self.out.clone().unwrap_or_else(|| policy_dir.join(EVAL_DIR));
        Ok(Evaluation { policy, config: cfg, out })
    }
}

impl Evaluation {
    /// Run it and write its folder ([`write_evaluation`]).
    pub fn run(&self, replace: bool, progress: Progress<'_>) -> Result<RunResult> {
        write_evaluation(&self.out, &self.config, &self.policy, progress, replace)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn constant(stiffness: Option<Vec<f64>>) -> RunOptions {
        RunOptions {
            experiment: ExperimentKind::Constant,
            episodes: Some(2),
            seed: Some(4),
            overlay: None,
            stiffness,
            out: None,
            replace: false,
            trace_episode: None,
        }
    }

    #[test]
    fn the_stiffness_is_three_values_in_range_for_the_constant_experiment_only() {
        let cfg = constant(Some(vec![4.0, 1.0, 0.1])).config().unwrap();
        assert_eq!(cfg.constant.stiffness, [4.0, 1.0, 0.1]);
        assert_eq!((cfg.run.episodes, cfg.run.seed), (2, 4));
        let refused = |opts: RunOptions, needle: &str| match opts.config() {
            Err(Error::Argument { argument: "stiffness", message }) => {
                assert!(message.contains(needle), "{message}")
            }
            other => panic!("expected a stiffness error, got {other:?}"),
        };
        refused(constant(Some(vec![1.0, 2.0])), "three values");
        refused(constant(Some(vec![1.0, 9.0, 1.0])), "continuous.stiffness_range");
        let sarsa =
            RunOptions { experiment: ExperimentKind::Sarsa, ..constant(Some(vec![1.0; 3])) };
        refused(sarsa, "sarsa");
        let traced = |k| RunOptions { trace_episode: Some(k), ..constant(None) };
        assert_eq!(traced(2).config().unwrap().run.episodes, 2);
        for k in [0, 3] {
            match traced(k).config() {
                Err(Error::Argument { argument: "trace_episode", message }) => {
                    assert!(message.contains("1..=2") && message.contains(&k.to_string()))
                }
                other => panic!("expected a trace_episode error for {k}, got {other:?}"),
            }
        }
        assert_eq!(
            constant(None).out_dir(&cfg),
            PathBuf::from("runs").join("constant").join("seed-4")
        );
    }
}
