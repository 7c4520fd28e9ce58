"""``PegInHoleEnv``: a Gymnasium environment over ``pegrl._core.Core``."""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING, Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, TypeVar, Union, overload

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from . import _core

if TYPE_CHECKING:
    from gymnasium.envs.registration import EnvSpec

#: What ``overlay`` takes: nothing, a TOML path, or a dict of the same fields.
Overlay = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]

#: The continuous task's observation, and the discrete task's.
ContinuousObs = npt.NDArray[np.float32]
DiscreteObs = np.int64

#: The discrete task's action: an index, a Python or a NumPy integer.
DiscreteAction = Union[int, "np.integer[Any]"]

ObsT = TypeVar("ObsT", npt.NDArray[np.float32], np.int64)
ActT = TypeVar("ActT", npt.NDArray[Any], DiscreteAction)

#: The experiments of each task view.
CONTINUOUS_EXPERIMENTS = ("ddpg", "constant", "fuzzy")
DISCRETE_EXPERIMENTS = ("sarsa", "position")

#: A run seed is a u64 in the simulator.
SEED_RANGE = (0, 2**64 - 1)


class ResetNeeded(gymnasium.error.ResetNeeded, ValueError):
    """``step`` or ``render`` was called before ``reset``."""


def _plain(value: Any, field: str) -> Any:
    """``value`` with NumPy scalars and arrays turned into the Python values TOML takes
    (``np.int64(5)`` → ``5``, ``np.array([1.0, 2.0])`` → ``[1.0, 2.0]``), recursively."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf" and value.dtype.kind != "U":
            raise TypeError(f"overlay field `{field}`: an array of dtype {value.dtype} is not a TOML value")
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {k: _plain(v, f"{field}.{k}" if field else str(k)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{field}[{i}]") for i, v in enumerate(value)]
    return value


def _expand_dotted(overlay: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """``{"task.max_steps": 5}`` → ``{"task": {"max_steps": 5}}`` (nested dicts pass through);
    ``prefix`` is the dotted name of ``overlay`` itself, for errors."""
    out: Dict[str, Any] = {}
    for key, value in overlay.items():
        if not isinstance(key, str):
            raise TypeError(f"overlay: keys must be strings, got {key!r}")
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            value = _expand_dotted(value, name)
        else:
            value = _plain(value, name)
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"overlay field `{key}`: `{p}` is both a value and a table")
        last = parts[-1]
        if isinstance(node.get(last), dict) and isinstance(value, dict):
            node[last].update(value)
        else:
            node[last] = value
    return out


def _core_overlay(overlay: Overlay) -> Union[None, str, Dict[str, Any]]:
    if overlay is None:
        return None
    if isinstance(overlay, Mapping):
        return _expand_dotted(overlay)
    if isinstance(overlay, (str, os.PathLike)):
        return os.fspath(overlay)
    raise TypeError(f"overlay: expected a TOML path or a dict, got a {type(overlay).__name__}")


def _f32_inward(low: npt.NDArray[np.float64], high: npt.NDArray[np.float64]) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """float32 bounds within [low, high]: every float32 action of the box is accepted by
    the Rust space (float32 rounding to nearest could step outside by half an ulp)."""
    lo = np.asarray(low, dtype=np.float32)
    hi = np.asarray(high, dtype=np.float32)
    lo = np.where(lo.astype(np.float64) < low, np.nextafter(lo, np.float32(np.inf)), lo)
    hi = np.where(hi.astype(np.float64) > high, np.nextafter(hi, np.float32(-np.inf)), hi)
    return lo.astype(np.float32), hi.astype(np.float32)


def _space(desc: Tuple[Any, ...], *, action: bool) -> spaces.Space[Any]:
    if desc[0] == "discrete":
        return spaces.Discrete(int(desc[1]))
    low, high = np.asarray(desc[1], dtype=np.float64), np.asarray(desc[2], dtype=np.float64)
    if action:
        lo, hi = _f32_inward(low, high)
    else:
        lo, hi = low.astype(np.float32), high.astype(np.float32)
    return spaces.Box(low=lo, high=hi, dtype=np.float32)


def _render_size(size: Any) -> Tuple[int, int]:
    lo, hi = _core.RENDER_SIZE_RANGE
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise TypeError(f"render_size: expected (width, height) in px, got {size!r}") from None
    for name, v in (("width", w), ("height", h)):
        if not lo <= v <= hi:
            raise ValueError(f"render_size: the {name} must be in [{lo}, {hi}] px, got {v}")
    return w, h


class PegInHoleEnv(gymnasium.Env[ObsT, ActT]):
    """Robotic peg-in-hole insertion under admittance control (the pegrl simulator).

    A 10 mm peg held by a robot under admittance control is pushed into a 13 mm, 35 mm deep
    blind hole; the agent sets the admittance stiffness once per *adjustment step*
    (40 ms of simulated time with the defaults), and the episode ends when the peg is in.

    **Task views** (``experiment`` picks one, with that experiment's configuration):

    - ``"ddpg"`` (and ``"constant"``, ``"fuzzy"``): the continuous task.

      Observation ``Box(8,)`` float32, the scaled vector [Fx, Fy, Fz, Mx, My, θx, θy, h]:
      the gravity-compensated F/T reading in the hole frame, forces in N divided by
      ``continuous.observation_scale.force_n`` (10 N), torques about the sensor in N·m
      divided by ``torque_nm`` (0.2 N·m), the tilts about the hole's x and y axes in rad
      divided by ``tilt_deg`` (10°, in rad), and the depth h in mm mapped to
      ``2 h / depth_mm − 1`` (``depth_mm`` 35 mm). Forces, torques and depth are
      unbounded (±inf in the space); the tilts lie in ±π / scale.

      Action ``Box(3,)`` float32, the stiffness [K1, K2, K3]: K1 of x and y and K2 of z in
      N/mm, K3 of the rotations in N·m/rad.

      - ``normalized_actions=False`` (``pegrl/PegInHole-v0``): the stiffnesses themselves,
        each in ``continuous.stiffness_range`` ([0.1, 4] by default; the float32 bounds are
        rounded inward). A value past a bound by at most four float32 ulps of the range's
        larger bound (4 × 2⁻²¹ ≈ 1.9e-6 for [0.1, 4]) is clamped onto the bound: float32
        arithmetic on the box, as ``RescaleAction(env, -1, 1)`` does, rounds at that scale
        and maps ±1 up to two such ulps past it. Anything farther is refused, never clipped.
      - ``normalized_actions=True`` (``pegrl/PegInHole-v1``): each in [−1, 1], mapped
        affinely onto ``continuous.stiffness_range`` (−1 → the low end, +1 → the high end,
        0 → the middle). A value beyond ±1 by at most one float32 ulp (2⁻²³, what a
        wrapper's float32 arithmetic can round a bound to) is clamped onto the bound;
        anything farther is refused. This is the box Stable-Baselines3 and Gymnasium's
        checkers ask for.

    - ``"sarsa"`` (stiffness actions) and ``"position"`` (x moves): the discrete task.
      Observation ``Discrete(n)``, an ``np.int64``: the index of the first of
      ``discrete.depth_bins_mm`` at or above the depth. Action an index into
      ``discrete.stiffness_actions`` (one stiffness for every axis) or
      ``discrete.position_actions_mm`` (x displacement in mm, other axes at the constant
      admittance).

    **Reward**: the paper's fuzzy reward r = R_t + R_p (``[reward]``). R_t, every step, is a
    Mamdani inference over the depth before the step and the depth gained in it, in
    [−1, 0]: a fast, steady insertion collects little, a stalled peg near −1 a step. R_p,
    once on the last step of a failed episode, is ``reward.force_limit_penalty``,
    ``bottomed_penalty`` or ``step_limit_penalty`` (−10 each by default); a success adds
    nothing. So every reward is ≤ 0 and fewer steps score higher.

    **Termination vs truncation**: ``terminated`` is True when the task ended by itself:
    ``success`` (depth beyond ``task.success_depth_mm`` with the contact force below
    ``task.success_force_n``), ``force_limit`` (a force above ``task.failure_force_n``
    during the step) or ``bottomed`` (the peg rests on the floor of the blind hole and can
    no longer succeed, with ``task.stop_when_bottomed``). ``truncated`` is True when the
    step count reaches ``task.max_steps`` without either (outcome ``step_limit``). The
    simulator truncates by itself. Each id is registered with ``max_episode_steps`` the
    defaults' ``task.max_steps`` (``gymnasium.spec(id)``), so ``gymnasium.make`` wraps the
    env in a ``TimeLimit``; when an ``overlay`` given to ``make`` changes ``task.max_steps``,
    the id's last registered wrapper (``task_time_limit``) rebuilds that ``TimeLimit`` at
    the overlay's value. So ``env.spec.max_episode_steps`` of a made env is always the
    resolved ``task.max_steps``, and the ``TimeLimit`` ends an episode at the step the
    simulator does (on that step both flags are set when the task also ended by itself, as
    with any ``TimeLimit``). A ``max_episode_steps`` passed to ``make`` other than the
    registered one is kept as given.

    **Configuration**: ``overlay`` is what ``pegrl run --config`` takes: a path to a TOML
    overlay, or a dict with the same fields (nested, ``{"task": {"max_steps": 50}}``, or
    dotted, ``{"task.max_steps": 50}``); NumPy scalars and arrays stand for the TOML
    values they hold. A bad field raises ``ValueError``/``TypeError`` naming it.

    **Seeding**: ``reset(seed=s)`` starts a new *run* with run seed ``s`` (the simulator is
    rebuilt: calibration and sensor-noise stream are seeded by ``s``), and episode k of
    that run starts from the same pose as episode k + 1 of ``pegrl run --seed s``.
    ``reset()`` without a seed starts the next episode of the current run; the first
    ``reset()`` of an unseeded env draws the run seed from ``self.np_random``.

    **Rendering**: ``render_mode="rgb_array"`` makes ``render()`` return an
    ``(H, W, 3)`` uint8 side view drawn by the Rust side (``render_size=(W, H)``, default
    480 × 480): the section through the tilt plane with the peg, a depth scale with the
    success depth, the contact points, the contact force on the peg and the stiffness of
    the last step. ``metadata["render_fps"]`` is the simulated rate of adjustment steps, so a
    video plays in real time.

    **Pickling** (and ``copy.deepcopy``) carries the run: an unpickled env stands where the
    original stood, mid-episode included, so its next ``step`` or ``reset()`` gives the same
    observations and rewards bit for bit. The sensor-noise stream goes on across a run's
    episodes and a step draws from it as its physics goes, so the env keeps every action of
    the current run (24 bytes a step, 8 for the discrete task, until the next
    ``reset(seed=...)``) and the unpickled one steps them again: unpickling costs as many
    steps as the run has taken. Refused (``ValueError``) when pickled by another pegrl
    version or with another configuration (an overlay file that changed since).
    """

    metadata: Dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 25}

    @overload
    def __init__(
        self: PegInHoleEnv[npt.NDArray[np.float32], npt.NDArray[Any]],
        experiment: Literal["ddpg", "constant", "fuzzy"] = "ddpg",
        overlay: Overlay = None,
        render_mode: Optional[str] = None,
        *,
        normalized_actions: bool = False,
        render_size: Tuple[int, int] = (480, 480),
    ) -> None: ...

    @overload
    def __init__(
        self: PegInHoleEnv[np.int64, DiscreteAction],
        experiment: Literal["sarsa", "position"],
        overlay: Overlay = None,
        render_mode: Optional[str] = None,
        *,
        normalized_actions: Literal[False] = False,
        render_size: Tuple[int, int] = (480, 480),
    ) -> None: ...

    def __init__(
        self,
        experiment: str = "ddpg",
        overlay: Overlay = None,
        render_mode: Optional[str] = None,
        *,
        normalized_actions: bool = False,
        render_size: Tuple[int, int] = (480, 480),
    ) -> None:
        if not isinstance(experiment, str):
            raise TypeError(f"experiment: expected a str, got a {type(experiment).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not supported; use None or 'rgb_array'")
        if not isinstance(normalized_actions, (bool, np.bool_)):
            raise TypeError(f"normalized_actions: expected a bool, got a {type(normalized_actions).__name__}")
        self._experiment = experiment
        self._overlay = overlay
        self._normalized = bool(normalized_actions)
        self._render_size = _render_size(render_size)
        self._core = _core.Core(experiment, _core_overlay(overlay), self._normalized)
        self.observation_space = _space(self._core.observation_space(), action=False)
        self.action_space = _space(self._core.action_space(), action=True)
        self.render_mode = render_mode
        # One frame per adjustment step of simulated time: a video plays in real time.
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self._core.step_seconds))}
        self._continuous = self._core.variant == "continuous"
        self._needs_reset = True
        self._seeded = False
        self._spec: Optional[EnvSpec] = None

    # ---- spec: the registry's entry with the resolved episode length ----------------------

    @property
    def spec(self) -> Optional[EnvSpec]:
        """The ``EnvSpec`` this env was made from, its ``max_episode_steps`` the resolved
        ``task.max_steps`` (the registry's entry cannot know an overlay's)."""
        return self._spec

    @spec.setter
    def spec(self, spec: Optional[EnvSpec]) -> None:
        if spec is not None and spec.max_episode_steps is None:
            spec = dataclasses.replace(spec, max_episode_steps=self._core.max_steps)
        self._spec = spec

    # ---- pickling: the run goes along, replayed by the Rust side ------------------------------

    def __getstate__(self) -> Dict[str, Any]:
        return {
            "args": (self._experiment, self._overlay, self.render_mode),
            "kwargs": {"normalized_actions": self._normalized, "render_size": self._render_size},
            "run": self._core.run_state(),
            "seeded": self._seeded,
            "needs_reset": self._needs_reset,
            "np_random": (self._np_random, self._np_random_seed),
            "spec": self._spec,
        }

    def __setstate__(self, state: Dict[str, Any]) -> None:
        run = state.get("run")
        if not isinstance(run, tuple) or len(run) != 7:
            raise ValueError("pickled state: written by an older pegrl, whose pickles do not carry the run's steps")
        self.__init__(*state["args"], **state["kwargs"])  # type: ignore[misc]
        self._core.resume(run)
        self._seeded = state["seeded"]
        self._needs_reset = state["needs_reset"]
        self._np_random, self._np_random_seed = state["np_random"]
        self._spec = state["spec"]

    # ---- properties -------------------------------------------------------------------------

    @property
    def experiment(self) -> str:
        """The experiment the task was built from (``ddpg``, ``sarsa``, …)."""
        return str(self._core.experiment)

    @property
    def variant(self) -> str:
        """``"continuous"`` or ``"discrete"``."""
        return str(self._core.variant)

    @property
    def normalized_actions(self) -> bool:
        """Whether actions are in [−1, 1]³ (v1) rather than the stiffness itself (v0)."""
        return self._normalized

    @property
    def run_seed(self) -> int:
        """The run seed of the current run."""
        return int(self._core.run_seed)

    @property
    def episode(self) -> int:
        """The index of the current episode within the run (0 for the first)."""
        return int(self._core.episode)

    @property
    def max_steps(self) -> int:
        """The resolved ``task.max_steps``: the simulator truncates an episode there."""
        return int(self._core.max_steps)

    def config_toml(self, episodes: int) -> str:
        """The resolved configuration of the current run (``config.toml`` of a run folder)."""
        return str(self._core.config_toml(self._core.run_seed, int(episodes)))

    def _obs(self, obs: Any) -> Any:
        if self._continuous:
            return np.asarray(obs, dtype=np.float32)
        return np.int64(obs)

    # ---- the Gymnasium API ------------------------------------------------------------------

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[ObsT, Dict[str, Any]]:
        """Start an episode.

        Args:
            seed: ``None`` for the next episode of the current run (the first ``reset`` of
                an unseeded env draws a run seed from ``np_random``); an int in
                [0, 2**64 − 1] to start a new run with that run seed, whose episode 0 is
                the one started now.
            options: must be ``None`` or empty: this env takes no reset options, and an
                unknown key raises ``ValueError`` naming it.

        Returns:
            ``(observation, info)``: the observation at the start pose (see the class
            docstring for its components), and ``info`` with ``depth_mm`` (the start depth,
            mm), ``run_seed`` (int), ``episode`` (the episode's index in the run, from 0) and
            ``pose_seed`` (``np.uint64``: the seed the start pose was drawn from,
            ``seeding::derive(run_seed, InitialPose, episode)``).

        Raises:
            ValueError: a seed outside [0, 2**64 − 1], or an unknown option.
            TypeError: a seed that is not an int, or options that are not a dict.
        """
        if seed is not None:
            if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
                raise TypeError(f"seed: expected an int in [0, 2**64 - 1] or None, got a {type(seed).__name__}")
            lo, hi = SEED_RANGE
            if not lo <= int(seed) <= hi:
                raise ValueError(f"seed: {int(seed)} is outside [0, 2**64 - 1] (a run seed is an unsigned 64-bit integer)")
        if options is not None:
            if not isinstance(options, Mapping):
                raise TypeError(f"options: expected a dict or None, got a {type(options).__name__}")
            if options:
                keys = ", ".join(repr(k) for k in options)
                raise ValueError(f"options: unknown key(s) {keys}; PegInHoleEnv.reset takes no options")
        super().reset(seed=None if seed is None else int(seed))
        if seed is not None:
            run_seed: Optional[int] = int(seed)
        elif not self._seeded:
            run_seed = int(self.np_random.integers(0, 2**63 - 1))
        else:
            run_seed = None
        self._seeded = True
        obs, depth, pose_seed = self._core.reset(run_seed)
        self._needs_reset = False
        info = {
            "depth_mm": depth,
            "run_seed": int(self._core.run_seed),
            "episode": int(self._core.episode),
            "pose_seed": np.uint64(pose_seed),
        }
        return self._obs(obs), info

    def _action(self, action: Any) -> Any:
        if self._continuous:
            if isinstance(action, (str, bytes)) or np.isscalar(action) and not isinstance(action, np.ndarray):
                raise TypeError(f"action: expected an array of shape {self.action_space.shape}, got a {type(action).__name__}")
            try:
                a = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError) as e:
                raise TypeError(f"action: expected an array of shape {self.action_space.shape}: {e}") from None
            if a.shape != self.action_space.shape:
                raise ValueError(f"action: expected shape {self.action_space.shape}, got {a.shape}")
            return a.tolist()
        if isinstance(action, np.ndarray):
            if action.shape != () or not np.issubdtype(action.dtype, np.integer):
                raise ValueError(f"action: expected an integer index, got an array of shape {action.shape} and dtype {action.dtype}")
            return int(action)
        return action

    def step(self, action: ActT) -> Tuple[ObsT, float, bool, bool, Dict[str, Any]]:
        """One adjustment step: apply the stiffness (or x move) and run the inner
        admittance loop against the contact simulator.

        Args:
            action: continuous task: an array of shape (3,), [K1, K2, K3] (v0) or values
                in [−1, 1] mapped onto ``continuous.stiffness_range`` (v1); discrete task:
                an integer index. An action outside the space raises ``ValueError`` (never
                clipped; only a float32 rounding of a bound is clamped onto it: one ulp
                beyond ±1 on v1, four ulps of the range's larger bound on v0).

        Returns:
            ``(observation, reward, terminated, truncated, info)``. ``terminated``: the task
            ended (outcome ``success``, ``force_limit`` or ``bottomed``); ``truncated``: the
            ``task.max_steps``-th step ended without that (``step_limit``). ``info``:

            - ``depth_mm`` (float): insertion depth h after the step, mm;
            - ``max_force_n`` (float): the largest compensated force magnitude during the
              step, N;
            - ``outcome`` (str or None): ``success``, ``force_limit``, ``bottomed``,
              ``step_limit``, or None while the episode goes on;
            - ``stiffness`` (``np.ndarray`` float64, shape (3,)): K1, K2 (N/mm), K3
              (N·m/rad) applied; for the ``position`` experiment ``dx_mm`` (float) instead;
            - ``action_label`` (str): the action as text, for people (one stiffness,
              ``k1;k2;k3`` to 4 decimals, or ``x±dx``); ``steps.csv`` records the numbers,
              as ``stiffness`` and ``dx_mm`` give them;
            - ``step`` (int): the step's number in the episode, from 1;
            - ``duration_s`` (float): how long the adjustment step lasted, s (its inner
              cycles × the inner period);
            - ``settled`` (bool): whether the step came to rest by the settling rule (False
              for a step cut at ``control.settle.max_duration_s`` or by the failure force;
              always True for the fixed slices of ``experiments/fast-arm.toml``).

        Raises:
            ResetNeeded: before the first ``reset`` or after the episode ended.
            ValueError, TypeError: an action outside the space, naming ``action``.
        """
        if self._needs_reset:
            raise ResetNeeded("step: call reset() before step()")
        obs, (reward, terminated, truncated, depth, max_force, outcome, label, step, applied, duration, settled) = (
            self._core.step(self._action(action))
        )
        info: Dict[str, Any] = {
            "depth_mm": depth,
            "max_force_n": max_force,
            "outcome": outcome,
            "action_label": label,
            "step": step,
            "duration_s": duration,
            "settled": settled,
        }
        if self.experiment == "position":
            info["dx_mm"] = applied[0]
        else:
            info["stiffness"] = np.asarray(applied, dtype=np.float64)
        if terminated or truncated:
            self._needs_reset = True
        return self._obs(obs), float(reward), bool(terminated), bool(truncated), info

    def render(self) -> Optional[npt.NDArray[np.uint8]]:
        """The side view of the current state as an ``(H, W, 3)`` uint8 array, with
        ``render_mode="rgb_array"`` (``render_size=(W, H)``); ``None`` with a warning
        naming ``render_mode`` when the env was made without one.

        Drawn: the hole's section through the tilt plane and the peg projected onto it, a
        depth scale (mm) with the current depth and the success depth, the contact points
        (red) and the true contact force on the peg (red arrow, 2 mm of the scene per N,
        capped at 20 mm), and a panel with depth, contact force, tilt and the stiffness
        the last step applied.

        Raises:
            ResetNeeded: before the first ``reset``.
        """
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render: the env was made without render_mode; pass render_mode='rgb_array' to draw frames"
            )
            return None
        if not self._seeded:
            raise ResetNeeded("render: call reset() before render()")
        w, h = self._render_size
        rgb = self._core.render(w, h)
        return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3)


def task_time_limit(env: gymnasium.Env[Any, Any], registered: int) -> gymnasium.Env[Any, Any]:
    """The last wrapper of each registered id: ``gymnasium.make`` has just wrapped ``env``
    in ``TimeLimit(registered)``, the registry's ``max_episode_steps`` (the defaults'
    ``task.max_steps``), which cannot know an overlay given to ``make``. A ``TimeLimit`` of
    the registered value over an env whose resolved ``task.max_steps`` differs is rebuilt at
    the env's; any other ``env`` (no ``TimeLimit``, or one at a ``max_episode_steps`` the
    user gave ``make``) comes back as it is."""
    if isinstance(env, TimeLimit) and env.spec is not None and env.spec.max_episode_steps == registered:
        steps = getattr(env.unwrapped, "max_steps", registered)
        if steps != registered:
            return TimeLimit(env.env, steps)
    return env


def native_rollout(
    experiment: str,
    overlay: Overlay,
    run_seed: int,
    episodes: int,
    actions: Sequence[Any],
    *,
    normalized_actions: bool = False,
    per_episode: bool = False,
) -> Tuple[List[Dict[str, Any]], List[float]]:
    """The same task stepped by a pure Rust loop (no Python between steps): episode k
    starts like ``reset(seed=run_seed)`` then k plain ``reset()`` calls, and step i takes
    ``actions[i % len(actions)]``, or with ``per_episode`` ``actions[k][i]`` (one list an
    episode, as long as it lasts: the episodes a Python loop recorded). Returns ``(rows,
    seconds)``: one dict per step and the time spent in the Rust ``step`` alone."""

    def plain(a: Any) -> Any:
        return int(a) if isinstance(a, (int, np.integer)) else np.asarray(a, dtype=np.float64).tolist()

    acts = [[plain(a) for a in episode] for episode in actions] if per_episode else [plain(a) for a in actions]
    rows, seconds = _core.native_rollout(
        experiment, _core_overlay(overlay), int(run_seed), int(episodes), acts, bool(normalized_actions), bool(per_episode)
    )
    out = []
    for episode, step, obs, (reward, terminated, truncated, depth, max_force, outcome, label, _, applied, duration, settled) in rows:
        out.append(
            {
                "episode": episode,
                "step": step,
                "observation": obs,
                "reward": reward,
                "terminated": terminated,
                "truncated": truncated,
                "depth_mm": depth,
                "max_force_n": max_force,
                "outcome": outcome,
                "action_label": label,
                "applied": applied,
                "duration_s": duration,
                "settled": settled,
            }
        )
    return out, list(seconds)
