//! The step protocol's configuration: how one adjustment step runs and ends (paper §3.1,
//! docs/model.md §3.2).

use crate::error::{Result, require, require_above};
use crate::sim::admittance::AdmittanceParams;
use serde::{Deserialize, Serialize};

/// The inner control loop of one adjustment step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Admittance of the translation axes x, y, z (Table 1; `stiffness` is the constant
    /// stiffness of non-learning axes and of the `constant` baseline).
    pub translation: AdmittanceParams,
    /// Admittance of the rotation axes about x and y at the peg tip, with torque in N·m and
    /// rotation in rad (Table 1's numbers in those units).
    pub rotation: AdmittanceParams,
    /// Desired insertion force along −z, N: the force error on z is F_z − this.
    pub desired_force_n: f64,
    /// How an adjustment step ends: when the motion has settled (the paper's protocol,
    /// docs/model.md §3.2), or after a fixed number of inner cycles.
    pub step_end: StepEnd,
    /// The settling rule of [`StepEnd::Settled`].
    pub settle: SettleConfig,
    /// What force a settled step's admittance acts on: the live reading of every control
    /// period (the default, Eq. 5 as a controller runs it), or the reading at rest at the
    /// step's start, held (the protocol before issue 27, `experiments/held-error.toml`).
    pub step_force: StepForce,
    /// Inner admittance cycles per adjustment step under [`StepEnd::Fixed`] (the fast-arm
    /// overlay's 80 × 0.5 ms = 40 ms, a slice of a moving arm). Unused when steps settle.
    pub inner_cycles: usize,
    /// Largest lateral motion of one adjustment step on x and on y, mm.
    pub max_lateral_step_mm: f64,
    /// Largest rotation of one adjustment step about x and about y, degrees.
    pub max_rotation_step_deg: f64,
    /// Where an adjustment step starts the admittance from.
    pub step_reference: StepReference,
    /// How often a settled step evaluates the contact on its way (numerics, not physics).
    pub contact_sampling: ContactSampling,
    /// Under [`ContactSampling::Adaptive`], in contact: the contact is evaluated again once
    /// a point of the peg may have moved this far, mm. The contact force changes by at most
    /// about k_env times this between evaluations (4 N at the default 40 N/mm and 0.1 mm),
    /// and a force limit crossed between two evaluations is found by bisection; the step's
    /// reading at rest is exact whatever it is. 0.1 mm: against the plain per-cycle loop,
    /// outcomes and step counts agreed at 0.02 and at 0.1 mm alike, at 2–5× less cost
    /// (docs/measurements.md, "Settled steps"); the tests hold it to the plain loop.
    pub contact_resolution_mm: f64,
}

/// How often a settled adjustment step evaluates the contact while it moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSampling {
    /// When the peg may have reached the hole, or has moved by `contact_resolution_mm` in
    /// contact; the readings on the way are taken without noise (the default).
    Adaptive,
    /// At every inner cycle: the plain time-stepped loop, the closed form's test reference
    /// (its readings on the way are noiseless too: the step's force error is held).
    EveryCycle,
}

/// What force the admittance of a settled adjustment step acts on (docs/model.md §3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepForce {
    /// The live reading of every control period T, noisy and gravity-compensated: the
    /// admittance yields while the robot moves, as Eq. 5 does on a real controller.
    Live,
    /// The reading taken at rest at the end of the previous step, held through the step:
    /// the admittance turns it into one pose increment that the robot executes blind (the
    /// settled protocol of issue 19; the overlay `experiments/held-error.toml`).
    Held,
}

/// How an adjustment step ends (docs/model.md §3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepEnd {
    /// The step runs until the robot and the admittance have come to rest
    /// ([`SettleConfig`]), or until its longest duration: the robot completes the pose
    /// increment the admittance asks for, and the state is read at rest.
    Settled,
    /// The step is a fixed slice of `control.inner_cycles` cycles, whatever the motion is
    /// doing at its end (the fast-arm overlay).
    Fixed,
}

/// When a settled adjustment step ends: the motion has come to rest, or `max_duration_s`
/// has passed since the step began, whichever comes first.
///
/// At rest means that over the last window of `hold_s`, neither the robot's pose nor the
/// commanded pose has moved, on any axis, by more than the threshold speed times `hold_s`
/// (net displacement from the window's start to its end). The windows are consecutive
/// slices of the step, from its start. Both must be still: a robot at rest whose command is
/// still moving has not finished the increment, and a command at rest that the robot has not
/// reached is still being executed. A net displacement, not an instantaneous speed: with the
/// force fed back live (the probe that led to settled steps), the F/T noise (σ = 4 mN) kept
/// the admittance creeping at ~0.03–0.2 mm/s at a wall, and a net displacement over a
/// window tells such creep from motion; it also holds the ends of a profile, where the
/// speed passes through zero, from counting as rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleConfig {
    /// Translation speed below which the robot and the command count as still, mm/s: 5 % of
    /// the paper's 1 mm/s.
    pub speed_mm_s: f64,
    /// Rotation speed below which they count as still, degrees/s.
    pub angular_speed_deg_s: f64,
    /// The window over which the net motion is measured, s. 0.2 s: at the paper's 1 mm/s²
    /// a motion starting or ending within a window covers at least ½·a·t² = 20 µm in it,
    /// twice the 10 µm the thresholds allow, so neither end of a move is taken for rest.
    pub hold_s: f64,
    /// The longest an adjustment step may last, s: a step that has not settled by then ends
    /// there, and its state is read in motion (`steps.csv` marks it). 120 s: twice the
    /// longest increment's motion (F_d / K = 50 mm at K = 0.1, 51 s at 1 mm/s and 1 mm/s²).
    pub max_duration_s: f64,
}

impl Default for SettleConfig {
    fn default() -> Self {
        SettleConfig {
            speed_mm_s: 0.05,
            angular_speed_deg_s: 0.05,
            hold_s: 0.2,
            max_duration_s: 120.0,
        }
    }
}

impl SettleConfig {
    pub(crate) fn validate(&self, file: &str, period_s: f64) -> Result<()> {
        require_above(file, "control.settle.speed_mm_s", self.speed_mm_s, 0.0, 1000.0)?;
        require_above(
            file,
            "control.settle.angular_speed_deg_s",
            self.angular_speed_deg_s,
            0.0,
            1000.0,
        )?;
        require_above(file, "control.settle.hold_s", self.hold_s, 0.0, 10.0)?;
        require_above(file, "control.settle.max_duration_s", self.max_duration_s, 0.0, 600.0)?;
        require(
            file,
            "control.settle.hold_s",
            self.hold_s >= period_s && self.hold_s < self.max_duration_s,
            format!(
                "must be in [control.translation.period_s = {period_s}, \
                 control.settle.max_duration_s = {}) s, got {}",
                self.max_duration_s, self.hold_s
            ),
        )
    }

    /// Inner cycles the speeds must stay below their thresholds, at least 1.
    pub(crate) fn hold_cycles(&self, period_s: f64) -> usize {
        ((self.hold_s / period_s).ceil() as usize).max(1)
    }

    /// The most inner cycles of one step.
    pub(crate) fn max_cycles(&self, period_s: f64) -> usize {
        ((self.max_duration_s / period_s).ceil() as usize).max(1)
    }
}

/// Where an adjustment step starts the admittance from (docs/model.md §3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepReference {
    /// The spring's rest point moves to the current command; the admittance's velocity and
    /// force history carry over, so the commanded motion goes on across steps, as the robot's
    /// own motion does (the fast-arm overlay).
    Command,
    /// The admittance restarts from rest at the robot's measured pose: every step's pose
    /// increment is measured from where the robot stands (stop-and-go, the default).
    Robot,
}

impl Default for ControlConfig {
    fn default() -> Self {
        // T = 0.25 ms (AdmittanceParams::default): the force is measured at the pose reached
        // one cycle earlier, a negative damping k_env·T that must stay below B (here
        // 40 N/mm × 0.25 ms = 0.01 against B = 0.02 N·s/mm). The robot's own lag
        // (crate::sim::servo) comes on top of it.
        let translation = AdmittanceParams::default();
        ControlConfig {
            translation,
            rotation: translation,
            desired_force_n: 5.0,
            step_end: StepEnd::Settled,
            settle: SettleConfig::default(),
            step_force: StepForce::Live,
            inner_cycles: 80,
            max_lateral_step_mm: 1.0,
            max_rotation_step_deg: 5.0,
            step_reference: StepReference::Robot,
            contact_sampling: ContactSampling::Adaptive,
            contact_resolution_mm: 0.1,
        }
    }
}
