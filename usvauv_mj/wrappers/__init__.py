"""Standard RL interfaces over the ``usv_auv/data_collection`` task.

Each wrapper imports its framework only when it is used, so ``import usvauv_mj.wrappers`` needs
none of them:

- :func:`parallel_env`: a PettingZoo ``ParallelEnv`` (agents ``auv0`` ... ``auv{N-1}``);
- :func:`torchrl_env`: a TorchRL ``EnvBase`` with an ``agents`` dimension (the class that
  ``training/`` trains on);
- :func:`gymnasium_env`: a single-AUV Gymnasium ``Env``, also registered as
  ``gymnasium.make("usvauv_mj/DataCollection-v0", ...)`` when ``usvauv_mj`` is imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from usvauv_mj import GYMNASIUM_ID
from usvauv_mj.wrappers.common import make_dm_env, reseed

if TYPE_CHECKING:
    from usvauv_mj.hydro.seas import SeaConfig

__all__ = ["gymnasium_env", "make_dm_env", "parallel_env", "reseed", "torchrl_env",
           "GYMNASIUM_ID"]


def parallel_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                 seed: int | None = None, render_mode: str | None = None, **task_kwargs):
    """A PettingZoo ``ParallelEnv`` of the data-collection task (needs ``pettingzoo``).

    Args:
        n_auvs: AUVs (agents ``auv0`` ... ``auv{N-1}``), 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: ``fim``, ``fixed_origin``, ``fixed_center`` or ``external``.
        seed: seed of the task's random state (``reset(seed=...)`` reseeds it).
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        **task_kwargs: other :class:`~usvauv_mj.suite.usv_auv.TaskConfig` fields
            (``sea_overrides``, ``sea_ranges``, ``reward``, ``episode_steps`` ...).

    Raises:
        ValueError: a bad task configuration or render mode.
        ImportError: pettingzoo is not installed (``pip install 'usvauv_mj[pettingzoo]'``).
    """
    from usvauv_mj.wrappers.pettingzoo_api import DataCollectionParallelEnv

    return DataCollectionParallelEnv(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed,
                                     render_mode=render_mode, **task_kwargs)


def torchrl_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                seed: int = 0, **task_kwargs):
    """The TorchRL environment (:class:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv`).

    Arguments as :func:`parallel_env`; torchrl is imported here, not before.

    Raises:
        ValueError: a bad task configuration.
        ImportError: torchrl is not installed (``pip install 'usvauv_mj[training]'``).
    """
    from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv

    return UsvAuvEnv(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed, **task_kwargs)


def gymnasium_env(sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                  seed: int | None = None, render_mode: str | None = None, **task_kwargs):
    """The single-AUV Gymnasium environment (what ``gymnasium.make(GYMNASIUM_ID)`` builds).

    Arguments as :func:`parallel_env` (one AUV).

    Raises:
        ValueError: a bad task configuration or render mode.
        ImportError: gymnasium is not installed (``pip install 'usvauv_mj[gymnasium]'``).
    """
    from usvauv_mj.wrappers.gymnasium_api import DataCollectionEnv

    return DataCollectionEnv(sea=sea, usv_planner=usv_planner, seed=seed,
                             render_mode=render_mode, **task_kwargs)
