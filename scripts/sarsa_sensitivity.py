#!/usr/bin/env python3
"""SARSA's sensitivity to Table 1's step size α and to the trace weight ω (docs/measurements.md).

Table 1 gives α = 0.95 and traces that grow by ω = 1 on each visit (accumulating traces,
model.md §4); its row stays the headline row. This grid asks whether that choice is why
SARSA converges in only part of the seeds: α ∈ {0.95, 0.5, 0.1} × ω ∈ {1, 1 − λ = 0.05},
each cell 10 seeds of `pegrl run sarsa` (30 episodes, the default otherwise), every saved
table then run greedily by `pegrl eval` on the selection starts (seed 2 000 000, those the
sweep chooses its constants on) and on the held-out starts (seed 1 000 000, Table 3's).
Nothing is chosen from it. Replacing traces, the third trace of the issue's grid, are not an
option of the learner and were not added (the learner stays as Table 1 gives it).

Convergence is read by the rule of docs/model.md §5 (report::stats::ConvergenceRule):
the first episode k from which every 5-episode moving average of adjustment steps stays
within ±1 step of the last 5 episodes' average and at least 90 % of the episodes succeed;
the median over seeds counts an unconverged seed as ∞, as Table 3 does. The default cell
reproduces Table 3's SARSA row (6/10, median 17, saved 78.5 %), which checks this copy of
the rule.

Usage: PEGRL=target/release/pegrl python3 scripts/sarsa_sensitivity.py OUT_DIR
Writes OUT_DIR/sensitivity.csv, OUT_DIR/sensitivity.md and, where matplotlib is installed,
OUT_DIR/sensitivity.png (each seed's converged episode and saved table's success per cell); each run stays in
OUT_DIR/a<α>_w<ω>/seed-<s>/ (its evaluations beside it, eval-<starts>-seed-<s>/)
and a finished run or evaluation is read back, not rerun.
"""

import csv
import os
import statistics
import subprocess
import sys
from pathlib import Path

ALPHAS = ("0.95", "0.5", "0.1")
WEIGHTS = ("1.0", "0.05")
SEEDS = range(1, 11)
STARTS = {"selection": 2_000_000, "held-out": 1_000_000}


def pegrl(args):
    exe = os.environ.get("PEGRL", "pegrl")
    done = subprocess.run([exe, *args], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"pegrl {' '.join(args)} failed:\n{done.stderr}")


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def converged_episode(steps, success, window=5, tolerance=1.0, fraction=0.9):
    n = len(steps)
    if n < window:
        return None
    total = lambda j: sum(steps[j : j + window])  # noqa: E731
    reference, band, last = total(n - window), tolerance * window, n - window
    inside, ok = [False] * (last + 1), True
    for j in range(last, -1, -1):
        ok = ok and abs(total(j) - reference) <= band
        inside[j] = ok
    for j in range(last + 1):
        if inside[j] and sum(success[j:]) + 1e-9 >= fraction * (n - j):
            return j + 1
    return None


def cell(out, alpha, weight):
    folder = out / f"a{alpha}_w{weight}"
    folder.mkdir(parents=True, exist_ok=True)
    overlay = folder / "overlay.toml"
    overlay.write_text(f"[sarsa]\nalpha = {alpha}\ntrace_weight = {weight}\n")
    result = {"alpha": alpha, "trace_weight": weight, "converged": [], "eval": {}}
    for seed in SEEDS:
        run = folder / f"seed-{seed}"
        if not (run / "DONE").exists():
            pegrl(["run", "sarsa", "--seed", str(seed), "--config", str(overlay), "--out", str(run)])
        training = rows(run / "episodes.csv")
        steps = [int(r["steps"]) for r in training]
        success = [r["success"] == "true" for r in training]
        result["converged"].append(converged_episode(steps, success))
        for name, eval_seed in STARTS.items():
            # Beside the run, not in it: a file added to a finished run is damage.
            target = folder / f"eval-{name}-seed-{seed}"
            if not (target / "DONE").exists():
                pegrl(["eval", "--policy", str(run), "--seed", str(eval_seed), "--out", str(target)])
            episodes = rows(target / "episodes.csv")
            result["eval"].setdefault(name, []).append(
                (
                    sum(r["success"] == "true" for r in episodes) / len(episodes),
                    statistics.mean(float(r["reward"]) for r in episodes),
                    statistics.mean(int(r["steps"]) for r in episodes),
                )
            )
    return result


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    results = [cell(out, a, w) for a in ALPHAS for w in WEIGHTS]
    header = ["alpha", "trace_weight", "converged", "converged_by_25", "median_converged_episode"]
    for name in STARTS:
        header += [f"{name}_success", f"{name}_reward", f"{name}_steps", f"{name}_success_per_seed"]
    table = []
    for r in results:
        finite = [k for k in r["converged"] if k is not None]
        median = statistics.median(k if k is not None else float("inf") for k in r["converged"])
        row = [r["alpha"], r["trace_weight"], len(finite), sum(k <= 25 for k in finite), median]
        for name in STARTS:
            scores = r["eval"][name]
            row += [
                statistics.mean(s for s, _, _ in scores),
                statistics.mean(w for _, w, _ in scores),
                statistics.mean(n for _, _, n in scores),
                " ".join(f"{s:.2f}" for s, _, _ in scores),
            ]
        table.append(row)
    with open(out / "sensitivity.csv", "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([header, *table])
    lines = [
        "| α | ω | converged (of 10; by episode 25) | median episode | "
        "selection starts: success, reward, steps | held-out: success, reward, steps |",
        "|---|---|---|---|---|---|",
    ]
    for row in table:
        median = "∞" if row[4] == float("inf") else f"{row[4]:g}"
        sel, held = row[5:8], row[9:12]
        lines.append(
            f"| {row[0]} | {row[1]} | {row[2]} ({row[3]}) | {median} | "
            f"{100 * sel[0]:.1f} %, {sel[1]:.2f}, {sel[2]:.1f} | "
            f"{100 * held[0]:.1f} %, {held[1]:.2f}, {held[2]:.1f} |"
        )
    (out / "sensitivity.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    figure(out / "sensitivity.png", results)


def figure(path, results):
    """Per cell, each seed's converged episode (unconverged drawn above the episodes) and
    its saved table's success on the held-out starts."""
    try:
        import matplotlib
    except ImportError:
        print("matplotlib is not installed: no figure", file=sys.stderr)
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"α {r['alpha']}\nω {float(r['trace_weight']):g}" for r in results]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    unconverged = 33
    for i, r in enumerate(results):
        jitter = [i + 0.03 * (s - 5.5) for s in SEEDS]
        episodes = [k if k is not None else unconverged for k in r["converged"]]
        top.scatter(jitter, episodes, s=18, color="tab:blue")
        success = [100 * s for s, _, _ in r["eval"]["held-out"]]
        bottom.scatter(jitter, success, s=18, color="tab:green")
        bottom.hlines(statistics.mean(success), i - 0.25, i + 0.25, color="black")
    top.axhline(25, color="grey", linestyle="--", linewidth=1)
    top.set_ylim(0, unconverged + 2)
    top.set_yticks([0, 10, 20, 25, 30, unconverged], ["0", "10", "20", "25", "30", "none"])
    top.set_ylabel("converged episode")
    top.set_title("SARSA, 10 seeds × 30 episodes per cell (Table 1: α 0.95, ω 1)")
    bottom.axhline(86, color="grey", linestyle=":", linewidth=1)
    bottom.set_ylabel("saved table's success, %\n(100 held-out starts)")
    bottom.set_ylim(-5, 105)
    bottom.set_xticks(range(len(results)), labels)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
