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
//! - **The noise.** The readings within the step are taken without sensor noise. The
//!   admittance low-passes the noise: white noise of σ per sample of period T moves a
//!   first-order admittance by σ·√(T / (2·B·K)), 1.4 µm at σ = 4 mN and K = 0.1, the
//!   softest stiffness, and less at the others. The reading at rest that ends the step, which
//!   the agent sees, carries its noise as in the plain loop.
//!
//! `tests/live_steps.rs` holds it to the plain loop's episodes.
//!
//! [`LocalContact`]: crate::sim::local_contact::LocalContact

use super::PegInHole;
use super::inner_loop::{InnerLoop, Plan, Progress, moved_bound};
use crate::sim::geometry::to_vector3;
use crate::sim::local_contact::LocalContact;
use crate::sim::wrench::Wrench;
use nalgebra::Vector3;

/// The contact of the last full evaluation, and how far it carries.
struct Carried {
    local: LocalContact,
    /// The robot's coordinates at the full evaluation.
    at: [f64; 5],
    /// How far a point of the peg may move from there before the next full evaluation, mm.
    budget: f64,
    /// The reading's force error less the contact's [F, τ_tip(x, y)]: the gravity
    /// compensation's residual and the desired force, held between full evaluations.
    error_rest: [f64; 5],
    /// The reading's force less the contact's, N.
    force_rest: Vector3<f64>,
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
            let due =
                carried.as_ref().is_none_or(|c| moved_bound(&c.at, &q, plan.reach) >= c.budget);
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
                let e = &c.error_rest;
                let error = [
                    e[0] + w.force.x,
                    e[1] + w.force.y,
                    e[2] + w.force.z,
                    e[3] + w.torque.x,
                    e[4] + w.torque.y,
                ];
                p.evaluated = false;
                (error, c.force_rest + to_vector3(w.force))
            };
            evaluated_at = q;
            p.reading = Wrench { force, torque: Vector3::zeros() };
            p.max_force = p.max_force.max(force.norm());
            if p.max_force > plan.failure {
                self.finish_live(carried.as_ref(), parts, &evaluated_at);
                let cycles = p.cycle + 1;
                return InnerLoop { max_force: p.max_force, overloaded: true, cycles, settled: false };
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
    /// from `from` one period earlier: the contact to carry from here, and this cycle's
    /// noiseless force error and force.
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
        let reading = self.measure_noiseless(&state.wrench);
        let error = self.force_error(&reading);
        let length = self.config.geometry.peg_length_mm;
        let lever = to_vector3(self.pose.tip - self.pose.sensor_origin(length));
        let at_tip = state.wrench.about(&lever);
        let contact =
            [at_tip.force.x, at_tip.force.y, at_tip.force.z, at_tip.torque.x, at_tip.torque.y];
        let error_rest = std::array::from_fn(|i| error[i] - contact[i]);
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
            error_rest,
            force_rest: reading.force - at_tip.force,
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
