//! A policy scored against the known optimum of [`PointMass`] and [`Regulator`]: the
//! evaluation starts, the optimal score from each, and the gap between the two. Shared by
//! `tests/ddpg_point_mass.rs`, `tests/ddpg_optimum.rs` and `examples/bench_ddpg_optimum.rs`.

use super::{HORIZON, PointMass, REGULATOR_HORIZON, Regulator};
use pegrl::env::runner::run_episode;
use pegrl::env::{Agent, Environment};

/// The discount the regulator's optimum is computed at: Table 2's γ, the learners'.
pub const GAMMA: f64 = 0.95;

/// Evaluation starts of [`PointMass`]: both signs, far enough out that several steps
/// saturate.
pub const POINT_MASS_STARTS: [f64; 8] = [-4.5, -3.5, -2.5, -1.5, 1.5, 2.5, 3.5, 4.5];

/// Evaluation starts of [`Regulator`]: both signs, over the whole start range.
pub const REGULATOR_STARTS: [f64; 8] = [-1.0, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1.0];

/// A task whose optimal score from each evaluation start is known.
pub trait KnownOptimum:
    Environment<Observation = Vec<f64>, Action = Vec<f64>, Info = ()> + Sized
{
    /// The task's name in tables.
    const NAME: &'static str;
    /// The training environment: starts drawn from the reset seed.
    fn training() -> Self;
    /// One environment per evaluation start, with the optimal score from there.
    fn evaluation() -> Vec<(Self, f64)>;
    /// The score of one episode from its rewards and its last observation.
    fn score(rewards: &[f64], last: &[f64]) -> f64;
}

impl KnownOptimum for PointMass {
    const NAME: &'static str = "point-mass";

    fn training() -> Self {
        PointMass::new()
    }

    /// The optimal policy is u = clip(−x, −1, 1): a step's reward depends only on the
    /// position it reaches, that position is as close to 0 as the step allows, and being
    /// closer never makes later steps worse. From x0 the optimal undiscounted return is
    /// therefore −Σ_{t=1}^{10} max(|x0| − t, 0), for any discount.
    fn evaluation() -> Vec<(Self, f64)> {
        POINT_MASS_STARTS
            .iter()
            .map(|&x0: &f64| {
                let optimal = -(1..=HORIZON).map(|t| (x0.abs() - t as f64).max(0.0)).sum::<f64>();
                (PointMass::starting_at(x0), optimal)
            })
            .collect()
    }

    /// The undiscounted return.
    fn score(rewards: &[f64], _last: &[f64]) -> f64 {
        rewards.iter().sum()
    }
}

impl KnownOptimum for Regulator {
    const NAME: &'static str = "lqr";

    fn training() -> Self {
        Regulator::new()
    }

    /// −P·x0², the optimal value of the start.
    fn evaluation() -> Vec<(Self, f64)> {
        let (p, _) = Regulator::riccati(GAMMA);
        REGULATOR_STARTS.iter().map(|&x0| (Regulator::starting_at(x0), -p * x0 * x0)).collect()
    }

    /// Σ_{t<H} γᵗ·r_t − γᴴ·P·x_H²: the discounted return plus the optimal value of the last
    /// state. A truncated episode bootstraps, so this is what a learner maximises; by
    /// Bellman's principle the Riccati policy maximises it from every start, at −P·x0².
    fn score(rewards: &[f64], last: &[f64]) -> f64 {
        let (p, _) = Regulator::riccati(GAMMA);
        let discounted = rewards.iter().rev().fold(0.0, |acc, r| r + GAMMA * acc);
        discounted - GAMMA.powi(REGULATOR_HORIZON as i32) * p * last[0] * last[0]
    }
}

/// The mean score of `agent`'s greedy policy over the evaluation starts, and the mean
/// optimum. Each evaluation episode ends through the crate's episode loop, which calls the
/// agent's `end_episode`: pass a copy of a learner whose noise must not decay.
pub fn evaluate<E: KnownOptimum, A: Agent<E>>(agent: &mut A) -> (f64, f64) {
    let cases = E::evaluation();
    let n = cases.len() as f64;
    let (mut total, mut optimal) = (0.0, 0.0);
    for (mut env, best) in cases {
        let steps = run_episode(&mut env, agent, 0, false).expect("an action in the box");
        let rewards: Vec<f64> = steps.iter().map(|s| s.reward).collect();
        total += E::score(&rewards, &steps.last().expect("an episode has a step").observation);
        optimal += best;
    }
    (total / n, optimal / n)
}

/// The reset seed of training episode `episode` (from 1) of run `seed`: one start
/// sequence per run, the same in the tests and the benchmark.
pub fn reset_seed(seed: u64, episode: u64) -> u64 {
    1_000_000 * seed + episode
}

/// By how much a mean score falls short of the mean optimum, as a fraction of it:
/// (optimal − score)/|optimal|.
pub fn gap(score: f64, optimal: f64) -> f64 {
    (optimal - score) / optimal.abs()
}
