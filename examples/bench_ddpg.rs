//! Time one DDPG update at the paper's sizes: batch 50, 8 observations, 3 actions, 64×64
//! hidden layers, memory 300.
//!
//! `cargo run --release --example bench_ddpg [updates]` prints the median and the 10th/90th
//! percentiles in µs per update (sampling, critic step, actor step, target update).

use pegrl::ddpg::{Ddpg, DdpgConfig};
use pegrl::seeding::{self, Stream};
use rand::RngExt;
use std::time::Instant;

fn main() {
    let updates: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let config = DdpgConfig::default();
    let (obs_dim, low, high) = (8, [0.1; 3], [4.0; 3]);
    let mut agent = match Ddpg::new(obs_dim, &low, &high, &config, 1) {
        Ok(agent) => agent,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let mut rng = seeding::rng(1, Stream::InitialPose, 0);
    for _ in 0..config.memory_size {
        let s: Vec<f64> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s2: Vec<f64> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f64> = (0..3).map(|_| rng.random_range(0.1..4.0)).collect();
        let r = -rng.random_range(0.0..1.0);
        agent.remember(&s, &a, r, &s2, rng.random_range(0.0..1.0) < 0.05);
    }
    for _ in 0..500 {
        agent.update();
    }
    let mut times = Vec::with_capacity(updates);
    let mut checksum = 0.0;
    for _ in 0..updates {
        let start = Instant::now();
        let stats = agent.update();
        times.push(start.elapsed().as_secs_f64() * 1e6);
        checksum += stats.critic_loss;
    }
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!(
        "DDPG update (batch {}, obs {obs_dim}, action 3, hidden {:?}/{:?}), {updates} updates:",
        config.batch_size, config.actor_hidden, config.critic_hidden
    );
    println!("  median {:.1} µs   p10 {:.1} µs   p90 {:.1} µs", q(0.5), q(0.1), q(0.9));
    println!(
        "  (mean critic loss {:.3e}, printed so the work is not optimised away)",
        checksum / updates as f64
    );
}
