//! The gravity-compensation calibration behind `pegrl calibrate` (paper Fig. 11).
//!
//! The robot holds the peg in free space at a series of random orientations, the sensor's
//! readings identify payload mass, centre of mass and bias
//! ([`GravityCompensation::identify`]), and a separate series of free-space readings
//! shows what is left after compensation: ideally noise only.

use crate::error::{Error, Result};
use crate::seeding::{self, Stream};
use crate::sim::sensor::{FtSensor, GravityCompensation, SensorConfig};
use crate::sim::wrench::Wrench;
use nalgebra::{Rotation3, Unit, Vector3};
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// How the calibration samples its free-space poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Number of random free-space orientations used for the identification.
    pub poses: usize,
    /// Largest tilt of the peg axis from the vertical, degrees.
    pub max_tilt_deg: f64,
    /// Number of further free-space readings (at new random orientations) on which the
    /// compensation is checked.
    pub validation_samples: usize,
}

impl Default for CalibrationConfig {
    /// 40 poses tilted up to 30°, checked on 500 readings: a minute of robot motion.
    fn default() -> Self {
        CalibrationConfig { poses: 40, max_tilt_deg: 30.0, validation_samples: 500 }
    }
}

/// Most identification poses accepted.
const MAX_POSES: usize = 100_000;
/// Most validation readings accepted.
const MAX_VALIDATION: usize = 1_000_000;
/// Accepted tilt range, degrees: too little tilt leaves the payload unidentifiable.
const TILT_RANGE_DEG: (f64, f64) = (1.0, 180.0);

impl CalibrationConfig {
    /// Check every field, naming them as `calibration.<field>`.
    pub fn validate(&self, file: &str) -> Result<()> {
        self.validate_section(file, "calibration")
    }

    /// Check every field, naming them as `<section>.<field>`.
    pub(crate) fn validate_section(&self, file: &str, section: &str) -> Result<()> {
        let min = GravityCompensation::MIN_POSES;
        if !(min..=MAX_POSES).contains(&self.poses) {
            return Err(Error::config(
                file,
                format!("{section}.poses"),
                format!("must be in [{min}, {MAX_POSES}], got {}", self.poses),
            ));
        }
        let (lo, hi) = TILT_RANGE_DEG;
        if !(self.max_tilt_deg.is_finite() && self.max_tilt_deg >= lo && self.max_tilt_deg <= hi) {
            return Err(Error::config(
                file,
                format!("{section}.max_tilt_deg"),
                format!("must be in [{lo}, {hi}], got {}", self.max_tilt_deg),
            ));
        }
        if !(1..=MAX_VALIDATION).contains(&self.validation_samples) {
            return Err(Error::config(
                file,
                format!("{section}.validation_samples"),
                format!("must be in [1, {MAX_VALIDATION}], got {}", self.validation_samples),
            ));
        }
        Ok(())
    }
}

/// A random free-space orientation: any spin about the peg axis, then a tilt drawn
/// uniformly from [0, `max_tilt_rad`] about a horizontal axis of uniform direction.
/// Draws exactly three numbers from `rng`.
pub fn random_free_space_pose(rng: &mut seeding::Rng, max_tilt_rad: f64) -> Rotation3<f64> {
    let tilt = rng.random_range(0.0..=max_tilt_rad);
    let heading = rng.random_range(0.0..std::f64::consts::TAU);
    let spin = rng.random_range(0.0..std::f64::consts::TAU);
    let axis = Unit::new_unchecked(Vector3::new(heading.cos(), heading.sin(), 0.0));
    Rotation3::from_axis_angle(&axis, tilt) * Rotation3::from_axis_angle(&Vector3::z_axis(), spin)
}

/// What a calibration found and how well it compensates.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationReport {
    /// Number of identification poses.
    pub poses: usize,
    /// Largest tilt of the poses, degrees.
    pub max_tilt_deg: f64,
    /// The identified payload and bias.
    pub identified: GravityCompensation,
    /// The simulated sensor's true payload and bias, for comparison.
    pub truth: GravityCompensation,
    /// Raw validation readings `[Fx, Fy, Fz, Mx, My, Mz]` (N, N·m, sensor frame).
    pub raw: Vec<[f64; 6]>,
    /// The same readings after compensation.
    pub compensated: Vec<[f64; 6]>,
    /// Mean of |F| over the compensated validation readings, N.
    pub mean_abs_force_residual_n: f64,
    /// Largest |F| among the compensated validation readings, N.
    pub max_abs_force_residual_n: f64,
    /// Mean compensated force vector, N: the systematic part of the residual (the paper's
    /// Fig. 11 shows ≈ −0.001 N).
    pub mean_force_residual_n: [f64; 3],
    /// Mean of |τ| over the compensated validation readings, N·m.
    pub mean_abs_torque_residual_nm: f64,
    /// Mean of |F| over the raw validation readings, N.
    pub mean_abs_raw_force_n: f64,
}

/// Calibrate the sensor of `sensor` as configured by `cfg`, reproducibly from `seed`.
///
/// Identification poses come from `Stream::Calibration` item 0 and their noise from
/// `Stream::SensorNoise` item 0; the validation series uses item 1 of both, so changing
/// the number of identification poses leaves the validation poses unchanged.
pub fn run_calibration(
    sensor: &SensorConfig,
    cfg: &CalibrationConfig,
    seed: u64,
) -> Result<CalibrationReport> {
    sensor.validate("<calibration>")?;
    cfg.validate("<calibration>")?;
    let ft = FtSensor::new(sensor.clone());
    let max_tilt = cfg.max_tilt_deg.to_radians();
    let free = Wrench::zero();

    let mut pose_rng = seeding::rng(seed, Stream::Calibration, 0);
    let mut noise_rng = seeding::rng(seed, Stream::SensorNoise, 0);
    let samples: Vec<(Rotation3<f64>, Wrench)> = (0..cfg.poses)
        .map(|_| {
            let r = random_free_space_pose(&mut pose_rng, max_tilt);
            (r, ft.read(&free, &r, &mut noise_rng))
        })
        .collect();
    let identified = GravityCompensation::identify(&samples, sensor.gravity_m_s2)?;

    let mut pose_rng = seeding::rng(seed, Stream::Calibration, 1);
    let mut noise_rng = seeding::rng(seed, Stream::SensorNoise, 1);
    let mut raw = Vec::with_capacity(cfg.validation_samples);
    let mut compensated = Vec::with_capacity(cfg.validation_samples);
    for _ in 0..cfg.validation_samples {
        let r = random_free_space_pose(&mut pose_rng, max_tilt);
        let reading = ft.read(&free, &r, &mut noise_rng);
        raw.push(reading.to_array());
        compensated.push(identified.compensate(&reading, &r).to_array());
    }

    let n = compensated.len() as f64;
    let force_norm = |w: &[f64; 6]| Vector3::new(w[0], w[1], w[2]).norm();
    let torque_norm = |w: &[f64; 6]| Vector3::new(w[3], w[4], w[5]).norm();
    let mean_force =
        compensated.iter().fold(Vector3::zeros(), |acc, w| acc + Vector3::new(w[0], w[1], w[2]))
            / n;
    Ok(CalibrationReport {
        poses: cfg.poses,
        max_tilt_deg: cfg.max_tilt_deg,
        truth: ft.true_compensation().clone(),
        identified,
        mean_abs_force_residual_n: compensated.iter().map(force_norm).sum::<f64>() / n,
        max_abs_force_residual_n: compensated.iter().map(force_norm).fold(0.0, f64::max),
        mean_force_residual_n: [mean_force.x, mean_force.y, mean_force.z],
        mean_abs_torque_residual_nm: compensated.iter().map(torque_norm).sum::<f64>() / n,
        mean_abs_raw_force_n: raw.iter().map(force_norm).sum::<f64>() / n,
        raw,
        compensated,
    })
}

impl CalibrationReport {
    /// A human-readable account: identified values against the truth, and the residuals.
    pub fn summary(&self) -> String {
        let (id, tr) = (&self.identified, &self.truth);
        let v = |x: &Vector3<f64>, prec: usize| {
            format!("({:.p$}, {:.p$}, {:.p$})", x.x, x.y, x.z, p = prec)
        };
        let m = &self.mean_force_residual_n;
        [
            format!(
                "gravity compensation from {} free-space poses (tilt up to {}°), checked on {} \
                 further readings",
                self.poses,
                self.max_tilt_deg,
                self.raw.len()
            ),
            format!(
                "payload mass:    identified {:.5} kg, true {:.5} kg (error {:+.2} g)",
                id.mass_kg,
                tr.mass_kg,
                (id.mass_kg - tr.mass_kg) * 1e3
            ),
            format!(
                "centre of mass:  identified {} mm, true {} mm (error {:.3} mm)",
                v(&id.com_mm, 3),
                v(&tr.com_mm, 3),
                (id.com_mm - tr.com_mm).norm()
            ),
            format!(
                "force bias:      identified {} N, true {} N (error {:.4} N)",
                v(&id.bias.force, 4),
                v(&tr.bias.force, 4),
                (id.bias.force - tr.bias.force).norm()
            ),
            format!(
                "torque bias:     identified {} N·m, true {} N·m (error {:.5} N·m)",
                v(&id.bias.torque, 5),
                v(&tr.bias.torque, 5),
                (id.bias.torque - tr.bias.torque).norm()
            ),
            format!("raw free-space force:         mean |F| {:.4} N", self.mean_abs_raw_force_n),
            format!(
                "compensated free-space force: mean |F| {:.4} N, max |F| {:.4} N, mean F \
                 ({:+.4}, {:+.4}, {:+.4}) N",
                self.mean_abs_force_residual_n, self.max_abs_force_residual_n, m[0], m[1], m[2]
            ),
            format!(
                "compensated free-space torque: mean |M| {:.5} N·m",
                self.mean_abs_torque_residual_nm
            ),
        ]
        .join("\n")
            + "\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_calibration_recovers_the_payload() {
        let report =
            run_calibration(&SensorConfig::default(), &CalibrationConfig::default(), 1).unwrap();
        let (id, tr) = (&report.identified, &report.truth);
        assert!((id.mass_kg - tr.mass_kg).abs() < 1e-3);
        assert!((id.com_mm - tr.com_mm).norm() < 0.5);
        assert!((id.bias.force - tr.bias.force).norm() < 0.01);
        assert!((id.bias.torque - tr.bias.torque).norm() < 5e-4);
        assert!(report.mean_abs_raw_force_n > 1.0);
        assert!(report.mean_abs_force_residual_n < 0.01, "{}", report.summary());
        assert!(report.max_abs_force_residual_n < 0.05);
        assert_eq!(report.raw.len(), 500);
        assert_eq!(report.compensated.len(), 500);
        eprintln!("{}", report.summary());
    }

    #[test]
    fn validation_series_does_not_depend_on_the_pose_count() {
        let sensor =
            SensorConfig { noise_force_n: 0.0, noise_torque_nm: 0.0, ..Default::default() };
        let few = CalibrationConfig { poses: 8, ..Default::default() };
        let many = CalibrationConfig { poses: 30, ..Default::default() };
        let a = run_calibration(&sensor, &few, 3).unwrap();
        let b = run_calibration(&sensor, &many, 3).unwrap();
        assert_eq!(a.raw, b.raw);
        // Noise-free identification is exact, so compensation leaves (almost) nothing.
        assert!(a.max_abs_force_residual_n < 1e-9);
    }

    #[test]
    fn bad_configs_are_errors_not_panics() {
        let sensor = SensorConfig::default();
        for (cfg, field) in [
            (CalibrationConfig { poses: 2, ..Default::default() }, "calibration.poses"),
            (
                CalibrationConfig { max_tilt_deg: 0.0, ..Default::default() },
                "calibration.max_tilt_deg",
            ),
            (
                CalibrationConfig { max_tilt_deg: f64::NAN, ..Default::default() },
                "calibration.max_tilt_deg",
            ),
            (
                CalibrationConfig { validation_samples: 0, ..Default::default() },
                "calibration.validation_samples",
            ),
        ] {
            let msg = cfg.validate("c.toml").unwrap_err().to_string();
            assert!(msg.contains(field) && msg.contains("c.toml"), "{msg}");
            assert!(run_calibration(&sensor, &cfg, 1).is_err());
        }
        let bad_sensor = SensorConfig { gravity_m_s2: -9.81, ..Default::default() };
        assert!(run_calibration(&bad_sensor, &CalibrationConfig::default(), 1).is_err());
        assert!(CalibrationConfig::default().validate("c.toml").is_ok());
        let parsed: std::result::Result<CalibrationConfig, _> =
            toml::from_str("poses = 10\nmax_tilt_deg = 20.0\nvalidation_samples = 5\nseed = 1");
        assert!(parsed.is_err());
    }
}
