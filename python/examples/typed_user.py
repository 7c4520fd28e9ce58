"""A typed user script: one episode of ``pegrl/PegInHole-v1`` with a hand-written policy,
its frames, and the run's numbers. CI runs ``mypy --strict`` on it against the installed
package (``py.typed``, ``_core.pyi``), and runs it.

    python python/examples/typed_user.py
"""

from __future__ import annotations

from typing import Any, Dict, List

import gymnasium
import numpy as np
import numpy.typing as npt

import pegrl


def policy(obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """Stiff along z until the depth h passes the middle of the hole, then softer everywhere.
    ``obs[7]`` is the scaled depth 2 h / 35 mm − 1, so 0 is 17.5 mm."""
    if float(obs[7]) < 0.0:
        return np.array([0.0, 1.0, 0.0], dtype=np.float32)
    return np.array([-0.5, 0.0, -0.5], dtype=np.float32)


def run_episode(env: gymnasium.Env[npt.NDArray[np.float32], npt.NDArray[Any]], seed: int) -> Dict[str, Any]:
    obs, info = env.reset(seed=seed)
    frames: List[npt.NDArray[np.uint8]] = []
    total = 0.0
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        steps += 1
        frame = env.render()
        if isinstance(frame, np.ndarray):
            frames.append(frame)
        if terminated or truncated:
            break
    return {"outcome": info["outcome"], "reward": total, "steps": steps, "frames": len(frames)}


def main() -> None:
    env = pegrl.PegInHoleEnv("ddpg", {"task.max_steps": 30}, render_mode="rgb_array", normalized_actions=True, render_size=(240, 240))
    result = run_episode(env, seed=1)
    assert isinstance(env.action_space, gymnasium.spaces.Box)
    stiffness_range: List[float] = [float(x) for x in env.action_space.high]
    print(f"pegrl {pegrl.__version__}: {result} (action box high {stiffness_range}, run seed {env.run_seed})")
    env.close()


if __name__ == "__main__":
    main()
