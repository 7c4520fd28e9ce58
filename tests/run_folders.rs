//! Run folders are written once and prove they are whole: the `pegrl` binary end to end on
//! the write-once rules, the `DONE` manifest, stale temporary files, and a sharded
//! reproduction merged by `pegrl merge` (docs/run-folders.md).
//!
//! Every command runs inside a fresh temporary folder with 2-episode runs: the point is
//! what happens to the files, not what is learned.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tempfile::TempDir;

mod cli_support;
use cli_support::{fails, ok, pegrl, pegrl_with, s, text, tiny_reproduction, tree};

#[track_caller]
fn assert_same_tree(a: &BTreeMap<PathBuf, Vec<u8>>, b: &BTreeMap<PathBuf, Vec<u8>>, what: &str) {
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "{what}: file lists");
    for (path, bytes) in a {
        assert!(b[path] == *bytes, "{what}: {} differs", path.display());
    }
}

fn run(root: &Path, experiment: &str, seed: u64, out: &Path, extra: &[&str]) -> Output {
    let seed = seed.to_string();
    let mut args = vec!["run", experiment, "--episodes", "2", "--seed", &seed, "--out", s(out)];
    args.extend_from_slice(extra);
    pegrl(root, &args)
}

#[test]
fn eval_refuses_a_training_run_and_another_policys_evaluation_and_loses_nothing() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    let before = tree(&r);
    let policy = r.join("policy.qtable");
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&policy), "--episodes", "2", "--out", s(&r)]),
        "eval --out <the training run>",
    );
    assert!(err.contains("training run") && err.contains(s(&r)), "{err}");
    assert_same_tree(&before, &tree(&r), "the training run after the refused eval");

    // An evaluation of one policy is not overwritten by another policy's, but by its own.
    let r2 = root.path().join("r2");
    ok(run(root.path(), "sarsa", 4, &r2, &[]), "run sarsa seed 4");
    let e = root.path().join("e");
    ok(pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2", "--out", s(&e)]), "eval");
    let first = tree(&e);
    let err = fails(
        pegrl(root.path(), &["eval", "--policy", s(&r2), "--episodes", "2", "--out", s(&e)]),
        "eval of another policy into an evaluation",
    );
    assert!(err.contains("another policy"), "{err}");
    assert_same_tree(&first, &tree(&e), "the evaluation after the refused eval");
    ok(
        pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2", "--out", s(&e)]),
        "the same policy's evaluation again",
    );
    assert_same_tree(&first, &tree(&e), "the same evaluation, written again");
    let done = std::fs::read_to_string(e.join("DONE")).unwrap();
    assert!(done.contains("kind = \"evaluation\"") && done.contains("policy_sha256"), "{done}");
}

/// `pegrl eval` checks the run it evaluates: a run whose files are not those it wrote, or
/// an unfinished one, is refused before any episode, and nothing is written.
#[test]
fn eval_refuses_a_run_whose_files_are_not_the_ones_it_wrote() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    let other = root.path().join("other");
    ok(run(root.path(), "sarsa", 4, &other, &[]), "run sarsa seed 4");
    let whole = tree(&r);
    // What is done to the run, how, and what the refusal names.
    type Edit<'a> = (&'a str, &'a dyn Fn(&Path), &'a str);
    let edits: [Edit; 5] = [
        (
            "config.toml edited",
            &|r| {
                let config = std::fs::read_to_string(r.join("config.toml")).unwrap();
                let edited = config.replacen("friction = 0.3\n", "friction = 0.4\n", 1);
                assert_ne!(edited, config);
                std::fs::write(r.join("config.toml"), edited).unwrap();
            },
            "config.toml: its SHA-256 differs",
        ),
        ("a garbage DONE", &|r| std::fs::write(r.join("DONE"), b"garbage").unwrap(), "DONE"),
        (
            "episodes.csv truncated",
            &|r| {
                let episodes = std::fs::read_to_string(r.join("episodes.csv")).unwrap();
                let first: Vec<&str> = episodes.lines().take(2).collect();
                std::fs::write(r.join("episodes.csv"), first.join("\n") + "\n").unwrap();
            },
            "episodes.csv: ",
        ),
        (
            "the policy swapped",
            &|r| {
                let theirs = root.path().join("other").join("policy.qtable");
                std::fs::copy(theirs, r.join("policy.qtable")).unwrap();
            },
            "policy.qtable: ",
        ),
        (
            "DONE removed",
            &|r| std::fs::remove_file(r.join("DONE")).unwrap(),
            "is an unfinished training run",
        ),
    ];
    let e = root.path().join("e");
    for (what, edit, names) in edits {
        edit(&r);
        let policy = r.join("policy.qtable");
        for args in [
            vec!["eval", "--policy", s(&r), "--episodes", "2"],
            vec!["eval", "--policy", s(&r), "--episodes", "2", "--out", s(&e)],
            vec!["eval", "--policy", s(&policy), "--episodes", "2"],
        ] {
            let err = fails(pegrl(root.path(), &args), &format!("{args:?} of a run with {what}"));
            assert!(err.contains(s(&r)) && err.contains(names), "{what}: {err}");
        }
        assert!(!r.join("eval").exists() && !e.exists(), "{what}: nothing written");
        for (path, bytes) in &whole {
            std::fs::write(r.join(path), bytes).unwrap();
        }
    }
    assert_same_tree(&whole, &tree(&r), "the run put back");
    ok(pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2"]), "eval of the run");
}

#[test]
fn run_into_a_finished_folder_needs_force_which_clears_it_and_its_eval_but_nothing_else() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    ok(pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2"]), "eval into r/eval");
    assert!(r.join("eval").join("DONE").is_file());
    let before = tree(&r);

    let err = fails(run(root.path(), "constant", 3, &r, &[]), "run into a finished run");
    assert!(err.contains("finished") && err.contains("--force"), "{err}");
    assert_same_tree(&before, &tree(&r), "after the refusal");

    std::fs::write(r.join("notes.txt"), b"mine").unwrap();
    std::fs::write(r.join("eval").join("plot.py"), b"mine too").unwrap();
    let err =
        fails(run(root.path(), "constant", 3, &r, &["--force"]), "--force with foreign files");
    assert!(err.contains("notes.txt") && err.contains("plot.py"), "names them: {err}");
    assert!(r.join("policy.qtable").exists() && r.join("eval").join("DONE").exists());
    std::fs::remove_file(r.join("notes.txt")).unwrap();
    std::fs::remove_file(r.join("eval").join("plot.py")).unwrap();

    ok(run(root.path(), "constant", 3, &r, &["--force"]), "run --force");
    let names: Vec<String> = tree(&r).keys().map(|p| p.display().to_string()).collect();
    assert_eq!(
        names,
        ["DONE", "config.toml", "episodes.csv", "figure.png", "figure.svg", "steps.csv"],
        "the sarsa policy and its eval/ are gone, the constant run is there"
    );
    // The forced run is the run a fresh folder gets, byte for byte.
    let fresh = root.path().join("fresh");
    ok(run(root.path(), "constant", 3, &fresh, &[]), "run into a fresh folder");
    assert_same_tree(&tree(&fresh), &tree(&r), "forced and fresh run");
}

/// `pegrl args…` started with stdout discarded and stderr into `<marker>.err`, and held at
/// `hold` (`<point>:<n>`, `PEGRL_TEST_HOLD`), returned once it is held there: the marker
/// file exists. Removing the marker lets it go on. The wait has no deadline of its own: a
/// command that never reaches the point ends (its exit is a failure), or hangs the test,
/// and neither depends on how fast the machine is.
fn held_at(cwd: &Path, args: &[&str], hold: &str, marker: &Path) -> std::process::Child {
    let log = std::fs::File::create(marker.with_extension("err")).unwrap();
    let mut child = cli_support::pegrl_cmd(cwd, args)
        .env("PEGRL_TEST_HOLD", format!("{hold}:{}", marker.display()))
        .stdout(std::process::Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    while !marker.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("{args:?} ended ({status:?}) before it reached the hold point {hold}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child
}

/// The hidden entries of `dir` (pegrl's staging folders and temporary files among them).
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

#[test]
fn an_interrupted_force_loses_nothing_of_the_run_it_was_replacing() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    ok(pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2"]), "eval into r/eval");
    let before = tree(&r);
    // The replacement, interrupted (SIGINT, as Ctrl-C) with its work done and written, just
    // before it is swapped in: the process is held there (PEGRL_TEST_HOLD), so the signal
    // meets it at that point on any machine, however fast the run.
    let marker = root.path().join("held");
    let mut child = held_at(
        root.path(),
        &["run", "sarsa", "--episodes", "30", "--seed", "4", "--force", "--out", s(&r)],
        "commit:1",
        &marker,
    );
    assert!(!hidden(root.path()).is_empty(), "the replacement is built beside the run");
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(!status.success(), "interrupted: {status:?}");
    assert_same_tree(&before, &tree(&r), "the old run after the interrupted --force");
    // The next claim removes the killed replacement's staging folder, and only that.
    ok(run(root.path(), "constant", 3, &r, &["--force"]), "run --force again");
    assert!(hidden(root.path()).is_empty(), "{:?}", hidden(root.path()));
    assert!(!r.join("policy.qtable").exists() && r.join("DONE").is_file());
}

/// A second command into a folder another is writing is refused at once, before any work,
/// and the first goes on to the same bytes as a run alone.
#[test]
fn a_second_run_into_a_folder_being_written_is_refused_at_once() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    let args = ["run", "sarsa", "--episodes", "2", "--seed", "3", "--out", s(&r)];
    // The first holds the folder, claimed, before its first episode.
    let marker = root.path().join("held");
    let mut first = held_at(root.path(), &args, "claimed:1", &marker);
    let err = fails(pegrl(root.path(), &args), "the same run while the first writes it");
    let busy = format!("{} is being written by another pegrl (process {}", s(&r), first.id());
    assert!(err.contains(&busy), "{err}");
    assert!(tree(&r).is_empty(), "the second wrote nothing: {:?}", tree(&r).keys());
    std::fs::remove_file(&marker).unwrap();
    assert!(first.wait().unwrap().success(), "the first run goes on and finishes");
    let fresh = root.path().join("fresh");
    ok(run(root.path(), "sarsa", 3, &fresh, &[]), "the same run alone");
    assert_same_tree(&tree(&fresh), &tree(&r), "the first run and a run alone");
}

/// The staging folder of a killed `--force` goes with the next command into the folder,
/// whatever that command does: a refused run, a sweep that finds its folder finished.
#[test]
fn a_killed_replacements_staging_folder_goes_with_the_next_command_into_the_folder() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    let before = tree(&r);
    let marker = root.path().join("held");
    let forced = ["run", "sarsa", "--episodes", "2", "--seed", "4", "--force", "--out", s(&r)];
    let mut child = held_at(root.path(), &forced, "commit:1", &marker);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(hidden(root.path()).len(), 1, "the killed replacement's staging folder");
    let err = fails(run(root.path(), "sarsa", 3, &r, &[]), "run into the finished run");
    assert!(err.contains("finished") && err.contains("--force"), "{err}");
    assert!(hidden(root.path()).is_empty(), "{:?}", hidden(root.path()));
    assert_same_tree(&before, &tree(&r), "the run after both");

    let sweep = root.path().join("sweep");
    let args = ["sweep", "--grid", "1", "--episodes", "2", "--threads", "1", "--out", s(&sweep)];
    ok(pegrl(root.path(), &args), "sweep");
    let before = tree(&sweep);
    std::fs::remove_file(&marker).unwrap();
    let mut child = held_at(root.path(), &[&args[..], &["--force"]].concat(), "commit:1", &marker);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(hidden(root.path()).len(), 1, "the killed sweep's staging folder");
    let said = ok(pegrl(root.path(), &args), "the same sweep into its finished folder");
    assert!(said.contains("best constant"), "{said}");
    assert!(hidden(root.path()).is_empty(), "{:?}", hidden(root.path()));
    assert_same_tree(&before, &tree(&sweep), "the sweep after both");
}

/// A file that appears in the old run while its replacement runs keeps the old run in
/// place: the new one is not swapped in, and nothing is moved aside.
#[test]
fn a_file_added_to_a_run_while_it_is_replaced_keeps_the_old_run() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    let marker = root.path().join("held");
    let forced = ["run", "constant", "--episodes", "2", "--force", "--out", s(&r)];
    let mut child = held_at(root.path(), &forced, "commit:1", &marker);
    std::fs::write(r.join("notes.txt"), b"mine").unwrap();
    let before = tree(&r);
    std::fs::remove_file(&marker).unwrap();
    let status = child.wait().unwrap();
    let err = std::fs::read_to_string(marker.with_extension("err")).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("notes.txt") && err.contains("was not put in place"), "{err}");
    assert_same_tree(&before, &tree(&r), "the old run and the added file");
    assert!(hidden(root.path()).is_empty(), "{:?}", hidden(root.path()));
}

/// `--out` a symbolic link: pegrl writes, and replaces, the folder it names; the link
/// stays a link, and a link to nothing is refused.
#[cfg(unix)]
#[test]
fn a_symlinked_out_is_followed_and_the_link_kept() {
    let root = TempDir::new().unwrap();
    let real = root.path().join("real");
    std::fs::create_dir(&real).unwrap();
    let link = root.path().join("link");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    ok(run(root.path(), "sarsa", 3, &link, &[]), "run --out a link");
    ok(run(root.path(), "constant", 3, &link, &["--force"]), "run --force --out the link");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    let fresh = root.path().join("fresh");
    ok(run(root.path(), "constant", 3, &fresh, &[]), "the same run into a folder");
    assert_same_tree(&tree(&fresh), &tree(&real), "the run through the link");
    let mut names: Vec<String> = std::fs::read_dir(root.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["fresh", "link", "real"], "nothing beside them");
    let dangling = root.path().join("dangling");
    std::os::unix::fs::symlink(root.path().join("nowhere"), &dangling).unwrap();
    let err = fails(run(root.path(), "constant", 3, &dangling, &[]), "--out a link to nothing");
    assert!(err.contains("a symbolic link to") && err.contains("nowhere"), "{err}");
    assert!(!root.path().join("nowhere").exists());
}

/// `pegrl args…` in `cwd` as a user the permission bits hold: this user unless it is root
/// (which may write any folder), else `nobody` through `setpriv`.
#[cfg(unix)]
fn pegrl_unprivileged(cwd: &Path, args: &[&str]) -> Output {
    use std::os::unix::fs::MetadataExt as _;
    let probe = cwd.join(".uid-probe");
    std::fs::write(&probe, b"").unwrap();
    let root = std::fs::metadata(&probe).unwrap().uid() == 0;
    std::fs::remove_file(&probe).unwrap();
    if !root {
        return pegrl(cwd, args);
    }
    Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
        .arg(env!("CARGO_BIN_EXE_pegrl"))
        .args(args)
        .current_dir(cwd)
        .env_remove("SLURM_CPUS_PER_TASK")
        .output()
        .expect("setpriv runs the binary as nobody (util-linux)")
}

/// A `--force` that could not remove the old run's files is refused before any work,
/// naming the folder: nothing is swapped in and nothing is moved aside.
#[cfg(unix)]
#[test]
fn a_force_into_a_read_only_run_is_refused_before_any_work() {
    use std::os::unix::fs::PermissionsExt as _;
    let root = TempDir::new().unwrap();
    let mode = |p: &Path, m: u32| std::fs::set_permissions(p, std::fs::Permissions::from_mode(m));
    mode(root.path(), 0o777).unwrap();
    let r = root.path().join("r");
    let args = |force: bool| {
        let mut a = vec!["run", "sarsa", "--episodes", "2", "--out", s(&r)];
        a.extend(force.then_some("--force"));
        a
    };
    ok(pegrl_unprivileged(root.path(), &args(false)), "run sarsa");
    ok(
        pegrl_unprivileged(root.path(), &["eval", "--policy", s(&r), "--episodes", "2"]),
        "eval into r/eval",
    );
    let before = tree(&r);
    for read_only in [r.clone(), r.join("eval")] {
        mode(&read_only, 0o555).unwrap();
        let err = fails(pegrl_unprivileged(root.path(), &args(true)), "--force of a read-only run");
        assert!(err.contains(&format!("{} cannot be replaced", s(&r))), "{err}");
        assert!(err.contains(s(&read_only)) && err.contains("Permission denied"), "{err}");
        assert!(!err.contains("sarsa: 1/2"), "refused before its first episode: {err}");
        mode(&read_only, 0o755).unwrap();
        assert_same_tree(&before, &tree(&r), "the read-only run");
        assert!(hidden(root.path()).is_empty(), "{:?}", hidden(root.path()));
    }
}

#[cfg(unix)]
#[test]
fn result_files_get_the_umask_mode_not_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    let bin = env!("CARGO_BIN_EXE_pegrl");
    for (umask, want) in [("022", 0o644), ("077", 0o600)] {
        let out = Command::new("sh")
            .arg("-c")
            .arg(format!("umask {umask} && exec \"$0\" \"$@\""))
            .arg(bin)
            .args(["run", "constant", "--episodes", "1", "--force", "--out", s(&r)])
            .current_dir(root.path())
            .output()
            .unwrap();
        ok(out, "run constant under a umask");
        for name in ["DONE", "config.toml", "episodes.csv", "figure.png"] {
            let mode = std::fs::metadata(r.join(name)).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, want, "{name} under umask {umask}: {mode:o}");
        }
        let mode = std::fs::metadata(&r).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode,
            want | 0o100 | (want & 0o040) >> 2 | (want & 0o004) >> 2,
            "folder {mode:o}"
        );
    }
}

/// A finished folder is what pegrl wrote and nothing else: a file added to it is damage.
/// And every finished folder pegrl writes has a manifest, so an empty `DONE` is damage
/// wherever it is: the audit's forgery (an episode turned into a success, every `DONE`
/// emptied, `reproduction.toml` deleted) is refused by every reader.
#[test]
fn a_file_added_or_a_done_emptied_is_damage_everywhere_even_with_every_manifest_emptied() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("rep");
    tiny_reproduction(root.path(), &d, &[]);
    let table = std::fs::read(d.join("table3.md")).unwrap();
    let job = d.join("sarsa").join("seed-1");
    std::fs::write(job.join("notes.txt"), b"hi\n").unwrap();
    let err = fails(pegrl(root.path(), &["compare", s(&d)]), "compare with notes.txt");
    assert!(err.contains(s(&job)) && err.contains("notes.txt: not in the manifest"), "{err}");
    assert_eq!(std::fs::read(d.join("table3.md")).unwrap(), table, "Table 3 not written");
    // A folder added to its eval/ too; pegrl's own temporary files are no damage.
    std::fs::remove_file(job.join("notes.txt")).unwrap();
    std::fs::create_dir(job.join("eval").join("plots")).unwrap();
    let err = fails(pegrl(root.path(), &["compare", s(&d)]), "compare with eval/plots/");
    assert!(err.contains("plots/: a folder pegrl does not write there"), "{err}");
    std::fs::remove_dir(job.join("eval").join("plots")).unwrap();
    std::fs::write(job.join(".pegrl-tmp-4194305-x-steps.csv"), b"half").unwrap();
    ok(pegrl(root.path(), &["compare", s(&d)]), "compare beside a killed writer's temporary");
    std::fs::remove_file(job.join(".pegrl-tmp-4194305-x-steps.csv")).unwrap();

    let episodes = std::fs::read_to_string(job.join("episodes.csv")).unwrap();
    let forged = episodes.replacen(",false,", ",true,", 1);
    assert_ne!(forged, episodes, "a failed episode to forge:\n{episodes}");
    std::fs::write(job.join("episodes.csv"), forged).unwrap();
    let expect = root.path().join("easy.toml");
    std::fs::write(
        &expect,
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0.0\nwhy = \"holds\"\n",
    )
    .unwrap();
    let readers = |what: &str| {
        for (args, command) in [
            (vec!["compare", s(&d)], "compare"),
            (vec!["robustness", s(&d), "--episodes", "1"], "robustness"),
            (vec!["check", "--reuse", "--dir", s(&d), "--expect", s(&expect)], "check --reuse"),
        ] {
            let err = fails(pegrl(root.path(), &args), &format!("{command}, {what}"));
            assert!(err.contains(s(&job)) && err.contains("DONE is empty"), "{what}: {err}");
            let spaced = err.lines().any(|line| line.trim_start().contains("  "));
            assert!(!spaced, "one space between words: {err}");
        }
    };
    std::fs::write(job.join("DONE"), b"").unwrap();
    readers("the job's DONE emptied");
    // Every DONE emptied, and the record gone: nothing is left to compare with.
    for done in tree(&d).into_keys().filter(|p| p.ends_with("DONE")) {
        std::fs::write(d.join(done), b"").unwrap();
    }
    std::fs::remove_file(d.join("reproduction.toml")).unwrap();
    readers("every DONE emptied, reproduction.toml deleted");
    assert!(!d.join("robustness").exists());
}

#[test]
fn reproduce_and_robustness_refuse_what_is_not_their_reproduction_and_say_why() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("rep");
    tiny_reproduction(root.path(), &d, &["--no-sweep", "--seeds", "2"]);
    // A reproduction into a finished run would write its jobs inside the run.
    let job = d.join("constant").join("seed-1");
    let before = tree(&job);
    let args = ["reproduce", "--episodes", "2", "--no-sweep", "--no-robustness", "--out", s(&job)];
    let err = fails(pegrl(root.path(), &args), "reproduce --out <a finished run>");
    assert!(err.contains("is a finished training run folder, not a reproduction"), "{err}");
    assert_same_tree(&before, &tree(&job), "the run after the refusal");
    // A run of another experiment forced into a job folder: the refusal names the field.
    ok(run(root.path(), "sarsa", 1, &job, &["--force"]), "run sarsa --force into the job");
    let args = ["reproduce", "--episodes", "2", "--seeds", "2", "--no-sweep", "--out", s(&d)];
    let err = fails(pegrl(root.path(), &args), "reproduce over the forced run");
    assert!(err.contains("run.experiment: \"sarsa\" against \"constant\""), "{err}");
    assert!(!err.contains("older defaults"), "no guess: {err}");
    // The robustness table of a reproduction with a job missing is refused, naming it.
    std::fs::remove_dir_all(&job).unwrap();
    let err = fails(pegrl(root.path(), &["robustness", s(&d), "--episodes", "1"]), "partial");
    assert!(
        err.contains(&format!("{}: a job of reproduction.toml missing", job.display())),
        "{err}"
    );
    assert!(!d.join("robustness").exists());
}

#[test]
fn a_damaged_run_is_named_by_compare_and_check_and_rerun_by_reproduce() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("rep");
    tiny_reproduction(root.path(), &d, &["--no-sweep"]);
    let before = tree(&d);
    let expect = root.path().join("easy.toml");
    std::fs::write(
        &expect,
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0.0\nwhy = \"holds\"\n",
    )
    .unwrap();
    ok(pegrl(root.path(), &["compare", s(&d)]), "compare of the intact folder");

    // episodes.csv cut at a line boundary, and one digit of steps.csv changed.
    let episodes = d.join("sarsa/seed-1/episodes.csv");
    let full = std::fs::read_to_string(&episodes).unwrap();
    let first_two: Vec<&str> = full.lines().take(2).collect();
    std::fs::write(&episodes, first_two.join("\n") + "\n").unwrap();
    let steps = d.join("fuzzy/seed-1/steps.csv");
    let mut bytes = std::fs::read(&steps).unwrap();
    let digit = bytes.iter().rposition(|b| b.is_ascii_digit() && *b != b'9').unwrap();
    bytes[digit] += 1;
    std::fs::write(&steps, &bytes).unwrap();

    for (what, out) in [
        ("compare", pegrl(root.path(), &["compare", s(&d)])),
        (
            "check --reuse",
            pegrl(root.path(), &["check", "--reuse", "--dir", s(&d), "--expect", s(&expect)]),
        ),
    ] {
        let err = fails(out, what);
        assert!(err.contains("sarsa/seed-1") && err.contains("episodes.csv"), "{what}: {err}");
        assert!(err.contains("fuzzy/seed-1") && err.contains("steps.csv"), "{what}: {err}");
    }

    // The tiny reproduction above again, and as the resume below.
    let again = [
        "reproduce",
        "--seeds",
        "1",
        "--episodes",
        "2",
        "--no-sweep",
        "--no-robustness",
        "--out",
        s(&d),
    ];
    let out = pegrl(root.path(), &again);
    let err = text(&out.stderr);
    let said = ok(out, "reproduce over the damaged folder");
    assert!(said.contains("2 run now"), "{said}");
    assert!(err.contains("sarsa/seed-1") && err.contains("episodes.csv"), "warned: {err}");
    assert_same_tree(&before, &tree(&d), "the reproduction after the rerun");
    ok(pegrl(root.path(), &["compare", s(&d)]), "compare after the rerun");

    // A resume under another dependency set (simulated by editing a manifest) is refused.
    let done = d.join("ddpg/seed-1/DONE");
    let manifest = std::fs::read_to_string(&done).unwrap();
    let edited = manifest.replacen("cpu_features = [", "cpu_features = [\"other-kernel\", ", 1);
    assert_ne!(edited, manifest, "the manifest records the CPU features:\n{manifest}");
    std::fs::write(&done, &edited).unwrap();
    let before = tree(&d);
    let err = fails(pegrl(root.path(), &again), "resume under another dependency set");
    assert!(err.contains("dependency set") && err.contains("ddpg/seed-1"), "{err}");
    assert!(err.contains("other-kernel"), "says what differs: {err}");
    assert_same_tree(&before, &tree(&d), "after the refused resume");
    let err = fails(pegrl(root.path(), &["compare", s(&d)]), "compare of mixed dependencies");
    assert!(err.contains("dependency sets"), "{err}");
}

#[test]
fn stale_temporary_files_of_killed_runs_are_removed_and_only_those() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("rep");
    tiny_reproduction(root.path(), &d, &["--no-sweep"]);
    let figures = d.join("figures");
    // 4194305 is above Linux's largest process id: the process that wrote these is gone.
    let stale = [
        figures.join(".aggregate-sarsa.png.tmp-4194305.png"),
        figures.join(".pegrl-tmp-4194305-Ab12Cd-aggregate-ddpg.png"),
        d.join(".pegrl-tmp-4194305-Zz99Yy-table3.md"),
    ];
    let kept = [figures.join(".notes"), figures.join("my.tmp-4194305.txt")];
    for f in stale.iter().chain(&kept) {
        std::fs::write(f, b"half").unwrap();
    }
    // An interrupted run: no DONE, and a killed writer's temporary file.
    let interrupted = d.join("constant/seed-1");
    std::fs::remove_file(interrupted.join("DONE")).unwrap();
    let run_tmp = interrupted.join(".pegrl-tmp-4194305-q1w2e3-steps.csv");
    std::fs::write(&run_tmp, b"half").unwrap();

    tiny_reproduction(root.path(), &d, &["--no-sweep"]);
    for f in &stale {
        assert!(!f.exists(), "{} is left", f.display());
    }
    assert!(!run_tmp.exists(), "{} is left", run_tmp.display());
    for f in &kept {
        assert!(f.exists(), "{} is not pegrl's and was removed", f.display());
    }

    // `run --force` removes a killed run's temporary files too.
    let r = root.path().join("r");
    ok(run(root.path(), "constant", 1, &r, &[]), "run");
    let tmp = r.join(".pegrl-tmp-4194305-x-figure.png");
    std::fs::write(&tmp, b"half").unwrap();
    ok(run(root.path(), "constant", 1, &r, &["--force"]), "run --force");
    assert!(!tmp.exists());
}

#[test]
fn shards_in_separate_processes_then_merge_give_the_unsharded_table_and_figures() {
    let root = TempDir::new().unwrap();
    // 8 constants in the sweep, split over the 3 shards like the jobs.
    let common = ["--seeds", "2", "--episodes", "2", "--sweep-grid", "1,2"];
    let whole = root.path().join("whole");
    // The robustness table is evaluation work of its own, which merge never runs
    // (`pegrl robustness DIR` after it does), so the unsharded pass leaves it out too.
    let mut args = vec!["reproduce", "--no-robustness", "--out", s(&whole)];
    args.extend_from_slice(&common);
    ok(pegrl(root.path(), &args), "unsharded reproduce");

    let sharded = root.path().join("sharded");
    let spawn = |shard: &str, env: &[(&str, &str)]| {
        let mut args = vec!["reproduce", "--out", s(&sharded), "--shard", shard];
        args.extend_from_slice(&common);
        Command::new(env!("CARGO_BIN_EXE_pegrl"))
            .args(&args)
            .envs(env.iter().copied())
            .current_dir(root.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("the pegrl binary starts")
    };
    // Shards 1 and 3 at once, shard 3 from a Slurm array task's environment.
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "3"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "3"),
    ];
    let children = [spawn("1/3", &[]), spawn("slurm", &slurm)];
    for child in children {
        let said = ok(child.wait_with_output().unwrap(), "a shard");
        assert!(said.contains("pegrl merge"), "{said}");
    }
    let record = std::fs::read_to_string(sharded.join("reproduction.toml")).unwrap();
    assert!(record.contains("shards = 3") && record.contains("jobs = 10"), "{record}");

    // Shard 2 is missing: merge names it, writes nothing and runs nothing.
    let before = tree(&sharded);
    let err = fails(pegrl(root.path(), &["merge", s(&sharded)]), "merge without shard 2");
    assert!(err.contains("shard 2/3") && err.contains("missing"), "{err}");
    assert!(err.contains("shard 2/3: sweep-shards/2-of-3/"), "the sweep's part: {err}");
    assert!(!err.contains("shard 1/3") && !err.contains("shard 3/3"), "{err}");
    assert_same_tree(&before, &tree(&sharded), "after the refused merge");
    // An unfinished job of shard 2 (a shard still running) is named as such.
    std::fs::create_dir_all(sharded.join("fuzzy/seed-1")).unwrap();
    let err = fails(pegrl(root.path(), &["merge", s(&sharded)]), "merge with a running shard");
    assert!(err.contains("fuzzy/seed-1: unfinished"), "{err}");
    std::fs::remove_dir(sharded.join("fuzzy/seed-1")).unwrap();

    ok(spawn("2/3", &[]).wait_with_output().unwrap(), "shard 2");
    let said = ok(pegrl(root.path(), &["merge", s(&sharded)]), "merge");
    assert!(said.contains("Episodes to converge"), "Table 3 printed:\n{said}");
    let (mut a, mut b) = (tree(&whole), tree(&sharded));
    // The shards' parts of the sweep are beside the assembled sweep.
    let parts: Vec<PathBuf> = b.keys().filter(|p| p.starts_with("sweep-shards")).cloned().collect();
    assert_eq!(parts.len(), 9, "config.toml, sweep.csv and DONE of 3 parts: {parts:?}");
    for p in parts {
        b.remove(&p);
    }
    // The job lists differ in their shard count only.
    let record = Path::new("reproduction.toml");
    let (ra, rb) = (text(&a.remove(record).unwrap()), text(&b.remove(record).unwrap()));
    assert_eq!(ra.replace("shards = 1", "shards = 3"), rb);
    assert_same_tree(&a, &b, "the merged shards and the unsharded reproduction");
    assert!(b.contains_key(Path::new("table3.md")));
    assert!(b.contains_key(Path::new("figures/aggregate-ddpg.png")));
    assert!(b.contains_key(Path::new("sweep/sweep.png")), "merge assembled the sweep");
}

#[test]
fn merge_refuses_a_folder_without_a_job_list() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("d");
    std::fs::create_dir(&d).unwrap();
    let err = fails(pegrl(root.path(), &["merge", s(&d)]), "merge of a folder without a record");
    assert!(err.contains("reproduction.toml"), "{err}");
    assert_eq!(tree(&d).len(), 0);
}

#[test]
fn shard_from_slurm_needs_the_array_environment() {
    let root = TempDir::new().unwrap();
    let err = fails(
        pegrl_with(
            root.path(),
            &["reproduce", "--shard", "slurm"],
            &[("SLURM_ARRAY_TASK_ID", "2")],
        ),
        "--shard slurm without SLURM_ARRAY_TASK_COUNT",
    );
    assert!(err.contains("SLURM_ARRAY_TASK_COUNT"), "{err}");
    let stepped = [
        ("SLURM_ARRAY_TASK_ID", "3"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "7"),
    ];
    let err = fails(
        pegrl_with(root.path(), &["reproduce", "--shard", "slurm"], &stepped),
        "--shard slurm of an array with a step",
    );
    assert!(err.contains("consecutive"), "{err}");
    assert!(!root.path().join("runs").exists(), "nothing written");
}

#[test]
fn eval_replaces_only_its_own_evaluation_of_the_same_configuration_without_force() {
    let root = TempDir::new().unwrap();
    let r = root.path().join("r");
    ok(run(root.path(), "sarsa", 3, &r, &[]), "run sarsa");
    // Files of pegrl's names without a manifest: the user's, never replaced silently.
    let d = root.path().join("d");
    std::fs::create_dir(&d).unwrap();
    let config = ok(pegrl(root.path(), &["config", "sarsa"]), "config");
    std::fs::write(d.join("config.toml"), &config).unwrap();
    std::fs::write(d.join("episodes.csv"), b"mine\n").unwrap();
    let before = tree(&d);
    let args = ["eval", "--policy", s(&r), "--episodes", "2", "--out", s(&d), "--config"];
    let cfg = d.join("config.toml");
    let err = fails(pegrl(root.path(), &[&args[..], &[s(&cfg)]].concat()), "eval over user files");
    assert!(err.contains("no DONE") && err.contains("--force"), "{err}");
    assert_same_tree(&before, &tree(&d), "the user's files after the refused eval");
    ok(pegrl(root.path(), &[&args[..], &[s(&cfg), "--force"]].concat()), "eval --force");
    assert!(d.join("DONE").is_file());

    // The same policy under another configuration is not replaced without --force.
    ok(pegrl(root.path(), &["eval", "--policy", s(&r), "--episodes", "2"]), "eval into r/eval");
    let eval = r.join("eval");
    let before = tree(&eval);
    let other = ["eval", "--policy", s(&r), "--episodes", "2", "--tilt-deg", "2..4"];
    let err = fails(pegrl(root.path(), &other), "eval of other starts into r/eval");
    assert!(err.contains("another configuration") && err.contains("--force"), "{err}");
    assert!(err.contains("default evaluation"), "{err}");
    assert_same_tree(&before, &tree(&eval), "r/eval after the refused eval");
    ok(pegrl(root.path(), &[&other[..], &["--force"]].concat()), "eval --force");
    assert!(std::fs::read_to_string(eval.join("config.toml")).unwrap().contains("2.0, 4.0"));
}

#[test]
fn compare_and_check_refuse_what_reproduction_toml_does_not_record() {
    let root = TempDir::new().unwrap();
    let d = root.path().join("rep");
    tiny_reproduction(root.path(), &d, &[]);
    let expect = root.path().join("easy.toml");
    std::fs::write(
        &expect,
        "seeds = 1\n[[bound]]\nmetric = \"sarsa.success_rate\"\nmin = 0.0\nwhy = \"holds\"\n",
    )
    .unwrap();
    let check = ["check", "--reuse", "--dir", s(&d), "--expect", s(&expect)];
    ok(pegrl(root.path(), &["compare", s(&d)]), "compare of the intact folder");
    // More seeds than recorded: read as it is, and said.
    let said = ok(pegrl(root.path(), &[&check[..], &["--seeds", "2"]].concat()), "check");
    assert!(said.contains("(the check asks for 2 each)"), "{said}");

    // A forced `eval` replaced a saved policy's default evaluation: named, not dropped.
    let sarsa = d.join("sarsa/seed-1");
    let other = ["eval", "--policy", s(&sarsa), "--episodes", "2", "--tilt-deg", "2..4"];
    ok(pegrl(root.path(), &[&other[..], &["--force"]].concat()), "eval --force");
    for (what, out) in [
        ("compare", pegrl(root.path(), &["compare", s(&d)])),
        ("check", pegrl(root.path(), &check)),
    ] {
        let err = fails(out, what);
        assert!(err.contains("sarsa/seed-1/eval") && err.contains("default evaluation"), "{err}");
    }
    tiny_reproduction(root.path(), &d, &[]);

    // A run of another configuration, each file matching its own manifest.
    let constant = d.join("constant/seed-1");
    let forced = [
        "run",
        "constant",
        "--episodes",
        "5",
        "--stiffness",
        "4,4,4",
        "--out",
        s(&constant),
        "--force",
    ];
    ok(pegrl(root.path(), &forced), "run constant --force into the reproduction");
    let table = std::fs::read(d.join("table3.csv")).unwrap();
    for (what, out) in [
        ("compare", pegrl(root.path(), &["compare", s(&d)])),
        ("check", pegrl(root.path(), &check)),
    ] {
        let err = fails(out, what);
        assert!(err.contains("constant/seed-1") && err.contains("another configuration"), "{err}");
    }
    assert_eq!(std::fs::read(d.join("table3.csv")).unwrap(), table, "Table 3 left as it was");

    // A job missing, and a finished run outside the job list.
    std::fs::remove_dir_all(&constant).unwrap();
    let extra = d.join("fuzzy/seed-2");
    ok(run(root.path(), "fuzzy", 2, &extra, &[]), "a run outside the job list");
    for (what, out) in [
        ("compare", pegrl(root.path(), &["compare", s(&d)])),
        ("check", pegrl(root.path(), &check)),
    ] {
        let err = fails(out, what);
        assert!(err.contains("constant/seed-1: a job of reproduction.toml missing"), "{err}");
        assert!(err.contains("fuzzy/seed-2: a finished run outside the job list"), "{err}");
    }
}

/// A sweep killed part-way (`kill -9`) resumes from the constants it finished: they are not
/// run again, and the folder ends byte for byte as a sweep run at once.
#[test]
fn a_killed_sweep_resumes_constant_by_constant_to_the_same_bytes() {
    let root = TempDir::new().unwrap();
    let args = |out: &Path| {
        let out = s(out).to_string();
        ["sweep", "--grid", "1,2", "--episodes", "20", "--threads", "1", "--out"]
            .iter()
            .map(|a| a.to_string())
            .chain([out])
            .collect::<Vec<String>>()
    };
    let whole = root.path().join("whole");
    let a = args(&whole);
    ok(pegrl(root.path(), &a.iter().map(String::as_str).collect::<Vec<_>>()), "whole sweep");

    let cut = root.path().join("cut");
    let a = args(&cut);
    // Held once its third constant is written (PEGRL_TEST_HOLD), then killed: exactly three
    // finished, whatever the machine's speed.
    let marker = root.path().join("held");
    let mut child = held_at(
        root.path(),
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        "sweep-row:3",
        &marker,
    );
    let partial = cut.join("sweep.partial.csv");
    let rows = |p: &Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count().max(1) - 1);
    child.kill().unwrap();
    child.wait().unwrap();
    let finished = rows(&partial);
    assert_eq!(finished, 3, "constants finished when killed");
    assert!(!cut.join("DONE").exists());

    // A copy whose first row is made a perfect one (success 1, reward −1, no failure): its
    // rows are refused as a finished folder's edited files are, and nothing is run.
    let tampered = root.path().join("tampered");
    for (path, bytes) in tree(&cut) {
        std::fs::create_dir_all(tampered.join(&path).parent().unwrap()).unwrap();
        std::fs::write(tampered.join(&path), bytes).unwrap();
    }
    let rows_text = std::fs::read_to_string(tampered.join("sweep.partial.csv")).unwrap();
    let mut lines: Vec<String> = rows_text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[1].split(',').map(String::from).collect();
    let k: Vec<f64> = fields[..3].iter().map(|f| f.parse().unwrap()).collect();
    for (i, value) in [(4, "1.0"), (6, "-1.0"), (7, "0"), (8, "0"), (9, "0")] {
        fields[i] = value.to_string();
    }
    lines[1] = fields.join(",");
    std::fs::write(tampered.join("sweep.partial.csv"), lines.join("\n") + "\n").unwrap();
    let before = tree(&tampered);
    let a_tampered = args(&tampered);
    let out = pegrl(root.path(), &a_tampered.iter().map(String::as_str).collect::<Vec<_>>());
    let err = fails(out, "the resume of a tampered sweep");
    assert!(
        err.contains("cannot be resumed") && err.contains("is not one this sweep wrote"),
        "{err}"
    );
    assert!(err.contains(&format!("constant {k:?}")), "{err}");
    assert_same_tree(&before, &tree(&tampered), "the tampered sweep after the refusal");

    let out = pegrl(root.path(), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let err = text(&out.stderr);
    let said = ok(out, "the resumed sweep");
    let left = 8 - finished;
    assert!(
        said.contains(&format!("resumed: {finished} constants finished before, {left} run now")),
        "{said}"
    );
    // The progress line counts the constants run: only those left.
    assert!(err.contains(&format!("sweep: {left}/{left} (100 %)")), "{err}");
    assert!(!err.contains("/8 ("), "a constant counted out of 8: {err}");
    assert_same_tree(&tree(&whole), &tree(&cut), "resumed against uninterrupted");
}
