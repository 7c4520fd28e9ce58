//! A settled adjustment step on the live force, with the contact evaluated where it can
//! have changed (`control.step_force = "live"`, `control.contact_sampling = "adaptive"`,
//! the default; docs/model.md §3.2).
//!
//! The loop is the plain one of [`super::inner_loop`], period by period: the force error of
//! the reading → the Tustin admittance → the command, clamped to the step's limits → the
//! robot at its limits, the filter holding what the robot executed. Two things differ, both
//! numerics:
//!
//! - **The contact.** parry is asked for the manifolds only once the peg may have moved by
//!   `control.contact_resolution_mm` in contact, or by the clearance the geometry proves to
//!   the parts it does not touch (in free space, the clearance to all of them). In between,
//!   the contact is carried by the points of the last full evaluation
//!   ([`LocalContact`]): their penetrations and the friction springs follow the motion to
//!   first order, within 0.2 µm of the motion the full evaluation would see.
//!
//! The readings carry the sensor's noise as in the plain loop, drawn from the same stream in
//! the same order (six normals a period), turned into the hole frame at the pose of the last
//! full evaluation. The noise matters beyond its size: its dither lets a peg held by friction
//! against a wall creep, which a noiseless loop does not (without it the adaptive loop ended
//! K = 1's episodes 0.06 mm shallower than the plain one, docs/measurements.md).
//!
//! `tests/live_steps.rs` holds it to the plain loop's episodes.
//!
//! [`LocalContact`]: crate::sim::local_contact::LocalContact

use super::PegInHole;
use super::inner_loop::{InnerLoop, Plan, Progress, moved_bound};
use crate::seeding;
use crate::sim::geometry::{to_rotation3, to_vector3};
use crate::sim::local_contact::LocalContact;
use crate::sim::sensor::{FtSensor, to_hole_frame};
use crate::sim::wrench::Wrench;
use nalgebra::{Rotation3, Vector3};

/// The contact of the last full evaluation, and how far it carries.
struct Carried {
    local: LocalContact,
    /// The robot's coordinates at the full evaluation.
    at: [f64; 5],
    /// How far a point of the peg may move from there before the next full evaluation, mm.
    budget: f64,
    /// Periods before the motion since `at` must be measured again: it cannot have used the
    /// budget sooner at the robot's speed limits.
    unchecked: usize,
    /// The reading's force error less the contact's [F, τ_tip(x, y)]: the gravity
    /// compensation's residual and the desired force, held between full evaluations.
    error_rest: [f64; 5],
    /// The reading's force less the contact's, N.
    force_rest: Vector3<f64>,
    /// The peg's rotation at the full evaluation: the sensor frame in the hole frame.
    rotation: Rotation3<f64>,
    /// From the sensor origin to the tip at the full evaluation, mm.
    lever: Vector3<f64>,
}

impl Carried {
    /// This period's sensor noise, as [`PegInHole::measure`] adds it: the force, and the force
    /// error's five components ([F, τ_tip(x, y)]), hole frame.
    fn noise(&self, sensor: &FtSensor, rng: &mut seeding::Rng) -> (Vector3<f64>, [f64; 5]) {
        let w = to_hole_frame(&sensor.noise(rng), &self.rotation).about(&self.lever);
        (w.force, [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y])
    }
}

impl PegInHole {
    /// Run a settled step on the live force with adaptive contact evaluation (see the
    /// module doc).
    pub(super) fn run_live(&mut self, plan: &Plan) -> InnerLoop {
        let mut p = Progress::new(self.robot.position(), self.command);
        let parts = self.scene.hole.shapes().len();
        let mut carried: Option<Carried> = None;
        // The robot's coordinates at the last contact evaluation, full or carried: the
        // friction springs have been stretched up to there.
        let mut evaluated_at = self.robot.position();
        loop {
            let q = self.robot.position();
            let due = match carried.as_mut() {
                None => true,
                Some(c) if c.unchecked > 0 => {
                    c.unchecked -= 1;
                    false
                }
                Some(c) => {
                    let left = c.budget - moved_bound(&c.at, &q, plan.reach);
                    c.unchecked = (left / plan.fastest).max(0.0) as usize;
                    left <= 0.0
                }
            };
            let (error, force) = if due {
                if let Some(c) = &carried {
                    self.contact.set_springs(c.local.springs(parts));
                }
                let (c, error, force) = self.evaluate_fully(plan, &q, &evaluated_at);
                p.points = c.local.len();
                p.evaluated = true;
                carried = Some(c);
                (error, force)
            } else {
                let c = carried.as_mut().expect("a carried contact");
                let w = c.local.wrench(&q, &evaluated_at, plan.period);
                let (noise_force, noise) = c.noise(&self.sensor, &mut self.noise);
                let e = &c.error_rest;
                let error = [
                    e[0] + w.force.x + noise[0],
                    e[1] + w.force.y + noise[1],
                    e[2] + w.force.z + noise[2],
                    e[3] + w.torque.x + noise[3],
                    e[4] + w.torque.y + noise[4],
                ];
                p.evaluated = false;
                (error, c.force_rest + to_vector3(w.force) + noise_force)
            };
            evaluated_at = q;
            p.reading = Wrench { force, torque: Vector3::zeros() };
            p.max_force = p.max_force.max(force.norm());
            if p.max_force > plan.failure {
                self.finish_live(carried.as_ref(), parts, &evaluated_at);
                let cycles = p.cycle + 1;
                return InnerLoop {
                    max_force: p.max_force,
                    overloaded: true,
                    cycles,
                    settled: false,
                };
            }
            self.cycle(plan, &mut p, error);
            let end = self.window_end(plan, &mut p).or_else(|| {
                (p.cycle >= plan.max_cycles).then_some(InnerLoop {
                    max_force: p.max_force,
                    overloaded: false,
                    cycles: p.cycle,
                    settled: false,
                })
            });
            if let Some(end) = end {
                self.finish_live(carried.as_ref(), parts, &evaluated_at);
                return end;
            }
        }
    }

    /// Evaluate the contact with parry at the robot's coordinates `q`, the peg having come
    /// from `from` one period earlier: the contact to carry from here, and this period's
    /// force error and force, read with noise as the plain loop reads them.
    fn evaluate_fully(
        &mut self,
        plan: &Plan,
        q: &[f64; 5],
        from: &[f64; 5],
    ) -> (Carried, [f64; 5], Vector3<f64>) {
        self.pose = self.pose_of(q);
        let previous = self.pose_of(from);
        let state = self.contact.evaluate(&self.scene, &self.pose, &previous, plan.period);
        self.evaluated = self.pose;
        let noiseless = self.measure_noiseless(&state.wrench);
        let reading = self.measure(&state.wrench);
        let error = self.force_error(&reading);
        let length = self.config.geometry.peg_length_mm;
        let lever = to_vector3(self.pose.tip - self.pose.sensor_origin(length));
        let at_tip = state.wrench.about(&lever);
        let contact =
            [at_tip.force.x, at_tip.force.y, at_tip.force.z, at_tip.torque.x, at_tip.torque.y];
        let rest = self.force_error(&noiseless);
        let error_rest = std::array::from_fn(|i| rest[i] - contact[i]);
        let mut touched: Vec<usize> = state.points.iter().map(|p| p.part).collect();
        touched.dedup();
        let budget = self.contact_budget(plan, &touched);
        let springs = self.contact.springs();
        let staves = self.scene.floor_part;
        let local =
            LocalContact::new(self.contact.config(), &state, &springs, self.pose.tip, q, staves);
        let carried = Carried {
            local,
            at: *q,
            budget,
            unchecked: 0,
            error_rest,
            force_rest: noiseless.force - at_tip.force,
            rotation: to_rotation3(&self.pose.rotation),
            lever,
        };
        (carried, error, reading.force)
    }

    /// Leave the contact model and the poses as a full evaluation at the step's last
    /// evaluated coordinates `evaluated_at` would: the friction springs as carried there, and
    /// the pose of the robot where it stands.
    fn finish_live(&mut self, carried: Option<&Carried>, parts: usize, evaluated_at: &[f64; 5]) {
        if let Some(c) = carried {
            self.contact.set_springs(c.local.springs(parts));
        }
        self.evaluated = self.pose_of(evaluated_at);
        self.previous = self.evaluated;
        self.pose = self.pose_of(&self.robot.position());
    }
}
