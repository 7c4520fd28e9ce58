"""Stable-Baselines3 on ``pegrl/PegInHole-v1`` (defaults, no wrappers) against the best
single constant stiffness, on the same held-out starts.

    pip install ./python stable-baselines3 matplotlib
    python python/examples/sb3_vs_constant.py                 # PPO, 20 000 steps, seeds 1 2 3
    python python/examples/sb3_vs_constant.py --algos ppo sac td3 --steps 20000
    python python/examples/sb3_vs_constant.py --seeds 1 2 3 4 5 --budgets 4096 8192 16384

Each learner trains with SB3's default hyper-parameters on the v1 env (its default
configuration; run seed = the training seed), then runs its deterministic policy for
``--episodes`` (100) episodes from the evaluation starts of ``pegrl eval`` and ``pegrl
sweep``: run seed 1 000 000, episodes 0…99 of it (= episodes 1…100 of ``pegrl run --seed
1000000``). Every constant (K1, K2, K3) on the sweep's grid (``--grid``, default the
``discrete.stiffness_actions`` 0.1, 1, 1.5, 2, 4: 125 constants) runs the same episodes in
the pure Rust loop (``pegrl.native_rollout``, bit-identical to stepping the env). The best
constant is the best of the grid on these very starts (success, then reward): the
learners are compared with the constant a user would pick knowing the test.

``--budgets`` evaluates one training run per seed at several budgets (a learning curve):
the run trains to the largest, and each time it has taken at least a budget's steps, with
the policy updated on all of them (at the start of the next rollout, or at the end), the
deterministic policy runs the held-out episodes. The evaluation steps its own env and
draws no random number, so the policy at a budget is the one ``learn(total_timesteps=
budget)`` would return, when the budget is a whole number of rollouts (PPO: 2048 steps;
the ``steps`` column says what was taken). Budget 0 is the untrained policy (SB3's
initialisation for that seed). ``--steps N`` is ``--budgets N``.

Writes ``OUT/<algo>.csv`` (a row per seed and budget, written after every seed),
``OUT/constants.csv`` (per constant), ``OUT/summary.md`` and, with more than one budget,
``OUT/curve.png`` (success and reward against the budget, the constant's as lines; needs
matplotlib). With ``--reuse``, what is already in OUT for the same grid, budgets and
episodes is read instead of run again, seed by seed (to finish an interrupted run, or to
add an algorithm or seeds).
"""

from __future__ import annotations

import argparse
import csv
import importlib.metadata
import itertools
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import gymnasium
import numpy as np

import pegrl

EVAL_SEED = 1_000_000
ROOT = Path(__file__).resolve().parents[2]
OUTCOMES = ("success", "bottomed", "force_limit", "step_limit")
ALGOS = ("ppo", "sac", "td3")


def evaluate(policy: Any, episodes: int) -> Dict[str, float]:
    """``policy(obs) -> action`` on the held-out starts: success rate, mean reward, mean
    steps, and the episodes of each outcome."""
    env = gymnasium.make("pegrl/PegInHole-v1")
    outcomes = dict.fromkeys(OUTCOMES, 0)
    rewards, steps = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED) if k == 0 else env.reset()
        total, n, done = 0.0, 0, False
        while not done:
            obs, r, te, tr, info = env.step(policy(obs))
            total, n, done = total + r, n + 1, te or tr
        outcomes[info["outcome"]] += 1
        rewards.append(total)
        steps.append(n)
    return {
        "success_rate": outcomes["success"] / episodes,
        "mean_reward": float(np.mean(rewards)),
        "mean_steps": float(np.mean(steps)),
        **{o: outcomes[o] for o in OUTCOMES[1:]},
    }


def constants(grid: Sequence[float], episodes: int) -> List[Dict[str, Any]]:
    """Every constant of ``grid``³ on the held-out starts, in the Rust loop."""
    out = []
    lo, hi = 0.1, 4.0
    config = gymnasium.make("pegrl/PegInHole-v1").unwrapped.config_toml(1)
    if "stiffness_range = [0.1, 4.0]" not in config:
        sys.exit("sb3_vs_constant.py: expects continuous.stiffness_range = [0.1, 4.0]")
    for k in itertools.product(grid, repeat=3):
        rows, _ = pegrl.native_rollout("ddpg", None, EVAL_SEED, episodes, [list(k)])
        ends = [r for r in rows if r["terminated"] or r["truncated"]]
        assert len(ends) == episodes
        totals: Dict[int, float] = {}
        for r in rows:
            totals[r["episode"]] = totals.get(r["episode"], 0.0) + r["reward"]
        assert all(lo <= x <= hi for x in k)
        out.append(
            {
                "k1": k[0],
                "k2": k[1],
                "k3": k[2],
                "episodes": episodes,
                "success_rate": sum(r["outcome"] == "success" for r in ends) / episodes,
                "mean_reward": float(np.mean(list(totals.values()))),
                "mean_steps": len(rows) / episodes,
                **{o: sum(r["outcome"] == o for r in ends) for o in OUTCOMES[1:]},
            }
        )
    return out


def train(algo: str, seed: int, budgets: Sequence[int], episodes: int,
          on_row: Any = None) -> List[Dict[str, Any]]:
    """One training run to ``max(budgets)``, its deterministic policy evaluated on the
    held-out starts at each budget: a row per budget. ``on_row(rows)`` is called with the
    rows so far after each budget (a run stopped mid-seed keeps its finished budgets)."""
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class AtBudgets(BaseCallback):  # type: ignore[misc]
        """Evaluates once the run has taken a budget's steps and updated on all of them:
        at the start of the next rollout (after the update), or at the end of training."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: List[Dict[str, Any]] = []
            self.pending = sorted(budgets)
            self.eval_seconds = 0.0

        def _evaluate_due(self) -> None:
            while self.pending and self.num_timesteps >= self.pending[0]:
                t = time.perf_counter()
                scores = evaluate(lambda obs: self.model.predict(obs, deterministic=True)[0], episodes)
                self.eval_seconds += time.perf_counter() - t
                row = {"algo": algo, "seed": seed, "budget": self.pending.pop(0), "steps": self.num_timesteps, "episodes": episodes}
                row["train_seconds"] = round(time.perf_counter() - t0 - self.eval_seconds, 1)
                self.rows.append({**row, **scores})
                if on_row is not None:
                    on_row(self.rows)
                print(f"{algo} seed {seed} at {row['steps']} steps: success {scores['success_rate']:.2f}, "
                      f"reward {scores['mean_reward']:.2f}, {row['train_seconds']:.0f} s of training", flush=True)

        def _on_rollout_start(self) -> None:
            self._evaluate_due()

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self._evaluate_due()

    torch.set_num_threads(1)  # small MLPs: threads only contend on a shared 2-core machine
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    env = gymnasium.make("pegrl/PegInHole-v1")
    t0 = time.perf_counter()
    model = cls("MlpPolicy", env, seed=seed, verbose=0)
    callback = AtBudgets()
    model.learn(total_timesteps=max(budgets), callback=callback)
    assert not callback.pending, f"budgets not reached: {callback.pending}"
    return callback.rows


def read_csv(path: Path) -> List[Dict[str, Any]]:
    """Rows written by ``write_csv``, numbers as numbers."""

    def value(v: str) -> Any:
        try:
            return int(v)
        except ValueError:
            try:
                return float(v)
            except ValueError:
                return v

    with open(path, newline="") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def write_csv(path: Path, rows: List[Dict[str, Any]]) -> None:
    # Through a temporary file: an interrupted run leaves the last complete CSV, never half of one.
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def reached(rows: List[Dict[str, Any]], target: float, key: str = "success_rate") -> Any:
    """The first budget whose ``key`` is at least ``target``, or None."""
    return next((r["budget"] for r in sorted(rows, key=lambda r: r["budget"]) if r[key] >= target), None)


def held_from(rows: List[Dict[str, Any]], target: float, key: str = "success_rate") -> Any:
    """The first budget from which ``key`` stays at least ``target`` at every later budget,
    or None when the last budget is below it."""
    out = None
    for r in sorted(rows, key=lambda r: r["budget"], reverse=True):
        if r[key] < target:
            break
        out = r["budget"]
    return out


def by_budget(rows: List[Dict[str, Any]]) -> Dict[int, List[Dict[str, Any]]]:
    out: Dict[int, List[Dict[str, Any]]] = {}
    for r in sorted(rows, key=lambda r: (r["budget"], r["seed"])):
        out.setdefault(r["budget"], []).append(r)
    return out


def figure(path: Path, results: Dict[str, List[Dict[str, Any]]], best: Dict[str, Any], label: str) -> None:
    """Success and mean reward against the budget: each seed thin, the mean thick, the best
    constant as a horizontal line."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(f"no figure: matplotlib is not installed ({path} not written)")
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, name in ((axes[0], "success_rate", "held-out success"), (axes[1], "mean_reward", "held-out mean reward")):
        ax.axhline(best[key], color="k", ls="--", lw=1.2, label=label)
        for i, (algo, rows) in enumerate(results.items()):
            color = f"C{i}"
            for seed in sorted({r["seed"] for r in rows}):
                mine = sorted((r for r in rows if r["seed"] == seed), key=lambda r: r["budget"])
                ax.plot([r["steps"] for r in mine], [r[key] for r in mine], color=color, lw=0.7, alpha=0.45, marker=".")
            grouped = by_budget(rows)
            xs = [float(np.mean([r["steps"] for r in g])) for g in grouped.values()]
            ax.plot(xs, [float(np.mean([r[key] for r in g])) for g in grouped.values()], color=color, lw=2.2, marker="o",
                    label=f"{algo.upper()} mean of {len({r['seed'] for r in rows})} seeds (thin: each seed)")
        # symlog: budget 0 (the untrained policy) on the axis, the others on a log scale.
        ax.set_xscale("symlog", base=2, linthresh=min(r["steps"] for rows in results.values() for r in rows if r["steps"] > 0))
        ax.set_xlabel("training steps (adjustment steps)")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("SB3 (default hyper-parameters) on pegrl/PegInHole-v1, deterministic policy, 100 held-out starts", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def summary(out: Path, results: Dict[str, List[Dict[str, Any]]], table: List[Dict[str, Any]], best: Dict[str, Any]) -> List[str]:
    """summary.md's lines: the constant, every row, and the first budget that reaches the constant."""
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    versions = ", ".join(f"{m} {importlib.metadata.version(m)}" for m in ("pegrl", "gymnasium", "stable-baselines3", "torch"))
    constant = f"best constant K = ({best['k1']}, {best['k2']}, {best['k3']}) of {len(table)}"
    failures = lambda r: ", ".join(f"{r[o]} {o.replace('_', ' ')}" for o in OUTCOMES[1:] if r[o])  # noqa: E731
    lines = [
        "# SB3 on `pegrl/PegInHole-v1` against the best constant stiffness",
        "",
        f"Made by `python python/examples/sb3_vs_constant.py {' '.join(sys.argv[1:])}`".rstrip() + f" at commit {commit}; {versions}.",
        f"Held-out starts: run seed {EVAL_SEED}, {best['episodes']} episodes (those of `pegrl eval` and `pegrl sweep`).",
        "The best constant is the best of the grid on these starts (success, then reward).",
        "",
    ]
    for algo, rows in results.items():
        command = out / f"{algo}.command"
        ran = f", by `{command.read_text().strip()}`" if command.exists() else ""
        seeds = sorted({r["seed"] for r in rows})
        lines.append(f"- {algo.upper()}: SB3 defaults, seeds {' '.join(map(str, seeds))}, budgets {' '.join(map(str, by_budget(rows)))} steps, deterministic policy{ran}.")
        # A seed stopped before its last budget: said, so that no mean is read as over all seeds.
        for b, group in by_budget(rows).items():
            missing = sorted(set(seeds) - {r["seed"] for r in group})
            if missing:
                lines.append(f"  - budget {b}: no row for seed {' '.join(map(str, missing))} (its run stopped before it); the mean there is over {len(group)} seeds.")
    lines += [
        "",
        "| method | budget (steps taken) | success | mean reward | mean steps | failures | training s |",
        "|---|---|---|---|---|---|---|",
        f"| {constant} | – | {best['success_rate']:.2f} | {best['mean_reward']:.2f} | {best['mean_steps']:.1f} | {failures(best)} | – |",
    ]
    for algo, rows in results.items():
        for b, group in by_budget(rows).items():
            for r in group:
                lines.append(f"| {algo.upper()} seed {r['seed']} | {b} ({r['steps']}) | {r['success_rate']:.2f} | {r['mean_reward']:.2f} | {r['mean_steps']:.1f} | {failures(r)} | {r['train_seconds']:.0f} |")
            mean = lambda k: float(np.mean([r[k] for r in group]))  # noqa: E731
            lines.append(f"| **{algo.upper()} mean of {len(group)}** | {b} | **{mean('success_rate'):.2f}** | {mean('mean_reward'):.2f} | {mean('mean_steps'):.1f} | | |")
    for key, name in (("success_rate", "success"), ("mean_reward", "mean reward")):
        lines += ["", f"The deterministic policy's {name} against the best constant's ({best[key]:.2f}): the first budget "
                      "that reaches it, and the budget from which every later one stays there (\"never\": the last is below it):", ""]
        for algo, rows in results.items():
            last = max(r["budget"] for r in rows)
            seeds = sorted({r["seed"] for r in rows})
            means = [{"budget": b, key: float(np.mean([r[key] for r in g]))} for b, g in by_budget(rows).items()]
            text = []
            for label, mine in [(f"seed {s}", [r for r in rows if r["seed"] == s]) for s in seeds] + [("the mean of the seeds", means)]:
                first, held = reached(mine, best[key], key), held_from(mine, best[key], key)
                text.append(f"{label}: {first if first is not None else f'not by {last}'}, held from {held if held is not None else 'never'}")
            lines.append(f"- {algo.upper()}: {'; '.join(text)}.")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", nargs="+", default=["ppo"], choices=list(ALGOS))
    p.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--steps", type=int, help="one budget: train this many steps (default 20000)")
    budget.add_argument("--budgets", type=int, nargs="+", help="evaluate each seed's run at these step counts (ascending; 0: before training)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--grid", type=float, nargs="+", default=[0.1, 1.0, 1.5, 2.0, 4.0])
    p.add_argument("--out", type=Path, default=ROOT / "results" / "sb3")
    p.add_argument("--reuse", action="store_true", help="read what is already in OUT for the same settings instead of running it again")
    p.add_argument("--report", action="store_true",
                   help="run nothing: summary.md and curve.png from OUT's constants.csv and the algorithms' CSVs as they are "
                        "(to put runs of different budgets, made by separate commands, in one summary)")
    a = p.parse_args()
    budgets = a.budgets or [a.steps if a.steps is not None else 20_000]
    if any(b < 0 for b in budgets) or sorted(set(budgets)) != budgets or budgets[-1] == 0:
        p.error(f"--budgets/--steps: step counts >= 0 (0: the untrained policy) in ascending order without repeats, "
                f"the last positive; got {budgets}")
    if a.episodes <= 0:
        p.error(f"--episodes: at least 1, got {a.episodes}")
    if len(set(a.seeds)) != len(a.seeds):
        p.error(f"--seeds: each seed once, got {a.seeds}")

    results: Dict[str, List[Dict[str, Any]]] = {}
    if a.report:
        for name in ["constants"] + a.algos:
            if not (a.out / f"{name}.csv").exists():
                p.error(f"--report: {a.out / f'{name}.csv'} does not exist (run without --report first)")
        table = read_csv(a.out / "constants.csv")
        results = {algo: read_csv(a.out / f"{algo}.csv") for algo in a.algos}
        best = max(table, key=lambda r: (r["success_rate"], r["mean_reward"]))
        for algo, rows in results.items():
            if any(r["episodes"] != best["episodes"] for r in rows):
                p.error(f"--report: {a.out / f'{algo}.csv'} was evaluated on other episodes than constants.csv ({best['episodes']})")
    else:
        a.out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        grid = sorted(itertools.product(a.grid, repeat=3))
        table = read_csv(a.out / "constants.csv") if a.reuse and (a.out / "constants.csv").exists() else []
        if sorted((r["k1"], r["k2"], r["k3"]) for r in table) != grid or any(r["episodes"] != a.episodes for r in table):
            table = constants(a.grid, a.episodes)
            write_csv(a.out / "constants.csv", table)
        best = max(table, key=lambda r: (r["success_rate"], r["mean_reward"]))
        print(f"best constant {best['k1']}, {best['k2']}, {best['k3']}: success {best['success_rate']:.2f} ({time.perf_counter() - t0:.0f} s)", flush=True)

        for algo in a.algos:
            path = a.out / f"{algo}.csv"
            done: Dict[int, List[Dict[str, Any]]] = {}
            if a.reuse and path.exists():
                for seed, group in itertools.groupby(sorted(read_csv(path), key=lambda r: r["seed"]), key=lambda r: r["seed"]):
                    rows = list(group)
                    if sorted(r.get("budget", -1) for r in rows) == budgets and all(r["episodes"] == a.episodes for r in rows):
                        done[seed] = rows
            out: List[Dict[str, Any]] = []
            (a.out / f"{algo}.command").write_text(f"python python/examples/sb3_vs_constant.py {' '.join(sys.argv[1:])}\n")
            for seed in a.seeds:
                if seed in done:
                    print(f"{algo} seed {seed}: read {path}")
                    out.extend(done[seed])
                else:
                    out.extend(train(algo, seed, budgets, a.episodes, on_row=lambda rows: write_csv(path, out + rows)))
                write_csv(path, out)
            results[algo] = out

    # The summary and the curve cover every algorithm with a CSV in OUT, not only those of
    # this command: runs of one algorithm at a time must not drop the others' rows.
    for algo in ALGOS:
        path = a.out / f"{algo}.csv"
        if algo not in results and path.exists():
            rows = read_csv(path)
            if all(r["episodes"] == best["episodes"] for r in rows):
                results[algo] = rows
            else:
                print(f"{path} left out of the summary: evaluated on other episodes than constants.csv")
    results = {algo: results[algo] for algo in ALGOS if algo in results}

    lines = summary(a.out, results, table, best)
    (a.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if any(len(by_budget(rows)) > 1 for rows in results.values()):
        constant = f"best constant K = ({best['k1']}, {best['k2']}, {best['k3']})"
        figure(a.out / "curve.png", results, best, constant)


if __name__ == "__main__":
    main()
