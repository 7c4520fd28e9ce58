//! `pegrl run --trace-episode`: the inner cycles of one episode in `trace.csv` and its
//! figure, as a user runs it, on the default settled steps and on the fast arm's fixed
//! slices; the trace changes nothing of the run, and bad values of the flag are refused.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod cli_support;
use cli_support::{fails, ok, pegrl, s, stderr, stdout};

const TRACE_HEADER: &str = "episode,step,cycle,time_s,t_s,depth_mm,fx_n,fy_n,fz_n,mx_nm,my_nm,\
     command_x_mm,command_y_mm,command_z_mm,command_rx_deg,command_ry_deg,robot_x_mm,\
     robot_y_mm,robot_z_mm,robot_rx_deg,robot_ry_deg,robot_speed_mm_s,contact_points,evaluated";

/// The rows of a CSV pegrl wrote, each as column → cell.
fn rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut reader =
        csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
    reader
        .records()
        .map(|r| header.iter().cloned().zip(r.unwrap().iter().map(str::to_string)).collect())
        .collect()
}

fn number(row: &BTreeMap<String, String>, column: &str) -> f64 {
    row[column].parse().unwrap_or_else(|_| panic!("{column} = {:?} is not a number", row[column]))
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `pegrl run constant --episodes 2 --out <root>/<name>` with `extra` flags.
fn run(root: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = root.join(name);
    let mut args = vec!["run", "constant", "--episodes", "2", "--out", s(&out)];
    args.extend_from_slice(extra);
    ok(pegrl(root, &args), &args.join(" "));
    out
}

fn fast_arm() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join("fast-arm.toml")
        .to_string_lossy()
        .into_owned()
}

/// The trace's rows of each step of `episode`, checked for what every trace holds: the
/// header, that episode only, every step of it (steps.csv's, with its durations),
/// cycles 1, 2, 3 … with the time since the step began increasing, and the episode's time
/// the steps' durations end to end.
fn steps_of_trace(dir: &Path, episode: usize) -> Vec<Vec<BTreeMap<String, String>>> {
    let episode = episode.to_string();
    let text = String::from_utf8(read(&dir.join("trace.csv"))).unwrap();
    assert_eq!(text.lines().next(), Some(TRACE_HEADER));
    let trace = rows(&dir.join("trace.csv"));
    assert!(trace.iter().all(|r| r["episode"] == episode), "a row of another episode");
    let steps: Vec<_> =
        rows(&dir.join("steps.csv")).into_iter().filter(|r| r["episode"] == episode).collect();
    let mut by_step: Vec<Vec<BTreeMap<String, String>>> = vec![Vec::new(); steps.len()];
    for r in trace {
        let k: usize = r["step"].parse().unwrap();
        assert!((1..=steps.len()).contains(&k), "step {k} of {} in the trace", steps.len());
        by_step[k - 1].push(r);
    }
    let mut episode_time = 0.0;
    let mut last_t = 0.0;
    for (i, (cycles, step)) in by_step.iter().zip(&steps).enumerate() {
        assert!(!cycles.is_empty(), "step {} has no rows", i + 1);
        let period = number(&cycles[0], "time_s");
        for (j, c) in cycles.iter().enumerate() {
            assert_eq!(c["cycle"], (j + 1).to_string(), "step {}", i + 1);
            let t = number(c, "t_s");
            assert!(t > last_t, "step {} cycle {}: episode time {t} after {last_t}", i + 1, j + 1);
            last_t = t;
        }
        let times: Vec<f64> = cycles.iter().map(|c| number(c, "time_s")).collect();
        assert!(times.windows(2).all(|w| w[1] > w[0]), "step {}: time not increasing", i + 1);
        let duration = number(step, "duration_s");
        let last = *times.last().unwrap();
        assert!((last - duration).abs() < 1e-9, "step {}: {last} s of cycles, {duration} s", i + 1);
        assert!((cycles.len() as f64 * period - duration).abs() < 1e-9, "step {}", i + 1);
        episode_time += duration;
        let t = number(cycles.last().unwrap(), "t_s");
        assert!(
            (t - episode_time).abs() < 1e-6,
            "step {}: episode time {t}, {episode_time}",
            i + 1
        );
    }
    by_step
}

/// The default protocol: every step of the traced episode ends at rest, below the settling
/// speed; the trace changes no byte of the run's results and repeats byte for byte.
#[test]
fn a_traced_episode_shows_each_settled_step_come_to_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let traced = run(root, "traced", &["--trace-episode", "1"]);
    let plain = run(root, "plain", &[]);
    for f in ["steps.csv", "episodes.csv", "config.toml", "figure.png", "figure.svg"] {
        assert!(read(&traced.join(f)) == read(&plain.join(f)), "{f} changed by the trace");
    }
    for f in ["trace.csv", "trace.png", "trace.svg"] {
        assert!(traced.join(f).is_file(), "{f} missing");
        assert!(!plain.join(f).exists(), "{f} written without --trace-episode");
    }
    let done = String::from_utf8(read(&traced.join("DONE"))).unwrap();
    for f in ["trace.csv", "trace.png", "trace.svg"] {
        assert!(done.contains(&format!("path = \"{f}\"")), "{f} not in the manifest:\n{done}");
    }
    let config: toml::Value =
        toml::from_str(&String::from_utf8(read(&traced.join("config.toml"))).unwrap()).unwrap();
    let settle = &config["control"]["settle"];
    let threshold = settle["speed_mm_s"].as_float().unwrap();
    let hold = settle["hold_s"].as_float().unwrap();
    let period = config["control"]["translation"]["period_s"].as_float().unwrap();
    let window = (hold / period).round() as usize;
    let steps = rows(&traced.join("steps.csv"));
    for (i, cycles) in steps_of_trace(&traced, 1).iter().enumerate() {
        if steps[i]["settled"] != "true" {
            continue;
        }
        // The last settling window of a settled step: the robot's net motion in it is below
        // the threshold (the live reading's noise makes it jitter, its net drift is µm), and it
        // stands on its command.
        let (first, last) = (&cycles[cycles.len() - window - 1], cycles.last().unwrap());
        let moved = number(last, "robot_z_mm") - number(first, "robot_z_mm");
        assert!(moved.abs() < threshold * hold, "step {}: moved {moved} mm", i + 1);
        let gap = number(last, "robot_z_mm") - number(last, "command_z_mm");
        assert!(gap.abs() < 1e-3, "step {}: the robot ends {gap} mm from its command", i + 1);
    }
    assert!(steps.iter().any(|s| s["episode"] == "1" && s["settled"] == "true"));
    let svg = String::from_utf8(read(&traced.join("trace.svg"))).unwrap();
    for label in
        ["settled adjustment steps", "(c) Robot speed", "adjustment step ends", "settled below"]
    {
        assert!(svg.contains(label), "trace.svg: no `{label}`");
    }
    let again = run(root, "again", &["--trace-episode", "1"]);
    for f in ["trace.csv", "trace.png", "trace.svg", "DONE"] {
        assert!(read(&again.join(f)) == read(&traced.join(f)), "{f} differs between two runs");
    }
}

/// The fast arm's fixed slices: every step of the trace is exactly 80 inner cycles, and the
/// robot is still moving fast when a slice ends. Episode 2 is traced: its time starts at 0
/// again, and the steps it counts are its own.
#[test]
fn a_traced_fast_arm_episode_is_80_cycles_per_step_ending_in_motion() {
    let tmp = tempfile::tempdir().unwrap();
    let arm = fast_arm();
    let dir = run(tmp.path(), "fast", &["--config", &arm, "--trace-episode", "2"]);
    let by_step = steps_of_trace(&dir, 2);
    assert!(by_step.len() > 1);
    for (i, cycles) in by_step.iter().enumerate() {
        assert_eq!(cycles.len(), 80, "step {} of the fast arm", i + 1);
    }
    let fastest_end =
        by_step.iter().map(|c| number(c.last().unwrap(), "robot_speed_mm_s")).fold(0.0, f64::max);
    assert!(fastest_end > 10.0, "the fast arm ends every slice slower than 10 mm/s");
}

/// A run with a trace is a run folder like any other: refused again without --force, and
/// --force without the flag leaves no stale trace behind.
#[test]
fn a_traced_folder_is_replaced_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = run(tmp.path(), "r", &["--trace-episode", "2"]);
    let args = ["run", "constant", "--episodes", "2", "--out", s(&dir)];
    let err = fails(pegrl(tmp.path(), &args), "run into a traced run");
    assert!(err.contains("--force"), "{err}");
    let mut forced = args.to_vec();
    forced.push("--force");
    ok(pegrl(tmp.path(), &forced), "run --force");
    for f in ["trace.csv", "trace.png", "trace.svg"] {
        assert!(!dir.join(f).exists(), "{f} left from the traced run");
    }
    assert!(!String::from_utf8(read(&dir.join("DONE"))).unwrap().contains("trace"));
}

/// Values outside 1..=episodes are refused, naming the flag and the range, exit 2, before
/// the folder is created.
#[test]
fn bad_trace_episodes_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (value, needle) in [("0", "1.."), ("3", "1..=2"), ("x", "invalid value"), ("-1", "-1")] {
        let flag = format!("--trace-episode={value}");
        let args = ["run", "constant", "--episodes", "2", &flag, "--out", s(&out)];
        let output = pegrl(tmp.path(), &args);
        assert_eq!(output.status.code(), Some(2), "{value}: {}", stderr(&output));
        let err = fails(output, value);
        assert!(err.contains("--trace-episode") && err.contains(needle), "{value}: {err}");
        assert!(!out.exists(), "{value}: the folder was created");
    }
    // The default episodes count (30 for constant) is the range when --episodes is not given.
    let args = ["run", "constant", "--trace-episode", "31", "--out", s(&out)];
    let output = pegrl(tmp.path(), &args);
    let err = fails(output, "31 of 30");
    assert!(err.contains("1..=30"), "{err}");
    assert!(stdout(&pegrl(tmp.path(), &["run", "--help"])).contains("--trace-episode"));
}
