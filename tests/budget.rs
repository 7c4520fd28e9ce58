//! `pegrl budget` end to end, on a tiny overlay: the runs, the table, the comparison with
//! the sweep's held-out constant, and its refusals.

mod cli_support;

use cli_support::{fails, ok, pegrl, s};
use std::fs;
use tempfile::TempDir;

#[test]
fn budget_compares_every_saved_policy_with_the_held_out_constant() {
    let tmp = TempDir::new().unwrap();
    // Two training episodes are "the paper's budget" under this overlay; the sweep has the
    // one constant [1, 1, 1], so it is both the best and the best single stiffness.
    let quick = tmp.path().join("quick.toml");
    fs::write(&quick, "[run]\nepisodes = 2\n").unwrap();
    let q = s(&quick);
    let base = tmp.path().join("rep");
    let sweep = base.join("sweep");
    ok(
        pegrl(
            tmp.path(),
            &["sweep", "--grid", "1", "--episodes", "3", "--config", q, "--out", s(&sweep)],
        ),
        "sweep",
    );
    let out = tmp.path().join("budget");
    let args = ["budget", "--seeds", "1", "--multiples", "1,2", "--config", q];
    let mut with_dirs = args.to_vec();
    with_dirs.extend(["--baseline", s(&base), "--out", s(&out)]);

    let text = ok(pegrl(tmp.path(), &with_dirs), "budget");
    assert!(text.contains("| sarsa | 2 |") && text.contains("| ddpg | 4 |"), "{text}");
    let csv = fs::read_to_string(out.join("budget.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    // 2 learners × 2 budgets × 1 seed, each beside the held-out score of [1, 1, 1].
    assert_eq!(rows.len(), 4, "{csv}");
    let held = fs::read_to_string(sweep.join("held_out.csv")).unwrap();
    let held_reward: f64 = held.lines().nth(1).unwrap().split(',').nth(6).unwrap().parse().unwrap();
    for row in &rows {
        assert_eq!(&row[6..9], ["1.0", "1.0", "1.0"], "{row:?}");
        let constant: f64 = row[10].parse().unwrap();
        assert_eq!(constant, held_reward, "the constant's held-out reward: {row:?}");
        let (reward, success, c_success): (f64, f64, f64) =
            (row[5].parse().unwrap(), row[3].parse().unwrap(), row[9].parse().unwrap());
        let beats = reward >= constant + 0.1 * constant.abs() && success >= c_success - 0.02;
        assert_eq!(row[11], if beats { "true" } else { "false" }, "{row:?}");
        // The policy's numbers are its default evaluation's.
        let eval = out
            .join(format!("{}-{}", row[0], row[1]))
            .join(row[0])
            .join("seed-1/eval/episodes.csv");
        let evals = fs::read_to_string(&eval).unwrap();
        let rewards: Vec<f64> =
            evals.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse().unwrap()).collect();
        assert_eq!(rewards.len(), 100);
        let mean = rewards.iter().sum::<f64>() / 100.0;
        assert!((mean - reward).abs() < 1e-9, "{mean} vs {reward}");
    }
    for file in ["budget.md", "budget.png", "budget.svg"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    // Again: every run is reused, the same bytes come out.
    let before = fs::read(out.join("budget.csv")).unwrap();
    ok(pegrl(tmp.path(), &with_dirs), "budget again");
    assert_eq!(fs::read(out.join("budget.csv")).unwrap(), before);

    // A file pegrl did not write is refused, and left alone.
    fs::write(out.join("notes.txt"), "mine").unwrap();
    let err = fails(pegrl(tmp.path(), &with_dirs), "budget over a foreign file");
    assert!(err.contains("notes.txt") && err.contains("does not write"), "{err}");
    assert_eq!(fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");

    // No sweep to compare with: refused, naming the folder.
    let b2 = tmp.path().join("b2");
    let mut no_base = args.to_vec();
    no_base.extend(["--baseline", s(&out), "--out", s(&b2)]);
    let err = fails(pegrl(tmp.path(), &no_base), "budget without a sweep");
    assert!(err.contains("no finished constant-stiffness sweep"), "{err}");

    // Bad multiples are named with what is allowed.
    let err = fails(
        pegrl(tmp.path(), &["budget", "--multiples", "3,1", "--baseline", s(&base)]),
        "decreasing multiples",
    );
    assert!(err.contains("multiples") && err.contains("increasing"), "{err}");
}
