//! The `pegrl` binary's messages and output channels: `compare` and `check` on folders
//! without runs, Table 3 shown before it is written, write errors on stdout, progress in a
//! log, the thread count, `check`'s reuse of a finished reproduction and the one
//! definition of each metric shared by `check` and Table 3.
//!
//! Every command runs inside a fresh temporary folder; runs are 2 episodes.

use std::fs::File;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use tempfile::TempDir;

mod cli_support;
use cli_support::{ok, pegrl, pegrl_cmd, pegrl_with, stderr, stdout, tiny_reproduction};

/// Assert exit status `code` without a panic and with a message on stderr; return stderr.
#[track_caller]
fn fails_with(out: &Output, code: i32, what: &str) -> String {
    let err = stderr(out);
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}: exit status\nstdout:\n{}\nstderr:\n{err}",
        stdout(out)
    );
    assert!(!err.contains("panicked"), "{what}: the binary panicked:\n{err}");
    assert!(err.contains("error: "), "{what}: no error message:\n{err}");
    err
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn compare_and_check_refuse_a_folder_without_finished_runs() {
    let tmp = TempDir::new().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    // An unfinished run (no DONE) is not a finished one either.
    std::fs::create_dir_all(empty.join("sarsa").join("seed-1")).unwrap();
    let expect = write(
        tmp.path(),
        "e.toml",
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0\n",
    );
    for args in [
        vec!["compare", empty.to_str().unwrap()],
        vec![
            "check",
            "--reuse",
            "--dir",
            empty.to_str().unwrap(),
            "--expect",
            expect.to_str().unwrap(),
        ],
    ] {
        let out = pegrl(tmp.path(), &args);
        let err = fails_with(&out, 1, args[0]);
        assert!(
            err.contains(empty.to_str().unwrap()),
            "{}: the folder is not named: {err}",
            args[0]
        );
        assert!(err.contains("no finished run") && err.contains("DONE"), "{}: {err}", args[0]);
        assert!(err.contains("<experiment>/seed-<k>"), "{}: what was looked for: {err}", args[0]);
        assert!(
            stdout(&out).is_empty(),
            "{}: printed a table of no runs:\n{}",
            args[0],
            stdout(&out)
        );
    }
    assert!(!empty.join("table3.md").exists() && !empty.join("table3.csv").exists());
}

#[test]
fn compare_prints_the_table_before_a_failed_write_and_names_the_folder() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "1"]);
    let before = std::fs::read(dir.join("table3.csv")).unwrap();
    std::fs::remove_file(dir.join("table3.md")).unwrap();
    // A directory where table3.md goes: the write fails for root too, unlike a read-only
    // mode bit.
    std::fs::create_dir(dir.join("table3.md")).unwrap();
    let out = pegrl(tmp.path(), &["compare", dir.to_str().unwrap()]);
    let err = fails_with(&out, 1, "compare into an unwritable folder");
    assert!(err.contains("cannot write Table 3") && err.contains(dir.to_str().unwrap()), "{err}");
    let text = stdout(&out);
    assert!(text.contains("Fuzzy SARSA (ours)") && text.contains("Seeds: 1 per method."), "{text}");
    assert_eq!(std::fs::read(dir.join("table3.csv")).unwrap(), before, "table3.csv changed");
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

#[test]
fn a_full_stdout_is_an_error_with_exit_one_and_a_closed_pipe_is_not_success() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "1"]);
    std::fs::remove_file(dir.join("table3.md")).unwrap();
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let out = pegrl_cmd(tmp.path(), &["compare", dir.to_str().unwrap()])
        .stdout(Stdio::from(full))
        .output()
        .unwrap();
    let err = fails_with(&out, 1, "compare > /dev/full");
    assert!(err.contains("standard output") && err.contains("No space left"), "{err}");
    assert!(dir.join("table3.md").is_file(), "the files are written even when stdout fails");

    // `pegrl run … | head -0`: the reader is gone before the summary line. The run folder
    // is finished, nothing is said (the reader chose to stop), and the status is 1, not
    // 0 (the output was cut) nor 141 (a signal).
    let mut child =
        pegrl_cmd(tmp.path(), &["run", "constant", "--episodes", "2", "--out", "piped"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked") && !err.contains("error"), "{err}");
    assert_eq!(out.status.code(), Some(1), "stderr:\n{err}");
    assert!(tmp.path().join("piped").join("DONE").is_file());
}

/// A failed write of what a command prints is a failure, whatever it printed: `--help >
/// /dev/full` exits 1 as `run … > /dev/full` does, and the run's message says that its
/// folder is finished and whole, which is why a rerun finds it finished.
#[test]
fn help_and_a_runs_summary_into_a_full_stdout_both_exit_one_and_say_what_is_whole() {
    let tmp = TempDir::new().unwrap();
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    for args in [&["--help"][..], &["run", "--help"], &["--version"]] {
        let out = pegrl_cmd(tmp.path(), args).stdout(full()).output().unwrap();
        let err = fails_with(&out, 1, &format!("{args:?} > /dev/full"));
        assert!(err.contains("error: writing to standard output: No space left"), "{err}");
    }
    let out = pegrl_cmd(tmp.path(), &["--help"]).output().unwrap();
    assert!(out.status.success() && stdout(&out).contains("Usage: pegrl"), "{}", stderr(&out));

    let out = pegrl_cmd(tmp.path(), &["run", "constant", "--episodes", "1", "--out", "r"])
        .stdout(full())
        .output()
        .unwrap();
    let err = fails_with(&out, 1, "run > /dev/full");
    assert!(err.contains("writing to standard output: No space left"), "{err}");
    assert!(err.contains("the results in r are finished and whole"), "{err}");
    assert!(tmp.path().join("r").join("DONE").is_file());
}

/// `pegrl --help` lists each command on one short line (clap's `about`), as cargo and
/// ripgrep do; the detail is in `pegrl help <command>` (its `long_about`).
#[test]
fn the_command_list_is_one_short_line_each_and_a_commands_help_has_the_detail() {
    let tmp = TempDir::new().unwrap();
    let text = stdout(&pegrl_cmd(tmp.path(), &["--help"]).output().unwrap());
    let list = text.split("Commands:\n").nth(1).and_then(|s| s.split("\n\n").next());
    let lines: Vec<&str> = list.unwrap_or_default().lines().collect();
    assert!(lines.iter().any(|l| l.trim_start().starts_with("eval ")), "{text}");
    for line in &lines {
        assert!(line.chars().count() <= 80, "{} columns: {line}", line.chars().count());
    }
    let eval = stdout(&pegrl_cmd(tmp.path(), &["help", "eval"]).output().unwrap());
    assert!(eval.contains("a training run is always refused"), "{eval}");
}

#[test]
fn compare_with_a_closed_stdout_says_where_the_table_went() {
    // With `>&-`, the Rust runtime puts /dev/null where stdout was before main runs, so
    // the lost lines cannot be told from `> /dev/null`; stderr names the files instead.
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "1"]);
    std::fs::remove_file(dir.join("table3.md")).unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("'{}' compare '{}' >&-", env!("CARGO_BIN_EXE_pegrl"), dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains(&dir.join("table3.md").display().to_string()), "{err}");
    assert!(dir.join("table3.md").is_file());
}

#[test]
fn progress_is_a_line_every_tenth_when_stderr_is_a_file() {
    let tmp = TempDir::new().unwrap();
    let log = tmp.path().join("log.txt");
    let out = pegrl_cmd(tmp.path(), &["run", "constant", "--episodes", "10", "--out", "r"])
        .stderr(Stdio::from(File::create(&log).unwrap()))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("constant: ")).collect();
    assert_eq!(lines.len(), 10, "one line per tenth of the episodes:\n{text}");
    for (i, line) in lines.iter().enumerate() {
        let k = i + 1;
        assert!(line.starts_with(&format!("constant: {k}/10 ({} %), success ", 10 * k)), "{line}");
        assert!(line.ends_with(" s"), "{line}");
    }
    // `run` has no parallel work, so no thread count (sweep's is tested below).
    assert!(!text.contains("worker thread"), "a thread count for a serial command:\n{text}");
    assert!(!text.contains('\r') && !text.contains('\u{1b}'), "no terminal control in a log");
}

#[test]
fn threads_follow_the_flag_then_slurm_and_a_bad_slurm_value_is_refused() {
    let tmp = TempDir::new().unwrap();
    let threads = |env: Option<&str>, flag: &[&str]| {
        let out = tmp.path().join("t");
        let mut args = vec!["--verbose", "sweep", "--grid", "1", "--episodes", "1", "--force"];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        args.extend_from_slice(flag);
        let mut c = pegrl_cmd(tmp.path(), &args);
        if let Some(v) = env {
            c.env("SLURM_CPUS_PER_TASK", v);
        }
        c.output().unwrap()
    };
    // One thread: every machine has that many CPUs, so the count is not capped.
    let out = threads(Some("1"), &[]);
    assert!(out.status.success());
    assert!(
        stderr(&out).contains("1 worker thread (from SLURM_CPUS_PER_TASK=1)"),
        "{}",
        stderr(&out)
    );
    let out = threads(Some("3"), &["--threads", "2"]);
    assert!(stderr(&out).contains("2 worker threads (from --threads)"), "{}", stderr(&out));
    let out = threads(None, &[]);
    assert!(stderr(&out).contains("(from the CPUs this process may use)"), "{}", stderr(&out));
    for bad in ["0", "four", ""] {
        let out = threads(Some(bad), &[]);
        let err = fails_with(&out, 2, &format!("SLURM_CPUS_PER_TASK={bad}"));
        assert!(err.contains("SLURM_CPUS_PER_TASK") && err.contains(&format!("`{bad}`")), "{err}");
        assert!(err.contains("--threads"), "{err}");
        // The commands without parallel work neither read the variable nor fail on it.
        let mut c = pegrl_cmd(tmp.path(), &["--verbose", "config"]);
        let out = c.env("SLURM_CPUS_PER_TASK", bad).output().unwrap();
        ok(out, &format!("config under SLURM_CPUS_PER_TASK={bad}"));
    }
    // A sweep on the allocation's one thread gives the bytes of one on the machine's.
    let sweep = |env: &str, out: &str| {
        let mut c =
            pegrl_cmd(tmp.path(), &["sweep", "--grid", "1,2", "--episodes", "2", "--out", out]);
        c.env("SLURM_CPUS_PER_TASK", env);
        ok(c.output().unwrap(), "sweep");
        std::fs::read(tmp.path().join(out).join("sweep.csv")).unwrap()
    };
    assert_eq!(sweep("1", "s1"), sweep("2", "s2"));
}

#[test]
fn compare_and_check_of_a_partial_sharded_reproduction_name_the_missing_jobs() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "2", "--shard", "1/3"]);
    let expect = write(
        tmp.path(),
        "e.toml",
        "seeds = 2\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0\n",
    );
    let d = dir.to_str().unwrap();
    for args in [
        vec!["compare", d],
        vec!["check", "--reuse", "--dir", d, "--expect", expect.to_str().unwrap()],
    ] {
        let out = pegrl(tmp.path(), &args);
        let err = fails_with(&out, 1, args[0]);
        // Shard 1/3 of the 10 jobs ran positions 0, 3, 6, 9; fuzzy (positions 4, 5) none.
        for job in ["fuzzy/seed-1", "fuzzy/seed-2", "constant/seed-2"] {
            assert!(err.contains(&format!("{job}: a job of reproduction.toml missing")), "{err}");
        }
        assert!(err.contains("(shard 2/3)") && err.contains("(shard 3/3)"), "{err}");
        assert!(!err.contains("(shard 1/3)"), "shard 1 is whole: {err}");
        assert!(err.contains("sweep") && err.contains("pegrl merge"), "{err}");
        assert!(!stdout(&out).contains("Episodes to converge"), "a table was printed");
    }
    assert!(!dir.join("table3.md").exists(), "no Table 3 of a partial reproduction");
}

#[test]
fn check_reuses_a_finished_reproduction_of_the_same_configuration_only() {
    let tmp = TempDir::new().unwrap();
    // A small configuration, laid over every experiment by both commands: 2 episodes, a
    // sweep of 2³ constants.
    let quick = write(
        tmp.path(),
        "quick.toml",
        "[run]\nepisodes = 2\n[discrete]\nstiffness_actions = [1.0, 2.0]\n",
    );
    let q = quick.to_str().unwrap();
    let runs = tmp.path().join("runs").join("reproduce");
    tiny_reproduction(tmp.path(), &runs, &["--config", q, "--sweep-grid", "1,2"]);
    let expect = write(
        tmp.path(),
        "e.toml",
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0\n",
    );
    let e = expect.to_str().unwrap();
    let text = ok(pegrl(tmp.path(), &["check", "--expect", e, "--config", q]), "check");
    assert!(
        text.contains("check: reusing runs/reproduce, a finished reproduction of the same configuration and seeds 1 to 1"),
        "{text}"
    );
    assert!(text.contains("check: runs/reproduce: finished runs per method"), "{text}");
    assert!(!tmp.path().join("runs").join("check").exists(), "nothing was run");

    // Another configuration (the defaults) is not reused: it is run into runs/check. Here
    // a run is made unfinished instead, which is cheaper to run again.
    std::fs::remove_file(tmp.path().join("runs/reproduce/fuzzy/seed-1/DONE")).unwrap();
    let text = ok(pegrl(tmp.path(), &["check", "--expect", e, "--config", q]), "check");
    assert!(text.contains("check: not reusing runs/reproduce (runs/reproduce/fuzzy/seed-1: unfinished (no DONE: still running, or killed), a job of reproduction.toml); reproducing into runs/check"), "{text}");
    assert!(tmp.path().join("runs/check/fuzzy/seed-1/DONE").is_file());
}

#[test]
fn check_and_table3_report_the_same_mean_steps_and_say_it_is_a_mean() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "3"]);
    // Each seed's steps after convergence: the mean of its last 5 episodes (here both).
    let per_seed: Vec<f64> = (1..=3)
        .map(|k| {
            let mut r =
                csv::Reader::from_path(dir.join(format!("sarsa/seed-{k}/episodes.csv"))).unwrap();
            let steps: Vec<f64> = r.records().map(|x| x.unwrap()[2].parse().unwrap()).collect();
            steps.iter().sum::<f64>() / steps.len() as f64
        })
        .collect();
    let mean = per_seed.iter().sum::<f64>() / 3.0;
    let mut sorted = per_seed.clone();
    sorted.sort_by(f64::total_cmp);
    assert_ne!(sorted[1], mean, "the seeds must tell a mean from a median: {per_seed:?}");

    let mut table = csv::Reader::from_path(dir.join("table3.csv")).unwrap();
    let header = table.headers().unwrap().clone();
    let col = header.iter().position(|h| h == "steps_after_convergence").unwrap();
    let exp = header.iter().position(|h| h == "experiment").unwrap();
    let row = table
        .records()
        .map(Result::unwrap)
        .find(|r| &r[exp] == "sarsa" && &r[0] == "ours")
        .unwrap();
    let in_table: f64 = row[col].parse().unwrap();
    assert!((in_table - mean).abs() < 1e-12, "Table 3: {in_table}, mean {mean}");

    let expect = write(
        tmp.path(),
        "e.toml",
        "seeds = 3\n[[bound]]\nmetric = \"sarsa.steps_after_convergence\"\nmin = 0\n",
    );
    let text = ok(
        pegrl(
            tmp.path(),
            &[
                "check",
                "--reuse",
                "--dir",
                dir.to_str().unwrap(),
                "--expect",
                expect.to_str().unwrap(),
            ],
        ),
        "check",
    );
    let line = text.lines().find(|l| l.contains("sarsa.steps_after_convergence")).unwrap();
    let value: f64 = line.split(" = ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((value - mean).abs() < 1e-4, "check says {value}, Table 3 {in_table}: {line}");
    assert!(line.ends_with("(mean over 3 sarsa seeds)"), "{line}");
    let md = std::fs::read_to_string(dir.join("table3.md")).unwrap();
    assert!(md.contains("| Adjustment steps after convergence, mean |"), "{md}");
}

#[test]
fn compare_on_a_terminal_prints_a_compact_table_and_keeps_the_markdown_in_the_file() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path().join("rep");
    tiny_reproduction(tmp.path(), &dir, &["--seeds", "1"]);
    // `script` runs the command on a pseudo-terminal of 100 columns.
    let cmd = format!(
        "stty rows 40 cols 100 2>/dev/null; '{}' compare '{}'",
        env!("CARGO_BIN_EXE_pegrl"),
        dir.display()
    );
    let out = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .stdin(Stdio::null())
        .output()
        .expect("script (util-linux) runs");
    let text = stdout(&out);
    assert!(out.status.success(), "{text}");
    assert!(
        // Cells wrap to the width, so words are looked for, not whole headers.
        text.contains("Fuzzy SARSA") && text.contains("(mean)") && text.contains("(median)"),
        "{text}"
    );
    assert!(!text.contains("|---|"), "Markdown on a terminal:\n{text}");
    for line in text.lines() {
        assert!(line.trim_end().chars().count() <= 100, "wider than the terminal: {line}");
    }
    assert!(!text.contains("Paper: Table 3 and §3.2"), "the long notes belong in the file");
    let md = std::fs::read_to_string(dir.join("table3.md")).unwrap();
    assert!(md.contains("|---|") && md.contains("Paper: Table 3 and §3.2"), "{md}");
}

#[test]
fn an_overlay_naming_an_experiment_is_refused_by_the_commands_that_choose_their_own() {
    let tmp = TempDir::new().unwrap();
    let overlay = write(tmp.path(), "o.toml", "[run]\nexperiment = \"sarsa\"\n");
    let o = overlay.to_str().unwrap();
    for (args, why) in [
        (
            vec!["reproduce", "--seeds", "1", "--config", o, "--out", "r"],
            "lays the file over every experiment",
        ),
        (vec!["check", "--config", o, "--dir", "c"], "lays the file over every experiment"),
        (vec!["sweep", "--config", o, "--out", "s"], "runs the constant experiment"),
    ] {
        let out = pegrl(tmp.path(), &args);
        let err = fails_with(&out, 1, args[0]);
        assert!(err.contains(o) && err.contains("run.experiment"), "{}: {err}", args[0]);
        assert!(err.contains("\"sarsa\"") && err.contains(why), "{}: {err}", args[0]);
        assert!(!err.contains("asks for `constant`"), "{}: {err}", args[0]);
    }
    for folder in ["r", "c", "s"] {
        assert!(!tmp.path().join(folder).exists(), "{folder} was created by a refused command");
    }
}

/// A negative value of a numeric or range flag reaches the flag's parser (clap took `-1`
/// for an unknown flag: "unexpected argument '-1'") and is refused with the flag, the value
/// and the range, exit 2; a flag whose value was forgotten still says so.
#[test]
fn negative_values_of_numeric_and_range_flags_are_refused_by_their_range() {
    let tmp = TempDir::new().unwrap();
    let policy = tmp.path().join("policy.qtable");
    let p = policy.to_str().unwrap();
    for (args, flag, allowed) in [
        (vec!["run", "constant", "--seed", "-1"], "--seed", "in 0..=9223372036854775807"),
        (vec!["run", "constant", "--episodes", "-3"], "--episodes", "in 1..=1000000"),
        (vec!["run", "constant", "--episodes", "1.5"], "--episodes", "in 1..=1000000"),
        (vec!["run", "constant", "--trace-episode", "-1"], "--trace-episode", "in 1..="),
        (vec!["run", "constant", "--stiffness", "-1,1,1"], "--stiffness", "a finite number > 0"),
        (vec!["--threads", "-1", "sweep"], "--threads", "in 1..=4096"),
        (vec!["sweep", "--threads", "-2"], "--threads", "in 1..=4096"),
        (vec!["sweep", "--grid", "-1,2"], "--grid", "a finite number > 0"),
        (vec!["sweep", "--seed", "-7"], "--seed", "in 0..="),
        (vec!["eval", "--policy", p, "--seed", "-1"], "--seed", "in 0..="),
        (vec!["eval", "--policy", p, "--episodes", "-1"], "--episodes", "in 1..="),
        (vec!["eval", "--policy", p, "--offset-mm", "-1"], "--offset-mm", "A..B"),
        (vec!["calibrate", "--seed", "-1"], "--seed", "in 0..="),
        (vec!["reproduce", "--shard", "-1/3"], "--shard", "1 ≤ I ≤ N"),
        (vec!["reproduce", "--seeds", "-1"], "--seeds", "in 1..=10000"),
        (vec!["reproduce", "--sweep-grid", "-1"], "--sweep-grid", "a finite number > 0"),
        (vec!["budget", "--multiples", "-1,3"], "--multiples", "in 1..=100"),
        (vec!["budget", "--seeds", "-1"], "--seeds", "in 1..=10000"),
        (vec!["robustness", "--episodes", "-1"], "--episodes", "in 1..="),
        (vec!["check", "--seeds", "-1"], "--seeds", "in 1..=10000"),
        (vec!["animate", "constant", "--frame", "-1"], "--frame", "a whole number ≥ 0"),
        (vec!["animate", "constant", "--episode", "-1"], "--episode", "in 1..="),
        (vec!["animate", "constant", "--delay-ms", "-5"], "--delay-ms", "in 10..=60000"),
        (vec!["animate", "constant", "--size", "-1x480"], "--size", "in 160..=4096"),
    ] {
        let out = pegrl(tmp.path(), &args);
        let what = args.join(" ");
        let err = fails_with(&out, 2, &what);
        assert!(!err.contains("unexpected argument"), "{what}: {err}");
        // A list flag names the element it refused.
        let value = args[args.iter().position(|a| *a == flag).unwrap() + 1];
        let value = if flag == "--multiples" { value.split(',').next().unwrap() } else { value };
        assert!(err.contains(flag) && err.contains(value), "{what}: flag or value: {err}");
        assert!(err.contains(allowed), "{what}: the range is not said: {err}");
    }
    // A value is taken from a range flag only when it starts as a negative number does, so
    // a forgotten value is not filled with the next flag.
    let out = pegrl(tmp.path(), &["run", "constant", "--stiffness", "--out", "x"]);
    let err = fails_with(&out, 2, "--stiffness without a value");
    assert!(err.contains("a value is required for '--stiffness"), "{err}");
    // A range flag's negative end is the configuration's to refuse, told by the flag.
    ok(pegrl(tmp.path(), &["run", "sarsa", "--episodes", "2", "--out", "sarsa"]), "run sarsa");
    let run = tmp.path().join("sarsa");
    for (flag, field, range) in
        [("--offset-mm", "task.offset_mm", "[0, 5] mm"), ("--tilt-deg", "task.tilt_deg", "[0, 30]")]
    {
        let args = ["eval", "--policy", run.to_str().unwrap(), flag, "-1..1", "--out", "e"];
        let err = fails_with(&pegrl(tmp.path(), &args), 2, flag);
        assert!(err.contains(&format!("{flag}: field `{field}`")), "{err}");
        assert!(err.contains(range) && err.contains("got -1"), "{err}");
    }
    assert!(!tmp.path().join("e").exists());
}

/// Every command that writes a folder refuses a path that is a file with the path, the
/// flag and what is wrong, not "File exists (os error 17)", and leaves the file alone.
#[test]
fn an_output_folder_that_is_a_file_is_named_with_its_flag() {
    let tmp = TempDir::new().unwrap();
    let file = write(tmp.path(), "a-file", "mine\n");
    let f = file.to_str().unwrap();
    let policy = tmp.path().join("policy.qtable");
    let p = policy.to_str().unwrap();
    for (args, flag) in [
        (vec!["run", "constant", "--episodes", "1", "--out", f], "--out"),
        (vec!["sweep", "--grid", "1", "--episodes", "1", "--out", f], "--out"),
        (vec!["reproduce", "--seeds", "1", "--episodes", "1", "--out", f], "--out"),
        (vec!["calibrate", "--out", f], "--out"),
        (vec!["eval", "--policy", p, "--out", f], "--out"),
        (vec!["animate", "constant", "--out", f], "--out"),
        (vec!["budget", "--seeds", "1", "--out", f], "--out"),
        (vec!["check", "--dir", f], "--dir"),
    ] {
        let what = args.join(" ");
        let err = fails_with(&pegrl(tmp.path(), &args), 1, &what);
        assert!(err.contains(&format!("error: {f}: exists and is not a folder")), "{what}: {err}");
        assert!(err.contains(flag) && !err.contains("os error 17"), "{what}: {err}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine\n", "{what}");
    }
}

/// Every command that reads a folder says the same words of one that does not exist (and
/// of a file given for one), and exits 1, as `compare` did: `robustness` exited 2.
#[test]
fn a_folder_to_read_that_does_not_exist_is_refused_alike_by_every_command() {
    let tmp = TempDir::new().unwrap();
    let expect = write(
        tmp.path(),
        "e.toml",
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0\n",
    );
    let e = expect.to_str().unwrap();
    let file = write(tmp.path(), "a-file", "");
    let f = file.to_str().unwrap();
    for (path, words) in
        [("nowhere", "no such reproduction folder"), (f, "is a file, not a reproduction folder")]
    {
        for args in [
            vec!["compare", path],
            vec!["robustness", path],
            vec!["merge", path],
            vec!["check", "--reuse", "--dir", path, "--expect", e],
        ] {
            let what = args.join(" ");
            let err = fails_with(&pegrl(tmp.path(), &args), 1, &what);
            assert!(err.contains(&format!("error: {path}: {words}")), "{what}: {err}");
            assert!(!err.contains("robustness: 0/0"), "{what}: progress of no work: {err}");
        }
    }
    let err = fails_with(&pegrl(tmp.path(), &["eval", "--policy", "nowhere"]), 1, "eval");
    assert!(err.contains("error: nowhere: no such policy file"), "{err}");
    assert!(!tmp.path().join("nowhere").exists());
}

/// `--shard slurm` of a malformed array says the variables in plain words: no `Some(2)`,
/// no shard `1/0` the user never typed.
#[test]
fn slurm_array_messages_are_plain_words() {
    let tmp = TempDir::new().unwrap();
    let base = ["reproduce", "--seeds", "1", "--episodes", "1", "--shard", "slurm", "--out", "r"];
    for (env, said, not_said) in [
        (
            vec![("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "0")],
            "SLURM_ARRAY_TASK_COUNT is 0",
            "1/0",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "8"),
            ],
            "MIN 1, MAX 2, COUNT 8",
            "Some(",
        ),
        (
            vec![("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "8")],
            "number the tasks 1 to 8",
            "9/8",
        ),
    ] {
        let err = fails_with(&pegrl_with(tmp.path(), &base, &env), 2, said);
        assert!(err.contains("--shard") && err.contains(said), "{env:?}: {err}");
        assert!(!err.contains(not_said), "{env:?}: {err}");
    }
    assert!(!tmp.path().join("r").exists());
}

/// A `SLURM_CPUS_PER_TASK` beyond the CPUs this process may use is capped at them, and the
/// cap is said even on a terminal-less run without --verbose; the work is done.
#[test]
fn a_slurm_cpu_count_beyond_the_machine_is_capped_and_said() {
    let tmp = TempDir::new().unwrap();
    let args = ["sweep", "--grid", "1", "--episodes", "1", "--out", "s"];
    let out = pegrl_with(tmp.path(), &args, &[("SLURM_CPUS_PER_TASK", "100000")]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("(from SLURM_CPUS_PER_TASK=100000, capped at the "), "{err}");
    assert!(err.contains(" CPUs this process may use)") && !err.contains("100000 worker"), "{err}");
}

/// A fixed-length array of the wrong length in an overlay names the field, what was given
/// and the form the field takes, not "invalid length 3, expected fewer elements".
#[test]
fn an_array_field_of_the_wrong_length_says_the_field_the_value_and_the_form() {
    let tmp = TempDir::new().unwrap();
    for (text, field, given, form) in [
        ("[task]\ntilt_deg = [1, 2, 3]\n", "task.tilt_deg", "[1, 2, 3]", "[min, max]"),
        ("[task]\noffset_mm = [1]\n", "task.offset_mm", "[1] (1 number)", "[min, max]"),
        ("[continuous]\nstiffness_range = []\n", "continuous.stiffness_range", "[]", "[min, max]"),
        ("[constant]\nstiffness = [1, 2]\n", "constant.stiffness", "[1, 2]", "[K1, K2, K3]"),
        (
            "[sensor]\nbias_force_n = [1, 2, 3, 4]\n",
            "sensor.bias_force_n",
            "[1, 2, 3, 4]",
            "[x, y, z]",
        ),
        ("[task]\ntilt_deg = 3\n", "task.tilt_deg", "integer `3`", "[min, max]"),
    ] {
        let overlay = write(tmp.path(), "o.toml", text);
        let out = pegrl(tmp.path(), &["config", "--config", overlay.to_str().unwrap()]);
        let err = fails_with(&out, 1, field);
        assert!(err.contains(&format!("o.toml: field `{field}`: ")), "{text}: {err}");
        assert!(err.contains(given) && err.contains(form), "{text}: {err}");
        assert!(!err.contains("expected fewer elements"), "{text}: {err}");
    }
}

/// A Q-table where an actor is expected (by its file name, or with an actor's `format`),
/// and the reverse, says which policy the file holds and which was expected.
#[test]
fn a_policy_of_the_other_kind_says_what_it_holds_and_what_was_expected() {
    let tmp = TempDir::new().unwrap();
    let root = tmp.path();
    ok(pegrl(root, &["run", "sarsa", "--episodes", "2", "--out", "s"]), "run sarsa");
    ok(pegrl(root, &["run", "ddpg", "--episodes", "2", "--out", "d"]), "run ddpg");
    let qtable = std::fs::read_to_string(root.join("s/policy.qtable")).unwrap();
    let actor = std::fs::read_to_string(root.join("d/actor.txt")).unwrap();
    let swapped = |name: &str, text: String| {
        let dir = root.join(format!("x-{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        write(&dir, name, &text)
    };
    let cases = [
        (
            swapped("actor.txt", qtable.clone()),
            ["holds a SARSA Q-table", "named actor.txt holds a DDPG actor"],
        ),
        (
            swapped("policy.qtable", actor.clone()),
            ["holds a DDPG actor", "named policy.qtable holds a SARSA Q-table"],
        ),
        (
            swapped("q.json", actor.replace("\"pegrl-ddpg-actor\"", "\"pegrl-qtable\"")),
            ["says pegrl-qtable (a SARSA Q-table)", "those of a DDPG actor"],
        ),
        (
            swapped("a.json", qtable.replace("\"pegrl-qtable\"", "\"pegrl-ddpg-actor\"")),
            ["says pegrl-ddpg-actor (a DDPG actor)", "those of a SARSA Q-table"],
        ),
    ];
    for (path, said) in cases {
        let p = path.to_str().unwrap();
        let err = fails_with(&pegrl(root, &["eval", "--policy", p, "--episodes", "1"]), 1, p);
        assert!(err.contains(p), "{err}");
        for words in said {
            assert!(err.contains(words), "{p}: `{words}` missing: {err}");
        }
        assert!(!err.contains("missing field") && !err.contains("unknown field"), "{err}");
    }
}

/// README's command table, followed in order, works: a second run of the first row's
/// experiment with its options goes to the `--out` the row names, instead of being refused
/// by the first run's folder; `budget`, which needs a reproduction's sweep, comes after
/// `reproduce`.
#[test]
fn readmes_command_table_followed_in_order_refuses_none_of_its_rows() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let rows: Vec<&str> = readme
        .lines()
        .filter_map(|l| l.strip_prefix("| `pegrl "))
        .map(|l| l.split('`').next().unwrap())
        .collect();
    let position = |prefix: &str| rows.iter().position(|r| r.starts_with(prefix)).unwrap();
    assert!(position("reproduce") < position("budget"), "{rows:?}");
    let first = rows[0];
    assert!(first.starts_with("run sarsa"), "{first}");
    let tmp = TempDir::new().unwrap();
    write(tmp.path(), "my.toml", "[sarsa]\nepsilon = 0.2\n");
    // The row bare, then with every option it shows, each at 2 episodes.
    let bare: Vec<&str> = first.split(" [").next().unwrap().split(' ').collect();
    let full = first.replace(['[', ']'], "").replace("--episodes 30", "--episodes 2");
    for args in [[bare.as_slice(), &["--episodes", "2"]].concat(), full.split(' ').collect()] {
        ok(pegrl(tmp.path(), &args), &args.join(" "));
    }
}
