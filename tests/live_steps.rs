//! A settled adjustment step on the live force (docs/model.md §3.2): what a real cell would
//! do, derived first, then held to the simulator; and the adaptive numerics held to the plain
//! per-period loop.

use parry3d_f64::math::{Rot3, Vector};
use pegrl::env::Environment;
use pegrl::env::peg::{ContactSampling, CycleRecord, PegAction, PegEnvConfig, PegInHole};
use pegrl::sim::geometry::PegPose;

/// The default configuration with the contact stiffness `k_env` (N/mm), at an admittance
/// period the stability rules of docs/model.md §3.1 accept for it.
fn config_at(k_env: f64) -> PegEnvConfig {
    let mut config = PegEnvConfig::default();
    config.contact.stiffness_n_per_mm = k_env;
    config.validate("<test>").unwrap();
    config
}

fn env_at(config: &PegEnvConfig, pose: PegPose) -> PegInHole {
    let mut env = PegInHole::new(config.clone(), 3).unwrap();
    env.set_pose(pose);
    env
}

/// The stiffnesses the tests run at: the default contact and a stiff one.
fn stiffnesses() -> Vec<f64> {
    let default = PegEnvConfig::default().contact.stiffness_n_per_mm;
    let mut k = vec![default, 20.0];
    k.dedup();
    k
}

/// A soft step from the mouth, K = 0.1 on every axis, an upright peg on the hole's axis: in
/// free space the admittance's fixed point is F_d / K = 50 mm down, past the floor at D =
/// 35 mm, so the peg goes down at the robot's speed and lands there. A real cell then presses
/// with what the admittance's spring leaves of the desired force: at rest F_d − F = K·x with
/// x = D + F / k_env, so F = (F_d − K·D) / (1 + K / k_env), 1.5 N here. On the way the
/// admittance yields as the force rises, so the force never passes F_d (the robot, braking at
/// 1200 mm/s² from 1 mm/s, overshoots by v² / 2a = 0.4 µm): nowhere near the 40 N of a
/// blind 50 mm move.
#[test]
fn a_soft_step_from_the_mouth_lands_on_the_floor_with_the_force_the_spring_leaves() {
    for k_env in stiffnesses() {
        let config = config_at(k_env);
        let mut env = env_at(&config, PegPose::upright(Vector::ZERO));
        let step = env.step(&PegAction::uniform(0.1)).unwrap();
        let (fd, depth) = (config.control.desired_force_n, config.geometry.hole_depth_mm);
        let k = 0.1;
        let expected = (fd - k * depth) / (1.0 + k / k_env);
        let f = step.info.contact.force;
        assert!(step.info.settled, "k_env = {k_env}: the step did not settle");
        assert!(
            (f.z - expected).abs() < 0.02 && f.x.hypot(f.y) < 0.02,
            "k_env = {k_env}: the floor pushes {f:?}, the spring leaves {expected} N"
        );
        assert!(
            (step.info.depth_mm - (depth + expected / k_env)).abs() < 0.01,
            "k_env = {k_env}: depth {} mm",
            step.info.depth_mm
        );
        assert!(
            step.info.max_force_n < fd + 0.05,
            "k_env = {k_env}: the force reached {} N on the way",
            step.info.max_force_n
        );
        assert_eq!(step.info.outcome, Some(pegrl::env::Outcome::Success));
    }
}

/// The trace of one step: |F| per period.
fn force_trace(trace: &[CycleRecord]) -> Vec<f64> {
    trace.iter().map(|c| c.force_n.iter().map(|f| f * f).sum::<f64>().sqrt()).collect()
}

/// Table 1's K = 1 against a stiff wall. A peg tilted 8° stands with the low side of its tip
/// on a wall stave, pushed down by the desired force: the wall takes the push through the
/// tip's edge and friction, the rotational admittance straightens the peg about the tip, and
/// the step comes to rest there or further down. At k_env = 20 N/mm the contact loop's
/// linearised decay per period is ρ < 1 (k_env·T = 0.01 < B = 0.02 N·s/mm, and the torque
/// loop's 0.016 < 0.02: docs/model.md §3.1), so a real cell's oscillation, if any, dies out
/// within tens of milliseconds: no window of the step's last second may swing more than the
/// one before it (beyond the sensor noise), and the last is quiet.
#[test]
fn table1_settles_against_a_stiff_wall_without_a_growing_oscillation() {
    for sampling in [ContactSampling::Adaptive, ContactSampling::EveryCycle] {
        let mut config = config_at(20.0);
        config.control.contact_sampling = sampling;
        let tilt = 8f64.to_radians();
        // Tilted about y, the top towards −x: the tip's rim point at +x is the lowest part
        // of the peg near the +x wall (the inner face of stave 0 at x = 6.5 mm).
        let rotation = Rot3::from_rotation_y(-tilt);
        let radius = config.geometry.peg_diameter_mm / 2.0;
        let wall = config.geometry.hole_diameter_mm / 2.0;
        let tip = Vector::new(wall - radius * tilt.cos() + 0.05, 0.0, -12.0);
        let mut env = env_at(&config, PegPose { tip, rotation });
        env.record_cycles(true);
        let step = env.step(&PegAction::uniform(1.0)).unwrap();
        let trace = env.take_trace();
        assert!(step.info.settled, "{sampling:?}: the step did not settle");
        let forces = force_trace(&trace);
        let period = config.control.translation.period_s;
        let window = (0.05 / period) as usize;
        let swings: Vec<f64> = forces
            .chunks(window)
            .map(|w| {
                let (lo, hi) =
                    w.iter().fold((f64::MAX, f64::MIN), |(l, h), &f| (l.min(f), h.max(f)));
                hi - lo
            })
            .collect();
        let last_second = &swings[swings.len().saturating_sub(20)..];
        let noise = 0.05;
        for pair in last_second.windows(2) {
            assert!(
                pair[1] <= pair[0] + noise,
                "{sampling:?}: the swing grew from {:.3} to {:.3} N: {swings:?}",
                pair[0],
                pair[1]
            );
        }
        assert!(
            *last_second.last().unwrap() < noise,
            "{sampling:?}: still swinging {:?} N at the end",
            last_second.last()
        );
    }
}

/// Position control's rigid x move of 1 mm into a wall. The peg is tilted 3° away from the
/// +x wall, so that the rim point of its tip face touches it (gap 0); without friction and
/// desired force the wall's push is along x. x is commanded rigidly, so it ends at its target
/// whatever the force; with the rotation held stiff too (K = 1000 N·m/rad: the side of the
/// peg presses into the wall over 1 mm / sin 3° = 19 mm, and a compliant rotation would turn
/// it away), nothing but the contact yields, and a real cell presses with k_env·1 mm: the
/// chain arm–sensor–block deflected by 1 mm, however many staves of the polygonal wall the
/// round rim reaches into. On the way the robot brakes at its acceleration limit onto its
/// target: a deadbeat servo lands on it, so the push peaks at k_env·(1 mm + v²/2a) at most.
#[test]
fn a_rigid_millimetre_into_a_stiff_wall_presses_with_the_contact_stiffness() {
    for k_env in stiffnesses() {
        for sampling in [ContactSampling::Adaptive, ContactSampling::EveryCycle] {
            let mut config = config_at(k_env);
            config.control.contact_sampling = sampling;
            config.control.desired_force_n = 0.0;
            config.contact.friction = 0.0;
            config.control.rotation.stiffness = 1000.0;
            config.validate("<test>").unwrap();
            let tilt = 3f64.to_radians();
            let radius = config.geometry.peg_diameter_mm / 2.0;
            let wall = config.geometry.hole_diameter_mm / 2.0;
            let tip = Vector::new(wall - radius * tilt.cos(), 0.0, -10.0);
            let mut env = env_at(&config, PegPose { tip, rotation: Rot3::from_rotation_y(-tilt) });
            let step = env.step(&PegAction::PositionX { dx_mm: 1.0 }).unwrap();
            let push = k_env * 1.0;
            let f = step.info.contact.force;
            assert!(
                (-f.x - push).abs() < 0.01 * push && f.y.abs() < 0.01 * push,
                "k_env = {k_env}, {sampling:?}: the wall pushes {f:?}, k_env·1 mm = {push} N"
            );
            let (v, a) = (config.robot.max_speed_mm_s, config.robot.max_acceleration_mm_s2);
            let peak = k_env * (1.0 + v * v / (2.0 * a)) * 1.01 + 0.05;
            assert!(
                step.info.max_force_n <= peak,
                "k_env = {k_env}, {sampling:?}: peaked at {} N, braking allows {peak} N",
                step.info.max_force_n
            );
        }
    }
}

/// How deep the peg may go into the floor: the contact is the lumped stiffness of the chain
/// arm–sensor–peg–block (docs/model.md §2), so at the failure force it has given
/// F_fail / k_env, and the step that crosses the failure force ends there. No step of any
/// controller may end deeper than the floor by more than that (a figure's depth curve shows
/// the steps' ends), even pressing on it as hard as the episode allows.
#[test]
fn no_step_ends_deeper_in_the_floor_than_the_failure_force_allows() {
    let config = PegEnvConfig::default();
    let allowance = config.task.failure_force_n / config.contact.stiffness_n_per_mm;
    let floor = config.geometry.hole_depth_mm;
    let actions = [
        PegAction::uniform(0.1),
        PegAction::Stiffness { k_xy: 4.0, k_z: 0.1, k_rot: 0.1 },
        PegAction::uniform(4.0),
        PegAction::PositionX { dx_mm: 1.0 },
    ];
    let mut env = PegInHole::new(config.clone(), 11).unwrap();
    let mut deepest: f64 = 0.0;
    for episode in 0..40u64 {
        env.reset(env.episode_seed(episode));
        let action = actions[episode as usize % actions.len()];
        for _ in 0..config.task.max_steps {
            let step = env.step(&action).unwrap();
            deepest = deepest.max(step.info.depth_mm);
            assert!(
                step.info.depth_mm <= floor + allowance + 1e-6,
                "episode {episode}, {action:?}: {} mm deep, the floor at {floor} gives {allowance} mm",
                step.info.depth_mm
            );
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    assert!(deepest > floor, "no episode reached the floor: the test tested nothing");
}
