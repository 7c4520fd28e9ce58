//! DDPG, deep deterministic policy gradient (paper §2.2.3, §3.5, Table 2; docs/model.md §4),
//! for any environment with continuous observations and a box of actions.
//!
//! # Algorithm
//! Actor μ(s | θμ) with tanh output u ∈ (−1, 1), mapped onto the action box as
//! a = (high + low)/2 + u·(high − low)/2; critic Q(s, u | θQ); target copies μ', Q'. After
//! every stored transition, once the memory holds [`DdpgConfig::learning_starts`]
//! transitions, [`DdpgConfig::updates_per_step`] updates run, each on a minibatch of N:
//!
//! ```text
//! y_i   = r_i + γ·(1 − terminated_i)·Q'(s'_i, μ'(s'_i))
//! L(θQ) = 1/N Σ (y_i − Q(s_i, u_i))²                          critic: one Adam step on L
//! ∇θμ J = 1/N Σ ∇u Q(s_i, u)|u=μ(s_i) · ∇θμ μ(s_i)           actor: one Adam step up J,
//!                                                             through the critic just updated
//! θ'    ← τ·θ + (1 − τ)·θ'                                   both targets
//! ```
//!
//! A step that was only *truncated* (step limit) bootstraps; a *terminated* one (success or
//! failure) does not. Exploration: `act(obs, true)` adds Gaussian noise of standard deviation
//! σ_k·(high − low) per component, σ_k = max(σ_min, σ0·decayᵏ) in episode k, and clips to the
//! box; `act(obs, false)` is the deterministic μ(s).
//!
//! # Deviations from the paper
//! - **Unstated choices are ours:** actor `obs_dim → 64 → 64 → action_dim`, critic
//!   `[s, u] → 64 → 64 → 1`, ReLU hidden layers; Adam with β = (0.9, 0.999), ε = 10⁻⁸; no
//!   L2 weight decay.
//! - **Initialisation as Lillicrap et al. 2016** ([`DdpgConfig::init`] `fan-in`): hidden
//!   weights and biases from U(±1/√fan_in), which is also PyTorch's `nn.Linear` default and so
//!   Stable-Baselines3's; the last layer of both networks, weights and biases, from
//!   U(±3·10⁻³) ([`DdpgConfig::output_init_bound`]). Until issue 27 the hidden weights were
//!   He-uniform with zero biases (`init = "he"`): on two tasks of known optimum at Table 2
//!   that left pegrl's DDPG further from the optimum than SB3's, and the critic's
//!   initialisation was the cause (`docs/learners.md`, "DDPG against a known optimum").
//! - **The action enters the critic at its input**, concatenated with the state and scaled
//!   to u ∈ [−1, 1], not at the second layer as in Lillicrap et al.
//! - **The loss** is the standard mean squared TD error with the target actor μ' and the
//!   target critic Q'; the paper's formula lost its minus sign and the target actor.
//! - **τ = 1** (Table 2) is kept: the targets are copies of the online networks after every
//!   update, no target smoothing (Lillicrap et al.: τ = 0.001). Set `target_update_rate`
//!   below 1 to smooth.
//! - **Learning starts at one batch** (50 transitions); the paper's text suggests it waited
//!   for the full memory of 300 (`learning_starts = 300` for that reading). Minibatches are
//!   drawn uniformly with replacement.
//! - **Noise:** decaying Gaussian noise with a floor (σ0 = 0.3, decay 0.95 per episode,
//!   σ_min = 0.05), clipped to the box; the paper says only "Gaussian noise added in the early
//!   training process".
//! - **The saved policy is a moving average** of the actor's weights (rate
//!   [`DdpgConfig::saved_actor_average`] = 0.01 per update, starting at the first trained
//!   actor), not the last actor; training acts with the current actor. Rate 1 saves the last.
//! - **Single precision:** the four networks and their Adam states are `f32`; the replay
//!   memory, observations, actions, TD targets and the loss stay `f64`. Adam flushes moments
//!   that fall below the normal `f32` range to 0 (they move a parameter by < 10⁻²⁹·α).
//! - **Where SB3's DDPG chooses otherwise and pegrl does not follow** (each measured against
//!   the known optima, `docs/learners.md`): SB3 acts uniformly at random for its first
//!   `learning_starts` = 100 steps, adds no exploration noise by default and uses 400 × 300
//!   networks; each of these, alone, moved pegrl further from the optimum. SB3 deploys its
//!   last actor, which is nearer the optimum than the average early in a run and further
//!   later; the average is kept for the peg task's `eval` successes. The update itself
//!   (critic step, actor step through the updated critic, then the targets; uniform
//!   sampling with replacement; truncation bootstraps) is the same in both.
//! - Optional gradient clipping by global norm (`max_grad_norm`, off by default).
//! - Observations are not scaled here: the environment's wrapper scales them to about
//!   [−1, 1], because only it knows the ranges.
//!
//! How these choices were measured (the variants tried, the update benchmark, τ on the
//! point mass) is in `docs/measurements.md`.
//!
//! # Details
//! Hidden sizes are [`DdpgConfig::actor_hidden`] / [`DdpgConfig::critic_hidden`]; all
//! initial weights and biases come from `seeding::rng(seed, Stream::NetworkInit, 0 | 1)`.
//! An update allocates nothing of its own (all buffers live in the learner); states and
//! scaled actions are rounded to `f32` where they enter a network. `cargo run --release --example
//! bench_ddpg` times one update.
//!
//! # Files
//! [`Ddpg::save`] writes `actor.txt` (the averaged actor) and `critic.txt` (the last critic)
//! into a folder. `critic.txt` is a network file (`"format": "pegrl-mlp"`); `actor.txt` is a
//! JSON file in the same envelope that adds the action box to the network:
//!
//! ```json
//! {
//!   "format": "pegrl-ddpg-actor",
//!   "version": 2,
//!   "action_low": [0.1, 0.1, 0.1],
//!   "action_high": [4.0, 4.0, 4.0],
//!   "network": { "input": 8, "layers": [ … ] }
//! }
//! ```
//!
//! The action bounds are `f64`, the network `f32`; both load bit for bit. Version 1 was a
//! text format starting `pegrl-ddpg-actor 1`; such a file is refused with a message saying
//! so. [`Actor::load`] reads `actor.txt` alone: the greedy policy, for evaluation.

// Numeric kernels index several parallel arrays with one counter; iterator chains would
// hide the matrix index arithmetic the gradient checks are written against.
#![allow(clippy::needless_range_loop)]

mod actor;

pub use actor::{ACTOR_FILE, ACTOR_FORMAT, ACTOR_VERSION, Actor, CRITIC_FILE};

use crate::agents::ddpg::actor::{ActionBox, greedy, narrow};
use crate::agents::nn::{Activation, Adam, Init, Mlp, Workspace, clip_grad_norm};
use crate::agents::noise::{GaussianNoise, NoiseSchedule};
use crate::agents::replay::{Minibatch, ReplayMemory};
use crate::env::{Agent, Environment, Space, Step};
use crate::error::{Error, Result, require, require_above, require_count, require_within};
use crate::io::create_dir_all;
use crate::seeding::{self, Stream};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// DDPG hyper-parameters; `Default` is the paper's Table 2 plus our choices for what it
/// leaves open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Adam step size of the actor (Table 2: 0.005).
    pub actor_lr: f64,
    /// Adam step size of the critic (Table 2: 0.005).
    pub critic_lr: f64,
    /// τ of the target update θ' ← τθ + (1 − τ)θ' (Table 2: 1, i.e. copy every update).
    pub target_update_rate: f64,
    /// Transitions per minibatch (Table 2: 50).
    pub batch_size: usize,
    /// Replay memory capacity (Table 2: 300).
    pub memory_size: usize,
    /// Reward discount γ (Table 2: 0.95).
    pub gamma: f64,
    /// Hidden layer widths of the actor (ours: 64, 64).
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the critic (ours: 64, 64).
    pub critic_hidden: Vec<usize>,
    /// Exploration noise σ0 in the first episode, as a fraction of the action range (0.3).
    pub noise_sigma0: f64,
    /// Per-episode decay factor of σ (0.95).
    pub noise_decay: f64,
    /// Floor of σ (0.05): a little exploration stays, so an actor whose tanh saturated at
    /// a bound can still find its way back.
    pub noise_sigma_min: f64,
    /// Updates start once the memory holds this many transitions (50, one batch).
    pub learning_starts: usize,
    /// Updates per stored transition (1).
    pub updates_per_step: usize,
    /// Clip each network's gradient to this global norm; 0 disables clipping (0).
    pub max_grad_norm: f64,
    /// How the layers of both networks are drawn: `fan-in`, weights and biases from
    /// U(±1/√fan_in) (Lillicrap et al. 2016; PyTorch's `nn.Linear` default, so SB3's), or
    /// `he`, He-uniform weights and zero biases, pegrl's until issue 27 (`fan-in`).
    pub init: Init,
    /// The last layer of the actor and of the critic starts with weights (and, under
    /// `init = "fan-in"`, biases) drawn from U(±this) (Lillicrap et al. 2016: 3·10⁻³), so the
    /// first policy sits near the middle of the box with its tanh far from saturation, and
    /// the first Q values near 0; 0 draws it as `init` draws the other layers (0.003).
    pub output_init_bound: f64,
    /// Rate r of the exponential moving average of the actor's weights: θ̄ is θμ after the
    /// first update and θ̄ ← r·θμ + (1 − r)·θ̄ after every later one. The average is the
    /// policy saved as `actor.txt` and run by `eval`; training acts with the current actor.
    /// 1 saves the last actor as it is (0.01).
    pub saved_actor_average: f64,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig {
            actor_lr: 0.005,
            critic_lr: 0.005,
            target_update_rate: 1.0,
            batch_size: 50,
            memory_size: 300,
            gamma: 0.95,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            noise_sigma0: 0.3,
            noise_decay: 0.95,
            noise_sigma_min: 0.05,
            learning_starts: 50,
            updates_per_step: 1,
            max_grad_norm: 0.0,
            init: Init::FanIn,
            output_init_bound: 0.003,
            saved_actor_average: 0.01,
        }
    }
}

/// Widest hidden layer and deepest network a config may ask for.
const MAX_HIDDEN_WIDTH: usize = 4096;
const MAX_HIDDEN_LAYERS: usize = 8;

impl DdpgConfig {
    /// Check every field; errors name `ddpg.<field>` in `file` and the allowed range.
    ///
    /// # Errors
    /// [`Error::Config`] for the first field out of range.
    pub fn validate(&self, file: &str) -> Result<()> {
        require_above(file, "ddpg.actor_lr", self.actor_lr, 0.0, 1.0)?;
        require_above(file, "ddpg.critic_lr", self.critic_lr, 0.0, 1.0)?;
        require_above(file, "ddpg.target_update_rate", self.target_update_rate, 0.0, 1.0)?;
        require_count(file, "ddpg.memory_size", self.memory_size, 1, 10_000_000)?;
        let max_batch = self.memory_size.min(100_000);
        require_count(file, "ddpg.batch_size", self.batch_size, 1, max_batch)?;
        require_within(file, "ddpg.gamma", self.gamma, 0.0, 1.0)?;
        for (field, hidden) in
            [("ddpg.actor_hidden", &self.actor_hidden), ("ddpg.critic_hidden", &self.critic_hidden)]
        {
            require(
                file,
                field,
                hidden.len() <= MAX_HIDDEN_LAYERS,
                format!("must list 0 to {MAX_HIDDEN_LAYERS} layer widths, got {}", hidden.len()),
            )?;
            for &w in hidden {
                require_count(file, field, w, 1, MAX_HIDDEN_WIDTH)?;
            }
        }
        require_within(file, "ddpg.noise_sigma0", self.noise_sigma0, 0.0, 10.0)?;
        require_within(file, "ddpg.noise_decay", self.noise_decay, 0.0, 1.0)?;
        require_within(file, "ddpg.noise_sigma_min", self.noise_sigma_min, 0.0, 10.0)?;
        // The noise decays from sigma0 to sigma_min: the refusal names both, and blames the
        // one the file changed (sigma0 = -0.0 made it "sigma_min must be in [0, -0]").
        // Adding 0.0 prints -0 as 0.
        let (sigma0, sigma_min) = (self.noise_sigma0 + 0.0, self.noise_sigma_min + 0.0);
        if sigma_min > sigma0 {
            let defaults = DdpgConfig::default();
            return Err(if sigma_min == defaults.noise_sigma_min {
                Error::config(
                    file,
                    "ddpg.noise_sigma0",
                    format!(
                        "must be at least ddpg.noise_sigma_min = {sigma_min}, the floor the \
                         noise decays to from it, got {sigma0} (lower noise_sigma_min with it)"
                    ),
                )
            } else {
                Error::config(
                    file,
                    "ddpg.noise_sigma_min",
                    format!(
                        "must be at most ddpg.noise_sigma0 = {sigma0}, the noise it decays \
                         from, got {sigma_min}"
                    ),
                )
            });
        }
        require_count(file, "ddpg.learning_starts", self.learning_starts, 1, self.memory_size)?;
        require_count(file, "ddpg.updates_per_step", self.updates_per_step, 1, 1000)?;
        require_within(file, "ddpg.max_grad_norm", self.max_grad_norm, 0.0, 1e12)?;
        require_within(file, "ddpg.output_init_bound", self.output_init_bound, 0.0, 1.0)?;
        require_above(file, "ddpg.saved_actor_average", self.saved_actor_average, 0.0, 1.0)?;
        Ok(())
    }

    fn noise_schedule(&self) -> NoiseSchedule {
        NoiseSchedule {
            sigma0: self.noise_sigma0,
            decay: self.noise_decay,
            sigma_min: self.noise_sigma_min,
        }
    }
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// L(θQ) before the critic step.
    pub critic_loss: f64,
    /// Mean Q(s, μ(s)) over the minibatch before the actor step (what the actor ascends).
    pub mean_q: f64,
}

/// The actor network's layers for a config.
fn actor_spec(hidden: &[usize], action_dim: usize) -> Vec<(usize, Activation)> {
    let mut spec: Vec<_> = hidden.iter().map(|&w| (w, Activation::Relu)).collect();
    spec.push((action_dim, Activation::Tanh));
    spec
}

/// The critic network's layers for a config.
fn critic_spec(hidden: &[usize]) -> Vec<(usize, Activation)> {
    let mut spec: Vec<_> = hidden.iter().map(|&w| (w, Activation::Relu)).collect();
    spec.push((1, Activation::Identity));
    spec
}

/// Q(s_i, μ(s_i)) for the first `n` rows of `states`: `actor` runs in `ws_actor`, then
/// `critic` in `ws_critic` on `[s_i, μ(s_i)]`, whose output then holds the values. The TD
/// target (the target networks on s') and the actor step (the online ones on s) both need it.
fn forward_q_of_policy(
    actor: &Mlp,
    critic: &Mlp,
    ws_actor: &mut Workspace,
    ws_critic: &mut Workspace,
    states: &[f64],
    n: usize,
) {
    let (od, ad) = (actor.input_dim(), actor.output_dim());
    narrow(ws_actor.input_mut(n), states);
    actor.forward(ws_actor);
    fill_critic_input(ws_critic.input_mut(n), states, ws_actor.output(), od, ad);
    critic.forward(ws_critic);
}

/// Rows `[s_i, u_i]` of a critic input.
fn fill_critic_input(
    input: &mut [f32],
    states: &[f64],
    units: &[f32],
    obs_dim: usize,
    action_dim: usize,
) {
    let width = obs_dim + action_dim;
    for ((row, s), u) in input
        .chunks_exact_mut(width)
        .zip(states.chunks_exact(obs_dim))
        .zip(units.chunks_exact(action_dim))
    {
        narrow(&mut row[..obs_dim], s);
        row[obs_dim..].copy_from_slice(u);
    }
}

/// Everything an update writes, allocated once: the workspaces of the four networks, the
/// scaled actions, the TD targets and both gradients.
#[derive(Debug, Clone)]
struct Buffers {
    rows: usize,
    ws_actor: Workspace,
    ws_critic: Workspace,
    ws_actor_target: Workspace,
    ws_critic_target: Workspace,
    /// The minibatch actions scaled to u ∈ [−1, 1].
    units: Vec<f32>,
    /// TD targets y_i.
    targets: Vec<f64>,
    actor_grads: Vec<f32>,
    critic_grads: Vec<f32>,
}

impl Buffers {
    fn new(rows: usize, actor: &Mlp, critic: &Mlp) -> Self {
        let action_dim = actor.output_dim();
        Buffers {
            rows,
            ws_actor: Workspace::new(actor, rows),
            ws_critic: Workspace::new(critic, rows),
            ws_actor_target: Workspace::new(actor, rows),
            ws_critic_target: Workspace::new(critic, rows),
            units: vec![0.0; rows * action_dim],
            targets: vec![0.0; rows],
            actor_grads: vec![0.0; actor.num_params()],
            critic_grads: vec![0.0; critic.num_params()],
        }
    }

    /// Steps 1–2: y_i = r_i + γ·(1 − terminated_i)·Q'(s'_i, μ'(s'_i)), then
    /// ∇θQ L(θQ), L = 1/N Σ (Q(s_i, a_i) − y_i)², into `critic_grads`; returns L(θQ).
    fn critic_gradient(
        &mut self,
        critic: &Mlp,
        actor_target: &Mlp,
        critic_target: &Mlp,
        bounds: &ActionBox,
        gamma: f64,
        batch: &Minibatch,
    ) -> f64 {
        let (n, od, ad) = (self.rows, actor_target.input_dim(), bounds.dim());
        forward_q_of_policy(
            actor_target,
            critic_target,
            &mut self.ws_actor_target,
            &mut self.ws_critic_target,
            &batch.next_observations,
            n,
        );
        let next_q = self.ws_critic_target.output();
        for i in 0..n {
            let next_q = f64::from(next_q[i]);
            let bootstrap = if batch.terminated[i] { 0.0 } else { gamma * next_q };
            self.targets[i] = batch.rewards[i] + bootstrap;
        }
        let actions = &batch.actions;
        for (k, (u, &a)) in self.units.iter_mut().zip(actions).enumerate() {
            *u = bounds.to_unit(k % ad, a) as f32;
        }

        let states = &batch.observations;
        fill_critic_input(self.ws_critic.input_mut(n), states, &self.units, od, ad);
        critic.forward(&mut self.ws_critic);
        let (q, grad) = self.ws_critic.output_and_grad_mut();
        let scale = 1.0 / n as f64;
        let mut loss = 0.0;
        for i in 0..n {
            let td = f64::from(q[i]) - self.targets[i];
            loss += td * td;
            grad[i] = (2.0 * td * scale) as f32;
        }
        critic.backward(&mut self.ws_critic, Some(&mut self.critic_grads), false);
        loss * scale
    }

    /// Step 3: the gradient of J = −1/N Σ Q(s_i, μ(s_i)) with respect to θμ into
    /// `actor_grads` (descending J ascends the policy gradient); returns the mean Q.
    fn actor_gradient(
        &mut self,
        actor: &Mlp,
        critic: &Mlp,
        bounds: &ActionBox,
        batch: &Minibatch,
    ) -> f64 {
        let (n, od, ad) = (self.rows, actor.input_dim(), bounds.dim());
        let states = &batch.observations;
        forward_q_of_policy(actor, critic, &mut self.ws_actor, &mut self.ws_critic, states, n);
        let scale = 1.0 / n as f64;
        let mean_q = self.ws_critic.output().iter().map(|&q| f64::from(q)).sum::<f64>() * scale;
        self.ws_critic.output_grad_mut().fill(-scale as f32);
        critic.backward(&mut self.ws_critic, None, true);
        // ∂J/∂u_i is the action part of the critic's input gradient: the critic sees u itself,
        // so there is no chain factor for the box map.
        let input_grad = self.ws_critic.input_grad();
        let out_grad = self.ws_actor.output_grad_mut();
        for (g, row) in out_grad.chunks_exact_mut(ad).zip(input_grad.chunks_exact(od + ad)) {
            g.copy_from_slice(&row[od..]);
        }
        actor.backward(&mut self.ws_actor, Some(&mut self.actor_grads), false);
        mean_q
    }
}

/// A DDPG learner: actor, critic, their targets, Adam states, replay memory and noise.
#[derive(Debug, Clone)]
pub struct Ddpg {
    config: DdpgConfig,
    obs_dim: usize,
    bounds: ActionBox,
    actor: Mlp,
    critic: Mlp,
    actor_target: Mlp,
    critic_target: Mlp,
    actor_adam: Adam,
    critic_adam: Adam,
    memory: ReplayMemory,
    noise: GaussianNoise,
    batch: Minibatch,
    buffers: Buffers,
    ws_act: Workspace,
    updates: u64,
    /// The moving average of the actor's weights: the saved policy.
    actor_average: Mlp,
}

impl Ddpg {
    /// A fresh learner for observations of `obs_dim` components and actions in
    /// `[action_low, action_high]`, every random stream derived from `seed`.
    ///
    /// # Errors
    /// If the config is invalid (reported as `<ddpg config>`, validate it with its file name
    /// first) or the bounds are not a finite non-empty box.
    pub fn new(
        obs_dim: usize,
        action_low: &[f64],
        action_high: &[f64],
        config: &DdpgConfig,
        seed: u64,
    ) -> Result<Self> {
        config.validate("<ddpg config>")?;
        if obs_dim == 0 {
            return Err(Error::Other("DDPG needs at least one observation component".into()));
        }
        let bounds = ActionBox::new(action_low, action_high)?;
        let action_dim = bounds.dim();
        let output_bound = Some(config.output_init_bound).filter(|&b| b > 0.0);
        let actor = Mlp::initialised(
            obs_dim,
            &actor_spec(&config.actor_hidden, action_dim),
            config.init,
            output_bound,
            &mut seeding::rng(seed, Stream::NetworkInit, 0),
        );
        let critic = Mlp::initialised(
            obs_dim + action_dim,
            &critic_spec(&config.critic_hidden),
            config.init,
            output_bound,
            &mut seeding::rng(seed, Stream::NetworkInit, 1),
        );
        let n = config.batch_size;
        Ok(Ddpg {
            obs_dim,
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor_adam: Adam::new(actor.num_params(), config.actor_lr),
            critic_adam: Adam::new(critic.num_params(), config.critic_lr),
            memory: ReplayMemory::new(
                config.memory_size,
                obs_dim,
                action_dim,
                seeding::rng(seed, Stream::Replay, 0),
            ),
            noise: GaussianNoise::new(action_low, action_high, config.noise_schedule(), seed),
            batch: Minibatch::new(n, obs_dim, action_dim),
            buffers: Buffers::new(n, &actor, &critic),
            ws_act: Workspace::new(&actor, 1),
            updates: 0,
            actor_average: actor.clone(),
            actor,
            critic,
            bounds,
            config: config.clone(),
        })
    }

    /// A learner sized from `env`'s spaces.
    ///
    /// # Errors
    /// If either space is not a box, or as [`Ddpg::new`].
    pub fn for_env<E: Environment>(env: &E, config: &DdpgConfig, seed: u64) -> Result<Self> {
        let obs_dim = match env.observation_space() {
            Space::Box { low, .. } => low.len(),
            other => {
                return Err(Error::Other(format!(
                    "DDPG needs a box observation space, got {other:?}"
                )));
            }
        };
        match env.action_space() {
            Space::Box { low, high } => Ddpg::new(obs_dim, &low, &high, config, seed),
            other => Err(Error::Other(format!("DDPG needs a box action space, got {other:?}"))),
        }
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &DdpgConfig {
        &self.config
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action dimension.
    pub fn action_dim(&self) -> usize {
        self.bounds.dim()
    }

    /// The actor network μ (tanh outputs in [−1, 1], before the map onto the box).
    pub fn actor_network(&self) -> &Mlp {
        &self.actor
    }

    /// The critic network Q (inputs: state, then the action scaled to [−1, 1]).
    pub fn critic_network(&self) -> &Mlp {
        &self.critic
    }

    /// The target actor μ'.
    pub fn target_actor_network(&self) -> &Mlp {
        &self.actor_target
    }

    /// The target critic Q'.
    pub fn target_critic_network(&self) -> &Mlp {
        &self.critic_target
    }

    /// The exploration noise (its σ and episode counter).
    #[cfg(test)]
    fn noise(&self) -> &GaussianNoise {
        &self.noise
    }

    /// Number of updates run so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The moving average of the actor's weights ([`DdpgConfig::saved_actor_average`]).
    pub fn average_actor_network(&self) -> &Mlp {
        &self.actor_average
    }

    /// The policy to deploy as a stand-alone [`Actor`]: the greedy policy of the averaged
    /// actor weights, what [`Ddpg::save`] writes and `eval` runs.
    pub fn actor(&self) -> Actor {
        Actor::from_parts(self.actor_average.clone(), self.bounds.clone())
    }

    /// μ(s) mapped onto the box, with exploration noise when `explore`; the networks are not
    /// touched.
    ///
    /// # Panics
    /// If `observation` has the wrong dimension.
    pub fn policy(&mut self, observation: &[f64], explore: bool) -> Vec<f64> {
        let mut action = greedy(&self.actor, &self.bounds, &mut self.ws_act, observation);
        if explore {
            self.noise.perturb(&mut action);
        }
        action
    }

    /// Store a transition in the replay memory (no update).
    ///
    /// # Panics
    /// If a vector has the wrong dimension.
    pub fn remember(
        &mut self,
        observation: &[f64],
        action: &[f64],
        reward: f64,
        next_observation: &[f64],
        terminated: bool,
    ) {
        self.memory.push(observation, action, reward, next_observation, terminated);
    }

    /// One DDPG update on a minibatch sampled from the memory: critic step, actor step,
    /// target update (steps 1–4 of the module doc).
    ///
    /// # Panics
    /// If the memory is empty.
    pub fn update(&mut self) -> UpdateStats {
        self.memory.sample(&mut self.batch);
        let critic_loss = self.critic_gradient();
        let grads = &mut self.buffers.critic_grads;
        if self.config.max_grad_norm > 0.0 {
            clip_grad_norm(grads, self.config.max_grad_norm);
        }
        self.critic_adam.step(self.critic.params_mut(), grads);
        let mean_q = self.actor_gradient();
        let grads = &mut self.buffers.actor_grads;
        if self.config.max_grad_norm > 0.0 {
            clip_grad_norm(grads, self.config.max_grad_norm);
        }
        self.actor_adam.step(self.actor.params_mut(), grads);
        let tau = self.config.target_update_rate;
        self.actor_target.soft_update(&self.actor, tau);
        self.critic_target.soft_update(&self.critic, tau);
        if self.updates == 0 {
            // The average starts at the first trained actor, not at the random one, so a
            // short run does not save mostly the untrained policy.
            self.actor_average.copy_from(&self.actor);
        } else {
            self.actor_average.soft_update(&self.actor, self.config.saved_actor_average);
        }
        self.updates += 1;
        UpdateStats { critic_loss, mean_q }
    }

    /// Targets and ∇θQ L(θQ) on the current minibatch into the buffers; returns L(θQ).
    fn critic_gradient(&mut self) -> f64 {
        self.buffers.critic_gradient(
            &self.critic,
            &self.actor_target,
            &self.critic_target,
            &self.bounds,
            self.config.gamma,
            &self.batch,
        )
    }

    /// ∇θμ J on the current minibatch into the buffers; returns the mean Q(s, μ(s)).
    fn actor_gradient(&mut self) -> f64 {
        self.buffers.actor_gradient(&self.actor, &self.critic, &self.bounds, &self.batch)
    }

    /// Write `actor.txt` (with the action box) and `critic.txt` into `dir`, creating it.
    ///
    /// # Errors
    /// If a network has non-finite weights or a file cannot be written.
    pub fn save(&self, dir: &Path) -> Result<()> {
        create_dir_all(dir)?;
        self.actor().save(&dir.join(ACTOR_FILE))?;
        self.critic.save(&dir.join(CRITIC_FILE))
    }

    /// A learner whose actor and critic (and their targets) are read from a folder written by
    /// [`Ddpg::save`]; memory, Adam moments and noise start fresh (warm start, not resume).
    /// The actor is the saved (averaged) one and the critic the last one, so the first
    /// updates re-fit the critic to it.
    ///
    /// # Errors
    /// If a file does not parse, or the networks do not fit each other or `config`'s hidden
    /// sizes.
    pub fn load(dir: &Path, config: &DdpgConfig, seed: u64) -> Result<Self> {
        let actor_path = dir.join(ACTOR_FILE);
        let critic_path = dir.join(CRITIC_FILE);
        let actor = Actor::load(&actor_path)?;
        let critic = Mlp::load(&critic_path)?;
        let obs_dim = actor.net.input_dim();
        let mut ddpg = Ddpg::new(obs_dim, &actor.bounds.low, &actor.bounds.high, config, seed)?;
        if !actor.net.same_shape(&ddpg.actor) {
            return Err(Error::format(
                &actor_path,
                format!(
                    "actor layers {:?} do not match ddpg.actor_hidden {:?}",
                    actor.net.layer_spec(),
                    config.actor_hidden
                ),
            ));
        }
        if !critic.same_shape(&ddpg.critic) {
            return Err(Error::format(
                &critic_path,
                format!(
                    "critic with {} inputs and layers {:?} does not match the actor ({} \
                     observations, {} actions) and ddpg.critic_hidden {:?}",
                    critic.input_dim(),
                    critic.layer_spec(),
                    obs_dim,
                    ddpg.action_dim(),
                    config.critic_hidden
                ),
            ));
        }
        ddpg.actor_target.copy_from(&actor.net);
        ddpg.actor_average.copy_from(&actor.net);
        ddpg.actor = actor.net;
        ddpg.critic_target.copy_from(&critic);
        ddpg.critic = critic;
        Ok(ddpg)
    }
}

impl<E> Agent<E> for Ddpg
where
    E: Environment<Observation = Vec<f64>, Action = Vec<f64>>,
{
    fn act(&mut self, observation: &Vec<f64>, explore: bool) -> Vec<f64> {
        self.policy(observation, explore)
    }

    fn learn(&mut self, observation: &Vec<f64>, action: &Vec<f64>, step: &Step<Vec<f64>, E::Info>) {
        self.remember(observation, action, step.reward, &step.observation, step.terminated);
        if self.memory.len() >= self.config.learning_starts {
            for _ in 0..self.config.updates_per_step {
                self.update();
            }
        }
    }

    fn end_episode(&mut self) {
        self.noise.end_episode();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    /// x' = x + a (per component), reward −|x'|₁, truncated after 5 steps: tiny and fast.
    struct Drift {
        x: Vec<f64>,
        t: usize,
    }

    impl Environment for Drift {
        type Observation = Vec<f64>;
        type Action = Vec<f64>;
        type Info = ();
        fn observation_space(&self) -> Space {
            Space::Box { low: vec![-1.0; 3], high: vec![1.0; 3] }
        }
        fn action_space(&self) -> Space {
            Space::Box { low: vec![-0.5, -1.0], high: vec![0.5, 2.0] }
        }
        fn reset(&mut self, seed: u64) -> Vec<f64> {
            let mut rng = seeding::rng(seed, Stream::InitialPose, 0);
            self.x = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
            self.t = 0;
            self.x.clone()
        }
        fn step(&mut self, a: &Vec<f64>) -> crate::env::StepResult<Vec<f64>, ()> {
            self.x[0] += a[0];
            self.x[1] += 0.3 * a[1];
            self.t += 1;
            let reward = -self.x.iter().map(|v| v.abs()).sum::<f64>();
            Ok(Step {
                observation: self.x.clone(),
                reward,
                terminated: self.x[0].abs() > 3.0,
                truncated: self.t >= 5,
                info: (),
            })
        }
    }

    fn small_config() -> DdpgConfig {
        DdpgConfig {
            actor_hidden: vec![6, 5],
            critic_hidden: vec![7, 4],
            batch_size: 7,
            memory_size: 40,
            learning_starts: 7,
            ..DdpgConfig::default()
        }
    }

    fn train(agent: &mut Ddpg, episodes: u64) {
        let mut env = Drift { x: vec![], t: 0 };
        for e in 0..episodes {
            let mut obs = env.reset(e);
            Agent::<Drift>::begin_episode(agent);
            loop {
                let action = Agent::<Drift>::act(agent, &obs, true);
                let step = env.step(&action).unwrap();
                Agent::<Drift>::learn(agent, &obs, &action, &step);
                obs = step.observation.clone();
                if step.done() {
                    break;
                }
            }
            Agent::<Drift>::end_episode(agent);
        }
    }

    fn snapshot(agent: &Ddpg) -> Vec<Vec<f32>> {
        [
            agent.actor_network(),
            agent.critic_network(),
            agent.target_actor_network(),
            agent.target_critic_network(),
        ]
        .iter()
        .map(|n| n.params().to_vec())
        .collect()
    }

    fn rel_err(a: f64, b: f64) -> f64 {
        (a - b).abs() / (a.abs() + b.abs()).max(1e-7)
    }

    fn widen(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&x| f64::from(x)).collect()
    }

    /// Q(s_i, u_i) for rows of states and scaled actions, evaluated in double precision with
    /// the critic parameters `params` (see [`Mlp::reference_forward`]).
    fn q_values(
        critic: &Mlp,
        params: &[f64],
        states: &[f64],
        units: &[f64],
        od: usize,
    ) -> Vec<f64> {
        let ad = critic.input_dim() - od;
        let input: Vec<f64> = states
            .chunks_exact(od)
            .zip(units.chunks_exact(ad))
            .flat_map(|(s, u)| s.iter().chain(u).copied())
            .collect();
        critic.reference_forward(params, &input)
    }

    /// The actor's tanh outputs u = μ(s) for rows of states, in double precision.
    fn mu(actor: &Mlp, params: &[f64], states: &[f64]) -> Vec<f64> {
        actor.reference_forward(params, states)
    }

    /// L(θQ) on the agent's current minibatch, computed from scratch in double precision with
    /// the critic parameters `critic` (the agent's other networks as they are).
    fn critic_loss(agent: &Ddpg, critic: &[f64]) -> f64 {
        let (b, od, ad) = (&agent.batch, agent.obs_dim, agent.action_dim());
        let (actor_target, critic_target) = (&agent.actor_target, &agent.critic_target);
        let next_u = mu(actor_target, &widen(actor_target.params()), &b.next_observations);
        let next_q = q_values(
            critic_target,
            &widen(critic_target.params()),
            &b.next_observations,
            &next_u,
            od,
        );
        // The scaled actions as the networks see them, rounded to single precision.
        let units: Vec<f64> = b
            .actions
            .iter()
            .enumerate()
            .map(|(k, &a)| f64::from(agent.bounds.to_unit(k % ad, a) as f32))
            .collect();
        let q = q_values(&agent.critic, critic, &b.observations, &units, od);
        let gamma = agent.config.gamma;
        (0..b.size)
            .map(|i| {
                let y = b.rewards[i] + if b.terminated[i] { 0.0 } else { gamma * next_q[i] };
                (q[i] - y).powi(2)
            })
            .sum::<f64>()
            / b.size as f64
    }

    /// J = −mean Q(s, μ(s)) for rows of states, computed from scratch in double precision with
    /// the actor parameters `actor`.
    fn actor_objective(agent: &Ddpg, actor: &[f64], states: &[f64]) -> f64 {
        let u = mu(&agent.actor, actor, states);
        let q = q_values(&agent.critic, &widen(agent.critic.params()), states, &u, agent.obs_dim);
        -q.iter().sum::<f64>() / q.len() as f64
    }

    /// The worst relative error of `analytic` against central differences of `f` at `x`.
    fn worst_error(x: &[f64], analytic: &[f64], h: f64, f: impl Fn(&[f64]) -> f64) -> f64 {
        let mut x = x.to_vec();
        let mut worst: f64 = 0.0;
        for p in 0..x.len() {
            let saved = x[p];
            x[p] = saved + h;
            let up = f(&x);
            x[p] = saved - h;
            let down = f(&x);
            x[p] = saved;
            worst = worst.max(rel_err((up - down) / (2.0 * h), analytic[p]));
        }
        worst
    }

    /// The networks run in single precision; the differences are taken on a double-precision
    /// evaluation of the same parameters, so that the steps h are not lost to rounding.
    #[test]
    fn actor_and_critic_gradients_match_central_differences() {
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 11).unwrap();
        train(&mut agent, 6); // fills the memory and moves the weights off their init
        agent.memory.sample(&mut agent.batch);
        let h = 1e-6;
        // Single against double precision on values of order one.
        let close = |a: f64, b: f64| (a - b).abs() < 1e-5 * b.abs().max(1.0);

        // Critic parameters, loss L(θQ) (the targets use the separate target networks).
        let critic = widen(agent.critic.params());
        let loss = agent.critic_gradient();
        assert!(close(loss, critic_loss(&agent, &critic)), "{loss}");
        let analytic = widen(&agent.buffers.critic_grads);
        let worst = worst_error(&critic, &analytic, h, |p| critic_loss(&agent, p));
        eprintln!("critic parameter gradient relative error {worst:.2e}");
        assert!(worst < 1e-4, "critic parameter gradient error {worst}");

        // Actor parameters, J(θμ) = −mean Q(s, μ(s)) through the critic.
        let actor = widen(agent.actor.params());
        let mean_q = agent.actor_gradient();
        let states = agent.batch.observations.clone();
        assert!(close(-mean_q, actor_objective(&agent, &actor, &states)), "{mean_q}");
        let analytic = widen(&agent.buffers.actor_grads);
        let worst = worst_error(&actor, &analytic, h, |p| actor_objective(&agent, p, &states));
        eprintln!("actor parameter gradient relative error {worst:.2e}");
        assert!(worst < 1e-4, "actor parameter gradient error {worst}");

        // Input gradients: dJ/ds = ∂J/∂s (the critic's state input) + ∂J/∂u·∂μ/∂s (through the
        // actor), both from backward passes, against differences in s.
        agent.actor_gradient();
        let (od, ad) = (3, 2);
        let critic_ds: Vec<f32> = agent
            .buffers
            .ws_critic
            .input_grad()
            .chunks_exact(od + ad)
            .flat_map(|row| row[..od].to_vec())
            .collect();
        agent.actor.backward(&mut agent.buffers.ws_actor, None, true);
        let actor_ds = agent.buffers.ws_actor.input_grad();
        let analytic: Vec<f64> =
            critic_ds.iter().zip(actor_ds).map(|(&c, &a)| f64::from(c) + f64::from(a)).collect();
        let worst = worst_error(&states, &analytic, h, |s| actor_objective(&agent, &actor, s));
        eprintln!("state input gradient relative error {worst:.2e}");
        assert!(worst < 1e-4, "state input gradient error {worst}");
    }

    #[test]
    fn same_seed_same_weights_other_seed_other_weights() {
        let run = |seed| {
            let mut agent =
                Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), seed).unwrap();
            train(&mut agent, 12);
            assert!(agent.updates() > 0);
            snapshot(&agent)
        };
        let a = run(5);
        assert_eq!(a, run(5));
        assert_ne!(a, run(6));
    }

    #[test]
    fn acting_and_evaluating_never_change_the_networks() {
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 3).unwrap();
        train(&mut agent, 10);
        let before = snapshot(&agent);
        let updates = agent.updates();
        let mut env = Drift { x: vec![], t: 0 };
        let obs = env.reset(99);
        let greedy = Agent::<Drift>::act(&mut agent, &obs, false);
        for _ in 0..20 {
            assert_eq!(Agent::<Drift>::act(&mut agent, &obs, false), greedy);
            let noisy = Agent::<Drift>::act(&mut agent, &obs, true);
            assert!(noisy[0].abs() <= 0.5 && (-1.0..=2.0).contains(&noisy[1]));
        }
        // An evaluation episode: greedy acting, no learn.
        let mut obs = env.reset(100);
        loop {
            let step = env.step(&Agent::<Drift>::act(&mut agent, &obs, false)).unwrap();
            obs = step.observation.clone();
            if step.done() {
                break;
            }
        }
        assert_eq!(snapshot(&agent), before);
        assert_eq!(agent.updates(), updates);
    }

    #[test]
    fn exploration_noise_is_used_and_decays() {
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 3).unwrap();
        let obs = vec![0.1, 0.2, 0.3];
        let greedy = agent.policy(&obs, false);
        let noisy = agent.policy(&obs, true);
        assert_ne!(noisy, greedy);
        let c = small_config();
        assert_eq!(agent.noise().sigma(), c.noise_sigma0);
        Agent::<Drift>::end_episode(&mut agent);
        let expected = (c.noise_sigma0 * c.noise_decay).max(c.noise_sigma_min);
        assert!(expected < c.noise_sigma0);
        assert!((agent.noise().sigma() - expected).abs() < 1e-12);
    }

    #[test]
    fn terminal_transitions_do_not_bootstrap() {
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 4).unwrap();
        agent.remember(&[0.0; 3], &[0.0, 0.5], -1.5, &[0.2; 3], true);
        agent.memory.sample(&mut agent.batch);
        agent.critic_gradient();
        assert!(agent.buffers.targets.iter().all(|&y| y == -1.5));
        // The stored action maps to u = (a − mid)/half: 0 → 0, 0.5 → 0.
        assert_eq!(&agent.buffers.units[..2], &[0.0, 0.0]);

        let mut fresh = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 4).unwrap();
        fresh.remember(&[0.0; 3], &[0.0, 0.5], -1.5, &[0.2; 3], false);
        fresh.memory.sample(&mut fresh.batch);
        fresh.critic_gradient();
        let (actor, critic) = (fresh.target_actor_network(), fresh.target_critic_network());
        let next_u = mu(actor, &widen(actor.params()), &[0.2; 3]);
        let next_q = q_values(critic, &widen(critic.params()), &[0.2; 3], &next_u, 3)[0];
        assert!((fresh.buffers.targets[0] - (-1.5 + 0.95 * next_q)).abs() < 1e-6);
    }

    #[test]
    fn save_load_round_trips_exactly() {
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 8).unwrap();
        train(&mut agent, 8);
        let dir = tempfile::tempdir().unwrap();
        agent.save(dir.path()).unwrap();
        let mut loaded = Ddpg::load(dir.path(), &small_config(), 8).unwrap();
        // The saved actor is the averaged one; a warm start continues from it.
        assert_eq!(loaded.actor_network(), agent.average_actor_network());
        assert_eq!(loaded.critic_network(), agent.critic_network());
        assert_eq!(loaded.target_actor_network(), agent.average_actor_network());
        assert_eq!(loaded.average_actor_network(), agent.average_actor_network());
        let mut actor = Actor::load(&dir.path().join(ACTOR_FILE)).unwrap();
        assert_eq!(actor, agent.actor());
        assert_eq!(actor.action_low(), &[-0.5, -1.0]);
        let obs = vec![0.3, -0.2, 0.9];
        assert_eq!(actor.act(&obs), loaded.policy(&obs, false));
        // A config with other hidden sizes refuses the files, naming the file.
        let other = DdpgConfig { actor_hidden: vec![6], ..small_config() };
        let err = Ddpg::load(dir.path(), &other, 8).unwrap_err().to_string();
        assert!(err.contains("actor.txt") && err.contains("actor_hidden"), "{err}");
    }

    #[test]
    fn the_saved_actor_is_the_moving_average_of_the_trained_one() {
        let rate = 0.25;
        let config = DdpgConfig { saved_actor_average: rate, ..small_config() };
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &config, 8).unwrap();
        let widen = |net: &Mlp| net.params().iter().map(|&p| f64::from(p)).collect::<Vec<_>>();
        for _ in 0..config.batch_size {
            agent.remember(&[0.1, 0.2, 0.3], &[0.0, 1.0], -1.0, &[0.2, 0.3, 0.4], false);
        }
        // The average starts at the first trained actor, never at the random one.
        agent.update();
        assert_eq!(agent.average_actor_network(), agent.actor_network());
        let mut expected = widen(agent.actor_network());
        for _ in 0..20 {
            agent.update();
            for (e, p) in expected.iter_mut().zip(widen(agent.actor_network())) {
                *e = rate * p + (1.0 - rate) * *e;
            }
        }
        let saved = widen(&agent.actor().net);
        assert_ne!(saved, widen(agent.actor_network()), "the average lags the trained actor");
        for (s, e) in saved.iter().zip(&expected) {
            assert!((s - e).abs() < 1e-5 * (1.0 + e.abs()), "{s} vs {e}");
        }
        // Rate 1 saves the last actor as it is.
        let config = DdpgConfig { saved_actor_average: 1.0, ..small_config() };
        let mut agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &config, 8).unwrap();
        for _ in 0..config.batch_size {
            agent.remember(&[0.1, 0.2, 0.3], &[0.0, 1.0], -1.0, &[0.2, 0.3, 0.4], false);
        }
        agent.update();
        assert_eq!(&agent.actor().net, agent.actor_network());
    }

    #[test]
    fn actor_file_errors_name_the_file_and_the_field() {
        let agent = Ddpg::new(3, &[-0.5, -1.0], &[0.5, 2.0], &small_config(), 8).unwrap();
        let text = agent.actor().to_text().unwrap();
        let p = Path::new("actor.txt");
        assert_eq!(Actor::from_text(&text, p).unwrap(), agent.actor());
        let good: serde_json::Value = serde_json::from_str(&text).unwrap();
        let edited = |edit: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            edit(&mut v);
            let err = Actor::from_text(&v.to_string(), p).unwrap_err().to_string();
            assert!(err.starts_with("actor.txt: "), "{err}");
            err
        };
        let bounds = "fields `action_low`, `action_high`";
        assert!(edited(&|v| v["action_high"] = serde_json::json!([0.5])).contains(bounds));
        assert!(edited(&|v| v["action_high"][0] = serde_json::json!(-0.6)).contains(bounds));
        let m = edited(&|v| v["network"]["layers"][2]["activation"] = "relu".into());
        assert!(m.contains("field `network.layers`: the actor's output layer must be tanh"), "{m}");
        let m = edited(&|v| {
            v["network"]["layers"][0]["weights"][1].as_array_mut().unwrap().pop();
        });
        assert!(m.contains("field `network.layers[0].weights[1]`: 2 numbers for 3 inputs"), "{m}");
        let m = edited(&|v| v["network"]["layers"][0]["bias"][0] = serde_json::json!(1e39));
        assert!(m.contains("number out of range"), "{m}");
        let m = edited(&|v| v["version"] = 1.into());
        assert!(m.contains("field `version`: pegrl-ddpg-actor version 1"), "{m}");
        let m = edited(&|v| v["format"] = "pegrl-mlp".into());
        assert!(m.contains("field `format`: \"pegrl-mlp\" is not pegrl-ddpg-actor"), "{m}");
        let m = edited(&|v| v["network"]["layers"][0]["outputz"] = 3.into());
        assert!(m.contains("unknown field `outputz`"), "{m}");
        let old = "pegrl-ddpg-actor 1\naction_low -5e-1 -1e0\n";
        let m = Actor::from_text(old, p).unwrap_err().to_string();
        assert!(m.contains("old `pegrl-ddpg-actor` text format"), "{m}");
        let m = Actor::from_text("", p).unwrap_err().to_string();
        assert!(m.starts_with("actor.txt: the file is empty, not a pegrl-ddpg-actor file"), "{m}");
    }

    #[test]
    fn validate_names_the_field_and_range() {
        assert!(DdpgConfig::default().validate("c.toml").is_ok());
        let cases = [
            (DdpgConfig { actor_lr: 0.0, ..DdpgConfig::default() }, "ddpg.actor_lr"),
            (DdpgConfig { critic_lr: f64::NAN, ..DdpgConfig::default() }, "ddpg.critic_lr"),
            (
                DdpgConfig { target_update_rate: 1.5, ..DdpgConfig::default() },
                "ddpg.target_update_rate",
            ),
            (DdpgConfig { batch_size: 301, ..DdpgConfig::default() }, "ddpg.batch_size"),
            (DdpgConfig { memory_size: 0, ..DdpgConfig::default() }, "ddpg.memory_size"),
            (DdpgConfig { gamma: -0.1, ..DdpgConfig::default() }, "ddpg.gamma"),
            (
                DdpgConfig { actor_hidden: vec![64, 0], ..DdpgConfig::default() },
                "ddpg.actor_hidden",
            ),
            (
                DdpgConfig { critic_hidden: vec![1; 9], ..DdpgConfig::default() },
                "ddpg.critic_hidden",
            ),
            (DdpgConfig { noise_decay: 1.1, ..DdpgConfig::default() }, "ddpg.noise_decay"),
            (DdpgConfig { noise_sigma_min: 0.5, ..DdpgConfig::default() }, "ddpg.noise_sigma_min"),
            (DdpgConfig { noise_sigma0: -0.0, ..DdpgConfig::default() }, "ddpg.noise_sigma0"),
            (DdpgConfig { learning_starts: 0, ..DdpgConfig::default() }, "ddpg.learning_starts"),
            (DdpgConfig { updates_per_step: 0, ..DdpgConfig::default() }, "ddpg.updates_per_step"),
            (DdpgConfig { max_grad_norm: -1.0, ..DdpgConfig::default() }, "ddpg.max_grad_norm"),
            (
                DdpgConfig { output_init_bound: 2.0, ..DdpgConfig::default() },
                "ddpg.output_init_bound",
            ),
            (
                DdpgConfig { saved_actor_average: 0.0, ..DdpgConfig::default() },
                "ddpg.saved_actor_average",
            ),
        ];
        for (config, field) in cases {
            match config.validate("c.toml") {
                Err(Error::Config { file, field: f, message }) => {
                    assert_eq!((file.as_str(), f.as_str()), ("c.toml", field));
                    let says = ["must be in", "must list", "must be at most", "must be at least"];
                    assert!(says.iter().any(|s| message.contains(s)), "{message}");
                }
                other => panic!("{field}: expected a config error, got {other:?}"),
            }
        }
    }

    #[test]
    fn config_toml_round_trip_and_defaults() {
        let config = DdpgConfig::default();
        assert_eq!(
            (
                config.actor_lr,
                config.critic_lr,
                config.target_update_rate,
                config.batch_size,
                config.memory_size,
                config.gamma
            ),
            (0.005, 0.005, 1.0, 50, 300, 0.95)
        );
        let text = toml::to_string(&config).unwrap();
        assert_eq!(toml::from_str::<DdpgConfig>(&text).unwrap(), config);
        let partial: DdpgConfig = toml::from_str("batch_size = 10").unwrap();
        assert_eq!(partial.batch_size, 10);
        assert_eq!(partial.memory_size, 300);
        assert!(toml::from_str::<DdpgConfig>("batch = 10").is_err());
        assert_eq!(config.init, Init::FanIn);
        assert_eq!(toml::from_str::<DdpgConfig>("init = \"he\"").unwrap().init, Init::He);
        let err = toml::from_str::<DdpgConfig>("init = \"xavier\"").unwrap_err().to_string();
        assert!(err.contains("`fan-in`") && err.contains("`he`"), "{err}");
    }

    #[test]
    fn for_env_reads_the_spaces_and_rejects_bad_bounds() {
        let env = Drift { x: vec![], t: 0 };
        let agent = Ddpg::for_env(&env, &small_config(), 1).unwrap();
        assert_eq!((agent.obs_dim(), agent.action_dim()), (3, 2));
        assert!(Ddpg::new(3, &[1.0], &[1.0], &small_config(), 1).is_err());
        assert!(Ddpg::new(3, &[0.0], &[f64::INFINITY], &small_config(), 1).is_err());
        assert!(Ddpg::new(0, &[0.0], &[1.0], &small_config(), 1).is_err());
    }
}
