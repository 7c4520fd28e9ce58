"""Train Stable-Baselines3's DDPG, TD3 or SAC on pegrl's continuous task and write a run
folder that `pegrl compare` reads.

    pip install ./python stable-baselines3
    python python/examples/sb3_train.py --algo sac --seed 1 --out runs/sb3-sac
    pegrl compare runs/sb3-sac

The run goes to ``OUT/ddpg/seed-N/`` (the folder layout of ``pegrl run ddpg``; the task is
the ddpg experiment's), with ``method.toml`` naming the row, e.g. "SAC (Stable-Baselines3)".
Keep each algorithm in its own OUT: a Table 3 row is one folder of seeds.

Hyper-parameters follow Table 2 (the config's ``[ddpg]`` section) where SB3 has the same
knob: learning rate, replay size, batch size, discount, target update rate, hidden layers,
learning starts, one gradient step per env step, Gaussian exploration noise σ0 (DDPG/TD3;
SB3 keeps σ constant: no decay). The action is rescaled to [-1, 1] for SB3 (``UnitActions``),
so σ is in units of half the stiffness range (and clipped back into it). Training stops after ``--episodes`` episodes
(default 50, the episodes of ``pegrl run ddpg``).
"""

import argparse
import sys
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

import gymnasium
import numpy as np

import pegrl

try:
    from stable_baselines3 import DDPG, SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise
except ImportError:  # pragma: no cover - SB3 is not a dependency of pegrl
    sys.exit("sb3_train.py needs Stable-Baselines3: pip install stable-baselines3")

ALGOS = {"ddpg": (DDPG, "DDPG"), "td3": (TD3, "TD3"), "sac": (SAC, "SAC")}


class UnitActions(gymnasium.ActionWrapper):
    """[-1, 1]³ for SB3, mapped affinely onto the stiffness box and clipped into it: the
    map can land an ulp outside, which the environment rejects (it never clips itself)."""

    def __init__(self, env):
        super().__init__(env)
        self._low, self._high = env.action_space.low, env.action_space.high
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=env.action_space.shape, dtype=np.float32)

    def action(self, action):
        a = self._low + (np.asarray(action, dtype=np.float32) + 1.0) * 0.5 * (self._high - self._low)
        return np.clip(a, self._low, self._high).astype(np.float32)


class StopAfterEpisodes(BaseCallback):
    def __init__(self, recorder, episodes):
        super().__init__()
        self.recorder, self.episodes = recorder, episodes

    def _on_step(self) -> bool:
        return self.recorder.episodes < self.episodes


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(ALGOS), required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--out", required=True, help="folder for `pegrl compare` (the run goes to OUT/ddpg/seed-N)")
    p.add_argument("--episodes", type=int, default=50, help="episodes to train (default: 50, pegrl's ddpg experiment)")
    p.add_argument("--config", default=None, help="a TOML overlay, as `pegrl run --config`")
    p.add_argument("--force", action="store_true", help="replace a run already in OUT/ddpg/seed-N, as `pegrl run --force`")
    args = p.parse_args()

    cls, name = ALGOS[args.algo]
    env = pegrl.PegInHoleEnv("ddpg", args.config)
    config = tomllib.loads(env.config_toml(1))
    t2 = config["ddpg"]
    # The recorder's config is per episode (run.episodes = 1), so the budget is the flag's.
    episodes = args.episodes
    recorder = pegrl.RunRecorder(env, args.out, label=f"{name} (Stable-Baselines3)", replace=args.force)
    train_env = UnitActions(recorder)

    kwargs = dict(
        learning_rate=t2["actor_lr"],
        buffer_size=t2["memory_size"],
        batch_size=t2["batch_size"],
        gamma=t2["gamma"],
        tau=t2["target_update_rate"],
        learning_starts=t2["learning_starts"],
        train_freq=1,
        gradient_steps=t2["updates_per_step"],
        seed=args.seed,
        verbose=0,
    )
    if args.algo == "sac":
        kwargs["policy_kwargs"] = dict(net_arch=list(t2["actor_hidden"]))
    else:
        kwargs["policy_kwargs"] = dict(net_arch=dict(pi=list(t2["actor_hidden"]), qf=list(t2["critic_hidden"])))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(3), np.full(3, t2["noise_sigma0"]))
    model = cls("MlpPolicy", train_env, **kwargs)
    max_steps = config["task"]["max_steps"]
    model.learn(total_timesteps=episodes * max_steps, callback=StopAfterEpisodes(recorder, episodes))
    folder = recorder.folder
    recorder.close()
    print(f"{name} (Stable-Baselines3), seed {args.seed}: {episodes} episodes in {folder}")


if __name__ == "__main__":
    main()
