"""SB3's DDPG on the tasks of `cargo run --release --example bench_ddpg_optimum` (issue 27).

The same environments as `tests/support/mod.rs` (`Regulator` as `lqr`, `PointMass`), the
same evaluation starts and scores as `tests/support/optimum.rs`, the same CSV
(`label,task,seed,episode,policy,return,optimal,gap`, policy `last`: SB3 deploys its last
actor). Hyperparameters: the paper's Table 2
(learning rate 0.005, tau 1, batch 50, buffer 300, gamma 0.95), everything else SB3's
`DDPG` defaults (net_arch [400, 300], learning_starts 100, no action noise, train_freq 1,
gradient_steps 1) unless an option says otherwise.

Needs stable-baselines3 and torch (not in CI):

    python3 -m venv /tmp/sb3 && /tmp/sb3/bin/pip install stable-baselines3
    OMP_NUM_THREADS=1 /tmp/sb3/bin/python examples/sb3_ddpg_optimum.py --task lqr \
        --seeds 0-9 --out /tmp/gap-sb3.csv
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import DDPG  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.noise import NormalActionNoise  # noqa: E402

GAMMA = 0.95
REGULATOR_HORIZON, REGULATOR_R = 10, 0.5
PM_HORIZON, PM_START_RANGE = 10, 5.0


class PointMass(gym.Env):
    """tests/support/mod.rs `PointMass`."""

    def __init__(self, start=None):
        bound = (PM_START_RANGE + PM_HORIZON) / PM_START_RANGE
        self.observation_space = gym.spaces.Box(-bound, bound, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.start = start

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-PM_START_RANGE, PM_START_RANGE) if self.start is None else self.start
        self.t = 0
        return np.array([self.x / PM_START_RANGE]), {}

    def step(self, action):
        self.x += float(action[0])
        self.t += 1
        return np.array([self.x / PM_START_RANGE]), -abs(self.x), False, self.t >= PM_HORIZON, {}


class Regulator(gym.Env):
    """tests/support/mod.rs `Regulator`."""

    def __init__(self, start=None):
        bound = 1.0 + REGULATOR_HORIZON
        self.observation_space = gym.spaces.Box(-bound, bound, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.start = start

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.0, 1.0) if self.start is None else self.start
        self.t = 0
        return np.array([self.x]), {}

    def step(self, action):
        u = float(action[0])
        reward = -(self.x * self.x + REGULATOR_R * u * u)
        self.x += u
        self.t += 1
        return np.array([self.x]), reward, False, self.t >= REGULATOR_HORIZON, {}


def riccati():
    """P of tests/support/mod.rs `Regulator::riccati`."""
    p = 1.0
    while True:
        k = GAMMA * p / (REGULATOR_R + GAMMA * p)
        nxt = 1.0 + REGULATOR_R * k * k + GAMMA * (1.0 - k) ** 2 * p
        if abs(nxt - p) <= 1e-15 * p:
            return nxt
        p = nxt


def rollout(env, policy):
    """The rewards of one episode and its last observation."""
    obs, _ = env.reset()
    rewards = []
    while True:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        rewards.append(reward)
        if terminated or truncated:
            return rewards, obs


def cases(task):
    """(environment, optimal score) per evaluation start, and the score of a reward list."""
    if task == "lqr":
        p = riccati()

        def score(episode):
            rewards, last = episode
            discounted = sum(r * GAMMA**t for t, r in enumerate(rewards))
            return discounted - GAMMA ** len(rewards) * p * float(last[0]) ** 2

        starts = [-1.0, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1.0]
        return [(Regulator(x0), -p * x0 * x0) for x0 in starts], score

    def score(episode):
        return sum(episode[0])

    starts = [-4.5, -3.5, -2.5, -1.5, 1.5, 2.5, 3.5, 4.5]
    optimal = lambda x0: -sum(max(abs(x0) - t, 0.0) for t in range(1, PM_HORIZON + 1))  # noqa: E731
    return [(PointMass(x0), optimal(x0)) for x0 in starts], score


class Evaluations(BaseCallback):
    """Scores the actor once the updates of `episode` full episodes are done: at the start of
    the rollout after them (SB3 trains between rollouts), or at the end of training."""

    def __init__(self, task, label, seed, at_steps, out):
        super().__init__()
        self.task, self.label, self.seed, self.at_steps, self.out = task, label, seed, at_steps, out
        self.cases, self.score = cases(task)
        self.done = set()

    def evaluate(self):
        step = self.num_timesteps
        if step not in self.at_steps or step in self.done:
            return
        self.done.add(step)
        policy = lambda o: self.model.predict(o, deterministic=True)[0]  # noqa: E731
        ret = float(np.mean([self.score(rollout(env, policy)) for env, _ in self.cases]))
        optimal = float(np.mean([best for _, best in self.cases]))
        gap = (optimal - ret) / abs(optimal)
        episode = self.at_steps[step]
        self.out.write(f"{self.label},{self.task},{self.seed},{episode},last,{ret!r},{optimal!r},{gap!r}\n")
        self.out.flush()
        print(f"{self.label} {self.task} seed {self.seed} episode {episode}: {100 * gap:.1f} %", flush=True)

    def _on_rollout_start(self):
        self.evaluate()

    def _on_training_end(self):
        self.evaluate()

    def _on_step(self):
        return True


def numbers(spec):
    """A comma list of numbers and ranges `a-b` (inclusive): `0-9`, `25,50,100`, `0-4,10`."""
    out = []
    for part in spec.split(","):
        first, _, last = part.partition("-")
        out.extend(range(int(first), int(last or first) + 1))
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--task", choices=["lqr", "point-mass"], required=True)
    p.add_argument("--seeds", default="0-9")
    p.add_argument("--eval-at", default="25,50,100,200", help="episodes")
    p.add_argument("--net", default="400,300", help="hidden widths of both networks")
    p.add_argument("--learning-starts", type=int, default=100)
    p.add_argument("--noise", type=float, default=0.0, help="std of normal action noise on [-1, 1]; 0: none")
    p.add_argument("--label", default="sb3")
    p.add_argument("--out", required=True)
    a = p.parse_args()
    torch.set_num_threads(1)
    horizon = REGULATOR_HORIZON if a.task == "lqr" else PM_HORIZON
    episodes = numbers(a.eval_at)
    at_steps = {e * horizon: e for e in episodes}
    new = not os.path.exists(a.out)
    with open(a.out, "a") as out:
        if new:
            out.write("label,task,seed,episode,policy,return,optimal,gap\n")
        for seed in numbers(a.seeds):
            env = Regulator() if a.task == "lqr" else PointMass()
            noise = NormalActionNoise(np.zeros(1), a.noise * np.ones(1)) if a.noise > 0 else None
            model = DDPG(
                "MlpPolicy", env, learning_rate=0.005, tau=1.0, batch_size=50, buffer_size=300,
                gamma=GAMMA, learning_starts=a.learning_starts, action_noise=noise, seed=seed,
                policy_kwargs=dict(net_arch=[int(w) for w in a.net.split(",")]), device="cpu",
                verbose=0,
            )
            model.learn(total_timesteps=max(at_steps), callback=Evaluations(a.task, a.label, seed, at_steps, out))


if __name__ == "__main__":
    main()
