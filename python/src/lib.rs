//! `pegrl._core`: the Rust side of the Python package `pegrl`.
//!
//! [`Core`] holds one task view of the peg-in-hole environment (the depth-bin task of the
//! SARSA experiments or the 8-D continuous task of DDPG), built from an experiment name and
//! an optional overlay exactly as the CLI builds it. The Gymnasium class in
//! `pegrl/_env.py` wraps it; [`native_rollout`] runs the same task in a pure Rust loop, the
//! reference the tests compare the Python stepping path with and the benchmark's baseline.
//!
//! Pickling a `Core` ([`Core::run_state`], [`Core::resume`]) carries its run's [`History`]:
//! the unpickled one rebuilds the task and steps the run again, since the sensor-noise
//! stream goes on across episodes and only the same steps draw it the same way.
//!
//! A continuous task can take *normalised* actions ([`Scale::Normalised`], the
//! `pegrl/PegInHole-v1` id): each of [K1, K2, K3] as a value in [−1, 1], mapped affinely onto
//! `continuous.stiffness_range`. [`Core::render`] draws the side view of
//! `pegrl::env::render` for Gymnasium's `rgb_array` mode.
//!
//! `pegrl.RunRecorder` writes its run folders with pegrl's own rules, through
//! [`claim_run_folder`], [`write_file`] and [`write_run_manifest`]: the write-once claim of
//! `pegrl::store::claim` and the manifest of `pegrl::store::manifest`, so that a
//! recorder's folder is refused and verified as a `pegrl run` folder is.

use pegrl::config::envs::{self, View};
use pegrl::config::kind::ExperimentKind;
use pegrl::config::{ExperimentConfig, overlay};
use pegrl::env::peg::{PegAction, PegInHole, PegInfo};
use pegrl::env::render::{self, Frame, SideView};
use pegrl::env::tasks::{ContinuousPeg, DepthBins};
use pegrl::env::{Environment, Space, Step};
use pegrl::error::{Error, Remedy};
use pegrl::store::claim;
use pegrl::store::layout::FolderKind;
use pegrl::store::manifest;
use pyo3::create_exception;
use pyo3::exceptions::{PyFileExistsError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{
    PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple,
};
use std::path::PathBuf;
use std::time::Instant;

/// A pegrl error as a Python `ValueError`; its message names the file and field.
fn value_error(e: Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

create_exception!(
    pegrl,
    RunFolderRefused,
    PyFileExistsError,
    "What a run folder holds stops a RunRecorder: files pegrl does not write there, or a run \
     it may not replace without replace=True. The message names the folder and the files."
);

/// A pegrl error on a run folder as a Python exception: a refusal as [`RunFolderRefused`],
/// with the remedy in the recorder's words (its `replace=True`, not the CLI's `--force`), an
/// I/O error as `OSError`.
fn folder_error(e: Error) -> PyErr {
    match e {
        Error::Refused { message, remedy } => {
            let how = match remedy {
                Some(Remedy::Replace) => {
                    ": pass replace=True to RunRecorder (it then removes the files pegrl writes \
                     in a run folder, and only those), or choose another `out`"
                }
                Some(Remedy::OtherFolder) => ": choose another `out`",
                None => "",
            };
            RunFolderRefused::new_err(format!("{message}{how}"))
        }
        e @ Error::Io { .. } => PyOSError::new_err(e.to_string()),
        e => value_error(e),
    }
}

/// The task view of an experiment: what the agent of that experiment sees and does.
enum Task {
    /// Depth-bin states, one action index per stiffness (sarsa) or x move (position).
    Discrete(DepthBins),
    /// The scaled 8-D state and [K1, K2, K3] (ddpg, and constant/fuzzy as baselines).
    Continuous(ContinuousPeg),
}

/// How a continuous task reads its action vector.
#[derive(Clone, Copy, PartialEq)]
enum Scale {
    /// [K1, K2, K3] themselves, within `continuous.stiffness_range` (v0).
    Stiffness,
    /// Each in [−1, 1], mapped onto the stiffness range (v1).
    Normalised,
}

impl Scale {
    /// The scale of `task` asked for with `normalised`; a discrete task has no vector to
    /// normalise.
    fn of(task: &Task, normalised: bool, experiment: &str) -> PyResult<Scale> {
        match (task, normalised) {
            (_, false) => Ok(Scale::Stiffness),
            (Task::Continuous(_), true) => Ok(Scale::Normalised),
            (Task::Discrete(_), true) => Err(PyValueError::new_err(format!(
                "normalized_actions: the {experiment} experiment has discrete actions; \
                 normalised actions need a continuous one (ddpg, constant, fuzzy)"
            ))),
        }
    }
}

/// How far outside its box, in float32 ulps of the box's scale (its larger bound in
/// magnitude), an action is clamped onto the bound instead of refused. Float32 arithmetic on
/// a box's bounds (a wrapper such as `RescaleAction`) rounds at that scale. v1's box is
/// [−1, 1]: one ulp (2⁻²³). v0's is `continuous.stiffness_range`, over which
/// `RescaleAction(env, -1, 1)` lands up to 1.99 ulps past a bound (float32 or float64 ±1,
/// 3000 random ranges; python/benchmarks/rescale_rounding.py, docs/measurements.md
/// 2026-12-22): four.
fn slack_ulps(scale: Scale) -> f64 {
    match scale {
        Scale::Normalised => 1.0,
        Scale::Stiffness => 4.0,
    }
}

/// The float32 spacing just above |x|: one float32 ulp at x's magnitude (0 past f32's range).
fn f32_ulp(x: f64) -> f64 {
    let f = x.abs() as f32;
    let ulp = f64::from(f32::from_bits(f.to_bits() + 1)) - f64::from(f);
    if ulp.is_finite() { ulp } else { 0.0 }
}

/// The stiffness of the normalised action `a` ∈ [−1, 1] in `[lo, hi]`: `lo` at −1 and `hi`
/// at +1 exactly (the weights are 0 and 1 there), clamped against an f64 rounding past them.
fn denormalise(a: f64, [lo, hi]: [f64; 2]) -> f64 {
    let t = (a + 1.0) / 2.0;
    ((1.0 - t) * lo + t * hi).clamp(lo, hi)
}

/// One action of a task, parsed from Python with the GIL held.
#[derive(Clone)]
enum Action {
    Index(usize),
    Vector(Vec<f64>),
}

/// An observation of a task.
enum Obs {
    Index(usize),
    Vector(Vec<f64>),
}

impl<'py> IntoPyObject<'py> for Obs {
    type Target = PyAny;
    type Output = Bound<'py, PyAny>;
    type Error = PyErr;

    fn into_pyobject(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self {
            Obs::Index(i) => Ok(i.into_pyobject(py)?.into_any()),
            Obs::Vector(v) => Ok(PyList::new(py, v)?.into_any()),
        }
    }
}

impl Task {
    /// The view of `config`'s experiment, its environment seeded with `run_seed`: the
    /// library's own ([`envs::view`]), so that Python steps what the CLI runs.
    fn build(config: &ExperimentConfig, run_seed: u64) -> pegrl::error::Result<Task> {
        let mut config = config.clone();
        config.run.seed = run_seed;
        Ok(match envs::view(&config)? {
            View::Discrete(t) => Task::Discrete(t),
            View::Continuous(t) => Task::Continuous(t),
        })
    }

    fn inner(&self) -> &PegInHole {
        match self {
            Task::Discrete(t) => t.inner(),
            Task::Continuous(t) => t.inner(),
        }
    }

    fn observation_space(&self) -> Space {
        match self {
            Task::Discrete(t) => t.observation_space(),
            Task::Continuous(t) => t.observation_space(),
        }
    }

    fn action_space(&self) -> Space {
        match self {
            Task::Discrete(t) => t.action_space(),
            Task::Continuous(t) => t.action_space(),
        }
    }

    fn reset(&mut self, seed: u64) -> Obs {
        match self {
            Task::Discrete(t) => Obs::Index(t.reset(seed)),
            Task::Continuous(t) => Obs::Vector(t.reset(seed)),
        }
    }

    /// One step; `Err` is the message of an action outside the space.
    fn step(&mut self, action: &Action) -> Result<Step<Obs, PegInfo>, String> {
        match (self, action) {
            (Task::Discrete(t), Action::Index(a)) => {
                t.step(a).map(|s| map_obs(s, Obs::Index)).map_err(|e| e.to_string())
            }
            (Task::Continuous(t), Action::Vector(a)) => {
                t.step(a).map(|s| map_obs(s, Obs::Vector)).map_err(|e| e.to_string())
            }
            _ => Err("the action is not of this task's kind".into()),
        }
    }

    /// The simulator's action for the task's action `a`.
    fn peg_action(&self, a: &Action) -> Option<PegAction> {
        match (self, a) {
            (Task::Discrete(t), Action::Index(i)) => t.action(*i),
            (Task::Continuous(_), Action::Vector(v)) if v.len() == 3 => {
                Some(PegAction::Stiffness { k_xy: v[0], k_z: v[1], k_rot: v[2] })
            }
            _ => None,
        }
    }

    /// The bytes of one action in a [`History`].
    fn action_width(&self) -> usize {
        match self.action_space() {
            Space::Box { low, .. } => 8 * low.len(),
            _ => 8,
        }
    }

    /// The action of [`History`] bytes `b` (of [`Task::action_width`]).
    fn decode(&self, b: &[u8]) -> Action {
        let word = |c: &[u8]| <[u8; 8]>::try_from(c).map_or(0, u64::from_le_bytes);
        match self {
            Task::Discrete(_) => Action::Index(word(b) as usize),
            Task::Continuous(_) => {
                Action::Vector(b.chunks_exact(8).map(|c| f64::from_bits(word(c))).collect())
            }
        }
    }

    /// The stiffness (K1, K2, K3) or x displacement the action `a` applies.
    fn applied(&self, a: &Action) -> Vec<f64> {
        match self.peg_action(a) {
            Some(PegAction::Stiffness { k_xy, k_z, k_rot }) => vec![k_xy, k_z, k_rot],
            Some(PegAction::PositionX { dx_mm }) => vec![dx_mm],
            None => vec![],
        }
    }
}

/// `s` with its observation mapped by `f`.
fn map_obs<O>(s: Step<O, PegInfo>, f: fn(O) -> Obs) -> Step<Obs, PegInfo> {
    Step {
        observation: f(s.observation),
        reward: s.reward,
        terminated: s.terminated,
        truncated: s.truncated,
        info: s.info,
    }
}

/// A Python value of an overlay dict as TOML; `field` is its dotted name for errors.
fn to_toml(value: &Bound<'_, PyAny>, field: &str) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        let v: i64 = value.extract().map_err(|_| {
            PyValueError::new_err(format!("overlay field `{field}`: integer out of range"))
        })?;
        return Ok(toml::Value::Integer(v));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        let mut table = toml::map::Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("overlay field `{field}`: keys must be strings"))
            })?;
            let name = if field.is_empty() { key.clone() } else { format!("{field}.{key}") };
            table.insert(key, to_toml(&v, &name)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = value.extract()?;
        let array = items
            .iter()
            .enumerate()
            .map(|(i, v)| to_toml(v, &format!("{field}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(array));
    }
    // numpy scalars and other numbers: as a float if they convert to one.
    if let Ok(v) = value.extract::<f64>() {
        return Ok(toml::Value::Float(v));
    }
    Err(PyTypeError::new_err(format!(
        "overlay field `{field}`: a {} is not a TOML value (use bool, int, float, str, list or dict)",
        value.get_type().name()?
    )))
}

/// Resolve the configuration of `experiment` with `overlay`: None, a path (str or
/// os.PathLike) to a TOML overlay, or a dict with the same fields.
fn resolve(experiment: &str, overlay: Option<&Bound<'_, PyAny>>) -> PyResult<ExperimentConfig> {
    let kind: ExperimentKind =
        experiment.parse().map_err(|e: Error| PyValueError::new_err(format!("experiment: {e}")))?;
    let Some(overlay) = overlay.filter(|o| !o.is_none()) else {
        return overlay::resolve(Some(kind), None).map_err(value_error);
    };
    if overlay.is_instance_of::<PyDict>() {
        let user = to_toml(overlay, "")?;
        return overlay::resolve_value(Some(kind), user, "<overlay dict>").map_err(value_error);
    }
    let path: PathBuf = overlay.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "overlay: expected a TOML path or a dict, got a {}",
            overlay.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    overlay::resolve(Some(kind), Some(&path)).map_err(value_error)
}

/// A space as plain Python data: `("discrete", n)` or `("box", low, high)`.
fn space_tuple<'py>(py: Python<'py>, space: &Space) -> PyResult<Bound<'py, PyTuple>> {
    match space {
        Space::Discrete(n) => ("discrete", *n).into_pyobject(py),
        Space::Box { low, high } => {
            ("box", low.clone(), high.clone()).into_pyobject(py)?.cast_into().map_err(Into::into)
        }
        Space::OneOf(_) => {
            Err(PyValueError::new_err("a OneOf space has no Gymnasium counterpart here"))
        }
    }
}

/// The action space `scale` declares for `task`: the task's own, or [−1, 1]³.
fn declared_action_space(task: &Task, scale: Scale) -> Space {
    match (task, scale) {
        (Task::Continuous(_), Scale::Normalised) => Space::uniform_box(3, -1.0, 1.0),
        _ => task.action_space(),
    }
}

/// Parse a Python action for `task` read with `scale`: an index, or a vector of the box's
/// dimension; a normalised vector comes back as the stiffness it maps to in `range`.
fn parse_action(
    task: &Task,
    scale: Scale,
    range: [f64; 2],
    action: &Bound<'_, PyAny>,
) -> PyResult<Action> {
    match declared_action_space(task, scale) {
        Space::Discrete(n) => {
            if action.is_instance_of::<PyBool>() || action.is_instance_of::<PyFloat>() {
                return Err(PyTypeError::new_err(format!(
                    "action: expected an integer index in 0..{n}, got a {}",
                    action.get_type().name()?
                )));
            }
            let i: i64 =
                action.call_method0("__index__").and_then(|i| i.extract()).map_err(|_| {
                    PyTypeError::new_err(format!(
                        "action: expected an integer index in 0..{n}, got a {}",
                        action.get_type().name().map(|n| n.to_string()).unwrap_or_default()
                    ))
                })?;
            usize::try_from(i).ok().filter(|&i| i < n).map(Action::Index).ok_or_else(|| {
                PyValueError::new_err(format!("action: index {i} is outside Discrete({n})"))
            })
        }
        Space::Box { low, high } => {
            let mut v: Vec<f64> = action.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "action: expected a sequence of {} floats, got a {}",
                    low.len(),
                    action.get_type().name().map(|n| n.to_string()).unwrap_or_default()
                ))
            })?;
            if v.len() != low.len() {
                return Err(PyValueError::new_err(format!(
                    "action: expected shape ({},), got {} values",
                    low.len(),
                    v.len()
                )));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(PyValueError::new_err(format!("action[{i}]: {x} is not finite")));
            }
            // A bound rounded outward by a wrapper's float32 arithmetic is clamped onto it.
            let ulps = slack_ulps(scale);
            for (i, x) in v.iter_mut().enumerate() {
                let size = low[i].abs().max(high[i].abs());
                let slack = ulps * f32_ulp(size);
                if !(low[i] - slack <= *x && *x <= high[i] + slack) {
                    let what = match scale {
                        Scale::Normalised => "normalised stiffness",
                        Scale::Stiffness => "stiffness",
                    };
                    return Err(PyValueError::new_err(format!(
                        "action[{i}]: {x} is outside [{}, {}] ({what}: up to {ulps} float32 \
                         ulp(s) of {size}, {slack:e}, past a bound is clamped onto it, farther \
                         is refused)",
                        low[i], high[i]
                    )));
                }
                *x = x.clamp(low[i], high[i]);
            }
            if scale == Scale::Normalised {
                v = v.iter().map(|&a| denormalise(a, range)).collect();
            }
            Ok(Action::Vector(v))
        }
        Space::OneOf(_) => Err(PyValueError::new_err("action: OneOf spaces are not supported")),
    }
}

/// The per-step values the Python side turns into `info`: reward, terminated, truncated,
/// depth_mm, max_force_n, outcome, action label, step, applied action, duration_s, settled.
type StepTuple =
    (f64, bool, bool, f64, f64, Option<&'static str>, String, usize, Vec<f64>, f64, bool);

fn step_values(step: &Step<Obs, PegInfo>, applied: Vec<f64>) -> StepTuple {
    let i = &step.info;
    (
        step.reward,
        step.terminated,
        step.truncated,
        i.depth_mm,
        i.max_force_n,
        i.outcome.map(|o| o.as_str()),
        i.action.label(),
        i.step,
        applied,
        i.duration_s,
        i.settled,
    )
}

/// The steps of the current run, which an unpickled env replays. The sensor-noise stream
/// goes on across a run's episodes and a step draws from it as its physics goes, so only
/// the same actions stepped from the run's start bring a rebuilt task to the same state.
/// It costs 24 bytes a step (8 for a discrete task) until the next `reset(seed)`.
#[derive(Default)]
struct History {
    /// The steps taken in each episode of the run, the current one last.
    steps: Vec<u64>,
    /// Each step's action in order, little-endian: the index as a u64 (discrete task), the
    /// applied stiffness as f64s (continuous).
    actions: Vec<u8>,
}

impl History {
    fn record(&mut self, action: &Action) {
        match action {
            Action::Index(i) => self.actions.extend_from_slice(&(*i as u64).to_le_bytes()),
            Action::Vector(v) => v.iter().for_each(|x| self.actions.extend(x.to_le_bytes())),
        }
        if let Some(n) = self.steps.last_mut() {
            *n += 1;
        }
    }
}

/// What pickling carries of a `Core`: the pegrl version and the resolved configuration it
/// was made with, the run seed, the episode index, whether `reset` was called, and the
/// run's [`History`] (steps per episode, action bytes).
type RunState<'py> = (String, String, u64, u64, bool, Vec<u64>, Bound<'py, PyBytes>);

/// One peg-in-hole task, stepped from Python.
#[pyclass(module = "pegrl._core")]
struct Core {
    config: ExperimentConfig,
    task: Task,
    /// How a continuous action vector is read.
    scale: Scale,
    /// The run seed the task was built with.
    run_seed: u64,
    /// The index of the current episode within the run.
    episode: u64,
    /// Whether `reset` has been called.
    ready: bool,
    /// The last step's diagnostics and the simulator action it applied, for `render`
    /// (`None` after `reset`).
    last: Option<(PegInfo, PegAction)>,
    /// The steps of the current run, for pickling.
    history: History,
}

impl Core {
    /// Rebuild the task for the run `seed` (calibration and sensor-noise stream included).
    fn rebuild(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let config = &self.config;
        self.task = py.detach(|| Task::build(config, seed)).map_err(value_error)?;
        self.run_seed = seed;
        self.last = None;
        self.history = History::default();
        Ok(())
    }

    /// Step `history` from the start of the current run (just rebuilt): the task then stands
    /// where the pickled one stood, mid-episode included.
    fn replay(&mut self, py: Python<'_>, history: History) -> PyResult<()> {
        let width = self.task.action_width();
        let total = history.steps.iter().try_fold(0usize, |n, &k| n.checked_add(k as usize));
        if total.and_then(|n| n.checked_mul(width)) != Some(history.actions.len()) {
            return Err(PyValueError::new_err(format!(
                "pickled state: {} action bytes do not hold the {} steps it lists ({width} bytes each)",
                history.actions.len(),
                total.map_or("too many".to_string(), |n| n.to_string())
            )));
        }
        let task = &mut self.task;
        let last = py
            .detach(|| {
                let mut actions = history.actions.chunks_exact(width);
                let mut last = None;
                for (k, &n) in history.steps.iter().enumerate() {
                    task.reset(task.inner().episode_seed(k as u64));
                    last = None;
                    for i in 1..=n {
                        let Some(bytes) = actions.next() else {
                            return Err(format!("pickled state: episode {k} has no step {i}"));
                        };
                        let a = task.decode(bytes);
                        let step = task.step(&a).map_err(|e| {
                            format!("pickled state: step {i} of episode {k} is refused: {e}")
                        })?;
                        last = task.peg_action(&a).map(|p| (step.info, p));
                    }
                }
                Ok::<_, String>(last)
            })
            .map_err(PyValueError::new_err)?;
        self.last = last;
        self.history = history;
        Ok(())
    }
}

#[pymethods]
impl Core {
    /// Resolve `experiment` with `overlay` and build its task (seeded with the config's
    /// run seed until the first `reset`). With `normalised`, a continuous task takes its
    /// actions in [−1, 1]³ (refused for a discrete one).
    #[new]
    #[pyo3(signature = (experiment, overlay=None, normalised=false))]
    fn new(
        py: Python<'_>,
        experiment: &str,
        overlay: Option<&Bound<'_, PyAny>>,
        normalised: bool,
    ) -> PyResult<Self> {
        let config = resolve(experiment, overlay)?;
        let run_seed = config.run.seed;
        let task = py.detach(|| Task::build(&config, run_seed)).map_err(value_error)?;
        let scale = Scale::of(&task, normalised, experiment)?;
        Ok(Core {
            config,
            task,
            scale,
            run_seed,
            episode: 0,
            ready: false,
            last: None,
            history: History::default(),
        })
    }

    /// "discrete" or "continuous".
    #[getter]
    fn variant(&self) -> &'static str {
        match self.task {
            Task::Discrete(_) => "discrete",
            Task::Continuous(_) => "continuous",
        }
    }

    /// The experiment's name.
    #[getter]
    fn experiment(&self) -> &'static str {
        self.config.run.experiment.name()
    }

    /// The run seed of the current run.
    #[getter]
    fn run_seed(&self) -> u64 {
        self.run_seed
    }

    /// The index of the current episode within the run (0 for the first).
    #[getter]
    fn episode(&self) -> u64 {
        self.episode
    }

    /// The configuration's `task.success_depth_mm`.
    #[getter]
    fn success_depth_mm(&self) -> f64 {
        self.config.task.success_depth_mm
    }

    fn observation_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        space_tuple(py, &self.task.observation_space())
    }

    fn action_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        space_tuple(py, &declared_action_space(&self.task, self.scale))
    }

    /// The configuration's `task.max_steps`: the simulator truncates an episode there.
    #[getter]
    fn max_steps(&self) -> usize {
        self.config.task.max_steps
    }

    /// Simulated seconds of one adjustment step: `control.inner_cycles` ×
    /// `control.translation.period_s`.
    #[getter]
    fn step_seconds(&self) -> f64 {
        let c = &self.config.control;
        c.inner_cycles as f64 * c.translation.period_s
    }

    /// What an unpickled env's `resume` takes back: see [`RunState`].
    fn run_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let h = &self.history;
        (
            env!("CARGO_PKG_VERSION"),
            self.config.to_toml(),
            self.run_seed,
            self.episode,
            self.ready,
            h.steps.clone(),
            PyBytes::new(py, &h.actions),
        )
            .into_pyobject(py)
    }

    /// Stand where the pickled env of `state` ([`RunState`], from `run_state`) stood: the
    /// task is rebuilt for its run and every step of the run is stepped again, so the next
    /// step or `reset()` gives what the original's would, bit for bit. Refused when `state`
    /// comes from another pegrl version or another configuration (an overlay file that
    /// changed): replaying it would not reach the same state.
    fn resume<'py>(&mut self, py: Python<'py>, state: RunState<'py>) -> PyResult<()> {
        let (version, config, run_seed, episode, ready, steps, actions) = state;
        if version != env!("CARGO_PKG_VERSION") {
            return Err(PyValueError::new_err(format!(
                "pickled state: written by pegrl {version}, this is pegrl {}: its episodes \
                 cannot be continued here",
                env!("CARGO_PKG_VERSION")
            )));
        }
        if config != self.config.to_toml() {
            return Err(PyValueError::new_err(
                "pickled state: its configuration differs from the one resolved now from the \
                 same experiment and overlay (an overlay file that changed?): its episodes \
                 cannot be continued",
            ));
        }
        let episodes = if ready { episode.checked_add(1) } else { Some(0) };
        if episodes != Some(steps.len() as u64) {
            return Err(PyValueError::new_err(format!(
                "pickled state: the steps of {} episodes for episode index {episode} (reset \
                 called: {ready})",
                steps.len()
            )));
        }
        self.rebuild(py, run_seed)?;
        self.episode = episode;
        self.ready = ready;
        self.replay(py, History { steps, actions: actions.as_bytes().to_vec() })
    }

    /// The side view of the current state as RGB bytes, `height` rows of `width` × 3.
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyByteArray>> {
        let env = self.task.inner();
        let view = SideView::of(env, (width, height)).map_err(value_error)?;
        let last = self.last.as_ref().map(|(info, action)| (info, action));
        let frame = Frame::capture(env, last);
        let rgb = py.detach(|| view.render_rgb(&frame)).map_err(value_error)?;
        Ok(PyByteArray::new(py, &rgb))
    }

    /// Start an episode. With `run_seed`, a new run: the environment is rebuilt with that
    /// seed (calibration and sensor-noise stream included) and this is its episode 0;
    /// without, the next episode of the current run. Episode k starts from the pose seed
    /// `seeding::derive(run_seed, InitialPose, k)`, as episode k + 1 of `pegrl run`.
    /// Returns (observation, depth_mm, pose seed).
    #[pyo3(signature = (run_seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        run_seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, u64)> {
        match run_seed {
            Some(seed) => {
                self.rebuild(py, seed)?;
                self.episode = 0;
            }
            None if self.ready => self.episode += 1,
            None => self.episode = 0,
        }
        let pose_seed = self.task.inner().episode_seed(self.episode);
        let task = &mut self.task;
        let obs = py.detach(|| task.reset(pose_seed));
        self.ready = true;
        self.last = None;
        self.history.steps.push(0);
        Ok((obs.into_pyobject(py)?, self.task.inner().pose().depth_mm(), pose_seed))
    }

    /// One step; the GIL is released while the simulator runs. Returns (observation,
    /// reward, terminated, truncated, depth_mm, max_force_n, outcome, action label, step,
    /// applied stiffness or displacement, duration_s, settled).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, StepTuple)> {
        if !self.ready {
            return Err(PyValueError::new_err("step: call reset() before step()"));
        }
        let range = self.config.continuous.stiffness_range;
        let action = parse_action(&self.task, self.scale, range, action)?;
        let task = &mut self.task;
        let step = py
            .detach(|| task.step(&action))
            .map_err(|e| PyValueError::new_err(format!("action: {e}")))?;
        let values = step_values(&step, self.task.applied(&action));
        self.last = self.task.peg_action(&action).map(|a| (step.info.clone(), a));
        self.history.record(&action);
        Ok((step.observation.into_pyobject(py)?, values))
    }

    /// The resolved configuration as TOML, with `run.seed` and `run.episodes` set: the
    /// `config.toml` of a run folder.
    fn config_toml(&self, run_seed: u64, episodes: usize) -> PyResult<String> {
        let mut c = self.config.clone();
        c.run.seed = run_seed;
        c.run.episodes = episodes;
        c.validate("<run folder>").map_err(value_error)?;
        Ok(c.to_toml())
    }
}

/// Run `episodes` episodes of `experiment` (with `overlay`, actions read as `normalised`
/// or not) under `run_seed` in a pure Rust loop, taking `actions[i % len]` at step i of
/// each episode, or with `per_episode` `actions[k][i]` at step i of episode k (the same
/// episodes as a Python loop that recorded its actions, a random policy's included). No
/// Python runs while it steps (the GIL is released). Returns (per-step rows, seconds each
/// `step` took alone), each row (episode, step, observation, and the values of `Core.step`).
#[pyfunction]
#[pyo3(signature = (experiment, overlay, run_seed, episodes, actions, normalised=false, per_episode=false))]
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn native_rollout<'py>(
    py: Python<'py>,
    experiment: &str,
    overlay: Option<&Bound<'py, PyAny>>,
    run_seed: u64,
    episodes: u64,
    actions: &Bound<'py, PyList>,
    normalised: bool,
    per_episode: bool,
) -> PyResult<(Vec<(u64, usize, Bound<'py, PyAny>, StepTuple)>, Vec<f64>)> {
    let config = resolve(experiment, overlay)?;
    let mut task = py.detach(|| Task::build(&config, run_seed)).map_err(value_error)?;
    let (scale, range) =
        (Scale::of(&task, normalised, experiment)?, config.continuous.stiffness_range);
    let parse = |list: &Bound<'py, PyAny>, field: &str| -> PyResult<Vec<Action>> {
        let list = list.cast::<PyList>().map_err(|_| {
            PyTypeError::new_err(format!("{field}: expected a list of an episode's actions"))
        })?;
        list.iter().map(|a| parse_action(&task, scale, range, &a)).collect()
    };
    let lists = if per_episode {
        if actions.len() as u64 != episodes {
            return Err(PyValueError::new_err(format!(
                "actions: {} lists for {episodes} episodes (per_episode: one list an episode)",
                actions.len()
            )));
        }
        actions
            .iter()
            .enumerate()
            .map(|(k, l)| parse(&l, &format!("actions[{k}]")))
            .collect::<PyResult<Vec<_>>>()?
    } else {
        vec![parse(actions.as_any(), "actions")?]
    };
    if lists.first().is_some_and(Vec::is_empty) && !per_episode {
        return Err(PyValueError::new_err("actions: the list is empty"));
    }
    let (trace, seconds) = py
        .detach(|| {
            let mut trace = Vec::new();
            let mut seconds = Vec::new();
            for k in 0..episodes {
                let seed = task.inner().episode_seed(k);
                task.reset(seed);
                for i in 0.. {
                    let a = if per_episode {
                        lists[k as usize].get(i).ok_or_else(|| {
                            format!(
                                "actions[{k}]: its {i} actions end before the episode does \
                                 (per_episode)"
                            )
                        })?
                    } else {
                        &lists[0][i % lists[0].len()]
                    };
                    let t0 = Instant::now();
                    let step = task.step(a).map_err(|e| format!("action: {e}"))?;
                    seconds.push(t0.elapsed().as_secs_f64());
                    let done = step.done();
                    let applied = task.applied(a);
                    trace.push((k, step, applied));
                    if done {
                        break;
                    }
                }
            }
            Ok::<_, String>((trace, seconds))
        })
        .map_err(PyValueError::new_err)?;
    let rows = trace
        .into_iter()
        .map(|(k, step, applied)| {
            let values = step_values(&step, applied);
            Ok((k, step.info.step, step.observation.into_pyobject(py)?, values))
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok((rows, seconds))
}

/// Make `folder` ready for a run, as `pegrl run` claims its folder
/// (`pegrl::store::claim::claim`): refused, untouched, when it holds files pegrl does
/// not write in a run folder, or (unless `replace`) any file it does, finished or not;
/// then the files pegrl writes there are removed, and the folder created if missing.
#[pyfunction]
#[pyo3(signature = (folder, replace=false))]
fn claim_run_folder(folder: PathBuf, replace: bool) -> PyResult<()> {
    claim::claim(&folder, FolderKind::Run, replace, None).map_err(folder_error)
}

/// Write `text` to `path` whole or not at all (a temporary file renamed over it), as pegrl
/// writes every file: a file half written by a killed process is pegrl's temporary, which
/// the next claim removes, never a truncated `config.toml`.
#[pyfunction]
fn write_file(path: PathBuf, text: &str) -> PyResult<()> {
    pegrl::io::write_atomic(&path, text.as_bytes()).map_err(folder_error)
}

/// Write `folder/DONE`, the manifest of the run folder's files (the files a run folder may
/// hold that are there now, with sizes and SHA-256), last: `pegrl compare` then verifies
/// them. Returns the names it lists.
#[pyfunction]
fn write_run_manifest(folder: PathBuf) -> PyResult<Vec<String>> {
    let m = manifest::write(&folder, FolderKind::Run, None).map_err(folder_error)?;
    Ok(m.files.into_iter().map(|f| f.path).collect())
}

/// The `task.max_steps` of `experiment` resolved with `overlay` (as `Core` takes them),
/// without building the task: what the registry's `max_episode_steps` says.
#[pyfunction]
#[pyo3(signature = (experiment, overlay=None))]
fn task_max_steps(experiment: &str, overlay: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    Ok(resolve(experiment, overlay)?.task.max_steps)
}

/// The names of the experiments, in the paper's order.
#[pyfunction]
fn experiments() -> Vec<&'static str> {
    ExperimentKind::ALL.iter().map(|k| k.name()).collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Core>()?;
    m.add_function(wrap_pyfunction!(native_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(experiments, m)?)?;
    m.add_function(wrap_pyfunction!(task_max_steps, m)?)?;
    m.add_function(wrap_pyfunction!(claim_run_folder, m)?)?;
    m.add_function(wrap_pyfunction!(write_file, m)?)?;
    m.add_function(wrap_pyfunction!(write_run_manifest, m)?)?;
    m.add("RunFolderRefused", m.py().get_type::<RunFolderRefused>())?;
    m.add("RENDER_SIZE_RANGE", render::SIZE_RANGE)?;
    m.add("RENDER_DEFAULT_SIZE", render::DEFAULT_SIZE)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
