//! A settled adjustment step on the held error in closed form (`control.step_force = "held"`,
//! `control.contact_sampling = "adaptive"`; the overlay `experiments/held-error.toml`).
//!
//! A settled step holds the force error read at rest, so the admittance's command converges
//! to its fixed point, the pose increment e/K clamped to the per-step limits (the Tustin
//! recursion's steady state is exactly the continuous one, 1/K), and the robot executes it
//! within its limits: per axis the time-optimal motion of [`Profile`]. None of it depends on
//! the contact met on the way, so the step is computed as a path, not cycle by cycle, and the
//! contact is evaluated along it only where it can matter:
//!
//! - in free space, once the peg may have moved by the clearance [`ContactModel::clearance`]
//!   proves (0.001 to 4 mm);
//! - in contact, once it may have moved by `control.contact_resolution_mm`, or by the clearance
//!   to the parts it does not touch if that is less (a new contact is met within it);
//! - where an axis turns back (friction depends on the path there);
//! - and at the end, at rest.
//!
//! Where the failure force is passed, the crossing is found by bisection to within 1/256 of
//! the last interval, so the step fails where the cycle-by-cycle loop would. The step ends
//! at the first settling window over which neither the command nor the robot moved, as the
//! plain loop's rule says, with the command taken as moved from the old one to the increment
//! in the first window (the admittance's transient, 0.1–2 s, is not followed: the robot,
//! at 1 mm/s², has moved micrometres by then). `tests/settled_steps.rs` holds it to the plain
//! loop's episodes.
//!
//! [`Profile`]: crate::sim::servo::Profile
//! [`ContactModel::clearance`]: crate::sim::contact::ContactModel::clearance

use super::PegInHole;
use super::inner_loop::{CycleRecord, InnerLoop, Plan, moved_bound};
use crate::sim::servo::Profile;
use crate::sim::wrench::Wrench;

/// Bisection steps that locate a failure-force crossing within an interval.
const CROSSING_BISECTIONS: usize = 8;

/// Bisection steps that find the time a given motion is reached (to 2⁻⁴⁰ of the interval).
const TIME_BISECTIONS: usize = 40;

/// The step's path: every axis's profile, the time the last one arrives, and the times at
/// which one turns back.
struct Path {
    profiles: [Profile; 5],
    arrive: f64,
    reversals: Vec<f64>,
}

impl Path {
    fn at(&self, t: f64) -> [f64; 5] {
        std::array::from_fn(|i| self.profiles[i].position(t))
    }

    fn velocity(&self, t: f64) -> [f64; 5] {
        std::array::from_fn(|i| self.profiles[i].velocity(t))
    }

    /// The earliest time after `t0` at which a point of the peg may have moved `budget` from
    /// where it was at `t0`, the next reversal, or the arrival, whichever comes first. The
    /// motion from `t0` grows with time until the next reversal, so bisection finds it.
    fn next(&self, t0: f64, budget: f64, reach: f64) -> f64 {
        let stop = self.reversals.iter().copied().find(|&r| r > t0).unwrap_or(self.arrive);
        let stop = stop.min(self.arrive);
        let from = self.at(t0);
        if moved_bound(&from, &self.at(stop), reach) < budget {
            return stop;
        }
        let (mut lo, mut hi) = (t0, stop);
        for _ in 0..TIME_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if moved_bound(&from, &self.at(mid), reach) < budget {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }
}

impl PegInHole {
    /// Run a settled step in closed form (see the module doc).
    pub(super) fn run_closed_form(&mut self, plan: &Plan) -> InnerLoop {
        let held = plan.held.expect("a settled step holds its force error");
        let stiffness = self.admittance.stiffness();
        let mut target = plan.reference;
        for i in 0..5 {
            target[i] += (held[i] / stiffness[i]).clamp(-plan.limits[i], plan.limits[i]);
        }
        if let Some(dx) = plan.position_dx {
            target[0] = plan.reference[0] + dx;
        }
        let old_command = std::mem::replace(&mut self.command, target);
        let profiles = self.robot.profiles(&target);
        let arrive = profiles.iter().map(Profile::duration).fold(0.0, f64::max);
        let mut reversals: Vec<f64> = profiles.iter().flat_map(Profile::reversals).collect();
        reversals.sort_by(f64::total_cmp);
        let path = Path { profiles, arrive, reversals };
        let max_time = plan.max_cycles as f64 * plan.period;
        let end = arrive.min(max_time);
        let mut t = 0.0;
        let mut max_force: f64 = 0.0;
        let mut readings: Vec<(f64, Wrench, usize)> = Vec::new();
        let mut last = (0.0, self.contact.springs(), self.pose);
        loop {
            self.pose = self.pose_of(&path.at(t));
            let (reading, points, touched) = self.evaluate_here();
            max_force = max_force.max(reading.force_norm());
            if self.trace.is_some() {
                readings.push((t, reading, points));
            }
            if reading.force_norm() > plan.failure {
                let t_fail = self.crossing(plan, &path, last, t);
                let cycles = ((t_fail / plan.period).ceil() as usize).max(1);
                self.finish(&path, (t_fail, cycles), &target, plan, &readings);
                return InnerLoop { max_force, overloaded: true, cycles, settled: false };
            }
            if t >= end {
                break;
            }
            let budget = self.contact_budget(plan, &touched);
            last = (t, self.contact.springs(), self.pose);
            t = path.next(t, budget, plan.reach).min(end);
        }
        if arrive > max_time {
            let cycles = plan.max_cycles;
            self.finish(&path, (max_time, cycles), &target, plan, &readings);
            return InnerLoop { max_force, overloaded: false, cycles, settled: false };
        }
        let cycles = self.settling_cycles(plan, &path, &old_command, &target);
        self.finish(&path, (arrive, cycles), &target, plan, &readings);
        InnerLoop { max_force, overloaded: false, cycles, settled: true }
    }

    /// Evaluate the contact at the current pose, from the pose of the last evaluation: the
    /// noiseless reading, its contact points and the parts touched.
    fn evaluate_here(&mut self) -> (Wrench, usize, Vec<usize>) {
        let state = self.contact.evaluate(&self.scene, &self.pose, &self.evaluated, 1.0);
        self.evaluated = self.pose;
        let mut touched: Vec<usize> = state.points.iter().map(|p| p.part).collect();
        touched.dedup();
        (self.measure_noiseless(&state.wrench), state.points.len(), touched)
    }

    /// The time within (`last.0`, `t`] at which the failure force is first passed, to within
    /// 1/2⁸ of the interval; the friction springs and the pose are left as at that time.
    fn crossing(
        &mut self,
        plan: &Plan,
        path: &Path,
        last: (f64, Vec<Option<parry3d_f64::math::Vector>>, crate::sim::geometry::PegPose),
        t: f64,
    ) -> f64 {
        let (mut lo, springs, from) = last;
        let mut hi = t;
        for _ in 0..CROSSING_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            self.contact.set_springs(springs.clone());
            self.evaluated = from;
            self.pose = self.pose_of(&path.at(mid));
            if self.evaluate_here().0.force_norm() > plan.failure {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        self.contact.set_springs(springs);
        self.evaluated = from;
        self.pose = self.pose_of(&path.at(hi));
        self.evaluate_here();
        hi
    }

    /// Inner cycles until the step is seen at rest: the first settling window over which
    /// neither the robot nor the command moved by more than the threshold. The command moves
    /// from `old` to `target` in the first window and stays.
    fn settling_cycles(
        &self,
        plan: &Plan,
        path: &Path,
        old: &[f64; 5],
        target: &[f64; 5],
    ) -> usize {
        let hold = plan.hold.expect("a settled step has a settling window");
        let window = hold as f64 * plan.period;
        let command_still = (0..5).all(|i| (target[i] - old[i]).abs() < plan.still[i]);
        let mut j = 1usize;
        loop {
            let (then, now) = (path.at((j - 1) as f64 * window), path.at(j as f64 * window));
            let still = (0..5).all(|i| (now[i] - then[i]).abs() < plan.still[i]);
            if still && (j > 1 || command_still) {
                return j * hold;
            }
            if j * hold >= plan.max_cycles {
                return plan.max_cycles;
            }
            j += 1;
        }
    }

    /// Put the robot where the path is at `t`, holding `target`, and record the step's
    /// `cycles` when tracing.
    fn finish(
        &mut self,
        path: &Path,
        (t, cycles): (f64, usize),
        target: &[f64; 5],
        plan: &Plan,
        readings: &[(f64, Wrench, usize)],
    ) {
        let (q, v) = (path.at(t), path.velocity(t));
        self.robot.place(&q, &v, target);
        self.pose = self.pose_of(&q);
        self.previous = self.pose_of(&std::array::from_fn(|i| q[i] - v[i] * plan.period));
        if self.trace.is_none() {
            return;
        }
        let mut k = 0;
        for cycle in 1..=cycles {
            let time = cycle as f64 * plan.period;
            while k + 1 < readings.len() && readings[k + 1].0 <= time {
                k += 1;
            }
            let (at, reading, points) =
                readings.get(k).copied().unwrap_or((0.0, Wrench::zero(), 0));
            let q = path.at(time);
            let pose = self.pose_of(&q);
            let error = self.force_error_at(&reading, &pose);
            let trace = self.trace.as_mut().expect("tracing");
            trace.push(CycleRecord {
                step: self.steps + 1,
                cycle,
                time_s: time,
                depth_mm: pose.depth_mm(),
                force_n: [reading.force.x, reading.force.y, reading.force.z],
                torque_nm: [error[3], error[4]],
                command: *target,
                robot: q,
                robot_velocity: path.velocity(time),
                contact_points: points,
                evaluated: at > time - plan.period && at <= time,
            });
        }
    }
}
