//! A checker of the [`Environment`] contract, modelled on Gymnasium's
//! `gymnasium.utils.env_checker.check_env`: run it on your own environment before you
//! train on it.
//!
//! ```no_run
//! use pegrl::env::check::CheckOptions;
//! use pegrl::env::peg::{PegEnvConfig, PegInHole};
//!
//! # fn main() -> pegrl::error::Result<()> {
//! let make = || PegInHole::new(PegEnvConfig::default(), 1).expect("the defaults are valid");
//! // Its sensor noise runs across the episodes of a run: see `reset_fixes_episode`.
//! let options = CheckOptions { rollouts: 3, reset_fixes_episode: false, ..Default::default() };
//! let summary = pegrl::env::check_env(make, &options)?;
//! assert!(summary.rejected > 0);
//! # Ok(()) }
//! ```

use crate::env::{AsElement, Element, Environment};
use crate::error::{Error, Result};
use crate::seeding::{self, Stream};
use std::fmt::Debug;

/// What [`check_env`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckOptions {
    /// Seeds the episodes' reset seeds and the random actions, so a failure is
    /// reproducible.
    pub seed: u64,
    /// Episodes to run.
    pub rollouts: usize,
    /// Step cap of an episode that neither terminates nor truncates.
    pub max_steps: usize,
    /// `reset(seed)` alone fixes the episode (Gymnasium's rule): the same seed gives the
    /// same first observation and, under the same actions, the same episode, whatever ran
    /// before. Clear it for an environment that draws from a stream of its own across
    /// episodes (as [`PegInHole`](crate::env::peg::PegInHole)'s sensor noise does); the
    /// check then requires the same only of a freshly built environment given the same
    /// calls.
    pub reset_fixes_episode: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions { seed: 0, rollouts: 10, max_steps: 1000, reset_fixes_episode: true }
    }
}

/// What [`check_env`] exercised, so a caller can tell a thorough check from a trivial one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckSummary {
    /// Steps taken with random in-space actions in the first pass (the determinism checks
    /// repeat them).
    pub steps: usize,
    /// Rollouts that ended with `terminated`.
    pub terminated: usize,
    /// Rollouts that ended with `truncated`.
    pub truncated: usize,
    /// Out-of-space actions tried (all rejected).
    pub rejected: usize,
}

/// One step as the checker compares it: the observation's element, the reward's bits,
/// and the two flags.
type Record = (Element, u64, bool, bool);

/// One episode of the first pass: its reset seed, first observation, actions and steps.
struct Rollout<A> {
    seed: u64,
    start: Element,
    actions: Vec<A>,
    records: Vec<Record>,
}

/// Check that the environments `make` builds keep the contract of [`Environment`]:
///
/// - both spaces are well formed;
/// - every observation of `options.rollouts` episodes, started with seeds derived from
///   `options.seed` and driven by actions drawn from the action space (at most
///   `options.max_steps` per episode), lies in the observation space (so its kind and
///   dimension match), and every reward is finite;
/// - `terminated` and `truncated` are never both true;
/// - with [`CheckOptions::reset_fixes_episode`], `reset` with the same seed gives the same
///   first observation and, under the same actions, the same episode, after other episodes
///   have run;
/// - a second environment from `make`, given the same calls, returns the same every time;
/// - each representable action of [`Space::outside`](crate::env::Space::outside) is
///   rejected with an error, and the rejections change nothing: the second environment,
///   which is not offered them, continues identically.
///
/// `make` is called twice. Actions are drawn from the [`Stream::Exploration`] stream of
/// `options.seed`.
///
/// # Errors
/// [`Error::Other`] naming the first broken rule, the rollout and the step.
pub fn check_env<E, F>(mut make: F, options: &CheckOptions) -> Result<CheckSummary>
where
    F: FnMut() -> E,
    E: Environment,
    E::Observation: AsElement,
    E::Action: AsElement + Debug,
{
    let mut env = make();
    let mut summary = CheckSummary { steps: 0, terminated: 0, truncated: 0, rejected: 0 };
    let rollouts = random_rollouts(&mut env, options, &mut summary)?;
    if options.reset_fixes_episode {
        replay_all(&mut env, &rollouts, "the same seed again")?;
    }
    let first = rollouts.first();
    let after_rejections = reject_outside(&mut env, first, &mut summary)?;
    // The same calls, without the rejected actions, on a second environment.
    let mut twin = make();
    replay_all(&mut twin, &rollouts, "a second environment")?;
    if options.reset_fixes_episode {
        replay_all(&mut twin, &rollouts, "a second environment, the same seed again")?;
    }
    if let Some(first) = first {
        twin.reset(first.seed);
        let twin_steps = steps(&mut twin, &first.actions, "a second environment")?;
        if twin_steps != after_rejections {
            return fail(format!(
                "rejected actions changed the environment: after them rollout 0 went \
                 {after_rejections:?}, without them {twin_steps:?}"
            ));
        }
    }
    Ok(summary)
}

/// The first pass: both spaces well formed, then `options.rollouts` episodes of random
/// in-space actions, each observation in its space, each reward finite, never both
/// `terminated` and `truncated`. Counts its steps and endings into `summary`.
fn random_rollouts<E>(
    env: &mut E,
    options: &CheckOptions,
    summary: &mut CheckSummary,
) -> Result<Vec<Rollout<E::Action>>>
where
    E: Environment,
    E::Observation: AsElement,
    E::Action: AsElement + Debug,
{
    let observation_space = env.observation_space();
    let action_space = env.action_space();
    for (name, space) in [("observation", &observation_space), ("action", &action_space)] {
        if !space.is_valid() {
            return fail(format!("the {name} space {space:?} is not well formed"));
        }
    }
    let observe = |obs: &E::Observation, context: &str| -> Result<Element> {
        let element = obs.to_element();
        if observation_space.contains(&element) {
            Ok(element)
        } else {
            fail(format!(
                "{context}: observation {element:?} is outside the observation space \
                 {observation_space:?}"
            ))
        }
    };
    let mut rollouts = Vec::with_capacity(options.rollouts);
    for r in 0..options.rollouts {
        let seed = seeding::derive(options.seed, Stream::InitialPose, r as u64);
        let mut rng = seeding::rng(options.seed, Stream::Exploration, r as u64);
        let start = observe(&env.reset(seed), &format!("rollout {r}, reset"))?;
        let mut actions = Vec::new();
        let mut records = Vec::new();
        for t in 1..=options.max_steps {
            let element = action_space.sample(&mut rng);
            let Some(action) = E::Action::from_element(&element) else {
                return fail(format!(
                    "the action type cannot represent {element:?}, drawn from its own action \
                     space {action_space:?}"
                ));
            };
            let context = format!("rollout {r}, step {t}");
            let step = match env.step(&action) {
                Ok(step) => step,
                Err(e) => return fail(format!("{context}: an in-space action was rejected: {e}")),
            };
            let obs = observe(&step.observation, &context)?;
            if !step.reward.is_finite() {
                return fail(format!("{context}: the reward {} is not finite", step.reward));
            }
            if step.terminated && step.truncated {
                return fail(format!("{context}: terminated and truncated are both true"));
            }
            actions.push(action);
            records.push((obs, step.reward.to_bits(), step.terminated, step.truncated));
            summary.steps += 1;
            if step.terminated || step.truncated {
                summary.terminated += usize::from(step.terminated);
                summary.truncated += usize::from(step.truncated);
                break;
            }
        }
        rollouts.push(Rollout { seed, start, actions, records });
    }
    Ok(rollouts)
}

/// Every representable out-of-space action ([`Space::outside`](crate::env::Space::outside))
/// at the start of the first episode, each of which must be rejected (counted into
/// `summary`); then that episode's actions again: its steps after the rejections, which a
/// second environment never offered them must repeat.
fn reject_outside<E>(
    env: &mut E,
    first: Option<&Rollout<E::Action>>,
    summary: &mut CheckSummary,
) -> Result<Vec<Record>>
where
    E: Environment,
    E::Observation: AsElement,
    E::Action: AsElement + Debug,
{
    let action_space = env.action_space();
    if let Some(first) = first {
        env.reset(first.seed);
    }
    for element in action_space.outside() {
        let Some(action) = E::Action::from_element(&element) else { continue };
        if env.step(&action).is_ok() {
            return fail(format!(
                "the out-of-space action {action:?} was accepted by the action space \
                 {action_space:?}"
            ));
        }
        summary.rejected += 1;
    }
    match first {
        Some(first) => steps(env, &first.actions, "after the rejected actions"),
        None => Ok(Vec::new()),
    }
}

fn fail<T>(what: String) -> Result<T> {
    Err(Error::Other(format!("check_env: {what}")))
}

/// Reset `env` and replay every rollout, comparing with the first pass.
fn replay_all<E>(env: &mut E, rollouts: &[Rollout<E::Action>], context: &str) -> Result<()>
where
    E: Environment,
    E::Observation: AsElement,
{
    for (r, rollout) in rollouts.iter().enumerate() {
        let start = env.reset(rollout.seed).to_element();
        if start != rollout.start {
            return fail(format!(
                "{context}: rollout {r}: reset with the same seed gave {:?}, then {start:?}",
                rollout.start
            ));
        }
        let records = steps(env, &rollout.actions, context)?;
        if let Some(t) = (0..records.len()).find(|&t| records[t] != rollout.records[t]) {
            return fail(format!(
                "{context}: rollout {r}, step {}: the same seed and actions gave {:?}, first \
                 {:?}",
                t + 1,
                records[t],
                rollout.records[t]
            ));
        }
    }
    Ok(())
}

/// Step `env` with `actions`, recording each step.
fn steps<E>(env: &mut E, actions: &[E::Action], context: &str) -> Result<Vec<Record>>
where
    E: Environment,
    E::Observation: AsElement,
{
    actions
        .iter()
        .enumerate()
        .map(|(t, action)| {
            let step = env.step(action).map_err(|e| {
                Error::Other(format!("check_env: {context}, replayed step {}: {e}", t + 1))
            })?;
            Ok((
                step.observation.to_element(),
                step.reward.to_bits(),
                step.terminated,
                step.truncated,
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{ActionError, Space, Step, StepResult};

    /// A counter that ends after three steps; `clamp` makes it accept any action.
    struct Counter {
        n: usize,
        clamp: bool,
    }

    impl Environment for Counter {
        type Observation = usize;
        type Action = usize;
        type Info = ();

        fn observation_space(&self) -> Space {
            Space::Discrete(4)
        }

        fn action_space(&self) -> Space {
            Space::Discrete(2)
        }

        fn reset(&mut self, _seed: u64) -> usize {
            self.n = 0;
            0
        }

        fn step(&mut self, action: &usize) -> StepResult<usize, ()> {
            if *action >= 2 && !self.clamp {
                return Err(ActionError::new(action, self.action_space()));
            }
            self.n += 1;
            Ok(Step {
                observation: self.n,
                reward: 1.0,
                terminated: self.n == 3,
                truncated: false,
                info: (),
            })
        }
    }

    #[test]
    fn a_correct_environment_passes_and_a_clamping_one_fails() {
        let options = CheckOptions { seed: 1, rollouts: 4, max_steps: 10, ..Default::default() };
        let summary = check_env(|| Counter { n: 0, clamp: false }, &options).unwrap();
        assert_eq!(summary, CheckSummary { steps: 12, terminated: 4, truncated: 0, rejected: 2 });
        let e = check_env(|| Counter { n: 0, clamp: true }, &options).unwrap_err().to_string();
        assert!(e.contains("out-of-space action 2 was accepted"), "{e}");
    }

    #[test]
    fn an_observation_outside_the_space_fails() {
        // Without the step limit the counter runs past its observation space.
        struct Runaway(Counter);
        impl Environment for Runaway {
            type Observation = usize;
            type Action = usize;
            type Info = ();
            fn observation_space(&self) -> Space {
                self.0.observation_space()
            }
            fn action_space(&self) -> Space {
                self.0.action_space()
            }
            fn reset(&mut self, seed: u64) -> usize {
                self.0.reset(seed)
            }
            fn step(&mut self, a: &usize) -> StepResult<usize, ()> {
                let s = self.0.step(a)?;
                Ok(Step { terminated: false, ..s })
            }
        }
        let options = CheckOptions { seed: 1, rollouts: 1, max_steps: 10, ..Default::default() };
        let e = check_env(|| Runaway(Counter { n: 0, clamp: false }), &options).unwrap_err();
        assert!(e.to_string().contains("rollout 0, step 4: observation Discrete(4) is outside"));
    }

    /// Its first observation counts the episodes run so far: deterministic per run, not
    /// per reset seed.
    struct Leaky {
        episodes: usize,
        inner: Counter,
    }

    impl Environment for Leaky {
        type Observation = usize;
        type Action = usize;
        type Info = ();
        fn observation_space(&self) -> Space {
            self.inner.observation_space()
        }
        fn action_space(&self) -> Space {
            self.inner.action_space()
        }
        fn reset(&mut self, seed: u64) -> usize {
            self.episodes += 1;
            self.inner.reset(seed) + self.episodes % 2
        }
        fn step(&mut self, a: &usize) -> StepResult<usize, ()> {
            self.inner.step(a)
        }
    }

    #[test]
    fn a_reset_that_does_not_fix_the_episode_fails_unless_declared() {
        let make = || Leaky { episodes: 0, inner: Counter { n: 0, clamp: false } };
        let strict = CheckOptions { seed: 2, rollouts: 3, max_steps: 10, ..Default::default() };
        let e = check_env(make, &strict).unwrap_err().to_string();
        assert!(e.contains("reset with the same seed gave"), "{e}");
        let per_run = CheckOptions { reset_fixes_episode: false, ..strict };
        check_env(make, &per_run).unwrap();
    }

    #[test]
    fn outside_elements_are_outside_and_samples_inside() {
        let spaces = [
            Space::Discrete(3),
            Space::Box {
                low: vec![-1.0, 0.0, f64::NEG_INFINITY],
                high: vec![1.0, f64::INFINITY, 2.0],
            },
            Space::OneOf(vec![Space::uniform_box(3, 0.1, 4.0), Space::uniform_box(1, -1.0, 1.0)]),
        ];
        let mut rng = seeding::rng(3, Stream::Exploration, 0);
        for space in &spaces {
            assert!(space.is_valid());
            assert!(space.contains(&space.interior()));
            assert!((0..200).all(|_| space.contains(&space.sample(&mut rng))), "{space:?}");
            let outside = space.outside();
            assert!(outside.len() >= 2);
            assert!(outside.iter().all(|e| !space.contains(e)), "{space:?}");
        }
        assert!(!Space::uniform_box(1, 1.0, 0.0).is_valid());
        assert!(!Space::Discrete(0).is_valid());
    }
}
