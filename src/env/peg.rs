//! The peg-in-hole insertion task as an [`Environment`] (paper §2.1, §3.1; docs/model.md §1–4).
//!
//! One adjustment step (docs/model.md §3.2), by default a *settled* step on the *live*
//! force: the agent picks the admittance stiffness (or, in the position-control experiment,
//! the x displacement) at the step's start; every control period T the admittance reads the
//! F/T sensor (contact wrench → noisy reading → gravity compensation → force error) and
//! turns the error into a command of the peg about its tip (the compliance centre), its
//! displacement from the step's start pose limited to 1 mm laterally on x and y and 5° of
//! rotation about x and y (paper §3.1); the robot follows each command within the paper's
//! speed and acceleration limits ([`crate::sim::servo`]); the step ends when the robot and
//! the command have settled, or at the longest duration, and its state, forces and success
//! are read there, at rest. The contact is evaluated where the peg may have moved far
//! enough for it to change and carried by its points in between (`live`); the plain
//! per-cycle loop (`inner_loop`) is its test reference. Between steps the admittance keeps
//! nothing but the robot's pose.
//!
//! Under `control.step_force = "held"` (experiments/held-error.toml) the error read at rest
//! at the end of the previous step is held through the step instead, so the step is one
//! pose increment executed blind, computed in closed form (`closed_form`). Under
//! `control.step_end = "fixed"` (experiments/fast-arm.toml) a step is `inner_cycles` cycles
//! of the live loop, force error → Tustin admittance → command → the robot's servo with its
//! command rate and lag, whose motion and the admittance's history carry over to the next
//! step; the rest point of the admittance's spring moves to the command (or the robot) at
//! each step, so the stiffness sets how far one step pulls (free-space travel ≈ desired
//! force / K).

use crate::env::Outcome;
use crate::env::reward::{Reward, RewardConfig};
use crate::env::{ActionError, AsElement, Element, Environment, Space, Step, StepResult};
use crate::error::{
    Error, Result, require, require_above, require_count, require_positive, require_within,
};
use crate::seeding::{self, Stream};
use crate::sim::admittance::Admittance5;
use crate::sim::calibrate::{CalibrationConfig, run_calibration};
use crate::sim::contact::{ContactConfig, ContactModel};
use crate::sim::geometry::{GeometryConfig, PegPose, Scene, to_rotation3};
use crate::sim::sensor::{FtSensor, GravityCompensation, SensorConfig, to_hole_frame};
use crate::sim::servo::{Robot, RobotConfig};
use crate::sim::wrench::Wrench;
use nalgebra::Vector3;
use parry3d_f64::math::{Rot3, Vector};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

mod closed_form;
mod inner_loop;
mod live;
mod protocol;

pub use inner_loop::CycleRecord;
pub use protocol::{
    ContactSampling, ControlConfig, SettleConfig, StepEnd, StepForce, StepReference,
};

/// The task: start distribution, success and failure (paper §3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Initial tilt θ range, degrees, drawn uniformly, about a random horizontal axis.
    #[serde(deserialize_with = "crate::error::arrays::range")]
    pub tilt_deg: [f64; 2],
    /// Initial lateral offset of the tip from the hole axis, mm: the distance is drawn
    /// uniformly in this range, the direction uniformly. Up to the radial clearance
    /// (1.5 mm), so the low rim of a tilted peg can land on the hole's edge: a compliant
    /// peg is pushed into the hole by that contact, a position-controlled one jams.
    #[serde(deserialize_with = "crate::error::arrays::range")]
    pub offset_mm: [f64; 2],
    /// Success needs a depth beyond this, mm.
    pub success_depth_mm: f64,
    /// … and a contact force magnitude below this, N.
    pub success_force_n: f64,
    /// A contact force magnitude above this fails the episode, N.
    pub failure_force_n: f64,
    /// More adjustment steps than this truncate the episode.
    pub max_steps: usize,
    /// End the episode as failed (`bottomed`) when a step ends with the peg on the floor of
    /// the blind hole and not a success, while the desired insertion force is at least the
    /// success force. That force presses the peg there at every later step, so it can never
    /// succeed; without this the episode idles to the step limit, and those near-identical
    /// steps flood a learner's memory.
    pub stop_when_bottomed: bool,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            tilt_deg: [5.0, 10.0],
            offset_mm: [0.0, 1.5],
            success_depth_mm: 30.0,
            success_force_n: 2.0,
            failure_force_n: 40.0,
            max_steps: 100,
            stop_when_bottomed: true,
        }
    }
}

/// Everything the peg-in-hole environment needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PegEnvConfig {
    /// Start distribution, success and failure.
    pub task: TaskConfig,
    /// Peg and hole.
    pub geometry: GeometryConfig,
    /// Contact material.
    pub contact: ContactConfig,
    /// Inner admittance loop.
    pub control: ControlConfig,
    /// The robot arm that follows the admittance's command.
    pub robot: RobotConfig,
    /// F/T sensor.
    pub sensor: SensorConfig,
    /// Gravity-compensation calibration run before the first episode.
    pub calibration: CalibrationConfig,
    /// The fuzzy reward.
    pub reward: RewardConfig,
}

impl PegEnvConfig {
    /// Check every section, naming the file, the field and the allowed range.
    pub fn validate(&self, file: &str) -> Result<()> {
        // The geometry first: the task's success depth is checked against the hole's depth.
        self.geometry.validate(file)?;
        let t = &self.task;
        for (field, range, max, unit) in [
            ("task.tilt_deg", t.tilt_deg, 30.0, "degrees"),
            ("task.offset_mm", t.offset_mm, 5.0, "mm"),
        ] {
            for (i, v) in range.iter().enumerate() {
                require(
                    file,
                    field,
                    v.is_finite() && (0.0..=max).contains(v),
                    format!("entry {i} must be in [0, {max}] {unit}, got {v}"),
                )?;
            }
            require(
                file,
                field,
                range[0] <= range[1],
                format!("range is reversed: [{}, {}]", range[0], range[1]),
            )?;
        }
        require(
            file,
            "task.success_depth_mm",
            t.success_depth_mm > 0.0 && t.success_depth_mm < self.geometry.hole_depth_mm,
            format!(
                "must be in (0, geometry.hole_depth_mm = {}) mm, got {}",
                self.geometry.hole_depth_mm, t.success_depth_mm
            ),
        )?;
        require_positive(file, "task.failure_force_n", t.failure_force_n)?;
        require(
            file,
            "task.success_force_n",
            t.success_force_n > 0.0 && t.success_force_n < t.failure_force_n,
            format!("must be in (0, task.failure_force_n) N, got {}", t.success_force_n),
        )?;
        require_count(file, "task.max_steps", t.max_steps, 1, 10_000)?;
        self.contact.validate(file)?;
        let c = &self.control;
        c.translation.validate_section(file, "control.translation")?;
        c.rotation.validate_section(file, "control.rotation")?;
        require_within(file, "control.desired_force_n", c.desired_force_n, 0.0, 50.0)?;
        require_count(file, "control.inner_cycles", c.inner_cycles, 1, 10_000)?;
        for (field, v, hi) in [
            ("control.max_lateral_step_mm", c.max_lateral_step_mm, 10.0),
            ("control.max_rotation_step_deg", c.max_rotation_step_deg, 45.0),
        ] {
            require_above(file, field, v, 0.0, hi)?;
        }
        if c.translation.period_s != c.rotation.period_s {
            return Err(Error::config(
                file,
                "control.rotation.period_s",
                format!(
                    "must equal control.translation.period_s ({}): one inner loop drives all axes",
                    c.translation.period_s
                ),
            ));
        }
        c.settle.validate(file, c.translation.period_s)?;
        require_above(file, "control.contact_resolution_mm", c.contact_resolution_mm, 0.0, 1.0)?;
        self.robot.validate(file, c.translation.period_s)?;
        self.sensor.validate_section(file, "sensor")?;
        self.calibration.validate(file)?;
        self.reward.validate(file)?;
        Ok(())
    }
}

/// What the agent sets for one adjustment step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PegAction {
    /// Variable admittance: stiffness K1 of x and y, K2 of z, K3 of rotation about x and y
    /// (SARSA uses one value for all three).
    Stiffness {
        /// K1, N/mm.
        k_xy: f64,
        /// K2, N/mm.
        k_z: f64,
        /// K3, N·m/rad.
        k_rot: f64,
    },
    /// Position control of x (paper §3.2): move x by this many mm in this step, rigidly;
    /// the other axes keep the constant admittance.
    PositionX {
        /// Displacement along x, mm.
        dx_mm: f64,
    },
}

impl PegAction {
    /// The same stiffness on every axis.
    pub fn uniform(k: f64) -> Self {
        PegAction::Stiffness { k_xy: k, k_z: k, k_rot: k }
    }

    /// The action as text, for people: one stiffness, `k1;k2;k3`, or `x±dx`.
    pub fn label(&self) -> String {
        match *self {
            PegAction::Stiffness { k_xy, k_z, k_rot } if k_xy == k_z && k_z == k_rot => {
                format!("{k_xy}")
            }
            PegAction::Stiffness { k_xy, k_z, k_rot } => format!("{k_xy:.4};{k_z:.4};{k_rot:.4}"),
            PegAction::PositionX { dx_mm } => format!("x{dx_mm:+}"),
        }
    }
}

/// What the agent sees after a step: the F/T reading, the pose and the depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PegObservation {
    /// Gravity-compensated F/T reading in the hole frame (torque about the sensor), N, N·m.
    pub wrench: Wrench,
    /// Peg tilt about the hole's x and y axes, rad.
    pub tilt: (f64, f64),
    /// Insertion depth h, mm.
    pub depth_mm: f64,
    /// Largest compensated force magnitude during the last step, N.
    pub max_force_n: f64,
}

/// A stiffness action is member 0 of [`PegInHole`]'s action space, [K1, K2, K3]; a
/// position action member 1, `[dx]`.
impl AsElement for PegAction {
    fn to_element(&self) -> Element {
        let (member, x) = match *self {
            PegAction::Stiffness { k_xy, k_z, k_rot } => (0, vec![k_xy, k_z, k_rot]),
            PegAction::PositionX { dx_mm } => (1, vec![dx_mm]),
        };
        Element::OneOf(member, Box::new(Element::Box(x)))
    }

    fn from_element(element: &Element) -> Option<Self> {
        let Element::OneOf(member, inner) = element else { return None };
        match (member, inner.as_ref()) {
            (0, Element::Box(k)) if k.len() == 3 => {
                Some(PegAction::Stiffness { k_xy: k[0], k_z: k[1], k_rot: k[2] })
            }
            (1, Element::Box(dx)) if dx.len() == 1 => Some(PegAction::PositionX { dx_mm: dx[0] }),
            _ => None,
        }
    }
}

/// [Fx, Fy, Fz, Mx, My, Mz, θx, θy, h, max |F|] in N, N·m, rad, mm, N.
impl AsElement for PegObservation {
    fn to_element(&self) -> Element {
        let (f, m) = (&self.wrench.force, &self.wrench.torque);
        Element::Box(vec![
            f.x,
            f.y,
            f.z,
            m.x,
            m.y,
            m.z,
            self.tilt.0,
            self.tilt.1,
            self.depth_mm,
            self.max_force_n,
        ])
    }

    fn from_element(element: &Element) -> Option<Self> {
        let Element::Box(x) = element else { return None };
        let &[fx, fy, fz, mx, my, mz, tx, ty, depth_mm, max_force_n] = x.as_slice() else {
            return None;
        };
        Some(PegObservation {
            wrench: Wrench { force: Vector3::new(fx, fy, fz), torque: Vector3::new(mx, my, mz) },
            tilt: (tx, ty),
            depth_mm,
            max_force_n,
        })
    }
}

/// Per-step diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct PegInfo {
    /// Adjustment step number, from 1.
    pub step: usize,
    /// Insertion depth after the step, mm.
    pub depth_mm: f64,
    /// Compensated reading at the end of the step, hole frame.
    pub wrench: Wrench,
    /// The true contact wrench at the end of the step, hole frame (simulator only).
    pub contact: Wrench,
    /// Tilt (θx, θy) after the step, rad.
    pub tilt: (f64, f64),
    /// Largest compensated force magnitude during the step, N.
    pub max_force_n: f64,
    /// Number of separate contact regions at the end of the step (0, 1 or 2 …).
    pub contact_regions: usize,
    /// How the episode ended, if it did at this step.
    pub outcome: Option<Outcome>,
    /// The action applied.
    pub action: PegAction,
    /// How long the step lasted, s (inner cycles × period).
    pub duration_s: f64,
    /// Whether the step came to rest by the settling rule (always true for fixed slices;
    /// false for a settled step cut at its longest duration or by the failure force).
    pub settled: bool,
}

/// The peg-in-hole environment.
pub struct PegInHole {
    config: PegEnvConfig,
    scene: Scene,
    contact: ContactModel,
    sensor: FtSensor,
    compensation: GravityCompensation,
    reward: Reward,
    admittance: Admittance5,
    robot: Robot,
    /// The pose the robot's displacements are measured from: the episode's start.
    origin: PegPose,
    /// The commanded displacement [x, y, z, rx, ry] from `origin` (mm, rad) at the last
    /// inner cycle.
    command: [f64; 5],
    /// The noise of the readings the controller acts on: every reading of a fixed slice,
    /// and the reading at rest that ends a settled step. (The readings taken while a settled
    /// step moves serve only the failure-force monitor and the step's largest force; they
    /// are taken without noise, σ = 4 mN being immaterial to either, so that how often the
    /// contact is evaluated on the way leaves this stream alone.)
    noise: seeding::Rng,
    run_seed: u64,
    /// The pose at which the contact was last evaluated: the friction springs have been
    /// stretched up to there.
    evaluated: PegPose,
    pose: PegPose,
    /// The pose one inner cycle earlier (friction's sliding speed).
    previous: PegPose,
    steps: usize,
    last: PegObservation,
    /// The inner cycles recorded, when recording ([`PegInHole::record_cycles`]).
    trace: Option<Vec<CycleRecord>>,
}

impl PegInHole {
    /// Build the environment and run the gravity-compensation calibration with `run_seed`.
    pub fn new(config: PegEnvConfig, run_seed: u64) -> Result<Self> {
        let report = run_calibration(&config.sensor, &config.calibration, run_seed)?;
        // The bias drifted by `residual_bias_force_n` after the calibration: the reading
        // carries it and the calibrated compensation does not, so it stays in every
        // compensated reading. Subtracting a zero drift leaves every bit as it was.
        let mut compensation = report.identified;
        compensation.bias.force -= Vector3::from(config.sensor.residual_bias_force_n);
        let scene = Scene::new(&config.geometry);
        let admittance = Admittance5::new(config.control.translation, config.control.rotation);
        let robot = Robot::new(&config.robot, config.control.translation.period_s);
        Ok(PegInHole {
            scene,
            contact: ContactModel::new(config.contact.clone()),
            sensor: FtSensor::new(config.sensor.clone()),
            compensation,
            reward: Reward::new(config.reward.clone()),
            admittance,
            robot,
            origin: PegPose::upright(Vector::ZERO),
            command: [0.0; 5],
            noise: seeding::rng(run_seed, Stream::SensorNoise, 0),
            evaluated: PegPose::upright(Vector::ZERO),
            run_seed,
            pose: PegPose::upright(Vector::ZERO),
            previous: PegPose::upright(Vector::ZERO),
            steps: 0,
            last: PegObservation {
                wrench: Wrench::zero(),
                tilt: (0.0, 0.0),
                depth_mm: 0.0,
                max_force_n: 0.0,
            },
            trace: None,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PegEnvConfig {
        &self.config
    }

    /// The scene (shapes).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The current pose of the peg.
    pub fn pose(&self) -> PegPose {
        self.pose
    }

    /// Place the peg at `pose`, the robot at rest there (tests and custom start
    /// distributions).
    pub fn set_pose(&mut self, pose: PegPose) {
        self.pose = pose;
        self.previous = pose;
        self.evaluated = pose;
        self.origin = pose;
        self.robot.reset();
        self.admittance.reset();
        self.command = [0.0; 5];
        self.contact.reset();
        self.last = self.observe(0.0).0;
    }

    /// The seed of episode `index` of this run: what [`crate::env::runner`] passes to `reset`.
    pub fn episode_seed(&self, index: u64) -> u64 {
        seeding::derive(self.run_seed, Stream::InitialPose, index)
    }

    /// What the controller sees of the contact wrench `contact` (hole frame) at the current
    /// pose: the F/T reading with payload, bias and noise, gravity-compensated, back in the
    /// hole frame.
    fn measure(&mut self, contact: &Wrench) -> Wrench {
        let rotation = to_rotation3(&self.pose.rotation);
        let reading = self.sensor.read(contact, &rotation, &mut self.noise);
        to_hole_frame(&self.compensation.compensate(&reading, &rotation), &rotation)
    }

    /// The compensated reading of `contact` at the current pose without sensor noise.
    fn measure_noiseless(&self, contact: &Wrench) -> Wrench {
        let rotation = to_rotation3(&self.pose.rotation);
        let reading = self.sensor.read_noiseless(contact, &rotation);
        to_hole_frame(&self.compensation.compensate(&reading, &rotation), &rotation)
    }

    /// Read the sensor at the current pose: (observation, true contact, contact regions).
    /// The observation after a step, the raw contact wrench, the number of contact regions
    /// and whether the peg touches the hole's floor.
    fn observe(&mut self, max_force_n: f64) -> (PegObservation, Wrench, usize, bool) {
        let state = self.contact.evaluate_at_rest(&self.scene, &self.pose, &self.evaluated);
        self.evaluated = self.pose;
        let floor = self.scene.floor_part;
        let on_floor = state.points.iter().any(|p| p.part == floor);
        let wrench = self.measure(&state.wrench);
        let (tx, ty) = self.pose.tilt();
        let obs = PegObservation {
            wrench,
            tilt: (tx, ty),
            depth_mm: self.pose.depth_mm(),
            max_force_n: max_force_n.max(wrench.force_norm()),
        };
        (obs, state.wrench, state.regions(0.5), on_floor)
    }

    fn draw_start<R: Rng>(&self, rng: &mut R) -> PegPose {
        let t = &self.config.task;
        let tilt = lerp(t.tilt_deg, rng.random::<f64>()).to_radians();
        let tilt_axis = rng.random::<f64>() * std::f64::consts::TAU;
        let offset = lerp(t.offset_mm, rng.random::<f64>());
        let offset_dir = rng.random::<f64>() * std::f64::consts::TAU;
        let axis = Vector::new(tilt_axis.cos(), tilt_axis.sin(), 0.0);
        let rotation = Rot3::from_axis_angle(axis, tilt);
        let tip = Vector::new(offset * offset_dir.cos(), offset * offset_dir.sin(), 0.0);
        PegPose { tip, rotation }
    }
}

fn lerp(range: [f64; 2], u: f64) -> f64 {
    range[0] + (range[1] - range[0]) * u
}

impl Environment for PegInHole {
    type Observation = PegObservation;
    type Action = PegAction;
    type Info = PegInfo;

    /// [Fx, Fy, Fz, Mx, My, Mz, θx, θy, h, max |F|] (see [`PegObservation`]'s element). The
    /// forces, torques and the depth are unbounded: the sensor noise is Gaussian, and the
    /// reading that ends a step over the failure force is reported as measured, not
    /// clipped; the depth is where the penalty contact lets the tip go. The tilts come from
    /// `atan2`, so they lie in [−π, π]; the largest force is a magnitude, ≥ 0.
    fn observation_space(&self) -> Space {
        let inf = f64::INFINITY;
        let pi = std::f64::consts::PI;
        Space::Box {
            low: vec![-inf, -inf, -inf, -inf, -inf, -inf, -pi, -pi, -inf, 0.0],
            high: vec![inf, inf, inf, inf, inf, inf, pi, pi, inf, inf],
        }
    }

    /// One of: [`PegAction::Stiffness`] as [K1, K2, K3], each finite and ≥ 0 (the Tustin
    /// admittance is well defined for any such stiffness, K = 0 being a pure mass–damper);
    /// or [`PegAction::PositionX`] as `[dx]` within ± `control.max_lateral_step_mm`, the
    /// per-step lateral limit that the stiffness actions' motion is clipped to and that the
    /// rigid x ramp of position control must respect too. The learners' narrower ranges
    /// come from their views ([`crate::env::tasks`]).
    fn action_space(&self) -> Space {
        let lateral = self.config.control.max_lateral_step_mm;
        Space::OneOf(vec![
            Space::uniform_box(3, 0.0, f64::INFINITY),
            Space::uniform_box(1, -lateral, lateral),
        ])
    }

    /// The start pose is drawn from `seed` alone. The sensor noise is not: it is one stream
    /// per run (seeded by the run seed in [`PegInHole::new`]) that goes on across episodes,
    /// so the same `seed` later in a run gives the same pose but another reading. Only a
    /// freshly built environment repeats an episode bit for bit (what `check_env` checks
    /// with `reset_fixes_episode` cleared). Reseeding the noise per episode would be
    /// Gymnasium's rule, at the price of every recorded run's numbers.
    fn reset(&mut self, seed: u64) -> PegObservation {
        let mut rng = seeding::rng(seed, Stream::InitialPose, 0);
        let start = self.draw_start(&mut rng);
        self.steps = 0;
        self.set_pose(start);
        self.last
    }

    fn step(&mut self, action: &PegAction) -> StepResult<PegObservation, PegInfo> {
        let space = self.action_space();
        if !space.contains(&action.to_element()) {
            return Err(ActionError::new(action, space));
        }
        let depth_before = self.pose.depth_mm();
        let inner = self.run_inner_loop(action);
        let (max_force, overloaded) = (inner.max_force, inner.overloaded);
        self.steps += 1;
        let (obs, contact, regions, on_floor) = self.observe(max_force);
        let t = &self.config.task;
        let outcome = if overloaded || obs.max_force_n > t.failure_force_n {
            Some(Outcome::ForceLimit)
        } else if obs.depth_mm > t.success_depth_mm && obs.wrench.force_norm() < t.success_force_n {
            Some(Outcome::Success)
        } else if t.stop_when_bottomed
            && on_floor
            && self.config.control.desired_force_n >= t.success_force_n
        {
            // Only a desired force at or above the success force holds the peg on the floor
            // above it; a gentler one lets the floor state succeed.
            Some(Outcome::Bottomed)
        } else if self.steps >= t.max_steps {
            Some(Outcome::StepLimit)
        } else {
            None
        };
        let reward = self.reward.reward(depth_before, obs.depth_mm, outcome);
        self.last = obs;
        Ok(Step {
            observation: obs,
            reward,
            terminated: matches!(
                outcome,
                Some(Outcome::Success | Outcome::ForceLimit | Outcome::Bottomed)
            ),
            truncated: outcome == Some(Outcome::StepLimit),
            info: PegInfo {
                step: self.steps,
                depth_mm: obs.depth_mm,
                wrench: obs.wrench,
                contact,
                tilt: obs.tilt,
                max_force_n: obs.max_force_n,
                contact_regions: regions,
                outcome,
                action: *action,
                duration_s: inner.cycles as f64 * self.config.control.translation.period_s,
                settled: inner.settled,
            },
        })
    }
}
