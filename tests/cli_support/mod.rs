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
pub fn tiny_reproduction(root: &Path, dir: &Path, extra: &[&str]) -> String {
    let mut args = vec!["reproduce", "--episodes", "2", "--no-robustness", "--out", s(dir)];
    if !extra.contains(&"--seeds") {
        args.extend(["--seeds", "1"]);
    }
    if !extra.iter().any(|a| matches!(*a, "--sweep-grid" | "--no-sweep")) {
        args.extend(["--sweep-grid", "1"]);
    }
    args.extend_from_slice(extra);
    ok(pegrl(root, &args), &args.join(" "))
}
