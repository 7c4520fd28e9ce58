//! Views of the peg-in-hole environment for each learner, and the non-learning controllers.
//!
//! SARSA(λ) needs finite states and actions: [`DepthBins`] maps the insertion depth onto the
//! paper's state set S and an action index onto a stiffness (or, for position control, an x
//! displacement). DDPG needs real vectors: [`ContinuousPeg`] gives the 8-dimensional state
//! [Fx, Fy, Fz, Mx, My, θx, θy, h], scaled so typical values lie in about [−1, 1] (its
//! declared space is the true, wider one), and takes [K1, K2, K3].
//! Both pass the environment's [`PegInfo`] through, so every experiment logs the same rows.

use crate::env::peg::{PegAction, PegInHole, PegInfo, PegObservation};
use crate::env::{ActionError, Agent, AsElement, Environment, Space, Step, StepResult};
use crate::error::{Error, Result, require_positive};
use crate::fuzzy::controller::FuzzyStiffness;
use serde::{Deserialize, Serialize};

/// The discrete state of the paper: the index of the first depth bin edge at or above the
/// depth (depths beyond the last edge fall in the last bin).
pub(crate) fn depth_state(depth_bins_mm: &[f64], depth_mm: f64) -> usize {
    depth_bins_mm.iter().position(|&edge| depth_mm <= edge).unwrap_or(depth_bins_mm.len() - 1)
}

/// The peg-in-hole task with the paper's depth states and a finite action set.
pub struct DepthBins {
    env: PegInHole,
    depth_bins_mm: Vec<f64>,
    actions: Vec<PegAction>,
}

impl DepthBins {
    /// Wrap `env` with state edges `depth_bins_mm` (increasing, mm) and `actions`.
    pub fn new(env: PegInHole, depth_bins_mm: Vec<f64>, actions: Vec<PegAction>) -> Result<Self> {
        if depth_bins_mm.is_empty() || depth_bins_mm.windows(2).any(|w| w[0] >= w[1]) {
            return Err(Error::Other(format!(
                "depth bins must be non-empty and strictly increasing, got {depth_bins_mm:?}"
            )));
        }
        if actions.is_empty() {
            return Err(Error::Other("the action set is empty".into()));
        }
        let space = env.action_space();
        if let Some(bad) = actions.iter().find(|a| !space.contains(&a.to_element())) {
            return Err(ActionError::new(bad, space).into());
        }
        Ok(DepthBins { env, depth_bins_mm, actions })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &PegInHole {
        &self.env
    }

    /// The wrapped environment, mutably: to record its inner cycles
    /// ([`PegInHole::record_cycles`]) while a learner acts on the view.
    pub fn inner_mut(&mut self) -> &mut PegInHole {
        &mut self.env
    }

    /// The action of index `a`, if there is one.
    pub fn action(&self, a: usize) -> Option<PegAction> {
        self.actions.get(a).copied()
    }

    fn state(&self, obs: &PegObservation) -> usize {
        depth_state(&self.depth_bins_mm, obs.depth_mm)
    }
}

impl Environment for DepthBins {
    type Observation = usize;
    type Action = usize;
    type Info = PegInfo;

    fn observation_space(&self) -> Space {
        Space::Discrete(self.depth_bins_mm.len())
    }

    fn action_space(&self) -> Space {
        Space::Discrete(self.actions.len())
    }

    fn reset(&mut self, seed: u64) -> usize {
        let obs = self.env.reset(seed);
        self.state(&obs)
    }

    fn step(&mut self, action: &usize) -> StepResult<usize, PegInfo> {
        let Some(a) = self.action(*action) else {
            return Err(ActionError::new(action, self.action_space()));
        };
        // Every action was checked against the inner space in `new`.
        let s = self.env.step(&a)?;
        Ok(Step {
            observation: self.state(&s.observation),
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            info: s.info,
        })
    }
}

/// How the DDPG state is scaled: each component is divided by its scale, so typical values
/// lie within about [−1, 1] (the networks train poorly on raw N, N·m, rad and mm together).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationScale {
    /// Scale of Fx, Fy, Fz, N.
    pub force_n: f64,
    /// Scale of Mx, My, N·m.
    pub torque_nm: f64,
    /// Scale of θx, θy, degrees.
    pub tilt_deg: f64,
    /// Scale of the depth h, mm (h is mapped to 2·h/scale − 1).
    pub depth_mm: f64,
}

impl Default for ObservationScale {
    fn default() -> Self {
        ObservationScale { force_n: 10.0, torque_nm: 0.2, tilt_deg: 10.0, depth_mm: 35.0 }
    }
}

impl ObservationScale {
    /// Check every scale is positive.
    pub fn validate(&self, file: &str) -> Result<()> {
        // The scales live under [continuous] in an experiment file.
        for (field, v) in [
            ("continuous.observation_scale.force_n", self.force_n),
            ("continuous.observation_scale.torque_nm", self.torque_nm),
            ("continuous.observation_scale.tilt_deg", self.tilt_deg),
            ("continuous.observation_scale.depth_mm", self.depth_mm),
        ] {
            require_positive(file, field, v)?;
        }
        Ok(())
    }

    /// The scaled 8-vector [Fx, Fy, Fz, Mx, My, θx, θy, h].
    pub fn scale(&self, obs: &PegObservation) -> Vec<f64> {
        let w = &obs.wrench;
        let t = self.tilt_deg.to_radians();
        vec![
            w.force.x / self.force_n,
            w.force.y / self.force_n,
            w.force.z / self.force_n,
            w.torque.x / self.torque_nm,
            w.torque.y / self.torque_nm,
            obs.tilt.0 / t,
            obs.tilt.1 / t,
            2.0 * obs.depth_mm / self.depth_mm - 1.0,
        ]
    }
}

/// The peg-in-hole task as DDPG sees it: scaled 8-vector in, [K1, K2, K3] out.
pub struct ContinuousPeg {
    env: PegInHole,
    scale: ObservationScale,
    stiffness_range: [f64; 2],
}

impl ContinuousPeg {
    /// Wrap `env`; the action space is `stiffness_range` on every axis group.
    ///
    /// # Errors
    /// If a scale is not positive, or the range is not a finite `lo < hi` within the
    /// stiffnesses `env` accepts.
    pub fn new(env: PegInHole, scale: ObservationScale, stiffness_range: [f64; 2]) -> Result<Self> {
        scale.validate("<ContinuousPeg::new>")?;
        let [lo, hi] = stiffness_range;
        let inner = env.action_space();
        let fits = |k: f64| inner.contains(&PegAction::uniform(k).to_element());
        if !(lo < hi && fits(lo) && fits(hi)) {
            return Err(Error::Other(format!(
                "the stiffness range {stiffness_range:?} must be lo < hi within the \
                 environment's action space {inner:?}"
            )));
        }
        Ok(ContinuousPeg { env, scale, stiffness_range })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &PegInHole {
        &self.env
    }

    /// The wrapped environment, mutably: to record its inner cycles
    /// ([`PegInHole::record_cycles`]) while a learner acts on the view.
    pub fn inner_mut(&mut self) -> &mut PegInHole {
        &mut self.env
    }
}

impl Environment for ContinuousPeg {
    type Observation = Vec<f64>;
    type Action = Vec<f64>;
    type Info = PegInfo;

    /// [`PegInHole`]'s box, scaled: forces, torques and depth unbounded, the tilts within
    /// ±π over the tilt scale. The scaling puts typical values in about [−1, 1], not all
    /// (with the defaults): the depth reaches 2·40/35 − 1 ≈ 1.29 at the floor of the 40 mm
    /// hole, and a step that fails reads more than the failure force (4 at 40 N).
    fn observation_space(&self) -> Space {
        let inf = f64::INFINITY;
        let tilt = std::f64::consts::PI / self.scale.tilt_deg.to_radians();
        Space::Box {
            low: vec![-inf, -inf, -inf, -inf, -inf, -tilt, -tilt, -inf],
            high: vec![inf, inf, inf, inf, inf, tilt, tilt, inf],
        }
    }

    fn action_space(&self) -> Space {
        let [lo, hi] = self.stiffness_range;
        Space::Box { low: vec![lo; 3], high: vec![hi; 3] }
    }

    fn reset(&mut self, seed: u64) -> Vec<f64> {
        let obs = self.env.reset(seed);
        self.scale.scale(&obs)
    }

    fn step(&mut self, action: &Vec<f64>) -> StepResult<Vec<f64>, PegInfo> {
        let space = self.action_space();
        if !space.contains(&action.to_element()) {
            return Err(ActionError::new(action, space));
        }
        let a = PegAction::Stiffness { k_xy: action[0], k_z: action[1], k_rot: action[2] };
        let s = self.env.step(&a)?;
        Ok(Step {
            observation: self.scale.scale(&s.observation),
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            info: s.info,
        })
    }
}

/// The Mamdani fuzzy stiffness controller (paper §3.3) as an agent: depth and the largest
/// force of the last step in, one stiffness for every axis out. It does not learn.
pub struct FuzzyAgent(pub FuzzyStiffness);

impl Agent<PegInHole> for FuzzyAgent {
    fn act(&mut self, obs: &PegObservation, _explore: bool) -> PegAction {
        PegAction::uniform(self.0.stiffness(obs.depth_mm, obs.max_force_n))
    }

    fn learn(&mut self, _: &PegObservation, _: &PegAction, _: &Step<PegObservation, PegInfo>) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_states_follow_the_paper_bins() {
        let bins = [5.0, 10.0, 15.0, 22.0, 26.0, 28.0, 30.0];
        assert_eq!(depth_state(&bins, 0.0), 0);
        assert_eq!(depth_state(&bins, 5.0), 0);
        assert_eq!(depth_state(&bins, 5.1), 1);
        assert_eq!(depth_state(&bins, 27.0), 5);
        assert_eq!(depth_state(&bins, 29.9), 6);
        assert_eq!(depth_state(&bins, 34.0), 6);
        assert_eq!(depth_state(&bins, -1.0), 0);
    }
}
