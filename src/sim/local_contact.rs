//! The contact between two full evaluations, carried by the points the last one found
//! (docs/model.md §3.2, "Numerics").
//!
//! A full evaluation ([`ContactModel::evaluate`]) asks parry for the contact manifolds at one
//! pose: a few microseconds, too dear to repeat at every period T (0.25 ms) of a step that lasts
//! seconds. Between two of them the peg moves at most `control.contact_resolution_mm`
//! (0.1 mm), and no part it did not touch can come within reach (the clearance
//! [`ContactModel::clearance_of_others`] proves). Over such a motion the contact is its
//! points: each is a material point of the peg pressed into a fixed face of the hole, so its
//! penetration changes by the motion of that point along the face's normal, and the friction
//! spring of each touched part is stretched by the motion of its centroid in the face's
//! plane. That is what this model computes, in the robot's coordinates q = [x, y, z, rx, ry]
//! (mm at the tip, and the rotation vector about the tip in rad), to first order in the
//! motion since the full evaluation:
//!
//! ```text
//! δᵢ(q)  = δᵢ + nᵢ·Δtip + (rᵢ × nᵢ)·ω,     ω = J_l(φ₀)·Δφ
//! Fᵢ     = −k·wᵢ·max(δᵢ(q), 0)·nᵢ,          τᵢ = rᵢ × Fᵢ (about the tip)
//! s_part ← P·(s_part + Δtip + ω × r_c),      |s_part| ≤ μ·ΣFₙ / k_t,   F_f = −k_t·s_part
//! ```
//!
//! with rᵢ the lever of point i from the tip, wᵢ its share of its manifold's stiffness,
//! P the projection onto the face's plane, r_c the part's centroid weighted by normal
//! force, and J_l the left Jacobian of SO(3) at the rotation vector φ₀ of the full
//! evaluation (the pose's rotation is exp(φ)·R₀, so a change Δφ turns the peg by J_l·Δφ).
//! The error of the first-order step is the second-order motion of a lever of at most
//! 40.3 mm turned by at most 0.1 mm / 40 mm: below 0.2 µm, 4 mN at 20 N/mm. At the pose of
//! the full evaluation the model gives that evaluation's wrench exactly.
//!
//! [`ContactModel::evaluate`]: crate::sim::contact::ContactModel::evaluate
//! [`ContactModel::clearance_of_others`]: crate::sim::contact::ContactModel::clearance_of_others

use crate::sim::contact::{ContactConfig, ContactState, FrictionModel, region_labels};
use parry3d_f64::math::Vector;

/// One point of the last full evaluation.
#[derive(Debug, Clone)]
struct LocalPoint {
    /// Index into [`LocalContact::parts`].
    group: usize,
    /// Penetration at the full evaluation, mm.
    depth: f64,
    /// dδ/dq: the face normal, and the rotation's effect J_lᵀ(r × n) on the rotation axes.
    rate: [f64; 5],
    /// The normal from the peg into the face.
    normal: Vector,
    /// The point's lever from the tip, mm.
    lever: Vector,
    /// r × n (mm), the torque about the tip per newton of normal force, reversed.
    lever_normal: Vector,
}

/// One touched part of the hole: its face and its friction spring.
#[derive(Debug, Clone)]
struct LocalPart {
    /// The part's index in the scene.
    part: usize,
    /// The face normal, from the peg into the part.
    normal: Vector,
    /// The centroid's lever from the tip, mm.
    lever: Vector,
    /// The friction spring's stretch, mm, in the face's plane.
    stretch: Vector,
    /// The part's normal force at the last [`LocalContact::wrench`], N (0: let go).
    pressed: f64,
}

/// The contact wrench on the peg computed from the points of the last full evaluation, in
/// the hole frame: the force, N, and the torque about the tip, N·m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipWrench {
    /// Force on the peg, N.
    pub force: Vector,
    /// Torque on the peg about its tip, N·m.
    pub torque: Vector,
}

/// The contact of the last full evaluation, carried to nearby poses (see the module doc).
#[derive(Debug, Clone)]
pub struct LocalContact {
    /// The robot's coordinates at the full evaluation.
    origin: [f64; 5],
    /// The rotation's columns J_l·e_x and J_l·e_y at the full evaluation.
    turn: [Vector; 2],
    stiffness: f64,
    tangential_stiffness: f64,
    friction: f64,
    /// Under [`FrictionModel::Regularised`], its regularising speed, mm/s; `None` for
    /// friction springs.
    regularised: Option<f64>,
    points: Vec<LocalPoint>,
    parts: Vec<LocalPart>,
    /// The contact regions, as the indices of their points (`share_by_region` of
    /// [`crate::sim::contact`]): each presses with k_env·δ_max along its mean normal.
    regions: Vec<Vec<usize>>,
    /// The points' penetrations at the last [`LocalContact::wrench`], mm (a buffer).
    depths: Vec<f64>,
}

/// The left Jacobian of SO(3) at the rotation vector `phi`: a change δ of the rotation
/// vector turns exp(φ) by exp(J_l(φ)·δ), to first order.
fn left_jacobian_columns(phi: Vector) -> [Vector; 2] {
    let theta = phi.length();
    // Series below 1e-4 rad: (1 − cos θ)/θ² = ½ − θ²/24, (θ − sin θ)/θ³ = 1/6 − θ²/120.
    let (a, b) = if theta < 1e-4 {
        let t2 = theta * theta;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t2 = theta * theta;
        ((1.0 - theta.cos()) / t2, (theta - theta.sin()) / (t2 * theta))
    };
    let column = |e: Vector| e + phi.cross(e) * a + phi.cross(phi.cross(e)) * b;
    [column(Vector::X), column(Vector::Y)]
}

impl LocalContact {
    /// The contact of the full evaluation `state` at the robot's coordinates `q` with the
    /// peg's tip at `tip`, its friction springs `springs` (per part, as
    /// [`ContactModel::springs`](crate::sim::contact::ContactModel::springs) returns them
    /// after that evaluation).
    pub fn new(
        config: &ContactConfig,
        state: &ContactState,
        springs: &[Option<Vector>],
        tip: Vector,
        q: &[f64; 5],
        staves: usize,
    ) -> Self {
        let turn = left_jacobian_columns(Vector::new(q[3], q[4], 0.0));
        let k = config.stiffness_n_per_mm;
        let mut parts: Vec<LocalPart> = Vec::new();
        let mut points = Vec::with_capacity(state.points.len());
        // The points of one part are contiguous: they come from its manifold.
        for group in state.points.chunk_by(|a, b| a.part == b.part) {
            let forces: Vec<f64> = group.iter().map(|p| p.penetration_mm * p.weight).collect();
            // (The shares of the full evaluation: the part's normal force there.)
            let total: f64 = forces.iter().sum();
            let centroid =
                group.iter().zip(&forces).fold(Vector::ZERO, |c, (p, f)| c + p.point * (f / total));
            let normal = group[0].normal;
            let stretch = springs.get(group[0].part).copied().flatten().unwrap_or(Vector::ZERO);
            let index = parts.len();
            parts.push(LocalPart {
                part: group[0].part,
                normal,
                lever: centroid - tip,
                stretch,
                pressed: total * k,
            });
            for p in group {
                let lever_normal = (p.point - tip).cross(p.normal);
                points.push(LocalPoint {
                    group: index,
                    depth: p.penetration_mm,
                    rate: [
                        p.normal.x,
                        p.normal.y,
                        p.normal.z,
                        turn[0].dot(lever_normal),
                        turn[1].dot(lever_normal),
                    ],
                    normal: p.normal,
                    lever: p.point - tip,
                    lever_normal,
                });
            }
        }
        let labels = region_labels(&state.points, staves);
        let mut regions: Vec<Vec<usize>> = Vec::new();
        for label in 0..labels.len() {
            let members: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == label).collect();
            if !members.is_empty() {
                regions.push(members);
            }
        }
        LocalContact {
            depths: vec![0.0; points.len()],
            regions,
            origin: *q,
            turn,
            stiffness: k,
            tangential_stiffness: k * config.tangential_stiffness_ratio,
            friction: config.friction,
            regularised: (config.friction_model == FrictionModel::Regularised)
                .then_some(config.friction_regularisation_mm_s),
            points,
            parts,
        }
    }

    /// Whether the full evaluation found no contact at all.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The contact points of the full evaluation.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// The parts of the hole touched at the full evaluation.
    pub fn touched(&self) -> impl Iterator<Item = usize> + '_ {
        self.parts.iter().map(|p| p.part)
    }

    /// The contact wrench at the robot's coordinates `q`, the peg having come from `previous`
    /// `dt_s` seconds earlier: the penetrations at `q`, and friction opposing the motion from
    /// `previous` to `q` (the friction springs stretched by it, which this call updates; or,
    /// for regularised friction, its velocity).
    pub fn wrench(&mut self, q: &[f64; 5], previous: &[f64; 5], dt_s: f64) -> TipWrench {
        let dq: [f64; 5] = std::array::from_fn(|i| q[i] - self.origin[i]);
        let step: [f64; 5] = std::array::from_fn(|i| q[i] - previous[i]);
        let k = self.stiffness;
        for part in &mut self.parts {
            part.pressed = 0.0;
        }
        let omega = self.turn[0] * step[3] + self.turn[1] * step[4];
        let translation = Vector::new(step[0], step[1], step[2]);
        let (mut force, mut torque) = (Vector::ZERO, Vector::ZERO);
        for (p, depth) in self.points.iter().zip(self.depths.iter_mut()) {
            *depth = (p.depth + (0..5).map(|i| p.rate[i] * dq[i]).sum::<f64>()).max(0.0);
        }
        for region in &self.regions {
            let (mut deepest, mut normal) = (0.0f64, Vector::ZERO);
            for &i in region {
                deepest = deepest.max(self.depths[i]);
                normal += self.points[i].normal * self.depths[i];
            }
            let length = normal.length();
            if deepest <= 0.0 || length <= 0.0 {
                continue;
            }
            let weight = deepest / length;
            for &i in region {
                let (p, depth) = (&self.points[i], self.depths[i]);
                if depth <= 0.0 {
                    continue;
                }
                let f = k * weight * depth;
                self.parts[p.group].pressed += f;
                force -= p.normal * f;
                torque -= p.lever_normal * f;
                if let Some(v_reg) = self.regularised {
                    let v = (translation + omega.cross(p.lever)) / dt_s;
                    let v_t = v - p.normal * v.dot(p.normal);
                    let speed = v_t.length();
                    if speed > 0.0 {
                        let friction =
                            -v_t * (self.friction * f / (speed * speed + v_reg * v_reg).sqrt());
                        force += friction;
                        torque += p.lever.cross(friction);
                    }
                }
            }
        }
        if self.regularised.is_some() {
            return TipWrench { force, torque: torque * 1e-3 };
        }
        for part in &mut self.parts {
            let moved = translation + omega.cross(part.lever);
            let tangential = |v: Vector| v - part.normal * v.dot(part.normal);
            let mut stretch = tangential(part.stretch + moved);
            let slip = self.friction * part.pressed / self.tangential_stiffness;
            let length = stretch.length();
            if length > slip {
                stretch = if slip > 0.0 { stretch * (slip / length) } else { Vector::ZERO };
            }
            part.stretch = stretch;
            let f = -stretch * self.tangential_stiffness;
            force += f;
            torque += part.lever.cross(f);
        }
        TipWrench { force, torque: torque * 1e-3 }
    }

    /// The friction springs per part of a scene of `parts` parts, as
    /// [`ContactModel::set_springs`](crate::sim::contact::ContactModel::set_springs) takes
    /// them: a part pressed at the last [`wrench`](Self::wrench) keeps its stretch; one no
    /// longer pressed has let go of its spring (`None`), as a full evaluation that finds no
    /// point of it would say.
    pub fn springs(&self, parts: usize) -> Vec<Option<Vector>> {
        let mut springs = vec![None; parts];
        for p in self.parts.iter().filter(|p| p.pressed > 0.0 && p.part < parts) {
            springs[p.part] = Some(p.stretch);
        }
        springs
    }
}
