//! The environment each experiment acts on, built from its configuration: the peg-in-hole
//! task itself (constant, fuzzy), the depth-state view of the SARSA experiments and the
//! continuous view of DDPG.
//!
//! [`view`] is the learner's view of any experiment, the one the Python package steps: the
//! depth-bin view of position and sarsa with the configuration's sets, and the continuous
//! view of ddpg, constant and fuzzy, whose controllers each choose three stiffnesses an
//! adjustment step, as the continuous view's action does. So Python and the command line
//! build the same environment for the same experiment.

use crate::config::ExperimentConfig;
use crate::config::kind::ExperimentKind;
use crate::env::Environment;
use crate::env::peg::{PegAction, PegInHole, PegInfo};
use crate::env::tasks::{ContinuousPeg, DepthBins};
use crate::error::{Error, Result};

/// The peg-in-hole environment of `config`: what the constant and fuzzy experiments act
/// on, and what the learners' views wrap.
pub fn peg_env(config: &ExperimentConfig) -> Result<PegInHole> {
    PegInHole::new(config.env_config(), config.run.seed)
}

/// The depth-state view of the position and sarsa experiments, with the depth edges
/// `bins` and one action per value of `values`: a stiffness on every axis (sarsa) or an
/// x displacement in mm (position). Training passes the configuration's sets, evaluation
/// the sets a Q-table was trained on.
pub fn depth_bins_env(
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

/// The continuous view, three stiffnesses an adjustment step: ddpg's, and that of constant
/// and fuzzy, whose controllers choose three stiffnesses too.
pub fn continuous_env(config: &ExperimentConfig) -> Result<ContinuousPeg> {
    if matches!(config.run.experiment, ExperimentKind::Sarsa | ExperimentKind::Position) {
        return Err(Error::Other(format!(
            "the continuous view is of ddpg, constant and fuzzy, not of the {} experiment \
             (its view is the depth bins)",
            config.run.experiment
        )));
    }
    ContinuousPeg::new(
        peg_env(config)?,
        config.continuous.observation_scale.clone(),
        config.continuous.stiffness_range,
    )
}

/// The learner's view of an experiment ([`view`]).
pub enum View {
    /// The depth-bin view of position and sarsa.
    Discrete(DepthBins),
    /// The continuous view of ddpg, constant and fuzzy.
    Continuous(ContinuousPeg),
}

/// The learner's view of `config`'s experiment, its environment seeded with
/// `config.run.seed`: the depth bins of position and sarsa with the configuration's
/// `discrete` sets, the continuous view of the others.
pub fn view(config: &ExperimentConfig) -> Result<View> {
    match config.run.experiment {
        ExperimentKind::Sarsa | ExperimentKind::Position => {
            let (values, _) = discrete_values(config);
            depth_bins_env(config, config.discrete.depth_bins_mm.clone(), values)
                .map(View::Discrete)
        }
        ExperimentKind::Ddpg | ExperimentKind::Constant | ExperimentKind::Fuzzy => {
            continuous_env(config).map(View::Continuous)
        }
    }
}

/// The action values of a discrete experiment's configuration, and the field they come
/// from.
pub fn discrete_values(config: &ExperimentConfig) -> (&[f64], &'static str) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Space;

    #[test]
    fn the_view_of_each_experiment_acts_as_its_controller_does() {
        for kind in ExperimentKind::ALL {
            let config = ExperimentConfig::defaults(kind);
            let (values, _) = discrete_values(&config);
            match (kind, view(&config).unwrap()) {
                (ExperimentKind::Sarsa | ExperimentKind::Position, View::Discrete(t)) => {
                    assert_eq!(t.action_space(), Space::Discrete(values.len()), "{kind}");
                    assert_eq!(
                        t.action(0),
                        Some(match kind {
                            ExperimentKind::Sarsa => PegAction::uniform(values[0]),
                            _ => PegAction::PositionX { dx_mm: values[0] },
                        }),
                        "{kind}"
                    );
                }
                (
                    ExperimentKind::Ddpg | ExperimentKind::Constant | ExperimentKind::Fuzzy,
                    View::Continuous(t),
                ) => {
                    let Space::Box { low, .. } = t.action_space() else { panic!("{kind}") };
                    assert_eq!(low.len(), 3, "{kind}: K1, K2, K3");
                }
                (kind, _) => panic!("the {kind} experiment got the other view"),
            }
        }
        let sarsa = ExperimentConfig::defaults(ExperimentKind::Sarsa);
        let Err(e) = continuous_env(&sarsa) else { panic!("sarsa has no continuous view") };
        assert!(e.to_string().contains("depth bins"), "{e}");
    }
}
