//! Penalty contact between the peg and the hole (docs/model.md §2).
//!
//! Contacts come from parry3d's contact manifolds between the peg cylinder and each wall
//! stave of the compound hole; the floor is the plane of the block's top face. Each
//! contact point with penetration p > 0 pushes the peg back along the contact normal with
//! k_env·p. Friction opposes the tangential motion of that point of the peg: by default
//! ([`FrictionModel::Spring`]) a tangential spring per touched part, stretched by that
//! motion since the part was first touched and capped at μ·|Fn| (so a peg at rest keeps
//! the friction that holds it), or ([`FrictionModel::Regularised`]) Coulomb friction
//! regularised in the sliding speed since the previous evaluation. Forces and moments are
//! summed at the F/T sensor origin (the peg's top-face centre) and expressed in the hole
//! frame. The contact is a function of the pose (and the springs' stretch): nothing of an
//! earlier query but the cached normal, which only seeds GJK, is reused.
//!
//! parry reports, even with zero prediction, points that are separated (`dist > 0`), and a
//! compound can report the same point twice (from the manifold of two staves that meet at a
//! polygon corner or from manifold persistence); both are filtered before forces are summed.
//! Points are taken on the peg (`local_p1`, in the peg's frame), because `local_p2` is in the
//! frame of whichever sub-shape of the compound produced the manifold.

use crate::sim::geometry::{PegPose, Scene, to_vector3};
use crate::sim::wrench::Wrench;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::query::{
    ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher, TrackedContact,
};
use parry3d_f64::shape::{
    Cuboid, Cylinder, PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, SupportMap,
};
use serde::{Deserialize, Serialize};

/// Contact material parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Penalty stiffness of the contact, N/mm: the series stiffness of peg, hole, sensor
    /// and the robot's own structure along the contact normal, which the softest member
    /// sets. That is the arm: a UR-class arm's joints (harmonic drives, of the order of
    /// 10⁴–10⁵ N·m/rad) at lever arms of about a metre give some 10–100 N/mm each, and several
    /// act in series. The paper gives no number; 40 N/mm was identified within 2–40 N/mm on
    /// the paper's fixed controllers only (docs/model.md §6 (a)): 40 N at the failure force is
    /// 1 mm of deflection of that chain. The aluminium peg and block and the F/T sensor are
    /// orders stiffer.
    pub stiffness_n_per_mm: f64,
    /// Coulomb friction coefficient μ between peg and hole: 0.3, identified within 0.2–0.5
    /// with the contact stiffness (docs/model.md §6 (a); dry aluminium on steel is 0.3–0.6).
    pub friction: f64,
    /// How friction is modelled.
    pub friction_model: FrictionModel,
    /// Tangential stiffness of [`FrictionModel::Spring`] as a multiple of
    /// `stiffness_n_per_mm`. 1: the compliance the penalty stands for is the arm's, and a
    /// serial arm's compliance at the tool is of the same order in every direction, so the
    /// tool yields as readily along the wall as into it.
    pub tangential_stiffness_ratio: f64,
    /// Sliding speed below which [`FrictionModel::Regularised`] scales friction down
    /// linearly, mm/s (it avoids chattering of the friction direction at rest).
    pub friction_regularisation_mm_s: f64,
}

/// How the contact resists tangential motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// Stick and slip (Cundall & Strack, Géotechnique 29, 1979, the penalty friction of
    /// discrete-element codes): each touched part of the hole holds a tangential spring that
    /// the contact point's tangential motion stretches; its force is capped at μ·F_n, where
    /// the contact slips. A contact at rest keeps the friction it had (stiction), so a peg
    /// stopped against a wall holds its tangential load, as a real one does.
    Spring,
    /// Coulomb friction opposing the sliding velocity, scaled down linearly below
    /// `friction_regularisation_mm_s`: no friction at rest (no stiction). The fast-arm overlay's
    /// model, whose steps end in motion.
    Regularised,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            stiffness_n_per_mm: 40.0,
            friction: 0.3,
            friction_model: FrictionModel::Spring,
            tangential_stiffness_ratio: 1.0,
            friction_regularisation_mm_s: 1.0,
        }
    }
}

impl ContactConfig {
    /// Check the ranges, naming the field.
    pub fn validate(&self, file: &str) -> crate::error::Result<()> {
        use crate::error::{require_above, require_positive, require_within};
        require_positive(file, "contact.stiffness_n_per_mm", self.stiffness_n_per_mm)?;
        require_within(file, "contact.friction", self.friction, 0.0, 2.0)?;
        require_above(
            file,
            "contact.tangential_stiffness_ratio",
            self.tangential_stiffness_ratio,
            0.0,
            10.0,
        )?;
        let v = self.friction_regularisation_mm_s;
        require_positive(file, "contact.friction_regularisation_mm_s", v)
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
    /// Share of its region's contact stiffness carried by this point: a region (the points
    /// on one part, or on wall staves next to each other) presses with k_env times its
    /// deepest penetration, shared in proportion to the points' penetrations, so
    /// weight = δ_max / |Σ δ·n| over the region (`share_by_region`). A flat face pressed on the
    /// floor, which parry reports as five points, is then as stiff as a corner, and a rim
    /// pressed into the round wall as stiff wherever the staves' corners fall.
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
/// between evaluations, so their buffers are not allocated anew; their normal seeds GJK).
///
/// parry's own compound query culls parts by bounding box, but a 40 mm peg tilted in a 13 mm
/// hole has a box that overlaps every stave, so it would run a GJK query per stave per
/// cycle. A conservative bound does better: a stave can only be touched if the part of the
/// peg below the block's top face reaches its inner face, and `PegBound` computes that
/// reach exactly. Only the parts it cannot prove farther than 1 µm from the peg go to
/// parry: in two-point contact, the two staves touched. A culled part's manifold is
/// emptied, so it cannot keep stale points from an earlier cycle.
pub struct ContactModel {
    config: ContactConfig,
    manifolds: Vec<ContactManifold<(), ()>>,
    /// Per part of the hole: the outward unit direction of a wall stave (its pose's x
    /// axis in the hole frame), `None` for the floor. Computed with the manifolds.
    directions: Vec<Option<Vector>>,
    /// parry's EPA buffers, kept between queries so that a penetrating pair does not
    /// allocate them anew (EPA clears them before every use).
    epa: EPA,
    /// Per part of the hole: the stretch of its tangential friction spring (hole frame, mm)
    /// under [`FrictionModel::Spring`], `None` while the part is not touched.
    springs: Vec<Option<Vector>>,
}

/// A conservative bound on where the peg can be, for culling hole parts before parry sees
/// them (all in the hole frame, mm).
///
/// Why a culled part cannot produce a contact point, and the bound of the floor and of each
/// wall stave (a separating plane of the part's box grown by [`CULL_MARGIN_MM`]), are
/// derived in docs/model.md §2, "Culling the hole's parts": a change to these bounds must
/// keep that proof true.
struct PegBound {
    /// Centres of the tip face and the top face.
    ends: [Vector; 2],
    /// Unit axis, tip to top.
    axis: Vector,
    /// Peg radius r.
    radius: f64,
    /// The axis point at z = margin, if the peg reaches that high.
    mouth: Option<Vector>,
    /// The centres whose terms may count in [`Self::stave_reach`]: the face centres whose
    /// rim dips below z = margin, and the mouth point.
    coarse_centres: [Option<Vector>; 3],
    /// r / a_z: at least both the rim's r·√(1 − (a·u)²) and the cross-section's
    /// r·√(1 + (a·u)²/a_z²), since (a·u)² ≤ 1 − a_z² for a horizontal unit u.
    coarse_radius: f64,
    /// Least reach along a stave's direction that may touch it: R − margin.
    wall_reach: f64,
    /// Highest z of the peg's lowest point that may touch the floor: −depth + margin.
    floor_reach: f64,
    /// Lowest z of the cylinder.
    min_z: f64,
    /// Whether the cylinder can be culled at all (axis within 60° of vertical).
    cullable: bool,
    /// The distance within which a part counts as possibly touched, mm.
    margin: f64,
}

impl PegBound {
    fn new(scene: &Scene, pose: &PegPose) -> Self {
        Self::with_margin(scene, pose, CULL_MARGIN_MM)
    }

    /// The bound for proving every part farther than `margin` (mm) from the peg.
    fn with_margin(scene: &Scene, pose: &PegPose, margin: f64) -> Self {
        let g = &scene.config;
        let m = margin;
        let radius = g.peg_diameter_mm / 2.0;
        let tip = pose.tip;
        let top = pose.sensor_origin(g.peg_length_mm);
        let axis = pose.axis();
        let drop = radius * (axis.x * axis.x + axis.y * axis.y).sqrt();
        let cullable = axis.z >= 0.5;
        let max_z = tip.z.max(top.z) + drop;
        let mouth = (cullable && max_z >= m).then(|| tip + axis * ((m - tip.z) / axis.z));
        let low = |e: Vector| (e.z - drop <= m).then_some(e);
        PegBound {
            ends: [tip, top],
            axis,
            radius,
            mouth,
            coarse_centres: [low(tip), low(top), mouth],
            coarse_radius: radius / axis.z,
            wall_reach: g.hole_diameter_mm / 2.0 - m,
            floor_reach: -g.hole_depth_mm + m,
            min_z: tip.z.min(top.z) - drop,
            cullable,
            margin: m,
        }
    }

    /// Whether the floor may be within the margin of the peg.
    fn may_touch_floor(&self) -> bool {
        !self.cullable || self.min_z <= self.floor_reach
    }

    /// Whether the wall stave whose outward horizontal unit direction is `u` may be within
    /// the margin of the peg.
    fn may_touch_stave(&self, u: Vector) -> bool {
        if !self.cullable {
            return true;
        }
        if self.min_z > self.margin {
            return false;
        }
        // A coarser bound first, without square roots: most staves fail it already.
        let centres = self.coarse_centres.iter().flatten().map(|c| c.dot(u));
        if centres.fold(f64::NEG_INFINITY, f64::max) + self.coarse_radius < self.wall_reach {
            return false;
        }
        self.stave_reach(u) >= self.wall_reach
    }

    /// An upper bound on u·p over the points p of the peg with z ≤ the margin, for a
    /// horizontal unit `u`; −∞ if there are none. The axis must be within 60° of vertical.
    fn stave_reach(&self, u: Vector) -> f64 {
        let m = self.margin;
        if self.min_z > m {
            return f64::NEG_INFINITY;
        }
        let a = self.axis;
        let au = a.dot(u);
        // |w| with w = u − (a·u)a; ≥ a_z ≥ ½ for a horizontal u.
        let w_len = (1.0 - au * au).sqrt();
        let rim = self.radius * w_len;
        // z of w/|w|: u has no z component.
        let rim_dz = self.radius * (-au * a.z) / w_len;
        let mut reach = f64::NEG_INFINITY;
        for e in self.ends {
            if e.z + rim_dz <= m {
                reach = reach.max(e.dot(u) + rim);
            }
        }
        if let Some(q) = self.mouth {
            let ellipse = self.radius * (1.0 + au * au / (a.z * a.z)).sqrt();
            reach = reach.max(q.dot(u) + ellipse);
        }
        reach
    }
}

/// The distances [`ContactModel::clearance`] tries, mm: from the culling margin up to a tenth
/// of the peg's length, each four times the last.
pub const CLEARANCE_LADDER_MM: [f64; 8] = [1e-3, 4e-3, 0.016, 0.064, 0.256, 1.024, 2.048, 4.096];

/// Points closer than this are the same point reported twice, mm.
const DUPLICATE_MM: f64 = 1e-6;

/// Slack of the conservative culling bound, mm: hundreds of times parry's GJK tolerance at
/// this scale (see [`PegBound`]), and small enough that a stave 45 µm from the peg, the
/// neighbours of a stave in contact, is culled.
const CULL_MARGIN_MM: f64 = 1e-3;

impl ContactModel {
    /// A contact model with no contact history.
    pub fn new(config: ContactConfig) -> Self {
        ContactModel {
            config,
            manifolds: Vec::new(),
            directions: Vec::new(),
            epa: EPA::new(),
            springs: Vec::new(),
        }
    }

    /// The stretch of every part's friction spring, to put back with
    /// [`set_springs`](Self::set_springs) (to evaluate a pose and then undo it).
    pub fn springs(&self) -> Vec<Option<Vector>> {
        self.springs.clone()
    }

    /// Restore the friction springs saved by [`springs`](Self::springs).
    pub fn set_springs(&mut self, springs: Vec<Option<Vector>>) {
        self.springs = springs;
    }

    /// The material parameters.
    pub fn config(&self) -> &ContactConfig {
        &self.config
    }

    /// Forget the manifold history and the friction springs (at the start of an episode).
    pub fn reset(&mut self) {
        self.manifolds.clear();
        self.springs.clear();
    }

    /// A distance (mm) within which no part of the hole comes near the peg at `pose`: the
    /// largest of [`CLEARANCE_LADDER_MM`] that `PegBound` proves, 0 when it proves none. A
    /// peg that moves less than this (every one of its points) cannot have touched the hole.
    pub fn clearance(&self, scene: &Scene, pose: &PegPose) -> f64 {
        self.clearance_of_others(scene, pose, &[])
    }

    /// [`clearance`](Self::clearance) to the parts of the hole other than `touched` (part
    /// indices, as in [`ContactPoint::part`]): how far the peg may move before it can touch a
    /// part it does not touch now.
    pub fn clearance_of_others(&self, scene: &Scene, pose: &PegPose, touched: &[usize]) -> f64 {
        let parts = scene.hole.shapes();
        let free = |m: f64| {
            let bound = PegBound::with_margin(scene, pose, m);
            parts.iter().enumerate().all(|(part, (part_pose, _))| {
                if touched.contains(&part) {
                    true
                } else if part == scene.floor_part {
                    !bound.may_touch_floor()
                } else {
                    !bound.may_touch_stave(part_pose.rotation * Vector::X)
                }
            })
        };
        CLEARANCE_LADDER_MM.iter().rev().copied().find(|&m| free(m)).unwrap_or(0.0)
    }

    /// Contact points at `pose`, without forces.
    pub fn points(&mut self, scene: &Scene, pose: &PegPose) -> Vec<ContactPoint> {
        let parts = scene.hole.shapes();
        if self.manifolds.len() != parts.len() {
            self.manifolds = (0..parts.len()).map(|_| ContactManifold::new()).collect();
            self.directions = parts
                .iter()
                .enumerate()
                .map(|(part, (part_pose, _))| {
                    (part != scene.floor_part).then(|| part_pose.rotation * Vector::X)
                })
                .collect();
        }
        let peg_pose = scene.peg_shape_pose(pose);
        let bound = PegBound::new(scene, pose);
        let mut out: Vec<ContactPoint> = Vec::new();
        for (part, (part_pose, shape)) in parts.iter().enumerate() {
            let manifold = &mut self.manifolds[part];
            let may_touch = match self.directions[part] {
                None => bound.may_touch_floor(),
                Some(u) => bound.may_touch_stave(u),
            };
            if !may_touch {
                manifold.clear();
                continue;
            }
            let pos12 = peg_pose.inv_mul(part_pose);
            // Zero prediction: only touching or penetrating pairs matter to a penalty model.
            if part == scene.floor_part
                && let Some(cuboid) = shape.as_cuboid()
            {
                manifold_cylinder_floor(&pos12, &peg_pose, &scene.peg, cuboid, manifold);
            } else if let Some(cuboid) = shape.as_cuboid() {
                if !manifold_cylinder_stave_face(&pos12, &peg_pose, &scene.peg, cuboid, manifold) {
                    manifold_cylinder_cuboid(&pos12, &scene.peg, cuboid, manifold, &mut self.epa);
                }
            } else {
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
            }
            push_manifold_points(&mut out, manifold, &peg_pose, part);
        }
        share_by_region(&mut out, scene.floor_part);
        out
    }

    /// The contact wrench on the peg at `pose`, given its pose `previous` at the last
    /// evaluation, `dt_s` seconds earlier: friction opposes the motion of the peg's material
    /// points since then (as a velocity under [`FrictionModel::Regularised`], as a stretch of
    /// the friction springs under [`FrictionModel::Spring`], which this call updates).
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
        // How far the material point of the peg now at `p` has moved since `previous`.
        let moved = |p: Vector| p - body_before * body_now.inverse_transform_point(p);
        let k = self.config.stiffness_n_per_mm;
        let mut force = Vector::ZERO;
        let mut torque = Vector::ZERO;
        let mut apply = |f: Vector, at: Vector| {
            force += f;
            torque += (at - sensor).cross(f);
        };
        match self.config.friction_model {
            FrictionModel::Regularised => {
                let mu = self.config.friction;
                let v_reg = self.config.friction_regularisation_mm_s;
                for p in &points {
                    let fn_mag = k * p.penetration_mm * p.weight;
                    let mut f = -p.normal * fn_mag;
                    let v = moved(p.point) / dt_s;
                    let v_t = v - p.normal * v.dot(p.normal);
                    let speed = v_t.length();
                    if speed > 0.0 {
                        f -= v_t * (mu * fn_mag / (speed * speed + v_reg * v_reg).sqrt());
                    }
                    apply(f, p.point);
                }
            }
            FrictionModel::Spring => {
                let parts = scene.hole.shapes().len();
                let mut springs = vec![None; parts];
                let old = std::mem::take(&mut self.springs);
                // The points of one part are contiguous: they come from its manifold.
                for group in points.chunk_by(|a, b| a.part == b.part) {
                    let part = group[0].part;
                    // A part touched anew starts its spring unstretched: the motion before
                    // the touch, which an evaluation some cycles apart would count, is not
                    // friction.
                    let spring = match old.get(part).copied().flatten() {
                        Some(stretch) => self.friction_spring(group, stretch, &moved),
                        None => self.friction_spring(group, Vector::ZERO, &|_| Vector::ZERO),
                    };
                    for (p, f) in group.iter().zip(spring.forces) {
                        apply(f, p.point);
                    }
                    springs[part] = Some(spring.stretch);
                }
                self.springs = springs;
            }
        }
        ContactState {
            wrench: Wrench { force: to_vector3(force), torque: to_vector3(torque) * 1e-3 },
            points,
        }
    }

    /// The contact wrench on the peg at rest at `pose`, last evaluated at `previous`: no
    /// sliding velocity for [`FrictionModel::Regularised`] (so no friction), the springs
    /// stretched by the motion since `previous` for [`FrictionModel::Spring`].
    pub fn evaluate_at_rest(
        &mut self,
        scene: &Scene,
        pose: &PegPose,
        previous: &PegPose,
    ) -> ContactState {
        match self.config.friction_model {
            FrictionModel::Regularised => self.evaluate(scene, pose, pose, 1.0),
            FrictionModel::Spring => self.evaluate(scene, pose, previous, 1.0),
        }
    }

    /// The forces on the peg at the points of one touched part (all with the part's normal):
    /// each point's normal force and its share of the part's friction spring, whose stretch
    /// was `stretch` and whose contact has moved by `moved` since.
    ///
    /// The spring sits at the points' centroid weighted by normal force. Its old stretch is
    /// turned into the current tangent plane (length kept), the centroid's tangential motion
    /// added; beyond μ·F_n / k_t it is cut back to that length (the contact slips). Its force
    /// −k_t·stretch is shared among the points in proportion to their normal force.
    fn friction_spring(
        &self,
        group: &[ContactPoint],
        stretch: Vector,
        moved: &dyn Fn(Vector) -> Vector,
    ) -> FrictionSpring {
        let k = self.config.stiffness_n_per_mm;
        let k_t = k * self.config.tangential_stiffness_ratio;
        let normal = group[0].normal;
        let normals: Vec<f64> = group.iter().map(|p| k * p.penetration_mm * p.weight).collect();
        let total: f64 = normals.iter().sum();
        let centroid =
            group.iter().zip(&normals).fold(Vector::ZERO, |c, (p, f)| c + p.point * (f / total));
        let tangential = |v: Vector| v - normal * v.dot(normal);
        let turned = tangential(stretch);
        let turned = match turned.try_normalize() {
            Some(unit) => unit * stretch.length(),
            None => Vector::ZERO,
        };
        let mut stretch = turned + tangential(moved(centroid));
        let slip = self.config.friction * total / k_t;
        if stretch.length() > slip {
            stretch *= slip / stretch.length();
        }
        let friction = -stretch * k_t;
        let forces =
            normals.iter().map(|f| -normal * *f + friction * (f / total)).collect::<Vec<_>>();
        FrictionSpring { stretch, forces }
    }
}

/// A part's friction spring after one evaluation: its stretch and the force at each point.
struct FrictionSpring {
    stretch: Vector,
    forces: Vec<Vector>,
}

/// parry's `contact_manifold_pfm_pfm` (0.31), the function its default dispatcher runs for
/// a cylinder against a cuboid, step for step with zero prediction, no normal constraints
/// and no border radii: GJK from the cached normal, EPA for a penetrating pair, the support
/// features' contacts and the extra GJK/EPA point. Two differences, neither seen in the
/// manifold's points or normals: the shapes are called statically instead of through `dyn`
/// (the same support functions), and the EPA buffers are reused instead of allocated per
/// query. The impulse transfer (`match_contacts`) is left out: with `()` contact data it
/// copies nothing. So is parry's coherence update (`try_update_contacts_eps`), which keeps
/// the old points of a pair that moved less than 1 µm and 1° and only refreshes their
/// distances: with it the contact at a pose depends on how often, and from where, it was
/// asked before, so that evaluating the contact every cycle or every few cycles gave
/// different penetrations at the same pose. Without it the manifold is a function of the
/// pose (the cached normal only seeds GJK).
fn manifold_cylinder_cuboid(
    pos12: &Pose,
    cylinder: &Cylinder,
    cuboid: &Cuboid,
    manifold: &mut ContactManifold<(), ()>,
    epa: &mut EPA,
) {
    // contact_support_map_support_map_with_params, prediction 0.
    let dir = manifold
        .local_n1
        .try_normalize()
        .or_else(|| pos12.translation.try_normalize())
        .unwrap_or(Vector::X);
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CsoPoint::from_shapes(pos12, cylinder, cuboid, dir));
    let mut contact = gjk::closest_points(pos12, cylinder, cuboid, 0.0, true, &mut simplex);
    if contact == GJKResult::Intersection {
        contact = match epa.closest_points(pos12, cylinder, cuboid, &simplex) {
            Some((p1, p2, n)) => GJKResult::ClosestPoints(p1, p2, n),
            None => GJKResult::NoIntersection(Vector::X),
        };
    }
    manifold.clear();
    match contact {
        GJKResult::ClosestPoints(p1, p2_1, dir) => {
            manifold_of_closest_points(pos12, cylinder, cuboid, p1, p2_1, dir, manifold);
        }
        GJKResult::NoIntersection(dir) => manifold.local_n1 = dir,
        _ => manifold.local_n1 = Vector::ZERO,
    }
}

/// The manifold between the peg's cylinder and the floor: its top face taken as the plane
/// it is, the boundary of the block beneath the hole. GJK and EPA would find the same
/// normal (straight up) and deepest point while the peg is shallow in it, but EPA converges
/// slowly on the cylinder's round support map, and the floor takes the deepest penetrations
/// of the task (at the 2 N/mm it was written for, tens of newtons were millimetres), so it
/// dominated the cost of a settled step that presses on the floor. Past the floor cuboid's
/// thickness EPA would also start to push the peg out sideways, which a block does not do.
/// The deepest point is the cylinder's support point straight down; the manifold is then
/// built from the two support features exactly as for any other pair.
fn manifold_cylinder_floor(
    pos12: &Pose,
    peg_pose: &Pose,
    cylinder: &Cylinder,
    cuboid: &Cuboid,
    manifold: &mut ContactManifold<(), ()>,
) {
    manifold.clear();
    // The floor's top face, in the world: the cuboid's +z face.
    let floor_pose = *peg_pose * *pos12;
    let top_z = floor_pose.translation.z + cuboid.half_extents.z;
    let down_local = peg_pose.rotation.inverse() * -Vector::Z;
    let p1 = cylinder.local_support_point(down_local);
    let p1_world = peg_pose.transform_point(p1);
    if p1_world.z > top_z {
        manifold.local_n1 = down_local;
        return;
    }
    let p2_world = Vector::new(p1_world.x, p1_world.y, top_z);
    let p2_1 = peg_pose.inverse_transform_point(p2_world);
    manifold_of_closest_points(pos12, cylinder, cuboid, p1, p2_1, down_local, manifold);
}

/// The manifold between the peg's cylinder and a wall stave whose inner face it presses, with
/// that face taken as the plane it is, when that is what GJK and EPA would find: then the
/// `true` return, else `false` and `manifold` untouched (the caller runs GJK and EPA).
///
/// Let u be the stave's outward unit (its box's x axis), the inner face the plane u·p = R,
/// and q the cylinder's support point along u, δ = u·q − R. If δ ≤ 0 the plane separates the
/// peg from the box, which lies beyond it: no contact. Else δ is the penetration depth and u
/// the normal, exactly, whenever the ball of radius δ about q lies in the box: moving the peg
/// by δ along −u separates it from the half-space u·p ≥ R and so from the box inside it, and
/// any shorter move t leaves q + t, which is still beyond the plane (u·(q + t) > R) and
/// within δ of q, inside the box. Penetration depth is the shortest move that separates, so
/// it is δ. The contacts deep below the mouth and away from the stave's sides (the tip's rim
/// on the wall in one- and two-point contact) meet the condition; a contact at the mouth's
/// edge, or one pressed past the stave's overhang at a polygon corner, does not, and goes to
/// EPA. EPA converges slowly on the cylinder's round support map, so it was most of the cost
/// of a pressed step; the manifold is then built from the two support features as EPA's
/// would be. A test compares it with GJK and EPA over tilts, spins, depths and staves.
fn manifold_cylinder_stave_face(
    pos12: &Pose,
    peg_pose: &Pose,
    cylinder: &Cylinder,
    cuboid: &Cuboid,
    manifold: &mut ContactManifold<(), ()>,
) -> bool {
    let stave_pose = *peg_pose * *pos12;
    let u = stave_pose.rotation * Vector::X;
    let half = cuboid.half_extents;
    let dir_local = peg_pose.rotation.inverse() * u;
    let p1 = cylinder.local_support_point(dir_local);
    let q = peg_pose.transform_point(p1);
    // The support point in the stave's frame: the inner face is x = −half.x.
    let q_box = stave_pose.inverse_transform_point(q);
    let depth = q_box.x + half.x;
    if depth <= 0.0 {
        manifold.clear();
        manifold.local_n1 = dir_local;
        return true;
    }
    let inside =
        depth <= half.x && q_box.y.abs() + depth <= half.y && q_box.z.abs() + depth <= half.z;
    if !inside {
        return false;
    }
    manifold.clear();
    let p2_1 = peg_pose.inverse_transform_point(q - u * depth);
    manifold_of_closest_points(pos12, cylinder, cuboid, p1, p2_1, dir_local, manifold);
    true
}

/// Fill `manifold` from the closest (or deepest) points `p1` (on the cylinder) and `p2_1`
/// (on the cuboid, in the cylinder's frame) and the normal `dir` from the cylinder, in its
/// frame: the two support features toward each other, clipped, as parry's own
/// support-map manifold does.
fn manifold_of_closest_points(
    pos12: &Pose,
    cylinder: &Cylinder,
    cuboid: &Cuboid,
    p1: Vector,
    p2_1: Vector,
    dir: Vector,
    manifold: &mut ContactManifold<(), ()>,
) {
    let local_n1 = dir;
    let local_n2 = pos12.rotation.inverse() * -dir;
    let mut feature1 = PolygonalFeature::default();
    let mut feature2 = PolygonalFeature::default();
    cylinder.local_support_feature_toward(local_n1, p1, &mut feature1);
    cuboid.local_support_feature_toward(
        local_n2,
        pos12.inverse_transform_point(p2_1),
        &mut feature2,
    );
    PolygonalFeature::contacts(
        pos12,
        &pos12.inverse(),
        local_n1,
        local_n2,
        &feature1,
        &feature2,
        manifold,
        false,
    );
    // parry adds this point when `local_n1 == dir`, i.e. when no normal is NaN.
    if !dir.is_nan() {
        manifold.points.push(TrackedContact::new(
            p1,
            pos12.inverse_transform_point(p2_1),
            PackedFeatureId::UNKNOWN,
            PackedFeatureId::UNKNOWN,
            (p2_1 - p1).dot(local_n1),
        ));
    }
    manifold.local_n1 = local_n1;
    manifold.local_n2 = local_n2;
}

/// Append the penetrating, not yet reported points of `manifold` (between the peg at
/// `peg_pose` and hole part `part`) to `out`, each carrying an equal share of the pair's
/// stiffness (`share_by_region` then shares it over the whole region).
fn push_manifold_points(
    out: &mut Vec<ContactPoint>,
    manifold: &ContactManifold<(), ()>,
    peg_pose: &Pose,
    part: usize,
) {
    let normal = (peg_pose.rotation * manifold.local_n1).normalize_or_zero();
    if normal == Vector::ZERO {
        return;
    }
    let first = out.len();
    for c in manifold.points.iter().filter(|c| c.dist < 0.0) {
        // The deepest point of the pair: halfway between the two surfaces. `local_p1` is the
        // peg's surface point inside the part, which the normal (from the peg towards the
        // part) points away from the part's surface: halfway is back along it.
        let point = *peg_pose * c.local_p1 - normal * (-c.dist * 0.5);
        if out.iter().all(|p| (p.point - point).length() >= DUPLICATE_MM) {
            out.push(ContactPoint { point, normal, penetration_mm: -c.dist, part, weight: 1.0 });
        }
    }
    let active = (out.len() - first) as f64;
    for p in &mut out[first..] {
        p.weight = 1.0 / active;
    }
}

/// Share the contact stiffness among the points of each contact region (sets
/// [`ContactPoint::weight`]): a region presses with k_env times its deepest penetration along
/// its mean normal, the force shared among its points in proportion to their penetrations
/// (wᵢ = δ_max / |Σ δⱼ·nⱼ|).
///
/// k_env is the lumped stiffness of the chain arm–sensor–peg–block (docs/model.md §2): a
/// region pushed δ into the hole's surface has deflected that chain by δ, however many points
/// parry reports for it. A region is the points on one part of the hole, or on wall staves
/// next to each other: the 24 staves approximate a round wall, and the rim of a peg pressed
/// 1 mm into it reaches into up to seven of them, each of which, counted as its own contact,
/// would add its own k_env (a rigid 1 mm push gave 2.9 × k_env·1 mm). The floor is a region of
/// its own. The rule is continuous in the pose: a point that appears with δ = 0 changes
/// nothing, where the share 1/n of the points changed the force by its jump in n.
fn share_by_region(points: &mut [ContactPoint], staves: usize) {
    let regions = region_labels(points, staves);
    let weights = region_weights(points.len(), regions.iter().copied(), |i| {
        (points[i].penetration_mm, points[i].normal)
    });
    for (p, w) in points.iter_mut().zip(weights) {
        p.weight = w;
    }
}

/// The contact region of each of `points` as a label, the index of one of its points (see
/// `share_by_region`): the points on one part, or on wall staves next to each other, of
/// `staves` staves (the floor's index is `staves`).
pub(crate) fn region_labels(points: &[ContactPoint], staves: usize) -> Vec<usize> {
    let adjacent = |a: usize, b: usize| {
        a == b || (a < staves && b < staves && ((a + 1) % staves == b || (b + 1) % staves == a))
    };
    // A point joins the region of every earlier point on a part adjacent to its own.
    let mut region: Vec<usize> = (0..points.len()).collect();
    for i in 0..points.len() {
        for j in 0..i {
            if adjacent(points[i].part, points[j].part) {
                let (from, to) = (region[i], region[j]);
                region.iter_mut().filter(|r| **r == from).for_each(|r| *r = to);
            }
        }
    }
    region
}

/// The weights of `n` points in the regions `labels` (as [`region_labels`] gives them), the
/// penetration and normal of point i being `at(i)`: wᵢ = δ_max / |Σ δⱼ·nⱼ| over its region,
/// so that the region's points press with k_env·δ_max along its mean normal; 0 for a
/// region that does not penetrate.
pub(crate) fn region_weights(
    n: usize,
    labels: impl Iterator<Item = usize> + Clone,
    at: impl Fn(usize) -> (f64, Vector),
) -> Vec<f64> {
    let mut weights = vec![0.0; n];
    for label in 0..n {
        let members = || labels.clone().enumerate().filter(move |(_, r)| *r == label);
        let (mut deepest, mut normal) = (0.0f64, Vector::ZERO);
        for (i, _) in members() {
            let (depth, n) = at(i);
            let depth = depth.max(0.0);
            deepest = deepest.max(depth);
            normal += n * depth;
        }
        // On neighbouring staves, whose normals are 15° apart, the forces' sum is shorter
        // than their magnitudes' by the mean cosine, which a round wall would not take off.
        let length = normal.length();
        if deepest > 0.0 && length > 0.0 {
            for (i, _) in members() {
                weights[i] = deepest / length;
            }
        }
    }
    weights
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::{self, Stream};
    use crate::sim::geometry::GeometryConfig;
    use parry3d_f64::math::Rot3;
    use rand::RngExt;

    /// The contact points `points` would find if every part of the hole went to parry, each
    /// with a fresh manifold: the reference the culling must reproduce exactly.
    fn unculled_points(scene: &Scene, pose: &PegPose) -> Vec<ContactPoint> {
        let peg_pose = scene.peg_shape_pose(pose);
        let mut out: Vec<ContactPoint> = Vec::new();
        for (part, (part_pose, shape)) in scene.hole.shapes().iter().enumerate() {
            let mut manifold = ContactManifold::<(), ()>::new();
            if part == scene.floor_part {
                // The floor is a plane (its own test compares it with GJK and EPA).
                let pos12 = peg_pose.inv_mul(part_pose);
                let cuboid = shape.as_cuboid().expect("the floor is a cuboid");
                manifold_cylinder_floor(&pos12, &peg_pose, &scene.peg, cuboid, &mut manifold);
                push_manifold_points(&mut out, &manifold, &peg_pose, part);
                continue;
            }
            let pos12 = peg_pose.inv_mul(part_pose);
            let cuboid = shape.as_cuboid().expect("a stave is a cuboid");
            if manifold_cylinder_stave_face(&pos12, &peg_pose, &scene.peg, cuboid, &mut manifold) {
                // The face's plane where it is exact (its own test compares it with EPA).
                push_manifold_points(&mut out, &manifold, &peg_pose, part);
                continue;
            }
            DefaultQueryDispatcher
                .contact_manifold_convex_convex(
                    &peg_pose.inv_mul(part_pose),
                    &scene.peg,
                    shape.as_ref(),
                    None,
                    None,
                    0.0,
                    &mut manifold,
                )
                .expect("cylinder against cuboid");
            push_manifold_points(&mut out, &manifold, &peg_pose, part);
        }
        share_by_region(&mut out, scene.floor_part);
        out
    }

    /// Parts of the hole that pass the culling at `pose`.
    fn passing_parts(scene: &Scene, pose: &PegPose) -> Vec<usize> {
        let bound = PegBound::new(scene, pose);
        (0..scene.hole.shapes().len())
            .filter(|&part| {
                if part == scene.floor_part {
                    bound.may_touch_floor()
                } else {
                    bound.may_touch_stave(scene.hole.shapes()[part].0.rotation * Vector::X)
                }
            })
            .collect()
    }

    /// A peg tilted by `tilt` towards the azimuth `azimuth` and spun by `spin` about its own
    /// axis (parry's cap polygon is not symmetric), with its tip at `tip`.
    fn tilted(tip: Vector, tilt: f64, azimuth: f64, spin: f64) -> PegPose {
        let rotation = Rot3::from_rotation_z(azimuth)
            * Rot3::from_rotation_y(tilt)
            * Rot3::from_rotation_z(spin - azimuth);
        PegPose { tip, rotation }
    }

    /// A random pose near or in the hole: tilt 0–15°, tip offset up to 2 mm (past the
    /// 1.5 mm radial clearance, so walls are penetrated too), tip depth −1 to 41 mm (past
    /// the 40 mm floor).
    fn random_pose(rng: &mut seeding::Rng) -> PegPose {
        let tilt = rng.random_range(0.0..=15f64.to_radians());
        let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
        let spin = rng.random_range(0.0..std::f64::consts::TAU);
        let offset = rng.random_range(0.0..=2.0);
        let towards = rng.random_range(0.0..std::f64::consts::TAU);
        let depth = rng.random_range(-1.0..=41.0);
        let tip = Vector::new(offset * towards.cos(), offset * towards.sin(), -depth);
        tilted(tip, tilt, azimuth, spin)
    }

    #[test]
    fn culling_keeps_every_contact_point_of_random_poses() {
        let scene = Scene::new(&GeometryConfig::default());
        let parts = scene.hole.shapes().len();
        let (mut touching, mut culled) = (0, 0);
        for i in 0..4000 {
            let pose = random_pose(&mut seeding::rng(11, Stream::InitialPose, i));
            let reference = unculled_points(&scene, &pose);
            // A fresh model makes the same parry calls for the parts it keeps.
            let mut model = ContactModel::new(ContactConfig::default());
            assert_eq!(model.points(&scene, &pose), reference, "pose {i}: {pose:?}");
            touching += usize::from(!reference.is_empty());
            culled += parts - passing_parts(&scene, &pose).len();
        }
        // Not vacuous: most poses touch something, and most parts are culled.
        assert!(touching > 2000, "{touching} of 4000 poses in contact");
        assert!(culled > 4000 * parts * 3 / 4, "{culled} parts culled");
    }

    #[test]
    fn culling_keeps_grazing_contacts() {
        // Where a too-tight bound would fail: a peg moved sideways until it just touches a
        // wall (or lowered until it just touches the floor), then a hair further.
        let scene = Scene::new(&GeometryConfig::default());
        let mut grazing = 0;
        for i in 0..600 {
            let mut rng = seeding::rng(12, Stream::InitialPose, i);
            let base = random_pose(&mut rng);
            // Centred, so that it starts free unless it is deep and steep.
            let base = PegPose { tip: Vector::new(0.0, 0.0, base.tip.z), ..base };
            let towards = rng.random_range(0.0..std::f64::consts::TAU);
            let dir = if i % 10 == 0 {
                Vector::new(0.0, 0.0, -1.0)
            } else {
                Vector::new(towards.cos(), towards.sin(), 0.0)
            };
            let at = |s: f64| PegPose { tip: base.tip + dir * s, ..base };
            let (mut free, mut touch) = (0.0, 8.0);
            if !unculled_points(&scene, &at(free)).is_empty()
                || unculled_points(&scene, &at(touch)).is_empty()
            {
                continue;
            }
            for _ in 0..60 {
                let mid = 0.5 * (free + touch);
                if unculled_points(&scene, &at(mid)).is_empty() {
                    free = mid;
                } else {
                    touch = mid;
                }
            }
            grazing += 1;
            for past in [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 2e-3] {
                let pose = at(touch + past);
                let reference = unculled_points(&scene, &pose);
                let mut model = ContactModel::new(ContactConfig::default());
                assert_eq!(model.points(&scene, &pose), reference, "pose {i} + {past} mm");
            }
        }
        assert!(grazing > 200, "only {grazing} grazing poses");
    }

    #[test]
    fn stave_reach_bounds_the_peg_below_the_top_face() {
        // Brute force: sample the peg's surface (side, rims and end faces) and take the
        // largest u·p of the samples with z ≤ the margin. Poses near the mouth put the
        // plane through the tip's rim, where the rim and cross-section terms trade places.
        let scene = Scene::new(&GeometryConfig::default());
        let (r, length) = (5.0, 40.0);
        let mut exact = 0;
        for i in 0..300 {
            let mut rng = seeding::rng(13, Stream::InitialPose, i);
            let mut pose = random_pose(&mut rng);
            if i % 2 == 0 {
                pose.tip.z = rng.random_range(-1.5..=1.5);
            }
            let bound = PegBound::new(&scene, &pose);
            let a = pose.axis();
            let e1 = pose.rotation * Vector::X;
            let e2 = pose.rotation * Vector::Y;
            let mut samples = Vec::new();
            for k in 0..720 {
                // Where each line of the side crosses the plane z = margin, if it does.
                let phi = std::f64::consts::TAU * k as f64 / 720.0;
                let foot = pose.tip + (e1 * phi.cos() + e2 * phi.sin()) * r;
                let s = (CULL_MARGIN_MM - foot.z) / a.z;
                if (0.0..=length).contains(&s) {
                    samples.push(foot + a * s - Vector::new(0.0, 0.0, 1e-12));
                }
            }
            for j in 0..=400 {
                let s = length * j as f64 / 400.0;
                for k in 0..180 {
                    let phi = std::f64::consts::TAU * k as f64 / 180.0;
                    let rim = e1 * phi.cos() + e2 * phi.sin();
                    samples.push(pose.tip + a * s + rim * r);
                    if j % 100 == 0 {
                        for rho in [0.25, 0.5, 0.75] {
                            samples.push(pose.tip + a * s + rim * (r * rho));
                        }
                    }
                }
            }
            for k in 0..24 {
                let phi = std::f64::consts::TAU * k as f64 / 24.0 + 0.1;
                let u = Vector::new(phi.cos(), phi.sin(), 0.0);
                let sampled = samples
                    .iter()
                    .filter(|p| p.z <= CULL_MARGIN_MM)
                    .map(|p| p.dot(u))
                    .fold(f64::NEG_INFINITY, f64::max);
                let reach = bound.stave_reach(u);
                assert!(reach >= sampled - 1e-12, "pose {i}, u {u:?}: {reach} < {sampled}");
                // Exact, up to the sampling's resolution (under 1 µm), unless the plane
                // cuts an end face: the cross-section term ignores the end faces.
                let drop = r * (a.x * a.x + a.y * a.y).sqrt();
                let top = pose.sensor_origin(length);
                if (pose.tip.z - CULL_MARGIN_MM).abs() > drop
                    && (top.z - CULL_MARGIN_MM).abs() > drop
                    && pose.tip.z < CULL_MARGIN_MM
                {
                    assert!(reach - sampled < 1e-3, "pose {i}, u {u:?}: {reach} ≫ {sampled}");
                    exact += 1;
                }
            }
        }
        assert!(exact > 300 * 24 / 3, "only {exact} cases checked for tightness");
    }

    #[test]
    fn two_point_contact_queries_only_the_two_staves_touched() {
        // The benchmark's pose: tilted 10° about y, the tip's upper rim point 20 µm into the
        // −x wall (stave 12) and the +x side past the mouth edge (stave 0).
        let scene = Scene::new(&GeometryConfig::default());
        let (r, theta) = (5.0, 10f64.to_radians());
        let rotation = Rot3::from_rotation_y(theta);
        let upper = rotation * Vector::new(-r, 0.0, 0.0);
        let lower = rotation * Vector::new(r, 0.0, 0.0);
        let pose = |h: f64| PegPose {
            tip: Vector::new(-6.5 - 0.02 - upper.x, 0.0, -h - lower.z),
            rotation,
        };
        let mut h = 0.0;
        while !unculled_points(&scene, &pose(h)).iter().any(|p| p.point.x > 0.0) {
            h += 0.005;
            assert!(h < 25.0, "no two-point contact");
        }
        let pose = pose(h + 0.05);
        let mut touched: Vec<usize> =
            unculled_points(&scene, &pose).iter().map(|p| p.part).collect();
        touched.dedup();
        assert_eq!(touched, vec![0, 12]);
        assert_eq!(passing_parts(&scene, &pose), touched);
    }

    /// The clearance is a true lower bound on the distance to the hole: no pose reached by
    /// moving every point of the peg by less than it touches anything. Random small motions
    /// (translations and rotations about the tip whose largest point displacement stays
    /// below the clearance) of random poses all stay contact-free, checked against the
    /// unculled reference.
    #[test]
    fn clearance_bounds_the_distance_to_the_hole() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let model = ContactModel::new(ContactConfig::default());
        let reach = g.peg_length_mm.hypot(g.peg_diameter_mm / 2.0);
        let (mut cleared, mut large) = (0, 0);
        for i in 0..3000 {
            let mut rng = seeding::rng(13, Stream::InitialPose, i);
            let pose = random_pose(&mut rng);
            let m = model.clearance(&scene, &pose);
            if m == 0.0 {
                continue;
            }
            assert!(unculled_points(&scene, &pose).is_empty(), "pose {i} touches at clearance {m}");
            cleared += 1;
            large += usize::from(m >= 1.0);
            for _ in 0..4 {
                // A motion whose largest point displacement is just below m.
                let dir = Vector::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                );
                let rot = Vector::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, 0.0);
                let share: f64 = rng.random();
                let t = dir.normalize() * (0.999 * m * share);
                let r = rot.normalize() * (0.999 * m * (1.0 - share) / reach);
                let moved = pose.displaced(t, r);
                assert!(
                    unculled_points(&scene, &moved).is_empty(),
                    "pose {i}: a motion below the clearance {m} mm touches the hole"
                );
            }
        }
        // Not vacuous: many poses are cleared, some by a millimetre or more.
        assert!(cleared > 500 && large > 100, "{cleared} cleared, {large} by ≥ 1 mm");
    }

    /// The friction spring sticks, slips at μ·F_n and keeps its force at rest: a peg pressed
    /// on the floor and dragged sideways is held back by k_t times the drag until μ·F_n, no
    /// more; standing still it keeps that friction (stiction); pulled back a little it
    /// unloads by k_t times the return.
    #[test]
    fn friction_spring_sticks_slips_and_holds_at_rest() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let config = ContactConfig::default();
        let (k, mu) = (config.stiffness_n_per_mm, config.friction);
        let k_t = k * config.tangential_stiffness_ratio;
        let mut model = ContactModel::new(config);
        let at = |x: f64| PegPose::upright(Vector::new(x, 0.0, -g.hole_depth_mm - 0.2));
        let mut before = at(0.0);
        let start = model.evaluate(&scene, &before, &before, 1e-3);
        let normal = start.wrench.force.z;
        assert!((normal - k * 0.2).abs() < 1e-6 * normal, "normal force {normal}");
        assert!(start.wrench.force.x.abs() < 1e-12, "no friction before moving");
        let slip = mu * normal;
        // Drag in 1 µm steps to +0.1 mm: stick, then slip.
        let mut last = 0.0;
        for i in 1..=100 {
            let pose = at(i as f64 * 1e-3);
            let fx = model.evaluate(&scene, &pose, &before, 1e-3).wrench.force.x;
            let expected = -(k_t * i as f64 * 1e-3).min(slip);
            assert!((fx - expected).abs() < 1e-6, "drag {i} µm: {fx} N, expected {expected}");
            before = pose;
            last = fx;
        }
        assert!((last + slip).abs() < 1e-9, "slipping at μ·F_n");
        // At rest the friction stays.
        let rest = model.evaluate_at_rest(&scene, &before, &before).wrench.force.x;
        assert!((rest - last).abs() < 1e-12, "stiction lost at rest: {rest} against {last}");
        // 10 µm back: the spring unloads by k_t × 10 µm.
        let back = at(0.09);
        let fx = model.evaluate(&scene, &back, &before, 1e-3).wrench.force.x;
        assert!((fx - (last + k_t * 0.01)).abs() < 1e-6, "unloading: {fx}");
        // Lifted off, the spring is gone: touching again starts unstretched.
        let lifted = PegPose::upright(Vector::new(0.09, 0.0, -g.hole_depth_mm + 1.0));
        assert!(model.evaluate(&scene, &lifted, &back, 1e-3).points.is_empty());
        let again = model.evaluate(&scene, &at(0.2), &lifted, 1e-3).wrench.force.x;
        assert!(again.abs() < 1e-12, "a new touch starts with no friction, got {again}");
    }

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

    /// `a` and `b` are the same points: normals within 1e-6, penetrations within `depth_mm`,
    /// locations within 1e-5 mm.
    fn assert_same_points(a: &[ContactPoint], b: &[ContactPoint], depth_mm: f64, case: &str) {
        assert_eq!(a.len(), b.len(), "{case}: {a:?} vs {b:?}");
        for (p, q) in a.iter().zip(b) {
            assert!((p.normal - q.normal).length() < 1e-6, "{case}: {p:?} vs {q:?}");
            let depth = (p.penetration_mm - q.penetration_mm).abs();
            assert!(depth < depth_mm, "{case}: {p:?} vs {q:?}");
            assert!((p.point - q.point).length() < 1e-5, "{case}: {p:?} vs {q:?}");
        }
    }

    /// The stave's plane contact is what GJK and EPA find wherever it claims to be exact: the
    /// same normal, points and depths (within 1e-5 mm), over staves, tilts, spins, heights and
    /// presses; and it leaves the contacts at the mouth's edge to EPA.
    #[test]
    fn the_stave_face_is_the_stave_cuboid_where_it_claims_to_be() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let (r, radius) = (g.peg_diameter_mm / 2.0, g.hole_diameter_mm / 2.0);
        let mut epa = EPA::new();
        let (mut compared, mut declined) = (0, 0);
        for i in 0..3000 {
            let mut rng = seeding::rng(14, Stream::InitialPose, i);
            let part = rng.random_range(0..g.wall_staves);
            let (part_pose, shape) = &scene.hole.shapes()[part];
            let u = part_pose.rotation * Vector::X;
            // Pressed towards stave `part`, a little off its middle, its top leaning away.
            let towards = u.y.atan2(u.x) + rng.random_range(-0.15..=0.15);
            let tilt = rng.random_range(0.0..=15f64.to_radians());
            let pose = tilted(Vector::ZERO, tilt, towards + std::f64::consts::PI, rng.random());
            let a = pose.axis();
            let w = Vector::new(towards.cos(), towards.sin(), 0.0);
            let rim = (w - a * a.dot(w)).normalize() * r;
            let press = rng.random_range(1e-4..=1.5);
            let height = rng.random_range(-g.hole_depth_mm + 0.5..=1.0);
            let tip = w * (radius + press) - rim + Vector::new(0.0, 0.0, height - rim.z);
            let pose = PegPose { tip: Vector::new(tip.x, tip.y, tip.z), ..pose };
            let peg_pose = scene.peg_shape_pose(&pose);
            let pos12 = peg_pose.inv_mul(part_pose);
            let cuboid = shape.as_cuboid().unwrap();
            let (mut by_epa, mut by_plane) = (ContactManifold::new(), ContactManifold::new());
            manifold_cylinder_cuboid(&pos12, &scene.peg, cuboid, &mut by_epa, &mut epa);
            if !manifold_cylinder_stave_face(&pos12, &peg_pose, &scene.peg, cuboid, &mut by_plane) {
                declined += 1;
                continue;
            }
            let (mut a, mut b) = (Vec::new(), Vec::new());
            push_manifold_points(&mut a, &by_epa, &peg_pose, part);
            push_manifold_points(&mut b, &by_plane, &peg_pose, part);
            assert_same_points(&a, &b, 1e-5, &format!("case {i}"));
            compared += a.len();
        }
        // Not vacuous: most presses are compared, and the mouth's edge is declined.
        assert!(
            compared > 3000 && declined > 100,
            "{compared} points compared, {declined} declined"
        );
    }

    /// The floor's plane contact is what GJK and EPA find while the peg is shallow in it:
    /// the same normal, the same points and depths, over tilts and spins.
    #[test]
    fn the_floor_plane_is_the_floor_cuboid_near_its_top_face() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let (floor_pose, floor) = &scene.hole.shapes()[scene.floor_part];
        let cuboid = floor.as_cuboid().unwrap();
        let mut epa = EPA::new();
        let mut checked = 0;
        for (i, tilt_deg) in [0.0, 0.5, 2.0, 6.0, 12.0].into_iter().enumerate() {
            for spin in [0.0, 0.3, 1.1] {
                for depth in [0.01, 0.3, 1.5] {
                    let tilted =
                        tilted(Vector::ZERO, f64::to_radians(tilt_deg), 0.7 * i as f64, spin);
                    let tip = Vector::new(0.2, -0.1, -g.hole_depth_mm - depth);
                    let pose = PegPose { tip, ..tilted };
                    let peg_pose = scene.peg_shape_pose(&pose);
                    let pos12 = peg_pose.inv_mul(floor_pose);
                    let (mut by_epa, mut by_plane) =
                        (ContactManifold::new(), ContactManifold::new());
                    manifold_cylinder_cuboid(&pos12, &scene.peg, cuboid, &mut by_epa, &mut epa);
                    manifold_cylinder_floor(&pos12, &peg_pose, &scene.peg, cuboid, &mut by_plane);
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    push_manifold_points(&mut a, &by_epa, &peg_pose, scene.floor_part);
                    push_manifold_points(&mut b, &by_plane, &peg_pose, scene.floor_part);
                    let push = |pts: &[ContactPoint]| {
                        pts.iter().map(|p| p.weight * p.penetration_mm).sum::<f64>()
                    };
                    assert!((push(&a) - push(&b)).abs() < 1e-9, "{a:?} vs {b:?}");
                    if tilt_deg == 0.0 {
                        // A cap flat on the floor: parry adds the EPA point to the face's
                        // clipped polygon, the plane adds a vertex of it again (dropped as a
                        // duplicate); the push on the floor is the same.
                        continue;
                    }
                    assert_same_points(&a, &b, 1e-6, &format!("tilt {tilt_deg}°, depth {depth}"));
                    checked += a.len();
                }
            }
        }
        assert!(checked > 36, "{checked} points compared");
    }

    #[test]
    fn floor_pushes_up_and_wall_pushes_back() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let mut model = ContactModel::new(ContactConfig::default());
        // Peg pressed 0.1 mm into the floor.
        let pose = PegPose::upright(Vector::new(0.0, 0.0, -g.hole_depth_mm - 0.1));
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
