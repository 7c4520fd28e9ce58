"""What a fresh install promises (issue 31): the registered and the made spec's episode
length, pickling that continues the exact episode sequence, RescaleAction over v0's bounds,
and one version for the crate, the CLI, the wheel and the manifests."""

import copy
import importlib.metadata
import itertools
import pickle
import subprocess
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers import RescaleAction, TimeLimit

import pegrl

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

ROOT = Path(__file__).resolve().parents[2]
IDS = ["pegrl/PegInHole-v1", "pegrl/PegInHole-v0", "pegrl/PegInHoleDiscrete-v0"]
SHORT = {"task": {"max_steps": 8}}
LO, HI = 0.1, 4.0  # continuous.stiffness_range of the defaults
ULP_HI = float(np.spacing(np.float32(HI)))  # one float32 ulp at v0's larger bound, 2**-21


def resolved_max_steps(env):
    return tomllib.loads(env.unwrapped.config_toml(1))["task"]["max_steps"]


def time_limits(env):
    """The max_episode_steps of every TimeLimit in the wrapper stack, outermost first."""
    out = []
    while isinstance(env, gymnasium.Wrapper):
        if isinstance(env, TimeLimit):
            out.append(env.spec.max_episode_steps)
        env = env.env
    return out


# ---- 1. the spec's max_episode_steps ---------------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_the_registered_spec_has_the_defaults_max_steps(env_id):
    default = resolved_max_steps(gymnasium.make(env_id))
    assert gymnasium.spec(env_id).max_episode_steps == default
    env = gymnasium.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.spec.max_episode_steps == default
    assert time_limits(env) == [default]


def _overlay_file(tmp_path, steps):
    path = tmp_path / "steps.toml"
    path.write_text(f"[task]\nmax_steps = {steps}\n")
    return path


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "overlay,steps",
    [
        ({"task": {"max_steps": 7}}, 7),  # below the default
        ({"task.max_steps": 250}, 250),  # above it: the registered TimeLimit alone would cut at the default
        ("file", 31),  # a TOML overlay file
    ],
)
def test_the_made_spec_and_time_limit_follow_an_overlay(env_id, overlay, steps, tmp_path):
    overlay = _overlay_file(tmp_path, steps) if overlay == "file" else overlay
    env = gymnasium.make(env_id, overlay=overlay)
    assert env.unwrapped.max_steps == resolved_max_steps(env) == steps
    assert env.spec.max_episode_steps == env.unwrapped.spec.max_episode_steps == steps
    assert time_limits(env) == [steps]
    # Made again from its spec (gymnasium.make(env.spec)), and through a vector env.
    again = gymnasium.make(env.spec)
    assert again.spec.max_episode_steps == steps and time_limits(again) == [steps]
    vec = gymnasium.make_vec(env_id, num_envs=1, vectorization_mode="sync", overlay=overlay)
    try:
        assert time_limits(vec.envs[0]) == [steps]
    finally:
        vec.close()


def test_a_max_episode_steps_given_to_make_is_kept():
    env = gymnasium.make("pegrl/PegInHole-v1", overlay={"task": {"max_steps": 250}}, max_episode_steps=5)
    assert time_limits(env) == [5] and env.spec.max_episode_steps == 5
    env = gymnasium.make("pegrl/PegInHole-v1", overlay={"task": {"max_steps": 7}}, max_episode_steps=-1)
    assert time_limits(env) == [] and env.spec.max_episode_steps == 7


# ---- 1. pickling continues the exact episode sequence -------------------------------------------


def _actions(env_id, n=40):
    rng = np.random.default_rng(31)
    if env_id == "pegrl/PegInHoleDiscrete-v0":
        return [int(a) for a in rng.integers(0, 5, n)]
    if env_id == "pegrl/PegInHole-v0":
        return list(rng.uniform(LO, HI, (n, 3)).astype(np.float32))
    return list(rng.uniform(-1, 1, (n, 3)).astype(np.float32))


def _episodes(env, actions, episodes, *, finish_current=False):
    """Observations (bytes), rewards (hex) and flags of `episodes` episodes started by plain
    reset() (after the current one, stepped to its end, with `finish_current`)."""
    out, t = [], 0

    def run():
        nonlocal t
        while True:
            obs, r, te, tr, info = env.step(actions[t % len(actions)])
            t += 1
            out.append((np.asarray(obs).tobytes(), r.hex(), te, tr, info["depth_mm"].hex()))
            if te or tr:
                return

    if finish_current:
        run()
    for _ in range(episodes):
        obs, info = env.reset()
        out.append((np.asarray(obs).tobytes(), info["episode"], info["pose_seed"]))
        run()
    return out


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("made", [True, False], ids=["gymnasium.make", "unwrapped"])
@pytest.mark.parametrize("copier", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy], ids=["pickle", "deepcopy"])
def test_a_copy_continues_the_episode_sequence(env_id, made, copier):
    env = gymnasium.make(env_id, overlay=SHORT)
    env = env if made else env.unwrapped
    actions = _actions(env_id)
    env.reset(seed=11)
    env.reset()  # the case: between episodes
    clone = copier(env)
    a, b = _episodes(env, actions, 2), _episodes(clone, actions, 2)
    assert len(a) > 4 and a == b


@pytest.mark.parametrize("env_id", ["pegrl/PegInHole-v1", "pegrl/PegInHole-v0"])
def test_a_pickle_in_mid_episode_continues_it(env_id):
    env = gymnasium.make(env_id, overlay=SHORT)
    actions = _actions(env_id)
    env.reset(seed=11)
    t = 0
    while True:  # to the first step that does not end its episode
        _, _, te, tr, _ = env.step(actions[t])
        t += 1
        if not (te or tr):
            break
        env.reset()
    clone = pickle.loads(pickle.dumps(env))
    rest = actions[t:]
    a, b = _episodes(env, rest, 1, finish_current=True), _episodes(clone, rest, 1, finish_current=True)
    assert len(a) > 2 and a == b


def test_a_spawned_async_vector_env_continues_the_pickled_envs():
    """AsyncVectorEnv under spawn pickles its workers' env factories, and with them the envs
    they close over."""
    envs = [gymnasium.make("pegrl/PegInHole-v1", overlay=SHORT) for _ in range(2)]
    for i, e in enumerate(envs):
        e.reset(seed=11 + i)
        e.reset()
    vec = gymnasium.vector.AsyncVectorEnv([lambda e=e: e for e in envs], context="spawn")
    try:
        obs, _ = vec.reset()
        assert np.array_equal(obs, np.stack([e.reset()[0] for e in envs]))
        for a in _actions("pegrl/PegInHole-v1", 3):
            obs, rewards, *_ = vec.step(np.stack([a, a]))
            mine = [e.step(a) for e in envs]
            assert np.array_equal(obs, np.stack([m[0] for m in mine]))
            assert list(rewards) == [m[1] for m in mine]
    finally:
        vec.close()


def test_a_pickle_of_another_configuration_is_refused(tmp_path):
    path = _overlay_file(tmp_path, 8)
    env = pegrl.PegInHoleEnv("ddpg", path)
    env.reset(seed=1)
    state = pickle.dumps(env)
    path.write_text("[task]\nmax_steps = 9\n")
    with pytest.raises(ValueError, match="pickled state: its configuration differs"):
        pickle.loads(state)


def test_a_pickled_state_that_does_not_add_up_is_refused():
    core = pegrl._core.Core("ddpg", SHORT, True)
    core.reset(1)
    core.step([0.0, 0.0, 0.0])
    state = core.run_state()
    other = pegrl._core.Core("ddpg", SHORT, True)
    for bad, match in [
        (("0.0.1",) + state[1:], "written by pegrl 0.0.1"),
        (state[:6] + (state[6][:-1],), "action bytes do not hold the 1 steps"),
        (state[:5] + ([1, 1],) + state[6:], "the steps of 2 episodes for episode index 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            other.resume(bad)
    other.resume(state)
    assert other.step([0.0, 0.0, 0.0])[1][0] == core.step([0.0, 0.0, 0.0])[1][0]


# ---- 1. RescaleAction on v0 ------------------------------------------------------------------------


def v0(overlay=SHORT):
    return gymnasium.make("pegrl/PegInHole-v0", overlay=overlay)


def applied(env, action):
    env.reset(seed=3)
    return env.step(action)[4]["stiffness"]


@pytest.mark.parametrize("bounds", [(-1.0, 1.0), (np.float32(-1.0), np.float32(1.0))], ids=["float", "float32"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_rescale_action_on_v0_takes_plus_minus_one(bounds, dtype):
    env = RescaleAction(v0(), *bounds)
    env.reset(seed=3)
    for corner in itertools.product([False, True], repeat=3):
        at_high = np.array(corner)
        env.reset()
        k = env.step(np.where(at_high, 1.0, -1.0).astype(dtype))[4]["stiffness"]
        assert np.all((k >= LO) & (k <= HI)), k
        assert np.all(np.abs(k - np.where(at_high, HI, LO)) <= 4 * ULP_HI), k


def test_v0_clamps_four_float32_ulps_past_a_bound_and_refuses_more():
    env = v0().unwrapped
    assert list(applied(env, [LO - 4 * ULP_HI, HI + 4 * ULP_HI, 1.0])) == [LO, HI, 1.0]
    assert list(applied(env, np.array([LO - 4 * ULP_HI, HI + 4 * ULP_HI, 1.0], dtype=np.float32)))[1] == HI
    for bad in ([LO - 5 * ULP_HI, 1.0, 1.0], [1.0, 1.0, HI + 5 * ULP_HI], [0.05, 1.0, 1.0], [1.0, 4.01, 1.0]):
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"action\[\d\]: .* is outside \[0\.1, 4\] \(stiffness: up to 4 float32 ulp\(s\) of 4"):
            env.step(bad)
    with pytest.raises(ValueError, match="not finite"):
        env.step([np.nan, 1.0, 1.0])


def test_rescale_action_onto_a_narrow_interval_is_still_refused_on_v0():
    """[−5, −4.9] rounds ±1 about 12 ulps of 4.0 past v0's bounds: farther than a rounding."""
    env = RescaleAction(v0(), np.float32(-5.0), np.float32(-4.9))
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"action\[\d\]: .* is outside \[0\.1, 4\]"):
        for a in (env.action_space.low, env.action_space.high):
            env.step(a)


# ---- 2. one version -------------------------------------------------------------------------------------


def test_one_version_for_the_crate_the_cli_the_wheel_and_the_manifests(pegrl_cli, tmp_path):
    root = tomllib.loads((ROOT / "Cargo.toml").read_text())
    version = root["workspace"]["package"]["version"]
    # Read from that one place: both crates inherit it.
    assert root["package"]["version"] == {"workspace": True}
    assert tomllib.loads((ROOT / "python" / "Cargo.toml").read_text())["package"]["version"] == {"workspace": True}
    assert pegrl.__version__ == pegrl._core.__version__ == importlib.metadata.version("pegrl") == version
    cli = subprocess.run([pegrl_cli, "--version"], check=True, capture_output=True, text=True).stdout
    assert cli == f"pegrl {version}\n"
    run = tmp_path / "run"
    subprocess.run(
        [pegrl_cli, "run", "constant", "--episodes", "1", "--out", str(run)], check=True, capture_output=True
    )
    assert tomllib.loads((run / "DONE").read_text())["pegrl"] == version
    recorder = pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), tmp_path / "recorded")
    recorder.reset(seed=1)
    done = False
    while not done:
        _, _, te, tr, _ = recorder.step([1.0, 1.0, 1.0])
        done = te or tr
    folder = recorder.folder
    recorder.close()
    assert tomllib.loads((folder / "DONE").read_text())["pegrl"] == version
