//! The cost of one episode of each controller on the default, single-threaded: median, p99
//! and the largest, over N episodes each (default 50) of the evaluation starts (run seed
//! 1 000 000). Saved policies are trained first on the default (position, SARSA: their
//! experiments' 30 episodes; DDPG: 50), and evaluated greedily as `pegrl eval` does.
//!
//!     cargo run --release --example bench_episodes [-- N]

use pegrl::config::kind::ExperimentKind;
use pegrl::config::{ExperimentConfig, overlay};
use pegrl::experiment;
use pegrl::store::Policy;
use std::time::Instant;

fn config(kind: ExperimentKind, episodes: usize) -> ExperimentConfig {
    let mut cfg = overlay::resolve(Some(kind), None).unwrap();
    cfg.run.episodes = episodes;
    cfg.run.seed = pegrl::config::EVAL_SEED;
    cfg
}

/// Seconds per episode of `cfg`'s run, or of `policy`'s evaluation under it.
fn times(cfg: &ExperimentConfig, policy: Option<&Policy>) -> Vec<f64> {
    let mut times = Vec::new();
    let mut last = Instant::now();
    let mut progress = |_: usize, _: usize| {
        let now = Instant::now();
        times.push((now - last).as_secs_f64());
        last = now;
    };
    match policy {
        Some(p) => experiment::evaluate(cfg, p, &mut progress).map(|_| ()),
        None => experiment::run(cfg, &mut progress).map(|_| ()),
    }
    .unwrap();
    times
}

fn main() {
    let n: usize = std::env::args().nth(1).map_or(50, |s| s.parse().expect("a number of episodes"));
    let trained = |kind: ExperimentKind| {
        let mut cfg = overlay::resolve(Some(kind), None).unwrap();
        cfg.run.seed = 7;
        experiment::run(&cfg, &mut |_, _| {}).unwrap().policy.unwrap()
    };
    let mut cases: Vec<(&str, ExperimentConfig, Option<Policy>)> = Vec::new();
    for k in [0.1, 1.0, 4.0] {
        let mut cfg = config(ExperimentKind::Constant, n);
        cfg.constant.stiffness = [k; 3];
        cases.push((
            if k == 0.1 {
                "K = 0.1"
            } else if k == 1.0 {
                "K = 1"
            } else {
                "K = 4"
            },
            cfg,
            None,
        ));
    }
    cases.push(("fuzzy", config(ExperimentKind::Fuzzy, n), None));
    for (label, kind) in [
        ("position (saved)", ExperimentKind::Position),
        ("SARSA (saved)", ExperimentKind::Sarsa),
        ("DDPG (saved)", ExperimentKind::Ddpg),
    ] {
        cases.push((label, config(kind, n), Some(trained(kind))));
    }
    println!(
        "| controller | episodes | median (ms) | p99 (ms) | largest (ms) | largest / median |"
    );
    println!("|---|---|---|---|---|---|");
    for (label, cfg, policy) in &cases {
        let mut t = times(cfg, policy.as_ref());
        t.sort_by(f64::total_cmp);
        let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize] * 1e3;
        let (median, p99, max) = (at(0.5), at(0.99), t[t.len() - 1] * 1e3);
        println!(
            "| {label} | {} | {median:.1} | {p99:.1} | {max:.1} | {:.1} |",
            t.len(),
            max / median
        );
    }
}
