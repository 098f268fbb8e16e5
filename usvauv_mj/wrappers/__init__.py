"""Standard RL interfaces over the ``usv_auv/data_collection`` task.

Each wrapper imports its framework only when it is used, so ``import usvauv_mj.wrappers`` needs
none of them:

- :func:`parallel_env`: a PettingZoo ``ParallelEnv`` (agents ``auv0`` ... ``auv{N-1}``), and
  :func:`aec_env`, its AEC form;
- :func:`torchrl_env`: a TorchRL ``EnvBase`` with an ``agents`` dimension (the class that
  ``training/`` trains on);
- :func:`gymnasium_env`: a single-AUV Gymnasium ``Env``, also registered as
  ``gymnasium.make("usvauv_mj/DataCollection-v0", ...)`` when ``usvauv_mj`` is imported, and
  :func:`multi_auv_env`, the N AUVs as one agent with joint vectors
  (``gymnasium.make("usvauv_mj/MultiAUV-v0", n_auvs=N, ...)``).

Every one takes ``observation=`` (``state`` or ``team``: the task's per-AUV observations),
carries ``observation_layout`` and ``state_layout`` (every entry's name, unit and place:
:func:`observation_layout` without an environment) and gives the task's global state
(PettingZoo ``state()``, TorchRL's ``"state"`` key, Gymnasium ``global_state()``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from usvauv_mj import GYMNASIUM_ID, GYMNASIUM_MULTI_ID
from usvauv_mj.wrappers.common import make_dm_env, reseed
from usvauv_mj.wrappers.layouts import INTERFACES, observation_layout, state_layout

if TYPE_CHECKING:
    from usvauv_mj.hydro.seas import SeaConfig

__all__ = ["aec_env", "gymnasium_env", "make_dm_env", "multi_auv_env", "parallel_env",
           "reseed", "torchrl_env", "observation_layout", "state_layout", "INTERFACES",
           "GYMNASIUM_ID", "GYMNASIUM_MULTI_ID"]


def parallel_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                 seed: int | None = None, render_mode: str | None = None,
                 observation: str = "state", action_frame: str = "absolute", **task_kwargs):
    """A PettingZoo ``ParallelEnv`` of the data-collection task (needs ``pettingzoo``).

    Args:
        n_auvs: AUVs (agents ``auv0`` ... ``auv{N-1}``), 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: ``fim``, ``fixed_origin``, ``fixed_center`` or ``external``.
        seed: seed of the task's random state (``reset(seed=...)`` reseeds it).
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        observation: what each AUV observes: ``state`` (eq. 21 + navigation, 14 + 2(N - 1))
            or ``team`` (the same width, 32, for every N).
        action_frame: ``absolute`` (eq. 22) or ``target`` (the heading relative to the
            target's bearing).
        **task_kwargs: other :class:`~usvauv_mj.suite.usv_auv.TaskConfig` fields
            (``sea_overrides``, ``sea_ranges``, ``reward``, ``episode_steps`` ...).

    Raises:
        ValueError: a bad task configuration, observation, action frame or render mode.
        ImportError: pettingzoo is not installed (``pip install 'usvauv_mj[pettingzoo]'``).
    """
    from usvauv_mj.wrappers.pettingzoo_api import DataCollectionParallelEnv

    return DataCollectionParallelEnv(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed,
                                     render_mode=render_mode, observation=observation,
                                     action_frame=action_frame, **task_kwargs)


def aec_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
            seed: int | None = None, render_mode: str | None = None,
            observation: str = "state", action_frame: str = "absolute", **task_kwargs):
    """The PettingZoo AEC form of :func:`parallel_env` (PettingZoo's ``parallel_to_aec``):
    agents act in turn, the task steps once all have; ``state()``, ``state_space``,
    ``observation_layout`` and ``state_layout`` are the parallel environment's (the rest of
    it through ``env.unwrapped``). Arguments as :func:`parallel_env`.

    Raises:
        ValueError: a bad task configuration, observation, action frame or render mode.
        ImportError: pettingzoo is not installed (``pip install 'usvauv_mj[pettingzoo]'``).
    """
    from pettingzoo.utils.conversions import parallel_to_aec

    par = parallel_env(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed,
                       render_mode=render_mode, observation=observation,
                       action_frame=action_frame, **task_kwargs)
    aec = parallel_to_aec(par)
    layer = aec
    while layer is not par:  # the layouts on every wrapper layer, as state_space is
        layer.observation_layout = par.observation_layout
        layer.state_layout = par.state_layout
        layer = layer.env
    return aec


def torchrl_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                seed: int = 0, observation: str = "state", action_frame: str = "absolute",
                **task_kwargs):
    """The TorchRL environment (:class:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv`).

    Arguments as :func:`parallel_env`; torchrl is imported here, not before.

    Raises:
        ValueError: a bad task configuration, observation or action frame.
        ImportError: torchrl is not installed (``pip install 'usvauv_mj[training]'``).
    """
    from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv

    return UsvAuvEnv(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed,
                     observation=observation, action_frame=action_frame, **task_kwargs)


def gymnasium_env(sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                  seed: int | None = None, render_mode: str | None = None,
                  observation: str = "state", action_frame: str = "absolute", **task_kwargs):
    """The single-AUV Gymnasium environment (what ``gymnasium.make(GYMNASIUM_ID)`` builds).

    Arguments as :func:`parallel_env` (one AUV).

    Raises:
        ValueError: a bad task configuration, observation, action frame or render mode.
        ImportError: gymnasium is not installed (``pip install 'usvauv_mj[gymnasium]'``).
    """
    from usvauv_mj.wrappers.gymnasium_api import DataCollectionEnv

    return DataCollectionEnv(sea=sea, usv_planner=usv_planner, seed=seed,
                             render_mode=render_mode, observation=observation,
                             action_frame=action_frame, **task_kwargs)


def multi_auv_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                  seed: int | None = None, render_mode: str | None = None,
                  observation: str = "state", action_frame: str = "absolute",
                  team_reward: str = "sum", **task_kwargs):
    """N AUVs as one Gymnasium agent (what ``gymnasium.make(GYMNASIUM_MULTI_ID)`` builds): the
    AUVs' observations concatenated (``Box`` (N D,)), their actions concatenated (``Box``
    (2 N,)), one reward (``team_reward``: ``sum`` or ``mean`` of theirs), for single-agent
    libraries such as Stable-Baselines3. Other arguments as :func:`parallel_env`.

    Raises:
        ValueError: a bad task configuration, observation, action frame, team reward or
            render mode.
        ImportError: gymnasium is not installed (``pip install 'usvauv_mj[gymnasium]'``).
    """
    from usvauv_mj.wrappers.gymnasium_api import MultiAuvEnv

    return MultiAuvEnv(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, seed=seed,
                       render_mode=render_mode, observation=observation,
                       action_frame=action_frame, team_reward=team_reward, **task_kwargs)

