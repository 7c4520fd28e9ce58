//! The settled adjustment step (docs/model.md §3.2): what one step does in free space, how it
//! ends, what its trace shows; the held-error protocol's closed form against its plain loop;
//! the fast-arm overlay's slices. (The live step's physics and numerics: `live_steps.rs`.)

use parry3d_f64::math::Vector;
use pegrl::config::kind::ExperimentKind;
use pegrl::config::overlay;
use pegrl::env::Environment;
use pegrl::env::peg::{ContactSampling, PegAction, PegEnvConfig, PegInHole};
use pegrl::experiment;
use pegrl::sim::geometry::PegPose;
use rayon::prelude::*;
use std::path::Path;

/// An upright peg on the hole's axis, its tip at the mouth: every wall 1.5 mm away.
fn centred() -> PegPose {
    PegPose::upright(Vector::new(0.0, 0.0, 0.0))
}

fn env(config: PegEnvConfig) -> PegInHole {
    let mut env = PegInHole::new(config, 3).unwrap();
    env.set_pose(centred());
    env
}

/// In free space a settled step moves F_d / K along the hole and stops: the spring of the
/// admittance balances the desired force. It takes the robot's trapezoid at 1 mm/s and
/// 1 mm/s², D/v + v/a, plus at most two settling windows (one to see the motion stop).
#[test]
fn a_free_space_step_moves_the_desired_force_over_the_stiffness() {
    let config = PegEnvConfig::default();
    let (v, a) = (config.robot.max_speed_mm_s, config.robot.max_acceleration_mm_s2);
    let window = config.control.settle.hold_s;
    let desired = config.control.desired_force_n;
    for k in [1.0, 2.0, 4.0] {
        let mut env = env(config.clone());
        let step = env.step(&PegAction::uniform(k)).unwrap();
        let travel = desired / k;
        assert!(step.info.settled, "K = {k}: the step did not settle");
        assert!(
            (step.info.depth_mm - travel).abs() < 0.01,
            "K = {k}: moved {} mm, F_d/K = {travel} mm",
            step.info.depth_mm
        );
        let trapezoid = travel / v + v / a;
        assert!(
            step.info.duration_s > trapezoid
                && step.info.duration_s < trapezoid + 2.0 * window + 0.05,
            "K = {k}: lasted {} s, the trapezoid {trapezoid} s",
            step.info.duration_s
        );
        assert!(
            step.info.max_force_n < 0.05,
            "K = {k}: force {} N in free space",
            step.info.max_force_n
        );
    }
}

/// A step that has not come to rest by `control.settle.max_duration_s` ends there, marked
/// as not settled, part of the way.
#[test]
fn a_step_that_does_not_settle_ends_at_its_longest_duration() {
    let mut config = PegEnvConfig::default();
    config.control.settle.max_duration_s = 2.0;
    config.validate("<test>").unwrap();
    let mut env = env(config);
    let step = env.step(&PegAction::uniform(1.0)).unwrap();
    assert!(!step.info.settled);
    assert!((step.info.duration_s - 2.0).abs() < 1e-9, "{} s", step.info.duration_s);
    // At 1 mm/s the robot covers at most 2 mm in the 2 s.
    let reach = 2.0 * env.config().robot.max_speed_mm_s + 1e-9;
    assert!(step.info.depth_mm > 0.5 && step.info.depth_mm < reach, "{} mm", step.info.depth_mm);
}

/// The trace of a free-space step shows it settle: the robot cruises at its speed limit
/// with the command a period ahead (the filter holds the motion the robot executed, so the
/// command never runs ahead of a robot that cannot follow it), and both come to rest on the
/// admittance's fixed point, F_d / K below the start.
#[test]
fn the_trace_of_a_step_shows_it_settle() {
    let config = PegEnvConfig::default();
    let (v, period) = (config.robot.max_speed_mm_s, config.control.translation.period_s);
    let mut env = env(config);
    env.record_cycles(true);
    let step = env.step(&PegAction::uniform(1.0)).unwrap();
    let trace = env.take_trace();
    assert_eq!(trace.len() as f64 * period, step.info.duration_s);
    assert!(trace.iter().all(|c| c.robot_velocity[2].abs() <= v + 1e-9));
    let last = trace.last().unwrap();
    assert!((last.command[2] + 5.0).abs() < 0.01, "command {:?}", last.command);
    assert!((last.robot[2] - last.command[2]).abs() < 1e-3);
    // At rest: over the last settling window the robot's net motion is below the settling
    // threshold (the live reading's noise keeps its velocity jittering at hundredths of mm/s).
    let settle = &env.config().control.settle;
    let window = (settle.hold_s / period).round() as usize;
    let first = &trace[trace.len() - window - 1];
    let moved = (0..3).map(|i| (last.robot[i] - first.robot[i]).abs()).fold(0.0, f64::max);
    assert!(moved < settle.speed_mm_s * settle.hold_s, "moved {moved} mm in the last window");
    // Halfway through, the robot cruises at its speed limit towards the fixed point, the
    // command at most a few periods of that motion ahead of it.
    let mid = &trace[trace.len() / 2];
    assert!((mid.robot_velocity[2] + v).abs() < 1e-9, "{:?}", mid.robot_velocity);
    let lead = mid.robot[2] - mid.command[2];
    assert!(lead > 0.0 && lead < 10.0 * v * period, "the command leads by {lead} mm");
    assert!(env.take_trace().is_empty());
}

/// The held-error overlay (`experiments/held-error.toml`).
fn held_error() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/held-error.toml")
}

/// The episodes of a run of the held-error protocol, one experiment, with the contact
/// sampled as `sampling`.
fn episodes(
    kind: ExperimentKind,
    stiffness: [f64; 3],
    sampling: ContactSampling,
    episodes: usize,
) -> Vec<pegrl::store::record::EpisodeRecord> {
    let mut cfg = overlay::resolve(Some(kind), Some(&held_error())).unwrap();
    cfg.run.episodes = episodes;
    cfg.run.seed = 4242;
    cfg.constant.stiffness = stiffness;
    cfg.control.contact_sampling = sampling;
    cfg.validate("<test>").unwrap();
    experiment::run(&cfg, &mut |_, _| {}).unwrap().episodes
}

/// The held-error protocol's adaptive numerics (the motion in closed form, the contact
/// evaluated only where it can have changed) against the plain loop that evaluates it at
/// every 0.5 ms cycle, on 40 episodes: Table 1's K = 1 and the fuzzy controller, 20 each, at
/// 1 mm/s and 1 mm/s² (the plain loop costs about 0.4 CPU-s an episode). Issue 19 asks every episode to end the same way after the
/// same number of steps at a depth within 0.05 mm. Measured (docs/measurements.md, "Settled
/// steps"): outcome and steps agree in all but an occasional fuzzy episode (fuzzy switches
/// stiffness on thresholds, so a hundredth of a millimetre can change its next action), and
/// the depth misses 0.05 mm in a few episodes pressed on the floor, where the two differ by
/// up to ~0.3 mm of a 20 mm deep penalty contact. The test holds those rates.
#[test]
fn adaptive_numerics_give_the_plain_loops_episodes() {
    let cases: Vec<(ExperimentKind, [f64; 3], usize)> =
        vec![(ExperimentKind::Constant, [1.0; 3], 20), (ExperimentKind::Fuzzy, [1.0; 3], 20)];
    let runs: Vec<_> = cases
        .par_iter()
        .flat_map(|&(kind, k, n)| {
            [ContactSampling::EveryCycle, ContactSampling::Adaptive]
                .into_par_iter()
                .map(move |s| ((kind, k), s, episodes(kind, k, s, n)))
        })
        .collect();
    let (mut compared, mut same_end, mut same_depth) = (0, 0, 0);
    let mut misses = Vec::new();
    for pair in runs.chunks(2) {
        let (case, _, plain) = &pair[0];
        let (_, _, adaptive) = &pair[1];
        for (p, a) in plain.iter().zip(adaptive) {
            compared += 1;
            let end = (p.outcome, p.steps) == (a.outcome, a.steps);
            let depth = (p.depth_mm - a.depth_mm).abs() <= 0.05;
            same_end += usize::from(end);
            same_depth += usize::from(end && depth);
            if !(end && depth) {
                misses.push(format!(
                    "{case:?} episode {}: plain {:?} in {} steps at {:.3} mm, adaptive {:?} in {} at {:.3}",
                    p.episode, p.outcome, p.steps, p.depth_mm, a.outcome, a.steps, a.depth_mm
                ));
            }
            if kind_is_constant(case.0) {
                assert!(end, "a constant stiffness must end the same way: {}", misses.join("\n"));
            }
        }
    }
    assert_eq!(compared, 40);
    eprintln!("{same_end}/40 same outcome and steps, {same_depth}/40 also within 0.05 mm");
    assert!(same_end >= 39, "{same_end}/40 end alike:\n{}", misses.join("\n"));
    assert!(same_depth >= 35, "{same_depth}/40 within 0.05 mm:\n{}", misses.join("\n"));
}

fn kind_is_constant(kind: ExperimentKind) -> bool {
    kind == ExperimentKind::Constant
}

/// The fast-arm overlay keeps the regime before the settled steps: each adjustment step is
/// a fixed slice of `control.inner_cycles` periods of a UR10-class arm whose motion carries
/// over into the next, and Table 1's K = 1 bounces there (docs/model.md §6 (c)): on the 100
/// held-out starts it succeeds far less often than on the default's settled live steps.
/// (Before the contact fixes of 2026-12-22, midpoint points and one k_env per region, the
/// overlay gave main's numbers of that regime bit for bit: 55 successes, −8.27.)
#[test]
fn the_fast_arm_overlay_is_the_old_regime() {
    let overlay = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/fast-arm.toml");
    let held_out = |overlay: Option<&Path>| {
        let mut cfg = overlay::resolve(Some(ExperimentKind::Constant), overlay).unwrap();
        cfg.run.episodes = 100;
        cfg.run.seed = pegrl::config::EVAL_SEED;
        cfg.constant.stiffness = [1.0; 3];
        let result = experiment::run(&cfg, &mut |_, _| {}).unwrap();
        let successes = result.episodes.iter().filter(|e| e.success).count();
        (cfg, result, successes)
    };
    let (cfg, fast, fast_successes) = held_out(Some(&overlay));
    let slice = cfg.control.inner_cycles as f64 * cfg.control.translation.period_s;
    // Every step but an episode's last (which the failure force may cut) is one slice.
    for pair in fast.steps.windows(2).filter(|w| w[0].episode == w[1].episode) {
        assert!((pair[0].duration_s - slice).abs() < 1e-9, "{} s", pair[0].duration_s);
    }
    let (_, _, settled_successes) = held_out(None);
    assert!(
        fast_successes <= 80 && settled_successes >= 95,
        "K = 1 succeeds {fast_successes}/100 on the fast arm, {settled_successes}/100 settled"
    );
}
