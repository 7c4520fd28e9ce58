//! Every environment of the crate and of its tests passes `pegrl::env::check_env`, and the
//! peg-in-hole views reject what their spaces exclude.

mod support;

use pegrl::config::ExperimentConfig;
use pegrl::config::kind::ExperimentKind;
use pegrl::env::check::CheckOptions;
use pegrl::env::peg::{PegAction, PegInHole, PegObservation};
use pegrl::env::tasks::{ContinuousPeg, DepthBins};
use pegrl::env::{Element, Environment, Space, check_env};
use pegrl::sim::wrench::Wrench;
use support::{Chain, PointMass, Regulator};

/// The peg task's checks: a few episodes, capped (each step runs 80 inner cycles). Its
/// sensor noise is one stream per run, so `reset(seed)` fixes the start pose but not the
/// noise: only a freshly built environment repeats an episode bit for bit.
fn peg_options(seed: u64) -> CheckOptions {
    CheckOptions { seed, rollouts: 4, max_steps: 40, reset_fixes_episode: false }
}

fn toy_options() -> CheckOptions {
    CheckOptions { seed: 1, rollouts: 20, max_steps: 200, reset_fixes_episode: true }
}

fn config() -> ExperimentConfig {
    ExperimentConfig::defaults(ExperimentKind::Sarsa)
}

fn peg() -> PegInHole {
    PegInHole::new(config().env_config(), 3).unwrap()
}

/// The SARSA view exactly as the `sarsa` (stiffness) or `position` experiment builds it.
fn depth_bins(position: bool) -> DepthBins {
    let d = config().discrete;
    let actions = if position {
        d.position_actions_mm.iter().map(|&dx| PegAction::PositionX { dx_mm: dx }).collect()
    } else {
        d.stiffness_actions.iter().map(|&k| PegAction::uniform(k)).collect()
    };
    DepthBins::new(peg(), d.depth_bins_mm, actions).unwrap()
}

/// The DDPG view exactly as the `ddpg` experiment builds it.
fn continuous() -> ContinuousPeg {
    let c = config().continuous;
    ContinuousPeg::new(peg(), c.observation_scale, c.stiffness_range).unwrap()
}

#[test]
fn the_test_chain_keeps_the_contract() {
    let summary = check_env(Chain::new, &toy_options()).unwrap();
    assert!(summary.terminated + summary.truncated == 20, "{summary:?}");
    assert!(summary.rejected >= 2, "{summary:?}");
}

#[test]
fn the_test_point_mass_keeps_the_contract() {
    let summary = check_env(PointMass::new, &toy_options()).unwrap();
    assert_eq!(summary.truncated, 20, "{summary:?}");
    assert_eq!(summary.steps, 20 * support::HORIZON);
    assert!(summary.rejected >= 6, "{summary:?}");
}

#[test]
fn the_test_regulator_keeps_the_contract() {
    let summary = check_env(Regulator::new, &toy_options()).unwrap();
    assert_eq!(summary.truncated, 20, "{summary:?}");
    assert_eq!(summary.steps, 20 * support::REGULATOR_HORIZON);
    assert!(summary.rejected >= 6, "{summary:?}");
}

#[test]
fn peg_in_hole_keeps_the_contract() {
    let summary = check_env(peg, &peg_options(5)).unwrap();
    // Both kinds of action were rejected out of range, and an unknown kind too.
    assert!(summary.rejected >= 10, "{summary:?}");
    assert!(summary.steps >= 4, "{summary:?}");
}

#[test]
fn the_sarsa_and_position_views_keep_the_contract() {
    for position in [false, true] {
        let summary = check_env(|| depth_bins(position), &peg_options(6)).unwrap();
        assert_eq!(summary.rejected, 2, "position {position}: {summary:?}");
    }
}

#[test]
fn the_ddpg_view_keeps_the_contract() {
    let summary = check_env(continuous, &peg_options(7)).unwrap();
    assert!(summary.rejected >= 3 * 5 + 2, "{summary:?}");
}

/// The states DDPG actually meets, not only those of random actions: episodes of the
/// `ddpg` experiment's softest, default and stiffest constant actions stay in the declared
/// box; and a state at the floor of the hole and the reading of a step that broke
/// the 40 N limit, which the old [−1, 1]⁸ excluded, are in it too.
#[test]
fn ddpg_states_lie_in_the_declared_box_where_the_old_one_failed() {
    let mut env = continuous();
    let space = env.observation_space();
    let mut steps = 0;
    for (e, k) in [0.1, 1.0, 4.0].into_iter().enumerate() {
        let mut obs = env.reset(e as u64);
        loop {
            assert!(space.contains(&Element::Box(obs.clone())), "{obs:?}");
            let step = env.step(&vec![k; 3]).unwrap();
            steps += 1;
            let done = step.done();
            obs = step.observation;
            if done {
                assert!(space.contains(&Element::Box(obs.clone())), "{obs:?}");
                break;
            }
        }
    }
    assert!(steps > 3);

    let c = config();
    let mut floor = PegObservation {
        wrench: Wrench::zero(),
        tilt: (0.0, 0.0),
        depth_mm: c.geometry.hole_depth_mm,
        max_force_n: 0.0,
    };
    floor.wrench.force.z = 1.01 * c.task.failure_force_n;
    let state = c.continuous.observation_scale.scale(&floor);
    assert!(state[7] >= 1.0 && state[2] > 4.0, "{state:?}");
    assert!(space.contains(&Element::Box(state)));
}

#[test]
fn out_of_space_actions_are_errors_not_clamped_or_filled() {
    let mut bins = depth_bins(false);
    bins.reset(1);
    let e = bins.step(&5).unwrap_err();
    assert_eq!(e.space, Space::Discrete(5));
    assert!(e.to_string().contains("action 5 is outside"), "{e}");

    let mut ddpg = continuous();
    ddpg.reset(1);
    for bad in [vec![1.0, 1.0], vec![1.0, 1.0, 1.0, 1.0], vec![0.05, 1.0, 1.0], vec![1.0, 4.5, 1.0]]
    {
        assert!(ddpg.step(&bad).is_err(), "{bad:?} was accepted");
    }
    assert!(ddpg.step(&vec![f64::NAN, 1.0, 1.0]).is_err());

    let mut env = peg();
    env.reset(1);
    let lateral = config().control.max_lateral_step_mm;
    assert!(env.step(&PegAction::uniform(-0.5)).is_err());
    assert!(env.step(&PegAction::PositionX { dx_mm: 1.5 * lateral }).is_err());
    // A rejected action leaves the episode where it was: the next step is step 1.
    assert_eq!(env.step(&PegAction::uniform(1.0)).unwrap().info.step, 1);
}

#[test]
fn views_refuse_actions_their_environment_does_not_accept() {
    let lateral = config().control.max_lateral_step_mm;
    let too_far = vec![PegAction::PositionX { dx_mm: 2.0 * lateral }];
    let e = DepthBins::new(peg(), vec![10.0, 30.0], too_far).err().unwrap().to_string();
    assert!(e.contains("outside the action space"), "{e}");
    let scale = config().continuous.observation_scale;
    assert!(ContinuousPeg::new(peg(), scale.clone(), [-1.0, 4.0]).is_err());
    assert!(ContinuousPeg::new(peg(), scale.clone(), [4.0, 1.0]).is_err());
    assert!(ContinuousPeg::new(peg(), scale, [0.1, f64::INFINITY]).is_err());
}

#[test]
fn action_spaces_come_from_the_config() {
    let mut c = config();
    c.control.max_lateral_step_mm = 0.5;
    c.continuous.stiffness_range = [0.5, 2.0];
    let env = PegInHole::new(c.env_config(), 3).unwrap();
    match env.action_space() {
        Space::OneOf(members) => assert_eq!(members[1], Space::uniform_box(1, -0.5, 0.5)),
        other => panic!("{other:?}"),
    }
    let view =
        ContinuousPeg::new(env, c.continuous.observation_scale, c.continuous.stiffness_range)
            .unwrap();
    assert_eq!(view.action_space(), Space::uniform_box(3, 0.5, 2.0));
}
