use pegrl::env::Environment;
use pegrl::env::peg::{PegAction, PegEnvConfig, PegInHole};
fn main() {
    let mut config = PegEnvConfig::default();
    config.contact.stiffness_n_per_mm = 20.0;
    let mut env = PegInHole::new(config, 3).unwrap();
    env.record_cycles(true);
    let (mut free, mut contact, mut steps) = (0usize, 0usize, 0usize);
    let (mut still, mut moving) = (0usize, 0usize);
    for ep in 0..20u64 {
        env.reset(env.episode_seed(ep));
        loop {
            let s = env.step(&PegAction::uniform(1.0)).unwrap();
            steps += 1;
            for c in env.take_trace() {
                if c.contact_points == 0 { free += 1 } else { contact += 1 }
                if c.robot_velocity.iter().all(|v| v.abs() < 1e-9) { still += 1 } else { moving += 1 }
            }
            if s.terminated || s.truncated { break; }
        }
    }
    println!("steps {steps} free {free} contact {contact} still {still} moving {moving} cycles/step {}", (free+contact)/steps);
}
