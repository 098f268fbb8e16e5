"""The TorchRL environment with an ``agents`` dimension: ``usvauv_mj.wrappers.torchrl_env``.

Importing this module imports torch and torchrl; :mod:`usvauv_mj.wrappers` does so only when
:func:`~usvauv_mj.wrappers.torchrl_env` is called. ``training/`` trains on this class.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.suite.actions import check_action
from usvauv_mj.suite.observations import OBSERVATIONS, Layout, check_observation
from usvauv_mj.threads import configure_torch_threads
from usvauv_mj.wrappers.common import (
    check_action_frame,
    check_dm_observation,
    check_episode_running,
    close_dm_env,
    make_dm_env,
    reseed,
    task_global_state,
    to_task_action,
)

__all__ = ["UsvAuvEnv", "ArrayStepping", "DONE_KEYS", "STATE_KEY", "team_done_spec",
           "fill_done", "state_spec"]

DONE_KEYS = ("done", "terminated", "truncated")
#: The root key of the task's global state (what a centralised critic reads; VMAS's and
#: BenchMARL's name for it).
STATE_KEY = "state"


_set_plain = object.__setattr__


def state_spec(layout: Layout) -> Unbounded:
    """The spec of the global state: float32, (len(layout),)."""
    return Unbounded(shape=(len(layout),), dtype=torch.float32)


def team_done_spec(n: int) -> Composite:
    """The done keys at the root (1,) and per agent under ``agents`` (n, 1)."""
    return Composite(
        **{k: Categorical(2, shape=(1,), dtype=torch.bool) for k in DONE_KEYS},
        agents=Composite(
            **{k: Categorical(2, shape=(n, 1), dtype=torch.bool) for k in DONE_KEYS},
            shape=(n,)))


def fill_done(out: dict, agents: TensorDict, n: int, last: bool, term: bool) -> None:
    """Writes done / terminated / truncated (a time limit: truncated) at the root and for
    each of the ``n`` agents."""
    for key, value in zip(DONE_KEYS, (last, term, last and not term), strict=True):
        out[key] = torch.tensor([value])
        agents[key] = torch.full((n, 1), value)


class ArrayStepping:
    """TorchRL's ``_reset`` / ``_step`` built on an environment's NumPy interface
    (``reset_arrays``, ``step_arrays``, ``n_agents`` and ``dm_env``): the values go under
    ``("agents", ...)`` with the team's done keys (:func:`fill_done`) and the task's global
    state at the root (:data:`STATE_KEY`)."""

    n_agents: int

    def global_state(self) -> np.ndarray:
        """The task's global state now (float32; entries ``self.state_layout``): what
        ``reset()`` / ``step()`` put under ``"state"``
        (:func:`usvauv_mj.suite.global_state.global_state`).

        Raises:
            RuntimeError: no episode yet (call ``reset()`` first).
        """
        return task_global_state(self.dm_env)

    def _agents(self, obs: np.ndarray, servicing: np.ndarray) -> TensorDict:
        return TensorDict({"observation": torch.from_numpy(obs),
                           "servicing": torch.from_numpy(servicing)[:, None]},
                          batch_size=[self.n_agents])

    def _out(self, agents: TensorDict, last: bool, term: bool) -> TensorDict:
        out = {"agents": agents, STATE_KEY: torch.from_numpy(self.global_state())}
        fill_done(out, agents, self.n_agents, last, term)
        return TensorDict(out, batch_size=[])

    def _reset(self, tensordict=None, **kwargs) -> TensorDict:
        return self._out(self._agents(*self.reset_arrays()), False, False)

    def _step(self, tensordict) -> TensorDict:
        obs, servicing, reward, last, term = self.step_arrays(
            tensordict["agents", "action"].detach().cpu().numpy())
        agents = self._agents(obs, servicing)
        agents["reward"] = torch.from_numpy(reward)[:, None]
        return self._out(agents, last, term)


class UsvAuvEnv(ArrayStepping, EnvBase):
    """TorchRL view of ``usv_auv/data_collection`` (MARL conventions of TorchRL/BenchMARL).

    ==============================  ======  ==================================================
    key                             shape   meaning
    ==============================  ======  ==================================================
    ("agents", "observation")       (N, D)  per-AUV ``state`` (eq. 21 + navigation) or ``team``
                                            (N-independent, :mod:`~usvauv_mj.suite.observations`)
    ("agents", "servicing")         (N, 1)  1 while the AUV hovers uploading (action unused)
    "state"                         (S,)    the task's global state (true positions and
                                            velocities, targets, uploads, buffers: a
                                            centralised critic's input,
                                            :mod:`~usvauv_mj.suite.global_state`)
    ("agents", "action")            (N, 2)  [v_norm, theta_norm] in [-1, 1] (``target`` frame:
                                            theta relative to the target's bearing)
    ("agents", "reward")            (N, 1)  the task's per-AUV reward, raw
    done / terminated / truncated   (1,)    the team's episode end; time limit = truncated,
                                            a failure (discount 0) = terminated
    ("agents", done / terminated /  (N, 1)  the same, per agent (what ``TD3Loss`` & co. and
    truncated)                              BenchMARL read with the ``agents`` group)
    ==============================  ======  ==================================================

    ``env.observation_layout`` and ``env.state_layout`` name every entry of the observation
    row and of the state (:class:`~usvauv_mj.features.Layout`).

    Args:
        n_auvs: AUVs (agents), 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: USV planner.
        seed: seed of the task's random state (``set_seed`` reseeds it).
        dm_env: an existing dm_control environment to wrap instead of building one.
        observation: the task observation the agents see: ``state`` or ``team``.
        action_frame: ``absolute`` (eq. 22) or ``target``
            (:func:`usvauv_mj.suite.actions.from_target_frame`).
        **task_kwargs: other ``TaskConfig`` fields (e.g. ``episode_steps``, ``reward``,
            ``sea_overrides``, ``sea_ranges``).

    The first environment of a process sets torch to one thread unless the user chose
    (:func:`usvauv_mj.threads.configure_torch_threads`: ``USVAUV_MJ_TORCH_THREADS``,
    ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS``, :func:`usvauv_mj.threads.set_torch_threads`).

    Raises:
        ValueError: a bad task configuration, observation or action frame, or a ``dm_env``
            whose observation dict leaves ``observation`` out.
    """

    batch_locked = True

    def __init__(self, n_auvs: int = 2, sea: str | SeaConfig = "extreme",
                 usv_planner: str = "fim", seed: int = 0, dm_env=None,
                 observation: str = "state", action_frame: str = "absolute",
                 **task_kwargs) -> None:
        configure_torch_threads(once=True)
        check_observation(observation, OBSERVATIONS)
        check_action_frame(action_frame)
        if dm_env is not None:
            check_dm_observation(dm_env, observation)
        super().__init__(device="cpu", batch_size=torch.Size([]))
        self.dm_env = (dm_env if dm_env is not None
                       else make_dm_env(n_auvs, sea, usv_planner, seed, **task_kwargs))
        n = self.dm_env.task.config.n_auvs
        self.observation_key, self.action_frame = observation, action_frame
        self._last_obs = None
        self._running = False  # an episode to step: set by _reset, cleared at its end
        self.observation_layout: Layout = self.task.observation_layout(observation)
        """The entries of one agent's observation row (names, units, slices)."""
        self.state_layout: Layout = self.task.state_layout()
        """The entries of the ``"state"`` key."""
        d = len(self.observation_layout)
        self.n_agents, self.obs_dim = n, d
        self.observation_spec = Composite(
            agents=Composite(
                observation=Unbounded(shape=(n, d), dtype=torch.float32),
                servicing=Unbounded(shape=(n, 1), dtype=torch.float32),
                shape=(n,)),
            **{STATE_KEY: state_spec(self.state_layout)})
        self.action_spec = Composite(agents=Composite(
            action=Bounded(-1.0, 1.0, shape=(n, 2), dtype=torch.float32), shape=(n,)))
        self.reward_spec = Composite(agents=Composite(
            reward=Unbounded(shape=(n, 1), dtype=torch.float32), shape=(n,)))
        self.done_spec = team_done_spec(n)
        self._seed = seed

    @property
    def task(self):
        """The dm_control task (metrics, failure reason, reward terms)."""
        return self.dm_env.task

    def _obs_arrays(self, ts) -> tuple[np.ndarray, np.ndarray]:
        o = ts.observation
        # plain attributes set past nn.Module's and EnvBase's __setattr__ (which would only
        # check that they are no parameter, module, buffer or spec): this runs every step
        _set_plain(self, "_last_obs", o)
        return (np.asarray(o[self.observation_key], dtype=np.float32),
                np.asarray(o["servicing"], dtype=np.float32))

    def reset_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``reset`` without TensorDicts: the observation (N, D) and ``servicing`` (N,),
        float32, the values ``reset()`` puts under ``("agents", ...)``."""
        out = self._obs_arrays(self.dm_env.reset())
        _set_plain(self, "_running", True)
        return out

    def step_arrays(self, action) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, bool]:
        """``step`` without TensorDicts (what a collector that keeps NumPy batches calls).

        Args:
            action: (N, 2) in [-1, 1], as ``("agents", "action")``.

        Returns:
            (observation (N, D), servicing (N,), reward (N,), done, terminated): the values
            ``step()`` gives under ``("next", "agents", ...)`` (float32) and ``("next",
            "done")`` / ``("next", "terminated")``.

        Raises:
            ValueError: no episode is running (call ``reset``), or an action that is not
                finite or outside [-1, 1] (refused, as every interface does: clip
                exploration noise in the agent).
        """
        check_episode_running(self._running)
        if self.action_frame == "absolute":
            a = action  # the task checks it first, with check_action too
        else:
            a = to_task_action(check_action(action, self.n_agents), self.action_frame,
                               self._last_obs)
        ts = self.dm_env.step(a)
        obs, servicing = self._obs_arrays(ts)
        last = bool(ts.last())
        _set_plain(self, "_running", not last)
        return (obs, servicing, np.asarray(ts.reward, dtype=np.float32), last,
                last and float(ts.discount) == 0.0)

    def _set_seed(self, seed: int | None) -> None:
        reseed(self.dm_env, seed)
        self._seed = seed

    def close(self, *, raise_if_closed: bool = True) -> None:
        close_dm_env(self.dm_env)
        super().close(raise_if_closed=raise_if_closed)
