//! The episode loop every agent shares (Stable-Baselines3's "one place, once"): reset with
//! the episode's seed, act, step, learn, until the environment says the episode is over.

use crate::env::{ActionError, Agent, Environment, Step};

/// The steps of one episode, in order.
pub type Episode<E> = Vec<Step<<E as Environment>::Observation, <E as Environment>::Info>>;

/// Run one episode of `agent` in `env` from the start drawn with `seed`. With `train`
/// the agent explores and learns from every transition; without, it acts greedily and
/// learns nothing (evaluation of a saved policy).
///
/// # Errors
/// The agent chose an action outside the environment's action space (a NaN action among
/// them: a diverged learner, or a network whose activations overflowed), or the step's
/// reward is not finite: the episode stops there, before the agent learns from that
/// transition and without `end_episode`, so nothing non-finite is learned or recorded.
/// The error names the adjustment step (from 1).
pub fn run_episode<E, A>(
    env: &mut E,
    agent: &mut A,
    seed: u64,
    train: bool,
) -> Result<Episode<E>, EpisodeError>
where
    E: Environment,
    A: Agent<E> + ?Sized,
{
    let mut observation = env.reset(seed);
    agent.begin_episode();
    let mut steps = Vec::new();
    loop {
        let action = agent.act(&observation, train);
        let at = steps.len() + 1;
        let step = env
            .step(&action)
            .map_err(|e| EpisodeError { step: at, fault: EpisodeFault::Action(e) })?;
        if !step.reward.is_finite() {
            return Err(EpisodeError { step: at, fault: EpisodeFault::Reward(step.reward) });
        }
        if train {
            agent.learn(&observation, &action, &step);
        }
        let done = step.done();
        observation = step.observation.clone();
        steps.push(step);
        if done {
            break;
        }
    }
    agent.end_episode();
    Ok(steps)
}

/// Why an episode stopped before its end ([`run_episode`]), at which adjustment step.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeError {
    /// The adjustment step, from 1.
    pub step: usize,
    /// What went wrong there.
    pub fault: EpisodeFault,
}

/// What stopped an episode.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodeFault {
    /// The agent's action is outside the action space (NaN included).
    Action(ActionError),
    /// The environment's reward is NaN or infinite.
    Reward(f64),
}

impl std::fmt::Display for EpisodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.fault {
            EpisodeFault::Action(e) => write!(f, "adjustment step {}: {e}", self.step),
            EpisodeFault::Reward(r) => {
                write!(f, "adjustment step {}: the reward is {r}, not a finite number", self.step)
            }
        }
    }
}

impl std::error::Error for EpisodeError {}

impl From<EpisodeError> for crate::error::Error {
    fn from(e: EpisodeError) -> Self {
        crate::error::Error::Other(e.to_string())
    }
}

/// An agent that always takes the same action: the constant-admittance baseline.
#[derive(Debug, Clone)]
pub struct ConstantAgent<A>(pub A);

impl<E: Environment> Agent<E> for ConstantAgent<E::Action> {
    fn act(&mut self, _observation: &E::Observation, _explore: bool) -> E::Action {
        self.0.clone()
    }

    fn learn(
        &mut self,
        _observation: &E::Observation,
        _action: &E::Action,
        _step: &Step<E::Observation, E::Info>,
    ) {
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Space, StepResult};

    /// Rewards 1 per step, and NaN at step `nan_at`; ends after 5 steps.
    struct Counting {
        t: usize,
        nan_at: usize,
    }

    impl Environment for Counting {
        type Observation = usize;
        type Action = usize;
        type Info = ();
        fn observation_space(&self) -> Space {
            Space::Discrete(6)
        }
        fn action_space(&self) -> Space {
            Space::Discrete(1)
        }
        fn reset(&mut self, _seed: u64) -> usize {
            self.t = 0;
            0
        }
        fn step(&mut self, &action: &usize) -> StepResult<usize, ()> {
            if action != 0 {
                return Err(ActionError::new(&action, self.action_space()));
            }
            self.t += 1;
            let reward = if self.t == self.nan_at { f64::NAN } else { 1.0 };
            Ok(Step {
                observation: self.t,
                reward,
                terminated: self.t == 5,
                truncated: false,
                info: (),
            })
        }
    }

    /// Counts what it learned from.
    struct Learner(usize, usize);

    impl Agent<Counting> for Learner {
        fn act(&mut self, _: &usize, _: bool) -> usize {
            self.1
        }
        fn learn(&mut self, _: &usize, _: &usize, _: &Step<usize, ()>) {
            self.0 += 1;
        }
    }

    #[test]
    fn a_non_finite_reward_or_a_rejected_action_stops_the_episode_at_its_step() {
        let mut env = Counting { t: 0, nan_at: 3 };
        let mut agent = Learner(0, 0);
        let e = run_episode(&mut env, &mut agent, 0, true).unwrap_err();
        assert_eq!(e.step, 3);
        assert!(matches!(e.fault, EpisodeFault::Reward(r) if r.is_nan()));
        assert_eq!(agent.0, 2, "nothing learned from the NaN transition");
        assert!(e.to_string().contains("adjustment step 3: the reward is NaN"), "{e}");
        let mut agent = Learner(0, 7);
        let e = run_episode(&mut env, &mut agent, 0, true).unwrap_err();
        assert_eq!(e.step, 1);
        assert!(matches!(e.fault, EpisodeFault::Action(_)), "{e}");
        env.nan_at = 0;
        let mut agent = Learner(0, 0);
        assert_eq!(run_episode(&mut env, &mut agent, 0, true).unwrap().len(), 5);
    }
}
