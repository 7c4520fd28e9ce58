//! The inner admittance loop of one adjustment step (docs/model.md §3.2).
//!
//! Every inner cycle: the contact at the current pose (parry manifolds, penalty, friction) →
//! the F/T reading, gravity-compensated → the force error → the Tustin admittance per axis →
//! the commanded pose, clamped to the per-step limits → the robot's servo
//! ([`crate::sim::servo`]) → the new pose. When the step ends depends on
//! `control.step_end`, and which force the admittance sees on `control.step_force`:
//!
//! - **Settled, live** (the default, Eq. 5 as a controller runs it): the force error is the
//!   reading of every cycle, so the command yields to the contact it meets; the step ends
//!   when the motion has settled ([`SettleConfig`]) or at its longest duration, and is read
//!   at rest.
//! - **Settled, held** (`experiments/held-error.toml`, the protocol before issue 27): the
//!   error is the reading at rest at the start of the step, held for the whole step, so the
//!   admittance turns it into one pose increment that the robot executes blind.
//! - **Fixed**: a slice of `control.inner_cycles` cycles on the reading of every cycle, the
//!   motion carried over to the next slice (the fast-arm overlay).
//!
//! This file runs the plain loop, evaluating the contact and reading the sensor every cycle
//! (`control.contact_sampling = "every_cycle"`, and every fixed slice). Under `"adaptive"`
//! (the default) a settled step is run by [`super::live`] on the live force (the contact
//! evaluated only where it can have changed) or, with the held error, whose path does not
//! depend on the contact, in closed form by [`super::closed_form`]; both are tested against
//! this loop (`tests/live_steps.rs`, `tests/settled_steps.rs`).
//!
//! [`SettleConfig`]: super::SettleConfig

use super::{ContactSampling, PegAction, PegInHole, StepEnd, StepForce, StepReference};
use crate::sim::geometry::PegPose;
use crate::sim::wrench::Wrench;
use parry3d_f64::math::Vector;

/// What one adjustment step's inner loop did.
pub(super) struct InnerLoop {
    /// Largest compensated force magnitude seen, N.
    pub(super) max_force: f64,
    /// Whether the failure force was exceeded (the step stopped there).
    pub(super) overloaded: bool,
    /// Inner cycles run.
    pub(super) cycles: usize,
    /// Whether the step ended by the settling rule (always, for fixed slices).
    pub(super) settled: bool,
}

/// One inner cycle of an adjustment step, as recorded by [`PegInHole::record_cycles`]: what
/// the controller measured, what it commanded and where the robot went.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleRecord {
    /// Adjustment step, from 1.
    pub step: usize,
    /// Inner cycle within the step, from 1.
    pub cycle: usize,
    /// Time since the step began, s.
    pub time_s: f64,
    /// Insertion depth after the cycle, mm.
    pub depth_mm: f64,
    /// Compensated force of the last contact evaluation, hole frame, N.
    pub force_n: [f64; 3],
    /// Compensated torque about the tip (x, y) of the last contact evaluation, N·m.
    pub torque_nm: [f64; 2],
    /// Commanded displacement [x, y, z, rx, ry] from the episode's start, mm and rad.
    pub command: [f64; 5],
    /// The robot's displacement after the cycle, mm and rad.
    pub robot: [f64; 5],
    /// The robot's velocity after the cycle, mm/s and rad/s.
    pub robot_velocity: [f64; 5],
    /// Contact points found at the last contact evaluation.
    pub contact_points: usize,
    /// Whether the contact was evaluated at the start of this cycle (always, in the plain
    /// loop; where the peg may have reached the hole or moved far enough, in the adaptive one).
    pub evaluated: bool,
}

/// An upper bound on how far any point of the peg moves between the robot displacements `a`
/// and `b` ([x, y, z, rx, ry], mm and rad): the tip's move plus `reach` times the rotation
/// between them. The angle between two rotations given as rotation vectors is at most the
/// length of their difference (the exponential map does not stretch distances on SO(3));
/// the 1 % on top covers rounding.
pub(super) fn moved_bound(a: &[f64; 5], b: &[f64; 5], reach: f64) -> f64 {
    let translation =
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let rotation = ((a[3] - b[3]).powi(2) + (a[4] - b[4]).powi(2)).sqrt();
    translation + 1.01 * reach * rotation
}

/// What one step fixes at its start.
pub(super) struct Plan {
    /// The rest point of the admittance's spring, robot coordinates.
    pub(super) reference: [f64; 5],
    /// Per-step limits of the increment per axis (mm, rad).
    pub(super) limits: [f64; 5],
    /// Position control's rigid x displacement, if this is a position action.
    pub(super) position_dx: Option<f64>,
    /// The force error held for a settled step under `control.step_force = "held"`.
    pub(super) held: Option<[f64; 5]>,
    /// Whether the admittance follows the robot it drives: a settled step on the live
    /// force, whose filter takes as its own the motion the robot executed (anti-windup
    /// against the robot's limits).
    pub(super) follow: bool,
    /// Whether the contact is evaluated adaptively (a settled step with adaptive sampling).
    pub(super) adaptive: bool,
    /// The step's most cycles.
    pub(super) max_cycles: usize,
    /// The settling window in cycles (settled steps only).
    pub(super) hold: Option<usize>,
    /// Per axis, the net motion within a window below which it counts as still.
    pub(super) still: [f64; 5],
    /// The farthest point of the peg from its tip, mm.
    pub(super) reach: f64,
    /// The most any point of the peg can move in one period at the robot's speed limits
    /// (a bound in the sense of [`moved_bound`]), mm.
    pub(super) fastest: f64,
    /// Contact resolution in contact, mm.
    pub(super) resolution: f64,
    /// The failure force, N.
    pub(super) failure: f64,
    /// The inner period, s.
    pub(super) period: f64,
}

/// What changes from cycle to cycle.
pub(super) struct Progress {
    pub(super) cycle: usize,
    pub(super) max_force: f64,
    /// Robot and command at the start of the current settling window.
    pub(super) window_start: ([f64; 5], [f64; 5]),
    /// The reading of this cycle (the trace's force).
    pub(super) reading: Wrench,
    /// Contact points of this cycle's contact (the trace's).
    pub(super) points: usize,
    /// Whether this cycle's contact was a full evaluation (the trace's).
    pub(super) evaluated: bool,
}

impl Progress {
    /// A step starting with the robot at `robot` and the command at `command`.
    pub(super) fn new(robot: [f64; 5], command: [f64; 5]) -> Self {
        Progress {
            cycle: 0,
            max_force: 0.0,
            window_start: (robot, command),
            reading: Wrench::zero(),
            points: 0,
            evaluated: true,
        }
    }
}

impl PegInHole {
    /// Run one adjustment step of the inner admittance loop until it ends by the rule of
    /// `control.step_end` (see the module doc).
    pub(super) fn run_inner_loop(&mut self, action: &PegAction) -> InnerLoop {
        let plan = self.plan(action);
        match (plan.adaptive, plan.held.is_some()) {
            (true, true) => return self.run_closed_form(&plan),
            (true, false) => return self.run_live(&plan),
            (false, _) => {}
        }
        let mut p = Progress::new(self.robot.position(), self.command);
        if plan.hold.is_none() {
            // A fixed slice's friction sees the motion since the last cycle, across the step
            // boundary too; a settled step starts at rest, where the last reading was taken.
            self.evaluated = self.previous;
        }
        loop {
            self.evaluate(&plan, &mut p);
            if p.max_force > plan.failure {
                let cycles = p.cycle + 1;
                return InnerLoop {
                    max_force: p.max_force,
                    overloaded: true,
                    cycles,
                    settled: false,
                };
            }
            let live = self.force_error(&p.reading);
            self.cycle(&plan, &mut p, live);
            if let Some(end) = self.window_end(&plan, &mut p) {
                return end;
            }
            if p.cycle >= plan.max_cycles {
                let settled = plan.hold.is_none();
                return InnerLoop {
                    max_force: p.max_force,
                    overloaded: false,
                    cycles: p.cycle,
                    settled,
                };
            }
        }
    }

    /// What the step fixes at its start: the stiffness, the spring's rest point, the limits,
    /// the held force error and the ending rule.
    fn plan(&mut self, action: &PegAction) -> Plan {
        let c = &self.config.control;
        let period = c.translation.period_s;
        let position_dx = match *action {
            PegAction::Stiffness { k_xy, k_z, k_rot } => {
                self.admittance.set_stiffness_groups(k_xy, k_z, k_rot);
                None
            }
            PegAction::PositionX { dx_mm } => {
                let (k, k_rot) = (c.translation.stiffness, c.rotation.stiffness);
                self.admittance.set_stiffness_groups(k, k, k_rot);
                Some(dx_mm)
            }
        };
        let reference = match c.step_reference {
            StepReference::Command => {
                self.admittance.rebase();
                self.command
            }
            StepReference::Robot => {
                self.admittance.reset();
                self.robot.position()
            }
        };
        let settled = c.step_end == StepEnd::Settled;
        let (max_cycles, hold) = if settled {
            (c.settle.max_cycles(period), Some(c.settle.hold_cycles(period)))
        } else {
            (c.inner_cycles, None)
        };
        let still = {
            let window = hold.unwrap_or(1) as f64 * period;
            let (v, w) = (c.settle.speed_mm_s, c.settle.angular_speed_deg_s.to_radians());
            [v, v, v, w, w].map(|s| s * window)
        };
        let (lateral, rot) = (c.max_lateral_step_mm, c.max_rotation_step_deg.to_radians());
        let g = &self.config.geometry;
        let reach = g.peg_length_mm.hypot(g.peg_diameter_mm / 2.0);
        Plan {
            reference,
            limits: [lateral, lateral, f64::INFINITY, rot, rot],
            position_dx,
            held: (settled && c.step_force == StepForce::Held)
                .then(|| self.force_error(&self.last.wrench)),
            follow: settled && c.step_force == StepForce::Live,
            adaptive: settled && c.contact_sampling == ContactSampling::Adaptive,
            max_cycles,
            hold,
            still,
            reach,
            fastest: {
                let r = &self.config.robot;
                let (v, w) = (r.max_speed_mm_s, r.max_angular_speed_deg_s.to_radians());
                (3f64.sqrt() * v + 1.01 * reach * 2f64.sqrt() * w) * period
            },
            resolution: c.contact_resolution_mm,
            failure: self.config.task.failure_force_n,
            period,
        }
    }

    /// Evaluate the contact at the current pose, from the pose of the last cycle: the
    /// reading (with noise for a fixed slice, whose admittance acts on it; without for a
    /// settled step, whose readings on the way serve only the failure-force monitor) and the
    /// largest force.
    fn evaluate(&mut self, plan: &Plan, p: &mut Progress) {
        let state = self.contact.evaluate(&self.scene, &self.pose, &self.evaluated, plan.period);
        p.reading = if plan.held.is_some() {
            self.measure_noiseless(&state.wrench)
        } else {
            self.measure(&state.wrench)
        };
        p.points = state.points.len();
        self.evaluated = self.pose;
        p.max_force = p.max_force.max(p.reading.force_norm());
    }

    /// One inner cycle after the contact, driven by the force error `live` of this cycle's
    /// reading: admittance, command, robot, pose, trace.
    pub(super) fn cycle(&mut self, plan: &Plan, p: &mut Progress, live: [f64; 5]) {
        let offset = self.admittance.update(plan.held.unwrap_or(live));
        let mut command = plan.reference;
        for i in 0..5 {
            command[i] += offset[i].clamp(-plan.limits[i], plan.limits[i]);
            if offset[i].abs() > plan.limits[i] {
                // Anti-windup: the filter holds what is commanded, not a state past it.
                self.admittance.saturate(i, plan.limits[i]);
            }
        }
        if let Some(dx) = plan.position_dx {
            // Position control: x is commanded rigidly to its displacement, whatever the
            // force; the servo takes it there at the robot's pace, as a point-to-point move.
            command[0] = plan.reference[0] + dx;
        }
        self.command = command;
        if plan.follow {
            let rigid_x = plan.position_dx.is_some();
            self.robot.follow(&command, [rigid_x, false, false, false, false]);
        } else {
            self.robot.step(&command);
        }
        let q = self.robot.position();
        if plan.follow {
            // The filter takes the executed motion as its own: a command that ran ahead of
            // the robot's speed limit would otherwise have to be taken back before the robot
            // stopped, and the robot would drive into the contact by as much as it ran ahead.
            for (i, (&x, &r)) in q.iter().zip(&plan.reference).enumerate() {
                self.admittance.hold(i, x - r);
            }
        }
        if !plan.adaptive {
            // The adaptive loop builds the pose only where it evaluates the contact.
            self.previous = self.pose;
            self.pose = self.pose_of(&q);
        }
        p.cycle += 1;
        self.record(p, live, &q);
    }

    /// How far a point of the peg at the current pose may move before the contact must be
    /// evaluated again, mm, when it touches the parts `touched` (none: free space). In free
    /// space, the clearance the geometry proves; in contact, `control.contact_resolution_mm`
    /// or the clearance to the parts not touched, if less. At least the smallest clearance
    /// proven, 1 µm: a part closer than that is met at most 1 µm deep.
    pub(super) fn contact_budget(&self, plan: &Plan, touched: &[usize]) -> f64 {
        let least = crate::sim::contact::CLEARANCE_LADDER_MM[0];
        if touched.is_empty() {
            return self.contact.clearance(&self.scene, &self.pose).max(least);
        }
        // The staves beside a touched one are the same wall, met micrometres further on:
        // they count as touched, or the wall's polygon would shrink every step to a
        // micrometre.
        let n = self.scene.floor_part;
        let wall: Vec<usize> = touched
            .iter()
            .flat_map(|&p| if p < n { vec![(p + n - 1) % n, p, (p + 1) % n] } else { vec![p] })
            .collect();
        let others = self.contact.clearance_of_others(&self.scene, &self.pose, &wall);
        plan.resolution.min(others).max(least)
    }

    /// The peg's pose at robot displacement `q`.
    pub(super) fn pose_of(&self, q: &[f64; 5]) -> PegPose {
        self.origin.displaced(Vector::new(q[0], q[1], q[2]), Vector::new(q[3], q[4], 0.0))
    }

    /// Append the cycle just run to the trace, when recording.
    fn record(&mut self, p: &Progress, live: [f64; 5], q: &[f64; 5]) {
        let depth_mm = -(self.origin.tip.z + q[2]);
        if let Some(trace) = self.trace.as_mut() {
            trace.push(CycleRecord {
                step: self.steps + 1,
                cycle: p.cycle,
                time_s: p.cycle as f64 * self.config.control.translation.period_s,
                depth_mm,
                force_n: [p.reading.force.x, p.reading.force.y, p.reading.force.z],
                torque_nm: [live[3], live[4]],
                command: self.command,
                robot: self.robot.position(),
                robot_velocity: self.robot.velocity(),
                contact_points: p.points,
                evaluated: p.evaluated,
            });
        }
    }

    /// At the end of a settling window: the step's end if nothing moved in it.
    pub(super) fn window_end(&self, plan: &Plan, p: &mut Progress) -> Option<InnerLoop> {
        let hold = plan.hold?;
        if !p.cycle.is_multiple_of(hold) {
            return None;
        }
        let (robot_then, command_then) = p.window_start;
        let q = self.robot.position();
        let still = (0..5).all(|i| {
            (q[i] - robot_then[i]).abs() < plan.still[i]
                && (self.command[i] - command_then[i]).abs() < plan.still[i]
        });
        if still {
            return Some(InnerLoop {
                max_force: p.max_force,
                overloaded: false,
                cycles: p.cycle,
                settled: true,
            });
        }
        p.window_start = (q, self.command);
        None
    }

    /// The admittance's force error [Fx, Fy, Fz − F_d, Mx, My] of the compensated reading
    /// `measured` (hole frame, torque about the sensor) at the current pose: the torques are
    /// taken about the compliance centre, the tip.
    pub(super) fn force_error(&self, measured: &Wrench) -> [f64; 5] {
        self.force_error_at(measured, &self.pose)
    }

    /// [`force_error`](Self::force_error) at the pose `pose`.
    pub(super) fn force_error_at(&self, measured: &Wrench, pose: &PegPose) -> [f64; 5] {
        let length = self.config.geometry.peg_length_mm;
        let sensor = crate::sim::geometry::to_vector3(pose.sensor_origin(length));
        let tip = crate::sim::geometry::to_vector3(pose.tip);
        let at_tip = measured.about(&(tip - sensor));
        [
            measured.force.x,
            measured.force.y,
            measured.force.z - self.config.control.desired_force_n,
            at_tip.torque.x,
            at_tip.torque.y,
        ]
    }

    /// Record every inner cycle from now on ([`take_trace`](Self::take_trace) returns them),
    /// or stop recording.
    pub fn record_cycles(&mut self, on: bool) {
        self.trace = on.then(Vec::new);
    }

    /// The inner cycles recorded since the last call (empty when not recording).
    pub fn take_trace(&mut self) -> Vec<CycleRecord> {
        self.trace.as_mut().map(std::mem::take).unwrap_or_default()
    }
}
