"""Stable-Baselines3 on ``pegrl/PegInHole-v1`` (defaults, no wrappers) against the best
single constant stiffness, on the same held-out starts.

    pip install ./python stable-baselines3
    python python/examples/sb3_vs_constant.py                 # PPO, 20 000 steps, seeds 1 2 3
    python python/examples/sb3_vs_constant.py --algos ppo sac td3 --steps 20000

Each learner trains with SB3's default hyper-parameters on the v1 env (its default
configuration; run seed = the training seed), then runs its deterministic policy for
``--episodes`` (100) episodes from the evaluation starts of ``pegrl eval`` and ``pegrl
sweep``: run seed 1 000 000, episodes 0…99 of it (= episodes 1…100 of ``pegrl run --seed
1000000``). Every constant (K1, K2, K3) on the sweep's grid (``--grid``, default the
``discrete.stiffness_actions`` 0.1, 1, 1.5, 2, 4: 125 constants) runs the same episodes in
the pure Rust loop (``pegrl.native_rollout``, bit-identical to stepping the env). Writes
``OUT/<algo>.csv`` (per seed), ``OUT/constants.csv`` (per constant) and ``OUT/summary.md``.
With ``--reuse``, a CSV already in OUT for the same seeds, steps and episodes is read
instead of run again (to finish an interrupted run, or to add an algorithm).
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


def evaluate(policy: Any, episodes: int) -> Dict[str, float]:
    """``policy(obs) -> action`` on the held-out starts: success rate, mean reward, mean steps."""
    env = gymnasium.make("pegrl/PegInHole-v1")
    successes, rewards, steps = 0, [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED) if k == 0 else env.reset()
        total, n, done = 0.0, 0, False
        while not done:
            obs, r, te, tr, info = env.step(policy(obs))
            total, n, done = total + r, n + 1, te or tr
        successes += info["outcome"] == "success"
        rewards.append(total)
        steps.append(n)
    return {"success_rate": successes / episodes, "mean_reward": float(np.mean(rewards)), "mean_steps": float(np.mean(steps))}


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
            }
        )
    return out


def train(algo: str, seed: int, steps: int) -> Tuple[Any, float]:
    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)  # small MLPs: threads only contend on a shared 2-core machine
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    env = gymnasium.make("pegrl/PegInHole-v1")
    t0 = time.perf_counter()
    model = cls("MlpPolicy", env, seed=seed, verbose=0)
    model.learn(total_timesteps=steps)
    return model, time.perf_counter() - t0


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
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", nargs="+", default=["ppo"], choices=["ppo", "sac", "td3"])
    p.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--grid", type=float, nargs="+", default=[0.1, 1.0, 1.5, 2.0, 4.0])
    p.add_argument("--out", type=Path, default=ROOT / "results" / "sb3")
    p.add_argument("--reuse", action="store_true", help="read the CSVs already in OUT that match instead of running them again")
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    grid = sorted(itertools.product(a.grid, repeat=3))
    table = read_csv(a.out / "constants.csv") if a.reuse and (a.out / "constants.csv").exists() else []
    if sorted((r["k1"], r["k2"], r["k3"]) for r in table) != grid or any(r["episodes"] != a.episodes for r in table):
        table = constants(a.grid, a.episodes)
        write_csv(a.out / "constants.csv", table)
    best = max(table, key=lambda r: (r["success_rate"], r["mean_reward"]))
    print(f"best constant {best['k1']}, {best['k2']}, {best['k3']}: success {best['success_rate']:.2f} ({time.perf_counter() - t0:.0f} s)")

    results: Dict[str, List[Dict[str, Any]]] = {}
    for algo in a.algos:
        path = a.out / f"{algo}.csv"
        if a.reuse and path.exists():
            rows = read_csv(path)
            if [r["seed"] for r in rows] == a.seeds and all(r["steps"] == a.steps and r["episodes"] == a.episodes for r in rows):
                results[algo] = rows
                print(f"{algo}: read {path}")
                continue
        rows = []
        for seed in a.seeds:
            model, seconds = train(algo, seed, a.steps)
            scores = evaluate(lambda obs: model.predict(obs, deterministic=True)[0], a.episodes)
            rows.append({"algo": algo, "seed": seed, "steps": a.steps, "episodes": a.episodes, "train_seconds": round(seconds, 1), **scores})
            print(f"{algo} seed {seed}: success {scores['success_rate']:.2f}, reward {scores['mean_reward']:.2f}, {seconds:.0f} s")
        write_csv(a.out / f"{algo}.csv", rows)
        results[algo] = rows

    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    versions = ", ".join(f"{m} {importlib.metadata.version(m)}" for m in ("pegrl", "gymnasium", "stable-baselines3", "torch"))
    lines = [
        "# SB3 on `pegrl/PegInHole-v1` against the best constant stiffness",
        "",
        f"Made by `python python/examples/sb3_vs_constant.py {' '.join(sys.argv[1:])}`".rstrip() + f" at commit {commit}; {versions}.",
        f"Held-out starts: run seed {EVAL_SEED}, {a.episodes} episodes (those of `pegrl eval` and `pegrl sweep`).",
        f"Learners: SB3 defaults, {a.steps} steps, seeds {' '.join(map(str, a.seeds))}, deterministic policy.",
        "",
        "| method | success | mean reward | mean steps |",
        "|---|---|---|---|",
        f"| best constant K = ({best['k1']}, {best['k2']}, {best['k3']}) of {len(table)} | {best['success_rate']:.2f} | {best['mean_reward']:.2f} | {best['mean_steps']:.1f} |",
    ]
    for algo, rows in results.items():
        for r in rows:
            lines.append(f"| {algo.upper()} seed {r['seed']} | {r['success_rate']:.2f} | {r['mean_reward']:.2f} | {r['mean_steps']:.1f} |")
        mean = np.mean([r["success_rate"] for r in rows])
        lines.append(f"| {algo.upper()} mean of {len(rows)} | {mean:.2f} | {np.mean([r['mean_reward'] for r in rows]):.2f} | {np.mean([r['mean_steps'] for r in rows]):.1f} |")
    (a.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
