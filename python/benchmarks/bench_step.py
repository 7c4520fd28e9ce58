"""The env's speed from Python: steps per second of ``pegrl/PegInHole-v1`` under a random
policy, and the binding's overhead against a pure Rust loop of the same episodes.

    python python/benchmarks/bench_step.py [--episodes 20] [--repeat 5] [--seed 1]
        [--env-id pegrl/PegInHole-v1] [--overlay FILE.toml] [--mujoco]

1. **Random policy**: ``gymnasium.make(env_id)`` (the default configuration unless
   ``--overlay``), ``reset(seed)`` then plain ``reset()``, each step
   ``env.action_space.sample()`` (seeded), for ``--episodes`` episodes: the wall time of
   the whole loop (resets, sampling and Gymnasium's wrappers included) gives the steps per
   second a user sees. Its actions are recorded per episode.
2. **The same episodes, three ways**, timing each ``step`` call alone: the env made by
   ``gymnasium.make`` (its ``PassiveEnvChecker``, ``OrderEnforcing`` and ``TimeLimit``
   included), the unwrapped ``PegInHoleEnv``, and ``pegrl.native_rollout(...,
   per_episode=True)``, a pure Rust loop that times ``Environment::step`` alone and must
   step bit for bit the same episodes (checked: every reward). Per step, the fastest of
   ``--repeat`` rounds (the machine may be shared), then totals over the steps.

The binding's overhead is the unwrapped ``env.step`` less the Rust step (argument checks,
the action's and the observation's conversion, the info dict, releasing and taking the
GIL): the median over the steps of the paired differences, as a share of the mean and of
the median Rust step; Gymnasium's wrappers are the made env's ``step`` less the unwrapped
one. The script prints a Markdown table (docs/measurements.md keeps it, dated).
With ``--mujoco`` it also times a MuJoCo Gymnasium env's step (``gymnasium[mujoco]``).
"""

import argparse
import platform
import time

import gymnasium
import numpy as np

import pegrl


def random_policy(env, episodes, seed):
    """Wall seconds of the whole loop, and each episode's actions."""
    env.action_space.seed(seed)
    recorded = []
    t0 = time.perf_counter()
    for k in range(episodes):
        env.reset(seed=seed) if k == 0 else env.reset()
        actions = []
        done = False
        while not done:
            a = env.action_space.sample()
            actions.append(a)
            _, _, terminated, truncated, _ = env.step(a)
            done = terminated or truncated
        recorded.append(actions)
    return time.perf_counter() - t0, recorded


def python_loop(env, recorded, seed):
    """Seconds of each env.step call and its reward, in order."""
    times, rewards = [], []
    for k, actions in enumerate(recorded):
        env.reset(seed=seed) if k == 0 else env.reset()
        for a in actions:
            t0 = time.perf_counter()
            _, reward, _, _, _ = env.step(a)
            times.append(time.perf_counter() - t0)
            rewards.append(reward)
    return np.asarray(times), rewards


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="pegrl/PegInHole-v1", choices=sorted(pegrl.ENV_IDS))
    p.add_argument("--overlay", default=None, help="a TOML overlay (default: the default configuration)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--mujoco", action="store_true")
    args = p.parse_args()

    kwargs = pegrl.ENV_IDS[args.env_id]
    made = gymnasium.make(args.env_id, overlay=args.overlay)
    wall, recorded = random_policy(made, args.episodes, args.seed)
    steps = sum(len(a) for a in recorded)

    unwrapped = pegrl.PegInHoleEnv(overlay=args.overlay, **kwargs)
    native_actions = [[np.asarray(a).tolist() if isinstance(a, np.ndarray) else int(a) for a in ep] for ep in recorded]
    best = {}
    for _ in range(args.repeat):
        t_made, r_made = python_loop(made, recorded, args.seed)
        t_unwrapped, r_unwrapped = python_loop(unwrapped, recorded, args.seed)
        rows, t_rust = pegrl.native_rollout(
            kwargs["experiment"],
            args.overlay,
            args.seed,
            len(recorded),
            native_actions,
            normalized_actions=kwargs.get("normalized_actions", False),
            per_episode=True,
        )
        r_rust = [row["reward"] for row in rows]
        # The same episodes, bit for bit, or the comparison means nothing.
        assert [r.hex() for r in r_made] == [r.hex() for r in r_unwrapped] == [r.hex() for r in r_rust], "episodes differ"
        for name, t in (("made", t_made), ("unwrapped", t_unwrapped), ("rust", np.asarray(t_rust))):
            best[name] = t if name not in best else np.minimum(best[name], t)

    rust, unw, mk = best["rust"], best["unwrapped"], best["made"]
    # A step's cost varies 100-fold (how long it takes to settle), and a shared machine
    # adds noise of that order to the long ones: the overhead is the median of the paired
    # per-step differences, not the difference of the totals.
    binding, wrappers = float(np.median(unw - rust)), float(np.median(mk - unw))
    mean_rust, median_rust = rust.mean(), float(np.median(rust))
    outcomes = {}
    for row in rows:
        if row["outcome"] is not None:
            outcomes[row["outcome"]] = outcomes.get(row["outcome"], 0) + 1
    overlay = args.overlay or "the default configuration"
    print(f"{args.env_id} ({overlay}), random policy (action_space.sample, seed {args.seed}): "
          f"{args.episodes} episodes ({', '.join(f'{n} {o}' for o, n in sorted(outcomes.items()))}), "
          f"{steps} steps; fastest of {args.repeat} rounds per step; pegrl {pegrl.__version__}, "
          f"gymnasium {gymnasium.__version__}, Python {platform.python_version()}")
    print()
    print(f"Random-policy loop from Python, gymnasium.make (resets, sampling, wrappers): "
          f"{steps / wall:.0f} steps/s ({wall:.2f} s)")
    print()
    print("| step | mean µs | median µs | min µs | max µs | steps/s (from the mean) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, t in (
        ("Rust step alone (pure Rust loop)", rust),
        ("`PegInHoleEnv.step` from Python", unw),
        ("`gymnasium.make` env's step", mk),
    ):
        print(
            f"| {name} | {t.mean() * 1e6:.1f} | {np.median(t) * 1e6:.1f} | {t.min() * 1e6:.1f} | "
            f"{t.max() * 1e6:.1f} | {1 / t.mean():.0f} |"
        )
    print()
    for name, t in (("binding overhead (PegInHoleEnv less Rust)", binding), ("Gymnasium's wrappers (make less PegInHoleEnv)", wrappers)):
        print(f"{name}: {t * 1e6:.1f} µs a step (median of the paired differences) = "
              f"{100 * t / mean_rust:.2f} % of the mean Rust step, {100 * t / median_rust:.2f} % of the median one")
    print("(target for the binding: at most 10 % of a step)")

    if args.mujoco:
        try:
            m = gymnasium.make("HalfCheetah-v5")
            m.reset(seed=0)
            n, t0 = 2000, time.perf_counter()
            for _ in range(n):
                m.step(m.action_space.sample())
            print(f"MuJoCo HalfCheetah-v5 step: {(time.perf_counter() - t0) / n * 1e6:.1f} µs/step")
        except Exception as e:  # noqa: BLE001 - report why there is no comparison
            print(f"(no MuJoCo comparison: {e})")


if __name__ == "__main__":
    main()
