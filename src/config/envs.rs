//! The environment each experiment acts on, built from its configuration: the peg-in-hole
//! task itself (constant, fuzzy), the depth-state view of the SARSA experiments and the
//! continuous view of DDPG.

use crate::config::ExperimentConfig;
use crate::config::kind::ExperimentKind;
use crate::env::Environment;
use crate::env::peg::{PegAction, PegInHole, PegInfo};
use crate::env::tasks::{ContinuousPeg, DepthBins};
use crate::error::{Error, Result};

/// The peg-in-hole environment of `config`: what the constant and fuzzy experiments act
/// on, and what the learners' views wrap.
pub(crate) fn peg_env(config: &ExperimentConfig) -> Result<PegInHole> {
    PegInHole::new(config.env_config(), config.run.seed)
}

/// The depth-state view of the position and sarsa experiments, with the depth edges
/// `bins` and one action per value of `values`: a stiffness on every axis (sarsa) or an
/// x displacement in mm (position). Training passes the configuration's sets, evaluation
/// the sets a Q-table was trained on.
pub(crate) fn depth_bins_env(
    config: &ExperimentConfig,
    bins: Vec<f64>,
    values: &[f64],
) -> Result<DepthBins> {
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
pub(crate) fn continuous_env(config: &ExperimentConfig) -> Result<ContinuousPeg> {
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

/// The action values of a discrete experiment's configuration, and the field they come
/// from.
pub(crate) fn discrete_values(config: &ExperimentConfig) -> (&[f64], &'static str) {
    match config.run.experiment {
        ExperimentKind::Position => {
            (&config.discrete.position_actions_mm, "discrete.position_actions_mm")
        }
        _ => (&config.discrete.stiffness_actions, "discrete.stiffness_actions"),
    }
}

/// The labels a Q-table stores for the values `values`: their shortest round-trip text.
pub(crate) fn labels(values: &[f64]) -> Vec<String> {
    values.iter().map(|v| format!("{v}")).collect()
}

/// The peg-in-hole task under each learner's view: what a traced episode records the inner
/// cycles of and an animation draws, and the simulator's action of a view's action.
pub(crate) trait PegTask: Environment<Info = PegInfo> {
    fn peg(&mut self) -> &mut PegInHole;
    fn peg_action(&self, action: &Self::Action) -> Option<PegAction>;
}

impl PegTask for PegInHole {
    fn peg(&mut self) -> &mut PegInHole {
        self
    }

    fn peg_action(&self, action: &PegAction) -> Option<PegAction> {
        Some(*action)
    }
}

impl PegTask for DepthBins {
    fn peg(&mut self) -> &mut PegInHole {
        self.inner_mut()
    }

    fn peg_action(&self, action: &usize) -> Option<PegAction> {
        self.action(*action)
    }
}

impl PegTask for ContinuousPeg {
    fn peg(&mut self) -> &mut PegInHole {
        self.inner_mut()
    }

    fn peg_action(&self, action: &Vec<f64>) -> Option<PegAction> {
        match action.as_slice() {
            &[k_xy, k_z, k_rot] => Some(PegAction::Stiffness { k_xy, k_z, k_rot }),
            _ => None,
        }
    }
}
