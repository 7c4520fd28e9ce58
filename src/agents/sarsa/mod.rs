//! SARSA(λ) with eligibility traces and ε-greedy exploration (paper §2.2.2, Table 1;
//! docs/model.md §4), over a discrete state space (for peg-in-hole, the depth bins) and a
//! discrete action space (the stiffness values).
//!
//! # Algorithm
//! After the pair `(s_t, a_t)` has been taken and the reward `r_t` and next state `s_{t+1}`
//! observed, the learner picks `a_{t+1}` ε-greedily from `s_{t+1}` and then
//!
//! ```text
//! e_t(s, a) = λ·e_{t−1}(s, a) + ω   if (s, a) = (s_t, a_t)
//! e_t(s, a) = λ·e_{t−1}(s, a)       otherwise
//! δ_t       = α·(r_t + γ·Q_t(s_{t+1}, a_{t+1}) − Q_t(s_t, a_t))
//! Q_{t+1}(s, a) = Q_t(s, a) + δ_t·e_t(s, a)   for every pair
//! ```
//!
//! The chosen `a_{t+1}` is what the next [`Agent::act`] call returns, so the action updated
//! towards is the action taken (on-policy SARSA). Defaults are Table 1: α = 0.95, γ = 0.95,
//! ε = 0.05, λ = 0.95.
//!
//! # Deviations from the paper, and from the textbook
//! - **The trace form is the paper's, not Sutton & Barto's:** traces decay by λ alone, not by
//!   γλ, and α sits inside δ. With Table 1's α = 0.95 a pair revisited within an episode
//!   collects a trace above 1, so α·e > 1 and the update can overshoot
//!   (docs/measurements.md, "SARSA(λ) with Table 1's α = 0.95 is not stable"); the defaults
//!   stay Table 1's.
//! - **The trace weight ω** ([`SarsaConfig::trace_weight`]) is not given by the paper; 1
//!   makes the traces accumulating traces.
//! - **Episode ends follow Gymnasium:** on `terminated` the target is `r_t` alone; on
//!   `truncated` (the step budget ran out) it still bootstraps from `s_{t+1}`, because only
//!   the episode ended, not the task. Traces and the pending `a_{t+1}` are cleared at every
//!   episode start.
//! - **Ties:** the Q-table starts at zero; while training, greedy ties are broken uniformly
//!   at random (an all-zero table explores evenly); in evaluation they go to the lowest
//!   index, so the greedy action is a pure function of the table.
//!
//! Evaluation calls `act` with `explore = false` and never calls `learn`: nothing in the
//! learner changes.
//!
//! # The saved policy
//! The module reads top to bottom: the hyper-parameters in [`SarsaConfig`], the state–action
//! values in [`QTable`] (which is also the saved policy), then the learner [`Sarsa`]. The
//! table is saved as `policy.qtable`, a versioned JSON file (`"format": "pegrl-qtable"`)
//! whose fields are documented in `sarsa/qtable.rs`; [`QTable::save`] and [`QTable::load`]
//! write and read it.

mod qtable;

pub use qtable::{QTABLE_FORMAT, QTABLE_VERSION, QTable};

use crate::env::{Agent, Environment, Step};
use crate::error::{Error, Result};
use crate::seeding::{self, Stream};
use rand::RngExt;
use serde::{Deserialize, Serialize};

// ---------------------------------------------------------------------------------------
// Hyper-parameters (Table 1)
// ---------------------------------------------------------------------------------------

/// The hyper-parameters of SARSA(λ). Defaults are the paper's Table 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SarsaConfig {
    /// Learning rate α, in (0, 1].
    pub alpha: f64,
    /// Discount factor γ, in [0, 1].
    pub gamma: f64,
    /// Probability ε of a uniformly random action, in [0, 1].
    pub epsilon: f64,
    /// Trace decay ("degradation") factor λ, in [0, 1].
    pub lambda: f64,
    /// Positive weight ω added to the trace of the visited pair, > 0. The paper does not
    /// give its value; 1 makes the traces the textbook accumulating traces.
    pub trace_weight: f64,
}

impl Default for SarsaConfig {
    fn default() -> Self {
        SarsaConfig { alpha: 0.95, gamma: 0.95, epsilon: 0.05, lambda: 0.95, trace_weight: 1.0 }
    }
}

impl SarsaConfig {
    /// Check every field against its allowed range; `file` names the configuration file
    /// in the error.
    pub fn validate(&self, file: &str) -> Result<()> {
        // Written as "inside the range" tests, so NaN (which fails every comparison) is refused.
        let check = |field: &str, value: f64, lo_open: bool, lo: f64, hi: Option<f64>| {
            let above = if lo_open { value > lo } else { value >= lo };
            let below = hi.is_none_or(|hi| value <= hi);
            if above && below && value.is_finite() {
                Ok(())
            } else {
                let range = match hi {
                    Some(hi) => format!("{}{lo}, {hi}]", if lo_open { "(" } else { "[" }),
                    None => format!("> {lo}"),
                };
                let message = if hi.is_some() {
                    format!("must be in {range}, got {value}")
                } else {
                    format!("must be {range} and finite, got {value}")
                };
                Err(Error::config(file, format!("sarsa.{field}"), message))
            }
        };
        check("alpha", self.alpha, true, 0.0, Some(1.0))?;
        check("gamma", self.gamma, false, 0.0, Some(1.0))?;
        check("epsilon", self.epsilon, false, 0.0, Some(1.0))?;
        check("lambda", self.lambda, false, 0.0, Some(1.0))?;
        check("trace_weight", self.trace_weight, true, 0.0, None)?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// The learner
// ---------------------------------------------------------------------------------------

/// SARSA(λ) over a discrete state space (the depth bins) and a discrete action space
/// (the stiffness values), exactly as in paper §2.2.2.
#[derive(Debug, Clone)]
pub struct Sarsa {
    /// The hyper-parameters.
    pub config: SarsaConfig,
    q: QTable,
    /// Eligibility traces e(s, a), laid out like the Q values.
    traces: Vec<f64>,
    rng: seeding::Rng,
    /// `(s′, a′)` chosen inside `learn`, to be returned by the next `act` from `s′`.
    pending: Option<(usize, usize)>,
}

impl Sarsa {
    /// A learner with an all-zero table of `n_states × n_actions`, exploring with the
    /// `Exploration` stream of `seed`. Call [`SarsaConfig::validate`] first.
    pub fn new(n_states: usize, n_actions: usize, config: SarsaConfig, seed: u64) -> Result<Self> {
        Ok(Self::from_table(QTable::new(n_states, n_actions)?, config, seed))
    }

    /// A learner that starts from `table` (a labelled empty table, or a saved policy).
    pub fn from_table(table: QTable, config: SarsaConfig, seed: u64) -> Self {
        let traces = vec![0.0; table.values.len()];
        Sarsa {
            config,
            q: table,
            traces,
            rng: seeding::rng(seed, Stream::Exploration, 0),
            pending: None,
        }
    }

    /// The current Q-table.
    pub fn table(&self) -> &QTable {
        &self.q
    }

    /// Give up the learner, keep the table.
    pub fn into_table(self) -> QTable {
        self.q
    }

    /// The eligibility trace e(s, a).
    pub fn trace(&self, state: usize, action: usize) -> f64 {
        self.traces[self.q.index(state, action)]
    }

    /// The greedy action in `state` (ties → lowest index).
    pub fn greedy(&self, state: usize) -> usize {
        self.q.greedy(state)
    }

    /// With probability ε a uniformly random action, otherwise a greedy one with ties
    /// broken uniformly at random (so an all-zero table explores evenly rather than always
    /// trying action 0 first).
    pub fn epsilon_greedy(&mut self, state: usize) -> usize {
        let n = self.q.n_actions;
        // A comparison rather than `random_bool`, which panics on an ε outside [0, 1].
        if self.rng.random::<f64>() < self.config.epsilon {
            return self.rng.random_range(0..n);
        }
        let row = self.q.row(state);
        let best = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let ties = (0..n).filter(|&a| row[a] == best).collect::<Vec<_>>();
        match ties.len() {
            0 => self.q.greedy(state), // every value NaN: nothing to prefer
            1 => ties[0],
            k => ties[self.rng.random_range(0..k)],
        }
    }

    /// The paper's update for the transition `(state, action) → reward` with the
    /// bootstrap pair `next = Some((s′, a′))`, or `None` when `s′` is terminal.
    pub fn update(
        &mut self,
        state: usize,
        action: usize,
        reward: f64,
        next: Option<(usize, usize)>,
    ) {
        let SarsaConfig { alpha, gamma, lambda, trace_weight, .. } = self.config;
        let visited = self.q.index(state, action);
        for e in &mut self.traces {
            *e *= lambda;
        }
        self.traces[visited] += trace_weight;
        // Both values are read before any is written: δ uses Q_t throughout.
        let target = match next {
            Some((s2, a2)) => reward + gamma * self.q.get(s2, a2),
            None => reward,
        };
        let delta = alpha * (target - self.q.values[visited]);
        for (q, e) in self.q.values.iter_mut().zip(&self.traces) {
            *q += delta * e;
        }
    }

    /// Forget the traces and the pending a′, as at the start of an episode.
    fn clear_episode(&mut self) {
        self.traces.fill(0.0);
        self.pending = None;
    }
}

impl<E: Environment<Observation = usize, Action = usize>> Agent<E> for Sarsa {
    /// In training (`explore`), the a′ chosen by the previous `learn` if this is its s′,
    /// else a fresh ε-greedy choice. In evaluation, the greedy action (ties → lowest
    /// index), without touching the generator, the traces or the table.
    fn act(&mut self, observation: &usize, explore: bool) -> usize {
        if !explore {
            return self.q.greedy(*observation);
        }
        match self.pending.take() {
            Some((s, a)) if s == *observation => a,
            _ => self.epsilon_greedy(*observation),
        }
    }

    /// Choose a′ from s′ (unless s′ is terminal), then apply the paper's update.
    fn learn(&mut self, observation: &usize, action: &usize, step: &Step<usize, E::Info>) {
        let next = if step.terminated {
            None
        } else {
            // Truncation bootstraps from s′ too: only the episode ended, not the task.
            let s2 = step.observation;
            Some((s2, self.epsilon_greedy(s2)))
        };
        self.update(*observation, *action, step.reward, next);
        self.pending = if step.done() { None } else { next };
    }

    fn begin_episode(&mut self) {
        self.clear_episode();
    }

    fn end_episode(&mut self) {
        self.pending = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Space;

    /// An environment type only to name `Agent<E>`; its methods are never called.
    struct Dummy;

    impl Environment for Dummy {
        type Observation = usize;
        type Action = usize;
        type Info = ();
        fn observation_space(&self) -> Space {
            Space::Discrete(2)
        }
        fn action_space(&self) -> Space {
            Space::Discrete(2)
        }
        fn reset(&mut self, _seed: u64) -> usize {
            0
        }
        fn step(&mut self, _action: &usize) -> crate::env::StepResult<usize, ()> {
            unreachable!("the unit tests drive `learn` directly")
        }
    }

    fn step(observation: usize, reward: f64, terminated: bool, truncated: bool) -> Step<usize, ()> {
        Step { observation, reward, terminated, truncated, info: () }
    }

    /// Q = [[1, 2], [0.5, −1]], e = [[0.2, 0.5], [0.4, 1]], α = 0.5, γ = 0.9, λ = 0.8,
    /// ω = 1.5, ε = 0 (so a′ is the unique greedy action of s′ = 1, namely 0).
    fn example() -> Sarsa {
        let config =
            SarsaConfig { alpha: 0.5, gamma: 0.9, epsilon: 0.0, lambda: 0.8, trace_weight: 1.5 };
        let mut sarsa = Sarsa::new(2, 2, config, 1).unwrap();
        for (i, q) in [1.0, 2.0, 0.5, -1.0].into_iter().enumerate() {
            sarsa.q.set(i / 2, i % 2, q);
        }
        sarsa.traces = vec![0.2, 0.5, 0.4, 1.0];
        sarsa
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "got {got:?}, want {want:?}");
        }
    }

    #[test]
    fn one_update_matches_the_papers_equations() {
        let mut sarsa = example();
        // (s, a) = (0, 1), r = −1, s′ = 1, not terminal.
        Agent::<Dummy>::learn(&mut sarsa, &0, &1, &step(1, -1.0, false, false));
        // e: visited (0,1) → 0.8·0.5 + 1.5 (accumulating); the others → 0.8·e (λ alone, no γ).
        assert_close(&sarsa.traces, &[0.16, 1.9, 0.32, 0.8]);
        // δ = 0.5·(−1 + 0.9·Q(1,0) − Q(0,1)) = 0.5·(−1 + 0.45 − 2) = −1.275; Q += δ·e.
        assert_close(sarsa.q.values(), &[0.796, -0.4225, 0.092, -2.02]);
        // The a′ used in the target is the one the next `act` returns.
        assert_eq!(sarsa.pending, Some((1, 0)));
        assert_eq!(Agent::<Dummy>::act(&mut sarsa, &1, true), 0);
        assert_eq!(sarsa.pending, None);
    }

    #[test]
    fn terminated_does_not_bootstrap_and_truncated_does() {
        let mut sarsa = example();
        Agent::<Dummy>::learn(&mut sarsa, &0, &1, &step(1, -1.0, true, false));
        // δ = 0.5·(−1 − 2) = −1.5.
        assert_close(sarsa.q.values(), &[0.76, -0.85, 0.02, -2.2]);
        assert_eq!(sarsa.pending, None);

        let mut sarsa = example();
        Agent::<Dummy>::learn(&mut sarsa, &0, &1, &step(1, -1.0, false, true));
        assert_close(sarsa.q.values(), &[0.796, -0.4225, 0.092, -2.02]);
        // The episode is over: no a′ is carried into the next one.
        assert_eq!(sarsa.pending, None);
    }

    #[test]
    fn begin_episode_clears_traces_and_pending_action() {
        let mut sarsa = example();
        Agent::<Dummy>::learn(&mut sarsa, &0, &1, &step(1, -1.0, false, false));
        assert!(sarsa.pending.is_some());
        Agent::<Dummy>::begin_episode(&mut sarsa);
        assert!(sarsa.traces.iter().all(|&e| e == 0.0));
        assert_eq!(sarsa.pending, None);
        assert_eq!(sarsa.trace(0, 1), 0.0);
    }

    #[test]
    fn pending_action_is_only_used_from_its_state() {
        // ε = 1: every choice is random, so returning the pending a′ is the only way the
        // same action can be guaranteed.
        let config = SarsaConfig { epsilon: 1.0, ..SarsaConfig::default() };
        let mut sarsa = Sarsa::new(3, 50, config, 3).unwrap();
        sarsa.pending = Some((2, 17));
        assert_eq!(Agent::<Dummy>::act(&mut sarsa, &2, true), 17);
        sarsa.pending = Some((2, 17));
        let draws = (0..20).map(|_| Agent::<Dummy>::act(&mut sarsa, &1, true)).collect::<Vec<_>>();
        assert!(draws.iter().any(|&a| a != 17), "a′ of state 2 leaked into state 1: {draws:?}");
    }

    #[test]
    fn random_tie_breaking_is_uniform_and_greedy_ties_go_low() {
        let config = SarsaConfig { epsilon: 0.0, ..SarsaConfig::default() };
        let mut sarsa = Sarsa::new(1, 4, config, 11).unwrap();
        // Actions 1 and 3 tie for the best value; 0 and 2 must never be picked.
        for (a, q) in [-1.0, 0.5, -1.0, 0.5].into_iter().enumerate() {
            sarsa.q.set(0, a, q);
        }
        let mut counts = [0usize; 4];
        for _ in 0..4000 {
            counts[sarsa.epsilon_greedy(0)] += 1;
        }
        assert_eq!(counts[0] + counts[2], 0, "{counts:?}");
        assert!((1800..=2200).contains(&counts[1]), "{counts:?}");
        assert_eq!(sarsa.greedy(0), 1);
        assert_eq!(Agent::<Dummy>::act(&mut sarsa, &0, false), 1);
    }

    #[test]
    fn epsilon_explores_at_the_configured_rate() {
        let config = SarsaConfig { epsilon: 0.2, ..SarsaConfig::default() };
        let mut sarsa = Sarsa::new(1, 5, config, 5).unwrap();
        sarsa.q.set(0, 4, 1.0);
        let n = 20_000;
        let other = (0..n).filter(|_| sarsa.epsilon_greedy(0) != 4).count();
        // A random action is a non-greedy one with probability ε·4/5 = 0.16.
        let rate = other as f64 / n as f64;
        assert!((rate - 0.16).abs() < 0.01, "non-greedy rate {rate}");
    }

    #[test]
    fn defaults_are_table_1_and_validate_names_the_field() {
        let c = SarsaConfig::default();
        assert_eq!(
            (c.alpha, c.gamma, c.epsilon, c.lambda, c.trace_weight),
            (0.95, 0.95, 0.05, 0.95, 1.0)
        );
        c.validate("x.toml").unwrap();
        let bad = [
            (SarsaConfig { alpha: 0.0, ..c.clone() }, "sarsa.alpha"),
            (SarsaConfig { alpha: 1.5, ..c.clone() }, "sarsa.alpha"),
            (SarsaConfig { gamma: -0.1, ..c.clone() }, "sarsa.gamma"),
            (SarsaConfig { epsilon: f64::NAN, ..c.clone() }, "sarsa.epsilon"),
            (SarsaConfig { lambda: 1.01, ..c.clone() }, "sarsa.lambda"),
            (SarsaConfig { trace_weight: 0.0, ..c.clone() }, "sarsa.trace_weight"),
            (SarsaConfig { trace_weight: f64::INFINITY, ..c.clone() }, "sarsa.trace_weight"),
        ];
        for (config, name) in bad {
            match config.validate("x.toml") {
                Err(Error::Config { file, field, message }) => {
                    assert_eq!((file.as_str(), field.as_str()), ("x.toml", name));
                    assert!(message.contains("got"), "{message}");
                }
                other => panic!("{name}: expected a config error, got {other:?}"),
            }
        }
        // Edges of the closed ranges are allowed.
        SarsaConfig { alpha: 1.0, gamma: 0.0, epsilon: 1.0, lambda: 0.0, trace_weight: 1e-9 }
            .validate("x.toml")
            .unwrap();
    }

    #[test]
    fn config_reads_from_toml_and_refuses_unknown_fields() {
        let c: SarsaConfig = toml::from_str("alpha = 0.5\nlambda = 0.9").unwrap();
        assert_eq!(c, SarsaConfig { alpha: 0.5, lambda: 0.9, ..SarsaConfig::default() });
        assert!(toml::from_str::<SarsaConfig>("alpah = 0.5").is_err());
        let back: SarsaConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }
}
