//! DDPG as `DdpgConfig::default()` has it (Table 2 and our choices for what it leaves open)
//! on the two tasks of known optimum of `tests/support/optimum.rs`, over fixed seeds: the
//! guard of issue 27's gap. With the networks drawn He-uniform with zero biases (pegrl's
//! initialisation before issue 27, `init = "he"`), pegrl's DDPG ended further from the optimum
//! than Stable-Baselines3's with the same settings; drawn as Lillicrap et al. and PyTorch draw
//! them (`init = "fan-in"`), it does not (docs/learners.md, "DDPG against a known optimum").
//!
//! The bounds sit between the two initialisations as measured on these seeds
//! (`cargo run --release --example bench_ddpg_optimum`, docs/measurements.md):
//!
//! | task, episodes, seeds 0–19 | fan-in (the default) | he (before) |
//! |---|---|---|
//! | point mass, 50: saved actor, median gap | 12.7 % | 16.8 % |
//! | point mass, 50: saved actor within 10 % | 8 of 20 | 1 of 20 |
//! | point mass, 50: last actor within 10 % | 12 of 20 | 2 of 20 |
//! | LQR, 100: saved actor, median gap | 9.8 % | 17.3 % |
//! | LQR, 100: saved actor within 10 % | 10 of 20 | 4 of 20 |

mod support;

use pegrl::agents::ddpg::{Ddpg, DdpgConfig};
use pegrl::env::runner::run_episode;
use support::optimum::{KnownOptimum, evaluate, gap, reset_seed};
use support::{PointMass, Regulator};

const SEEDS: u64 = 20;

/// The gaps of the saved (averaged) and of the last actor of each seed after `episodes`
/// training episodes at the default config.
fn gaps<E: KnownOptimum>(episodes: u64) -> (Vec<f64>, Vec<f64>) {
    let config = DdpgConfig::default();
    let (mut saved, mut last) = (Vec::new(), Vec::new());
    for seed in 0..SEEDS {
        let mut env = E::training();
        let mut agent = Ddpg::for_env(&env, &config, seed).unwrap();
        for episode in 1..=episodes {
            run_episode(&mut env, &mut agent, reset_seed(seed, episode), true).unwrap();
        }
        let (score, optimal) = evaluate::<E, _>(&mut agent.actor());
        saved.push(gap(score, optimal));
        let (score, optimal) = evaluate::<E, _>(&mut agent.clone());
        last.push(gap(score, optimal));
    }
    (saved, last)
}

fn median(gaps: &[f64]) -> f64 {
    let mut g = gaps.to_vec();
    g.sort_by(f64::total_cmp);
    0.5 * (g[g.len() / 2 - 1] + g[g.len() / 2])
}

fn within_ten_percent(gaps: &[f64]) -> usize {
    gaps.iter().filter(|&&g| g <= 0.10).count()
}

#[test]
fn point_mass_at_the_papers_fifty_episodes() {
    let (saved, last) = gaps::<PointMass>(50);
    let show = |g: &[f64]| g.iter().map(|g| format!("{:.1}", 100.0 * g)).collect::<Vec<_>>();
    eprintln!("gaps, %: saved {:?}\nlast {:?}", show(&saved), show(&last));
    assert!(median(&saved) <= 0.15, "saved actors' median gap {:.3}", median(&saved));
    assert!(within_ten_percent(&saved) >= 5, "saved actors within 10 %: {:?}", show(&saved));
    assert!(within_ten_percent(&last) >= 9, "last actors within 10 %: {:?}", show(&last));
}

#[test]
fn lqr_at_one_hundred_episodes() {
    let (saved, _) = gaps::<Regulator>(100);
    let show = |g: &[f64]| g.iter().map(|g| format!("{:.1}", 100.0 * g)).collect::<Vec<_>>();
    eprintln!("gaps, %: saved {:?}", show(&saved));
    assert!(median(&saved) <= 0.13, "saved actors' median gap {:.3}", median(&saved));
    assert!(within_ten_percent(&saved) >= 8, "saved actors within 10 %: {:?}", show(&saved));
}
