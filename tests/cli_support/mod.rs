//! Running the `pegrl` binary from the integration tests, shared by every test file that
//! drives it: the command, its captured output, and the two outcomes a test asserts
//! (success, or a refusal with a message and without a panic).
//!
//! Each test crate uses only some of these, hence `dead_code` is allowed here.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `pegrl args…` in `cwd`, not yet run.
pub fn pegrl_cmd(cwd: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_pegrl"));
    // An allocation of the machine running the tests must not choose the thread count.
    cmd.args(args).current_dir(cwd).env_remove("SLURM_CPUS_PER_TASK");
    cmd
}

/// Run `pegrl args…` in `cwd`, with stdout and stderr captured (so neither is a terminal).
pub fn pegrl(cwd: &Path, args: &[&str]) -> Output {
    pegrl_with(cwd, args, &[])
}

/// [`pegrl`] with environment variables set.
pub fn pegrl_with(cwd: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    pegrl_cmd(cwd, args).envs(env.iter().copied()).output().expect("the pegrl binary starts")
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

pub fn stdout(out: &Output) -> String {
    text(&out.stdout)
}

pub fn stderr(out: &Output) -> String {
    text(&out.stderr)
}

/// Assert success; return stdout.
#[track_caller]
pub fn ok(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what}: exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        stdout(&out),
        stderr(&out)
    );
    stdout(&out)
}

/// Assert a non-zero exit that is not a crash (no signal, no panic message) and says why;
/// return stderr.
#[track_caller]
pub fn fails(out: Output, what: &str) -> String {
    let err = stderr(&out);
    assert!(
        !out.status.success() && out.status.code().is_some(),
        "{what}: expected a non-zero exit, got {:?}\nstdout:\n{}\nstderr:\n{err}",
        out.status.code(),
        stdout(&out)
    );
    assert!(!err.contains("panicked"), "{what}: the binary panicked:\n{err}");
    assert!(!err.trim().is_empty(), "{what}: failed without a message");
    err
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// Every file under `dir` (none if it does not exist), by path relative to it, with its bytes.
pub fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                out.insert(
                    path.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                );
            }
        }
    }
    let mut out = BTreeMap::new();
    if dir.exists() {
        walk(dir, dir, &mut out);
    }
    out
}

/// The smallest reproduction with every part a folder can have, run by the binary:
/// `pegrl reproduce` of every experiment for 1 seed of 2 episodes, a sweep of the one
/// constant K = 1 and no robustness table, into `dir` (from `root`), with `extra` flags
/// (other seeds, a shard, `--config`, another sweep); its stdout. The one such helper of
/// the test files.
///
/// Each distinct reproduction is run once per test binary and copied for every later test
/// that asks for it (a reproduction folder holds no path of its own, and a copy keeps the
/// modification times): each one costs about 17 CPU-seconds on the default physics, and
/// the tests ask for the same few many times. The key is the flags with a `--config` file
/// read for its text, so two tests' overlays of the same text share one run. `root` only
/// matters for a relative `dir`, which is resolved against it.
pub fn tiny_reproduction(root: &Path, dir: &Path, extra: &[&str]) -> String {
    use std::sync::{Arc, Mutex, OnceLock};
    // A folder that exists already is the test's own (a reproduction to resume, to repair,
    // to be refused): pegrl runs on it, as a user's second command would.
    if root.join(dir).exists() {
        let args = tiny_reproduction_args(dir, extra);
        return ok(pegrl(root, &args), &args.join(" "));
    }
    type Slot = Arc<(usize, OnceLock<(PathBuf, String)>)>;
    static CACHE: OnceLock<(tempfile::TempDir, Mutex<BTreeMap<String, Slot>>)> = OnceLock::new();
    let (store, cache) = CACHE.get_or_init(|| {
        // Under cargo's target/tmp (a static is never dropped, so this folder stays until
        // `cargo clean`), not the system's temporary folder.
        let store = tempfile::Builder::new()
            .prefix("tiny-reproductions-")
            .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
            .expect("a folder under target/tmp");
        (store, Mutex::new(BTreeMap::new()))
    });
    let mut key = String::new();
    let mut flags = extra.iter();
    while let Some(flag) = flags.next() {
        key.push_str(flag);
        key.push('\u{0}');
        if *flag == "--config" {
            let file = flags.next().expect("--config takes a file");
            key.push_str(&std::fs::read_to_string(root.join(file)).expect("the overlay reads"));
            key.push('\u{0}');
        }
    }
    let slot: Slot = {
        let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
        let n = map.len();
        Arc::clone(map.entry(key).or_insert_with(|| Arc::new((n, OnceLock::new()))))
    };
    // Built outside the map's lock, so that two different reproductions run at once.
    let (made, out) = slot.1.get_or_init(|| {
        let made = store.path().join(format!("rep-{}", slot.0));
        let args = tiny_reproduction_args(&made, extra);
        let out = ok(pegrl(root, &args), &args.join(" "));
        (made, out)
    });
    copy_tree(made, &root.join(dir));
    out.clone()
}

fn tiny_reproduction_args<'a>(dir: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["reproduce", "--episodes", "2", "--no-robustness", "--out", s(dir)];
    if !extra.contains(&"--seeds") {
        args.extend(["--seeds", "1"]);
    }
    if !extra.iter().any(|a| matches!(*a, "--sweep-grid" | "--no-sweep")) {
        args.extend(["--sweep-grid", "1"]);
    }
    args.extend_from_slice(extra);
    args
}

/// Copy the folder `from` to `to` (which must not exist), file by file, with each file's
/// modification time.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
            let modified = entry.metadata().unwrap().modified().unwrap();
            std::fs::File::options()
                .write(true)
                .open(&target)
                .unwrap()
                .set_modified(modified)
                .unwrap();
        }
    }
}
