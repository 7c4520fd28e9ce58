"""pegrl from Python: the peg-in-hole simulator of the Rust crate as Gymnasium environments.

    import gymnasium, pegrl
    env = gymnasium.make("pegrl/PegInHole-v1")          # DDPG's 8-D task, actions in [-1, 1]^3
    env = gymnasium.make("pegrl/PegInHole-v0")          # the same, actions the stiffness itself
    env = gymnasium.make("pegrl/PegInHoleDiscrete-v0")  # SARSA's depth-bin task

See ``PegInHoleEnv`` for the spaces, reward, episode end, seeding and rendering, and
``RunRecorder`` for run folders that ``pegrl compare`` reads (``RunFolderRefused``: a folder
it may not write). Each id's behaviour changes are listed in ``python/CHANGELOG.md``.
"""

from typing import Any, Dict, List

import gymnasium
from gymnasium.envs.registration import WrapperSpec

from . import _core
from ._env import PegInHoleEnv, ResetNeeded, native_rollout
from ._recorder import RunFolderRefused, RunRecorder

__all__ = ["PegInHoleEnv", "ResetNeeded", "RunFolderRefused", "RunRecorder", "native_rollout", "experiments", "ENV_IDS"]

# The one version: the root Cargo.toml's `[workspace.package]`, which python/Cargo.toml
# inherits and maturin writes into the wheel's metadata (pyproject.toml declares
# `dynamic = ["version"]`); `pegrl --version` and the run manifests say the same.
__version__: str = _core.__version__


def experiments() -> List[str]:
    """The experiment names an environment can be built from."""
    return list(_core.experiments())


#: Every registered id and the keyword arguments it passes to ``PegInHoleEnv``. Each is
#: registered with ``max_episode_steps`` the defaults' ``task.max_steps`` of its experiment,
#: and with ``task_time_limit`` as its last wrapper: ``make`` wraps the env in a ``TimeLimit``
#: of the registered value, which that wrapper rebuilds at the ``task.max_steps`` an overlay
#: given to ``make`` resolves to (see ``PegInHoleEnv``).
ENV_IDS: Dict[str, Dict[str, Any]] = {
    "pegrl/PegInHole-v0": {"experiment": "ddpg"},
    "pegrl/PegInHole-v1": {"experiment": "ddpg", "normalized_actions": True},
    "pegrl/PegInHoleDiscrete-v0": {"experiment": "sarsa"},
}

for _id, _kwargs in ENV_IDS.items():
    if _id not in gymnasium.registry:
        _steps = _core.task_max_steps(_kwargs["experiment"])
        gymnasium.register(
            id=_id,
            entry_point="pegrl._env:PegInHoleEnv",
            kwargs=_kwargs,
            max_episode_steps=_steps,
            additional_wrappers=(WrapperSpec("TaskTimeLimit", "pegrl._env:task_time_limit", {"registered": _steps}),),
        )
