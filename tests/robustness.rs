//! `pegrl robustness` end to end on a tiny reproduction (1 seed, 2 training episodes, a
//! one-constant sweep, 3 episodes per evaluation): the conditions reach the simulator,
//! every method starts from the same poses, a broken policy fails `check`, bad input is
//! refused with a message naming it.

use pegrl::agents::sarsa::QTable;
use pegrl::config::ExperimentConfig;
use pegrl::experiment::robustness::CONDITIONS;
use pegrl::store::manifest;
use std::path::{Path, PathBuf};
use std::process::Output;

mod cli_support;
use cli_support::{fails, ok, pegrl, s, text, tiny_reproduction};

/// The discrete action set of the tiny reproduction: Table 1's K = 1 and a stiffness so
/// high that the admittance hardly moves the peg, so that a saved policy forced to it is a
/// broken one that the configuration still accepts.
const ACTIONS: [&str; 2] = ["1", "1000"];

/// [`tiny_reproduction`] with SARSA's actions [`ACTIONS`], whose sweep of the single
/// constant K = 1 is then the best constant.
fn reproduction_with_actions(root: &Path) -> PathBuf {
    let dir = root.join("rep");
    let overlay = root.join("actions.toml");
    // At most 12 adjustment steps: K = 1 succeeds in about 8 on the default, and the
    // 100-episode tables of the check below stay cheap.
    let text = format!(
        "[task]\nmax_steps = 12\n[discrete]\nstiffness_actions = [{}]\n",
        ACTIONS.join(", ")
    );
    std::fs::write(&overlay, text).unwrap();
    tiny_reproduction(root, &dir, &["--config", s(&overlay)]);
    assert!(!dir.join("robustness").exists(), "--no-robustness made a table");
    dir
}

/// Replace the SARSA run's saved policy by one whose greedy action is the stiffness `k` (one
/// of [`ACTIONS`]) on every axis in every state.
fn force_sarsa(dir: &Path, k: &str) {
    let bins = ["5", "10", "15", "22", "26", "28", "30"].map(String::from).to_vec();
    let actions = ACTIONS.map(String::from).to_vec();
    let mut table = QTable::with_labels(bins, actions).unwrap();
    let chosen = ACTIONS.iter().position(|a| *a == k).expect("k is one of ACTIONS");
    for state in 0..table.n_states() {
        table.set(state, chosen, 1.0);
    }
    table.set_meta("experiment", "sarsa").unwrap();
    let run = dir.join("sarsa").join("seed-1");
    let policy = run.join("policy.qtable");
    table.save(&policy).unwrap();
    // The run's manifest is written again for the new policy, as if it had been trained so:
    // an edited file under the old manifest is a damaged run, which compare and check refuse.
    let sha = manifest::sha256_hex(&std::fs::read(&policy).unwrap());
    manifest::write(&run, pegrl::store::layout::FolderKind::Run, Some(sha)).unwrap();
}

fn robustness(root: &Path, dir: &Path) -> String {
    ok(pegrl(root, &["robustness", s(dir), "--episodes", "3"]), "robustness")
}

/// `pegrl robustness` with the default evaluation's episodes, what `check` holds to bounds.
fn robustness_default(root: &Path, dir: &Path) -> String {
    ok(pegrl(root, &["robustness", s(dir)]), "robustness")
}

/// The options of [`reproduction_with_actions`], for `unfinished_reproduction`.
fn tiny_options(root: &Path) -> pegrl::experiment::reproduce::ReproduceOptions {
    let mut opts = pegrl::experiment::reproduce::ReproduceOptions::new(root.join("rep"));
    opts.seeds = 1;
    opts.episodes = Some(2);
    opts.sweep_grid = Some(vec![1.0]);
    opts.overlay = Some(root.join("actions.toml"));
    opts
}

fn eval_dir(dir: &Path, key: &str, method: &str) -> PathBuf {
    let d = dir.join("robustness").join(key).join(method);
    if matches!(method, "sarsa" | "ddpg") { d.join("seed-1") } else { d }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn conditions_reach_the_simulator_and_every_method_sees_the_same_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = reproduction_with_actions(tmp.path());
    // SARSA forced to K = 1 on every axis is the best constant (1, 1, 1): at every level
    // its episodes must be the constant's, bit for bit, which they are only if both start
    // from the same poses with the same calibration under the same physics.
    force_sarsa(&dir, "1");
    let out = robustness(tmp.path(), &dir);
    assert!(out.contains("robustness: 64 evaluations"), "{out}");
    let root = dir.join("robustness");
    for f in ["robustness.csv", "robustness.md", "robustness.png", "robustness.svg"] {
        assert!(root.join(f).is_file(), "{f} missing");
    }
    let mut outcomes = std::collections::BTreeSet::new();
    for c in &CONDITIONS {
        let key = c.key();
        let configs: Vec<ExperimentConfig> = ["sarsa", "ddpg", "fuzzy", "constant"]
            .iter()
            .map(|m| {
                let d = eval_dir(&dir, &key, m);
                // A real manifest, naming the evaluated policy for the learners.
                let done =
                    manifest::manifest(&d).unwrap_or_else(|| panic!("{key} {m}: no manifest"));
                assert_eq!(done.kind, pegrl::store::layout::FolderKind::Evaluation, "{key} {m}");
                assert_eq!(
                    done.policy_sha256.is_some(),
                    matches!(*m, "sarsa" | "ddpg"),
                    "{key} {m}"
                );
                assert!(done.files.iter().any(|f| f.path == "episodes.csv"), "{key} {m}");
                ExperimentConfig::load(&d.join("config.toml")).unwrap()
            })
            .collect();
        for cfg in &configs {
            assert_eq!(cfg.env_config(), configs[0].env_config(), "{key}: physics differ");
            assert_eq!((cfg.run.seed, cfg.run.episodes), (1_000_000, 3), "{key}");
        }
        let cfg = &configs[0];
        match key.as_str() {
            "tilt_10_15" => assert_eq!(cfg.task.tilt_deg, [10.0, 15.0]),
            "offset_1.5_2" => assert_eq!(cfg.task.offset_mm, [1.5, 2.0]),
            "friction_0.2" => assert_eq!(cfg.contact.friction, 0.2),
            "bias_0.5" => assert_eq!(cfg.sensor.residual_bias_force_n, [0.5; 3]),
            "clearance_1" => {
                assert_eq!(cfg.geometry.hole_diameter_mm, 11.0);
                assert_eq!(cfg.task.offset_mm, [0.0, 0.5]);
            }
            _ => {}
        }
        let sarsa = read(&eval_dir(&dir, &key, "sarsa").join("episodes.csv"));
        let constant = read(&eval_dir(&dir, &key, "constant").join("episodes.csv"));
        assert_eq!(sarsa, constant, "{key}: SARSA at K = 1 is not the constant K = 1");
        outcomes.insert(constant);
    }
    // The levels change what happens: 16 conditions, of which 4 training levels repeat the
    // training condition, leave 12 distinct configurations.
    assert!(outcomes.len() >= 10, "only {} distinct outcomes over the levels", outcomes.len());
    let training = read(&eval_dir(&dir, "training", "constant").join("episodes.csv"));
    for key in ["tilt_10_15", "bias_0.5", "friction_0.2", "clearance_1", "offset_1.5_2"] {
        let shifted = read(&eval_dir(&dir, key, "constant").join("episodes.csv"));
        assert_ne!(shifted, training, "{key} changed nothing");
    }
    let md = read(&root.join("robustness.md"));
    for needle in ["§3.3", "§3.4", "§3.5", "Rule:", "best constant (1, 1, 1)"] {
        assert!(md.contains(needle), "{needle} missing from robustness.md:\n{md}");
    }
    // 1 seed × 3 episodes: no verdict, and the intervals are over episodes for everyone.
    assert_eq!(md.matches("**cannot be judged (").count(), 3, "{md}");
    assert!(!out.contains("claim: holds") && !out.contains("claim: does not hold"), "{out}");
    assert!(
        md.contains("over the episodes of one evaluation for sarsa, ddpg, fuzzy, constant")
            && !md.contains("over the seeds"),
        "{md}"
    );
    let table = manifest::manifest(&root).expect("robustness/ has its manifest");
    let mut listed: Vec<&str> = table.files.iter().map(|f| f.path.as_str()).collect();
    listed.sort();
    assert_eq!(listed, ["robustness.csv", "robustness.md", "robustness.png", "robustness.svg"]);
    let header = read(&root.join("robustness.csv")).lines().next().unwrap().to_string();
    assert!(
        header.starts_with(
            "method,factor,level,seeds,episodes,success_rate,mean_steps,mean_reward,success_ci_lo"
        ),
        "{header}"
    );

    // A second pass finds everything finished; a new policy is evaluated again.
    let again = robustness(tmp.path(), &dir);
    assert!(again.contains("(0 run now)"), "{again}");
    let relative = ok(pegrl(tmp.path(), &["robustness", "rep", "--episodes", "3"]), "rep");
    assert!(relative.contains("(0 run now)"), "another spelling of the folder: {relative}");
    force_sarsa(&dir, "1000");
    // What a killed pass would have left behind in a folder it then redoes (pid 4194305 is
    // above Linux's largest), beside a user's file that only looks like one.
    let redone = eval_dir(&dir, "tilt_0_5", "sarsa");
    let stale = redone.join(".pegrl-tmp-4194305-abc123-episodes.csv");
    let mine = redone.join(".notes.tmp-mine");
    std::fs::write(&stale, "half").unwrap();
    std::fs::write(&mine, "mine").unwrap();
    // The user's file is refused, by name, as in every folder pegrl writes: the evaluation
    // it would replace is built beside it and swapped in, which would carry the file away.
    let before = std::fs::read(redone.join("episodes.csv")).unwrap();
    let refused = fails(
        pegrl(tmp.path(), &["robustness", s(&dir), "--episodes", "3"]),
        "a redo beside a user's file",
    );
    assert!(refused.contains(".notes.tmp-mine") && refused.contains("never removes"), "{refused}");
    assert_eq!(read(&mine), "mine", "a user's file was removed");
    assert_eq!(std::fs::read(redone.join("episodes.csv")).unwrap(), before);
    std::fs::remove_file(&mine).unwrap();
    let redo = robustness(tmp.path(), &dir);
    assert!(redo.contains("(12 run now)"), "only SARSA's 12 distinct conditions: {redo}");
    assert!(!stale.exists(), "a stale temporary file survived the redo");

    // An evaluation folder whose files fail its manifest is evaluated again.
    let edited = eval_dir(&dir, "friction_0.2", "fuzzy").join("episodes.csv");
    let before = read(&edited);
    std::fs::write(&edited, before.replacen('0', "1", 1)).unwrap();
    let again = robustness(tmp.path(), &dir);
    assert!(again.contains("(1 run now)"), "{again}");
    assert_eq!(read(&edited), before);

    // compare points at the table.
    let table = ok(pegrl(tmp.path(), &["compare", s(&dir)]), "compare");
    assert!(table.contains("robustness.md"), "{table}");

    // A run whose files fail its manifest is refused, not evaluated.
    let run = dir.join("ddpg").join("seed-1").join("episodes.csv");
    let text = read(&run);
    std::fs::write(&run, format!("{text}\n")).unwrap();
    let err = fails(pegrl(tmp.path(), &["robustness", s(&dir), "--episodes", "3"]), "damaged");
    assert!(err.contains("ddpg/seed-1") && err.contains("manifest"), "{err}");
}

#[test]
fn a_broken_policy_fails_the_check_and_a_good_one_passes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = reproduction_with_actions(tmp.path());
    let expect = tmp.path().join("robust.toml");
    std::fs::write(
        &expect,
        "seeds = 1\n\
         [[bound]]\nmetric = \"sarsa.success_at.tilt_0_5\"\nmin = 0.5\n\
         [[bound]]\nmetric = { difference = [\"sarsa.reward_at.clearance_2.5\", \
         \"constant.reward_at.clearance_2.5\"] }\nmin = 0\nmax = 0\n",
    )
    .unwrap();
    let check = |what: &str| {
        pegrl(tmp.path(), &["check", "--reuse", "--dir", s(&dir), "--expect", s(&expect)]).tap(what)
    };
    // Without a table the bounds cannot be computed, and fail; the folder is no finished
    // reproduction for check to reuse.
    let missing = check("no table");
    assert_eq!(missing.status.code(), Some(1), "{}", text(&missing.stdout));
    assert!(text(&missing.stdout).contains("no robustness table"), "{}", text(&missing.stdout));
    let opts = tiny_options(tmp.path());
    let why = pegrl::report::unfinished_reproduction(&opts, true).unwrap();
    assert!(why.as_deref().is_some_and(|w| w.contains("no robustness table")), "{why:?}");

    force_sarsa(&dir, "1");
    // A table shorter than the default evaluation is not held to the bounds, nor reused.
    robustness(tmp.path(), &dir);
    let short = check("3 episodes");
    let out = text(&short.stdout);
    assert_eq!(short.status.code(), Some(1), "{out}");
    assert!(out.contains("3 episodes per evaluation, fewer than the default evaluation's 100"));
    let why = pegrl::report::unfinished_reproduction(&opts, true).unwrap();
    assert!(why.as_deref().is_some_and(|w| w.contains("3 episodes per evaluation")), "{why:?}");

    robustness_default(tmp.path(), &dir);
    assert_eq!(pegrl::report::unfinished_reproduction(&opts, true).unwrap(), None);
    let good = check("K = 1");
    assert_eq!(good.status.code(), Some(0), "{}", text(&good.stdout));
    assert!(text(&good.stdout).contains("PASS sarsa.success_at.tilt_0_5 = "));

    // An edited table is refused, naming it.
    let csv = dir.join("robustness").join("robustness.csv");
    let table = read(&csv);
    std::fs::write(&csv, table.replacen(",1,", ",0,", 1)).unwrap();
    let err = fails(
        pegrl(tmp.path(), &["check", "--reuse", "--dir", s(&dir), "--expect", s(&expect)]),
        "edited table",
    );
    assert!(err.contains("robustness.csv") && err.contains("cannot be trusted"), "{err}");
    std::fs::write(&csv, table).unwrap();

    // K = 1000 N/mm: the admittance moves the peg 5 µm per step, it never gets in; the
    // SARSA run's new policy makes the table stale.
    force_sarsa(&dir, "1000");
    let why = pegrl::report::unfinished_reproduction(&opts, true).unwrap();
    assert!(why.as_deref().is_some_and(|w| w.contains("stale")), "{why:?}");
    robustness_default(tmp.path(), &dir);
    let broken = check("K = 1000");
    let out = text(&broken.stdout);
    assert_eq!(broken.status.code(), Some(1), "{out}");
    assert!(out.contains("FAIL sarsa.success_at.tilt_0_5 = 0"), "{out}");
    assert!(out.contains("FAIL sarsa.reward_at.clearance_2.5 - constant.reward_at"), "{out}");
}

#[test]
fn bad_arguments_and_metrics_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(pegrl(tmp.path(), &["robustness", "nowhere"]), "missing folder");
    assert!(err.contains("nowhere") && err.contains("reproduction folder"), "{err}");
    assert!(!tmp.path().join("nowhere").exists(), "a folder was created");
    let err = fails(pegrl(tmp.path(), &["robustness", ".", "--episodes", "0"]), "zero episodes");
    assert!(err.contains("--episodes"), "{err}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = fails(pegrl(tmp.path(), &["robustness", s(&empty)]), "empty folder");
    assert!(err.contains("nothing to evaluate"), "{err}");
    assert!(!empty.join("robustness").exists(), "an empty folder got a robustness folder");
    for (metric, needles) in [
        ("ddpg.success_at.tilt_20_30", ["tilt_20_30", "tilt_10_15"]),
        ("position.success_at.tilt_0_5", ["position", "sarsa, ddpg, fuzzy and constant"]),
        ("ddpg.success_at", ["success_at", "success_at.<condition>"]),
    ] {
        let file = tmp.path().join("bad.toml");
        std::fs::write(&file, format!("seeds = 1\n[[bound]]\nmetric = \"{metric}\"\nmin = 0\n"))
            .unwrap();
        let err = fails(
            pegrl(tmp.path(), &["check", "--reuse", "--dir", ".", "--expect", s(&file)]),
            metric,
        );
        for n in needles {
            assert!(err.contains(n), "{metric}: `{n}` missing from {err}");
        }
    }
}

trait Tap {
    fn tap(self, what: &str) -> Self;
}

impl Tap for Output {
    /// A check exits 0 or 1, never with an error of its own.
    fn tap(self, what: &str) -> Self {
        assert!(matches!(self.status.code(), Some(0 | 1)), "{what}: {}", text(&self.stderr));
        self
    }
}
