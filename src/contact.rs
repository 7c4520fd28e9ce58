//! Penalty contact between the peg and the hole (DESIGN §2).
//!
//! Contacts come from parry3d's persistent contact manifolds between the peg cylinder and each
//! convex part of the compound hole. Each contact point with penetration p > 0 pushes the peg back along the
//! contact normal with k_env·p, and Coulomb friction μ·|Fn| opposes the tangential motion of
//! that point of the peg since the previous control cycle. Forces and moments are summed at
//! the F/T sensor origin (the peg's top-face centre) and expressed in the hole frame.
//!
//! parry reports, even with zero prediction, points that are separated (`dist > 0`), and a
//! compound can report the same point twice (from the manifold of two staves that meet at a
//! polygon corner or from manifold persistence); both are filtered before forces are summed.
//! Points are taken on the peg (`local_p1`, in the peg's frame), because `local_p2` is in the
//! frame of whichever sub-shape of the compound produced the manifold.

use crate::geometry::{PegPose, Scene, to_vector3};
use crate::wrench::Wrench;
use parry3d_f64::math::Vector;
use parry3d_f64::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
use serde::{Deserialize, Serialize};

/// Contact material parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Penalty stiffness of the contact, N/mm (the combined stiffness of peg, hole, sensor
    /// and the robot's own structure along the contact normal).
    pub stiffness_n_per_mm: f64,
    /// Coulomb friction coefficient μ between peg and hole.
    pub friction: f64,
    /// Sliding speed below which friction is scaled down linearly, mm/s. A regularised
    /// Coulomb law: it avoids chattering of the friction direction at rest.
    pub friction_regularisation_mm_s: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig { stiffness_n_per_mm: 20.0, friction: 0.3, friction_regularisation_mm_s: 1.0 }
    }
}

impl ContactConfig {
    /// Check the ranges, naming the field.
    pub fn validate(&self, file: &str) -> crate::error::Result<()> {
        use crate::error::Error;
        if !(self.stiffness_n_per_mm.is_finite() && self.stiffness_n_per_mm > 0.0) {
            return Err(Error::config(
                file,
                "contact.stiffness_n_per_mm",
                format!("must be > 0 N/mm, got {}", self.stiffness_n_per_mm),
            ));
        }
        if !(0.0..=2.0).contains(&self.friction) {
            return Err(Error::config(
                file,
                "contact.friction",
                format!("must be in [0, 2], got {}", self.friction),
            ));
        }
        if !(self.friction_regularisation_mm_s.is_finite()
            && self.friction_regularisation_mm_s > 0.0)
        {
            return Err(Error::config(
                file,
                "contact.friction_regularisation_mm_s",
                format!("must be > 0 mm/s, got {}", self.friction_regularisation_mm_s),
            ));
        }
        Ok(())
    }
}

/// One active contact point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Location in the hole frame, mm.
    pub point: Vector,
    /// Unit normal in the hole frame, from the peg towards the hole part.
    pub normal: Vector,
    /// Penetration depth, mm (> 0).
    pub penetration_mm: f64,
    /// Index of the hole part touched (a wall stave, or the floor).
    pub part: usize,
    /// Share of the pair's contact stiffness carried by this point: 1 / (active points of
    /// its manifold). parry approximates a cap by a square, so a flat face pressed on the
    /// floor reports five points; without sharing, that face would be five times stiffer
    /// than a corner and the loop would leave its stability limit (k_env·T < B).
    pub weight: f64,
}

/// What one contact evaluation found.
#[derive(Debug, Clone, Default)]
pub struct ContactState {
    /// Contact wrench on the peg, hole frame, torque about the sensor origin.
    pub wrench: Wrench,
    /// The active (penetrating, de-duplicated) contact points.
    pub points: Vec<ContactPoint>,
}

impl ContactState {
    /// Number of distinct contact regions: points closer than `merge_mm` count once. One
    /// for one-point contact, two for the two-point contact of a tilted peg (paper Fig. 1).
    pub fn regions(&self, merge_mm: f64) -> usize {
        let mut reps: Vec<Vector> = Vec::new();
        for p in &self.points {
            if reps.iter().all(|r| (*r - p.point).length() > merge_mm) {
                reps.push(p.point);
            }
        }
        reps.len()
    }
}

/// The contact model with parry's persistent manifolds, one per part of the hole (reused
/// between control cycles so parry can exploit temporal coherence).
///
/// parry's own compound query culls parts by bounding box, but a 40 mm peg tilted in a 13 mm
/// hole has a box that overlaps every stave, so it would run a GJK query per stave per
/// cycle. A conservative bound does better: the part of the peg below the block's top face
/// lies inside a capsule around its axis, and a stave can only be touched where that capsule
/// reaches past the stave's inner face. Only those parts go to parry.
pub struct ContactModel {
    config: ContactConfig,
    manifolds: Vec<ContactManifold<(), ()>>,
}

/// Points closer than this are the same point reported twice, mm.
const DUPLICATE_MM: f64 = 1e-6;

/// Slack of the conservative culling bound, mm: far above parry's numerical tolerance, far
/// below any motion of one control cycle that could matter.
const CULL_MARGIN_MM: f64 = 0.05;

impl ContactModel {
    /// A contact model with no contact history.
    pub fn new(config: ContactConfig) -> Self {
        ContactModel { config, manifolds: Vec::new() }
    }

    /// The material parameters.
    pub fn config(&self) -> &ContactConfig {
        &self.config
    }

    /// Forget the manifold history (at the start of an episode).
    pub fn reset(&mut self) {
        self.manifolds.clear();
    }

    /// Whether part `part` of the hole can touch the peg whose axis runs from `tip` to
    /// `top` (hole frame), by the capsule bound.
    fn may_touch(scene: &Scene, part: usize, tip: Vector, top: Vector) -> bool {
        let radius = scene.config.peg_diameter_mm / 2.0;
        if part == scene.floor_part {
            return tip.z.min(top.z) - radius <= -scene.config.hole_depth_mm + CULL_MARGIN_MM;
        }
        // Only the peg below the top face can reach a wall stave.
        let top_z = CULL_MARGIN_MM + radius;
        let (lo, hi) = if tip.z <= top.z { (tip, top) } else { (top, tip) };
        if lo.z > top_z {
            return false;
        }
        let hi = if hi.z > top_z { lo + (hi - lo) * ((top_z - lo.z) / (hi.z - lo.z)) } else { hi };
        let (pose, _) = &scene.hole.shapes()[part];
        let inward = pose.rotation * Vector::X;
        let reach = (lo.dot(inward)).max(hi.dot(inward)) + radius;
        reach >= scene.config.hole_diameter_mm / 2.0 - CULL_MARGIN_MM
    }

    /// Contact points at `pose`, without forces.
    pub fn points(&mut self, scene: &Scene, pose: &PegPose) -> Vec<ContactPoint> {
        let parts = scene.hole.shapes();
        if self.manifolds.len() != parts.len() {
            self.manifolds = (0..parts.len()).map(|_| ContactManifold::new()).collect();
        }
        let peg_pose = scene.peg_shape_pose(pose);
        let top = pose.sensor_origin(scene.config.peg_length_mm);
        let mut out: Vec<ContactPoint> = Vec::new();
        for (part, (part_pose, shape)) in parts.iter().enumerate() {
            let manifold = &mut self.manifolds[part];
            if !Self::may_touch(scene, part, pose.tip, top) {
                manifold.clear();
                continue;
            }
            let pos12 = peg_pose.inv_mul(part_pose);
            // Zero prediction: only touching or penetrating pairs matter to a penalty model.
            let supported = DefaultQueryDispatcher.contact_manifold_convex_convex(
                &pos12,
                &scene.peg,
                shape.as_ref(),
                None,
                None,
                0.0,
                manifold,
            );
            debug_assert!(supported.is_ok(), "parry supports cylinder against cuboid");
            let normal = (peg_pose.rotation * manifold.local_n1).normalize_or_zero();
            if normal == Vector::ZERO {
                continue;
            }
            let first = out.len();
            for c in &manifold.points {
                if c.dist >= 0.0 {
                    continue;
                }
                let on_peg = peg_pose * c.local_p1;
                // The deepest point of the pair: halfway between the two surfaces.
                let point = on_peg + normal * (-c.dist * 0.5);
                if out.iter().any(|p| (p.point - point).length() < DUPLICATE_MM) {
                    continue;
                }
                out.push(ContactPoint {
                    point,
                    normal,
                    penetration_mm: -c.dist,
                    part,
                    weight: 1.0,
                });
            }
            let active = out.len() - first;
            for p in &mut out[first..] {
                p.weight = 1.0 / active as f64;
            }
        }
        out
    }

    /// The contact wrench on the peg at `pose`, given the pose one control cycle of `dt_s`
    /// seconds earlier (for the sliding velocity that friction opposes).
    pub fn evaluate(
        &mut self,
        scene: &Scene,
        pose: &PegPose,
        previous: &PegPose,
        dt_s: f64,
    ) -> ContactState {
        let points = self.points(scene, pose);
        let length = scene.config.peg_length_mm;
        let sensor = pose.sensor_origin(length);
        let body_now = pose.body_pose(length);
        let body_before = previous.body_pose(length);
        let k = self.config.stiffness_n_per_mm;
        let mu = self.config.friction;
        let v_reg = self.config.friction_regularisation_mm_s;
        let mut force = Vector::ZERO;
        let mut torque = Vector::ZERO;
        for p in &points {
            let fn_mag = k * p.penetration_mm * p.weight;
            let mut f = -p.normal * fn_mag;
            // Velocity of the material point of the peg now at the contact.
            let local = body_now.inverse_transform_point(p.point);
            let v = (p.point - body_before * local) / dt_s;
            let v_t = v - p.normal * v.dot(p.normal);
            let speed = v_t.length();
            if speed > 0.0 {
                f -= v_t * (mu * fn_mag / (speed * speed + v_reg * v_reg).sqrt());
            }
            force += f;
            torque += (p.point - sensor).cross(f);
        }
        ContactState {
            wrench: Wrench { force: to_vector3(force), torque: to_vector3(torque) * 1e-3 },
            points,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::GeometryConfig;

    #[test]
    fn free_space_has_no_wrench() {
        let scene = Scene::new(&GeometryConfig::default());
        let mut model = ContactModel::new(ContactConfig::default());
        for z in [5.0, 0.0, -10.0, -30.0] {
            let pose = PegPose::upright(Vector::new(0.3, -0.2, z));
            let s = model.evaluate(&scene, &pose, &pose, 1e-3);
            assert!(s.points.is_empty(), "depth {z}: {:?}", s.points);
            assert_eq!(s.wrench, Wrench::zero());
        }
    }

    #[test]
    fn floor_pushes_up_and_wall_pushes_back() {
        let scene = Scene::new(&GeometryConfig::default());
        let mut model = ContactModel::new(ContactConfig::default());
        let pose = PegPose::upright(Vector::new(0.0, 0.0, -35.1));
        let s = model.evaluate(&scene, &pose, &pose, 1e-3);
        assert!(s.wrench.force.z > 0.0, "{:?}", s.wrench);
        assert!(s.wrench.force.x.abs() < 1e-9 * s.wrench.force.z.abs().max(1.0));
        model.reset();
        // Peg pressed 0.1 mm into the +X wall.
        let pose = PegPose::upright(Vector::new(1.6, 0.0, -10.0));
        let s = model.evaluate(&scene, &pose, &pose, 1e-3);
        assert!(s.wrench.force.x < 0.0, "{:?}", s.wrench);
        assert!(!s.points.is_empty());
    }
}
