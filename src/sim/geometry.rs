//! The peg and the hole as parry3d shapes (paper §3.1, docs/model.md §1–2).
//!
//! The hole frame O-XYZ has its origin at the centre of the hole's top face, Z up; the hole
//! runs along −Z. The hole is cut into a block: a ring of box staves whose inner faces form
//! a regular polygon around the nominal circle (its inradius is the hole radius, so the wall
//! is nowhere closer than the nominal radius), plus a floor. Stave 0 is centred on +X, so a
//! tilt about the X or Y axis presses the peg onto the flat middle of a stave, where the
//! polygon and the circle coincide.
//!
//! The peg's body frame is the F/T sensor frame: origin at the centre of the peg's top face,
//! z along the peg axis towards the robot, so the peg occupies `-length ≤ z ≤ 0`. Its tip is
//! the centre of the bottom face.
//!
//! glam types (parry's math) stay inside the simulator; [`to_rotation3`] and
//! [`to_vector3`] are the one place they turn into nalgebra for the rest of the crate.

use crate::error::{Result, require, require_count, require_within};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::shape::{Compound, Cuboid, Cylinder, SharedShape};
use serde::{Deserialize, Serialize};

/// Peg and hole dimensions, mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryConfig {
    /// Peg diameter d, mm (paper: 10).
    pub peg_diameter_mm: f64,
    /// Peg length L, mm (paper: 40).
    pub peg_length_mm: f64,
    /// Hole diameter D, mm (paper: 13, a 3 mm clearance).
    pub hole_diameter_mm: f64,
    /// Depth of the blind hole, mm. The paper does not give it. 35 mm: a floor 5 mm past
    /// the 30 mm success depth (docs/model.md §1), so that the end of the insertion is where
    /// speed must go: a peg that passes 30 mm too fast meets the floor before the next
    /// adjustment step can stop it. (An earlier 40 mm was chosen by a learner's convergence
    /// count; docs/measurements.md keeps that history.)
    pub hole_depth_mm: f64,
    /// Number of box staves in the ring that forms the hole wall.
    pub wall_staves: usize,
    /// Radial thickness of the wall staves (the width of the block's top face around the
    /// hole), mm.
    pub wall_thickness_mm: f64,
}

impl Default for GeometryConfig {
    fn default() -> Self {
        GeometryConfig {
            peg_diameter_mm: 10.0,
            peg_length_mm: 40.0,
            hole_diameter_mm: 13.0,
            hole_depth_mm: 35.0,
            wall_staves: 24,
            wall_thickness_mm: 10.0,
        }
    }
}

/// The range of each dimension of [`GeometryConfig`], mm. Every one reaches parry's contact
/// queries, whose tolerances (and this simulator's: 0.1 mm contact resolution, 1 µm
/// manifolds) are absolute: they stay small against a part only where the part is of a
/// bench-top peg-in-hole cell's size. The ranges are that size: pegs a wrist F/T sensor
/// holds, from a 1 mm pin to a 100 mm shaft, at most 500 mm long, in blocks with walls of 1
/// to 100 mm; the paper's parts (10, 40, 13 mm) lie well inside. Outside them parry is not
/// asked at all (a 10²⁰⁰ mm hole made its EPA index out of bounds).
pub const DIMENSION_RANGES: [(&str, f64, f64); 5] = [
    ("peg_diameter_mm", 1.0, 100.0),
    ("peg_length_mm", 5.0, 500.0),
    ("hole_diameter_mm", 1.0, 200.0),
    ("hole_depth_mm", 1.0, 500.0),
    ("wall_thickness_mm", 1.0, 100.0),
];

impl GeometryConfig {
    /// Check every dimension, naming the field and the allowed range ([`DIMENSION_RANGES`]).
    pub fn validate(&self, file: &str) -> Result<()> {
        // In the order of DIMENSION_RANGES.
        let values = [
            self.peg_diameter_mm,
            self.peg_length_mm,
            self.hole_diameter_mm,
            self.hole_depth_mm,
            self.wall_thickness_mm,
        ];
        for ((field, lo, hi), v) in DIMENSION_RANGES.iter().zip(values) {
            require_within(file, &format!("geometry.{field}"), v, *lo, *hi)?;
        }
        require(
            file,
            "geometry.hole_diameter_mm",
            self.hole_diameter_mm > self.peg_diameter_mm,
            format!(
                "must be larger than geometry.peg_diameter_mm ({}), got {}",
                self.peg_diameter_mm, self.hole_diameter_mm
            ),
        )?;
        require_count(file, "geometry.wall_staves", self.wall_staves, 8, 256)?;
        Ok(())
    }

    /// Clearance D − d, mm.
    pub fn clearance_mm(&self) -> f64 {
        self.hole_diameter_mm - self.peg_diameter_mm
    }
}

/// The pose of the peg: where its tip is and how it is turned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PegPose {
    /// Tip (bottom-face centre) in the hole frame, mm.
    pub tip: Vector,
    /// Rotation from the peg body frame to the hole frame.
    pub rotation: Rot3,
}

impl PegPose {
    /// An upright peg with its tip at `tip`.
    pub fn upright(tip: Vector) -> Self {
        PegPose { tip, rotation: Rot3::IDENTITY }
    }

    /// Insertion depth h: how far the tip is below the hole's top face, mm.
    pub fn depth_mm(&self) -> f64 {
        -self.tip.z
    }

    /// The peg axis (body +z) in the hole frame.
    pub fn axis(&self) -> Vector {
        self.rotation * Vector::Z
    }

    /// Tilt of the peg axis as rotations about the hole frame's x and y axes, rad: the
    /// angles (θx, θy) of the DDPG state. They are exact for a tilt about one axis and the
    /// small-angle decomposition otherwise.
    pub fn tilt(&self) -> (f64, f64) {
        let a = self.axis();
        ((-a.y).atan2(a.z), a.x.atan2(a.z))
    }

    /// Angle between the peg axis and the hole axis, rad.
    pub fn tilt_angle(&self) -> f64 {
        self.axis().z.clamp(-1.0, 1.0).acos()
    }

    /// A point given in the peg body frame, in the hole frame.
    pub fn body_to_hole(&self, p_body: Vector, length_mm: f64) -> Vector {
        self.sensor_origin(length_mm) + self.rotation * p_body
    }

    /// The F/T sensor origin (top-face centre) in the hole frame.
    pub fn sensor_origin(&self, length_mm: f64) -> Vector {
        self.tip + self.rotation * Vector::new(0.0, 0.0, length_mm)
    }

    /// The body-frame pose in the hole frame, as parry wants it.
    pub fn body_pose(&self, length_mm: f64) -> Pose {
        Pose::from_parts(self.sensor_origin(length_mm), self.rotation)
    }

    /// This pose displaced by `dx` (mm, hole frame) at the tip and then rotated by the
    /// small rotation vector `rotation_rad` (hole-frame axes) about the tip: the motion the
    /// admittance commands about its compliance centre.
    pub fn displaced(&self, dx: Vector, rotation_rad: Vector) -> Self {
        PegPose {
            tip: self.tip + dx,
            rotation: Rot3::from_scaled_axis(rotation_rad) * self.rotation,
        }
    }
}

/// The scene: the peg and the holed block, ready for contact queries.
pub struct Scene {
    /// Dimensions.
    pub config: GeometryConfig,
    /// The peg, a parry cylinder (axis along its local y).
    pub peg: Cylinder,
    /// Pose of the parry cylinder in the peg body frame.
    pub peg_in_body: Pose,
    /// The block with its hole: wall staves then the floor.
    pub hole: Compound,
    /// Index of the floor in `hole`'s parts.
    pub floor_part: usize,
}

impl Scene {
    /// Build the shapes for `config` (which must have been validated).
    pub fn new(config: &GeometryConfig) -> Self {
        let r = config.hole_diameter_mm / 2.0;
        let w = config.wall_thickness_mm;
        let depth = config.hole_depth_mm;
        let n = config.wall_staves;
        let half_angle = std::f64::consts::PI / n as f64;
        // Wide enough that neighbouring staves meet at the outer face: no gap a corner of the
        // peg could slip into; the inner faces' overhang is buried in the neighbour.
        let half_width = (r + w) * half_angle.tan();
        let stave = SharedShape::new(Cuboid::new(Vector::new(w / 2.0, half_width, depth / 2.0)));
        let mut parts = Vec::with_capacity(n + 1);
        for k in 0..n {
            let phi = 2.0 * half_angle * k as f64;
            let centre =
                Vector::new((r + w / 2.0) * phi.cos(), (r + w / 2.0) * phi.sin(), -depth / 2.0);
            parts.push((Pose::from_parts(centre, Rot3::from_rotation_z(phi)), stave.clone()));
        }
        let floor_half = r + w;
        let floor_thickness = w;
        parts.push((
            Pose::from_translation(Vector::new(0.0, 0.0, -depth - floor_thickness / 2.0)),
            SharedShape::new(Cuboid::new(Vector::new(
                floor_half,
                floor_half,
                floor_thickness / 2.0,
            ))),
        ));
        let floor_part = n;
        let peg = Cylinder::new(config.peg_length_mm / 2.0, config.peg_diameter_mm / 2.0);
        let peg_in_body = Pose::from_parts(
            Vector::new(0.0, 0.0, -config.peg_length_mm / 2.0),
            Rot3::from_rotation_x(std::f64::consts::FRAC_PI_2),
        );
        Scene { config: config.clone(), peg, peg_in_body, hole: Compound::new(parts), floor_part }
    }

    /// Pose of the parry cylinder in the hole frame for the peg pose `pose`.
    pub(crate) fn peg_shape_pose(&self, pose: &PegPose) -> Pose {
        pose.body_pose(self.config.peg_length_mm) * self.peg_in_body
    }
}

/// A glam rotation as nalgebra's.
pub fn to_rotation3(q: &Rot3) -> Rotation3<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
        .to_rotation_matrix()
}

/// A glam vector as nalgebra's.
pub fn to_vector3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_spans_the_peg_body() {
        let scene = Scene::new(&GeometryConfig::default());
        let pose = PegPose::upright(Vector::new(1.0, 2.0, -3.0));
        let p = scene.peg_shape_pose(&pose);
        // The cylinder's local ±y ends are the peg's top and tip.
        let top = p * Vector::new(0.0, 20.0, 0.0);
        let tip = p * Vector::new(0.0, -20.0, 0.0);
        assert!((tip - pose.tip).length() < 1e-12);
        assert!((top - Vector::new(1.0, 2.0, 37.0)).length() < 1e-12);
    }

    #[test]
    fn tilt_about_x_reads_back() {
        let pose = PegPose { tip: Vector::ZERO, rotation: Rot3::from_rotation_x(0.1) };
        let (tx, ty) = pose.tilt();
        assert!((tx - 0.1).abs() < 1e-12 && ty.abs() < 1e-12);
        let pose = PegPose { tip: Vector::ZERO, rotation: Rot3::from_rotation_y(-0.2) };
        let (tx, ty) = pose.tilt();
        assert!(tx.abs() < 1e-12 && (ty + 0.2).abs() < 1e-12);
    }

    #[test]
    fn rejects_a_hole_not_larger_than_the_peg() {
        let cfg = GeometryConfig { hole_diameter_mm: 10.0, ..Default::default() };
        let e = cfg.validate("x.toml").unwrap_err().to_string();
        assert!(e.contains("geometry.hole_diameter_mm") && e.contains("x.toml"), "{e}");
    }
}
