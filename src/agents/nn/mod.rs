//! Multilayer perceptrons with hand-written backpropagation and Adam, for DDPG's actor and
//! critic (paper §2.2.3).
//!
//! A network [`Mlp`] is a stack of dense layers, each followed by an [`Activation`]. Its
//! parameters live in one flat vector (layer by layer: the weights as an `inputs × outputs`
//! row-major matrix, i.e. the transpose of the usual `W`, then the biases), so Adam, the
//! soft target update and gradient clipping are single loops over a slice, and a gradient
//! vector has the same layout as `Mlp::params`.
//!
//! Minibatches are row-major `batch × features` matrices: one sample per row. All buffers
//! of a forward/backward pass live in a `Workspace` allocated once per network and batch
//! size, so an update allocates nothing of its own (`matrixmultiply` allocates its packing
//! buffers per product). The large matrix products go through nalgebra's `gemm` on strided
//! views of these buffers, which runs them in `matrixmultiply`; products with a side of 5 or
//! less (the output layers) run in a plain loop here. The backpropagation around them is
//! written out here, against the gradient checks below. Runs are reproducible on one
//! machine; across machines whose CPUs have different vector features (AVX-512, AVX2 + FMA,
//! neither) the last bits may differ.
//!
//! # Precision
//!
//! Parameters, activations, gradients and the Adam moments are `f32`, as in the mainstream
//! deep-learning frameworks; callers convert at the boundary (`Workspace::input_mut` takes
//! `f32`, observations and actions elsewhere stay `f64`), and scalars that are summed over a
//! batch or a parameter vector (losses, mean Q, gradient norms, Adam's bias corrections) are
//! formed in `f64`. The reason is speed: a vector holds twice as many `f32` lanes
//! (`cargo run --release --example bench_ddpg` times one update; the measurements, and the
//! history of the hand-written SIMD kernel this module once had, are in
//! `docs/measurements.md`). The gradient checks difference a double-precision evaluation of the same
//! parameters (`Mlp::reference_forward`, a plain-loop evaluation in test builds) and agree to
//! about 1e-5.
//!
//! # File format
//!
//! `Mlp::save` writes, and `Mlp::load` reads, a JSON file (`"format": "pegrl-mlp"`,
//! `"version": 3`, in the envelope every policy file shares: `agents/file.rs`) holding a
//! `NetworkData` under `"network"`:
//!
//! ```json
//! {
//!   "format": "pegrl-mlp",
//!   "version": 3,
//!   "network": {
//!     "input": 8,
//!     "layers": [
//!       { "outputs": 64, "activation": "relu", "weights": [[…8 numbers…], …64 rows…],
//!         "bias": […64 numbers…] },
//!       …
//!     ]
//!   }
//! }
//! ```
//!
//! Row o of a layer's `weights` holds the weights from every input into output o.
//! Activations are `relu`, `tanh` or `identity`. Numbers are `f32` in their shortest
//! round-trip form, so a network survives save → load bit for bit; one beyond the `f32`
//! range is refused naming the layer, row and column. Versions 1 and 2 were a
//! line-oriented text format starting `pegrl-mlp 1` / `pegrl-mlp 2`; such a file is
//! refused with a message saying so.

// Numeric kernels index several parallel arrays with one counter; iterator chains would
// hide the matrix index arithmetic the gradient checks are written against.
#![allow(clippy::needless_range_loop)]

use crate::agents::file;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use product::Strided;

mod adam;
mod product;

pub(crate) use adam::{Adam, clip_grad_norm};
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The nonlinearity after a dense layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, z).
    Relu,
    /// tanh(z), in (−1, 1): the actor's output squashing.
    Tanh,
    /// z unchanged: the critic's output.
    Identity,
}

impl Activation {
    /// Apply the activation to a layer's pre-activations, in place.
    fn apply_in_place(self, z: &mut [f32]) {
        match self {
            // The same select as the derivative below, so that −0 and NaN map as it gates.
            Activation::Relu => {
                for v in z {
                    *v = if *v > 0.0 { *v } else { 0.0 };
                }
            }
            Activation::Tanh => {
                for v in z {
                    *v = v.tanh();
                }
            }
            Activation::Identity => {}
        }
    }

    /// Multiply the upstream gradient `grad` by the activation's derivative, which for all
    /// three activations is a function of the layer's output `y` (so no pre-activation has to
    /// be kept).
    fn backprop_in_place(self, y: &[f32], grad: &mut [f32]) {
        match self {
            Activation::Relu => {
                // An unconditional select, not a branch: the sign pattern is random, and
                // a mispredicted branch per element costs more than the whole product.
                for (g, &y) in grad.iter_mut().zip(y) {
                    *g = if y > 0.0 { *g } else { 0.0 };
                }
            }
            Activation::Tanh => {
                for (g, &y) in grad.iter_mut().zip(y) {
                    *g *= 1.0 - y * y;
                }
            }
            Activation::Identity => {}
        }
    }
}

/// How a network's weights and biases are first drawn
/// ([`crate::agents::ddpg::DdpgConfig::init`] chooses it for DDPG).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// Weights and biases from U(±1/√fan_in), every layer: Lillicrap et al. 2016's hidden
    /// layers, and PyTorch's `nn.Linear` default (so Stable-Baselines3's).
    FanIn,
    /// Weights He-uniform, U(±√(6/fan_in)), before a ReLU and Xavier-uniform,
    /// U(±√(6/(fan_in + fan_out))), before tanh or identity; biases zero.
    He,
}

/// Shape and position of one dense layer inside the flat parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layer {
    inputs: usize,
    outputs: usize,
    activation: Activation,
    /// Start of the `inputs × outputs` weight matrix (row i: weights out of input i).
    weights: usize,
    /// Start of the `outputs` biases.
    bias: usize,
}

/// A multilayer perceptron: dense layers with activations, parameters in one flat vector.
///
/// Outside the crate it is an opaque value (`Clone`, `PartialEq`, `Debug`): the type of the
/// networks a DDPG learner or a saved actor holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    input_dim: usize,
    layers: Vec<Layer>,
    params: Vec<f32>,
}

impl Mlp {
    /// A network with `input_dim` inputs and one dense layer per `(outputs, activation)`,
    /// all parameters zero.
    ///
    /// # Panics
    /// If `layers` is empty or any dimension is zero (sizes are validated in the configs).
    pub fn zeros(input_dim: usize, layers: &[(usize, Activation)]) -> Self {
        assert!(input_dim > 0 && !layers.is_empty(), "an Mlp needs inputs and at least a layer");
        let mut shapes = Vec::with_capacity(layers.len());
        let mut inputs = input_dim;
        let mut offset = 0;
        for &(outputs, activation) in layers {
            assert!(outputs > 0, "an Mlp layer needs at least one output");
            let weights = offset;
            let bias = weights + inputs * outputs;
            offset = bias + outputs;
            shapes.push(Layer { inputs, outputs, activation, weights, bias });
            inputs = outputs;
        }
        Mlp { input_dim, layers: shapes, params: vec![0.0; offset] }
    }

    /// A network initialised from `rng` by [`Init::He`] (see there); biases zero.
    ///
    /// # Panics
    /// As [`Mlp::zeros`].
    #[cfg(test)]
    pub(crate) fn new<R: rand::Rng + ?Sized>(
        input_dim: usize,
        layers: &[(usize, Activation)],
        rng: &mut R,
    ) -> Self {
        Mlp::initialised(input_dim, layers, Init::He, None, rng)
    }

    /// A network whose hidden layers are drawn by `init`, and whose last layer too unless
    /// `output_bound` is given: then its weights come from U(±`output_bound`) (DDPG's small
    /// final layer, Lillicrap et al. 2016: 3·10⁻³), and its biases from the same interval
    /// under [`Init::FanIn`] (as Lillicrap et al. draw them) or 0 under [`Init::He`]. Layer
    /// by layer, the weights are drawn first, then (under [`Init::FanIn`]) the biases, each
    /// in `f64` and rounded to `f32`; the generator is used the same whatever the bound.
    ///
    /// # Panics
    /// As [`Mlp::zeros`], or if `output_bound` is not positive and finite.
    pub(crate) fn initialised<R: rand::Rng + ?Sized>(
        input_dim: usize,
        layers: &[(usize, Activation)],
        init: Init,
        output_bound: Option<f64>,
        rng: &mut R,
    ) -> Self {
        if let Some(b) = output_bound {
            assert!(b.is_finite() && b > 0.0, "output bound must be positive, got {b}");
        }
        let mut net = Mlp::zeros(input_dim, layers);
        let last = net.layers.len() - 1;
        for (l, layer) in net.layers.clone().into_iter().enumerate() {
            let (fan_in, fan_out) = (layer.inputs as f64, layer.outputs as f64);
            let bound = match (init, layer.activation, output_bound) {
                (_, _, Some(b)) if l == last => b,
                (Init::FanIn, _, _) => 1.0 / fan_in.sqrt(),
                (Init::He, Activation::Relu, _) => (6.0 / fan_in).sqrt(),
                (Init::He, Activation::Tanh | Activation::Identity, _) => {
                    (6.0 / (fan_in + fan_out)).sqrt()
                }
            };
            let drawn = match init {
                Init::FanIn => layer.weights..layer.bias + layer.outputs,
                Init::He => layer.weights..layer.bias,
            };
            // Drawn in f64 and rounded, so the generator is used as by an f64 network.
            for w in &mut net.params[drawn] {
                *w = rng.random_range(-bound..bound) as f32;
            }
        }
        net
    }

    /// Number of inputs.
    pub(crate) fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Number of outputs of the last layer.
    pub(crate) fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// `(outputs, activation)` of every layer, as given to [`Mlp::new`].
    pub(crate) fn layer_spec(&self) -> Vec<(usize, Activation)> {
        self.layers.iter().map(|l| (l.outputs, l.activation)).collect()
    }

    /// Widest layer input or output: the size of the scratch rows of a [`Workspace`].
    fn max_width(&self) -> usize {
        self.layers.iter().map(|l| l.inputs.max(l.outputs)).max().unwrap_or(0)
    }

    /// All parameters (see the module doc for the layout).
    #[cfg(test)]
    pub(crate) fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, for an optimiser step.
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Number of parameters.
    pub(crate) fn num_params(&self) -> usize {
        self.params.len()
    }

    /// The network's function evaluated in double precision with plain loops, for parameters
    /// `params` laid out like [`Mlp::params`] and a row-major input batch: the reference the
    /// gradient checks difference, so that their steps are not lost to single-precision
    /// rounding.
    #[cfg(test)]
    pub(crate) fn reference_forward(&self, params: &[f64], input: &[f64]) -> Vec<f64> {
        assert_eq!(params.len(), self.params.len());
        let batch = input.len() / self.input_dim;
        let mut x = input.to_vec();
        for l in &self.layers {
            let mut y = vec![0.0; batch * l.outputs];
            for b in 0..batch {
                for o in 0..l.outputs {
                    let mut z = params[l.bias + o];
                    for i in 0..l.inputs {
                        z += x[b * l.inputs + i] * params[l.weights + i * l.outputs + o];
                    }
                    y[b * l.outputs + o] = match l.activation {
                        Activation::Relu => z.max(0.0),
                        Activation::Tanh => z.tanh(),
                        Activation::Identity => z,
                    };
                }
            }
            x = y;
        }
        x
    }

    /// The weight from input `input` into output `output` of layer `layer` (from 0).
    #[cfg(test)]
    pub(crate) fn weight(&self, layer: usize, output: usize, input: usize) -> f32 {
        let l = &self.layers[layer];
        self.params[l.weights + input * l.outputs + output]
    }

    /// The bias of output `output` of layer `layer` (from 0).
    #[cfg(test)]
    pub(crate) fn bias(&self, layer: usize, output: usize) -> f32 {
        self.params[self.layers[layer].bias + output]
    }

    /// The two networks have the same layer sizes and activations.
    pub(crate) fn same_shape(&self, other: &Mlp) -> bool {
        self.input_dim == other.input_dim && self.layers == other.layers
    }

    /// Overwrite this network's parameters with `source`'s (a hard target update).
    ///
    /// # Panics
    /// If the shapes differ.
    pub(crate) fn copy_from(&mut self, source: &Mlp) {
        assert!(self.same_shape(source), "copy_from between networks of different shapes");
        self.params.copy_from_slice(&source.params);
    }

    /// θ ← τ·θ_source + (1 − τ)·θ, the soft target update. τ = 1 copies exactly.
    ///
    /// # Panics
    /// If the shapes differ.
    pub(crate) fn soft_update(&mut self, source: &Mlp, tau: f64) {
        assert!(self.same_shape(source), "soft_update between networks of different shapes");
        if tau == 1.0 {
            self.params.copy_from_slice(&source.params);
            return;
        }
        let (keep, take) = ((1.0 - tau) as f32, tau as f32);
        for (t, &s) in self.params.iter_mut().zip(&source.params) {
            *t = take * s + keep * *t;
        }
    }

    /// Forward pass over the batch in `ws` (filled through [`Workspace::input_mut`]); the
    /// outputs are then in [`Workspace::output`], and every layer's output is kept for
    /// [`Mlp::backward`]. If any layer's pre-activation is not finite (an overflow), every
    /// output is NaN, so that the caller's finiteness check sees it.
    ///
    /// # Panics
    /// If `ws` was made for a network of another shape.
    pub(crate) fn forward(&self, ws: &mut Workspace) {
        ws.check(self);
        let batch = ws.batch;
        let mut overflowed = false;
        for (l, layer) in self.layers.iter().enumerate() {
            let (before, after) = ws.outputs.split_at_mut(l);
            let x: &[f32] = if l == 0 { &ws.input } else { &before[l - 1] };
            let y = &mut after[0];
            let y = &mut y[..batch * layer.outputs];
            product::gemm(
                (batch, layer.outputs, layer.inputs),
                Strided::rows(&x[..batch * layer.inputs], layer.inputs),
                &self.params[layer.weights..layer.bias],
                Some(&self.params[layer.bias..layer.bias + layer.outputs]),
                y,
            );
            // A pre-activation that overflowed must not vanish on the way out: ReLU maps
            // NaN to 0 and tanh an infinity to ±1, and the network would act on a number it
            // never computed (an actor of ±3e38 weights gave a constant action).
            overflowed |= y.iter().any(|v| !v.is_finite());
            layer.activation.apply_in_place(y);
        }
        if overflowed && let Some(out) = ws.outputs.last_mut() {
            out.fill(f32::NAN);
        }
    }

    /// Backward pass after [`Mlp::forward`] on the same workspace, from the gradient of the
    /// loss with respect to the outputs (written into [`Workspace::output_grad_mut`]).
    ///
    /// With `param_grads`, the gradient with respect to every parameter is written there
    /// (same layout as [`Mlp::params`]; overwritten, not accumulated). With `input_grad`,
    /// the gradient with respect to the inputs is left in [`Workspace::input_grad`] — what the
    /// actor update needs from the critic. Work that neither asks for is skipped.
    ///
    /// # Panics
    /// If `ws` was made for another shape or `param_grads` has the wrong length.
    pub(crate) fn backward(
        &self,
        ws: &mut Workspace,
        mut param_grads: Option<&mut [f32]>,
        input_grad: bool,
    ) {
        ws.check(self);
        if let Some(g) = param_grads.as_deref() {
            assert_eq!(g.len(), self.params.len(), "gradient vector of the wrong length");
        }
        let batch = ws.batch;
        let last = self.layers.len() - 1;
        // `delta` holds ∂L/∂z of the current layer (z: its pre-activation), `next` receives
        // ∂L/∂y of the layer below.
        let Workspace {
            input, outputs, output_grad, delta, next, transposed, input_grad: ig, ..
        } = ws;
        {
            let layer = &self.layers[last];
            let n = batch * layer.outputs;
            delta[..n].copy_from_slice(&output_grad[..n]);
            layer.activation.backprop_in_place(&outputs[last][..n], &mut delta[..n]);
        }
        for l in (0..=last).rev() {
            let layer = &self.layers[l];
            let x: &[f32] = if l == 0 { input } else { &outputs[l - 1] };
            let x = &x[..batch * layer.inputs];
            let d = &delta[..batch * layer.outputs];
            if let Some(g) = param_grads.as_deref_mut() {
                // ∂L/∂Wᵀ = Xᵀ·Δ (the weights are stored transposed, inputs × outputs).
                product::gemm(
                    (layer.inputs, layer.outputs, batch),
                    Strided::transposed(x, layer.inputs),
                    d,
                    None,
                    &mut g[layer.weights..layer.bias],
                );
                let db = &mut g[layer.bias..layer.bias + layer.outputs];
                db.fill(0.0);
                for row in d.chunks_exact(layer.outputs) {
                    for (b, &v) in db.iter_mut().zip(row) {
                        *b += v;
                    }
                }
            }
            if l == 0 && !input_grad {
                break;
            }
            // ∂L/∂X = Δ·W: W is the transpose of the stored weights, and the product wants B
            // row-major, so transpose once into scratch (1/batch of the multiply work).
            let w = &self.params[layer.weights..layer.bias];
            let wt = &mut transposed[..w.len()];
            transpose(w, layer.inputs, layer.outputs, wt);
            let target: &mut [f32] = if l == 0 { &mut ig[..] } else { &mut next[..] };
            let target = &mut target[..batch * layer.inputs];
            product::gemm(
                (batch, layer.inputs, layer.outputs),
                Strided::rows(d, layer.outputs),
                wt,
                None,
                target,
            );
            if l > 0 {
                self.layers[l - 1]
                    .activation
                    .backprop_in_place(&outputs[l - 1][..target.len()], target);
                std::mem::swap(delta, next);
            }
        }
    }

    /// The network as plain data, for a file format to embed.
    ///
    /// # Errors
    /// If a parameter is not finite (a diverged network is refused rather than saved).
    pub(crate) fn to_data(&self) -> Result<NetworkData> {
        if let Some(i) = self.params.iter().position(|p| !p.is_finite()) {
            return Err(Error::Other(format!(
                "network parameter {i} is {} — refusing to save a diverged network",
                self.params[i]
            )));
        }
        let layers = self
            .layers
            .iter()
            .map(|l| LayerData {
                outputs: l.outputs,
                activation: l.activation,
                weights: (0..l.outputs)
                    .map(|o| {
                        (0..l.inputs).map(|i| self.params[l.weights + i * l.outputs + o]).collect()
                    })
                    .collect(),
                bias: self.params[l.bias..l.bias + l.outputs].to_vec(),
            })
            .collect();
        Ok(NetworkData { input: self.input_dim, layers })
    }

    /// The network `data` describes; `path` and `field` (where `data` sits in the file, e.g.
    /// `network`) only name the place in errors.
    ///
    /// # Errors
    /// [`Error::Format`] naming the file and the field of a bad size, a matrix of the wrong
    /// shape or a number beyond the single-precision range.
    pub(crate) fn from_data(data: &NetworkData, path: &Path, field: &str) -> Result<Mlp> {
        let bad = |at: String, message: String| {
            Error::format(path, format!("field `{field}.{at}`: {message}"))
        };
        if data.input == 0 {
            return Err(bad("input".into(), "a network needs at least one input".into()));
        }
        if data.layers.is_empty() || data.layers.len() > MAX_LAYERS {
            return Err(bad(
                "layers".into(),
                format!("{} layers; a network has 1 to {MAX_LAYERS}", data.layers.len()),
            ));
        }
        for (n, l) in data.layers.iter().enumerate() {
            if l.outputs == 0 || l.outputs > MAX_WIDTH {
                return Err(bad(
                    format!("layers[{n}].outputs"),
                    format!("{} is not in [1, {MAX_WIDTH}]", l.outputs),
                ));
            }
        }
        // Every matrix is checked against the sizes before the network is allocated: the
        // sizes alone (`input` = 10^16, say) must not decide how much memory is asked for.
        let mut inputs = data.input;
        for (n, d) in data.layers.iter().enumerate() {
            if d.weights.len() != d.outputs {
                return Err(bad(
                    format!("layers[{n}].weights"),
                    format!("{} rows for {} outputs", d.weights.len(), d.outputs),
                ));
            }
            for (o, row) in d.weights.iter().enumerate() {
                if row.len() != inputs {
                    return Err(bad(
                        format!("layers[{n}].weights[{o}]"),
                        format!("{} numbers for {inputs} inputs", row.len()),
                    ));
                }
            }
            inputs = d.outputs;
        }
        let spec: Vec<(usize, Activation)> =
            data.layers.iter().map(|l| (l.outputs, l.activation)).collect();
        let mut net = Mlp::zeros(data.input, &spec);
        for (n, (l, d)) in net.layers.clone().iter().zip(&data.layers).enumerate() {
            for (o, row) in d.weights.iter().enumerate() {
                for (i, &w) in row.iter().enumerate() {
                    // serde_json refuses a number beyond `f32`, but `NetworkData` is public and
                    // may come from code.
                    if !w.is_finite() {
                        return Err(bad(
                            format!("layers[{n}].weights[{o}][{i}]"),
                            "beyond the single-precision range the network runs in".into(),
                        ));
                    }
                    net.params[l.weights + i * l.outputs + o] = w;
                }
            }
            if d.bias.len() != l.outputs {
                return Err(bad(
                    format!("layers[{n}].bias"),
                    format!("{} numbers for {} outputs", d.bias.len(), l.outputs),
                ));
            }
            if let Some(i) = d.bias.iter().position(|b| !b.is_finite()) {
                return Err(bad(
                    format!("layers[{n}].bias[{i}]"),
                    "beyond the single-precision range the network runs in".into(),
                ));
            }
            net.params[l.bias..l.bias + l.outputs].copy_from_slice(&d.bias);
        }
        Ok(net)
    }

    /// The network as the JSON file of the module doc.
    ///
    /// # Errors
    /// If a parameter is not finite.
    pub fn to_text(&self) -> Result<String> {
        Ok(file::to_text(&MlpFile {
            format: MLP_FORMAT.into(),
            version: MLP_VERSION,
            network: self.to_data()?,
        }))
    }

    /// Parse the JSON file format; `path` only names the file in errors.
    ///
    /// # Errors
    /// [`Error::Format`] naming the file and the field.
    pub(crate) fn from_text(text: &str, path: &Path) -> Result<Mlp> {
        let f: MlpFile = file::parse(text, path, MLP_FORMAT, MLP_VERSION)?;
        Mlp::from_data(&f.network, path, "network")
    }

    /// Write the network to `path` atomically as JSON.
    ///
    /// # Errors
    /// If a parameter is not finite or the file cannot be written.
    pub(crate) fn save(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_text()?.as_bytes())
    }

    /// Read a network saved by [`Mlp::save`].
    ///
    /// # Errors
    /// If the file cannot be read or does not parse.
    pub(crate) fn load(path: &Path) -> Result<Mlp> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Mlp::from_text(&text, path)
    }
}

/// The `"format"` of a network file.
const MLP_FORMAT: &str = "pegrl-mlp";
/// The `"version"` of the network file this build writes and reads (1 and 2 were text).
const MLP_VERSION: u32 = 3;
/// Sanity bounds on what a file may ask us to allocate.
const MAX_LAYERS: usize = 64;
const MAX_WIDTH: usize = 1 << 16;

/// A network file: the envelope, then the network.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MlpFile {
    format: String,
    version: u32,
    network: NetworkData,
}

/// A network as it is stored in a file: the input size and every layer's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NetworkData {
    /// Number of inputs.
    pub(crate) input: usize,
    /// The dense layers, from the input on.
    pub(crate) layers: Vec<LayerData>,
}

/// One dense layer of a [`NetworkData`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LayerData {
    /// Number of outputs.
    pub(crate) outputs: usize,
    /// The nonlinearity after the layer.
    pub(crate) activation: Activation,
    /// `outputs` rows of one weight per input: row o holds the weights into output o.
    pub(crate) weights: Vec<Vec<f32>>,
    /// One bias per output.
    pub(crate) bias: Vec<f32>,
}

/// Preallocated buffers for forward and backward passes of one network shape over batches
/// of up to `capacity` samples.
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    input_dim: usize,
    widths: Vec<usize>,
    capacity: usize,
    batch: usize,
    input: Vec<f32>,
    outputs: Vec<Vec<f32>>,
    output_grad: Vec<f32>,
    delta: Vec<f32>,
    next: Vec<f32>,
    transposed: Vec<f32>,
    input_grad: Vec<f32>,
}

impl Workspace {
    /// Buffers for `net`'s shape and batches of up to `capacity` samples.
    pub(crate) fn new(net: &Mlp, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        let width = net.max_width();
        let max_weights = net.layers.iter().map(|l| l.inputs * l.outputs).max().unwrap_or(0);
        Workspace {
            input_dim: net.input_dim,
            widths: net.layers.iter().map(|l| l.outputs).collect(),
            capacity,
            batch: capacity,
            input: vec![0.0; capacity * net.input_dim],
            outputs: net.layers.iter().map(|l| vec![0.0; capacity * l.outputs]).collect(),
            output_grad: vec![0.0; capacity * net.output_dim()],
            delta: vec![0.0; capacity * width],
            next: vec![0.0; capacity * width],
            transposed: vec![0.0; max_weights],
            input_grad: vec![0.0; capacity * net.input_dim],
        }
    }

    fn check(&self, net: &Mlp) {
        assert!(
            self.input_dim == net.input_dim
                && self.widths.iter().copied().eq(net.layers.iter().map(|l| l.outputs)),
            "workspace made for a network of another shape"
        );
    }

    /// Set the batch size and return the `batch × input_dim` input matrix to fill.
    ///
    /// # Panics
    /// If `batch` is zero or exceeds the capacity.
    pub(crate) fn input_mut(&mut self, batch: usize) -> &mut [f32] {
        assert!(batch > 0 && batch <= self.capacity, "batch {batch} outside 1..={}", self.capacity);
        self.batch = batch;
        &mut self.input[..batch * self.input_dim]
    }

    /// The `batch × output_dim` outputs of the last forward pass.
    pub(crate) fn output(&self) -> &[f32] {
        let last = self.outputs.len() - 1;
        &self.outputs[last][..self.batch * self.widths[last]]
    }

    /// The `batch × output_dim` matrix ∂L/∂outputs to fill before [`Mlp::backward`].
    pub(crate) fn output_grad_mut(&mut self) -> &mut [f32] {
        let n = self.batch * self.widths[self.widths.len() - 1];
        &mut self.output_grad[..n]
    }

    /// The outputs and the output gradient to fill from them, borrowed together.
    pub(crate) fn output_and_grad_mut(&mut self) -> (&[f32], &mut [f32]) {
        let last = self.outputs.len() - 1;
        let n = self.batch * self.widths[last];
        (&self.outputs[last][..n], &mut self.output_grad[..n])
    }

    /// The `batch × input_dim` matrix ∂L/∂inputs of the last backward pass that asked for it.
    pub(crate) fn input_grad(&self) -> &[f32] {
        &self.input_grad[..self.batch * self.input_dim]
    }
}

/// `dst` (cols × rows) = `src` (rows × cols)ᵀ, both row-major, in 8 × 8 tiles so that
/// neither side is walked with a long stride (element by element this took a tenth of an
/// update).
fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    const TILE: usize = 8;
    let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
    let (full_rows, full_cols) = (rows - rows % TILE, cols - cols % TILE);
    for i0 in (0..full_rows).step_by(TILE) {
        for j0 in (0..full_cols).step_by(TILE) {
            let mut tile = [[0.0; TILE]; TILE];
            for (r, row) in tile.iter_mut().enumerate() {
                row.copy_from_slice(&src[(i0 + r) * cols + j0..][..TILE]);
            }
            for c in 0..TILE {
                let out = &mut dst[(j0 + c) * rows + i0..][..TILE];
                for (r, o) in out.iter_mut().enumerate() {
                    *o = tile[r][c];
                }
            }
        }
    }
    // The ragged right and bottom edges.
    for i in 0..rows {
        let from = if i < full_rows { full_cols } else { 0 };
        for j in from..cols {
            dst[j * rows + i] = src[i * cols + j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::{self, Stream};
    use rand_distr::StandardNormal;

    fn random_net(seed: u64) -> Mlp {
        let mut rng = seeding::rng(seed, Stream::NetworkInit, 0);
        let mut net = Mlp::new(
            5,
            &[(7, Activation::Relu), (6, Activation::Tanh), (3, Activation::Identity)],
            &mut rng,
        );
        // Non-zero biases, so that their gradients are exercised too.
        for p in net.params_mut() {
            *p += (0.1 * rng.sample::<f64, _>(StandardNormal)) as f32;
        }
        net
    }

    fn random_matrix(rng: &mut seeding::Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.sample::<f64, _>(StandardNormal) as f32).collect()
    }

    fn widen(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&x| f64::from(x)).collect()
    }

    /// L = Σ G ⊙ net(X) in double precision: its gradient is backward() with output gradient G.
    fn reference_loss(net: &Mlp, params: &[f64], x: &[f64], g: &[f64]) -> f64 {
        net.reference_forward(params, x).iter().zip(g).map(|(y, g)| y * g).sum()
    }

    fn forward(net: &Mlp, ws: &mut Workspace, x: &[f32]) {
        ws.input_mut(x.len() / net.input_dim()).copy_from_slice(x);
        net.forward(ws);
    }

    fn rel_err(a: f64, b: f64) -> f64 {
        (a - b).abs() / (a.abs() + b.abs()).max(1e-6)
    }

    #[test]
    fn gradients_match_central_differences() {
        let net = random_net(1);
        let mut rng = seeding::rng(2, Stream::Replay, 0);
        let batch = 9;
        let x = random_matrix(&mut rng, batch * net.input_dim());
        let g = random_matrix(&mut rng, batch * net.output_dim());
        let mut ws = Workspace::new(&net, batch);
        forward(&net, &mut ws, &x);
        ws.output_grad_mut().copy_from_slice(&g);
        let mut grads = vec![0.0; net.num_params()];
        net.backward(&mut ws, Some(&mut grads), true);
        let input_grad = ws.input_grad().to_vec();

        // The single-precision gradients against differences of the double-precision
        // evaluation of the same parameters and inputs.
        let (x, g, mut params) = (widen(&x), widen(&g), widen(net.params()));
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        for p in 0..net.num_params() {
            let saved = params[p];
            params[p] = saved + h;
            let up = reference_loss(&net, &params, &x, &g);
            params[p] = saved - h;
            let down = reference_loss(&net, &params, &x, &g);
            params[p] = saved;
            worst = worst.max(rel_err((up - down) / (2.0 * h), f64::from(grads[p])));
        }
        eprintln!("parameter gradient relative error {worst:.2e}");
        assert!(worst < 1e-4, "parameter gradient relative error {worst}");
        let mut worst: f64 = 0.0;
        for i in 0..x.len() {
            let mut xp = x.clone();
            xp[i] += h;
            let up = reference_loss(&net, &params, &xp, &g);
            xp[i] -= 2.0 * h;
            let down = reference_loss(&net, &params, &xp, &g);
            worst = worst.max(rel_err((up - down) / (2.0 * h), f64::from(input_grad[i])));
        }
        eprintln!("input gradient relative error {worst:.2e}");
        assert!(worst < 1e-4, "input gradient relative error {worst}");
    }

    #[test]
    fn skipped_work_does_not_change_results() {
        let net = random_net(3);
        let mut rng = seeding::rng(4, Stream::Replay, 0);
        let x = random_matrix(&mut rng, 4 * net.input_dim());
        let g = random_matrix(&mut rng, 4 * net.output_dim());
        let mut ws = Workspace::new(&net, 10);
        let run = |ws: &mut Workspace, params: bool, input: bool| {
            forward(&net, ws, &x);
            ws.output_grad_mut().copy_from_slice(&g);
            let mut grads = vec![0.0; net.num_params()];
            net.backward(ws, params.then_some(&mut grads[..]), input);
            (grads, ws.input_grad().to_vec())
        };
        let (all_p, all_i) = run(&mut ws, true, true);
        let (only_p, _) = run(&mut ws, true, false);
        let (none_p, only_i) = run(&mut Workspace::new(&net, 4), false, true);
        assert_eq!(all_p, only_p);
        assert_eq!(all_i, only_i);
        assert!(none_p.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn output_bound_redraws_only_the_last_layer() {
        let spec = [(16, Activation::Relu), (16, Activation::Relu), (3, Activation::Tanh)];
        let plain = Mlp::new(5, &spec, &mut seeding::rng(9, Stream::NetworkInit, 0));
        let small = Mlp::initialised(
            5,
            &spec,
            Init::He,
            Some(3e-3),
            &mut seeding::rng(9, Stream::NetworkInit, 0),
        );
        let last = &plain.layers[2];
        assert_eq!(plain.params()[..last.weights], small.params()[..last.weights]);
        let (xavier, b) = ((6.0f64 / 19.0).sqrt(), 3e-3);
        for (&p, &s) in plain.params()[last.weights..last.bias]
            .iter()
            .zip(&small.params()[last.weights..last.bias])
        {
            assert!(f64::from(s).abs() <= b && f64::from(p).abs() <= xavier);
            // The same draw, on the smaller interval.
            assert!((f64::from(s) - f64::from(p) * b / xavier).abs() < 1e-7, "{s} vs {p}");
        }
        assert!(small.params()[last.bias..].iter().all(|&v| v == 0.0));
    }

    #[test]
    fn fan_in_draws_weights_and_biases_within_one_over_root_fan_in() {
        let spec = [(16, Activation::Relu), (8, Activation::Relu), (3, Activation::Tanh)];
        let net = Mlp::initialised(
            5,
            &spec,
            Init::FanIn,
            None,
            &mut seeding::rng(4, Stream::NetworkInit, 0),
        );
        let small = Mlp::initialised(
            5,
            &spec,
            Init::FanIn,
            Some(3e-3),
            &mut seeding::rng(4, Stream::NetworkInit, 0),
        );
        for (l, layer) in net.layers.iter().enumerate() {
            let bound = 1.0 / (layer.inputs as f64).sqrt();
            let (weights, biases) = (
                &net.params()[layer.weights..layer.bias],
                &net.params()[layer.bias..layer.bias + layer.outputs],
            );
            for values in [weights, biases] {
                let widest = values.iter().map(|&v| f64::from(v).abs()).fold(0.0, f64::max);
                // Uniform on ±bound: the widest of n draws is near the bound, never past it.
                assert!(widest <= bound && widest > 0.5 * bound, "layer {l}: {widest} vs {bound}");
            }
            // The small last layer: the same draws on ±3·10⁻³, weights and biases alike.
            let scale = if l == 2 { 3e-3 / bound } else { 1.0 };
            for (&s, &p) in small.params()[layer.weights..layer.bias + layer.outputs]
                .iter()
                .zip(&net.params()[layer.weights..layer.bias + layer.outputs])
            {
                assert!((f64::from(s) - f64::from(p) * scale).abs() < 1e-7 * bound, "{s} vs {p}");
            }
        }
    }

    #[test]
    fn forward_matches_double_precision_reference() {
        // Odd widths: matrixmultiply's panels and the small-product loop both meet remainders.
        let mut rng = seeding::rng(5, Stream::NetworkInit, 0);
        let net = Mlp::new(
            13,
            &[(23, Activation::Relu), (15, Activation::Tanh), (1, Activation::Identity)],
            &mut rng,
        );
        for batch in [1, 2, 5, 7, 13] {
            let x = random_matrix(&mut rng, batch * 13);
            let mut ws = Workspace::new(&net, 13);
            forward(&net, &mut ws, &x);
            let expected = net.reference_forward(&widen(net.params()), &widen(&x));
            for (&a, e) in ws.output().iter().zip(&expected) {
                // A few single-precision roundings per layer, on values of order one.
                let a = f64::from(a);
                assert!((a - e).abs() < 1e-5 * (1.0 + e.abs()), "batch {batch}: {a} vs {e}");
            }
        }
    }

    #[test]
    fn adam_matches_closed_form_on_a_quadratic() {
        // f(x) = ½(x − c)ᵀ(x − c), ∇f = x − c.
        let c = [1.5f32, -2.0, 0.25, 10.0];
        let mut x = vec![0.0f32, 0.0, 3.0, -1.0];
        let mut adam = Adam::new(4, 0.1);
        let (mut m, mut v) = ([0.0f64; 4], [0.0f64; 4]);
        let mut grads = vec![0.0; 4];
        for t in 1..=600 {
            let before = x.clone();
            for i in 0..4 {
                grads[i] = x[i] - c[i];
            }
            adam.step(&mut x, &grads);
            // The textbook step in double precision from the same point and gradient: the
            // single-precision step may differ by a few roundings of numbers of order one.
            for i in 0..4 {
                let g = f64::from(grads[i]);
                m[i] = 0.9 * m[i] + 0.1 * g;
                v[i] = 0.999 * v[i] + 0.001 * g * g;
                let m_hat = m[i] / (1.0 - 0.9f64.powi(t));
                let v_hat = v[i] / (1.0 - 0.999f64.powi(t));
                let expected = f64::from(before[i]) - 0.1 * m_hat / (v_hat.sqrt() + 1e-8);
                let tolerance = 1e-6 * expected.abs().max(1.0);
                assert!((f64::from(x[i]) - expected).abs() <= tolerance, "step {t}");
            }
            if t == 1 {
                // The bias-corrected first step moves every coordinate by −α·sign(g).
                assert!((x[0] - 0.1).abs() < 1e-6 && (x[3] - (-0.9)).abs() < 1e-6);
            }
        }
        assert_eq!(adam.steps(), 600);
        for i in 0..4 {
            assert!((x[i] - c[i]).abs() < 0.05, "Adam did not approach the minimum: {x:?}");
        }
    }

    #[test]
    fn soft_update_and_copy() {
        let a = random_net(6);
        let mut b = random_net(7);
        let before = b.params().to_vec();
        b.soft_update(&a, 0.25);
        for ((&n, &o), &s) in b.params().iter().zip(&before).zip(a.params()) {
            assert_eq!(n, 0.25 * s + 0.75 * o);
        }
        b.soft_update(&a, 1.0);
        assert_eq!(b, a);
        let mut c = random_net(8);
        c.copy_from(&a);
        assert_eq!(c, a);
    }

    #[test]
    fn file_round_trip_is_exact() {
        let mut net = random_net(9);
        net.params_mut()[0] = 1e-40; // subnormal
        net.params_mut()[1] = -0.0;
        net.params_mut()[2] = 0.1 + 0.2;
        net.params_mut()[3] = f32::MAX;
        let text = net.to_text().unwrap();
        assert!(text.starts_with("{\n  \"format\": \"pegrl-mlp\",\n  \"version\": 3,\n"));
        let back = Mlp::from_text(&text, Path::new("net.txt")).unwrap();
        assert_eq!(back.layer_spec(), net.layer_spec());
        assert!(back.params().iter().zip(net.params()).all(|(a, b)| a.to_bits() == b.to_bits()));
        // Row o of `weights` holds the weights into output o.
        let data = net.to_data().unwrap();
        assert_eq!(data.layers[0].weights[2][4], net.weight(0, 2, 4));
        assert_eq!(data.layers[1].bias[5], net.bias(1, 5));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("net.txt");
        net.save(&path).unwrap();
        assert_eq!(Mlp::load(&path).unwrap(), net);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    }

    #[test]
    fn bad_files_name_the_file_and_the_field() {
        let net = random_net(10);
        let good: serde_json::Value = serde_json::from_str(&net.to_text().unwrap()).unwrap();
        let err = |edit: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            edit(&mut v);
            match Mlp::from_text(&v.to_string(), Path::new("p.txt")) {
                Err(e @ Error::Format { .. }) => e.to_string(),
                other => panic!("expected a format error, got {other:?}"),
            }
        };
        let m = err(&|v| {
            v["network"]["layers"][0]["weights"][0].as_array_mut().unwrap().pop();
        });
        assert!(
            m.starts_with("p.txt: field `network.layers[0].weights[0]`: 4 numbers for 5"),
            "{m}"
        );
        let m = err(&|v| v["network"]["layers"][0]["weights"][1][2] = "x".into());
        assert!(m.starts_with("p.txt: invalid type: string \"x\", expected f32"), "{m}");
        let m = err(&|v| v["network"]["layers"][0]["weights"][1][2] = serde_json::json!(1e39));
        assert!(m.contains("number out of range"), "{m}");
        // Data built in code may hold what no file can.
        let mut data = net.to_data().unwrap();
        data.layers[0].weights[1][2] = f32::INFINITY;
        let m = Mlp::from_data(&data, Path::new("p.txt"), "network").unwrap_err().to_string();
        assert!(m.contains("field `network.layers[0].weights[1][2]`: beyond the single"), "{m}");
        let m = err(&|v| v["network"]["layers"][1]["activation"] = "sigmoid".into());
        assert!(m.contains("unknown variant `sigmoid`, expected one of `relu`, `tanh`"), "{m}");
        let m = err(&|v| {
            v["network"]["layers"][2]["bias"].as_array_mut().unwrap().push(1.into());
        });
        assert!(m.contains("field `network.layers[2].bias`: 4 numbers for 3 outputs"), "{m}");
        let m = err(&|v| v["network"]["layers"][1]["outputs"] = 0.into());
        assert!(m.contains("field `network.layers[1].outputs`: 0 is not in [1, 65536]"), "{m}");
        let m = err(&|v| v["network"]["layers"] = serde_json::json!([]));
        assert!(m.contains("field `network.layers`: 0 layers"), "{m}");
        let m = err(&|v| v["network"]["input"] = 0.into());
        assert!(m.contains("field `network.input`"), "{m}");
        let m = err(&|v| v["version"] = 2.into());
        assert!(m.contains("field `version`: pegrl-mlp version 2 is not supported"), "{m}");
        let m = Mlp::from_text("pegrl-mlp 2\ninput 5\n", Path::new("p.txt")).unwrap_err();
        assert!(m.to_string().contains("old `pegrl-mlp` text format"), "{m}");
        // Saving a diverged network is refused.
        let mut nan = net.clone();
        nan.params_mut()[3] = f32::NAN;
        assert!(nan.to_text().is_err());
    }

    #[test]
    fn transpose_matches_definition() {
        for (rows, cols) in [(1, 1), (3, 5), (8, 8), (11, 64), (64, 3), (17, 23), (64, 64)] {
            let src: Vec<f32> = (0..rows * cols).map(|v| v as f32).collect();
            let mut dst = vec![f32::NAN; rows * cols];
            transpose(&src, rows, cols, &mut dst);
            for i in 0..rows {
                for j in 0..cols {
                    assert_eq!(dst[j * rows + i], src[i * cols + j], "{rows}x{cols} at {i},{j}");
                }
            }
        }
    }

    #[test]
    fn products_match_the_definition() {
        let mut rng = seeding::rng(12, Stream::Replay, 0);
        // Shapes above and below nalgebra's threshold for handing a product to matrixmultiply.
        let shapes = [(1, 1, 1), (50, 64, 64), (13, 3, 7), (7, 17, 50), (11, 9, 2), (64, 1, 50)];
        for (m, n, k) in shapes.into_iter().chain([(50, 40, 11), (23, 33, 5), (1, 64, 3)]) {
            let a = random_matrix(&mut rng, m * k);
            let b = random_matrix(&mut rng, k * n);
            let bias = random_matrix(&mut rng, n);
            for transposed in [false, true] {
                let view =
                    if transposed { Strided::transposed(&a, m) } else { Strided::rows(&a, k) };
                for bias in [None, Some(&bias[..])] {
                    let mut c = vec![f32::NAN; m * n];
                    product::gemm((m, n, k), view, &b, bias, &mut c);
                    let mut again = vec![0.0; m * n];
                    product::gemm((m, n, k), view, &b, bias, &mut again);
                    assert!(c.iter().zip(&again).all(|(x, y)| x.to_bits() == y.to_bits()));
                    for i in 0..m {
                        for j in 0..n {
                            // The definition, in double precision.
                            let mut z = bias.map_or(0.0, |b| f64::from(b[j]));
                            let mut size = z.abs();
                            for p in 0..k {
                                let av = if transposed { a[p * m + i] } else { a[i * k + p] };
                                let term = f64::from(av) * f64::from(b[p * n + j]);
                                z += term;
                                size += term.abs();
                            }
                            // k single-precision roundings of partial sums at most `size`.
                            let got = f64::from(c[i * n + j]);
                            let bound = (k as f64 + 1.0) * 6e-8 * size + 1e-30;
                            assert!((got - z).abs() <= bound, "{m}x{n}x{k}: {got} vs {z}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn clipping_bounds_the_norm() {
        let mut g = vec![3.0, 4.0];
        assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
        assert!((g[0] - 0.6).abs() < 1e-7 && (g[1] - 0.8).abs() < 1e-7);
        let mut g = vec![0.3, 0.4];
        clip_grad_norm(&mut g, 1.0);
        assert_eq!(g, vec![0.3, 0.4]);
    }
}
