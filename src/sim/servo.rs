//! The robot arm as a machine: how the robot's pose follows the pose the admittance
//! commands (docs/model.md §3.3).
//!
//! The admittance law produces a commanded pose every inner cycle. A UR10-class arm does not
//! teleport there. Per motion axis (x, y, z in mm, rotation about x and y in rad):
//!
//! 1. **Command rate.** The robot controller takes a new target every `command_period_s`
//!    (the CB-series `servoj` runs at 125 Hz) and holds it until the next one.
//! 2. **Servo.** It tracks the held target r with a proportional servo of time constant
//!    τ, braking in time for the acceleration limit and never faster than the speed
//!    limit:
//!
//!    ```text
//!    e  = r − x
//!    v* = sign(e) · min(|e| / τ, √(2·a_max·|e|), v_max)
//!    v  ← v + clamp(v* − v, −a_max·dt, a_max·dt)
//!    x  ← x + v·dt
//!    ```
//!
//!    A long move is therefore a trapezoid (accelerate at a_max, cruise at v_max, brake at
//!    a_max); a short one is the first-order step response x = D·(1 − e^(−t/τ)).
//! 3. **Motion carries over.** The servo's velocity is state: it survives adjustment steps,
//!    so a fast approach meets the rim, the wall or the floor with speed. The contact can
//!    stop the robot only as fast as its servo brakes: a robot that meets a spring k_env at
//!    speed v, with the new target taking effect t_d later, penetrates
//!    v·t_d + v²/(2·a_max), and the peak force is k_env times that.
//!
//! The numbers and their sources are in [`RobotConfig`].

use crate::error::{Result, require, require_above};
use serde::{Deserialize, Serialize};

/// The arm's command rate, servo lag and motion limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Period at which the robot controller accepts a new target pose, s. By default the
    /// admittance's own period T = 0.25 ms: the robot takes every output of Eq. 5, and the
    /// contact loop's stability rule k_env·T < B (docs/model.md §3.1) is this loop's. The UR
    /// CB-series `servoj` runs at 125 Hz, 0.008 s (the fast-arm overlay), the e-series at
    /// 500 Hz.
    pub command_period_s: f64,
    /// Time constant τ of the servo that tracks the held target, s. By default T: the
    /// position loop reaches each target within the period where the limits allow (a
    /// deadbeat servo; the lag is then the one period by which the force is read late). A
    /// lagging arm (the fast-arm overlay's 5 ms) delays the force the admittance sees by its
    /// lag, and against a contact of stiffness k_env that delay acts as a negative damping
    /// k_env·τ: Table 1's B = 0.02 N·s/mm is then exceeded from about 2 N/mm on
    /// (docs/model.md §3.3, measured in docs/measurements.md).
    pub servo_time_constant_s: f64,
    /// Translation speed limit, mm/s. The paper limits "the velocity and acceleration of the
    /// robot … (0.001 m/s²)" for safety (§3.1): read as a speed, 0.001 m/s = 1 mm/s at the
    /// tool (docs/model.md §3.3).
    pub max_speed_mm_s: f64,
    /// Translation acceleration limit, mm/s²: 1200 mm/s², URScript's default tool
    /// acceleration. Not the paper's 0.001 m/s² read as an acceleration: an arm that brakes
    /// at 1 mm/s² overshoots a contact by v²/(2a) = 0.5 mm from 1 mm/s, and an admittance
    /// closed through it against a stiff contact never settles (docs/model.md §3.3).
    pub max_acceleration_mm_s2: f64,
    /// Rotation speed limit about the peg tip, degrees/s: the linear limit at the sensor end of
    /// the 40 mm peg, (1 mm/s) / (40 mm) = 0.025 rad/s ≈ 1.432 °/s, so that turning the peg
    /// about its tip moves the flange no faster than translating it.
    pub max_angular_speed_deg_s: f64,
    /// Rotation acceleration limit about the peg tip, degrees/s²: likewise (1200 mm/s²) /
    /// (40 mm) = 30 rad/s² ≈ 1718.9 °/s².
    pub max_angular_acceleration_deg_s2: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        let period = crate::sim::admittance::AdmittanceParams::default().period_s;
        RobotConfig {
            command_period_s: period,
            servo_time_constant_s: period,
            max_speed_mm_s: 1.0,
            max_acceleration_mm_s2: 1200.0,
            max_angular_speed_deg_s: PAPER_ANGULAR_SPEED_DEG_S,
            max_angular_acceleration_deg_s2: ANGULAR_ACCELERATION_DEG_S2,
        }
    }
}

impl RobotConfig {
    /// Check every field, naming the file, the field and the allowed range. `period_s` is
    /// the inner cycle the servo is stepped at.
    pub fn validate(&self, file: &str, period_s: f64) -> Result<()> {
        require_above(file, "robot.command_period_s", self.command_period_s, 0.0, 1.0)?;
        require(
            file,
            "robot.command_period_s",
            self.command_period_s >= period_s,
            format!(
                "must be at least the inner cycle control.translation.period_s ({period_s} s), \
                 got {}",
                self.command_period_s
            ),
        )?;
        // The controller latches a command every `cycles_per_command` inner cycles: a period
        // between two multiples of the cycle would be rounded to one, silently changing the
        // command rate the configuration states.
        let cycles = self.command_period_s / period_s;
        require(
            file,
            "robot.command_period_s",
            (cycles - cycles.round()).abs() <= 1e-9 * cycles.max(1.0),
            format!(
                "must be a whole number of inner cycles of control.translation.period_s \
                 ({period_s} s): got {} s = {cycles} cycles (e.g. {} or {} s)",
                self.command_period_s,
                cycles.floor().max(1.0) * period_s,
                (cycles.floor() + 1.0) * period_s
            ),
        )?;
        require_above(file, "robot.servo_time_constant_s", self.servo_time_constant_s, 0.0, 1.0)?;
        require(
            file,
            "robot.servo_time_constant_s",
            self.servo_time_constant_s >= period_s,
            format!(
                "must be at least the inner cycle ({period_s} s): a shorter one overshoots its \
                 target every cycle, got {}",
                self.servo_time_constant_s
            ),
        )?;
        for (field, v, hi) in [
            ("robot.max_speed_mm_s", self.max_speed_mm_s, 10_000.0),
            ("robot.max_acceleration_mm_s2", self.max_acceleration_mm_s2, 1e6),
            ("robot.max_angular_speed_deg_s", self.max_angular_speed_deg_s, 10_000.0),
            ("robot.max_angular_acceleration_deg_s2", self.max_angular_acceleration_deg_s2, 1e7),
        ] {
            require_above(file, field, v, 0.0, hi)?;
        }
        Ok(())
    }

    /// Inner cycles per command period, at least 1; [`RobotConfig::validate`] refuses a
    /// period that is not a whole number of cycles, so the rounding only absorbs the
    /// floating-point error of the division.
    pub(crate) fn cycles_per_command(&self, period_s: f64) -> usize {
        ((self.command_period_s / period_s).round() as usize).max(1)
    }
}

/// The paper's 1 mm/s at the far end of the 40 mm peg, in degrees: 0.025 rad/s ≈ 1.432 °/s.
const PAPER_ANGULAR_SPEED_DEG_S: f64 = 1.432_394_487_827_058;

/// URScript's 1200 mm/s² at the far end of the 40 mm peg, in degrees: 30 rad/s² ≈ 1718.9 °/s².
const ANGULAR_ACCELERATION_DEG_S2: f64 = 1_718.873_385_392_469_6;

/// One servo-driven axis: position, velocity and the target it holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoAxis {
    /// Position (mm or rad).
    pub position: f64,
    /// Velocity (mm/s or rad/s).
    pub velocity: f64,
    /// The target held since the last command.
    pub target: f64,
    time_constant: f64,
    /// 1 / τ, the proportional gain.
    rate: f64,
    max_speed: f64,
    max_acceleration: f64,
}

impl ServoAxis {
    /// An axis at rest at 0 with time constant τ (s), speed and acceleration limits.
    pub fn new(time_constant: f64, max_speed: f64, max_acceleration: f64) -> Self {
        ServoAxis {
            position: 0.0,
            velocity: 0.0,
            target: 0.0,
            time_constant,
            rate: 1.0 / time_constant,
            max_speed,
            max_acceleration,
        }
    }

    /// Advance one inner cycle of `dt` seconds towards the held target.
    pub fn step(&mut self, dt: f64) {
        let e = self.target - self.position;
        if e == 0.0 && self.velocity == 0.0 {
            // At rest on its target: the law below would leave it there, to the bit.
            return;
        }
        let speed = (e.abs() / self.time_constant)
            .min((2.0 * self.max_acceleration * e.abs()).sqrt())
            .min(self.max_speed);
        let wanted = speed.copysign(e);
        let dv = self.max_acceleration * dt;
        self.velocity += (wanted - self.velocity).clamp(-dv, dv);
        self.position += self.velocity * dt;
    }
}

impl ServoAxis {
    /// Advance one inner cycle of `dt` seconds following the held target as a trajectory:
    /// the proportional law without the braking term, v* = clamp(e/τ, ±v_max), the velocity
    /// moving toward v* by at most a_max·dt. A point-to-point move brakes in time for its
    /// target ([`step`](Self::step)); a robot that follows an admittance's output, which
    /// moves every period, leaves the deceleration to the admittance and brakes only as fast
    /// as its acceleration limit allows when the admittance asks for more.
    pub fn follow(&mut self, dt: f64) {
        let e = self.target - self.position;
        if e == 0.0 && self.velocity == 0.0 {
            return;
        }
        let wanted = (e * self.rate).clamp(-self.max_speed, self.max_speed);
        let dv = self.max_acceleration * dt;
        self.velocity += (wanted - self.velocity).clamp(-dv, dv);
        self.position += self.velocity * dt;
    }
}

/// One piece of a [`Profile`]: constant acceleration from `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    t0: f64,
    x0: f64,
    v0: f64,
    acceleration: f64,
}

/// The time-optimal motion of one axis from position `x0` and velocity `v0` to rest at a
/// held target under its speed and acceleration limits, in continuous time: brake first if
/// moving away or too fast to stop short, then accelerate, cruise at the speed limit if the
/// distance allows, and brake at the acceleration limit onto the target. It is what the
/// discrete servo ([`ServoAxis::step`]) follows, without the servo's lag (τ, the command
/// latch) and cycle quantisation: within micrometres of it at the paper's speeds, and
/// exactly at the end, where both rest on the target.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pieces: Vec<Piece>,
    end: f64,
    target: f64,
}

impl Profile {
    /// The profile from `(x0, v0)` to rest at `target` with limits `max_speed` and
    /// `max_acceleration` (both > 0).
    pub fn new(x0: f64, v0: f64, target: f64, max_speed: f64, max_acceleration: f64) -> Self {
        let a = max_acceleration;
        let mut p = Profile { pieces: Vec::with_capacity(4), end: 0.0, target };
        let (mut x, mut v) = (x0, v0.clamp(-max_speed, max_speed));
        let d = target - x;
        // Brake to rest first when moving away from the target, or too fast to stop short.
        if v != 0.0 && (v * d < 0.0 || v * v / (2.0 * a) > d.abs()) {
            // Ends at rest, by construction (not by rounding).
            x = p.push(x, v, -a * v.signum(), v.abs() / a).0;
            v = 0.0;
        }
        let d = target - x;
        let (dir, dist, u) = (d.signum(), d.abs(), v.abs());
        if dist > 0.0 {
            let peak = max_speed.min((a * dist + 0.5 * u * u).sqrt());
            let t1 = (peak - u) / a;
            let d1 = (peak * peak - u * u) / (2.0 * a);
            let t3 = peak / a;
            let d3 = peak * peak / (2.0 * a);
            let t2 = ((dist - d1 - d3) / peak).max(0.0);
            (x, v) = p.push(x, v, dir * a, t1);
            (x, v) = p.push(x, v, 0.0, t2);
            p.push(x, v, -dir * a, t3);
        }
        p
    }

    /// Append a piece of `dt` seconds at `acceleration` from `(x, v)`; the state after it.
    fn push(&mut self, x: f64, v: f64, acceleration: f64, dt: f64) -> (f64, f64) {
        if dt <= 0.0 {
            return (x, v);
        }
        self.pieces.push(Piece { t0: self.end, x0: x, v0: v, acceleration });
        self.end += dt;
        (x + v * dt + 0.5 * acceleration * dt * dt, v + acceleration * dt)
    }

    /// When the axis comes to rest on its target, s.
    pub fn duration(&self) -> f64 {
        self.end
    }

    /// The times at which the motion turns back (its velocity changes sign), s.
    pub fn reversals(&self) -> impl Iterator<Item = f64> + '_ {
        self.pieces
            .windows(2)
            .filter(|w| w[0].v0 * w[1].acceleration < 0.0 && w[1].v0 == 0.0)
            .map(|w| w[1].t0)
    }

    /// Position at time `t` (s) from the start; the target from the end on.
    pub fn position(&self, t: f64) -> f64 {
        if t >= self.end {
            return self.target;
        }
        match self.pieces.iter().rev().find(|p| p.t0 <= t) {
            Some(p) => {
                let dt = t - p.t0;
                p.x0 + p.v0 * dt + 0.5 * p.acceleration * dt * dt
            }
            None => self.pieces.first().map_or(self.target, |p| p.x0),
        }
    }

    /// Velocity at time `t` (s) from the start; 0 from the end on.
    pub fn velocity(&self, t: f64) -> f64 {
        if t >= self.end {
            return 0.0;
        }
        match self.pieces.iter().rev().find(|p| p.t0 <= t) {
            Some(p) => p.v0 + p.acceleration * (t - p.t0),
            None => 0.0,
        }
    }
}

/// The robot's five motion axes [x, y, z, rx, ry] (mm, rad) as displacements from the pose
/// of the episode's start, with the command latch of [`RobotConfig::command_period_s`].
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    axes: [ServoAxis; 5],
    period_s: f64,
    cycles_per_command: usize,
    cycle: usize,
}

impl Robot {
    /// A robot at rest stepped every `period_s` seconds.
    pub fn new(config: &RobotConfig, period_s: f64) -> Self {
        let tau = config.servo_time_constant_s;
        let lin = ServoAxis::new(tau, config.max_speed_mm_s, config.max_acceleration_mm_s2);
        let rot = ServoAxis::new(
            tau,
            config.max_angular_speed_deg_s.to_radians(),
            config.max_angular_acceleration_deg_s2.to_radians(),
        );
        Robot {
            axes: [lin, lin, lin, rot, rot],
            period_s,
            cycles_per_command: config.cycles_per_command(period_s),
            cycle: 0,
        }
    }

    /// Back to rest at the origin, the latch phase restarted.
    pub fn reset(&mut self) {
        for a in &mut self.axes {
            a.position = 0.0;
            a.velocity = 0.0;
            a.target = 0.0;
        }
        self.cycle = 0;
    }

    /// One inner cycle: take `command` as the new target if the controller accepts one this
    /// cycle, then move every axis.
    pub fn step(&mut self, command: &[f64; 5]) {
        if self.cycle.is_multiple_of(self.cycles_per_command) {
            for (a, c) in self.axes.iter_mut().zip(command) {
                a.target = *c;
            }
        }
        self.cycle += 1;
        for a in &mut self.axes {
            a.step(self.period_s);
        }
    }

    /// One inner cycle following `command` as a trajectory ([`ServoAxis::follow`]) on every
    /// axis but those marked in `point_to_point`, which move to it as a target
    /// ([`ServoAxis::step`]: position control's rigid x). The command is taken at the
    /// controller's command rate as in [`step`](Self::step).
    pub fn follow(&mut self, command: &[f64; 5], point_to_point: [bool; 5]) {
        if self.cycle.is_multiple_of(self.cycles_per_command) {
            for (a, c) in self.axes.iter_mut().zip(command) {
                a.target = *c;
            }
        }
        self.cycle += 1;
        for (a, target) in self.axes.iter_mut().zip(point_to_point) {
            match target {
                true => a.step(self.period_s),
                false => a.follow(self.period_s),
            }
        }
    }

    /// The closed-form motion of every axis from its present state to rest at `target`
    /// ([`Profile`]).
    pub fn profiles(&self, target: &[f64; 5]) -> [Profile; 5] {
        std::array::from_fn(|i| {
            let a = &self.axes[i];
            Profile::new(a.position, a.velocity, target[i], a.max_speed, a.max_acceleration)
        })
    }

    /// Put every axis at `position` with `velocity`, holding `target`: where a closed-form
    /// motion has brought the robot. The command latch restarts.
    pub fn place(&mut self, position: &[f64; 5], velocity: &[f64; 5], target: &[f64; 5]) {
        for (i, a) in self.axes.iter_mut().enumerate() {
            a.position = position[i];
            a.velocity = velocity[i];
            a.target = target[i];
        }
        self.cycle = 0;
    }

    /// Positions [x, y, z, rx, ry].
    pub fn position(&self) -> [f64; 5] {
        self.axes.map(|a| a.position)
    }

    /// Velocities [x, y, z, rx, ry] (mm/s, rad/s).
    pub fn velocity(&self) -> [f64; 5] {
        self.axes.map(|a| a.velocity)
    }

    /// One axis.
    pub fn axis(&self, i: usize) -> &ServoAxis {
        &self.axes[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The UR CB-series arm of the fast-arm overlay: a command every 8 ms, τ = 5 ms.
    fn cb_series() -> RobotConfig {
        RobotConfig {
            command_period_s: 0.008,
            servo_time_constant_s: 0.005,
            ..RobotConfig::default()
        }
    }

    #[test]
    fn a_command_period_between_two_cycle_counts_is_refused_not_rounded() {
        let period = 0.0005;
        let mut robot = cb_series();
        robot.validate("r.toml", period).unwrap();
        assert_eq!(robot.cycles_per_command(period), 16);
        let own = crate::sim::admittance::AdmittanceParams::default().period_s;
        assert_eq!(RobotConfig::default().cycles_per_command(own), 1, "every period");
        robot.command_period_s = 0.0081;
        let e = robot.validate("r.toml", period).unwrap_err().to_string();
        assert!(
            e.contains("robot.command_period_s")
                && e.contains("16.2 cycles")
                && e.contains("0.008"),
            "{e}"
        );
        // Floating-point division error is not a fraction of a cycle.
        robot.command_period_s = 0.0005 * 3.0;
        robot.validate("r.toml", period).unwrap();
        assert_eq!(robot.cycles_per_command(period), 3);
    }

    const DT: f64 = 0.0005;

    /// A long move from rest is the trapezoid of the two limits: accelerate to v_max at
    /// a_max, cruise, brake at a_max. Its duration is D/v_max + v_max/a_max.
    #[test]
    fn long_move_is_the_trapezoidal_profile() {
        let (v, a, d) = (250.0, 1200.0, 200.0);
        let mut s = ServoAxis::new(0.005, v, a);
        s.target = d;
        let mut t = 0.0;
        let mut peak: f64 = 0.0;
        let at = |t: f64, x: f64, vel: f64| {
            // Position at time t of the ideal trapezoid.
            let t1 = v / a;
            let cruise_end = d / v;
            let ideal = if t < t1 {
                0.5 * a * t * t
            } else if t < cruise_end {
                0.5 * a * t1 * t1 + v * (t - t1)
            } else {
                let tb = (t - cruise_end).min(t1);
                d - 0.5 * a * t1 * t1 + v * tb - 0.5 * a * tb * tb
            };
            // The P tail near the target and the discrete cycle stay within a fraction of a mm.
            assert!((x - ideal).abs() < 0.6, "t = {t}: x = {x}, trapezoid {ideal}");
            assert!(vel <= v + 1e-9, "speed {vel} beyond the limit");
        };
        // Arrival: within 0.05 mm, where the P tail of the brake takes over (|e| < 2·a·τ²).
        while (s.target - s.position).abs() > 0.05 {
            let v0 = s.velocity;
            s.step(DT);
            t += DT;
            assert!((s.velocity - v0).abs() <= a * DT + 1e-9, "acceleration beyond the limit");
            peak = peak.max(s.velocity);
            at(t, s.position, s.velocity);
            assert!(t < 2.0, "never arrived");
        }
        let ideal = d / v + v / a;
        assert!((peak - v).abs() < 1e-9, "cruise at the speed limit, peak {peak}");
        assert!((t - ideal).abs() < 0.02, "arrived after {t} s, trapezoid {ideal} s");
        assert!(s.position <= d + 1e-3, "no overshoot: {}", s.position);
    }

    /// A short move with the limits out of reach is the first-order response
    /// x(k) = D·(1 − (1 − dt/τ)^k) of the discrete servo, close to D·(1 − e^(−t/τ)).
    #[test]
    fn small_step_is_the_first_order_response() {
        let (tau, d) = (0.005, 0.01);
        let mut s = ServoAxis::new(tau, 1e9, 1e12);
        s.target = d;
        for k in 1..=60 {
            s.step(DT);
            let discrete = d * (1.0 - (1.0 - DT / tau).powi(k));
            assert!((s.position - discrete).abs() < 1e-12 * d.max(1.0), "k = {k}");
            let t = k as f64 * DT;
            let continuous = d * (1.0 - (-t / tau).exp());
            assert!((s.position - continuous).abs() < 0.06 * d, "k = {k}");
        }
        // 63 % after one time constant.
        let mut s = ServoAxis::new(tau, 1e9, 1e12);
        s.target = 1.0;
        for _ in 0..((tau / DT) as usize) {
            s.step(DT);
        }
        assert!((s.position - (1.0 - (-1.0f64).exp())).abs() < 0.03, "{}", s.position);
    }

    /// The robot takes a target only at its command rate: a command given between two
    /// command instants waits for the next.
    #[test]
    fn targets_are_taken_at_the_command_rate() {
        let config = cb_series();
        let mut robot = Robot::new(&config, DT);
        let per = config.cycles_per_command(DT);
        assert_eq!(per, 16);
        robot.step(&[0.0; 5]);
        for _ in 1..per {
            robot.step(&[1.0, 0.0, 0.0, 0.0, 0.0]);
            assert_eq!(robot.position()[0], 0.0, "moved before the next command instant");
        }
        robot.step(&[1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(robot.position()[0] > 0.0);
        assert_eq!(robot.axis(0).target, 1.0);
    }

    /// A robot moving at v into a spring k_env, stopped by a new target at the contact that
    /// takes effect t_d later, penetrates v·t_d + v²/(2·a_max): the peak force is k_env times
    /// that. The admittance can ask for a stop at once; the arm cannot brake faster.
    #[test]
    fn peak_force_of_an_approach_into_a_spring() {
        // The fast arm of the fast-arm overlay: a UR10-class arm at 250 mm/s and 1.2 m/s².
        let config =
            RobotConfig { max_speed_mm_s: 250.0, max_acceleration_mm_s2: 1200.0, ..cb_series() };
        let k_env = 20.0;
        for v in [25.0, 50.0, 100.0, 200.0] {
            let mut robot = Robot::new(&config, DT);
            // Cruise at v (a ramp command ahead of the robot by its tracking lag).
            let wall = 50.0;
            let mut command = [0.0; 5];
            let mut t = 0.0;
            let mut contact_at = None;
            let mut peak: f64 = 0.0;
            let mut cycle = 0usize;
            loop {
                let x = robot.position()[2];
                if contact_at.is_none() && x >= wall {
                    contact_at = Some(cycle);
                }
                if contact_at.is_none() {
                    // Before contact: a target moving at v, as an admittance in free space.
                    t += DT;
                    command[2] = v * t + v * config.servo_time_constant_s;
                } else {
                    // The admittance reacts at once: the target is the wall.
                    command[2] = wall;
                }
                peak = peak.max(k_env * (x - wall).max(0.0));
                robot.step(&command);
                cycle += 1;
                if contact_at.is_some() && robot.velocity()[2] <= 0.0 {
                    break;
                }
                assert!(cycle < 100_000);
            }
            // The contact cycle decides the latch delay t_d: up to one command period.
            let per = config.cycles_per_command(DT);
            let c = contact_at.unwrap();
            let delay = ((per - c % per) % per) as f64 * DT;
            let a = config.max_acceleration_mm_s2;
            let closed = k_env * (v * delay + v * v / (2.0 * a));
            assert!(
                (peak - closed).abs() < 0.05 * closed + k_env * v * DT * 2.0,
                "v = {v}: peak {peak} N, closed form {closed} N"
            );
        }
    }

    /// The closed-form profile is the discrete servo's motion without its lag: from rest,
    /// and from a motion under way (towards the target, too fast to stop short, or away from
    /// it), both end at rest on the target, and on the way they stay within the lag's reach
    /// (v_max times the latch period and τ) of each other.
    #[test]
    fn the_profile_is_the_servos_motion_without_its_lag() {
        for (v, a) in [(1.0, 1.0), (5.0, 5.0), (20.0, 20.0), (250.0, 1200.0)] {
            let config =
                RobotConfig { max_speed_mm_s: v, max_acceleration_mm_s2: a, ..cb_series() };
            let lag = v * (config.command_period_s + config.servo_time_constant_s);
            for (start, speed, target) in
                [(0.0, 0.0, 7.5), (0.0, 0.0, 0.3), (0.0, 0.8 * v, 0.05), (2.0, -0.5 * v, 4.0)]
            {
                let profile = Profile::new(start, speed, target, v, a);
                let mut axis = ServoAxis::new(config.servo_time_constant_s, v, a);
                (axis.position, axis.velocity, axis.target) = (start, speed, target);
                let mut robot = Robot::new(&config, DT);
                robot.axes[0] = axis;
                let mut worst: f64 = 0.0;
                let cycles = ((profile.duration() + 1.0) / DT) as usize;
                for k in 1..=cycles {
                    robot.step(&[target, 0.0, 0.0, 0.0, 0.0]);
                    let t = k as f64 * DT;
                    worst = worst.max((robot.position()[0] - profile.position(t)).abs());
                    assert!(profile.velocity(t).abs() <= v + 1e-12);
                }
                assert!(
                    worst <= lag + 1e-9,
                    "v = {v}, {start}→{target}: {worst} mm apart, lag {lag}"
                );
                assert!(
                    (robot.position()[0] - target).abs() < 1e-6,
                    "servo at {}",
                    robot.position()[0]
                );
                assert_eq!(profile.position(profile.duration() + 1.0), target);
                assert_eq!(profile.velocity(profile.duration()), 0.0);
            }
        }
        // A long move from rest takes the trapezoid's D/v_max + v_max/a_max.
        let p = Profile::new(0.0, 0.0, 5.0, 1.0, 1.0);
        assert!((p.duration() - 6.0).abs() < 1e-12, "{}", p.duration());
        assert!((p.position(3.0) - 2.5).abs() < 1e-12);
        // One that must turn back says when.
        let back = Profile::new(0.0, 1.0, 0.1, 1.0, 1.0);
        assert_eq!(back.reversals().collect::<Vec<_>>(), [1.0]);
    }

    #[test]
    fn bad_configs_name_the_field() {
        let period = crate::sim::admittance::AdmittanceParams::default().period_s;
        let mut c = RobotConfig { command_period_s: period / 5.0, ..RobotConfig::default() };
        let e = c.validate("f.toml", period).unwrap_err().to_string();
        assert!(e.contains("robot.command_period_s") && e.contains("f.toml"), "{e}");
        c = RobotConfig { servo_time_constant_s: 0.8 * period, ..RobotConfig::default() };
        let e = c.validate("f.toml", period).unwrap_err().to_string();
        assert!(e.contains("robot.servo_time_constant_s") && e.contains("overshoots"), "{e}");
        c = RobotConfig { max_acceleration_mm_s2: f64::NAN, ..RobotConfig::default() };
        let e = c.validate("f.toml", period).unwrap_err().to_string();
        assert!(e.contains("robot.max_acceleration_mm_s2"), "{e}");
        RobotConfig::default().validate("f.toml", period).unwrap();
    }
}
