//! `pegrl animate`: one episode as the side view's animated GIF, as a user runs it. The
//! episode drawn is the run's (or the evaluation's) episode K, step for step; the folder is
//! written once like every other; bad values are refused, exit 2.

use std::path::Path;

mod cli_support;
use cli_support::{fails, ok, pegrl, s};

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// (steps, outcome) of episode `k` (from 1) of the `episodes.csv` in `dir`.
fn episode(dir: &Path, k: usize) -> (usize, String) {
    let text = String::from_utf8(read(&dir.join("episodes.csv"))).unwrap();
    let row: Vec<&str> = text.lines().nth(k).unwrap().split(',').collect();
    (row[2].parse().unwrap(), row[6].to_string())
}

/// (adjustment steps, outcome) from `animate`'s summary line.
fn summary(stdout: &str) -> (usize, String) {
    let steps = stdout.split(" adjustment steps").next().unwrap().rsplit(' ').next().unwrap();
    let outcome = stdout.split("outcome ").nth(1).unwrap().split(':').next().unwrap();
    (steps.parse().unwrap_or_else(|_| panic!("{stdout}")), outcome.to_string())
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// The constant controller's episode 2 is the run's episode 2: its steps and outcome; the
/// GIF and the still are written with the config and the manifest, byte for byte again.
#[test]
fn an_animation_is_the_runs_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let run = root.join("run");
    ok(
        pegrl(root, &["run", "constant", "--episodes", "2", "--seed", "3", "--out", s(&run)]),
        "run",
    );
    let a = root.join("a");
    let args = ["animate", "constant", "--episode", "2", "--seed", "3", "--frame", "1"];
    let mut first = args.to_vec();
    first.extend(["--out", s(&a)]);
    let stdout = ok(pegrl(root, &first), "animate");
    assert_eq!(summary(&stdout), episode(&run, 2), "{stdout}");
    let gif = read(&a.join("animation.gif"));
    assert!(gif.starts_with(b"GIF89a"), "not a GIF");
    assert_eq!(png_size(&read(&a.join("frame.png"))), (480, 480));
    let done = String::from_utf8(read(&a.join("DONE"))).unwrap();
    for f in ["animation.gif", "frame.png", "config.toml"] {
        assert!(done.contains(&format!("path = \"{f}\"")), "{f} not in the manifest");
    }
    assert!(done.contains("kind = \"animation\""), "{done}");
    // Its config.toml repeats the run that holds the episode.
    let again = root.join("again");
    let config = a.join("config.toml");
    ok(pegrl(root, &["run", "constant", "--config", s(&config), "--out", s(&again)]), "rerun");
    assert!(read(&again.join("episodes.csv")) == read(&run.join("episodes.csv")));
    let b = root.join("b");
    let mut second = args.to_vec();
    second.extend(["--out", s(&b)]);
    ok(pegrl(root, &second), "animate again");
    for f in ["animation.gif", "frame.png", "DONE"] {
        assert!(read(&a.join(f)) == read(&b.join(f)), "{f} differs");
    }
}

/// A saved policy's episode K is `pegrl eval`'s episode K.
#[test]
fn a_policy_is_animated_as_eval_runs_it() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let run = root.join("sarsa");
    ok(pegrl(root, &["run", "sarsa", "--episodes", "1", "--out", s(&run)]), "run sarsa");
    let eval = root.join("eval");
    let args = ["eval", "--policy", s(&run), "--episodes", "2", "--out", s(&eval)];
    ok(pegrl(root, &args), "eval");
    let out = root.join("anim");
    let stdout =
        ok(pegrl(root, &["animate", s(&run), "--episode", "2", "--out", s(&out)]), "animate");
    assert_eq!(summary(&stdout), episode(&eval, 2), "{stdout}");
    let done = String::from_utf8(read(&out.join("DONE"))).unwrap();
    assert!(done.contains("policy_sha256"), "{done}");
}

/// Written once: refused again without --force, a foreign file refused even with it and
/// kept; --force replaces only pegrl's files.
#[test]
fn an_animation_folder_is_written_once() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("a");
    let args = ["animate", "fuzzy", "--size", "200x160", "--out", s(&out)];
    ok(pegrl(tmp.path(), &args), "animate");
    let err = fails(pegrl(tmp.path(), &args), "again");
    assert!(err.contains("--force"), "{err}");
    let mut forced = args.to_vec();
    forced.push("--force");
    ok(pegrl(tmp.path(), &forced), "--force");
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let err = fails(pegrl(tmp.path(), &forced), "a foreign file");
    assert!(err.contains("notes.txt"), "{err}");
    assert_eq!(read(&out.join("notes.txt")), b"mine");
}

/// Every bad value exits 2 with a message naming what to fix, and writes no file.
#[test]
fn bad_values_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let cases: [(&[&str], &str); 7] = [
        (&["sarsa"], "saved policy"),
        (&["no-such-policy"], "neither an experiment"),
        (&["constant", "--episode", "0"], "--episode"),
        (&["constant", "--size", "10x480"], "--size"),
        (&["constant", "--size", "wide"], "WxH"),
        (&["constant", "--delay-ms", "5"], "--delay-ms"),
        (&["constant", "--frame", "500"], "--frame"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["animate"];
        args.extend_from_slice(extra);
        args.extend(["--out", s(&out)]);
        let output = pegrl(tmp.path(), &args);
        let code = output.status.code();
        let err = fails(output, &args.join(" "));
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        let left: Vec<_> = std::fs::read_dir(&out).map(|d| d.count()).into_iter().collect();
        assert!(left.iter().all(|&n| n == 0), "{args:?}: files written");
    }
}
