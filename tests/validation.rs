//! Every file pegrl reads back is validated with the rules its writer follows (issue 13):
//! saved policies against their format and the configuration they run under, run CSVs
//! against the run's own `config.toml` and `episodes.csv`, configurations against the
//! contact loop's stability rule, seeds against what a config file can hold, and the fuzz
//! corpora (`fuzz/corpus/<target>/`) replayed through the parsers they were found with.
//!
//! The binary is driven as a user would; a refusal must exit 1 or 2 with a message naming
//! the file and the field (never 101, a panic) and leave no finished (`DONE`) run behind.

use std::path::{Path, PathBuf};
use std::process::Output;
use tempfile::TempDir;

mod cli_support;
use cli_support::{fails, ok, pegrl, s};

/// A refusal: exit 1 or 2 (not 101, a panic, nor a signal), with a message; returns it.
#[track_caller]
fn refused(out: Output, what: &str) -> String {
    let code = out.status.code();
    assert!(matches!(code, Some(1 | 2)), "{what}: expected exit 1 or 2, got {code:?}");
    fails(out, what)
}

#[track_caller]
fn contains_all(message: &str, wants: &[&str]) {
    for want in wants {
        assert!(message.contains(want), "`{want}` not in: {message}");
    }
}

/// A temporary folder with a finished 2-episode run of `kind` in `<tmp>/<kind>` (DDPG with
/// 3-unit hidden layers, so that its actor file is small).
fn trained(kind: &str) -> (TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(kind);
    let mut args = vec!["run", kind, "--episodes", "2", "--out", s(&dir)];
    let overlay = tmp.path().join("small.toml");
    std::fs::write(&overlay, "[ddpg]\nactor_hidden = [3]\ncritic_hidden = [3]\n").unwrap();
    if kind == "ddpg" {
        args.extend(["--config", s(&overlay)]);
    }
    ok(pegrl(tmp.path(), &args), "training run");
    (tmp, dir)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `pegrl eval` of `policy` into `<tmp>/eval-out`, which must be refused and leave no
/// finished evaluation; returns the message.
#[track_caller]
fn eval_refused(tmp: &Path, policy: &Path, what: &str) -> String {
    let out = tmp.join("eval-out");
    let m = refused(
        pegrl(tmp, &["eval", "--policy", s(policy), "--episodes", "2", "--out", s(&out)]),
        what,
    );
    assert!(!out.join("DONE").exists(), "{what}: a refused evaluation is marked DONE");
    m
}

#[test]
fn qtable_action_labels_that_are_not_stiffnesses_are_refused() {
    let (tmp, run) = trained("sarsa");
    let table = json(&run.join("policy.qtable"));
    let bad = tmp.path().join("bad.qtable");
    for (label, wants) in [
        ("NaN", &["bad.qtable: field `action_labels[0]`", "not a finite number"][..]),
        ("inf", &["bad.qtable: field `action_labels[0]`", "not a finite number"]),
        ("-4", &["bad.qtable: field `action_labels[0]`", "must be > 0, got -4"]),
        ("0", &["bad.qtable: field `action_labels[0]`", "must be > 0, got 0"]),
        // Positive and finite, but not what the configuration's stiffness actions are.
        ("1e9", &["action_labels [\"1e9\"", "discrete.stiffness_actions [0.1, 1.0"]),
    ] {
        let mut t = table.clone();
        t["action_labels"][0] = label.into();
        std::fs::write(&bad, t.to_string()).unwrap();
        contains_all(&eval_refused(tmp.path(), &bad, label), wants);
    }
    let mut t = table.clone();
    t["state_labels"][2] = "NaN".into();
    std::fs::write(&bad, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "NaN state label");
    contains_all(&m, &["bad.qtable: field `state_labels[2]`", "not a finite number"]);
    // The run's own table still evaluates.
    let out = tmp.path().join("good-eval");
    let policy = run.join("policy.qtable");
    ok(
        pegrl(tmp.path(), &["eval", "--policy", s(&policy), "--episodes", "1", "--out", s(&out)]),
        "the saved table",
    );
}

#[test]
fn a_qtable_must_have_the_states_and_actions_of_its_configuration() {
    let (tmp, run) = trained("sarsa");
    let mut t = json(&run.join("policy.qtable"));
    t["state_labels"] = serde_json::json!(["10", "20", "30"]);
    t["q"] = serde_json::json!(t["q"].as_array().unwrap()[..3]);
    // Beside no config.toml: evaluated under the defaults, which have 7 depth bins.
    let three = tmp.path().join("three.qtable");
    std::fs::write(&three, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &three, "3 states");
    contains_all(&m, &["3 states", "discrete.depth_bins_mm [5.0, 10.0", "(7 states)"]);

    let mut t = json(&run.join("policy.qtable"));
    t["action_labels"] = serde_json::json!(["0.1", "1", "4"]);
    for row in t["q"].as_array_mut().unwrap() {
        row.as_array_mut().unwrap().truncate(3);
    }
    let fewer = tmp.path().join("fewer.qtable");
    std::fs::write(&fewer, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &fewer, "3 actions");
    contains_all(&m, &["3 actions", "discrete.stiffness_actions"]);
}

#[test]
fn a_qtable_of_ddpg_or_with_descending_states_is_named_with_its_field() {
    let (tmp, run) = trained("sarsa");
    let table = json(&run.join("policy.qtable"));
    let bad = tmp.path().join("bad.qtable");
    let mut t = table.clone();
    t["meta"]["experiment"] = "ddpg".into();
    std::fs::write(&bad, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "meta ddpg");
    contains_all(&m, &["bad.qtable: field `meta.experiment`: `ddpg`", "position or sarsa"]);

    // A million labels of each with no rows is refused before a 10^12-value table is
    // allocated.
    let mut t = table.clone();
    t["state_labels"] =
        serde_json::json!((1..=1_000_000).map(|i| i.to_string()).collect::<Vec<_>>());
    t["action_labels"] = serde_json::json!(vec!["1"; 1_000_000]);
    t["q"] = serde_json::json!([]);
    std::fs::write(&bad, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "a million labels");
    contains_all(&m, &["bad.qtable: field `q`: 0 rows for 1000000 state labels"]);

    let mut t = table;
    t["state_labels"][1] = "4".into();
    std::fs::write(&bad, t.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "descending");
    contains_all(
        &m,
        &["bad.qtable: field `state_labels[1]`", "strictly increasing, got 4 after 5"],
    );
}

#[test]
fn actors_that_do_not_fit_the_experiment_are_refused_without_a_panic() {
    let (tmp, run) = trained("ddpg");
    let actor = json(&run.join("actor.txt"));
    let bad = tmp.path().join("actor.txt");

    // A well-formed network of input 5: it used to panic at an assertion (exit 101).
    let mut a = actor.clone();
    a["network"]["input"] = 5.into();
    for row in a["network"]["layers"][0]["weights"].as_array_mut().unwrap() {
        row.as_array_mut().unwrap().truncate(5);
    }
    std::fs::write(&bad, a.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "input 5");
    contains_all(&m, &["5 inputs", "observation has 8 components"]);

    // A size far beyond the matrices given (found by the fuzzer: it asked for 10^17
    // floats before looking at the weights, and aborted).
    let mut a = actor.clone();
    a["network"]["input"] = serde_json::json!(55_555_555_000_000_008u64);
    std::fs::write(&bad, a.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "input 5.6e16");
    contains_all(&m, &["actor.txt: field `network.layers[0].weights[0]`: 8 numbers for"]);

    // Bounds outside the configuration's stiffness range.
    let mut a = actor.clone();
    a["action_high"] = serde_json::json!([40.0, 4.0, 4.0]);
    std::fs::write(&bad, a.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "action_high 40");
    contains_all(&m, &["action_high [40.0, 4.0, 4.0]", "continuous.stiffness_range [0.1, 4]"]);

    // Finite weights that overflow single precision: NaN actions, never a finished run.
    let mut a = actor;
    let layers = a["network"]["layers"].as_array_mut().unwrap();
    let (inputs, width) = (8, layers[0]["weights"].as_array().unwrap().len());
    layers[0]["weights"] = serde_json::json!(vec![vec![3e38; inputs]; width]);
    let mut row = vec![0.0; width];
    (row[0], row[1]) = (3e38, -3e38);
    layers[1]["weights"] = serde_json::json!(vec![row; 3]);
    std::fs::write(&bad, a.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "±3e38 weights");
    assert!(m.contains("NaN"), "{m}");
}

#[test]
fn unstable_contact_loops_are_refused_with_the_formula() {
    let tmp = tempfile::tempdir().unwrap();
    let overlay = tmp.path().join("bad.toml");
    let out = tmp.path().join("out");
    let rule = "k_env·T < B";
    for (toml, wants) in [
        (
            "[control.translation]\ndamping = 0.0\n",
            &[
                "bad.toml: field `control.translation.damping`",
                rule,
                "40 N/mm × 0.00025 s = 0.01 N·s/mm is not below control.translation.damping = 0",
            ][..],
        ),
        (
            "[contact]\nstiffness_n_per_mm = 1e6\n",
            &[
                rule,
                "contact.stiffness_n_per_mm × control.translation.period_s = 1e6 N/mm",
                "= 250 N·s/mm",
            ],
        ),
        (
            "[contact]\nstiffness_n_per_mm = 1e300\n",
            &[rule, "1e300 N/mm × 0.00025 s = 2.5e296 N·s/mm"],
        ),
        // Exactly at the limit is not below it: 80 N/mm × 0.25 ms = 0.02.
        ("[contact]\nstiffness_n_per_mm = 80.0\n", &[rule, "= 0.02 N·s/mm is not below"]),
        ("[control.rotation]\ndamping = 0.0\n", &["field `control.rotation.damping`", "> 0"]),
        // Inside the translation's rule (60 N/mm × 0.25 ms = 0.015 < 0.02) but not the
        // torque loop's: 60 N/mm × (40.31 mm)² × 0.25 ms = 0.0244 N·m·s/rad.
        (
            "[contact]\nstiffness_n_per_mm = 60.0\n",
            &[
                "field `control.rotation.damping`",
                "k_env·r²·T < B_rot",
                "r = √(L² + (d/2)²) = 40.3113 mm",
                "= 0.0244 N·m·s/rad is not below control.rotation.damping = 0.02",
            ],
        ),
    ] {
        std::fs::write(&overlay, toml).unwrap();
        let args =
            ["run", "constant", "--episodes", "1", "--config", s(&overlay), "--out", s(&out)];
        contains_all(&refused(pegrl(tmp.path(), &args), toml), wants);
        assert!(!out.exists(), "{toml}: the refused run created its folder");
    }
    // Inside the rule: 20 N/mm, one of the stiffnesses docs/model.md measures.
    std::fs::write(&overlay, "[contact]\nstiffness_n_per_mm = 20.0\n").unwrap();
    let args = ["run", "constant", "--episodes", "1", "--config", s(&overlay), "--out", s(&out)];
    ok(pegrl(tmp.path(), &args), "20 N/mm");
}

#[test]
fn seeds_are_limited_to_what_config_toml_holds_and_round_trip_at_the_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let too_big = (1u64 << 63).to_string();
    let max = i64::MAX.to_string();
    for args in [
        vec!["run", "constant", "--episodes", "1", "--seed", &too_big],
        vec!["eval", "--policy", "x", "--seed", &too_big],
        vec!["sweep", "--seed", &too_big],
        vec!["calibrate", "--seed", &too_big],
    ] {
        let m = refused(pegrl(tmp.path(), &args), &args.join(" "));
        contains_all(&m, &["--seed", &format!("a whole number in 0..={max}")]);
    }
    // The largest seed runs, and its config.toml repeats the run byte for byte.
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let args = ["run", "constant", "--episodes", "2", "--seed", &max, "--out", s(&a)];
    ok(pegrl(tmp.path(), &args), "seed i64::MAX");
    let config = std::fs::read_to_string(a.join("config.toml")).unwrap();
    assert!(config.contains(&format!("seed = {max}")), "{config}");
    let written = a.join("config.toml");
    let args = ["run", "constant", "--config", s(&written), "--out", s(&b)];
    ok(pegrl(tmp.path(), &args), "repeat from config.toml");
    for f in ["config.toml", "episodes.csv", "steps.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    // A configuration built in code (as the Python binding does) is held to the same limit.
    let mut cfg =
        pegrl::config::ExperimentConfig::defaults(pegrl::config::kind::ExperimentKind::Sarsa);
    cfg.run.seed = 1 << 63;
    let e = cfg.validate("<code>").unwrap_err().to_string();
    contains_all(&e, &["<code>: field `run.seed`", &format!("[0, {max}]")]);
}

/// A penalty is bounded so that a return stays finite: −1e308 passed, and a SARSA job
/// failed part-way (a Q-value of −inf) after Table 3 printed a 310-digit reward. The
/// refusal names the field and the range, and writes 1e308 as the file does.
#[test]
fn reward_penalties_are_bounded_and_range_errors_write_big_numbers_as_files_do() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let cases = [
        ("[reward]\nforce_limit_penalty = -1e308\n", "sarsa", "force_limit_penalty", "got -1e308"),
        ("[reward]\nbottomed_penalty = -1e7\n", "constant", "bottomed_penalty", "got -10000000"),
        (
            "[reward.process.output]\nrange = [-1e308, 0.0]\n",
            "ddpg",
            "process.output.range",
            "got [-1e308, 0]",
        ),
    ];
    for (text, kind, field, got) in cases {
        let overlay = tmp.path().join("reward.toml");
        std::fs::write(&overlay, text).unwrap();
        let args = ["run", kind, "--episodes", "1", "--config", s(&overlay), "--out", s(&out)];
        let m = refused(pegrl(tmp.path(), &args), text);
        let field = format!("reward.toml: field `reward.{field}`");
        contains_all(&m, &[&field, "[-1e6, 0]", "stays finite", got]);
        assert!(!out.exists(), "nothing written");
    }
    // Range errors anywhere: a configuration's field, a flag.
    let overlay = tmp.path().join("epsilon.toml");
    std::fs::write(&overlay, "[sarsa]\nepsilon = 1e308\n[task]\nmax_steps = 10\n").unwrap();
    let m = refused(pegrl(tmp.path(), &["config", "sarsa", "--config", s(&overlay)]), "epsilon");
    contains_all(&m, &["field `sarsa.epsilon`: must be in [0, 1], got 1e308"]);
    let args = ["run", "constant", "--stiffness", "1e308,1,1", "--out", s(&out)];
    let m = refused(pegrl(tmp.path(), &args), "--stiffness 1e308");
    contains_all(&m, &["--stiffness: K1 must be in", "got 1e308"]);
}

/// The messages the audit found unclear name the field and what it takes: an enum given a
/// number, an integer beyond TOML's, a DDPG noise floor above the noise it decays from, an
/// actor weight that is a valid double but beyond the network's single precision.
#[test]
fn refusals_name_the_field_and_what_it_takes() {
    let (tmp, run) = trained("ddpg");
    for (text, kind, wants) in [
        (
            "[control]\nstep_end = 5\n",
            "constant",
            &["field `control.step_end`: must be `settled` or `fixed` (a string), got 5"][..],
        ),
        (
            "[task]\nmax_steps = 99999999999999999999\n",
            "constant",
            &[
                "field `task.max_steps`: 99999999999999999999 is beyond the whole numbers a TOML \
                 file holds",
                "must be in [1, 10000]",
            ],
        ),
        (
            "[ddpg]\nnoise_sigma0 = -0.0\n",
            "ddpg",
            &["field `ddpg.noise_sigma0`: must be at least ddpg.noise_sigma_min = 0.05", "got 0 "],
        ),
    ] {
        let overlay = tmp.path().join("o.toml");
        std::fs::write(&overlay, text).unwrap();
        let m = refused(pegrl(tmp.path(), &["config", kind, "--config", s(&overlay)]), text);
        contains_all(&m, wants);
        assert!(!m.contains("i128") && !m.contains("unit variant") && !m.contains("-0]"), "{m}");
    }
    let mut actor = json(&run.join("actor.txt"));
    actor["network"]["layers"][1]["weights"][0][2] = serde_json::json!(5e299);
    let bad = tmp.path().join("actor.txt");
    std::fs::write(&bad, actor.to_string()).unwrap();
    let m = eval_refused(tmp.path(), &bad, "a weight of 5e299");
    contains_all(
        &m,
        &[
            "actor.txt: field `network.layers[1].weights[0][2]`: 5e299 is beyond the single \
             precision",
            "within ±3.4028235e38",
        ],
    );
}

#[test]
fn an_overlay_naming_another_experiment_names_the_file_and_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let overlay = tmp.path().join("mine.toml");
    std::fs::write(&overlay, "[run]\nexperiment = \"sarsa\"\n").unwrap();
    let out = tmp.path().join("out");
    let args = ["run", "constant", "--episodes", "1", "--config", s(&overlay), "--out", s(&out)];
    let m = refused(pegrl(tmp.path(), &args), "conflicting overlay");
    contains_all(&m, &["mine.toml: field `run.experiment`: is `sarsa`", "`constant` experiment"]);
}

/// A reproduction-shaped folder `<tmp>/repro/sarsa/seed-1` holding a finished sarsa run.
fn reproduction() -> (TempDir, PathBuf, PathBuf) {
    let (tmp, run) = trained("sarsa");
    let repro = tmp.path().join("repro");
    let dir = repro.join("sarsa").join("seed-1");
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["config.toml", "episodes.csv", "steps.csv", "policy.qtable"] {
        std::fs::copy(run.join(f), dir.join(f)).unwrap();
    }
    forge_manifest(&dir);
    (tmp, repro, dir)
}

/// A manifest of the files of the run folder `dir` as they are now, as a forger who edits a
/// file and writes its manifest again would leave it: then the files' contents are all
/// that the readers can check.
fn forge_manifest(dir: &Path) {
    use pegrl::store::{layout::FolderKind, manifest};
    manifest::write(dir, FolderKind::Run, None).unwrap();
}

#[test]
fn compare_refuses_a_damaged_episodes_csv_naming_the_count() {
    let (tmp, repro, dir) = reproduction();
    ok(pegrl(tmp.path(), &["compare", s(&repro)]), "the whole run");
    let episodes = dir.join("episodes.csv");
    let whole = std::fs::read_to_string(&episodes).unwrap();
    let lines: Vec<&str> = whole.lines().collect();
    assert_eq!(lines.len(), 3, "header and 2 episodes: {whole}");
    let nan_reward = {
        let mut fields: Vec<&str> = lines[2].split(',').collect();
        fields[1] = "NaN";
        format!("{}\n{}\n{}\n", lines[0], lines[1], fields.join(","))
    };
    for (damaged, wants) in [
        (format!("{}\n{}\n", lines[0], lines[1]), &["1 episode rows", "run.episodes = 2"][..]),
        (format!("{}\n", lines[0]), &["no episode rows"]),
        (String::new(), &["the file is empty (0 bytes)", "episode,reward,steps"]),
        (nan_reward, &["row 2: field `reward` is NaN"]),
    ] {
        std::fs::write(&episodes, &damaged).unwrap();
        forge_manifest(&dir);
        let m = refused(pegrl(tmp.path(), &["compare", s(&repro)]), &damaged);
        contains_all(&m, &[&format!("{}: ", episodes.display())]);
        contains_all(&m, wants);
    }
}

#[test]
fn a_truncated_steps_csv_is_refused_not_drawn() {
    let (_tmp, _repro, dir) = reproduction();
    let steps = dir.join("steps.csv");
    let whole = std::fs::read_to_string(&steps).unwrap();
    pegrl::store::read_steps(&steps).unwrap();
    let cut: String =
        whole.lines().take(whole.lines().count() - 2).map(|l| format!("{l}\n")).collect();
    std::fs::write(&steps, cut).unwrap();
    forge_manifest(&dir);
    let e = pegrl::store::read_steps(&steps).unwrap_err().to_string();
    contains_all(&e, &[&format!("{}: ", steps.display()), "should have", "incomplete"]);
    // The figures of a reproduction read it: they are refused too.
    let repro = dir.parent().unwrap().parent().unwrap();
    let e = pegrl::report::aggregate::aggregate(repro).unwrap_err().to_string();
    assert!(e.contains("steps.csv"), "{e}");
}

#[test]
fn the_sweep_reader_wants_each_cell_of_the_grid_once() {
    use pegrl::experiment::sweep;
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("sweep.csv");
    let row = |k: [f64; 3], success: f64| {
        format!(
            "{},{},{},4,{success},10,-5,0,0,{},3\n",
            k[0],
            k[1],
            k[2],
            (4.0 * (1.0 - success)) as u64
        )
    };
    let header = "k1,k2,k3,episodes,success_rate,mean_steps,mean_reward,force_limit,bottomed,step_limit,max_force_n\n";
    let cells: Vec<[f64; 3]> = (0..8)
        .map(|i| [1.0 + (i & 1) as f64, 1.0 + (i >> 1 & 1) as f64, 1.0 + (i >> 2) as f64])
        .collect();
    let whole: String = cells.iter().map(|&k| row(k, 0.5)).collect();
    std::fs::write(&path, format!("{header}{whole}")).unwrap();
    assert_eq!(sweep::read_csv(&path).unwrap().len(), 8);
    let mut twice: String = cells[..7].iter().map(|&k| row(k, 0.5)).collect();
    twice.push_str(&row(cells[0], 0.5));
    std::fs::write(&path, format!("{header}{twice}")).unwrap();
    let e = sweep::read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("row 8: the cell (1, 1, 1) appears twice"), "{e}");
    // Eight rows, each once, but one with a K3 that no row has as K1: not the cube.
    let mut off: String = cells[..7].iter().map(|&k| row(k, 0.5)).collect();
    off.push_str(&row([2.0, 2.0, 3.0], 0.5));
    std::fs::write(&path, format!("{header}{off}")).unwrap();
    let e = sweep::read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("row 8: K2 or K3 is not a K1 value of the grid [1.0, 2.0]"), "{e}");
    let mut odd: String = cells[..7].iter().map(|&k| row(k, 0.5)).collect();
    odd.push_str(&row(cells[7], 1.5));
    std::fs::write(&path, format!("{header}{odd}")).unwrap();
    let e = sweep::read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("row 8: success_rate in [0, 1]"), "{e}");
}

/// The files of `fuzz/corpus/<target>/` and `fuzz/regressions/<target>/`, at least one.
fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut files = Vec::new();
    for folder in ["corpus", "regressions"] {
        let Ok(entries) = std::fs::read_dir(root.join(folder).join(target)) else { continue };
        for e in entries {
            let path = e.unwrap().path();
            files.push((path.clone(), std::fs::read(&path).unwrap()));
        }
    }
    assert!(!files.is_empty(), "no corpus for {target}");
    files
}

#[test]
fn the_fuzz_corpora_replay_without_a_panic() {
    use pegrl::config::ExperimentConfig;
    use pegrl::config::kind::ExperimentKind;
    use pegrl::store::{check_policy, parse_policy};
    let p = Path::new("fuzz.input");
    let mut parsed = 0;
    for target in ["policy_qtable", "policy_actor"] {
        for (_, bytes) in corpus(target) {
            let Ok(text) = std::str::from_utf8(&bytes) else { continue };
            if let Ok(policy) = parse_policy(text, p) {
                parsed += 1;
                for kind in [ExperimentKind::Sarsa, ExperimentKind::Position, ExperimentKind::Ddpg]
                {
                    let _ = check_policy(&policy, &ExperimentConfig::defaults(kind));
                }
            }
        }
    }
    assert!(parsed > 0, "no corpus file is a policy: the corpus lost its seeds");
    for (path, bytes) in corpus("config_overlay") {
        let Ok(text) = std::str::from_utf8(&bytes) else { continue };
        let Ok(value) = toml::from_str::<toml::Value>(text) else { continue };
        if let Ok(config) = pegrl::config::overlay::resolve_value(None, value, "fuzz.toml") {
            let back = toml::from_str::<toml::Value>(&config.to_toml()).unwrap();
            let again = pegrl::config::overlay::resolve_value(
                Some(config.run.experiment),
                back,
                "config.toml",
            );
            assert_eq!(again.ok().as_ref(), Some(&config), "{}: no round trip", path.display());
        }
    }
    for (_, bytes) in corpus("episodes_csv") {
        let _ = pegrl::store::parse_episodes(&bytes, p);
    }
    for (_, bytes) in corpus("steps_csv") {
        let _ = pegrl::store::parse_steps(&bytes, p);
    }
    let mut sweeps = 0;
    for (_, bytes) in corpus("sweep_csv") {
        use pegrl::experiment::sweep;
        if let Ok(rows) = sweep::parse_csv(&bytes, p) {
            sweeps += 1;
            let _ = (sweep::heat_map(&rows), sweep::best(&rows), sweep::best_uniform(&rows));
        }
    }
    assert!(sweeps > 0, "no sweep_csv corpus file is a sweep: the corpus lost its seeds");
    let mut tables = 0;
    for (_, bytes) in corpus("robustness_csv") {
        use pegrl::report::robustness;
        if let Ok(rows) =
            <robustness::RobustnessRow as pegrl::store::record::Table>::parse(&bytes, p)
        {
            tables += 1;
            let _ = (robustness::claims(&rows), robustness::markdown(&rows, None, &[]));
        }
    }
    assert!(tables > 0, "no robustness_csv corpus file is a table: the corpus lost its seeds");
}

/// Every weight and bias of `value` (an actor file's JSON) set to ±`v`, alternating.
fn set_every_parameter(value: &mut serde_json::Value, v: f64, sign: &mut f64) {
    match value {
        serde_json::Value::Number(_) => {
            *sign = -*sign;
            *value = serde_json::json!(*sign * v);
        }
        serde_json::Value::Array(items) => {
            items.iter_mut().for_each(|x| set_every_parameter(x, v, sign))
        }
        _ => {}
    }
}

#[test]
fn an_actor_whose_activations_overflow_is_refused_at_its_first_step() {
    let (tmp, run) = trained("ddpg");
    let mut actor = json(&run.join("actor.txt"));
    for layer in actor["network"]["layers"].as_array_mut().unwrap() {
        for key in ["weights", "bias"] {
            set_every_parameter(&mut layer[key], 3e38, &mut 1.0);
        }
    }
    let huge = tmp.path().join("huge.txt");
    std::fs::write(&huge, serde_json::to_string(&actor).unwrap()).unwrap();
    // Finite weights, so the file itself is a valid actor…
    let out = tmp.path().join("eval");
    let args = ["eval", "--policy", s(&huge), "--episodes", "2", "--out", s(&out)];
    let m = fails(pegrl(tmp.path(), &args), "eval of an overflowing actor");
    // …but its activations overflow: the evaluation stops there, naming where, and writes
    // no finished folder (before, ReLU turned the NaN into 0 and eval exited 0).
    contains_all(&m, &["episode 1", "adjustment step 1", "NaN", "outside the action space"]);
    assert!(!out.join("DONE").exists());
}
