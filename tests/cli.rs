//! The `pegrl` binary end to end: run folders, reproducibility, eval, calibrate, and the
//! refusal of bad input without leaving files behind.
//!
//! Every command runs with its working directory inside a fresh temporary folder, so a
//! default output path can never land in the repository, and the whole temporary folder
//! can be checked for stray files after a failure. Runs are 2 or 3 episodes: the point is
//! the contract of the command line, not what is learned.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use tempfile::TempDir;

mod cli_support;
use cli_support::{fails, ok, pegrl, s, stderr, stdout, tiny_reproduction};

const EPISODES_HEADER: &str = "episode,reward,steps,depth_mm,success,max_force_n,outcome";
const STEPS_HEADER: &str = "episode,step,depth_mm,fx,fy,fz,mx,my,theta_x_deg,theta_y_deg,k1,k2,k3,dx_mm,reward,duration_s,settled";
const QTABLE_HEADER: &str = "{\n  \"format\": \"pegrl-qtable\",\n  \"version\": 2,\n";

/// File names directly in `dir`.
fn names(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// Every path below `dir`, relative to it, folders included.
fn tree(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, dir: &Path, acc: &mut BTreeSet<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            acc.insert(p.strip_prefix(root).unwrap().to_string_lossy().into_owned());
            if p.is_dir() {
                walk(root, &p, acc);
            }
        }
    }
    let mut acc = BTreeSet::new();
    walk(dir, dir, &mut acc);
    acc
}

#[track_caller]
fn assert_no_temp_files(dir: &Path) {
    let hidden: Vec<_> = names(dir).into_iter().filter(|n| n.starts_with('.')).collect();
    assert!(hidden.is_empty(), "{}: temporary files left: {hidden:?}", dir.display());
}

/// The `--out` folder of a refused command: absent, or created but empty.
#[track_caller]
fn assert_untouched(out: &Path) {
    if out.exists() {
        let left = names(out);
        assert!(left.is_empty(), "{}: files created by a failed command: {left:?}", out.display());
    }
}

/// `tree(root)` after a refused command, leaving out its `--out` folder, which may have been
/// created as long as it stayed empty (checked by [`assert_untouched`]).
#[track_caller]
fn tree_after_refusal(root: &Path, out: &Path) -> BTreeSet<String> {
    assert_untouched(out);
    let mut t = tree(root);
    if let Ok(rel) = out.strip_prefix(root) {
        t.remove(&*rel.to_string_lossy());
    }
    t
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn read_text(path: &Path) -> String {
    String::from_utf8(read(path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Header and rows of a CSV written by pegrl (no quoting is ever needed in its files).
fn csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = read_text(path);
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_else(|| panic!("{}: empty", path.display())).to_string();
    let width = header.split(',').count();
    let rows: Vec<Vec<String>> = lines
        .map(|l| {
            let row: Vec<String> = l.split(',').map(str::to_string).collect();
            assert_eq!(row.len(), width, "{}: row `{l}` has the wrong width", path.display());
            row
        })
        .collect();
    (header, rows)
}

/// Width and height from the IHDR chunk of a PNG.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = read(path);
    assert!(bytes.len() > 24, "{}: too short for a PNG", path.display());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}: not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}: first chunk is not IHDR", path.display());
    let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// `pegrl run <experiment> --episodes <n> --seed <seed> --out <root>/<name>`.
fn run(root: &Path, experiment: &str, episodes: u32, seed: u64, name: &str) -> PathBuf {
    let out = root.join(name);
    let stdout = ok(
        pegrl(
            root,
            &[
                "run",
                experiment,
                "--episodes",
                &episodes.to_string(),
                "--seed",
                &seed.to_string(),
                "--out",
                s(&out),
            ],
        ),
        &format!("run {experiment}"),
    );
    assert!(stdout.contains(experiment), "run {experiment}: summary missing: {stdout}");
    out
}

/// Check the complete run folder of `experiment` with `episodes` episodes.
fn check_run_folder(dir: &Path, experiment: &str, episodes: usize) {
    let what = format!("{experiment} ({})", dir.display());
    let files = names(dir);
    for f in ["config.toml", "episodes.csv", "steps.csv", "figure.png", "figure.svg", "DONE"] {
        assert!(files.contains(f), "{what}: {f} missing; have {files:?}");
    }
    let qtable = matches!(experiment, "sarsa" | "position");
    let actor = experiment == "ddpg";
    assert_eq!(files.contains("policy.qtable"), qtable, "{what}: policy.qtable, have {files:?}");
    assert_eq!(files.contains("actor.txt"), actor, "{what}: actor.txt, have {files:?}");
    assert_no_temp_files(dir);

    let (header, rows) = csv(&dir.join("episodes.csv"));
    assert_eq!(header, EPISODES_HEADER, "{what}");
    assert_eq!(rows.len(), episodes, "{what}: episode rows");
    let (step_header, step_rows) = csv(&dir.join("steps.csv"));
    assert_eq!(step_header, STEPS_HEADER, "{what}");
    assert!(!step_rows.is_empty(), "{what}: no step rows");
    for (i, row) in rows.iter().enumerate() {
        let k = i + 1;
        assert_eq!(row[0], k.to_string(), "{what}: episode number of row {k}");
        assert!(row[1].parse::<f64>().is_ok_and(f64::is_finite), "{what}: reward {row:?}");
        let steps: usize = row[2].parse().unwrap_or_else(|_| panic!("{what}: steps {row:?}"));
        assert!(steps >= 1, "{what}: an episode takes at least one step: {row:?}");
        assert!(row[3].parse::<f64>().is_ok_and(f64::is_finite), "{what}: depth {row:?}");
        assert!(row[4] == "true" || row[4] == "false", "{what}: success {row:?}");
        assert!(row[5].parse::<f64>().is_ok_and(|f| f >= 0.0), "{what}: max force {row:?}");
        assert!(
            ["success", "force_limit", "bottomed", "step_limit"].contains(&row[6].as_str()),
            "{what}: outcome {row:?}"
        );
        assert_eq!(row[4] == "true", row[6] == "success", "{what}: success vs outcome {row:?}");
        let mine: Vec<&Vec<String>> = step_rows.iter().filter(|r| r[0] == row[0]).collect();
        assert_eq!(mine.len(), steps, "{what}: steps.csv rows of episode {k}");
        let numbers: Vec<String> = mine.iter().map(|r| r[1].clone()).collect();
        let want: Vec<String> = (1..=steps).map(|n| n.to_string()).collect();
        assert_eq!(numbers, want, "{what}: step numbers of episode {k}");
    }
    let total: usize = rows.iter().map(|r| r[2].parse::<usize>().unwrap()).sum();
    assert_eq!(step_rows.len(), total, "{what}: steps.csv rows outside any episode");
    for r in &step_rows {
        // Columns 10–13 are the action, k1 k2 k3 or dx_mm, the other kind's empty; 16 is
        // `settled`.
        for (j, v) in r.iter().enumerate() {
            if !(10..=13).contains(&j) && j != 16 {
                assert!(v.parse::<f64>().is_ok_and(f64::is_finite), "{what}: step row {r:?}");
            }
        }
        let given: Vec<bool> = r[10..14].iter().map(|v| !v.is_empty()).collect();
        assert!(
            given == [true, true, true, false] || given == [false, false, false, true],
            "{what}: the action of {r:?} is neither a stiffness nor a move"
        );
        for v in r[10..14].iter().filter(|v| !v.is_empty()) {
            assert!(v.parse::<f64>().is_ok_and(f64::is_finite), "{what}: action in {r:?}");
        }
        assert!(r[15].parse::<f64>().is_ok_and(|d| d > 0.0), "{what}: duration in {r:?}");
        assert!(r[16] == "true" || r[16] == "false", "{what}: settled in {r:?}");
    }

    assert_eq!(png_size(&dir.join("figure.png")), (1200, 1000), "{what}: figure.png size");
    let svg = read_text(&dir.join("figure.svg"));
    assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"), "{what}: figure.svg");
    if qtable {
        assert!(read_text(&dir.join("policy.qtable")).starts_with(QTABLE_HEADER), "{what}");
    }
    if actor {
        assert!(!read(&dir.join("actor.txt")).is_empty(), "{what}: empty actor.txt");
    }
    let config = read_text(&dir.join("config.toml"));
    let config: toml::Table = config.parse().unwrap_or_else(|e| panic!("{what}: config: {e}"));
    let run = config["run"].as_table().expect("[run]");
    assert_eq!(run["experiment"].as_str(), Some(experiment), "{what}: run.experiment");
    assert_eq!(run["episodes"].as_integer(), Some(episodes as i64), "{what}: run.episodes");
}

#[test]
fn every_experiment_writes_a_complete_run_folder() {
    let root = TempDir::new().unwrap();
    for experiment in ["constant", "position", "fuzzy", "sarsa", "ddpg"] {
        let dir = run(root.path(), experiment, 2, 3, experiment);
        check_run_folder(&dir, experiment, 2);
        let config: toml::Table = read_text(&dir.join("config.toml")).parse().unwrap();
        assert_eq!(config["run"]["seed"].as_integer(), Some(3), "{experiment}: run.seed");
    }
    // Nothing but the five run folders: no default `runs/` folder, no stray files.
    let want: BTreeSet<String> =
        ["constant", "position", "fuzzy", "sarsa", "ddpg"].map(String::from).into();
    assert_eq!(names(root.path()), want);
}

const RUN_FILES: [&str; 3] = ["config.toml", "episodes.csv", "steps.csv"];

#[track_caller]
fn assert_same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        assert!(read(&a.join(f)) == read(&b.join(f)), "{f} differs between {a:?} and {b:?}");
    }
}

#[test]
fn same_seed_is_byte_identical_and_another_seed_differs() {
    let root = TempDir::new().unwrap();
    let a = run(root.path(), "sarsa", 2, 3, "a");
    let b = run(root.path(), "sarsa", 2, 3, "b");
    assert_same_files(&a, &b, &RUN_FILES);
    assert_same_files(&a, &b, &["policy.qtable"]);
    let c = run(root.path(), "sarsa", 2, 4, "c");
    assert!(
        read(&a.join("steps.csv")) != read(&c.join("steps.csv")),
        "seeds 3 and 4 gave the same steps.csv"
    );
}

#[test]
fn ddpg_same_seed_is_byte_identical_and_another_seed_differs() {
    let root = TempDir::new().unwrap();
    let a = run(root.path(), "ddpg", 2, 3, "a");
    let b = run(root.path(), "ddpg", 2, 3, "b");
    assert_same_files(&a, &b, &RUN_FILES);
    assert_same_files(&a, &b, &["actor.txt"]);
    let c = run(root.path(), "ddpg", 2, 4, "c");
    assert!(
        read(&a.join("steps.csv")) != read(&c.join("steps.csv")),
        "seeds 3 and 4 gave the same steps.csv"
    );
}

#[test]
fn resolved_config_reproduces_the_run() {
    let root = TempDir::new().unwrap();
    let a = run(root.path(), "sarsa", 2, 3, "a");
    let b = root.path().join("b");
    let config = a.join("config.toml");
    ok(
        pegrl(root.path(), &["run", "sarsa", "--config", s(&config), "--out", s(&b)]),
        "run sarsa --config <run>/config.toml",
    );
    check_run_folder(&b, "sarsa", 2);
    assert_same_files(&a, &b, &RUN_FILES);
    assert_same_files(&a, &b, &["policy.qtable"]);
}

fn shipped(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments").join(file)
}

#[test]
fn shipped_overlays_give_the_runs_of_the_built_in_defaults() {
    let root = TempDir::new().unwrap();
    for experiment in ["position", "ddpg"] {
        let a = run(root.path(), experiment, 2, 3, &format!("{experiment}-a"));
        let b = root.path().join(format!("{experiment}-b"));
        let overlay = shipped(&format!("{experiment}.toml"));
        let args = ["run", experiment, "--episodes", "2", "--seed", "3", "--config", s(&overlay)];
        ok(pegrl(root.path(), &[&args[..], &["--out", s(&b)]].concat()), "run --config overlay");
        assert_same_files(&a, &b, &RUN_FILES);
    }
}

#[test]
fn config_reference_is_the_shipped_defaults_file() {
    let root = TempDir::new().unwrap();
    let text = ok(pegrl(root.path(), &["config", "--reference"]), "config --reference");
    assert!(
        text == read_text(&shipped("defaults.toml")),
        "experiments/defaults.toml is stale: regenerate it with \
         `target/release/pegrl config --reference > experiments/defaults.toml`"
    );
    // Without --reference: the bare resolved configuration, the overlay applied.
    let overlay = root.path().join("over.toml");
    std::fs::write(&overlay, "[sarsa]\nepsilon = 0.25\n").unwrap();
    let text = ok(pegrl(root.path(), &["config", "sarsa", "--config", s(&overlay)]), "config");
    assert!(text.starts_with("[run]\nexperiment = \"sarsa\"\n"), "{text}");
    assert!(text.contains("epsilon = 0.25\n"), "{text}");
}

#[test]
fn bad_ranges_and_shards_name_the_flag_and_the_expected_form() {
    let root = TempDir::new().unwrap();
    let policy = root.path().join("policy.qtable");
    for (args, flag, form) in [
        (vec!["eval", "--policy", s(&policy), "--offset-mm", "3..1"], "--offset-mm", "A ≤ B"),
        (vec!["eval", "--policy", s(&policy), "--tilt-deg", "x..2"], "--tilt-deg", "A..B"),
        (vec!["reproduce", "--shard", "0/2"], "--shard", "1 ≤ I ≤ N"),
        (vec!["reproduce", "--shard", "two"], "--shard", "I/N"),
    ] {
        let err = fails(pegrl(root.path(), &args), &args.join(" "));
        assert!(err.contains(flag) && err.contains(form), "{args:?}: {err}");
        assert!(err.contains(args[args.len() - 1]), "the value is not echoed: {err}");
    }
    assert_eq!(names(root.path()), BTreeSet::new(), "a refused command wrote files");
}

/// `pegrl eval --policy <policy> --episodes 3 --seed <seed> --out <out> extra…`.
fn eval(root: &Path, policy: &Path, seed: u64, out: &Path, extra: &[&str]) {
    let seed = seed.to_string();
    let mut args =
        vec!["eval", "--policy", s(policy), "--episodes", "3", "--seed", &seed, "--out", s(out)];
    args.extend_from_slice(extra);
    let stdout = ok(pegrl(root, &args), &format!("eval {}", policy.display()));
    assert!(stdout.contains("eval"), "eval: summary missing: {stdout}");
}

fn check_eval_folder(dir: &Path) {
    let files = names(dir);
    for f in ["config.toml", "episodes.csv", "steps.csv", "DONE"] {
        assert!(files.contains(f), "{}: {f} missing; have {files:?}", dir.display());
    }
    // The evaluated policy is the loaded one: it is not saved again.
    assert!(!files.contains("policy.qtable") && !files.contains("actor.txt"), "{files:?}");
    assert_no_temp_files(dir);
    let (header, rows) = csv(&dir.join("episodes.csv"));
    assert_eq!(header, EPISODES_HEADER);
    assert_eq!(rows.len(), 3, "{}: eval episode rows", dir.display());
    let (header, step_rows) = csv(&dir.join("steps.csv"));
    assert_eq!(header, STEPS_HEADER);
    let total: usize = rows.iter().map(|r| r[2].parse::<usize>().unwrap()).sum();
    assert_eq!(step_rows.len(), total, "{}: steps.csv rows", dir.display());
}

/// Evaluate `policy` twice with one seed and once under another start distribution.
fn check_eval(root: &Path, policy: &Path) {
    let before = read(policy);
    let e1 = root.join("e1");
    let e2 = root.join("e2");
    eval(root, policy, 7, &e1, &[]);
    check_eval_folder(&e1);
    eval(root, policy, 7, &e2, &[]);
    assert_same_files(&e1, &e2, &RUN_FILES);
    assert!(read(policy) == before, "{}: changed by eval", policy.display());

    let e3 = root.join("e3");
    eval(root, policy, 7, &e3, &["--tilt-deg", "2..4", "--offset-mm", "0..0.5"]);
    check_eval_folder(&e3);
    assert!(read(policy) == before, "{}: changed by eval", policy.display());
    let config: toml::Table = read_text(&e3.join("config.toml")).parse().unwrap();
    let floats = |field: &str| -> Vec<f64> {
        config["task"][field]
            .as_array()
            .unwrap_or_else(|| panic!("task.{field} is not an array"))
            .iter()
            .map(|v| v.as_float().expect("a float"))
            .collect()
    };
    assert_eq!(floats("tilt_deg"), [2.0, 4.0], "task.tilt_deg of the eval");
    assert_eq!(floats("offset_mm"), [0.0, 0.5], "task.offset_mm of the eval");
    assert_eq!(config["run"]["episodes"].as_integer(), Some(3));
    assert_eq!(config["run"]["seed"].as_integer(), Some(7));
    // Another start distribution gives other episodes.
    assert!(read(&e1.join("steps.csv")) != read(&e3.join("steps.csv")));
    assert_no_temp_files(policy.parent().unwrap());
}

#[test]
fn eval_of_a_sarsa_qtable() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "sarsa", 2, 3, "run");
    let before = names(&dir);
    check_eval(root.path(), &dir.join("policy.qtable"));
    assert_eq!(names(&dir), before, "eval wrote into the run folder");
}

#[test]
fn eval_of_a_run_folder_finds_its_policy() {
    let root = TempDir::new().unwrap();
    for experiment in ["sarsa", "ddpg"] {
        let dir = run(root.path(), experiment, 2, 3, experiment);
        let out = root.path().join(format!("{experiment}-eval"));
        eval(root.path(), &dir, 7, &out, &[]);
        check_eval_folder(&out);
    }
    let empty = root.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&empty), "--out", "x"]),
        "eval of a folder without a policy",
    );
    assert!(err.contains("policy.qtable or actor.txt") && err.contains(s(&empty)), "{err}");
}

#[test]
fn eval_of_a_ddpg_actor() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "ddpg", 2, 3, "run");
    let before = names(&dir);
    check_eval(root.path(), &dir.join("actor.txt"));
    assert_eq!(names(&dir), before, "eval wrote into the run folder");
}

#[test]
fn calibrate_identifies_the_payload() {
    let root = TempDir::new().unwrap();
    let out = root.path().join("cal");
    let stdout = ok(pegrl(root.path(), &["calibrate", "--out", s(&out)]), "calibrate");
    let line = stdout
        .lines()
        .find(|l| l.contains("mass"))
        .unwrap_or_else(|| panic!("calibrate: no mass printed:\n{stdout}"));
    // The first number on the line, before `kg`, is the identified mass.
    let identified: f64 = line
        .split_whitespace()
        .find_map(|w| w.trim_matches(|c: char| c == ',' || c == '(').parse().ok())
        .unwrap_or_else(|| panic!("calibrate: no number on `{line}`"));
    let truth = pegrl::sim::sensor::SensorConfig::default().payload_mass_kg;
    assert!(
        (identified - truth).abs() < 0.02 * truth,
        "identified mass {identified} kg, true {truth} kg: `{line}`"
    );

    let files = names(&out);
    assert!(files.contains("calibration.csv"), "{files:?}");
    assert_no_temp_files(&out);
    let (header, rows) = csv(&out.join("calibration.csv"));
    assert!(header.contains("fx"), "calibration.csv header `{header}`");
    assert!(rows.len() >= 10, "calibration.csv: {} rows", rows.len());
    for r in &rows {
        assert!(r.iter().all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)), "row {r:?}");
    }
    let pngs: Vec<_> = files.iter().filter(|f| f.ends_with(".png")).collect();
    assert_eq!(pngs.len(), 1, "calibrate: one figure PNG expected, have {files:?}");
    let (w, h) = png_size(&out.join(pngs[0]));
    assert!(w >= 400 && h >= 300, "calibration figure {w}×{h}");
    assert!(files.iter().any(|f| f.ends_with(".svg")), "calibrate: no SVG, have {files:?}");
}

// ---- bad input: refused with a message, and nothing written ----

#[test]
fn unknown_experiment_name_is_refused() {
    let root = TempDir::new().unwrap();
    let out = root.path().join("out");
    let err = fails(pegrl(root.path(), &["run", "foo", "--out", s(&out)]), "run foo");
    assert!(err.contains("foo"), "{err}");
    for name in ["constant", "position", "fuzzy", "sarsa", "ddpg"] {
        assert!(err.contains(name), "the allowed name {name} is not listed: {err}");
    }
    assert_eq!(tree_after_refusal(root.path(), &out), BTreeSet::new());
}

#[test]
fn zero_episodes_are_refused() {
    let root = TempDir::new().unwrap();
    let out = root.path().join("out");
    let err = fails(
        pegrl(root.path(), &["run", "sarsa", "--episodes", "0", "--out", s(&out)]),
        "--episodes 0",
    );
    assert!(err.contains("--episodes"), "{err}");
    assert_eq!(tree_after_refusal(root.path(), &out), BTreeSet::new());
}

/// Run `pegrl run sarsa --config <file holding text> --out out`; expect a refusal
/// naming the file and every one of `mentions`.
fn refused_config(text: &str, mentions: &[&str]) {
    let root = TempDir::new().unwrap();
    let config = root.path().join("exp.toml");
    std::fs::write(&config, text).unwrap();
    let out = root.path().join("out");
    let err = fails(
        pegrl(
            root.path(),
            &["run", "sarsa", "--episodes", "2", "--config", s(&config), "--out", s(&out)],
        ),
        &format!("config {text:?}"),
    );
    assert!(err.contains("exp.toml"), "the file is not named: {err}");
    for m in mentions {
        assert!(err.contains(m), "`{m}` not named: {err}");
    }
    assert_eq!(tree_after_refusal(root.path(), &out), BTreeSet::from(["exp.toml".to_string()]));
}

#[test]
fn config_with_an_unknown_field_is_refused() {
    refused_config("[task]\nbogus = 1\n", &["bogus"]);
}

#[test]
fn config_with_an_out_of_range_value_is_refused() {
    refused_config("[geometry]\nhole_diameter_mm = 9.0\n", &["geometry.hole_diameter_mm"]);
}

#[test]
fn a_bad_hole_depth_is_named_not_the_success_depth_checked_against_it() {
    refused_config("[geometry]\nhole_depth_mm = -3.0\n", &["geometry.hole_depth_mm", "-3"]);
}

#[test]
fn config_with_a_reversed_tilt_range_is_refused() {
    refused_config("[task]\ntilt_deg = [10.0, 5.0]\n", &["task.tilt_deg"]);
}

#[test]
fn config_of_another_experiment_is_refused() {
    refused_config("[run]\nexperiment = \"ddpg\"\n", &["run.experiment", "ddpg", "sarsa"]);
}

#[test]
fn missing_config_file_is_refused() {
    let root = TempDir::new().unwrap();
    let config = root.path().join("no-such-experiment.toml");
    let out = root.path().join("out");
    let err = fails(
        pegrl(root.path(), &["run", "sarsa", "--config", s(&config), "--out", s(&out)]),
        "missing config",
    );
    assert!(err.contains(s(&config)), "the path is not named: {err}");
    assert_eq!(tree_after_refusal(root.path(), &out), BTreeSet::new());
}

#[test]
fn eval_of_a_missing_policy_is_refused() {
    let root = TempDir::new().unwrap();
    let policy = root.path().join("policy.qtable");
    let out = root.path().join("out");
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--out", s(&out)]),
        "eval of a missing policy",
    );
    assert!(err.contains(s(&policy)), "the path is not named: {err}");
    assert_eq!(tree_after_refusal(root.path(), &out), BTreeSet::new());
}

#[test]
fn eval_of_a_malformed_qtable_is_refused() {
    let root = TempDir::new().unwrap();
    let policy = root.path().join("broken.qtable");
    let garbage = format!("{QTABLE_HEADER}\nthis is not a Q-table\n\u{1}\u{2} junk 42\n");
    std::fs::write(&policy, &garbage).unwrap();
    let out = root.path().join("out");
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--out", s(&out)]),
        "eval of a malformed Q-table",
    );
    assert!(err.contains(s(&policy)), "the file is not named: {err}");
    let has_line_number = err
        .match_indices("line ")
        .any(|(i, m)| err[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()));
    assert!(has_line_number, "no line number: {err}");
    assert_eq!(read_text(&policy), garbage, "the malformed file was changed");
    assert_eq!(
        tree_after_refusal(root.path(), &out),
        BTreeSet::from(["broken.qtable".to_string()])
    );
}

#[test]
fn tilt_that_is_not_a_range_is_refused() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "sarsa", 2, 3, "run");
    let before = tree(root.path());
    let out = root.path().join("out");
    let policy = dir.join("policy.qtable");
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--tilt-deg", "5", "--out", s(&out)]),
        "--tilt-deg 5",
    );
    assert!(err.contains("tilt-deg"), "{err}");
    assert!(err.contains('5'), "{err}");
    assert_eq!(
        tree_after_refusal(root.path(), &out),
        before,
        "files appeared after a refused eval"
    );
}

#[test]
fn unwritable_out_is_refused_without_partial_files() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "sarsa", 2, 3, "run");
    let file = root.path().join("F");
    std::fs::write(&file, b"a regular file").unwrap();
    let before = tree(root.path());
    let out = file.join("sub");
    let policy = dir.join("policy.qtable");
    let commands: [(&str, Vec<&str>); 3] = [
        ("run", vec!["run", "sarsa", "--episodes", "2", "--out", s(&out)]),
        ("eval", vec!["eval", "--policy", s(&policy), "--episodes", "2", "--out", s(&out)]),
        ("calibrate", vec!["calibrate", "--out", s(&out)]),
    ];
    for (what, args) in commands {
        let err = fails(pegrl(root.path(), &args), &format!("{what} --out F/sub"));
        assert!(err.contains(s(&out)) || err.contains(s(&file)), "{what}: path not named: {err}");
        assert_eq!(tree(root.path()), before, "{what}: files appeared after a refused command");
        assert_eq!(read(&file), b"a regular file", "{what}: F was changed");
    }
}

#[test]
fn no_progress_bar_control_characters_when_not_a_terminal() {
    let root = TempDir::new().unwrap();
    let out = root.path().join("run");
    let run_out = pegrl(root.path(), &["run", "sarsa", "--episodes", "3", "--out", s(&out)]);
    let run_err = stderr(&run_out);
    ok(run_out, "run sarsa");
    let e = root.path().join("eval");
    let policy = out.join("policy.qtable");
    let eval_out =
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--episodes", "3", "--out", s(&e)]);
    let eval_err = stderr(&eval_out);
    ok(eval_out, "eval");
    for (what, err) in [("run", run_err), ("eval", eval_err)] {
        assert!(!err.contains('\r'), "{what}: carriage return on stderr: {err:?}");
        assert!(!err.contains("\x1b["), "{what}: escape sequence on stderr: {err:?}");
    }
}

#[test]
fn reused_out_folder_needs_force_and_then_holds_no_stale_policy() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "sarsa", 2, 3, "x");
    let args = ["run", "constant", "--episodes", "2", "--seed", "3", "--out", s(&dir)];
    let err = fails(pegrl(root.path(), &args), "run into a finished run");
    assert!(err.contains("--force") && err.contains(s(&dir)), "{err}");
    ok(pegrl(root.path(), &[&args[..], &["--force"]].concat()), "run --force");
    check_run_folder(&dir, "constant", 2);
    assert!(!dir.join("policy.qtable").exists(), "the sarsa policy is left");
}

#[test]
fn qtable_of_an_unknown_experiment_names_the_file() {
    let root = TempDir::new().unwrap();
    let dir = run(root.path(), "sarsa", 2, 3, "run");
    let text = read_text(&dir.join("policy.qtable"));
    assert!(text.contains("\"experiment\": \"sarsa\""), "{text}");
    let policy = root.path().join("other.qtable");
    std::fs::write(&policy, text.replace("\"experiment\": \"sarsa\"", "\"experiment\": \"foo\""))
        .unwrap();
    let out = root.path().join("out");
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--out", s(&out)]),
        "eval of a Q-table of experiment foo",
    );
    assert!(err.contains("foo"), "{err}");
    assert!(err.contains(s(&policy)), "the file is not named: {err}");
    assert_untouched(&out);
}

#[test]
fn check_exits_one_naming_the_metric_and_zero_when_bounds_hold() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rep");
    let dir_s = dir.to_str().unwrap();
    let out = tiny_reproduction(tmp.path(), &dir, &[]);
    assert!(out.contains("Episodes to converge"), "Table 3 printed:\n{out}");
    assert!(dir.join("table3.md").exists() && dir.join("figures").is_dir());
    let write = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let impossible = write(
        "impossible.toml",
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 2.0\nwhy = \"cannot hold\"\n",
    );
    let easy = write(
        "easy.toml",
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0.0\nwhy = \"always holds\"\n",
    );
    let failed = pegrl(
        tmp.path(),
        &["check", "--reuse", "--dir", dir_s, "--expect", impossible.to_str().unwrap()],
    );
    assert_eq!(failed.status.code(), Some(1), "stderr: {}", stderr(&failed));
    let text = stdout(&failed);
    assert!(text.contains("FAIL sarsa.success_rate") && text.contains("[2, ∞)"), "{text}");
    let passed = pegrl(
        tmp.path(),
        &["check", "--reuse", "--dir", dir_s, "--expect", easy.to_str().unwrap()],
    );
    assert_eq!(passed.status.code(), Some(0), "stdout: {}", stdout(&passed));
    assert!(stdout(&passed).contains("PASS sarsa.success_rate"));

    // Reproduce evaluated every saved policy: `eval/` is what `pegrl eval --policy <run>`
    // writes there with its defaults, byte for byte, and `check` reads it.
    for (experiment, policy) in [("sarsa", "policy.qtable"), ("ddpg", "actor.txt")] {
        let run = dir.join(experiment).join("seed-1");
        let saved = tmp.path().join(format!("{experiment}-eval"));
        std::fs::rename(run.join("eval"), &saved).unwrap();
        ok(
            pegrl(tmp.path(), &["eval", "--policy", s(&run.join(policy))]),
            &format!("eval of the reproduced {experiment} policy"),
        );
        assert_same_files(&saved, &run.join("eval"), &RUN_FILES);
        let (_, rows) = csv(&run.join("eval").join("episodes.csv"));
        assert_eq!(rows.len(), 100, "{experiment}: the evaluation's episodes");
    }
    assert!(!dir.join("fuzzy").join("seed-1").join("eval").exists(), "fuzzy has no policy");
    let policy = write(
        "policy.toml",
        "seeds = 1\n[[bound]]\nmetric = \"ddpg.policy_success\"\nmin = 0.0\n\
         [[bound]]\nmetric = \"fuzzy.policy_success\"\nmin = 0.0\n",
    );
    let read_back = pegrl(
        tmp.path(),
        &["check", "--reuse", "--dir", dir_s, "--expect", policy.to_str().unwrap()],
    );
    let text = stdout(&read_back);
    assert_eq!(read_back.status.code(), Some(1), "{text}");
    assert!(text.contains("PASS ddpg.policy_success"), "{text}");
    assert!(text.contains("FAIL fuzzy.policy_success = NaN"), "{text}");
}

#[test]
fn a_closed_stdout_ends_quietly_after_the_results_are_written() {
    // `pegrl run … | head -0`: the reader is gone before the summary line is printed.
    let tmp = TempDir::new().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_pegrl"))
        .args(["run", "constant", "--episodes", "3", "--out", "piped"])
        .current_dir(tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the pegrl binary starts");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "the binary panicked on a closed pipe:\n{err}");
    // Status 1, not 0: the output was cut short (README, "Output and exit status").
    assert_eq!(out.status.code(), Some(1), "stderr:\n{err}");
    let done = tmp.path().join("piped").join("DONE");
    assert!(done.exists(), "the run folder was finished before the summary line");
}

#[test]
fn constant_stiffness_flag_sets_k1_k2_k3_and_bad_values_are_refused_without_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c");
    ok(
        pegrl(
            tmp.path(),
            &["run", "constant", "--episodes", "2", "--stiffness", "4,1,0.1", "--out", s(&out)],
        ),
        "run constant --stiffness",
    );
    let config = read_text(&out.join("config.toml"));
    assert!(config.contains("[constant]\nstiffness = [4.0, 1.0, 0.1]"), "{config}");
    let (_, steps) = csv(&out.join("steps.csv"));
    assert!(steps.iter().all(|r| r[10..14] == ["4.0", "1.0", "0.1", ""]), "{:?}", steps[0]);
    for (value, needle) in [
        ("1,2", "three values"),
        ("1,2,3,4", "three values"),
        ("1,NaN,2", "not a stiffness"),
        ("1,0,2", "not a stiffness"),
        ("1,-1,2", "not a stiffness"),
        ("1,9,2", "stiffness_range"),
        ("", "not a stiffness"),
    ] {
        let bad = tmp.path().join("bad");
        let before = tree(tmp.path());
        let err = fails(
            pegrl(
                tmp.path(),
                &[
                    "run",
                    "constant",
                    "--episodes",
                    "2",
                    &format!("--stiffness={value}"),
                    "--out",
                    s(&bad),
                ],
            ),
            &format!("--stiffness {value}"),
        );
        assert!(err.contains("--stiffness") && err.contains(needle), "{value}: {err}");
        assert_eq!(tree_after_refusal(tmp.path(), &bad), before, "{value}: files left");
    }
    let err = fails(
        pegrl(
            tmp.path(),
            &["run", "sarsa", "--stiffness", "1,1,1", "--out", s(&tmp.path().join("x"))],
        ),
        "--stiffness with sarsa",
    );
    assert!(err.contains("--stiffness") && err.contains("sarsa"), "{err}");
}

#[test]
fn sweep_selects_on_its_starts_scores_the_best_on_the_eval_starts_and_prints_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    let text = ok(
        pegrl(tmp.path(), &["sweep", "--grid", "1,4", "--episodes", "3", "--out", s(&out)]),
        "sweep",
    );
    assert!(
        text.contains("best constant: K1 = ") && text.contains("best single stiffness"),
        "{text}"
    );
    for f in ["sweep.csv", "held_out.csv", "sweep.png", "sweep.svg", "config.toml", "DONE"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert_no_temp_files(&out);
    let (header, rows) = csv(&out.join("sweep.csv"));
    assert!(
        header.starts_with("k1,k2,k3,episodes,success_rate,mean_steps,mean_reward"),
        "{header}"
    );
    assert_eq!(rows.len(), 8, "2³ constants");
    assert!(rows.iter().all(|r| r[3] == "3"));
    // One cell of the sweep is `pegrl run constant` with that stiffness on the selection
    // seed; its best constant's held-out score is that constant's run on the eval seed.
    let run_constant = |seed: &str, episodes: &str, k: &str, dir: &str| {
        let one = tmp.path().join(dir);
        let args = [
            "run",
            "constant",
            "--episodes",
            episodes,
            "--seed",
            seed,
            "--stiffness",
            k,
            "--out",
            s(&one),
        ];
        ok(pegrl(tmp.path(), &args), "run constant on the sweep's seed");
        let (_, episodes) = csv(&one.join("episodes.csv"));
        episodes.iter().map(|r| r[1].parse::<f64>().unwrap()).sum::<f64>() / episodes.len() as f64
    };
    let reward = run_constant("2000000", "3", "4,1,4", "one");
    let cell = rows.iter().find(|r| r[0] == "4.0" && r[1] == "1.0" && r[2] == "4.0").unwrap();
    assert_eq!(cell[6].parse::<f64>().unwrap(), reward, "the sweep's starts are not selection's");
    let (_, held) = csv(&out.join("held_out.csv"));
    assert_eq!(held.len(), 2, "the best and the best single stiffness");
    assert!(held.iter().all(|r| r[3] == "100"), "{held:?}");
    let best = &held[0];
    let k = format!("{},{},{}", best[0], best[1], best[2]);
    let held_reward = run_constant("1000000", "100", &k, "best-on-eval");
    assert_eq!(best[6].parse::<f64>().unwrap(), held_reward, "held out is not eval's starts");
    assert!(text.contains("held out (seed 1000000, 100 episodes"), "{text}");

    for (grid, needle) in [
        ("2,1", "increasing"),
        ("1,1", "increasing"),
        ("0.01", "stiffness_range"),
        ("", "not a stiffness"),
    ] {
        let bad = tmp.path().join("bad-sweep");
        let before = tree(tmp.path());
        let err = fails(
            pegrl(
                tmp.path(),
                &["sweep", &format!("--grid={grid}"), "--episodes", "1", "--out", s(&bad)],
            ),
            &format!("--grid {grid}"),
        );
        assert!(err.contains("--grid") && err.contains(needle), "{grid}: {err}");
        assert_eq!(tree_after_refusal(tmp.path(), &bad), before, "{grid}: files left");
    }
}

/// The shipped overlays for the reference rows' clearances resolve, validate and set the
/// hole and the start offset they name.
#[test]
fn clearance_overlays_resolve_to_their_hole() {
    let root = TempDir::new().unwrap();
    for (file, hole, offset) in
        [("clearance-1mm.toml", "11.0", "0.5"), ("clearance-2.5mm.toml", "12.5", "1.25")]
    {
        let text = ok(
            pegrl(root.path(), &["config", "sarsa", "--config", s(&shipped(file))]),
            &format!("config --config {file}"),
        );
        assert!(text.contains(&format!("hole_diameter_mm = {hole}")), "{file}: {text}");
        assert!(text.contains(&format!("offset_mm = [0.0, {offset}]")), "{file}: {text}");
    }
}

/// A bad sweep grid stops a reproduction before it creates anything.
#[test]
fn reproduce_with_a_bad_sweep_grid_leaves_no_folder() {
    let tmp = tempfile::tempdir().unwrap();
    for (grid, needle) in [("9", "stiffness_range"), ("2,1", "increasing")] {
        let out = tmp.path().join("rep");
        let before = tree(tmp.path());
        let err = fails(
            pegrl(
                tmp.path(),
                &["reproduce", "--seeds", "1", &format!("--sweep-grid={grid}"), "--out", s(&out)],
            ),
            &format!("--sweep-grid {grid}"),
        );
        assert!(err.contains("--sweep-grid") && err.contains(needle), "{grid}: {err}");
        assert!(!out.exists(), "{grid}: the output folder was created");
        assert_eq!(tree(tmp.path()), before);
    }
}
