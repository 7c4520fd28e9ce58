//! `pegrl scene`: the contact scene of the resolved configuration as a MuJoCo model (MJCF),
//! and pegrl's own contact at given poses, so that python/crosscheck/ can compare the two
//! engines on the same geometry (docs/model.md §2, "Checked against MuJoCo").
//!
//! The model is in metres and kilograms. The hole is the parts of [`Scene`] box for box:
//! the wall staves and the floor's block, each a MuJoCo `box` geom with the cuboid's half
//! extents and pose. The peg is a free body whose frame is at the tip with z along the
//! axis, so that its free joint's qpos is the pose's tip (m) and rotation (w, x, y, z): the
//! peg's body frame and the sensor frame differ only by the peg's length along z. Its mass
//! is the sensor's payload mass (`sensor.payload_mass_kg`), as a solid cylinder's inertia
//! about the axis' middle. No gravity: the static forces compared are the contact's alone.
//!
//! The contact stiffness is pegrl's `contact.stiffness_n_per_mm` through MuJoCo's direct
//! solref (−k, −b) and a flat impedance d (solimp d, d): MuJoCo's soft constraint then
//! holds a peg at rest (qacc = 0) with the force f = a_ref / R for every penetration δ, where
//! a_ref = (k/d²)·d·δ is the reference acceleration and R = (1 − d)/d·A the regulariser, A
//! the peg's inverse mass (`body_invweight0`, 1/m for a free body): f = k·δ / ((1 − d)·A).
//! So k = k_env·(1 − d)/m gives f = k_env·δ. b is the reference's critical damping, 2√k: a
//! static force does not read it.

use crate::cli::args::SceneArgs;
use crate::cli::output::say;
use parry3d_f64::math::{Pose, Rot3, Vector};
use pegrl::config::overlay;
use pegrl::error::{Error, Result};
use pegrl::sim::contact::{ContactConfig, ContactModel};
use pegrl::sim::geometry::{PegPose, Scene};
use std::fmt::Write as _;
use std::path::Path;

/// MuJoCo's impedance d of every contact: its default solimp's dmax. Flat (dmin = dmax), so
/// that the static force is linear in the penetration, as pegrl's is.
pub(crate) const IMPEDANCE: f64 = 0.95;

/// How far from 1 a pose's quaternion norm may be.
const UNIT_TOLERANCE: f64 = 1e-6;

/// The columns of a poses file, in order.
pub(crate) const POSE_COLUMNS: [&str; 7] =
    ["tip_x_mm", "tip_y_mm", "tip_z_mm", "qw", "qx", "qy", "qz"];

pub(crate) fn run(args: SceneArgs) -> Result<()> {
    let cfg = overlay::resolve(None, args.overlay.config.as_deref())?;
    let scene = Scene::new(&cfg.geometry);
    let mass = cfg.sensor.payload_mass_kg;
    if mass <= 0.0 {
        return Err(Error::config(
            "<resolved>",
            "sensor.payload_mass_kg",
            format!("the MuJoCo peg needs a mass above 0 kg, got {mass}"),
        ));
    }
    let contacts = match (&args.poses, &args.contacts) {
        (Some(poses), Some(out)) => Some((read_poses(poses)?, out)),
        (None, None) => None,
        _ => {
            return Err(Error::argument(
                "--poses",
                "--poses and --contacts go together: the poses to evaluate and the file of \
                 pegrl's contact points at them",
            ));
        }
    };
    let mut targets = vec![args.mjcf.as_path()];
    targets.extend(contacts.as_ref().map(|(_, out)| out.as_path()));
    for target in &targets {
        if target.exists() && !args.force {
            return Err(Error::refused(
                format!("{}: exists (pass --force to replace it)", target.display()),
                None,
            ));
        }
    }
    let mjcf = mjcf(&scene, &cfg.contact, mass);
    pegrl::io::write_atomic(&args.mjcf, mjcf.as_bytes())?;
    say!("MJCF of the scene in {}", args.mjcf.display())?;
    if let Some((poses, out)) = contacts {
        let text = contact_csv(&scene, &cfg.contact, &poses);
        pegrl::io::write_atomic(out, text.as_bytes())?;
        say!("pegrl's contact at {} poses in {}", poses.len(), out.display())?;
    }
    Ok(())
}

/// A length in mm as metres, printed so that it reads back to the same f64.
fn m(mm: f64) -> String {
    format!("{:?}", mm * 1e-3)
}

fn vec_m(v: Vector) -> String {
    format!("{} {} {}", m(v.x), m(v.y), m(v.z))
}

fn quat(q: &Rot3) -> String {
    format!("{:?} {:?} {:?} {:?}", q.w, q.x, q.y, q.z)
}

/// The MJCF text of `scene` with `contact`'s friction and stiffness and a peg of `mass` kg.
pub(crate) fn mjcf(scene: &Scene, contact: &ContactConfig, mass: f64) -> String {
    let g = &scene.config;
    let (r, length) = (g.peg_diameter_mm / 2.0, g.peg_length_mm);
    let k_env = contact.stiffness_n_per_mm * 1e3;
    let k = k_env * (1.0 - IMPEDANCE) / mass;
    let b = 2.0 * k.sqrt();
    let (r_m, l_m) = (r * 1e-3, length * 1e-3);
    let axial = mass * r_m * r_m / 2.0;
    let transverse = mass * (3.0 * r_m * r_m + l_m * l_m) / 12.0;
    let mut x = String::new();
    let w = &mut x;
    // Writing to a String cannot fail.
    let _ = writeln!(w, "<mujoco model=\"pegrl-scene\">");
    let _ = writeln!(
        w,
        "  <!-- pegrl scene: the resolved configuration's peg and hole, metres and kilograms.\n       \
         contact.stiffness_n_per_mm = {:?} N/mm, contact.friction = {:?}; the peg's frame is\n       \
         at its tip, z along its axis (qpos = tip, rotation w x y z). -->",
        contact.stiffness_n_per_mm, contact.friction
    );
    let _ = writeln!(w, "  <option gravity=\"0 0 0\"/>");
    let _ = writeln!(w, "  <custom>");
    for (name, value) in [
        ("pegrl_stiffness_n_per_mm", contact.stiffness_n_per_mm),
        ("pegrl_friction", contact.friction),
        ("pegrl_impedance", IMPEDANCE),
        ("pegrl_peg_length_mm", length),
        ("pegrl_peg_diameter_mm", g.peg_diameter_mm),
        ("pegrl_hole_diameter_mm", g.hole_diameter_mm),
        ("pegrl_hole_depth_mm", g.hole_depth_mm),
        ("pegrl_wall_staves", g.wall_staves as f64),
    ] {
        let _ = writeln!(w, "    <numeric name=\"{name}\" data=\"{value:?}\"/>");
    }
    let _ = writeln!(w, "  </custom>");
    let _ = writeln!(w, "  <default>");
    let _ = writeln!(
        w,
        "    <geom condim=\"3\" friction=\"{:?} 0.005 0.0001\" solref=\"{:?} {:?}\" \
         solimp=\"{IMPEDANCE:?} {IMPEDANCE:?} 0.001 0.5 2\" margin=\"0\" gap=\"0\"/>",
        contact.friction, -k, -b
    );
    let _ = writeln!(w, "  </default>");
    let _ = writeln!(w, "  <worldbody>");
    let _ = writeln!(w, "    <body name=\"peg\" pos=\"0 0 {}\">", m(length));
    let _ = writeln!(w, "      <freejoint name=\"peg\"/>");
    let _ = writeln!(
        w,
        "      <inertial pos=\"0 0 {}\" mass=\"{mass:?}\" diaginertia=\"{transverse:?} \
         {transverse:?} {axial:?}\"/>",
        m(length / 2.0)
    );
    let _ = writeln!(
        w,
        "      <geom name=\"peg\" type=\"cylinder\" size=\"{} {}\" pos=\"0 0 {}\"/>",
        m(r),
        m(length / 2.0),
        m(length / 2.0)
    );
    let _ = writeln!(w, "    </body>");
    for (part, (pose, shape)) in scene.hole.shapes().iter().enumerate() {
        let Some(cuboid) = shape.as_cuboid() else { continue };
        let name =
            if part == scene.floor_part { "floor".to_string() } else { format!("stave{part}") };
        let _ = writeln!(w, "    {}", box_geom(&name, pose, cuboid.half_extents));
    }
    let _ = writeln!(w, "  </worldbody>");
    let _ = writeln!(w, "</mujoco>");
    x
}

fn box_geom(name: &str, pose: &Pose, half: Vector) -> String {
    format!(
        "<geom name=\"{name}\" type=\"box\" size=\"{}\" pos=\"{}\" quat=\"{}\"/>",
        vec_m(half),
        vec_m(pose.translation),
        quat(&pose.rotation)
    )
}

/// Read a poses file: a header of [`POSE_COLUMNS`], one pose per row.
pub(crate) fn read_poses(path: &Path) -> Result<Vec<PegPose>> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| csv_error(path, e))?;
    let header = reader.headers().map_err(|e| csv_error(path, e))?.clone();
    if header.iter().ne(POSE_COLUMNS) {
        return Err(Error::format(path, format!("the header must be {}", POSE_COLUMNS.join(","))));
    }
    let mut poses = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let row = i + 2;
        let record = record.map_err(|e| csv_error(path, e))?;
        let mut v = [0.0; 7];
        for (k, (field, name)) in record.iter().zip(POSE_COLUMNS).enumerate() {
            v[k] = field.trim().parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                Error::format(path, format!("line {row}, {name}: not a finite number: {field:?}"))
            })?;
        }
        let norm = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
        if (norm - 1.0).abs() > UNIT_TOLERANCE {
            return Err(Error::format(
                path,
                format!(
                    "line {row}: the rotation (qw, qx, qy, qz) must be a unit quaternion \
                     (norm within {UNIT_TOLERANCE} of 1), its norm is {norm}"
                ),
            ));
        }
        let rotation = Rot3::from_xyzw(v[4], v[5], v[6], v[3]).normalize();
        poses.push(PegPose { tip: Vector::new(v[0], v[1], v[2]), rotation });
    }
    Ok(poses)
}

fn csv_error(path: &Path, e: csv::Error) -> Error {
    Error::format(path, format!("not a poses file: {e}"))
}

/// pegrl's contact points at each pose, one row per point (a pose without contact has no
/// row): each from a fresh contact model, so that every row is a function of its pose.
/// The normal force of a point is k_env·δ·(its share of its part's stiffness).
pub(crate) fn contact_csv(scene: &Scene, contact: &ContactConfig, poses: &[PegPose]) -> String {
    let k = contact.stiffness_n_per_mm;
    let mut out = String::from(
        "pose,part,x_mm,y_mm,z_mm,normal_x,normal_y,normal_z,penetration_mm,weight,normal_force_n\n",
    );
    for (i, pose) in poses.iter().enumerate() {
        let mut model = ContactModel::new(contact.clone());
        for p in model.points(scene, pose) {
            let _ = writeln!(
                out,
                "{i},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
                p.part,
                p.point.x,
                p.point.y,
                p.point.z,
                p.normal.x,
                p.normal.y,
                p.normal.z,
                p.penetration_mm,
                p.weight,
                k * p.penetration_mm * p.weight
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use pegrl::sim::geometry::GeometryConfig;

    #[test]
    fn the_mjcf_holds_every_part_and_the_stiffness() {
        let g = GeometryConfig::default();
        let scene = Scene::new(&g);
        let contact = ContactConfig { stiffness_n_per_mm: 20.0, ..Default::default() };
        let text = mjcf(&scene, &contact, 0.15);
        assert_eq!(text.matches("type=\"box\"").count(), g.wall_staves + 1);
        assert!(text.contains("name=\"stave23\"") && text.contains("name=\"floor\""));
        // k = 20 000 N/m × (1 − 0.95) / 0.15 kg.
        let k = 20e3 * (1.0 - IMPEDANCE) / 0.15;
        assert!(text.contains(&format!("solref=\"{:?} ", -k)), "{text}");
        assert!(text.contains("data=\"20.0\""));
    }

    #[test]
    fn a_pose_that_is_not_a_rotation_is_refused_with_its_line() {
        let tmp = tempfile::TempDir::new().unwrap();
        let path = tmp.path().join("p.csv");
        std::fs::write(
            &path,
            format!("{}\n0,0,-5,1,0,0,0\n0,0,-5,1,0.1,0,0\n", POSE_COLUMNS.join(",")),
        )
        .unwrap();
        let e = read_poses(&path).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("unit quaternion"), "{e}");
        std::fs::write(&path, "x,y\n1,2\n").unwrap();
        let e = read_poses(&path).unwrap_err().to_string();
        assert!(e.contains("header must be tip_x_mm"), "{e}");
        std::fs::write(&path, format!("{}\n0,nan,-5,1,0,0,0\n", POSE_COLUMNS.join(","))).unwrap();
        let e = read_poses(&path).unwrap_err().to_string();
        assert!(e.contains("line 2, tip_y_mm"), "{e}");
    }
}
