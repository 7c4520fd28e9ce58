"""What a Python RL user needs beyond the v0 env (issue 21): the normalised v1 action
space and its wrappers, rendering and RecordVideo, docstrings, typing files, NumPy
overlays, seed and options errors, the changelog, the Python-version claim, the install's
refusal without cargo, and pickling a run (the spec's episode length, pickling's exact
continuation and the one version: test_install_promises.py)."""

import ast
import itertools
import os
import pickle
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import ClipAction, RescaleAction

import pegrl

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

ROOT = Path(__file__).resolve().parents[2]
PYTHON = ROOT / "python"
SHORT = {"task": {"max_steps": 8}}
LO, HI = 0.1, 4.0  # continuous.stiffness_range of the defaults
ULP = float(np.finfo(np.float32).eps)  # one float32 ulp at 1.0


def v1(overlay=SHORT, **kwargs):
    return gymnasium.make("pegrl/PegInHole-v1", overlay=overlay, **kwargs)


def applied(env, action):
    """The stiffness the env applies for `action` (info["stiffness"])."""
    env.reset(seed=3)
    return env.step(action)[4]["stiffness"]


# ---- 1. the normalised action space (v1) -----------------------------------------------------


def test_v1_is_registered_with_a_symmetric_unit_box():
    env = v1()
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert env.observation_space == gymnasium.make("pegrl/PegInHole-v0").observation_space
    assert env.unwrapped.normalized_actions
    # v0 is as it was: the stiffness itself, its float32 bounds rounded inward.
    v0 = gymnasium.make("pegrl/PegInHole-v0")
    assert float(v0.action_space.low[0]) >= LO and float(v0.action_space.high[0]) <= HI
    assert not v0.unwrapped.normalized_actions


def test_v1_maps_minus_one_zero_one_onto_the_stiffness_range():
    env = v1()
    assert list(applied(env, np.array([-1.0, 0.0, 1.0], dtype=np.float32))) == [LO, (LO + HI) / 2, HI]
    other = v1({"task": {"max_steps": 8}, "continuous": {"stiffness_range": [0.5, 2.5]}})
    assert list(applied(other, np.array([-1.0, 1.0, 0.5]))) == [0.5, 2.5, 2.0]


def test_v1_steps_the_same_physics_as_v0_with_the_mapped_stiffness():
    actions = [np.array(a, dtype=np.float32) for a in ([-0.3, 0.9, 0.1], [1.0, -1.0, 0.25], [0.0, 0.5, -0.75])]
    a, b = v1().unwrapped, gymnasium.make("pegrl/PegInHole-v0", overlay=SHORT).unwrapped
    a.reset(seed=12)
    b.reset(seed=12)
    for i in range(8):
        oa, ra, ta, tra, ia = a.step(actions[i % 3])
        ob, rb, tb, trb, ib = b.step(ia["stiffness"])
        assert ra.hex() == rb.hex() and np.array_equal(oa, ob) and (ta, tra) == (tb, trb)
        if ta or tra:
            break
    native, _ = pegrl.native_rollout("ddpg", SHORT, 12, 1, actions, normalized_actions=True)
    a.reset(seed=12)
    for row in native:
        _, r, _, _, info = a.step(actions[(row["step"] - 1) % 3])
        assert r.hex() == row["reward"].hex() and list(info["stiffness"]) == row["applied"]


def test_v1_clamps_one_float32_ulp_beyond_a_bound_and_refuses_more():
    env = v1().unwrapped
    up = np.nextafter(np.float32(1.0), np.float32(2.0))  # 1 + 2**-23
    down = np.nextafter(np.float32(-1.0), np.float32(-2.0))
    assert list(applied(env, np.array([up, down, 0.0], dtype=np.float32)))[:2] == [HI, LO]
    assert list(applied(env, [1.0 + ULP, -1.0 - ULP, 0.0]))[:2] == [HI, LO]
    for bad in ([1.0 + 2 * ULP, 0.0, 0.0], [0.0, -1.0 - 2 * ULP, 0.0], [0.0, 0.0, 1.5]):
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"action\[\d\]: .* is outside \[-1, 1\]"):
            env.step(bad)
    # Still refused, never clipped: NaN and inf.
    with pytest.raises(ValueError, match="not finite"):
        env.step([np.nan, 0.0, 0.0])


# Wrapper bounds RescaleAction maps onto ±1 exactly, or (the last two) one float32 ulp past.
RESCALE_BOUNDS = [(-1.0, 1.0), (0.0, 1.0), (-0.3, 0.7), (0.1, 4.0), (-5.0, -1.4), (-5.0, -2.8)]


@pytest.mark.parametrize("bounds", RESCALE_BOUNDS)
def test_rescale_action_over_the_bounds(bounds):
    """RescaleAction computes in float32, so its bounds can map an ulp past ±1; v1 takes them."""
    env = RescaleAction(v1(), np.float32(bounds[0]), np.float32(bounds[1]))
    low, high = env.action_space.low, env.action_space.high
    for corner in itertools.product([False, True], repeat=3):
        at_high = np.array(corner)
        env.reset(seed=1)
        k = env.step(np.where(at_high, high, low).astype(np.float32))[4]["stiffness"]
        assert np.all((k >= LO) & (k <= HI)), k
        assert np.allclose(k, np.where(at_high, HI, LO), rtol=0, atol=1e-6), k
    rng = np.random.default_rng(0)
    env.reset(seed=2)
    for _ in range(6):
        _, _, te, tr, info = env.step(rng.uniform(low, high).astype(np.float32))
        assert np.all((info["stiffness"] >= LO) & (info["stiffness"] <= HI))
        if te or tr:
            env.reset()


def _past_one(lo, hi, inner=None):
    """How far RescaleAction(…, lo, hi) maps its bounds past ±1, in float32 ulps."""
    env = RescaleAction(inner or v1(), np.float32(lo), np.float32(hi))
    mapped = np.concatenate([env.action(env.action_space.low), env.action(env.action_space.high)])
    return (np.abs(mapped.astype(np.float64)).max() - 1.0) / ULP


def test_the_bounds_above_include_one_rounded_outward():
    """The case the clamp is for does occur with plain bounds: an ulp past ±1."""
    assert [round(_past_one(lo, hi)) for lo, hi in RESCALE_BOUNDS[-2:]] == [1, 1]


def test_a_narrow_rescale_rounds_farther_and_is_refused_naming_the_action():
    """A narrow interval far from 0 rounds its bounds tens of float32 ulps past ±1 (40 for
    [-5, -4.9]): that is beyond the one-ulp clamp, so it is refused, never clipped."""
    narrow = (-5.0, -4.9)
    assert _past_one(*narrow) > 1.5
    env = RescaleAction(v1(), np.float32(narrow[0]), np.float32(narrow[1]))
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"action\[\d\]: .* is outside \[-1, 1\]"):
        for a in (env.action_space.low, env.action_space.high):
            env.step(a)


def test_clip_action_over_the_bounds():
    env = ClipAction(v1())
    env.reset(seed=1)
    info = env.step(np.array([5.0, -7.0, 0.5], dtype=np.float32))[4]
    assert list(info["stiffness"]) == [HI, LO, LO + 0.75 * (HI - LO)]


def test_gymnasium_check_env_passes_on_v1_with_rendering():
    env = v1(render_mode="rgb_array").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    messages = [str(w.message) for w in caught]
    # The observation's force, torque and depth bounds are ±inf (the Rust declaration: the
    # readings are unbounded), which the checker notes; nothing about the action space.
    assert not [m for m in messages if "infinity" not in m], messages
    assert not [m for m in messages if "action" in m.lower()], messages


def test_sb3_check_env_passes_on_v1_without_action_space_warnings():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker", reason="Stable-Baselines3 not installed")
    env = v1().unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3.check_env(env, warn=True)
    messages = [str(w.message) for w in caught]
    assert not [m for m in messages if "action" in m.lower()], messages


def test_normalized_actions_on_a_discrete_experiment_is_refused():
    with pytest.raises(ValueError, match="normalized_actions.*sarsa.*discrete"):
        pegrl.PegInHoleEnv("sarsa", normalized_actions=True)
    with pytest.raises(TypeError, match="normalized_actions"):
        pegrl.PegInHoleEnv("ddpg", normalized_actions="yes")


# ---- 2. rendering ---------------------------------------------------------------------------


def test_rgb_array_frames_are_hw3_uint8_and_follow_the_episode():
    env = v1(render_mode="rgb_array", render_size=(320, 240))
    env.reset(seed=5)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    assert (first == 255).mean() > 0.3 and (first < 128).any()  # a white page with a drawing
    env.step(np.zeros(3, dtype=np.float32))
    second = env.render()
    assert second.shape == first.shape and not np.array_equal(first, second)
    control = tomllib.loads(env.unwrapped.config_toml(1))["control"]
    step_s = control["inner_cycles"] * control["translation"]["period_s"]
    assert env.metadata["render_fps"] == max(1, round(1 / step_s))  # one frame per adjustment step
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]


def test_the_discrete_env_renders_too():
    env = gymnasium.make("pegrl/PegInHoleDiscrete-v0", overlay=SHORT, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(2)
    assert env.render().shape == (480, 480, 3)


def test_render_errors_name_what_is_wrong():
    with pytest.raises(ValueError, match="render_mode.*'human'.*rgb_array"):
        pegrl.PegInHoleEnv("ddpg", render_mode="human")
    with pytest.raises(ValueError, match=r"render_size: the width must be in \[160, 4096\] px, got 10"):
        pegrl.PegInHoleEnv("ddpg", render_mode="rgb_array", render_size=(10, 480))
    with pytest.raises(TypeError, match="render_size"):
        pegrl.PegInHoleEnv("ddpg", render_size=480)
    env = pegrl.PegInHoleEnv("ddpg", render_mode="rgb_array")
    with pytest.raises(pegrl.ResetNeeded, match="render"):
        env.render()
    quiet = pegrl.PegInHoleEnv("ddpg", SHORT)
    quiet.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert quiet.render() is None


def test_record_video_writes_a_video_of_the_frames(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(v1({"task": {"max_steps": 4}}, render_mode="rgb_array", render_size=(160, 160)), str(tmp_path))
    env.reset(seed=1)
    steps = 0
    done = False
    while not done:
        _, _, te, tr, _ = env.step(env.action_space.sample())
        steps += 1
        done = te or tr
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000, videos
    import imageio_ffmpeg  # moviepy's own dependency

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(videos[0]))
    assert frames == steps + 1  # one frame at reset and one a step


# ---- 3. the docstrings (the spec: test_install_promises.py) ------------------------------------------------------------


def test_class_step_reset_and_render_have_full_docstrings():
    cls = pegrl.PegInHoleEnv
    for method in (cls.step, cls.reset, cls.render):
        assert method.__doc__ and method.__doc__ is not getattr(gymnasium.Env, method.__name__).__doc__
    step = cls.step.__doc__
    for key in ("depth_mm", "max_force_n", "outcome", "stiffness", "dx_mm", "action_label", "step", "terminated", "truncated"):
        assert key in step, key
    for key in ("depth_mm", "run_seed", "episode", "pose_seed", "options", "2**64"):
        assert key in cls.reset.__doc__, key
    for word in ("Fx", "N·m", "mm", "rad", "Reward", "Termination", "truncat", "max_episode_steps", "rgb_array", "Pickling"):
        assert word in cls.__doc__, word


# ---- 4. typing ----------------------------------------------------------------------------------


def test_typing_files_are_installed():
    package = Path(pegrl.__file__).parent
    assert (package / "py.typed").is_file()
    stub = (package / "_core.pyi").read_text()
    for name in ("class Core", "def native_rollout", "def experiments", "def render", "RENDER_SIZE_RANGE"):
        assert name in stub, name
    hints = pegrl.PegInHoleEnv.step.__annotations__
    assert "return" in hints and "return" in pegrl.PegInHoleEnv.reset.__annotations__
    assert gymnasium.Env in pegrl.PegInHoleEnv.__mro__ and pegrl.PegInHoleEnv.__orig_bases__[0].__origin__ is gymnasium.Env


# ---- 5. NumPy overlays, seeds, options ------------------------------------------------------------


@pytest.mark.parametrize(
    "overlay",
    [
        {"task": {"max_steps": np.int64(5)}},
        {"task.max_steps": np.int32(5)},
        {"task": {"max_steps": np.uint8(5), "tilt_deg": np.array([5.0, 10.0])}},
        {"task": {"max_steps": 5, "stop_when_bottomed": np.bool_(True), "success_depth_mm": np.float32(30.0)}},
        {"task": {"max_steps": 5}, "continuous": {"stiffness_range": np.array([0.5, 3.0], dtype=np.float32)}},
    ],
)
def test_numpy_values_in_overlays_are_their_toml_values(overlay):
    env = pegrl.PegInHoleEnv("ddpg", overlay)
    assert env.max_steps == 5
    config = tomllib.loads(env.config_toml(1))
    assert config["task"]["max_steps"] == 5
    if "continuous" in overlay:
        assert config["continuous"]["stiffness_range"] == [0.5, 3.0]
    if "tilt_deg" in overlay.get("task", {}):
        assert config["task"]["tilt_deg"] == [5.0, 10.0]


def test_a_numpy_array_that_is_no_toml_value_names_the_field():
    with pytest.raises(TypeError, match="task.tilt_deg"):
        pegrl.PegInHoleEnv("ddpg", {"task": {"tilt_deg": np.array([object(), object()])}})


@pytest.mark.parametrize("seed", [2**64, -1, 10**30])
def test_a_seed_out_of_range_names_seed_and_the_range(seed):
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    with pytest.raises(ValueError, match=r"seed: .* is outside \[0, 2\*\*64 - 1\]"):
        env.reset(seed=seed)


def test_the_largest_seed_is_a_run_seed():
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    _, info = env.reset(seed=2**64 - 1)
    assert info["run_seed"] == 2**64 - 1
    _, info = env.reset(seed=np.uint64(2**64 - 1))
    assert info["run_seed"] == 2**64 - 1
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=1.5)


def test_unknown_options_are_refused_naming_them():
    env = pegrl.PegInHoleEnv("ddpg", SHORT)
    with pytest.raises(ValueError, match="options: unknown key.*'start_pose'.*'noise'"):
        env.reset(seed=0, options={"start_pose": 1, "noise": 0})
    env.reset(seed=0, options={})  # nothing asked: fine
    with pytest.raises(TypeError, match="options"):
        env.reset(options=[1])


# ---- 6. the env history (one version: test_install_promises.py) ----------------------------------------------------------


def test_the_changelog_lists_every_env_id_and_this_version():
    text = (PYTHON / "CHANGELOG.md").read_text()
    for env_id in pegrl.ENV_IDS:
        assert f"`{env_id}`" in text, env_id
    assert f"## {pegrl.__version__}" in text


# ---- 7. the Python-version claim --------------------------------------------------------------------


def test_tomllib_is_imported_with_the_tomli_fallback_everywhere():
    """requires-python is >= 3.9, and tomllib is 3.11+."""
    claim = tomllib.loads((PYTHON / "pyproject.toml").read_text())["project"]["requires-python"]
    assert claim == ">=3.9"
    for path in PYTHON.rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) and any(a.name == "tomllib" for a in node.names):
                guarded = [
                    t
                    for t in ast.walk(tree)
                    if isinstance(t, ast.Try)
                    and node in t.body
                    and any(
                        isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                        for h in t.handlers
                    )
                ]
                assert guarded, f"{path}:{node.lineno}: `import tomllib` without the tomli fallback"


# ---- 8. the install -------------------------------------------------------------------------------------


def _without_cargo_env():
    """PATH with this interpreter's folder only: no cargo, no rustup."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CARGO", "RUSTUP", "MATURIN"))}
    env["PATH"] = str(Path(sys.executable).parent)
    env["HOME"] = os.environ.get("HOME", "/tmp")
    return env


def test_the_build_backend_refuses_without_cargo_instead_of_downloading_rust():
    pytest.importorskip("maturin", reason="maturin is not in this environment")
    env = _without_cargo_env()
    assert shutil.which("cargo", path=env["PATH"]) is None
    code = "import pegrl_build; pegrl_build.get_requires_for_build_wheel()"
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=PYTHON,
        env={**env, "PYTHONPATH": str(PYTHON / "build_backend")},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode != 0
    assert "cargo (Rust) is not on PATH" in result.stderr and "does not download a toolchain" in result.stderr
    assert "puccinialin" not in result.stdout + result.stderr


def test_pip_install_without_cargo_fails_fast_and_clearly(tmp_path):
    pytest.importorskip("maturin", reason="maturin is not in this environment")
    env = _without_cargo_env()
    env["HOME"] = str(tmp_path)  # where a toolchain download would land (~/.cache)
    result = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--dry-run", str(PYTHON)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0
    assert "cargo (Rust) is not on PATH" in result.stdout + result.stderr
    assert not list(tmp_path.rglob("rustup*")) and not list(tmp_path.rglob("cargo*"))


def test_the_wheel_is_kept_out_of_git():
    ignored = (PYTHON / ".gitignore").read_text().split()
    assert "*.whl" in ignored and "dist/" in ignored


# ---- 9. pickling a run ------------------------------------------------------------------------------------


def test_pickling_keeps_the_run_seed_and_the_episode_counter():
    env = pegrl.PegInHoleEnv("ddpg", SHORT, normalized_actions=True)
    env.reset(seed=21)
    env.reset()
    env.reset()
    clone = pickle.loads(pickle.dumps(env))
    assert (clone.run_seed, clone.episode) == (21, 2)
    assert clone.normalized_actions and clone.action_space == env.action_space
    _, a = env.reset()
    _, b = clone.reset()
    assert (a["run_seed"], a["episode"], a["pose_seed"]) == (b["run_seed"], b["episode"], b["pose_seed"]) == (21, 3, a["pose_seed"])
    assert a["depth_mm"] == b["depth_mm"]  # the same start pose
    # An unseeded env that never reset: the clone draws the same run seed from np_random.
    fresh = pegrl.PegInHoleEnv("ddpg", SHORT)
    fresh.np_random  # created now, as at a first reset()
    twin = pickle.loads(pickle.dumps(fresh))
    assert fresh.reset()[1]["run_seed"] == twin.reset()[1]["run_seed"]


def test_the_spec_survives_pickling():
    env = v1({"task": {"max_steps": 9}}).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.spec.id == "pegrl/PegInHole-v1" and clone.spec.max_episode_steps == 9
