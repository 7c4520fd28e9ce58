//! SARSA(λ) end to end on a problem whose answer is known: the 6-state chain of
//! [`support::Chain`], whose optimal policy is "right" everywhere, reaching the goal from
//! state 0 in 5 steps.

mod support;

use pegrl::agents::sarsa::{QTable, Sarsa, SarsaConfig};
use pegrl::env::Agent;
use pegrl::env::runner::run_episode;
use pegrl::error::Error;
use pegrl::seeding::{self, Stream};
use std::path::Path;
use support::{Chain, GOAL, N_STATES};

const EPISODES: usize = 300;

/// What one training episode did.
struct Episode {
    actions: Vec<usize>,
    terminated: bool,
}

/// One episode through the crate's episode loop.
fn episode(agent: &mut Sarsa, env: &mut Chain, seed: u64, learn: bool) -> Episode {
    let steps = run_episode(env, agent, seed, learn).expect("SARSA picks one of the 2 actions");
    let terminated = steps.last().is_some_and(|s| s.terminated);
    Episode { actions: steps.into_iter().map(|s| s.info).collect(), terminated }
}

/// Train with Table 1's hyper-parameters; returns the learner and every episode.
fn train(run_seed: u64, episodes: usize) -> (Sarsa, Vec<Episode>) {
    let config = SarsaConfig::default();
    config.validate("<defaults>").unwrap();
    let mut agent = Sarsa::new(N_STATES, 2, config, run_seed).unwrap();
    let mut env = Chain::new();
    let history = (0..episodes as u64)
        .map(|k| {
            let seed = seeding::derive(run_seed, Stream::InitialPose, k);
            episode(&mut agent, &mut env, seed, true)
        })
        .collect();
    (agent, history)
}

/// Greedy rollout from `start`: the number of steps to the goal, if it is reached.
fn greedy_steps(agent: &mut Sarsa, start: usize) -> Option<usize> {
    let rollout = episode(agent, &mut Chain::starting_at(start), 0, false);
    rollout.terminated.then_some(rollout.actions.len())
}

fn bits(table: &QTable) -> Vec<u64> {
    table.values().iter().map(|q| q.to_bits()).collect()
}

/// The greedy policy is "right" in every non-terminal state.
fn is_optimal(agent: &Sarsa) -> bool {
    (0..GOAL).all(|s| agent.greedy(s) == 1)
}

#[test]
fn table_1_learns_the_optimal_policy_of_the_chain() {
    for run_seed in [1, 2, 3] {
        let (mut agent, history) = train(run_seed, EPISODES);
        for s in 0..GOAL {
            let row = agent.table().row(s).to_vec();
            assert_eq!(
                agent.greedy(s),
                1,
                "seed {run_seed}: state {s} is not greedy-right: {row:?}"
            );
        }
        for start in 0..GOAL {
            assert_eq!(greedy_steps(&mut agent, start), Some(GOAL - start), "seed {run_seed}");
        }
        // Late training episodes reach the goal too (ε = 0.05 only rarely costs a detour).
        let late = &history[EPISODES - 50..];
        assert!(late.iter().all(|e| e.terminated), "seed {run_seed}: a late episode timed out");
    }
}

/// Table 1's α = 0.95 with the paper's λ-only accumulating traces is not a stable
/// combination: a pair revisited within an episode collects a trace well above 1, so
/// α·e > 1 and the update overshoots. On this chain some seeds blow Q up by many orders of
/// magnitude and the greedy policy keeps flipping. The rate below is what the paper's form
/// achieves here; the test would fail if the update lost its direction or its credit
/// assignment (a random table is optimal in 1 of 32 cases). docs/measurements.md records
/// the note ("SARSA(λ) with Table 1's α = 0.95 is not stable").
#[test]
fn table_1_success_rate_over_many_seeds() {
    let optimal = (0..100).filter(|&seed| is_optimal(&train(seed, EPISODES).0)).count();
    println!(
        "Table 1 SARSA(λ) on the chain: optimal greedy policy after {EPISODES} episodes in {optimal}/100 seeds"
    );
    assert!(optimal >= 80, "only {optimal}/100 seeds learned the optimal policy");
}

/// Without ε, once the policy is "right" the learner only walks the chain forward, and
/// SARSA(λ) must settle on the Bellman values of that policy, Q(s, right) = −(1 − γ^k)/(1 − γ)
/// with k = 5 − s steps to go: this checks γ, the bootstrap from s′ and the absence of a
/// bootstrap at the terminal state, not only the ordering of the values.
#[test]
fn without_exploration_q_settles_on_the_bellman_values() {
    let config = SarsaConfig { epsilon: 0.0, ..SarsaConfig::default() };
    let gamma = config.gamma;
    let mut settled = 0;
    for run_seed in 0..20 {
        let mut agent = Sarsa::new(N_STATES, 2, config.clone(), run_seed).unwrap();
        let mut env = Chain::new();
        for k in 0..EPISODES as u64 {
            episode(&mut agent, &mut env, seeding::derive(run_seed, Stream::InitialPose, k), true);
        }
        let exact = |s: usize| -(1.0 - gamma.powi((GOAL - s) as i32)) / (1.0 - gamma);
        if (0..GOAL).all(|s| (agent.table().get(s, 1) - exact(s)).abs() < 1e-9)
            && is_optimal(&agent)
        {
            settled += 1;
        }
    }
    println!("ε = 0: Q(s, right) within 1e-9 of the Bellman values in {settled}/20 seeds");
    assert!(settled >= 16, "only {settled}/20 seeds settled on the Bellman values");
}

#[test]
fn same_seed_same_table_different_seed_different_exploration() {
    let (a, history_a) = train(42, 60);
    let (b, history_b) = train(42, 60);
    assert_eq!(bits(a.table()), bits(b.table()));
    let actions = |h: &[Episode]| h.iter().flat_map(|e| e.actions.clone()).collect::<Vec<_>>();
    assert_eq!(actions(&history_a), actions(&history_b));

    let (c, history_c) = train(43, 60);
    assert_ne!(actions(&history_a), actions(&history_c));
    assert_ne!(bits(a.table()), bits(c.table()));

    // The exploration sequence itself (not only the start states, which also follow the
    // seed) depends on the seed: the same fixed state, different ε-greedy draws.
    let config = SarsaConfig { epsilon: 0.5, ..SarsaConfig::default() };
    let draws = |seed| {
        let mut agent = Sarsa::new(1, 5, config.clone(), seed).unwrap();
        (0..64).map(|_| agent.epsilon_greedy(0)).collect::<Vec<_>>()
    };
    assert_eq!(draws(7), draws(7));
    assert_ne!(draws(7), draws(8));
}

#[test]
fn greedy_acting_is_deterministic_and_changes_nothing() {
    let (mut agent, _) = train(5, 40);
    let before = bits(agent.table());
    let mut reference = agent.clone();
    let first =
        (0..N_STATES).map(|s| Agent::<Chain>::act(&mut agent, &s, false)).collect::<Vec<_>>();
    for _ in 0..100 {
        for (s, &action) in first.iter().enumerate() {
            assert_eq!(Agent::<Chain>::act(&mut agent, &s, false), action);
            assert_eq!(action, agent.greedy(s));
        }
    }
    assert_eq!(bits(agent.table()), before);
    // Greedy acting draws nothing from the exploration stream either.
    for _ in 0..50 {
        assert_eq!(agent.epsilon_greedy(2), reference.epsilon_greedy(2));
    }

    // A whole evaluation episode (act with explore = false, no learn) leaves the table alone.
    let mut env = Chain::new();
    let before = bits(agent.table());
    let first_run = episode(&mut agent, &mut env, 9, false);
    assert_eq!(bits(agent.table()), before);
    let again = episode(&mut agent, &mut env, 9, false);
    assert_eq!(first_run.actions, again.actions);

    // Ties in evaluation go to the lowest index.
    let mut fresh = Sarsa::new(3, 4, SarsaConfig::default(), 1).unwrap();
    assert!((0..3).all(|s| Agent::<Chain>::act(&mut fresh, &s, false) == 0));
}

#[test]
fn save_load_round_trips_bit_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.qtable");
    let (agent, _) = train(9, 30);
    let labels = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let mut table = QTable::with_labels(
        labels(&["5", "10", "15", "22", "26", "28"]),
        labels(&["left", "right"]),
    )
    .unwrap();
    for s in 0..N_STATES {
        for a in 0..2 {
            table.set(s, a, agent.table().get(s, a));
        }
    }
    // Values that a lossy decimal format would spoil.
    let awkward = [-0.0, 0.1 + 0.2, 5e-324, f64::MIN_POSITIVE, f64::MAX, -1.0 / 3.0];
    for (i, q) in awkward.into_iter().enumerate() {
        table.set(i, i % 2, q);
    }
    table.set_meta("experiment", "sarsa").unwrap();
    table.set_meta("note", "chain test, 30 episodes").unwrap();
    table.save(&path).unwrap();
    let loaded = QTable::load(&path).unwrap();
    assert_eq!(bits(&loaded), bits(&table));
    assert_eq!(loaded, table);
    assert_eq!(loaded.state_labels(), table.state_labels());
    assert_eq!(loaded.action_labels(), ["left", "right"]);
    assert_eq!(loaded.meta_value("note"), Some("chain test, 30 episodes"));
    // Saving the loaded table reproduces the file byte for byte.
    let again = dir.path().join("again.qtable");
    loaded.save(&again).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap());
    // No temporary file is left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);

    // A loaded table drives a learner that acts like the saved one.
    let mut resumed = Sarsa::from_table(loaded, SarsaConfig::default(), 9);
    for s in 0..N_STATES {
        assert_eq!(resumed.greedy(s), table.greedy(s));
        assert_eq!(Agent::<Chain>::act(&mut resumed, &s, false), table.greedy(s));
    }
}

/// The message of a format error, asserting the variant.
fn format_error(text: &str) -> String {
    match QTable::parse(text, Path::new("bad.qtable")) {
        Err(e @ Error::Format { .. }) => e.to_string(),
        other => panic!("expected a format error for {text:?}, got {other:?}"),
    }
}

#[test]
fn malformed_files_name_the_file_and_the_field() {
    let good = r#"{
  "format": "pegrl-qtable",
  "version": 2,
  "meta": { "experiment": "sarsa" },
  "state_labels": ["5", "10"],
  "action_labels": ["0.1", "1", "4"],
  "q": [[0.0, -1.5, 2.0], [1.0, 2.0, 3.0]]
}
"#;
    QTable::parse(good, Path::new("good")).unwrap();
    let cases: &[(&str, &str, &str)] = &[
        ("\"version\": 2", "\"version\": 3", "field `version`: pegrl-qtable version 3"),
        ("\"version\": 2", "\"version\": \"2\"", "field `version`"),
        ("\"format\": \"pegrl-qtable\"", "\"format\": \"qtable\"", "field `format`"),
        ("\"state_labels\": [\"5\", \"10\"]", "\"state_labels\": []", "field `state_labels`"),
        ("[\"5\", \"10\"]", "[\"5\", \"\"]", "field `state_labels[1]`"),
        ("[\"0.1\", \"1\", \"4\"]", "[\"0.1\", \"1 4\"]", "field `action_labels[1]`"),
        ("[0.0, -1.5, 2.0]", "[0.0, -1.5]", "field `q[0]`: 2 values for 3 action labels"),
        ("[0.0, -1.5, 2.0]", "[0.0, -1.5, 2.0, 4.0]", "field `q[0]`: 4 values for 3"),
        (", [1.0, 2.0, 3.0]", "", "field `q`: 1 rows for 2 state labels"),
        ("[1.0, 2.0, 3.0]", "[1.0, NaN, 3.0]", "expected value at line 7"),
        ("[1.0, 2.0, 3.0]", "[1.0, 2.0, 1e400]", "number out of range at line 7"),
        ("[1.0, 2.0, 3.0]", "[1.0, \"2,0\", 3.0]", "invalid type: string \"2,0\", expected f64"),
        ("\"meta\": { \"experiment\": \"sarsa\" }", "\"meta\": 3", "invalid type: integer `3`"),
        ("\"q\":", "\"values\":", "unknown field `values`"),
        (",\n  \"q\": [[0.0, -1.5, 2.0], [1.0, 2.0, 3.0]]\n", "\n", "missing field `q`"),
    ];
    for (from, to, want) in cases {
        assert!(good.contains(from), "{from}");
        let message = format_error(&good.replacen(from, to, 1));
        assert!(message.starts_with("bad.qtable: "), "{message}");
        assert!(message.contains(want), "for `{to}`: got `{message}`, want `{want}`");
    }
    // Duplicate metadata, an empty file, a version-1 text file, another kind of policy.
    let twice = good.replacen("\"experiment\": \"sarsa\"", "\"a\": \"1\", \"a\": \"2\"", 1);
    assert!(format_error(&twice).contains("field `meta`: key `a` appears twice"));
    assert!(format_error("").contains("bad.qtable: the file is empty, not a pegrl-qtable file"));
    let v1 = "# pegrl Q-table v1\nstates 2\nactions 3\n";
    assert!(format_error(v1).contains("is the old `# pegrl Q-table` text format"));
    let actor = r#"{"format": "pegrl-ddpg-actor", "version": 2}"#;
    assert!(format_error(actor).contains("\"pegrl-ddpg-actor\" is not pegrl-qtable"));
}

#[test]
fn missing_file_is_an_io_error_and_diverged_tables_are_not_saved() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.qtable");
    match QTable::load(&missing) {
        Err(Error::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    let mut table = QTable::new(2, 2).unwrap();
    table.set(1, 0, f64::NAN);
    let path = dir.path().join("nan.qtable");
    let message = table.save(&path).unwrap_err().to_string();
    assert!(message.contains("Q(state 1, action 0) = NaN is not finite"), "{message}");
    assert!(!path.exists());
}
