#!/usr/bin/env python3
"""The identification of k_env and μ on the paper's fixed rows only (docs/model.md §6 (a)).

For every pair of the grid, an overlay of `[contact]` is laid over the defaults and the
three fixed controllers run through the `pegrl` binary as a user would run them:

- Table 1's constant admittance K = 1, 100 episodes on the selection starts (seed 2 000 000);
- the fuzzy controller, 100 episodes on the same starts;
- position control, 3 × 30 episodes on seeds 1001–1003.

No learner's score enters: a physics number the learners are judged on must not be chosen
by them (DESIGN §8). The evaluation seed 1 000 000 is never used here.

Objective J, the sum of each row's shortfall against its target (J = 0 meets all):
- K = 1: no force-limit failures and no jamming: max(0, force-limit share − 0.02)
  + max(0, step-limit share − 0.02);
- fuzzy: max(0, 0.95 − success) + max(0, 12 − steps)/12 + max(0, steps − 20)/20
  + max(0, −14 − reward)/14 + max(0, reward + 6)/6;
- position: max(0, success − 0.5) + max(0, 0.5 − share of its failures that are force-limit
  failures within its first 3 steps).

Usage: PEGRL=target/release/pegrl python3 scripts/calibrate_fixed_rows.py OUT_DIR
       [--stiffness 2 5 ...] [--friction 0.2 ...]
Writes OUT_DIR/grid.csv and OUT_DIR/grid.md; each run stays in OUT_DIR/runs/ and a pair
already finished is read back, not rerun (the runs' folders are pegrl's, write-once).
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys
from pathlib import Path

SELECTION_SEED = 2_000_000
POSITION_SEEDS = (1001, 1002, 1003)


def run(pegrl, args, out):
    if (out / "DONE").exists():
        return
    cmd = [pegrl, "run", *args, "--out", str(out)]
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")


def episodes(folder):
    with open(folder / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def pair(pegrl, root, k, mu):
    tag = f"k{k:g}-mu{mu:g}"
    base = root / "runs" / tag
    base.mkdir(parents=True, exist_ok=True)
    overlay = base.parent / f"{tag}.toml"
    overlay.write_text(f"[contact]\nstiffness_n_per_mm = {k!r}\nfriction = {mu!r}\n")
    common = ["--config", str(overlay)]
    run(pegrl, ["constant", "--stiffness", "1,1,1", "--episodes", "100",
                "--seed", str(SELECTION_SEED), *common], base / "k1")
    run(pegrl, ["fuzzy", "--episodes", "100", "--seed", str(SELECTION_SEED), *common],
        base / "fuzzy")
    for s in POSITION_SEEDS:
        run(pegrl, ["position", "--episodes", "30", "--seed", str(s), *common],
            base / f"position-{s}")

    k1 = episodes(base / "k1")
    fz = episodes(base / "fuzzy")
    pos = [e for s in POSITION_SEEDS for e in episodes(base / f"position-{s}")]

    def share(rows, outcome):
        return sum(r["outcome"] == outcome for r in rows) / len(rows)

    def success(rows):
        return sum(r["success"] == "true" for r in rows) / len(rows)

    row = {"stiffness_n_per_mm": k, "friction": mu}
    row["k1_success"] = success(k1)
    row["k1_force_limit"] = share(k1, "force_limit")
    row["k1_step_limit"] = share(k1, "step_limit")
    row["k1_bottomed"] = share(k1, "bottomed")
    row["k1_steps"] = statistics.fmean(float(r["steps"]) for r in k1)
    row["k1_reward"] = statistics.fmean(float(r["reward"]) for r in k1)
    row["fuzzy_success"] = success(fz)
    row["fuzzy_steps"] = statistics.fmean(float(r["steps"]) for r in fz)
    row["fuzzy_reward"] = statistics.fmean(float(r["reward"]) for r in fz)
    failures = [r for r in pos if r["success"] != "true"]
    early = [r for r in failures if r["outcome"] == "force_limit" and int(r["steps"]) <= 3]
    row["position_success"] = success(pos)
    row["position_failures"] = len(failures)
    row["position_force_limit"] = sum(r["outcome"] == "force_limit" for r in failures)
    row["position_early_force_limit"] = len(early)
    early_share = len(early) / len(failures) if failures else 0.0
    j_k1 = max(0.0, row["k1_force_limit"] - 0.02) + max(0.0, row["k1_step_limit"] - 0.02)
    steps, reward = row["fuzzy_steps"], row["fuzzy_reward"]
    j_fuzzy = (max(0.0, 0.95 - row["fuzzy_success"]) + max(0.0, 12 - steps) / 12
               + max(0.0, steps - 20) / 20 + max(0.0, -14 - reward) / 14
               + max(0.0, reward + 6) / 6)
    j_position = max(0.0, row["position_success"] - 0.5) + max(0.0, 0.5 - early_share)
    row["j"] = j_k1 + j_fuzzy + j_position
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--stiffness", type=float, nargs="+", default=[2, 5, 10, 20, 24, 30, 40])
    p.add_argument("--friction", type=float, nargs="+", default=[0.2, 0.3, 0.4, 0.5])
    a = p.parse_args()
    pegrl = os.environ.get("PEGRL", "pegrl")
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in a.stiffness:
        for mu in a.friction:
            rows.append(pair(pegrl, a.out, k, mu))
            r = rows[-1]
            print(f"k_env {k:g} N/mm, μ {mu:g}: J {r['j']:.3f}", flush=True)
    with open(a.out / "grid.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    best = min(rows, key=lambda r: r["j"])
    pct = lambda x: f"{100 * x:.0f} %"
    lines = [
        "| k_env (N/mm) | μ | J | K = 1 success | K = 1 force-limit, step-limit | K = 1 steps, reward"
        " | fuzzy success, steps, reward | position success | position failures: force-limit,"
        " of them in steps 1–3 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mark = "**" if r is best else ""
        lines.append(
            f"| {mark}{r['stiffness_n_per_mm']:g}{mark} | {mark}{r['friction']:g}{mark}"
            f" | {mark}{r['j']:.3f}{mark} | {pct(r['k1_success'])}"
            f" | {pct(r['k1_force_limit'])}, {pct(r['k1_step_limit'])}"
            f" | {r['k1_steps']:.1f}, {r['k1_reward']:.2f}"
            f" | {pct(r['fuzzy_success'])}, {r['fuzzy_steps']:.1f}, {r['fuzzy_reward']:.2f}"
            f" | {pct(r['position_success'])}"
            f" | {r['position_failures']}: {r['position_force_limit']}, "
            f"{r['position_early_force_limit']} |")
    (a.out / "grid.md").write_text("\n".join(lines) + "\n")
    print(f"lowest J: k_env {best['stiffness_n_per_mm']:g} N/mm, μ {best['friction']:g}"
          f" (J {best['j']:.3f})")


if __name__ == "__main__":
    main()
