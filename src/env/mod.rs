//! The Gymnasium-style environment contract that every agent drives.
//!
//! An environment is reset with a seed and then stepped with actions until it reports
//! `terminated` (the task ended: success or failure) or `truncated` (a time limit cut the
//! episode short). Agents are generic over this trait, so the same SARSA(λ) or DDPG code
//! that learns peg-in-hole insertion runs on a toy chain or a point mass in the tests.
//!
//! Here: the traits ([`Environment`], [`Agent`]), [`Space`] and [`check_env`]; the peg task
//! ([`peg`], docs/model.md §1–3), its views for each learner ([`tasks`]), the fuzzy reward
//! ([`reward`], §4), the episode loop ([`runner`]) and how an episode ends ([`Outcome`]).
//! This layer builds on `sim` and `fuzzy` and knows nothing of any learner.

pub mod check;
mod outcome;
pub mod peg;
pub mod render;
pub mod reward;
pub mod runner;
pub mod tasks;

pub use check::check_env;
pub use outcome::Outcome;

/// The set an observation or an action belongs to, as in Gymnasium's `spaces`.
#[derive(Debug, Clone, PartialEq)]
pub enum Space {
    /// The integers `0..n`.
    Discrete(usize),
    /// A box of finite real vectors, `low[i] ≤ x[i] ≤ high[i]`. A bound may be infinite
    /// (an unbounded dimension); the elements themselves are always finite.
    Box {
        /// Lower bound per dimension.
        low: Vec<f64>,
        /// Upper bound per dimension.
        high: Vec<f64>,
    },
    /// Exactly one of the member spaces (Gymnasium's `OneOf`): an element is the index of a
    /// member and an element of that member, as for an action that is one of several kinds.
    OneOf(Vec<Space>),
}

/// An element of a [`Space`], independent of the Rust type an environment uses for it:
/// what [`Space::contains`] tests and [`Space::sample`] draws.
#[derive(Debug, Clone, PartialEq)]
pub enum Element {
    /// An element of [`Space::Discrete`].
    Discrete(usize),
    /// An element of [`Space::Box`].
    Box(Vec<f64>),
    /// Member `.0` of a [`Space::OneOf`] and its element.
    OneOf(usize, std::boxed::Box<Element>),
}

/// An observation or action type that maps onto an [`Element`], so that generic code
/// ([`check_env`]) can test it against a space and draw it from one.
pub trait AsElement: Sized {
    /// The element this value stands for.
    fn to_element(&self) -> Element;
    /// The value standing for `element`, or `None` when this type cannot represent it (e.g.
    /// a box element of the wrong dimension for a fixed-size type).
    fn from_element(element: &Element) -> Option<Self>;
}

impl AsElement for usize {
    fn to_element(&self) -> Element {
        Element::Discrete(*self)
    }

    fn from_element(element: &Element) -> Option<Self> {
        match element {
            Element::Discrete(n) => Some(*n),
            _ => None,
        }
    }
}

impl AsElement for Vec<f64> {
    fn to_element(&self) -> Element {
        Element::Box(self.clone())
    }

    fn from_element(element: &Element) -> Option<Self> {
        match element {
            Element::Box(x) => Some(x.clone()),
            _ => None,
        }
    }
}

impl Space {
    /// Number of elements of a discrete space, the dimension of a box, or the number of
    /// members of a [`Space::OneOf`].
    pub fn size(&self) -> usize {
        match self {
            Space::Discrete(n) => *n,
            Space::Box { low, .. } => low.len(),
            Space::OneOf(members) => members.len(),
        }
    }

    /// A box whose every dimension is `[low, high]`.
    pub fn uniform_box(dim: usize, low: f64, high: f64) -> Space {
        Space::Box { low: vec![low; dim], high: vec![high; dim] }
    }

    /// Whether `element` lies in the space: the right kind, the right dimension, finite
    /// and within the bounds.
    pub fn contains(&self, element: &Element) -> bool {
        match (self, element) {
            (Space::Discrete(n), Element::Discrete(i)) => i < n,
            (Space::Box { low, high }, Element::Box(x)) => {
                x.len() == low.len()
                    && x.iter()
                        .zip(low.iter().zip(high))
                        .all(|(v, (lo, hi))| v.is_finite() && lo <= v && v <= hi)
            }
            (Space::OneOf(members), Element::OneOf(i, e)) => {
                members.get(*i).is_some_and(|m| m.contains(e))
            }
            _ => false,
        }
    }

    /// Whether the space itself is well formed: a non-empty discrete set, bounds that are
    /// not NaN with `low ≤ high`, members that are well formed.
    pub(crate) fn is_valid(&self) -> bool {
        match self {
            Space::Discrete(n) => *n > 0,
            Space::Box { low, high } => {
                low.len() == high.len() && low.iter().zip(high).all(|(lo, hi)| lo <= hi)
            }
            Space::OneOf(members) => !members.is_empty() && members.iter().all(Space::is_valid),
        }
    }

    /// Draw an element: uniform on a discrete set and on a bounded dimension; an unbounded
    /// dimension draws, as Gymnasium does, a normal (both sides open) or an exponential
    /// from its finite bound; a [`Space::OneOf`] draws its member uniformly.
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Element {
        use rand::RngExt;
        use rand_distr::{Distribution, Exp1, StandardNormal};
        match self {
            Space::Discrete(n) => Element::Discrete(rng.random_range(0..*n)),
            Space::Box { low, high } => Element::Box(
                low.iter()
                    .zip(high)
                    .map(|(&lo, &hi)| match (lo.is_finite(), hi.is_finite()) {
                        (true, true) => lo + (hi - lo) * rng.random::<f64>(),
                        (true, false) => lo + Distribution::<f64>::sample(&Exp1, rng),
                        (false, true) => hi - Distribution::<f64>::sample(&Exp1, rng),
                        (false, false) => StandardNormal.sample(rng),
                    })
                    .collect(),
            ),
            Space::OneOf(members) => {
                let i = rng.random_range(0..members.len());
                Element::OneOf(i, std::boxed::Box::new(members[i].sample(rng)))
            }
        }
    }

    /// Elements just outside the space, for checking that an environment rejects them:
    /// the first index past a discrete set; per box dimension a value below a finite lower
    /// and above a finite upper bound; NaN and ±∞; one dimension too many and too few; an
    /// unknown member of a [`Space::OneOf`] and each member's own outside elements.
    pub fn outside(&self) -> Vec<Element> {
        match self {
            Space::Discrete(n) => vec![Element::Discrete(*n), Element::Discrete(usize::MAX)],
            Space::Box { low, high } => {
                let inside = box_interior(low, high);
                let with = |i: usize, v: f64| {
                    let mut x = inside.clone();
                    x[i] = v;
                    Element::Box(x)
                };
                let mut out = Vec::new();
                for i in 0..inside.len() {
                    // A step of at least 1 leaves the box even where 1 ulp would round back.
                    if low[i].is_finite() {
                        out.push(with(i, low[i] - low[i].abs().max(1.0)));
                    }
                    if high[i].is_finite() {
                        out.push(with(i, high[i] + high[i].abs().max(1.0)));
                    }
                    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                        out.push(with(i, v));
                    }
                }
                let mut longer = inside.clone();
                longer.push(0.0);
                out.push(Element::Box(longer));
                if let Some((_, shorter)) = inside.split_last() {
                    out.push(Element::Box(shorter.to_vec()));
                }
                out
            }
            Space::OneOf(members) => {
                let mut out = vec![Element::OneOf(
                    members.len(),
                    std::boxed::Box::new(members[0].interior()),
                )];
                for (i, m) in members.iter().enumerate() {
                    out.extend(
                        m.outside().into_iter().map(|e| Element::OneOf(i, std::boxed::Box::new(e))),
                    );
                }
                out
            }
        }
    }

    /// An element of the space that does not depend on chance (a box's midpoint, or its
    /// finite bound where the other is infinite).
    pub(crate) fn interior(&self) -> Element {
        match self {
            Space::Discrete(_) => Element::Discrete(0),
            Space::Box { low, high } => Element::Box(box_interior(low, high)),
            Space::OneOf(members) => Element::OneOf(0, std::boxed::Box::new(members[0].interior())),
        }
    }
}

fn box_interior(low: &[f64], high: &[f64]) -> Vec<f64> {
    low.iter()
        .zip(high)
        .map(|(&lo, &hi)| match (lo.is_finite(), hi.is_finite()) {
            (true, true) => 0.5 * (lo + hi),
            (true, false) => lo,
            (false, true) => hi,
            (false, false) => 0.0,
        })
        .collect()
}

/// An action outside the environment's action space: what [`Environment::step`] returns
/// instead of clamping or filling the action in.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionError {
    /// The rejected action, as `{:?}` prints it.
    pub action: String,
    /// The space it is not in.
    pub space: Space,
}

impl ActionError {
    /// The error for `action`, which is not in `space`.
    pub fn new(action: &impl std::fmt::Debug, space: Space) -> Self {
        ActionError { action: format!("{action:?}"), space }
    }
}

impl std::fmt::Display for ActionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "action {} is outside the action space {:?}", self.action, self.space)
    }
}

impl std::error::Error for ActionError {}

impl From<ActionError> for crate::error::Error {
    fn from(e: ActionError) -> Self {
        crate::error::Error::Other(e.to_string())
    }
}

/// What one call of [`Environment::step`] returns.
#[derive(Debug, Clone)]
pub struct Step<O, I> {
    /// The observation after the action.
    pub observation: O,
    /// The reward for the transition.
    pub reward: f64,
    /// The episode reached a terminal state of the task (success or failure); no bootstrap.
    pub terminated: bool,
    /// The episode was cut short by a limit outside the task (a step budget); bootstrap.
    pub truncated: bool,
    /// Diagnostics that are not part of the observation.
    pub info: I,
}

impl<O, I> Step<O, I> {
    /// The episode is over, for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// What [`Environment::step`] returns: the step, or why the action was rejected.
pub type StepResult<O, I> = Result<Step<O, I>, ActionError>;

/// A reinforcement-learning environment with Gymnasium's `reset(seed)` / `step(action)`.
pub trait Environment {
    /// What the agent sees.
    type Observation: Clone;
    /// What the agent does.
    type Action: Clone;
    /// Per-step diagnostics (for logging, not for learning).
    type Info: Clone;

    /// The space observations live in.
    fn observation_space(&self) -> Space;
    /// The space actions live in.
    fn action_space(&self) -> Space;
    /// Start a new episode whose random initial state is drawn from `seed` alone.
    fn reset(&mut self, seed: u64) -> Self::Observation;
    /// Apply one action and advance the environment by one step.
    ///
    /// # Errors
    /// An action outside [`action_space`](Self::action_space) is rejected with
    /// [`ActionError`] before anything changes: the environment is left as it was.
    fn step(&mut self, action: &Self::Action) -> StepResult<Self::Observation, Self::Info>;
}

/// A controller or learner that drives an [`Environment`].
///
/// The episode loop in [`crate::env::runner`] calls, per episode, `begin_episode`, then
/// alternately `act` and (when learning) `learn`, then `end_episode`.
pub trait Agent<E: Environment> {
    /// Choose an action. With `explore` false the agent acts greedily (no ε, no noise):
    /// that is how a saved policy is evaluated.
    fn act(&mut self, observation: &E::Observation, explore: bool) -> E::Action;

    /// Learn from the transition `(observation, action) → step`. Only called in training.
    fn learn(
        &mut self,
        observation: &E::Observation,
        action: &E::Action,
        step: &Step<E::Observation, E::Info>,
    );

    /// Called before the first `act` of an episode.
    fn begin_episode(&mut self) {}

    /// Called after the last step of an episode.
    fn end_episode(&mut self) {}
}
