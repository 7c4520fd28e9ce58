"""``RunRecorder``: a Gymnasium wrapper that writes the CLI's run folder.

Layout, as ``pegrl run`` writes it and ``pegrl compare DIR`` reads it::

    DIR/<experiment>/seed-<run seed>/
        episodes.csv   episode,reward,steps,depth_mm,success,max_force_n,outcome
        config.toml    the resolved configuration (run.seed, run.episodes set)
        method.toml    who made the run: label = "SAC (Stable-Baselines3)" (optional)
        DONE           written last, by close(): the manifest of the files above

The folder is claimed and the manifest written by the Rust side (``pegrl._core``), with the
rules of every folder ``pegrl`` writes (docs/run-folders.md): written once, and proved whole.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Optional, SupportsFloat, Tuple, Union

import gymnasium

from . import _core
from ._env import PegInHoleEnv

EPISODE_COLUMNS = "episode,reward,steps,depth_mm,success,max_force_n,outcome"

#: Raised by ``RunRecorder.reset`` when the run folder it would start holds files pegrl does
#: not write there, or a run (finished or not) and ``replace`` is false. A ``FileExistsError``.
RunFolderRefused = _core.RunFolderRefused


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


class RunRecorder(gymnasium.Wrapper[Any, Any, Any, Any]):
    """Record every finished episode of a ``PegInHoleEnv`` into a run folder.

    ``out`` is the folder ``pegrl compare`` is pointed at; the run goes to
    ``out/<experiment>/seed-<run seed>/``. ``label`` (e.g. ``"SAC (Stable-Baselines3)"``)
    goes into ``method.toml`` for the Table 3 row. An episode is written when it ends
    (terminated or truncated); ``close()`` writes ``config.toml``, ``method.toml`` and
    ``DONE``, the manifest of those files (their sizes and SHA-256), as ``pegrl run``
    writes it: ``pegrl compare`` refuses the folder if a file changes afterwards. A
    ``reset(seed=...)`` with another seed after recorded episodes finishes the current
    folder and starts a new one.

    A folder is written once, as ``pegrl run`` writes one. The ``reset`` that starts a run
    folder raises ``RunFolderRefused`` (a ``FileExistsError``), naming the folder and the
    files, and leaves the folder untouched, if it holds:

    - files pegrl does not write in a run folder (always, even with ``replace``): they are
      never removed;
    - a run, finished or not (``pegrl run``'s, or a recorder's), unless ``replace=True``,
      which removes the files pegrl writes in a run folder (those of docs/run-folders.md,
      its ``eval/`` included), and only those, before the new run is written.
    """

    def __init__(
        self,
        env: gymnasium.Env[Any, Any],
        out: Union[str, "os.PathLike[str]"],
        label: Optional[str] = None,
        *,
        replace: bool = False,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, PegInHoleEnv):
            raise TypeError("env: RunRecorder needs a pegrl.PegInHoleEnv (possibly wrapped)")
        if not isinstance(replace, bool):
            raise TypeError(f"replace: expected True or False, got a {type(replace).__name__}")
        self._base = base
        self._out = Path(out)
        self._label = label
        self._replace = replace
        self._folder: Optional[Path] = None
        self._episodes = 0
        self._new_episode()

    @property
    def folder(self) -> Optional[Path]:
        """The run folder being written (None before the first reset)."""
        return self._folder

    @property
    def episodes(self) -> int:
        return self._episodes

    def _new_episode(self) -> None:
        self._reward = 0.0
        self._steps = 0
        self._max_force = 0.0
        self._open = False

    def _start_run(self) -> None:
        folder = self._out / self._base.experiment / f"seed-{self._base.run_seed}"
        # Raises before anything is written when the folder is not the recorder's to write.
        _core.claim_run_folder(folder, self._replace)
        _core.write_file(folder / "episodes.csv", EPISODE_COLUMNS + "\n")
        self._folder = folder
        self._episodes = 0

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[Any, Dict[str, Any]]:
        if self._folder is not None and seed is not None and self._episodes > 0:
            self.finish()
        obs, info = self.env.reset(seed=seed, options=options)
        if self._folder is None or self._folder.name != f"seed-{self._base.run_seed}":
            self._start_run()
        self._new_episode()
        self._open = True
        return obs, info

    def step(self, action: Any) -> Tuple[Any, SupportsFloat, bool, bool, Dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._open:
            self._reward += float(reward)
            self._steps += 1
            self._max_force = max(self._max_force, info["max_force_n"])
            if terminated or truncated:
                outcome = info["outcome"] or "step_limit"
                self._episodes += 1
                row = [
                    str(self._episodes),
                    repr(float(self._reward)),
                    str(self._steps),
                    repr(float(info["depth_mm"])),
                    "true" if outcome == "success" else "false",
                    repr(float(self._max_force)),
                    outcome,
                ]
                # An open episode began with reset(), which started the run folder.
                assert self._folder is not None
                with open(self._folder / "episodes.csv", "a", encoding="utf-8") as f:
                    f.write(",".join(row) + "\n")
                self._new_episode()
        return obs, reward, terminated, truncated, info

    def finish(self) -> Optional[Path]:
        """Write ``config.toml``, ``method.toml`` and, last, ``DONE``, the manifest of the
        folder's files; returns the folder. A run without a finished episode gets no
        ``DONE`` (``pegrl compare`` skips it)."""
        folder = self._folder
        if folder is None or self._episodes == 0:
            return folder
        _core.write_file(folder / "config.toml", self._base.config_toml(self._episodes))
        if self._label is not None:
            _core.write_file(
                folder / "method.toml",
                "# Who produced this run folder; `pegrl compare` names its Table 3 row by it.\n"
                f"label = {_toml_string(self._label)}\n"
                f"producer = {_toml_string('pegrl.RunRecorder (Python)')}\n",
            )
        _core.write_run_manifest(folder)
        self._folder = None
        return folder

    def close(self) -> None:
        self.finish()
        super().close()
