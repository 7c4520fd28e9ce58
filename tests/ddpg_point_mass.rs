//! DDPG on a task with a known optimum: the 1-D point mass of [`support::PointMass`],
//! x_{t+1} = x_t + u_t, u ∈ [−1, 1], reward −|x_{t+1}|, 10 steps per episode (the limit
//! truncates, so it bootstraps), scored by `support::optimum` against its optimal policy
//! u = clip(−x, −1, 1). `tests/ddpg_optimum.rs` checks Table 2 itself at the paper's budget.

mod support;

use pegrl::agents::ddpg::{ACTOR_FILE, Actor, Ddpg, DdpgConfig};
use pegrl::env::Agent;
use pegrl::env::runner::run_episode;
use support::optimum::{self, KnownOptimum};
use support::{HORIZON, PointMass};

/// Mean greedy return over the evaluation starts.
fn evaluate<A: Agent<PointMass>>(agent: &mut A) -> f64 {
    optimum::evaluate::<PointMass, A>(agent).0
}

/// Table 2 except τ (1 → 0.05) and a slower noise decay with a floor, chosen when Table 2
/// as is failed here (docs/measurements.md, "DDPG's τ on the point mass"). With the
/// initialisation of issue 27 this config ends 300 episodes within 10 % of the optimum on
/// seeds 1–10 (saved actor, median 0.5 %), and Table 2 as is ends 100 episodes within 10 %
/// on 38 of 40 seeds (docs/learners.md, "DDPG against a known optimum").
fn test_config() -> DdpgConfig {
    DdpgConfig {
        target_update_rate: 0.05,
        noise_sigma0: 0.3,
        noise_decay: 0.99,
        noise_sigma_min: 0.05,
        ..DdpgConfig::default()
    }
}

#[test]
fn greedy_return_is_within_ten_percent_of_optimal() {
    let cases = PointMass::evaluation();
    let optimal = cases.iter().map(|(_, best)| best).sum::<f64>() / cases.len() as f64;
    assert!((optimal - (-3.75)).abs() < 1e-12, "optimum {optimal}");

    let config = test_config();
    let mut env = PointMass::new();
    let mut agent = Ddpg::for_env(&env, &config, 7).unwrap();
    // The episode loop ends every episode, and a DDPG learner's end of episode decays its
    // exploration noise: evaluating a copy keeps the training below as it would be without
    // this look at the untrained policy.
    let untrained = evaluate(&mut agent.clone());
    for e in 0..300 {
        run_episode(&mut env, &mut agent, e, true).expect("the actor's box is the action space");
    }
    assert_eq!(agent.updates(), 300 * HORIZON as u64 - config.learning_starts as u64 + 1);

    // Evaluation leaves every network as it was.
    let before = [
        agent.actor_network().clone(),
        agent.critic_network().clone(),
        agent.target_actor_network().clone(),
        agent.target_critic_network().clone(),
    ];
    let trained = evaluate(&mut agent);
    assert_eq!(evaluate(&mut agent), trained);
    let after = [
        agent.actor_network(),
        agent.critic_network(),
        agent.target_actor_network(),
        agent.target_critic_network(),
    ];
    assert!(before.iter().zip(after).all(|(b, a)| b == a));

    eprintln!(
        "greedy return: untrained {untrained:.3}, trained {trained:.3}, optimal {optimal:.3}"
    );
    assert!(
        trained >= 1.1 * optimal,
        "greedy return {trained:.3} is not within 10 % of the optimum {optimal:.3} \
         (untrained {untrained:.3})"
    );

    // The saved actor (the moving average of the trained one) alone, as `eval` runs it:
    // the same network as the learner's deployed policy, and also near the optimum.
    let dir = tempfile::tempdir().unwrap();
    agent.save(dir.path()).unwrap();
    let mut actor = Actor::load(&dir.path().join(ACTOR_FILE)).unwrap();
    assert_eq!(actor, agent.actor());
    let saved = evaluate(&mut actor);
    eprintln!("saved (averaged) actor: return {saved:.3}");
    assert!(saved >= 1.1 * optimal, "saved actor {saved:.3}, optimum {optimal:.3}");
}
