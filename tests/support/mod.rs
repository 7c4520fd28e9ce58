//! The toy environments of the integration tests, shared so that `env_checker` checks the
//! very environments the learner tests train on.
//!
//! Each test binary compiles this module and uses only part of it.
#![allow(dead_code, reason = "each test binary uses only part of the support module")]

pub mod optimum;

use pegrl::env::{ActionError, AsElement, Environment, Space, Step, StepResult};
use pegrl::seeding::{self, Stream};
use rand::RngExt;

/// Number of states of [`Chain`].
pub const N_STATES: usize = 6;
/// The terminal state of [`Chain`].
pub const GOAL: usize = N_STATES - 1;
/// Step budget of [`Chain`].
pub const MAX_STEPS: usize = 100;

/// A 6-state chain: states 0 … 5; action 1 moves right, action 0 moves left (state 0 stays
/// put). Every step costs −1; reaching state 5 terminates the episode, and a budget of 100
/// steps truncates it. The optimal policy is "right" everywhere, reaching the goal from
/// state 0 in 5 steps.
///
/// Episodes start in a random non-terminal state drawn from the reset seed, so that every
/// state is learned from, not only those on the way from state 0; `fixed_start` replaces
/// the draw (greedy rollouts from a chosen state). The info of a step is the action taken.
pub struct Chain {
    position: usize,
    steps: usize,
    fixed_start: Option<usize>,
}

impl Chain {
    /// Starts drawn from the reset seed.
    pub fn new() -> Self {
        Chain { position: 0, steps: 0, fixed_start: None }
    }

    /// Every episode starts in `state`.
    pub fn starting_at(state: usize) -> Self {
        Chain { position: state, steps: 0, fixed_start: Some(state) }
    }
}

impl Environment for Chain {
    type Observation = usize;
    type Action = usize;
    type Info = usize;

    fn observation_space(&self) -> Space {
        Space::Discrete(N_STATES)
    }

    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }

    fn reset(&mut self, seed: u64) -> usize {
        self.position = match self.fixed_start {
            Some(s) => s,
            None => seeding::rng(seed, Stream::InitialPose, 0).random_range(0..GOAL),
        };
        self.steps = 0;
        self.position
    }

    fn step(&mut self, action: &usize) -> StepResult<usize, usize> {
        if !self.action_space().contains(&action.to_element()) {
            return Err(ActionError::new(action, self.action_space()));
        }
        self.position =
            if *action == 1 { self.position + 1 } else { self.position.saturating_sub(1) };
        self.steps += 1;
        let terminated = self.position == GOAL;
        Ok(Step {
            observation: self.position,
            reward: -1.0,
            terminated,
            truncated: !terminated && self.steps >= MAX_STEPS,
            info: *action,
        })
    }
}

/// Steps per episode of [`PointMass`].
pub const HORIZON: usize = 10;
/// Training starts of [`PointMass`] are uniform in ±START_RANGE; observations are
/// x / START_RANGE.
pub const START_RANGE: f64 = 5.0;

/// A 1-D point mass x_{t+1} = x_t + u_t, u ∈ [−1, 1], reward −|x_{t+1}|, 10 steps per
/// episode (the limit truncates, so it bootstraps).
pub struct PointMass {
    x: f64,
    t: usize,
    /// Start of the next episode instead of a random draw (evaluation).
    fixed_start: Option<f64>,
}

impl PointMass {
    /// Starts drawn from the reset seed.
    pub fn new() -> Self {
        PointMass { x: 0.0, t: 0, fixed_start: None }
    }

    /// Every episode starts at `x0`.
    pub fn starting_at(x0: f64) -> Self {
        PointMass { x: x0, t: 0, fixed_start: Some(x0) }
    }

    fn observation(&self) -> Vec<f64> {
        vec![self.x / START_RANGE]
    }
}

impl Environment for PointMass {
    type Observation = Vec<f64>;
    type Action = Vec<f64>;
    type Info = ();

    /// From a start within ±START_RANGE, HORIZON steps of at most 1 reach at most
    /// START_RANGE + HORIZON.
    fn observation_space(&self) -> Space {
        let bound = (START_RANGE + HORIZON as f64) / START_RANGE;
        Space::uniform_box(1, -bound, bound)
    }

    fn action_space(&self) -> Space {
        Space::uniform_box(1, -1.0, 1.0)
    }

    fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.x = match self.fixed_start {
            Some(x) => x,
            None => {
                seeding::rng(seed, Stream::InitialPose, 0).random_range(-START_RANGE..START_RANGE)
            }
        };
        self.t = 0;
        self.observation()
    }

    fn step(&mut self, action: &Vec<f64>) -> StepResult<Vec<f64>, ()> {
        if !self.action_space().contains(&action.to_element()) {
            return Err(ActionError::new(action, self.action_space()));
        }
        self.x += action[0];
        self.t += 1;
        Ok(Step {
            observation: self.observation(),
            reward: -self.x.abs(),
            terminated: false,
            truncated: self.t >= HORIZON,
            info: (),
        })
    }
}

/// Steps per episode of [`Regulator`] (the limit truncates, so it bootstraps).
pub const REGULATOR_HORIZON: usize = 10;
/// Weight R of the force in the stage cost x² + R·u² of [`Regulator`].
pub const REGULATOR_R: f64 = 0.5;

/// A discrete-time linear-quadratic regulator: x_{t+1} = x_t + u_t, u ∈ [−1, 1], reward
/// −(x_t² + 0.5·u_t²) of the state before the step, 10 steps per episode, starts uniform in
/// [−1, 1]; the observation is x.
///
/// Its optimum is known in closed form ([`Regulator::riccati`]): u = −K·x with K < 1, so
/// from every start in [−1, 1] the optimal force stays inside the box (it only shrinks
/// along the optimal path), the bound never binds, and the unconstrained Riccati policy is
/// the optimal policy of the bounded task, whose feasible set is a subset. Unlike
/// [`PointMass`], whose optimum pushes at the bound, the optimum is inside the box.
pub struct Regulator {
    x: f64,
    t: usize,
    /// Start of the next episode instead of a random draw (evaluation).
    fixed_start: Option<f64>,
}

impl Regulator {
    /// Starts drawn from the reset seed.
    pub fn new() -> Self {
        Regulator { x: 0.0, t: 0, fixed_start: None }
    }

    /// Every episode starts at `x0`.
    pub fn starting_at(x0: f64) -> Self {
        Regulator { x: x0, t: 0, fixed_start: Some(x0) }
    }

    /// (P, K) of the discounted scalar Riccati equation at discount γ,
    /// K = γP/(R + γP), P = 1 + R·K² + γ(1 − K)²·P, iterated from P = 1 to its fixed
    /// point: the optimal value of x is −P·x² and the optimal force −K·x.
    pub fn riccati(gamma: f64) -> (f64, f64) {
        let mut p: f64 = 1.0;
        loop {
            let k = gamma * p / (REGULATOR_R + gamma * p);
            let next = 1.0 + REGULATOR_R * k * k + gamma * (1.0 - k) * (1.0 - k) * p;
            if (next - p).abs() <= 1e-15 * p {
                return (next, k);
            }
            p = next;
        }
    }
}

impl Environment for Regulator {
    type Observation = Vec<f64>;
    type Action = Vec<f64>;
    type Info = ();

    /// From a start within ±1, REGULATOR_HORIZON steps of at most 1 reach at most
    /// 1 + REGULATOR_HORIZON.
    fn observation_space(&self) -> Space {
        Space::uniform_box(1, -1.0 - REGULATOR_HORIZON as f64, 1.0 + REGULATOR_HORIZON as f64)
    }

    fn action_space(&self) -> Space {
        Space::uniform_box(1, -1.0, 1.0)
    }

    fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.x = match self.fixed_start {
            Some(x) => x,
            None => seeding::rng(seed, Stream::InitialPose, 0).random_range(-1.0..1.0),
        };
        self.t = 0;
        vec![self.x]
    }

    fn step(&mut self, action: &Vec<f64>) -> StepResult<Vec<f64>, ()> {
        if !self.action_space().contains(&action.to_element()) {
            return Err(ActionError::new(action, self.action_space()));
        }
        let u = action[0];
        let reward = -(self.x * self.x + REGULATOR_R * u * u);
        self.x += u;
        self.t += 1;
        Ok(Step {
            observation: vec![self.x],
            reward,
            terminated: false,
            truncated: self.t >= REGULATOR_HORIZON,
            info: (),
        })
    }
}
