"""The env's speed from Python: steps per second of ``pegrl/PegInHole-v1`` under a random
policy, and the binding's overhead against a pure Rust loop of the same episodes.

    python python/benchmarks/bench_step.py [--episodes 20] [--repeat 5] [--seed 1]
        [--env-id pegrl/PegInHole-v1] [--overlay FILE.toml] [--mujoco] [--figure FILE.png]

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
   ``--repeat`` rounds (the machine may be shared; the three ways take turns going first),
   then totals over the steps.

The binding's overhead is the unwrapped ``env.step`` less the Rust step (argument checks,
the action's and the observation's conversion, the info dict, releasing and taking the
GIL): the median over the steps of the paired differences, as a share of the mean and of
the median Rust step; Gymnasium's wrappers are the made env's ``step`` less the unwrapped
one. The script prints a Markdown table (docs/measurements.md keeps it, dated).
With ``--mujoco`` it also times a MuJoCo Gymnasium env's step (``gymnasium[mujoco]``).
With ``--figure`` it draws, per step, the Rust step's time and the binding's and the
wrappers' share of it (matplotlib needed).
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


def figure(path, rust, unwrapped, made, binding, title):
    """Left: each step's time, Rust alone and from Python, sorted by the Rust time. Right:
    each step's binding overhead (paired difference) as a share of its Rust step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = np.argsort(rust)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    x = np.arange(len(rust))
    left.plot(x, rust[order] * 1e6, ".", ms=3, label="Rust step alone")
    left.plot(x, unwrapped[order] * 1e6, ".", ms=2, label="PegInHoleEnv.step from Python")
    left.plot(x, made[order] * 1e6, ".", ms=1.5, label="gymnasium.make env's step")
    left.set_yscale("log")
    left.set_xlabel("steps, sorted by the Rust step's time")
    left.set_ylabel("time of one step (µs, fastest of the rounds)")
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    share = 100 * (unwrapped - rust) / rust
    right.plot(rust * 1e6, share, ".", ms=3, alpha=0.6, label="binding overhead of each step")
    right.axhline(10, color="r", ls="--", lw=1, label="target: 10 % of a step")
    right.axhline(100 * binding / rust.mean(), color="k", lw=1,
                  label=f"median overhead {binding * 1e6:.1f} µs / mean Rust step = {100 * binding / rust.mean():.2f} %")
    right.axhline(100 * binding / np.median(rust), color="k", ls=":", lw=1,
                  label=f"median overhead / median Rust step = {100 * binding / np.median(rust):.1f} %")
    right.set_xscale("log")
    right.set_yscale("symlog", linthresh=1)
    right.set_xlabel("Rust step's time (µs)")
    right.set_ylabel("(PegInHoleEnv.step − Rust step) / Rust step (%)")
    right.legend(fontsize=7)
    right.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="pegrl/PegInHole-v1", choices=sorted(pegrl.ENV_IDS))
    p.add_argument("--overlay", default=None, help="a TOML overlay (default: the default configuration)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--mujoco", action="store_true")
    p.add_argument("--figure", default=None, help="write the per-step figure there (PNG; needs matplotlib)")
    args = p.parse_args()
    if args.episodes < 1 or args.repeat < 1:
        p.error(f"--episodes and --repeat: at least 1, got {args.episodes} and {args.repeat}")

    kwargs = pegrl.ENV_IDS[args.env_id]
    made = gymnasium.make(args.env_id, overlay=args.overlay)
    wall, recorded = random_policy(made, args.episodes, args.seed)
    steps = sum(len(a) for a in recorded)

    unwrapped = pegrl.PegInHoleEnv(overlay=args.overlay, **kwargs)
    native_actions = [[np.asarray(a).tolist() if isinstance(a, np.ndarray) else int(a) for a in ep] for ep in recorded]
    rows = []  # the Rust loop's rows, for the outcomes

    def rust_loop():
        rows[:], t = pegrl.native_rollout(
            kwargs["experiment"],
            args.overlay,
            args.seed,
            len(recorded),
            native_actions,
            normalized_actions=kwargs.get("normalized_actions", False),
            per_episode=True,
        )
        return np.asarray(t), [row["reward"] for row in rows]

    loops = {
        "made": lambda: python_loop(made, recorded, args.seed),
        "unwrapped": lambda: python_loop(unwrapped, recorded, args.seed),
        "rust": rust_loop,
    }
    names, best = list(loops), {}
    for r in range(args.repeat):
        # The order rotates: a slow phase of the shared machine that comes back every few
        # seconds must not fall on the same way of stepping in every round.
        rewards = {}
        for name in names[r % 3 :] + names[: r % 3]:
            t, rewards[name] = loops[name]()
            best[name] = t if name not in best else np.minimum(best[name], t)
        # The same episodes, bit for bit, or the comparison means nothing.
        assert [x.hex() for x in rewards["made"]] == [x.hex() for x in rewards["unwrapped"]] == [x.hex() for x in rewards["rust"]], "episodes differ"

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
    both = float(np.median(mk - rust))
    for name, t in (
        ("binding overhead (PegInHoleEnv less Rust)", binding),
        ("Gymnasium's wrappers (make less PegInHoleEnv)", wrappers),
        ("binding and wrappers together (make less Rust)", both),
    ):
        print(f"{name}: {t * 1e6:.1f} µs a step (median of the paired differences) = "
              f"{100 * t / mean_rust:.2f} % of the mean Rust step, {100 * t / median_rust:.2f} % of the median one")
    print("(target for the binding: at most 10 % of a step)")
    if min(binding, wrappers, both) < 0:
        # Each of these does strictly more work than the one it is compared with.
        print("a difference came out negative: on this run the machine's noise exceeds it")
    if args.figure:
        figure(args.figure, rust, unw, mk, binding,
               f"{args.env_id} ({overlay}), random policy, {args.episodes} episodes, {steps} steps, "
               f"fastest of {args.repeat} rounds; pegrl {pegrl.__version__}")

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
