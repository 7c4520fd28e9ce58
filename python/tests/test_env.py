"""The Gymnasium environment over the Rust core: Gymnasium's checker, bit-identical physics
against a pure Rust loop and the CLI, seeding, isolation, vector envs, and errors."""

import csv
import pickle
import subprocess
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pegrl

SHORT = {"task": {"max_steps": 12}}
CONTINUOUS_ACTIONS = [[0.5, 1.0, 2.0], [3.9, 0.2, 1.5], [1.0, 1.0, 1.0], [0.1, 4.0, 0.7]]
DISCRETE_ACTIONS = [0, 3, 1, 4, 2, 2]


def rollout(env, seed, episodes, actions):
    """Episode 0 from reset(seed=seed), then plain reset(); step i takes actions[i % n]."""
    rows = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed) if k == 0 else env.reset()
        i = 0
        while True:
            obs, reward, terminated, truncated, info = env.step(actions[i % len(actions)])
            i += 1
            rows.append((k, info["step"], obs, reward, terminated, truncated, info))
            if terminated or truncated:
                break
    return rows


@pytest.mark.parametrize("env_id", ["pegrl/PegInHole-v0", "pegrl/PegInHoleDiscrete-v0"])
def test_gymnasium_env_checker_passes(env_id):
    env = gymnasium.make(env_id, overlay=SHORT).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    ours = [str(w.message) for w in caught if "pegrl" in str(w.filename) or "precision" in str(w.message)]
    assert not ours, ours


def test_spaces_match_the_rust_declaration():
    env = pegrl.PegInHoleEnv("ddpg")
    assert env.observation_space.dtype == np.float32 and env.observation_space.shape == (8,)
    assert np.isinf(env.observation_space.low[[0, 1, 2, 3, 4, 7]]).all()
    tilt = np.pi / np.deg2rad(10.0)
    assert env.observation_space.high[5] == np.float32(tilt)
    assert env.action_space.dtype == np.float32 and env.action_space.shape == (3,)
    # [0.1, 4.0] rounded inward to float32: every float32 action is inside the Rust box.
    assert float(env.action_space.low[0]) >= 0.1 and float(env.action_space.high[0]) <= 4.0
    d = pegrl.PegInHoleEnv("sarsa")
    assert d.observation_space == gymnasium.spaces.Discrete(7)
    assert d.action_space == gymnasium.spaces.Discrete(5)


@pytest.mark.parametrize(
    "experiment,actions", [("ddpg", CONTINUOUS_ACTIONS), ("sarsa", DISCRETE_ACTIONS), ("position", [0, 1, 2])]
)
def test_same_physics_as_the_native_rust_loop(experiment, actions):
    seed, episodes = 11, 3
    py = rollout(pegrl.PegInHoleEnv(experiment, SHORT), seed, episodes, actions)
    native, _ = pegrl.native_rollout(experiment, SHORT, seed, episodes, actions)
    assert len(py) == len(native)
    for (k, step, obs, reward, terminated, truncated, info), n in zip(py, native):
        assert (k, step) == (n["episode"], n["step"])
        assert reward.hex() == n["reward"].hex()
        assert info["depth_mm"].hex() == n["depth_mm"].hex()
        assert info["max_force_n"].hex() == n["max_force_n"].hex()
        assert info["outcome"] == n["outcome"]
        assert info["duration_s"].hex() == n["duration_s"].hex() and info["duration_s"] > 0.0
        assert info["settled"] is n["settled"]
        assert (terminated, truncated) == (n["terminated"], n["truncated"])
        if experiment == "ddpg":
            assert np.array_equal(obs, np.asarray(n["observation"], dtype=np.float32))
        else:
            assert obs == n["observation"]


def test_native_rollout_per_episode_steps_a_random_policys_episodes():
    """The benchmark's pure Rust loop (python/benchmarks/bench_step.py) steps the episodes a
    Python loop recorded, one action list an episode."""
    env = gymnasium.make("pegrl/PegInHole-v1", overlay=SHORT)
    env.action_space.seed(4)
    recorded, rewards = [], []
    for k in range(3):
        env.reset(seed=9) if k == 0 else env.reset()
        actions, done = [], False
        while not done:
            actions.append(env.action_space.sample())
            _, r, te, tr, _ = env.step(actions[-1])
            rewards.append(r)
            done = te or tr
        recorded.append(actions)
    rows, seconds = pegrl.native_rollout("ddpg", SHORT, 9, 3, recorded, normalized_actions=True, per_episode=True)
    assert [r["reward"].hex() for r in rows] == [r.hex() for r in rewards] and len(seconds) == len(rows)
    assert [r["episode"] for r in rows] == [k for k, a in enumerate(recorded) for _ in a]
    with pytest.raises(ValueError, match=r"actions\[1\]: its 0 actions end before the episode does"):
        pegrl.native_rollout("ddpg", SHORT, 9, 3, [recorded[0], [], recorded[2]], normalized_actions=True, per_episode=True)
    with pytest.raises(ValueError, match="3 lists for 2 episodes"):
        pegrl.native_rollout("ddpg", SHORT, 9, 2, recorded, normalized_actions=True, per_episode=True)


def test_same_episodes_as_the_cli(pegrl_cli, tmp_path):
    """The constant experiment of `pegrl run` and the same fixed action from Python."""
    out = tmp_path / "cli"
    subprocess.run(
        [pegrl_cli, "run", "constant", "--seed", "5", "--episodes", "3", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    with open(out / "episodes.csv") as f:
        cli = list(csv.DictReader(f))
    env = pegrl.PegInHoleEnv("constant")
    k = [float(x) for x in tomllib.loads((out / "config.toml").read_text())["constant"]["stiffness"]]
    rows = rollout(env, 5, 3, [k])
    for row in cli:
        ep = [r for r in rows if r[0] == int(row["episode"]) - 1]
        assert len(ep) == int(row["steps"])
        total = 0.0
        for r in ep:
            total += r[3]
        assert total == float(row["reward"])
        assert ep[-1][6]["depth_mm"] == float(row["depth_mm"])
        assert max(r[6]["max_force_n"] for r in ep) == float(row["max_force_n"])
        assert (ep[-1][6]["outcome"] or "step_limit") == row["outcome"]
    with open(out / "steps.csv") as f:
        steps = list(csv.DictReader(f))
    assert [float(s["duration_s"]) for s in steps] == [r[6]["duration_s"] for r in rows]
    assert [s["settled"] == "true" for s in steps] == [r[6]["settled"] for r in rows]


def test_reset_seed_is_deterministic():
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    a = rollout(env, 42, 2, CONTINUOUS_ACTIONS)
    b = rollout(env, 42, 2, CONTINUOUS_ACTIONS)
    assert [r[3] for r in a] == [r[3] for r in b]
    assert all(np.array_equal(x[2], y[2]) for x, y in zip(a, b))
    o1, i1 = env.reset(seed=7)
    o2, i2 = env.reset(seed=7)
    assert np.array_equal(o1, o2) and i1 == i2
    o3, _ = env.reset(seed=8)
    assert not np.array_equal(o1, o3)


def test_reset_without_seed_draws_one_from_np_random():
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    _, info = env.reset()
    assert info["episode"] == 0 and 0 <= info["run_seed"] < 2**63
    _, info2 = env.reset()
    assert info2["episode"] == 1 and info2["run_seed"] == info["run_seed"]


def test_two_envs_do_not_share_state():
    alone = rollout(pegrl.PegInHoleEnv("ddpg", SHORT), 3, 2, CONTINUOUS_ACTIONS)
    a, b = pegrl.PegInHoleEnv("ddpg", SHORT), pegrl.PegInHoleEnv("ddpg", SHORT)
    a.reset(seed=3)
    b.reset(seed=99)
    rewards = []
    i = 0
    while True:
        # b may end its episode first: it starts another, which must not touch a either.
        _, _, b_te, b_tr, _ = b.step(CONTINUOUS_ACTIONS[(i + 1) % 4])
        if b_te or b_tr:
            b.reset()
        _, r, te, tr, _ = a.step(CONTINUOUS_ACTIONS[i % 4])
        rewards.append(r)
        i += 1
        if te or tr:
            break
    first = [r[3] for r in alone if r[0] == 0]
    assert rewards == first


def test_pickle_rebuilds_from_arguments():
    env = pegrl.PegInHoleEnv("sarsa", {"task.max_steps": 9})
    clone = pickle.loads(pickle.dumps(env))
    assert clone.experiment == "sarsa" and clone.action_space == env.action_space
    assert rollout(clone, 1, 1, DISCRETE_ACTIONS)[-1][1] <= 9


@pytest.mark.parametrize("vector", [gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv])
def test_vector_env_of_two(vector):
    envs = vector([lambda: pegrl.PegInHoleEnv("ddpg", SHORT) for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 8) and obs.dtype == np.float32
        for _ in range(15):
            obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
            assert rewards.shape == (2,)
        assert "depth_mm" in infos
    finally:
        envs.close()
    one = rollout(pegrl.PegInHoleEnv("ddpg", SHORT), 2, 1, [[1.0, 1.0, 1.0]])
    envs = vector([lambda: pegrl.PegInHoleEnv("ddpg", SHORT) for _ in range(2)])
    try:
        envs.reset(seed=[1, 2])
        _, rewards, _, _, _ = envs.step(np.ones((2, 3), dtype=np.float32))
        assert rewards[1] == one[0][3]
    finally:
        envs.close()


# A stiff action that the default task lets run past 4 steps: only a step limit from an
# overlay then ends its episode at 3 or 4 (a soft one can end any episode in one step, onto
# the floor, overlay or not).
STIFF = [[4.0, 4.0, 4.0]]


def test_the_stiff_action_outlasts_the_overlays_step_limits():
    """What the two overlay tests below need: without the overlay, more than 4 steps."""
    assert len(rollout(pegrl.PegInHoleEnv("ddpg"), 0, 1, STIFF)) > 4


def test_gymnasium_make_takes_overrides():
    env = gymnasium.make("pegrl/PegInHole-v0", overlay={"task": {"max_steps": 3}}).unwrapped
    rows = rollout(env, 0, 1, STIFF)
    assert [r[1] for r in rows] == [1, 2, 3]
    *_, terminated, truncated, info = rows[-1]
    assert truncated and not terminated and info["outcome"] == "step_limit"
    assert set(info) >= {"depth_mm", "max_force_n", "outcome", "stiffness"}


def test_overlay_from_a_toml_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text("[task]\nmax_steps = 4\n")
    env = pegrl.PegInHoleEnv("ddpg", path)
    rows = rollout(env, 0, 1, STIFF)
    assert [r[1] for r in rows] == [1, 2, 3, 4] and rows[-1][6]["outcome"] == "step_limit"
    bad = tmp_path / "bad.toml"
    bad.write_text("[task]\nmax_stepz = 4\n")
    with pytest.raises(ValueError, match="max_stepz"):
        pegrl.PegInHoleEnv("ddpg", bad)


# ---- bad input: a Python exception naming the field, never a crash --------------------


def test_unknown_experiment():
    with pytest.raises(ValueError, match="experiment.*unknown experiment `sac`"):
        pegrl.PegInHoleEnv("sac")
    with pytest.raises(TypeError, match="experiment"):
        pegrl.PegInHoleEnv(3)


@pytest.mark.parametrize(
    "overlay,error,field",
    [
        ({"task": {"max_stepz": 5}}, ValueError, "max_stepz"),
        ({"taks": {"max_steps": 5}}, ValueError, "taks"),
        ({"task": {"max_steps": 0}}, ValueError, "task.max_steps"),
        ({"task.max_steps": -3}, ValueError, "max_steps"),
        ({"continuous": {"stiffness_range": [4.0, 1.0]}}, ValueError, "continuous.stiffness_range"),
        ({"task": {"success_depth_mm": "deep"}}, ValueError, "success_depth_mm"),
        ({"task": {"max_steps": object()}}, TypeError, "task.max_steps"),
        ({"run": {"experiment": "sarsa"}}, ValueError, "run.experiment"),
        (42, TypeError, "overlay"),
        ("/no/such/overlay.toml", ValueError, "overlay.toml"),
    ],
)
def test_bad_overlay_names_the_field(overlay, error, field):
    with pytest.raises(error, match=field.replace(".", r"\.").replace("[", r"\[")):
        pegrl.PegInHoleEnv("ddpg", overlay)


@pytest.mark.parametrize(
    "action,error",
    [
        ([1.0, 1.0], ValueError),
        (np.ones((1, 3)), ValueError),
        ([1.0, float("nan"), 1.0], ValueError),
        ([1.0, float("inf"), 1.0], ValueError),
        ([1.0, 1.0, 4.5], ValueError),
        ([0.0, 1.0, 1.0], ValueError),
        ("abc", TypeError),
        (1.0, TypeError),
        ([1.0, "x", 1.0], TypeError),
    ],
)
def test_bad_continuous_action(action, error):
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    env.reset(seed=0)
    with pytest.raises(error, match="action"):
        env.step(action)
    env.step([1.0, 1.0, 1.0])  # still usable


@pytest.mark.parametrize(
    "action,error", [(5, ValueError), (-1, ValueError), (1.5, TypeError), ("0", TypeError), (np.array([1, 2]), ValueError), (True, TypeError)]
)
def test_bad_discrete_action(action, error):
    env = pegrl.PegInHoleEnv("sarsa", SHORT)
    env.reset(seed=0)
    with pytest.raises(error, match="action"):
        env.step(action)
    env.step(np.int64(1))


def test_step_before_reset():
    env = pegrl.PegInHoleEnv("ddpg")
    with pytest.raises(ValueError, match="reset"):
        env.step([1.0, 1.0, 1.0])
    with pytest.raises(pegrl.ResetNeeded):
        env.step([1.0, 1.0, 1.0])


def test_bad_seed():
    env = pegrl.PegInHoleEnv("ddpg")
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
