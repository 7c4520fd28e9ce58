//! The action box of DDPG and its trained actor alone: the deterministic policy
//! a = box(μ(s)), its file (`actor.txt`, the module doc of [`crate::agents::ddpg`]) and its
//! use as an agent that only acts.

use crate::agents::file;
use crate::agents::nn::{Activation, Mlp, NetworkData, Workspace};
use crate::env::{Agent, Environment, Step};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The affine map between the actor's tanh output u ∈ [−1, 1] and the action box.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ActionBox {
    pub(super) low: Vec<f64>,
    pub(super) high: Vec<f64>,
    mid: Vec<f64>,
    half: Vec<f64>,
}

impl ActionBox {
    pub(super) fn new(low: &[f64], high: &[f64]) -> Result<Self> {
        let ok = !low.is_empty()
            && low.len() == high.len()
            && low.iter().zip(high).all(|(l, h)| l.is_finite() && h.is_finite() && l < h);
        if !ok {
            return Err(Error::Other(format!(
                "DDPG needs a non-empty box of finite action bounds with low < high, got \
                 low {low:?}, high {high:?}"
            )));
        }
        Ok(ActionBox {
            low: low.to_vec(),
            high: high.to_vec(),
            mid: low.iter().zip(high).map(|(l, h)| 0.5 * (l + h)).collect(),
            half: low.iter().zip(high).map(|(l, h)| 0.5 * (h - l)).collect(),
        })
    }

    pub(super) fn dim(&self) -> usize {
        self.low.len()
    }

    /// a = mid + half·u, clipped (u from tanh is inside, rounding may not be).
    pub(super) fn to_action(&self, u: &[f32], action: &mut [f64]) {
        for j in 0..self.dim() {
            let a = self.mid[j] + self.half[j] * f64::from(u[j]);
            action[j] = a.clamp(self.low[j], self.high[j]);
        }
    }

    /// u = (a − mid)/half.
    pub(super) fn to_unit(&self, j: usize, a: f64) -> f64 {
        (a - self.mid[j]) / self.half[j]
    }
}

/// Observations into a network input: the networks run in single precision.
pub(super) fn narrow(input: &mut [f32], values: &[f64]) {
    for (x, &v) in input.iter_mut().zip(values) {
        *x = v as f32;
    }
}

/// File name of the actor inside a saved DDPG folder.
pub const ACTOR_FILE: &str = "actor.txt";
/// File name of the critic inside a saved DDPG folder.
pub const CRITIC_FILE: &str = "critic.txt";
/// The `"format"` of an actor file.
pub const ACTOR_FORMAT: &str = "pegrl-ddpg-actor";
/// The `"version"` of the actor file this build writes and reads (1 was a text format).
pub const ACTOR_VERSION: u32 = 2;

/// An actor file: the envelope, the action box, the network.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActorFile {
    format: String,
    version: u32,
    action_low: Vec<f64>,
    action_high: Vec<f64>,
    network: NetworkData,
}

/// μ(s) mapped onto the box.
pub(super) fn greedy(
    net: &Mlp,
    bounds: &ActionBox,
    ws: &mut Workspace,
    observation: &[f64],
) -> Vec<f64> {
    assert_eq!(observation.len(), net.input_dim(), "observation dimension");
    narrow(ws.input_mut(1), observation);
    net.forward(ws);
    let mut action = vec![0.0; bounds.dim()];
    bounds.to_action(ws.output(), &mut action);
    action
}

/// A trained actor alone: the deterministic policy a = box(μ(s)), for evaluation.
#[derive(Debug, Clone)]
pub struct Actor {
    pub(super) net: Mlp,
    pub(super) bounds: ActionBox,
    ws: Workspace,
}

impl Actor {
    pub(super) fn from_parts(net: Mlp, bounds: ActionBox) -> Self {
        let ws = Workspace::new(&net, 1);
        Actor { net, bounds, ws }
    }

    /// The network (tanh outputs before the map onto the box).
    pub fn network(&self) -> &Mlp {
        &self.net
    }

    /// Lower action bounds.
    pub fn action_low(&self) -> &[f64] {
        &self.bounds.low
    }

    /// Upper action bounds.
    pub fn action_high(&self) -> &[f64] {
        &self.bounds.high
    }

    /// The action for `observation`.
    ///
    /// # Panics
    /// If `observation` has the wrong dimension.
    pub fn act(&mut self, observation: &[f64]) -> Vec<f64> {
        greedy(&self.net, &self.bounds, &mut self.ws, observation)
    }

    /// The actor file of the module doc.
    ///
    /// # Errors
    /// If a weight is not finite.
    pub fn to_text(&self) -> Result<String> {
        Ok(file::to_text(&ActorFile {
            format: ACTOR_FORMAT.into(),
            version: ACTOR_VERSION,
            action_low: self.bounds.low.clone(),
            action_high: self.bounds.high.clone(),
            network: self.net.to_data()?,
        }))
    }

    /// Parse the actor file format; `path` only names the file in errors.
    ///
    /// # Errors
    /// [`Error::Format`] naming the file and the field.
    pub fn from_text(text: &str, path: &Path) -> Result<Actor> {
        let f: ActorFile = file::parse(text, path, ACTOR_FORMAT, ACTOR_VERSION)?;
        let bounds = ActionBox::new(&f.action_low, &f.action_high).map_err(|_| {
            Error::format(
                path,
                "fields `action_low`, `action_high`: the action bounds must be non-empty, of \
                 equal length, with low < high componentwise",
            )
        })?;
        let net = Mlp::from_data(&f.network, path, "network")?;
        if net.output_dim() != bounds.dim() {
            return Err(Error::format(
                path,
                format!(
                    "field `network`: {} outputs for {} action bounds",
                    net.output_dim(),
                    bounds.dim()
                ),
            ));
        }
        if net.layer_spec().last().map(|l| l.1) != Some(Activation::Tanh) {
            return Err(Error::format(
                path,
                "field `network.layers`: the actor's output layer must be tanh",
            ));
        }
        Ok(Actor::from_parts(net, bounds))
    }

    /// Write the actor file atomically.
    ///
    /// # Errors
    /// If a weight is not finite or the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_text()?.as_bytes())
    }

    /// Read an actor file (e.g. `<run>/actor.txt` written by [`crate::agents::ddpg::Ddpg::save`]).
    ///
    /// # Errors
    /// If the file cannot be read or does not parse.
    pub fn load(path: &Path) -> Result<Actor> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Actor::from_text(&text, path)
    }
}

impl PartialEq for Actor {
    fn eq(&self, other: &Self) -> bool {
        self.net == other.net && self.bounds == other.bounds
    }
}

impl<E> Agent<E> for Actor
where
    E: Environment<Observation = Vec<f64>, Action = Vec<f64>>,
{
    /// Always greedy: a saved actor has no noise.
    fn act(&mut self, observation: &Vec<f64>, _explore: bool) -> Vec<f64> {
        Actor::act(self, observation)
    }

    /// A saved actor does not learn.
    fn learn(
        &mut self,
        _observation: &Vec<f64>,
        _action: &Vec<f64>,
        _step: &Step<Vec<f64>, E::Info>,
    ) {
    }
}
