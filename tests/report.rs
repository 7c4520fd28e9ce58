//! Table 3 and the regression check on hand-made run folders, and the reproduction's
//! sharding, restart and merge on tiny real runs.

use pegrl::config::ExperimentConfig;
use pegrl::config::kind::ExperimentKind;
use pegrl::env::Outcome;
use pegrl::error::Result;
use pegrl::experiment::reproduce::ReproduceOptions;
use pegrl::experiment::shard::Shard;
use pegrl::report::stats::ConvergenceRule;
use pegrl::report::{self, Expectations, TABLE3_CSV_HEADER};
use pegrl::store::layout::{self as files, run_dir};
use pegrl::store::manifest;
use pegrl::store::record::{EpisodeRecord, write_episodes};
use pegrl::workflow::{ReproduceOutcome, Stages};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

mod cli_support;
use cli_support::tree;

/// Write a finished run folder of `kind`, `seed` with the given episodes by hand, with its
/// manifest.
fn write_fixture_run(
    dir: &Path,
    kind: ExperimentKind,
    seed: u64,
    hole_mm: f64,
    steps: &[usize],
    success: &[bool],
) {
    let mut cfg = ExperimentConfig::defaults(kind);
    cfg.run.seed = seed;
    cfg.run.episodes = steps.len();
    cfg.geometry.hole_diameter_mm = hole_mm;
    let records: Vec<EpisodeRecord> = steps
        .iter()
        .zip(success)
        .enumerate()
        .map(|(i, (&s, &ok))| EpisodeRecord {
            episode: i + 1,
            reward: -(s as f64) / 4.0,
            steps: s,
            depth_mm: if ok { 31.0 } else { 12.0 },
            success: ok,
            max_force_n: if ok { 5.0 } else { 41.0 },
            outcome: if ok { Outcome::Success } else { Outcome::ForceLimit },
        })
        .collect();
    let run = run_dir(dir, kind, seed);
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join(files::CONFIG), cfg.to_toml()).unwrap();
    let ep = run.join(files::EPISODES);
    write_episodes(&ep, &records).unwrap();
    manifest::write(&run, files::FolderKind::Run, None).unwrap();
}

/// Write the default evaluation of a fixture run's saved policy by hand: `successes` of its
/// 100 episodes succeed.
fn write_fixture_evaluation(dir: &Path, kind: ExperimentKind, seed: u64, successes: usize) {
    let run = run_dir(dir, kind, seed);
    let cfg =
        pegrl::config::eval_config(&ExperimentConfig::load(&run.join(files::CONFIG)).unwrap());
    let records: Vec<EpisodeRecord> = (0..pegrl::config::EVAL_EPISODES)
        .map(|i| EpisodeRecord {
            episode: i + 1,
            reward: -2.0,
            steps: 8,
            depth_mm: 31.0,
            success: i < successes,
            max_force_n: 5.0,
            outcome: if i < successes { Outcome::Success } else { Outcome::Bottomed },
        })
        .collect();
    let eval = run.join(files::EVAL_DIR);
    std::fs::create_dir_all(&eval).unwrap();
    std::fs::write(eval.join(files::CONFIG), cfg.to_toml()).unwrap();
    let ep = eval.join(files::EPISODES);
    write_episodes(&ep, &records).unwrap();
    manifest::write(&eval, files::FolderKind::Evaluation, None).unwrap();
}

/// Two experiments × two seeds of 10 episodes whose convergence is known by hand:
/// - sarsa (clearance 2.5 mm), seed 1: three failures at 30 steps, then 8 steps: windows
///   from episode 4 on sum to 40 = the last window's sum, so k = 4; seed 2: one failure at
///   30, then 9 steps: k = 2. Medians of [4, 2]: 3, quartiles 2.5 and 3.5.
/// - fuzzy (3 mm), seed 1: 16 steps always, k = 1; seed 2: 10, 20, 10, … all succeed:
///   windows alternate 70 and 80 against the last's 80, so only the trivial last window
///   (k = 6 = n − 4) qualifies and the run counts as not converged.
///
/// The SARSA runs' saved policies were evaluated: seed 1 succeeded in 100 of 100 episodes,
/// seed 2 in 75 (so the experiment's policy success is their mean, 0.875); the fuzzy runs
/// have no policy to evaluate.
///
/// Plus an interrupted run (no `DONE`), which must be ignored.
fn fixture() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let mut s1 = vec![30, 30, 30];
    s1.extend([8; 7]);
    let ok1: Vec<bool> = (0..10).map(|i| i >= 3).collect();
    write_fixture_run(d, ExperimentKind::Sarsa, 1, 12.5, &s1, &ok1);
    let mut s2 = vec![30];
    s2.extend([9; 9]);
    let ok2: Vec<bool> = (0..10).map(|i| i >= 1).collect();
    write_fixture_run(d, ExperimentKind::Sarsa, 2, 12.5, &s2, &ok2);
    write_fixture_evaluation(d, ExperimentKind::Sarsa, 1, 100);
    write_fixture_evaluation(d, ExperimentKind::Sarsa, 2, 75);
    write_fixture_run(d, ExperimentKind::Fuzzy, 1, 13.0, &[16; 10], &[true; 10]);
    let alternating: Vec<usize> = (0..10).map(|i| if i % 2 == 0 { 10 } else { 20 }).collect();
    write_fixture_run(d, ExperimentKind::Fuzzy, 2, 13.0, &alternating, &[true; 10]);
    write_fixture_run(d, ExperimentKind::Sarsa, 3, 12.5, &[1; 10], &[false; 10]);
    std::fs::remove_file(run_dir(d, ExperimentKind::Sarsa, 3).join(files::DONE)).unwrap();
    tmp
}

#[test]
fn collect_summarises_each_finished_run() {
    let tmp = fixture();
    let runs = report::collect(tmp.path()).unwrap();
    assert_eq!(
        runs.keys().copied().collect::<Vec<_>>(),
        [ExperimentKind::Fuzzy, ExperimentKind::Sarsa]
    );
    let sarsa = &runs[&ExperimentKind::Sarsa];
    assert_eq!(sarsa.iter().map(|r| r.seed).collect::<Vec<_>>(), [1, 2], "seed 3 has no DONE");
    assert_eq!(sarsa[0].converged_episode, Some(4));
    assert_eq!(sarsa[1].converged_episode, Some(2));
    assert_eq!(sarsa[0].steps_after_convergence, 8.0);
    assert_eq!(sarsa[0].success_rate, 0.7);
    assert_eq!(sarsa[0].reward_after, -2.0);
    assert_eq!(sarsa[0].clearance_mm, 2.5);
    let fuzzy = &runs[&ExperimentKind::Fuzzy];
    assert_eq!(fuzzy[0].converged_episode, Some(1));
    assert_eq!(fuzzy[1].rule_episode, Some(6));
    assert_eq!(fuzzy[1].converged_episode, None, "the trivial last window is not convergence");
    assert_eq!(fuzzy[1].median_steps, 15.0);
    assert_eq!((sarsa[0].policy_success, sarsa[1].policy_success), (Some(1.0), Some(0.75)));
    assert_eq!(fuzzy[0].policy_success, None);
}

#[test]
fn policy_success_is_the_mean_evaluation_and_missing_without_one() {
    let tmp = fixture();
    let text = r#"
seeds = 2
[[bound]]
metric = "sarsa.policy_success"
min = 0.9
[[bound]]
metric = "sarsa.policy_success"
min = 0.85
[[bound]]
metric = "fuzzy.policy_success"
min = 0
"#;
    let e = Expectations::parse(text, "policy.toml").unwrap();
    let shown: Vec<String> =
        report::check(tmp.path(), &e).unwrap().iter().map(|l| l.to_string()).collect();
    assert_eq!(
        shown[0],
        "FAIL sarsa.policy_success = 0.875 outside [0.9, ∞) (mean over 2 sarsa seeds)"
    );
    assert_eq!(
        shown[1],
        "PASS sarsa.policy_success = 0.875 within [0.85, ∞) (mean over 2 sarsa seeds)"
    );
    assert_eq!(
        shown[2],
        "FAIL fuzzy.policy_success = NaN outside [0, ∞) (mean over 2 fuzzy seeds) (2 of 2 fuzzy runs have no evaluation \
         of their saved policy under their own configuration (eval/, as pegrl reproduce writes \
         it))"
    );

    // `pegrl eval` under another start distribution, written over seed 1's eval/, is not
    // the run's evaluation: it must not pass for one.
    let eval1 = run_dir(tmp.path(), ExperimentKind::Sarsa, 1).join(files::EVAL_DIR);
    let mut other = ExperimentConfig::load(&eval1.join(files::CONFIG)).unwrap();
    other.task.tilt_deg = [2.0, 12.0];
    std::fs::write(eval1.join(files::CONFIG), other.to_toml()).unwrap();
    // An interrupted evaluation (no DONE) is no evaluation either.
    let eval2 = run_dir(tmp.path(), ExperimentKind::Sarsa, 2).join(files::EVAL_DIR);
    std::fs::remove_file(eval2.join(files::DONE)).unwrap();
    let sarsa = &report::collect(tmp.path()).unwrap()[&ExperimentKind::Sarsa];
    assert_eq!((sarsa[0].policy_success, sarsa[1].policy_success), (None, None));
}

#[test]
fn table3_counts_the_seeds_behind_a_partial_policy_success() {
    let tmp = fixture();
    let eval2 = run_dir(tmp.path(), ExperimentKind::Sarsa, 2).join(files::EVAL_DIR);
    std::fs::remove_dir_all(eval2).unwrap();
    let t = report::table3(tmp.path()).unwrap();
    assert_eq!((t.ours[1].evaluated_seeds, t.ours[1].policy_success.mean), (1, 1.0));
    let md = t.markdown();
    assert!(md.contains("| 100.0 % [100.0, 100.0] (1/2) |"), "{md}");
    let csv_text = t.to_csv();
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let rows: Vec<BTreeMap<String, String>> = reader.deserialize().map(|r| r.unwrap()).collect();
    let sarsa = rows.iter().find(|r| r["source"] == "ours" && r["experiment"] == "sarsa").unwrap();
    let cells: Vec<&str> = ["policy_success", "policy_success_lo", "policy_success_hi"]
        .iter()
        .map(|c| sarsa[*c].as_str())
        .collect();
    assert_eq!((cells, sarsa["evaluated_seeds"].as_str()), (vec!["1", "1", "1"], "1"));
}

#[test]
fn restart_reruns_a_finished_run_that_lost_its_policy() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.experiments = vec![ExperimentKind::Sarsa];
    reproduce_all(&opts).unwrap();
    let before = run_files(a.path());
    let run = run_dir(a.path(), ExperimentKind::Sarsa, 2);
    std::fs::remove_dir_all(run.join(files::EVAL_DIR)).unwrap();
    std::fs::remove_file(run.join(files::QTABLE_FILE)).unwrap();
    // The manifest lists the policy: the run is damaged, named, and run again.
    let s = reproduce_all(&opts).unwrap();
    assert_eq!((s.summary.ran, s.summary.skipped), (1, 1));
    assert_eq!(s.summary.damaged.len(), 1);
    assert!(
        s.summary.damaged[0].0 == run && s.summary.damaged[0].1.contains("policy.qtable"),
        "{:?}",
        s.summary.damaged
    );
    assert_eq!(run_files(a.path()), before, "the run again, byte for byte");
}

#[test]
fn table3_of_fixture() {
    let tmp = fixture();
    let t = report::table3(tmp.path()).unwrap();
    assert_eq!(t.ours.len(), 2);
    let fuzzy = &t.ours[0];
    let sarsa = &t.ours[1];
    assert_eq!(fuzzy.experiment, ExperimentKind::Fuzzy);
    assert_eq!(sarsa.experiment, ExperimentKind::Sarsa);

    assert_eq!(sarsa.clearance_mm, 2.5);
    assert_eq!((sarsa.seeds, sarsa.converged_seeds, sarsa.trivially_converged_seeds), (2, 2, 0));
    assert_eq!(sarsa.episodes_to_converge_median, 3.0);
    assert_eq!(sarsa.episodes_to_converge_q1, 2.5);
    assert_eq!(sarsa.episodes_to_converge_q3, 3.5);
    let steps = sarsa.steps_after_convergence;
    assert_eq!(steps.mean, 8.5);
    // Two seeds at 8 and 9: every resample mean is 8, 8.5 or 9.
    assert!(8.0 <= steps.lo && steps.lo <= steps.hi && steps.hi <= 9.0, "{steps:?}");
    assert!(steps.lo < steps.hi, "two distinct seeds give a real interval: {steps:?}");
    assert!((sarsa.success_rate.mean - 0.8).abs() < 1e-12);
    assert_eq!(
        (sarsa.success_after_convergence.lo, sarsa.success_after_convergence.hi),
        (1.0, 1.0)
    );
    assert_eq!(sarsa.reward_after_convergence.mean, -2.125);
    let p = sarsa.policy_success;
    assert_eq!(p.mean, 0.875, "the mean of the evaluations' 1 and 0.75");
    assert!(0.75 <= p.lo && p.lo < p.hi && p.hi <= 1.0, "{p:?}");
    assert!(fuzzy.policy_success.mean.is_nan(), "fuzzy control has no saved policy");

    assert_eq!(fuzzy.clearance_mm, 3.0);
    assert_eq!((fuzzy.converged_seeds, fuzzy.trivially_converged_seeds), (1, 1));
    assert!(fuzzy.episodes_to_converge_median.is_infinite());
    let f = fuzzy.steps_after_convergence;
    assert_eq!((f.mean, f.lo, f.hi), (16.0, 16.0, 16.0), "both seeds' last 5 average 16");

    // The same table twice: the bootstrap streams are fixed (compared as text, since a
    // missing estimate is NaN, which is not equal to itself).
    let again = report::table3(tmp.path()).unwrap();
    assert_eq!((again.markdown(), again.to_csv()), (t.markdown(), t.to_csv()));

    let md = t.markdown();
    assert!(md.contains("| Fuzzy SARSA (ours) | 2.5 | 3.0 [2.5–3.5] (2/2) | 8.5 ["), "{md}");
    assert!(md.contains("| −2.12 [−2.25, −2.00] | 87.5 % ["), "SARSA's policy success: {md}");
    assert!(
        md.contains(
            "| Fuzzy control (ours) | 3.0 | (no learning) | 16.0 [16.0, 16.0] | 100 % [100, 100] |"
        ),
        "{md}"
    );
    // Each of our rows is followed by the paper's; the references come last.
    let ours_sarsa = md.find("Fuzzy SARSA (ours)").unwrap();
    let paper_sarsa =
        md.find("| Fuzzy SARSA (paper) | 3.0 | 23 | 7–8 | – | 100 % | ≈ −2.8 | – |").unwrap();
    let q_learning = md.find("| Fuzzy Q-learning [13] | 1.0 | 160 | 26 |").unwrap();
    assert!(ours_sarsa < paper_sarsa && paper_sarsa < q_learning, "{md}");
    assert!(
        md.contains("| PPO, asymmetric impedance [15] | 2.5 |") && md.contains("79–94 %"),
        "{md}"
    );
    assert!(md.contains("Fuzzy DDPG (paper)") && md.contains("Position control (paper)"), "{md}");
    assert!(md.contains("(1 run here)"), "the trivially converged fuzzy seed is flagged: {md}");
    assert!(md.contains(&ConvergenceRule::default().describe()), "{md}");
    assert!(md.ends_with("Seeds: 2 per method.\n"), "{md}");

    let csv_text = t.to_csv();
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, TABLE3_CSV_HEADER);
    let rows: Vec<BTreeMap<String, String>> = reader.deserialize().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 2 + 6);
    let sarsa_row =
        rows.iter().find(|r| r["source"] == "ours" && r["experiment"] == "sarsa").unwrap();
    assert_eq!(sarsa_row["episodes_to_converge_median"], "3");
    assert_eq!(sarsa_row["steps_after_convergence"], "8.5");
    assert_eq!(sarsa_row["clearance_mm"], "2.5");
    assert_eq!(sarsa_row["seed_list"], "1 2");
    assert_eq!(sarsa_row["policy_success"], "0.875");
    let fuzzy_row =
        rows.iter().find(|r| r["source"] == "ours" && r["experiment"] == "fuzzy").unwrap();
    assert_eq!(fuzzy_row["episodes_to_converge_median"], "inf");
    assert_eq!(fuzzy_row["policy_success"], "");
    let ppo = rows.iter().find(|r| r["method"].starts_with("PPO")).unwrap();
    assert_eq!(
        (ppo["source"].as_str(), ppo["success_after_convergence_lo"].as_str()),
        ("reference", "0.79")
    );

    let (md_path, csv_path) = t.write(tmp.path()).unwrap();
    assert_eq!(std::fs::read_to_string(md_path).unwrap(), md);
    assert_eq!(std::fs::read_to_string(csv_path).unwrap(), csv_text);
}

#[test]
fn runs_of_one_experiment_must_share_their_configuration() {
    let tmp = fixture();
    // Seed 2 of fuzzy with another clearance than seed 1.
    write_fixture_run(tmp.path(), ExperimentKind::Fuzzy, 2, 14.0, &[16; 10], &[true; 10]);
    let msg = report::table3(tmp.path()).unwrap_err().to_string();
    assert!(msg.contains("differ in more than the seed"), "{msg}");
}

const PASSING: &str = r#"
seeds = 2
[[bound]]
metric = "sarsa.converged_fraction"
by_episode = 4
min = 1.0
[[bound]]
metric = "sarsa.steps_after_convergence"
min = 8
max = 9
[[bound]]
metric = { difference = ["fuzzy.steps_after_convergence", "sarsa.steps_after_convergence"] }
above = 0
[[bound]]
metric = "fuzzy.success_from_converged"
min = 0.95
[[bound]]
metric = "fuzzy.median_steps"
min = 15
max = 16
"#;

#[test]
fn check_passes_when_every_bound_holds() {
    let tmp = fixture();
    let e = Expectations::parse(PASSING, "pass.toml").unwrap();
    let lines = report::check(tmp.path(), &e).unwrap();
    assert_eq!(lines.len(), 5);
    assert!(report::all_pass(&lines), "{lines:#?}");
    assert_eq!(
        lines[1].to_string(),
        "PASS sarsa.steps_after_convergence = 8.5 within [8, 9] (mean over 2 sarsa seeds)"
    );
    assert_eq!(lines[2].value, 7.5);
    assert_eq!(lines[4].value, 15.5);
}

#[test]
fn check_fails_and_names_metric_value_and_bound() {
    let tmp = fixture();
    let text = r#"
seeds = 2
[[bound]]
metric = "sarsa.steps_after_convergence"
min = 6
max = 8
[[bound]]
metric = "sarsa.converged_fraction"
by_episode = 3
min = 0.8
[[bound]]
metric = "ddpg.success_rate"
min = 0.9
[[bound]]
metric = "sarsa.success_rate"
below = 0.75
[[bound]]
metric = "fuzzy.success_rate"
min = 1
"#;
    let e = Expectations::parse(text, "fail.toml").unwrap();
    let lines = report::check(tmp.path(), &e).unwrap();
    assert!(!report::all_pass(&lines));
    let shown: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    assert_eq!(
        shown[0],
        "FAIL sarsa.steps_after_convergence = 8.5 outside [6, 8] (mean over 2 sarsa seeds)"
    );
    // Seed 1 converges at 4 > 3: half the seeds.
    assert_eq!(
        shown[1],
        "FAIL sarsa.converged_fraction (by episode 3) = 0.5 outside [0.8, ∞) (fraction over 2 sarsa seeds)"
    );
    assert_eq!(
        shown[2],
        "FAIL ddpg.success_rate = NaN outside [0.9, ∞) (mean over 0 ddpg seeds) (no finished ddpg runs)"
    );
    assert_eq!(
        shown[3],
        "FAIL sarsa.success_rate = 0.8 outside (−∞, 0.75) (mean over 2 sarsa seeds)"
    );
    assert!(lines[4].pass, "{}", shown[4]);
    assert_eq!(lines.iter().filter(|l| !l.pass).count(), 4);
}

/// The run folders only (`<experiment>/seed-*/…`, their policy evaluations included).
fn run_files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    tree(dir)
        .into_iter()
        .filter(|(p, _)| p.components().count() >= 3 && p.to_string_lossy().contains("seed-"))
        .collect()
}

/// No progress to show.
struct Quiet;

impl Stages for Quiet {
    fn stage(&self, _: &'static str, _: usize) {}
    fn advance(&self, _: usize, _: usize) {}
}

/// Every progress call of a workflow, in order.
struct Calls(Mutex<Vec<(usize, usize)>>);

impl Stages for Calls {
    fn stage(&self, _: &'static str, _: usize) {}
    fn advance(&self, done: usize, total: usize) {
        self.0.lock().unwrap().push((done, total));
    }
}

/// A whole reproduction of `opts` (its figures and Table 3 when unsharded), without the
/// robustness table.
fn reproduce_all(opts: &ReproduceOptions) -> Result<ReproduceOutcome> {
    pegrl::workflow::reproduce(opts, false, &Quiet)
}

fn tiny(out: &Path) -> ReproduceOptions {
    ReproduceOptions {
        seeds: 2,
        out: out.to_path_buf(),
        shard: None,
        episodes: Some(2),
        experiments: vec![ExperimentKind::Constant, ExperimentKind::Sarsa],
        overlay: None,
        sweep_grid: Some(Vec::new()),
    }
}

/// A SARSA forced to one stiffness (a one-action grid) is that constant: its saved policy's
/// evaluation and the sweep's cell give the same episodes, which shows that the sweep and
/// every evaluation run on the same start poses, and `check`'s margin against the best
/// constant is then exactly 0, so a bound asking the learner to beat the constant fails.
#[test]
fn a_sarsa_forced_to_one_stiffness_is_the_swept_constant_and_fails_the_margin() {
    let a = tempfile::tempdir().unwrap();
    let overlay = a.path().join("forced.toml");
    std::fs::write(&overlay, "[discrete]\nstiffness_actions = [1.5]\n").unwrap();
    let mut opts = tiny(&a.path().join("out"));
    opts.seeds = 1;
    opts.experiments = vec![ExperimentKind::Sarsa];
    opts.overlay = Some(overlay);
    opts.sweep_grid = None;
    let summary = reproduce_all(&opts).unwrap();
    assert!(summary.summary.swept);
    let sweep = pegrl::experiment::sweep::read_finished(&opts.out.join(files::SWEEP_DIR))
        .unwrap()
        .expect("a finished sweep");
    let rows = &sweep.rows;
    assert_eq!(rows.len(), 1, "a one-value grid is one constant");
    assert_eq!(rows[0].stiffness(), [1.5; 3]);
    let eval = run_dir(&opts.out, ExperimentKind::Sarsa, 1).join(files::EVAL_DIR);
    let episodes = pegrl::store::read_episodes(&eval.join(files::EPISODES)).unwrap();
    let n = episodes.len() as f64;
    let reward = episodes.iter().map(|e| e.reward).sum::<f64>() / n;
    let steps = episodes.iter().map(|e| e.steps as f64).sum::<f64>() / n;
    // The sweep chose on its own starts; the constant's held-out score is on eval's.
    assert_eq!(rows[0].episodes, pegrl::config::SELECTION_EPISODES);
    let [held, _] = &sweep.held_out;
    assert_eq!(held.episodes, episodes.len());
    assert_eq!((held.mean_reward, held.mean_steps), (reward, steps), "other start poses");
    // table3.csv: the saved policy's evaluation and the constants' held-out scores in the
    // policy_* columns, side by side; no training figure for a constant.
    let csv_text = report::table3(&opts.out).unwrap().to_csv();
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let rows3: Vec<BTreeMap<String, String>> = reader.deserialize().map(|r| r.unwrap()).collect();
    let sarsa = rows3.iter().find(|r| r["source"] == "ours" && r["experiment"] == "sarsa").unwrap();
    assert_eq!(sarsa["policy_reward"].parse::<f64>().unwrap(), reward);
    assert_eq!(sarsa["policy_steps"].parse::<f64>().unwrap(), steps);
    let best = rows3.iter().find(|r| r["source"] == "sweep").unwrap();
    assert_eq!(best["policy_reward"].parse::<f64>().unwrap(), held.mean_reward);
    assert_eq!(best["policy_steps"].parse::<f64>().unwrap(), held.mean_steps);
    assert_eq!(best["policy_success"].parse::<f64>().unwrap(), held.success_rate);
    for training in ["success_rate", "steps_after_convergence", "reward_after_convergence"] {
        assert_eq!(best[training], "", "{training} of a constant: {best:?}");
    }
    assert!(best["note"].contains("selection starts (seed 2000000"), "{}", best["note"]);

    let bound = |metric: &str, min: f64| {
        format!("seeds = 1\n[[bound]]\nmetric = \"{metric}\"\nmin = {min}\nwhy = \"test\"\n")
    };
    let path = a.path().join("margin.toml");
    std::fs::write(&path, bound("sarsa.policy_reward_minus_best_constant", 0.01)).unwrap();
    let lines = report::check(&opts.out, &Expectations::load(&path).unwrap()).unwrap();
    assert_eq!(lines.len(), 1);
    assert!(!lines[0].pass && lines[0].value == 0.0, "{}", lines[0]);
    std::fs::write(&path, bound("sarsa.policy_reward_minus_best_constant", 0.0)).unwrap();
    let lines = report::check(&opts.out, &Expectations::load(&path).unwrap()).unwrap();
    assert!(lines[0].pass, "{}", lines[0]);
    // Without a sweep the metric is missing, and fails.
    std::fs::remove_file(opts.out.join(files::SWEEP_DIR).join(files::DONE)).unwrap();
    let lines = report::check(&opts.out, &Expectations::load(&path).unwrap()).unwrap();
    assert!(!lines[0].pass && lines[0].missing.as_deref().is_some_and(|m| m.contains("sweep")));
    // Table 3 shows the baseline section when the sweep is there, and not otherwise.
    assert!(report::table3(&opts.out).unwrap().baseline.is_none());
}

#[test]
fn shards_union_equals_unsharded_run_byte_for_byte_and_restart_skips() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let calls = Mutex::new(Vec::new());
    let calls = Calls(calls);
    let summary = pegrl::workflow::reproduce(&tiny(a.path()), false, &calls).unwrap();
    assert_eq!((summary.summary.jobs, summary.summary.ran, summary.summary.skipped), (4, 4, 0));
    let calls = calls.0.into_inner().unwrap();
    assert_eq!(calls.first(), Some(&(0, 4)));
    assert_eq!(calls.last(), Some(&(4, 4)));
    assert_eq!(calls.len(), 5);
    let agg = summary.aggregate.expect("unsharded runs aggregate");
    assert_eq!(agg.table.ours.len(), 2);
    for stem in [
        "aggregate-constant",
        "aggregate-sarsa",
        "trajectory-constant",
        "trajectory-sarsa",
        files::FIG11_STEM,
    ] {
        for ext in ["png", "svg"] {
            let f = a.path().join(files::FIGURES_DIR).join(format!("{stem}.{ext}"));
            assert!(f.is_file(), "{}", f.display());
        }
    }
    assert!(a.path().join(files::CALIBRATION_CSV).is_file());

    let mut ran = 0;
    for i in 1..=3 {
        let mut opts = tiny(b.path());
        opts.shard = Some(format!("{i}/3").parse::<Shard>().unwrap());
        let s = reproduce_all(&opts).unwrap();
        assert!(s.aggregate.is_none(), "a shard does not aggregate");
        assert_eq!(s.summary.jobs, if i == 1 { 2 } else { 1 });
        ran += s.summary.ran;
    }
    assert_eq!(ran, 4);
    assert!(!b.path().join(files::TABLE3_MD).exists());

    let (ra, rb) = (run_files(a.path()), run_files(b.path()));
    assert_eq!(ra.keys().collect::<Vec<_>>(), rb.keys().collect::<Vec<_>>());
    // 4 runs, and an evaluation of the saved policy beside each of the 2 SARSA runs.
    for name in [files::EPISODES, files::STEPS, files::CONFIG, files::DONE] {
        assert_eq!(ra.keys().filter(|p| p.ends_with(name)).count(), 6, "{name}");
    }
    for seed in [1, 2] {
        let constant = run_dir(a.path(), ExperimentKind::Constant, seed);
        assert!(!constant.join(files::EVAL_DIR).exists(), "no policy, no evaluation");
        let eval = run_dir(a.path(), ExperimentKind::Sarsa, seed).join(files::EVAL_DIR);
        let episodes = pegrl::store::read_episodes(&eval.join(files::EPISODES)).unwrap();
        assert_eq!(episodes.len(), pegrl::config::EVAL_EPISODES);
        let cfg = ExperimentConfig::load(&eval.join(files::CONFIG)).unwrap();
        assert_eq!(
            (cfg.run.seed, cfg.run.episodes),
            (pegrl::config::EVAL_SEED, pegrl::config::EVAL_EPISODES)
        );
    }
    // Each run's policy success is the share of successes of its own evaluation (not of its
    // training, nor of another seed's evaluation).
    let sarsa = &report::collect(a.path()).unwrap()[&ExperimentKind::Sarsa];
    assert_eq!(sarsa.iter().map(|r| r.seed).collect::<Vec<_>>(), [1, 2]);
    for r in sarsa {
        let eval = run_dir(a.path(), ExperimentKind::Sarsa, r.seed).join(files::EVAL_DIR);
        let episodes = pegrl::store::read_episodes(&eval.join(files::EPISODES)).unwrap();
        let share = episodes.iter().filter(|e| e.success).count() as f64 / episodes.len() as f64;
        assert_eq!(r.policy_success, Some(share), "seed {}", r.seed);
    }
    for (path, bytes) in &ra {
        assert!(
            rb[path] == *bytes,
            "{} differs between the unsharded and the sharded run",
            path.display()
        );
    }
    assert!(ra.keys().all(|p| !p.to_string_lossy().contains(".tmp-")), "no temporary file left");

    // Merging: an unsharded pass over the shards' folder skips every run and gives the same
    // table as the unsharded run.
    let s = reproduce_all(&tiny(b.path())).unwrap();
    assert_eq!((s.summary.ran, s.summary.skipped), (0, 4));
    for f in [files::TABLE3_MD, files::TABLE3_CSV, files::CALIBRATION_CSV] {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(report::table3(b.path()).unwrap().to_csv(), agg.table.to_csv());
    assert_eq!(
        agg.table.ours[1].episodes_to_converge_median,
        f64::INFINITY,
        "2 episodes never converge"
    );
}

#[test]
fn restart_reruns_only_the_interrupted_run_and_refuses_a_foreign_one() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.experiments = vec![ExperimentKind::Constant];
    reproduce_all(&opts).unwrap();
    let before = run_files(a.path());

    // An interrupted run: no DONE, a truncated CSV and a stray temporary file.
    let run = run_dir(a.path(), ExperimentKind::Constant, 2);
    std::fs::remove_file(run.join(files::DONE)).unwrap();
    std::fs::write(run.join(files::STEPS), b"episode,st").unwrap();
    std::fs::write(run.join(".steps.csv.tmp-99999"), b"half").unwrap();
    assert_eq!(report::collect(a.path()).unwrap()[&ExperimentKind::Constant].len(), 1);
    let s = reproduce_all(&opts).unwrap();
    assert_eq!((s.summary.ran, s.summary.skipped), (1, 1));
    assert_eq!(run_files(a.path()), before);

    // A finished run of another configuration is neither skipped nor overwritten.
    opts.episodes = Some(3);
    let e = reproduce_all(&opts).unwrap_err();
    assert!(e.to_string().contains("another configuration"), "{e}");
    assert_eq!(run_files(a.path()), before);
}

#[test]
fn restart_evaluates_again_a_run_whose_evaluation_is_missing_or_foreign() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.experiments = vec![ExperimentKind::Sarsa];
    reproduce_all(&opts).unwrap();
    let before = run_files(a.path());
    let eval = |seed| run_dir(a.path(), ExperimentKind::Sarsa, seed).join(files::EVAL_DIR);

    // Seed 1: `pegrl eval` under another start distribution wrote over its eval/, and a
    // killed evaluation left a temporary file. Seed 2: eval/ was deleted.
    let cfg_path = eval(1).join(files::CONFIG);
    let mut other = ExperimentConfig::load(&cfg_path).unwrap();
    other.task.tilt_deg = [2.0, 12.0];
    std::fs::write(&cfg_path, other.to_toml()).unwrap();
    std::fs::write(eval(1).join(".steps.csv.tmp-4242"), b"half").unwrap();
    std::fs::remove_dir_all(eval(2)).unwrap();
    let sarsa = &report::collect(a.path()).unwrap()[&ExperimentKind::Sarsa];
    assert!(sarsa.iter().all(|r| r.policy_success.is_none()), "neither is the run's evaluation");

    let s = reproduce_all(&opts).unwrap();
    assert_eq!(
        (s.summary.ran, s.summary.skipped, s.summary.evaluated),
        (0, 2, 2),
        "evaluated again, not retrained"
    );
    assert_eq!(run_files(a.path()), before, "the evaluations are restored byte for byte");

    // A truncated episodes.csv is not an evaluation of 100 episodes either.
    let ep = eval(2).join(files::EPISODES);
    let text = std::fs::read_to_string(&ep).unwrap();
    let kept: Vec<&str> = text.lines().take(11).collect();
    std::fs::write(&ep, kept.join("\n") + "\n").unwrap();
    let sarsa = &report::collect(a.path()).unwrap()[&ExperimentKind::Sarsa];
    assert_eq!(sarsa[1].policy_success, None);
    let s = reproduce_all(&opts).unwrap();
    assert_eq!(s.summary.evaluated, 1);
    assert_eq!(run_files(a.path()), before);
}

#[test]
fn shipped_expectations_cover_the_issue_bounds() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/expectations.toml");
    let e = Expectations::load(&path).unwrap();
    let metrics: Vec<String> = e.bounds.iter().map(|b| b.metric.to_string()).collect();
    for m in [
        "position.success_rate",
        "fuzzy.success_rate",
        "fuzzy.median_steps",
        "sarsa.converged_fraction",
        "sarsa.steps_after_convergence",
        "sarsa.success_from_converged",
        "ddpg.converged_fraction",
        "ddpg.steps_after_convergence",
        "ddpg.success_from_converged",
        "ddpg.reward_after_convergence - sarsa.reward_after_convergence",
        "fuzzy.steps_after_convergence - sarsa.steps_after_convergence",
        "fuzzy.success_rate - position.success_rate",
        "ddpg.policy_success",
        "ddpg.memory_full_episode",
        "sarsa.policy_reward_minus_best_constant",
        "ddpg.policy_reward_minus_best_constant",
        "ddpg.policy_reward - sarsa.policy_reward",
    ] {
        assert!(metrics.iter().any(|have| have == m), "{m} missing");
    }
    let by = |m: &str| e.bounds.iter().find(|b| b.metric.to_string() == m).unwrap().by_episode;
    assert_eq!(by("sarsa.converged_fraction"), Some(25));
    assert_eq!(by("ddpg.converged_fraction"), Some(30));
}

#[test]
fn overlay_is_laid_over_every_experiment() {
    let a = tempfile::tempdir().unwrap();
    let overlay = a.path().join("broken.toml");
    std::fs::write(&overlay, "[sarsa]\nepsilon = 0.9\n[run]\nepisodes = 7\nseed = 99\n").unwrap();
    let mut opts = tiny(&a.path().join("out"));
    opts.seeds = 1;
    opts.overlay = Some(overlay.clone());
    reproduce_all(&opts).unwrap();
    for kind in [ExperimentKind::Constant, ExperimentKind::Sarsa] {
        let run = run_dir(&opts.out, kind, 1);
        let cfg = ExperimentConfig::load(&run.join(files::CONFIG)).unwrap();
        assert_eq!(cfg.sarsa.epsilon, 0.9, "{kind}");
        assert_eq!((cfg.run.seed, cfg.run.episodes), (1, 2), "the job's seed and --episodes win");
        assert_eq!(cfg.run.experiment, kind);
    }
    // An overlay that names one experiment cannot be laid over the others.
    std::fs::write(&overlay, "[run]\nexperiment = \"ddpg\"\n").unwrap();
    let e = reproduce_all(&opts).unwrap_err().to_string();
    assert!(e.contains("run.experiment"), "{e}");
}

/// A run folder's `method.toml` (what `pegrl.RunRecorder` writes for an outside learner)
/// names its Table 3 row; runs of one experiment that name different methods are refused.
/// It is one of the run's files: one added after the run finished fails its manifest.
#[test]
fn method_file_names_the_row_and_mixed_methods_are_refused() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.experiments = vec![ExperimentKind::Constant];
    reproduce_all(&opts).unwrap();
    // As the recorder writes it: the label first, then the manifest that lists it.
    let label = |seed: u64, text: &str| {
        let run = run_dir(a.path(), ExperimentKind::Constant, seed);
        let policy = pegrl::store::manifest::manifest(&run).unwrap().policy_sha256;
        std::fs::write(run.join(files::METHOD_FILE), text).unwrap();
        pegrl::store::manifest::write(&run, files::FolderKind::Run, policy).unwrap();
    };
    let run = run_dir(a.path(), ExperimentKind::Constant, 1);
    std::fs::write(run.join(files::METHOD_FILE), "label = \"SAC (Stable-Baselines3)\"\n").unwrap();
    let e = report::table3(a.path()).unwrap_err().to_string();
    assert!(e.contains("method.toml: not in the manifest"), "{e}");
    for seed in [1, 2] {
        label(seed, "label = \"SAC (Stable-Baselines3)\"\n");
    }
    let table = report::table3(a.path()).unwrap();
    assert!(table.markdown().contains("| SAC (Stable-Baselines3) | 3.0 |"), "{}", table.markdown());
    assert!(table.to_csv().contains("SAC (Stable-Baselines3)"));
    label(2, "label = \"TD3 (Stable-Baselines3)\"\n");
    let e = report::table3(a.path()).unwrap_err().to_string();
    assert!(e.contains("method.toml") && e.contains("different methods"), "{e}");
    label(2, "name = 3\n");
    let e = report::table3(a.path()).unwrap_err().to_string();
    assert!(e.contains("method.toml") && e.contains("label"), "{e}");
}

/// A sweep run under other physics than the runs is not their baseline: Table 3 refuses it.
#[test]
fn a_sweep_of_other_physics_is_refused_as_the_baseline() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.seeds = 1;
    opts.experiments = vec![ExperimentKind::Constant];
    opts.sweep_grid = Some(vec![1.0]);
    reproduce_all(&opts).unwrap();
    let table = report::table3(a.path()).unwrap();
    let baseline = table.baseline.as_ref().expect("the sweep is the baseline");
    assert_eq!(
        (baseline.seed(), baseline.episodes, baseline.grid.clone()),
        (Some(pegrl::config::SELECTION_SEED), pegrl::config::SELECTION_EPISODES, vec![1.0])
    );
    assert!(
        table
            .markdown()
            .contains("Best constant admittance (ours, chosen out of sample) | [1, 1, 1]")
    );
    let cfg_path = a.path().join(files::SWEEP_DIR).join(files::CONFIG);
    let text = std::fs::read_to_string(&cfg_path).unwrap();
    assert!(text.contains("friction = 0.3"), "{text}");
    std::fs::write(&cfg_path, text.replace("friction = 0.3", "friction = 0.5")).unwrap();
    // Edited under its manifest, the sweep is damaged, and refused as such.
    let e = report::table3(a.path()).unwrap_err().to_string();
    assert!(
        e.contains("sweep") && e.contains("fails its manifest") && e.contains("config.toml"),
        "{e}"
    );
    // Written so (its manifest made again), it is a sweep of other physics.
    let sweep = a.path().join(files::SWEEP_DIR);
    pegrl::store::manifest::write(&sweep, files::FolderKind::Sweep, None).unwrap();
    let e = report::table3(a.path()).unwrap_err().to_string();
    assert!(e.contains("sweep") && e.contains("physics"), "{e}");
}

/// A reproduction interrupted in its sweep resumes it from the constants it finished (the
/// rows in `sweep/sweep.partial.csv`), runs only the others, and ends with the sweep an
/// uninterrupted reproduction writes, byte for byte.
#[test]
fn a_reproduction_resumes_its_interrupted_sweep_constant_by_constant() {
    let a = tempfile::tempdir().unwrap();
    let mut opts = tiny(a.path());
    opts.seeds = 1;
    opts.experiments = vec![ExperimentKind::Constant];
    opts.sweep_grid = Some(vec![1.0, 2.0]);
    reproduce_all(&opts).unwrap();
    let sweep = a.path().join(files::SWEEP_DIR);
    let whole = tree(&sweep);
    let rows = pegrl::experiment::sweep::read_csv(&sweep.join(files::SWEEP_CSV)).unwrap();
    // What a reproduction killed after three of its eight constants leaves in sweep/.
    for name in std::fs::read_dir(&sweep).unwrap().flatten().map(|e| e.path()) {
        if !name.ends_with(files::CONFIG) {
            std::fs::remove_file(name).unwrap();
        }
    }
    let partial = sweep.join("sweep.partial.csv");
    let done = [rows[7].clone(), rows[1].clone(), rows[4].clone()];
    std::fs::write(
        &partial,
        <pegrl::experiment::sweep::SweepRow as pegrl::store::record::Table>::csv(&done, &partial)
            .unwrap(),
    )
    .unwrap();
    let record = pegrl::experiment::sweep::partial_record_text(&done).unwrap();
    std::fs::write(sweep.join("sweep.partial.toml"), record).unwrap();
    let calls = Calls(Mutex::new(Vec::new()));
    let outcome = pegrl::workflow::reproduce(&opts, false, &calls).unwrap();
    assert!(outcome.summary.swept && outcome.summary.ran == 0);
    let calls = calls.0.into_inner().unwrap();
    // One job (finished, skipped) and the five constants left: progress counts those.
    assert_eq!(calls.first(), Some(&(1, 6)), "{calls:?}");
    assert_eq!(calls.last(), Some(&(6, 6)), "{calls:?}");
    assert_eq!(calls.len(), 6, "{calls:?}");
    let resumed = tree(&sweep);
    assert_eq!(resumed.keys().collect::<Vec<_>>(), whole.keys().collect::<Vec<_>>());
    for (path, bytes) in &whole {
        assert!(resumed[path] == *bytes, "{} differs", path.display());
    }
}
