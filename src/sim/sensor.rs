//! The wrist force/torque sensor and its gravity compensation (docs/model.md §2, paper Fig. 11).
//!
//! Frames: the sensor frame is the peg's body frame, origin at the centre of the peg's top
//! face, z along the peg axis towards the robot (so the peg itself lies along −z). A
//! `rotation` maps sensor-frame vectors to the hole frame (Z up, gravity along −Z).
//! Torques are about the sensor origin in both frames; rotating a wrench between the two
//! frames only changes its components.
//!
//! The sensor reads the wrench acting on everything mounted below it: the contact wrench,
//! the weight of the payload (peg and adapter), a constant bias and Gaussian noise. The
//! compensation identifies mass, centre of mass and bias from free-space readings at
//! several orientations and subtracts them, so that what is left is the contact.

use crate::error::{Error, Result, require_above, require_within};
use crate::sim::wrench::Wrench;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The payload, bias and noise of the F/T sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Mass of everything below the sensor (peg and adapter), kg.
    pub payload_mass_kg: f64,
    /// Centre of mass of the payload in the sensor frame, mm.
    #[serde(deserialize_with = "crate::error::arrays::xyz")]
    pub payload_com_mm: [f64; 3],
    /// Constant offset of the force channels, N.
    #[serde(deserialize_with = "crate::error::arrays::xyz")]
    pub bias_force_n: [f64; 3],
    /// Constant offset of the torque channels, N·m.
    #[serde(deserialize_with = "crate::error::arrays::xyz")]
    pub bias_torque_nm: [f64; 3],
    /// Force bias left in every compensated reading, N, sensor frame: a drift of the bias
    /// after the calibration (strain-gauge offsets drift with temperature), which the
    /// calibrated compensation therefore does not remove. 0 by default: the bias is what
    /// the calibration identified, up to its identification error. Absent from older files.
    #[serde(default, deserialize_with = "crate::error::arrays::xyz")]
    pub residual_bias_force_n: [f64; 3],
    /// Standard deviation of the noise on each force channel, N.
    pub noise_force_n: f64,
    /// Standard deviation of the noise on each torque channel, N·m.
    pub noise_torque_nm: f64,
    /// Gravitational acceleration, m/s².
    pub gravity_m_s2: f64,
}

impl Default for SensorConfig {
    /// A steel peg of 10 × 40 mm (≈ 25 g) on an aluminium adapter, 0.15 kg in all, its
    /// centre of mass mid-peg 20 mm below the sensor and slightly off-axis; biases of a
    /// few N and a few hundredths of N·m; noise of a 6-axis strain-gauge sensor.
    fn default() -> Self {
        SensorConfig {
            payload_mass_kg: 0.15,
            payload_com_mm: [0.3, -0.2, -20.0],
            bias_force_n: [1.2, -0.8, 2.5],
            bias_torque_nm: [0.03, -0.02, 0.01],
            residual_bias_force_n: [0.0; 3],
            noise_force_n: 0.004,
            noise_torque_nm: 0.0002,
            gravity_m_s2: 9.81,
        }
    }
}

impl SensorConfig {
    /// Check every field, naming them as `sensor.<field>`.
    pub fn validate(&self, file: &str) -> Result<()> {
        self.validate_section(file, "sensor")
    }

    /// Check every field, naming them as `<section>.<field>`.
    pub(crate) fn validate_section(&self, file: &str, section: &str) -> Result<()> {
        let f = |name: &str| format!("{section}.{name}");
        require_within(file, &f("payload_mass_kg"), self.payload_mass_kg, 0.0, 20.0)?;
        for i in 0..3 {
            let name = |n: &str| f(&format!("{n}[{i}]"));
            require_within(file, &name("payload_com_mm"), self.payload_com_mm[i], -500.0, 500.0)?;
            require_within(file, &name("bias_force_n"), self.bias_force_n[i], -1000.0, 1000.0)?;
            require_within(file, &name("bias_torque_nm"), self.bias_torque_nm[i], -100.0, 100.0)?;
            let residual = self.residual_bias_force_n[i];
            require_within(file, &name("residual_bias_force_n"), residual, -100.0, 100.0)?;
        }
        require_within(file, &f("noise_force_n"), self.noise_force_n, 0.0, 10.0)?;
        require_within(file, &f("noise_torque_nm"), self.noise_torque_nm, 0.0, 1.0)?;
        require_above(file, &f("gravity_m_s2"), self.gravity_m_s2, 0.0, 100.0)
    }
}

/// The gravity wrench of a payload of `mass_kg` with centre of mass `com_mm`, in the
/// sensor frame, about the sensor origin, for the orientation `rotation`.
fn payload_wrench(
    mass_kg: f64,
    com_mm: &Vector3<f64>,
    gravity: f64,
    rotation: &Rotation3<f64>,
) -> Wrench {
    let weight = rotation.inverse() * Vector3::new(0.0, 0.0, -mass_kg * gravity);
    Wrench { force: weight, torque: com_mm.cross(&weight) * 1e-3 }
}

/// A simulated F/T sensor.
#[derive(Debug, Clone)]
pub struct FtSensor {
    config: SensorConfig,
    truth: GravityCompensation,
}

impl FtSensor {
    /// A sensor with the payload, bias and noise of `config` (validated by the caller
    /// with [`SensorConfig::validate`]).
    pub fn new(config: SensorConfig) -> Self {
        let truth = GravityCompensation::from_config(&config);
        FtSensor { config, truth }
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// The exact payload and bias, i.e. the compensation a perfect calibration would find.
    pub(crate) fn true_compensation(&self) -> &GravityCompensation {
        &self.truth
    }

    /// The reading without noise: Rᵀ·contact + payload weight + bias, in the sensor frame.
    /// `contact_hole` is the contact wrench on the peg in the hole frame, torque about the
    /// sensor origin.
    pub fn read_noiseless(&self, contact_hole: &Wrench, rotation: &Rotation3<f64>) -> Wrench {
        to_sensor_frame(contact_hole, rotation)
            + self.truth.gravity_wrench(rotation)
            + self.truth.bias
    }

    /// One reading in the sensor frame: [`read_noiseless`](Self::read_noiseless) plus
    /// independent Gaussian noise on all six channels. Always draws six normals from
    /// `rng`, even when the noise is zero, so the stream stays aligned across configs.
    pub fn read<R: Rng + ?Sized>(
        &self,
        contact_hole: &Wrench,
        rotation: &Rotation3<f64>,
        rng: &mut R,
    ) -> Wrench {
        self.read_noiseless(contact_hole, rotation) + self.noise(rng)
    }

    /// The noise of one reading, sensor frame: six independent Gaussian channels, the force
    /// ones drawn first. [`read`](Self::read) adds exactly this to the noiseless reading, so
    /// a loop that computes the noiseless part another way draws the same stream.
    pub fn noise<R: Rng + ?Sized>(&self, rng: &mut R) -> Wrench {
        let mut normal = || -> f64 { StandardNormal.sample(rng) };
        let force = Vector3::new(normal(), normal(), normal()) * self.config.noise_force_n;
        let torque = Vector3::new(normal(), normal(), normal()) * self.config.noise_torque_nm;
        Wrench { force, torque }
    }
}

/// The payload and bias a calibration found, and their removal from readings.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityCompensation {
    /// Payload mass, kg.
    pub mass_kg: f64,
    /// Payload centre of mass in the sensor frame, mm.
    pub com_mm: Vector3<f64>,
    /// Sensor bias (force N, torque N·m), sensor frame.
    pub bias: Wrench,
    /// Gravitational acceleration the mass refers to, m/s².
    pub gravity_m_s2: f64,
}

impl GravityCompensation {
    /// Fewest free-space poses [`identify`](Self::identify) accepts. Three orientations are
    /// the algebraic minimum for the torque part; six give several equations per unknown
    /// so that noise averages out.
    pub const MIN_POSES: usize = 6;

    /// Smallest accepted ratio of the smallest to the largest singular value of either
    /// least-squares problem (both are scaled to be dimensionless). Below it the poses are
    /// too similar: noise would be amplified more than a thousandfold.
    pub const MIN_SINGULAR_RATIO: f64 = 1e-3;

    /// The exact payload and bias of `config`.
    pub fn from_config(config: &SensorConfig) -> Self {
        GravityCompensation {
            mass_kg: config.payload_mass_kg,
            com_mm: Vector3::from(config.payload_com_mm),
            bias: Wrench {
                force: Vector3::from(config.bias_force_n),
                torque: Vector3::from(config.bias_torque_nm),
            },
            gravity_m_s2: config.gravity_m_s2,
        }
    }

    /// Identify mass, centre of mass and bias by linear least squares from free-space
    /// `samples` (orientation, reading in the sensor frame).
    ///
    /// With u = Rᵀ(0, 0, −1) the downward unit vector in the sensor frame, a free-space
    /// reading is F = (m g)·u + b_F and τ = q × u + b_T with q = m g c·10⁻³ (N·m). Both are
    /// linear in the unknowns, `[u | I]·(m g, b_F) = F` and `[−[u]× | I]·(q, b_T) = τ`, and
    /// are solved by SVD. Errors when there are fewer than [`MIN_POSES`](Self::MIN_POSES)
    /// samples, when a sample is not finite, or when the orientations are too similar
    /// (see [`MIN_SINGULAR_RATIO`](Self::MIN_SINGULAR_RATIO)), e.g. all the same or
    /// differing only by a rotation about the vertical.
    pub fn identify(samples: &[(Rotation3<f64>, Wrench)], gravity: f64) -> Result<Self> {
        let n = samples.len();
        if n < Self::MIN_POSES {
            return Err(Error::Other(format!(
                "gravity compensation needs at least {} free-space poses, got {n}",
                Self::MIN_POSES
            )));
        }
        if !(gravity.is_finite() && gravity > 0.0) {
            return Err(Error::Other(format!(
                "gravity compensation needs a positive gravity, got {gravity} m/s²"
            )));
        }
        if let Some(i) = samples
            .iter()
            .position(|(r, w)| !w.is_finite() || r.matrix().iter().any(|v| !v.is_finite()))
        {
            return Err(Error::Other(format!(
                "gravity compensation: free-space sample {i} is not finite"
            )));
        }

        let mut force_a = DMatrix::zeros(3 * n, 4);
        let mut force_b = DVector::zeros(3 * n);
        let mut torque_a = DMatrix::zeros(3 * n, 6);
        let mut torque_b = DVector::zeros(3 * n);
        for (i, (rotation, reading)) in samples.iter().enumerate() {
            let u = rotation.inverse() * Vector3::new(0.0, 0.0, -1.0);
            let minus_cross_u = -u.cross_matrix();
            let eye = Matrix3::<f64>::identity();
            let rows = 3 * i;
            force_a.view_mut((rows, 0), (3, 1)).copy_from(&u);
            force_a.view_mut((rows, 1), (3, 3)).copy_from(&eye);
            force_b.rows_mut(rows, 3).copy_from(&reading.force);
            torque_a.view_mut((rows, 0), (3, 3)).copy_from(&minus_cross_u);
            torque_a.view_mut((rows, 3), (3, 3)).copy_from(&eye);
            torque_b.rows_mut(rows, 3).copy_from(&reading.torque);
        }
        let theta_f = solve_least_squares(force_a, &force_b, "force")?;
        let theta_t = solve_least_squares(torque_a, &torque_b, "torque")?;

        let weight = theta_f[0];
        let mass_kg = weight / gravity;
        let q = Vector3::new(theta_t[0], theta_t[1], theta_t[2]);
        // q = m g c·10⁻³; with (next to) no payload the centre of mass is undefined and its
        // torque negligible.
        let com_mm = if weight.abs() > 1e-9 { q * (1e3 / weight) } else { Vector3::zeros() };
        Ok(GravityCompensation {
            mass_kg,
            com_mm,
            bias: Wrench {
                force: Vector3::new(theta_f[1], theta_f[2], theta_f[3]),
                torque: Vector3::new(theta_t[3], theta_t[4], theta_t[5]),
            },
            gravity_m_s2: gravity,
        })
    }

    /// The payload's gravity wrench in the sensor frame for `rotation`, as this
    /// compensation models it (bias not included).
    pub fn gravity_wrench(&self, rotation: &Rotation3<f64>) -> Wrench {
        payload_wrench(self.mass_kg, &self.com_mm, self.gravity_m_s2, rotation)
    }

    /// The contact wrench in the sensor frame: `reading` minus payload weight and bias.
    pub fn compensate(&self, reading: &Wrench, rotation: &Rotation3<f64>) -> Wrench {
        *reading - self.gravity_wrench(rotation) - self.bias
    }
}

/// Solve `a·x = b` in the least-squares sense, refusing a rank-deficient `a`.
fn solve_least_squares(a: DMatrix<f64>, b: &DVector<f64>, what: &str) -> Result<DVector<f64>> {
    let svd = nalgebra::SVD::try_new(a, true, true, f64::EPSILON, 10_000).ok_or_else(|| {
        Error::Other(format!("gravity compensation: the {what} least squares did not converge"))
    })?;
    let s = &svd.singular_values;
    let (s_max, s_min) = (s.max(), s.min());
    if !s_min.is_finite() || s_min <= GravityCompensation::MIN_SINGULAR_RATIO * s_max {
        return Err(Error::Other(format!(
            "gravity compensation: the free-space poses are too similar to identify the \
             payload ({what} singular-value ratio {:.2e} < {:.0e}); tilt the sensor further \
             about more than one horizontal axis",
            s_min / s_max,
            GravityCompensation::MIN_SINGULAR_RATIO
        )));
    }
    svd.solve(b, 0.0).map_err(|e| Error::Other(format!("gravity compensation: {e}")))
}

/// A sensor-frame wrench expressed in the hole frame (torque still about the sensor
/// origin).
pub fn to_hole_frame(wrench_sensor: &Wrench, rotation: &Rotation3<f64>) -> Wrench {
    wrench_sensor.rotated(rotation)
}

/// A hole-frame wrench expressed in the sensor frame (torque still about the sensor
/// origin).
pub(crate) fn to_sensor_frame(wrench_hole: &Wrench, rotation: &Rotation3<f64>) -> Wrench {
    wrench_hole.rotated(&rotation.inverse())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::{self, Stream};
    use rand::RngExt;

    /// A random orientation: any spin about the peg axis, then a tilt of up to
    /// `max_tilt` rad about a random horizontal axis.
    fn random_rotation(rng: &mut seeding::Rng, max_tilt: f64) -> Rotation3<f64> {
        let tilt = rng.random_range(0.0..=max_tilt);
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let spin = rng.random_range(0.0..std::f64::consts::TAU);
        let axis = nalgebra::Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
        Rotation3::from_axis_angle(&axis, tilt)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), spin)
    }

    fn free_space_samples(
        sensor: &FtSensor,
        n: usize,
        max_tilt: f64,
        seed: u64,
    ) -> Vec<(Rotation3<f64>, Wrench)> {
        let mut poses = seeding::rng(seed, Stream::Calibration, 0);
        let mut noise = seeding::rng(seed, Stream::SensorNoise, 0);
        (0..n)
            .map(|_| {
                let r = random_rotation(&mut poses, max_tilt);
                (r, sensor.read(&Wrench::zero(), &r, &mut noise))
            })
            .collect()
    }

    #[test]
    fn reading_model_has_the_right_signs() {
        let cfg = SensorConfig { noise_force_n: 0.0, noise_torque_nm: 0.0, ..Default::default() };
        let sensor = FtSensor::new(cfg.clone());
        let w = cfg.payload_mass_kg * cfg.gravity_m_s2;
        let [cx, cy, _] = cfg.payload_com_mm;
        // Peg hanging straight down: weight along −z; c × (0, 0, −w) = (−c_y w, c_x w, 0).
        let upright = sensor.read_noiseless(&Wrench::zero(), &Rotation3::identity());
        let expect_f = Vector3::new(0.0, 0.0, -w) + Vector3::from(cfg.bias_force_n);
        let expect_t =
            Vector3::new(-cy * w, cx * w, 0.0) * 1e-3 + Vector3::from(cfg.bias_torque_nm);
        assert!((upright.force - expect_f).norm() < 1e-12);
        assert!((upright.torque - expect_t).norm() < 1e-12);
        // Upside down (half a turn about x), the weight points along +z of the sensor.
        let flipped = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let r = sensor.read_noiseless(&Wrench::zero(), &flipped);
        assert!((r.force.z - cfg.bias_force_n[2] - w).abs() < 1e-12);
        // A contact force along hole +X, seen with the sensor turned 90° about Z, lies along
        // sensor −y.
        let quarter = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let contact = Wrench { force: Vector3::new(2.0, 0.0, 0.0), torque: Vector3::zeros() };
        let r = sensor.read_noiseless(&contact, &quarter)
            - sensor.read_noiseless(&Wrench::zero(), &quarter);
        assert!((r.force - Vector3::new(0.0, -2.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn identification_recovers_payload_and_bias_from_noisy_poses() {
        let cfg = SensorConfig::default();
        let sensor = FtSensor::new(cfg.clone());
        let samples = free_space_samples(&sensor, 60, 45f64.to_radians(), 11);
        let id = GravityCompensation::identify(&samples, cfg.gravity_m_s2).unwrap();
        let truth = sensor.true_compensation();
        assert!((id.mass_kg - truth.mass_kg).abs() < 5e-4, "mass {}", id.mass_kg);
        assert!((id.com_mm - truth.com_mm).norm() < 0.3, "com {:?}", id.com_mm);
        assert!((id.bias.force - truth.bias.force).norm() < 5e-3, "{:?}", id.bias.force);
        assert!((id.bias.torque - truth.bias.torque).norm() < 2e-4, "{:?}", id.bias.torque);

        // Without noise the least squares is exact.
        let quiet = FtSensor::new(SensorConfig { noise_force_n: 0.0, noise_torque_nm: 0.0, ..cfg });
        let samples = free_space_samples(&quiet, 10, 30f64.to_radians(), 12);
        let id = GravityCompensation::identify(&samples, 9.81).unwrap();
        assert!((id.mass_kg - truth.mass_kg).abs() < 1e-12);
        assert!((id.com_mm - truth.com_mm).norm() < 1e-9);
        assert!((id.bias.force - truth.bias.force).norm() < 1e-12);
        assert!((id.bias.torque - truth.bias.torque).norm() < 1e-12);
    }

    #[test]
    fn compensated_free_space_force_is_below_ten_millinewton() {
        let sensor = FtSensor::new(SensorConfig::default());
        let id =
            GravityCompensation::identify(&free_space_samples(&sensor, 40, 0.5, 21), 9.81).unwrap();
        let validation = free_space_samples(&sensor, 500, 0.5, 22);
        let (mut raw, mut comp) = (0.0, 0.0);
        for (r, reading) in &validation {
            raw += reading.force_norm();
            comp += id.compensate(reading, r).force_norm();
        }
        let n = validation.len() as f64;
        assert!(raw / n > 1.0, "the uncompensated reading carries the weight: {}", raw / n);
        assert!(comp / n < 0.01, "compensated mean |F| = {} N", comp / n);
    }

    #[test]
    fn contact_wrench_passes_through_compensation() {
        let cfg = SensorConfig::default();
        let sensor = FtSensor::new(cfg.clone());
        let id =
            GravityCompensation::identify(&free_space_samples(&sensor, 40, 0.6, 31), 9.81).unwrap();
        let mut poses = seeding::rng(32, Stream::Calibration, 0);
        let mut noise = seeding::rng(32, Stream::SensorNoise, 0);
        for i in 0..50 {
            let r = random_rotation(&mut poses, 0.2);
            let contact = Wrench {
                force: Vector3::new(3.0, -2.0 + 0.1 * i as f64, 15.0),
                torque: Vector3::new(0.12, -0.05, 0.001 * i as f64),
            };
            let reading = sensor.read(&contact, &r, &mut noise);
            let seen = to_hole_frame(&id.compensate(&reading, &r), &r);
            assert!((seen.force - contact.force).norm() < 6.0 * cfg.noise_force_n);
            assert!((seen.torque - contact.torque).norm() < 6.0 * cfg.noise_torque_nm);
        }
    }

    #[test]
    fn too_few_or_degenerate_poses_are_errors() {
        let sensor = FtSensor::new(SensorConfig::default());
        let samples = free_space_samples(&sensor, 40, 0.5, 41);
        assert!(GravityCompensation::identify(&samples[..5], 9.81).is_err());
        assert!(GravityCompensation::identify(&[], 9.81).is_err());
        assert!(GravityCompensation::identify(&samples, 0.0).is_err());

        let mut noise = seeding::rng(42, Stream::SensorNoise, 0);
        let mut read = |r: Rotation3<f64>| (r, sensor.read(&Wrench::zero(), &r, &mut noise));
        // One pose repeated.
        let same: Vec<_> = (0..20).map(|_| read(Rotation3::identity())).collect();
        let msg = GravityCompensation::identify(&same, 9.81).unwrap_err().to_string();
        assert!(msg.contains("too similar"), "{msg}");
        // Spinning about the vertical only: gravity never moves in the sensor frame.
        let spins: Vec<_> = (0..20)
            .map(|i| read(Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3 * i as f64)))
            .collect();
        assert!(GravityCompensation::identify(&spins, 9.81).is_err());
        // Two orientations alternating: the force part is solvable, the centre of mass
        // along the difference of the two gravity directions is not.
        let tilted = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.5);
        let two: Vec<_> = (0..20)
            .map(|i| read(if i % 2 == 0 { Rotation3::identity() } else { tilted }))
            .collect();
        let msg = GravityCompensation::identify(&two, 9.81).unwrap_err().to_string();
        assert!(msg.contains("torque"), "{msg}");
        // Three tilts about one axis suffice.
        let three: Vec<_> = (0..18)
            .map(|i| read(Rotation3::from_axis_angle(&Vector3::x_axis(), 0.25 * (i % 3) as f64)))
            .collect();
        assert!(GravityCompensation::identify(&three, 9.81).is_ok());
        // A broken sample.
        let mut broken = samples.clone();
        broken[3].1.force.x = f64::NAN;
        assert!(GravityCompensation::identify(&broken, 9.81).is_err());
    }

    #[test]
    fn frame_changes_round_trip() {
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let w = Wrench::from_array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
        let back = to_sensor_frame(&to_hole_frame(&w, &r), &r);
        assert!((back.force - w.force).norm() < 1e-12 && (back.torque - w.torque).norm() < 1e-12);
        assert!((to_hole_frame(&w, &r).force - r * w.force).norm() < 1e-12);
    }

    #[test]
    fn sensor_config_validation() {
        assert!(SensorConfig::default().validate("s.toml").is_ok());
        let bad = SensorConfig { noise_force_n: -0.1, ..Default::default() };
        let msg = bad.validate("s.toml").unwrap_err().to_string();
        assert!(msg.contains("sensor.noise_force_n") && msg.contains("s.toml"), "{msg}");
        let bad = SensorConfig { payload_com_mm: [0.0, f64::NAN, 0.0], ..Default::default() };
        let msg = bad.validate("s.toml").unwrap_err().to_string();
        assert!(msg.contains("sensor.payload_com_mm[1]"), "{msg}");
        let bad = SensorConfig { gravity_m_s2: 0.0, ..Default::default() };
        assert!(bad.validate("s.toml").is_err());
        let text = toml::to_string(&SensorConfig::default()).unwrap();
        let back: SensorConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, SensorConfig::default());
        let extra: std::result::Result<SensorConfig, _> =
            toml::from_str(&format!("{text}\nfoo = 1"));
        assert!(extra.is_err());
    }
}
