use parry3d_f64::math::{Rot3, Vector};
use pegrl::env::Environment;
use pegrl::env::peg::{PegAction, PegEnvConfig, PegInHole};
use pegrl::sim::geometry::PegPose;
fn main() {
    let mut config = PegEnvConfig::default();
    config.contact.stiffness_n_per_mm = 20.0;
    config.control.desired_force_n = 0.0;
    config.contact.friction = 0.0;
    config.control.rotation.stiffness = std::env::args().nth(1).map_or(1.0, |s| s.parse().unwrap());
    let tilt = 3f64.to_radians();
    let tip = Vector::new(6.5 - 5.0 * tilt.cos(), 0.0, -10.0);
    let mut env = PegInHole::new(config, 3).unwrap();
    env.set_pose(PegPose { tip, rotation: Rot3::from_rotation_y(-tilt) });
    env.record_cycles(true);
    let step = env.step(&PegAction::PositionX { dx_mm: 1.0 }).unwrap();
    let tr = env.take_trace();
    let mut peak = (0.0, 0);
    for (i, c) in tr.iter().enumerate() { let f = c.force_n[0].abs(); if f > peak.0 { peak = (f, i); } }
    println!("{:?} max {}", step.info.contact.force, step.info.max_force_n);
    for c in tr.iter().skip(peak.1.saturating_sub(20)).step_by(5).take(60) {
        println!("{:.4} F {:8.3} {:8.3} {:8.3} cmd {:?} robot {:?} pts {}", c.time_s, c.force_n[0], c.force_n[1], c.force_n[2], c.command.map(|x| (x*1e4).round()/1e4), c.robot.map(|x| (x*1e5).round()/1e5), c.contact_points);
    }
}
