"""A PettingZoo ``ParallelEnv`` of the data-collection task: ``usvauv_mj.wrappers.parallel_env``
(and its AEC form, ``usvauv_mj.wrappers.aec_env``).

Agents ``auv0`` ... ``auv{N-1}``. Per agent: observation ``Box(-inf, inf, (D,))`` float32,
the task's ``state`` row of that AUV (D = 14 + 2(N-1)) or its ``team`` row
(``observation="team"``, D = 32), action ``Box(-1, 1, (2,))`` float32 (``[v_norm,
theta_norm]``; ``action_frame="target"``: theta relative to the target's bearing), its own
reward, termination and truncation. The team ends together (one task): a failure terminates
every agent, the time limit truncates every agent, and then ``agents`` is empty until the
next ``reset``. ``infos[agent]`` carries ``servicing`` (1.0 while the AUV hovers uploading:
its action is unused) and ``reward_terms``; on the last step also ``metrics`` and
``failure``. ``state()`` is the task's global state (``state_space``, ``state_layout``) for
centralised critics.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.suite.observations import OBSERVATIONS, Layout, check_observation
from usvauv_mj.threads import configure_torch_threads
from usvauv_mj.wrappers.common import (
    RENDER_MODES,
    check_action_frame,
    check_episode_running,
    check_render_mode,
    close_dm_env,
    make_dm_env,
    render_rgb,
    reseed,
    task_global_state,
    to_task_action,
)

__all__ = ["DataCollectionParallelEnv"]


class DataCollectionParallelEnv(ParallelEnv):
    """N AUVs as PettingZoo agents (see the module docstring).

    Args:
        n_auvs: AUVs, 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: USV planner.
        seed: seed of the task's random state until ``reset(seed=...)`` gives another.
        observation: what each agent observes: ``state`` or ``team``.
        action_frame: ``absolute`` (eq. 22) or ``target``
            (:func:`usvauv_mj.suite.actions.from_target_frame`).
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        render_kwargs: ``camera``, ``height``, ``width``, ``overlay`` of
            ``usvauv_mj.rendering.video.render_frame``.
        **task_kwargs: other ``TaskConfig`` fields (``sea_overrides``, ``sea_ranges``,
            ``reward`` ...).

    If torch is already imported, the first environment of the process sets it to one
    thread (:func:`usvauv_mj.threads.configure_torch_threads`).

    Raises:
        ValueError: a bad task configuration, observation, action frame or render mode.
    """

    metadata = {"name": "usvauv_mj_data_collection_v0", "render_modes": list(RENDER_MODES),
                "is_parallelizable": True, "render_fps": 1}

    def __init__(self, n_auvs: int = 2, sea: str | SeaConfig = "extreme",
                 usv_planner: str = "fim", seed: int | None = None,
                 render_mode: str | None = None, render_kwargs: dict | None = None,
                 observation: str = "state", action_frame: str = "absolute",
                 **task_kwargs) -> None:
        configure_torch_threads(once=True)  # only if torch is imported; never imports it
        check_render_mode(render_mode)
        self.observation_kind = check_observation(observation, OBSERVATIONS)
        self.action_frame = check_action_frame(action_frame)
        self.render_kwargs = dict(render_kwargs or {})
        self.render_mode = render_mode
        self.dm_env = make_dm_env(n_auvs, sea, usv_planner, seed, **task_kwargs)
        self.n_auvs = int(self.dm_env.task.n)
        self.possible_agents = [f"auv{k}" for k in range(self.n_auvs)]
        self.agents: list[str] = []
        self._last_obs = None
        self.observation_layout: Layout = self.task.observation_layout(observation)
        """Each agent's observation entries, index by index (names, units, slices)."""
        self.state_layout: Layout = self.task.state_layout()
        """The entries of :meth:`state`."""
        self.state_space = spaces.Box(-np.inf, np.inf, (len(self.state_layout),), np.float32)
        """The space of :meth:`state`."""
        d = len(self.observation_layout)
        self._observation_spaces = {a: spaces.Box(-np.inf, np.inf, (d,), np.float32)
                                    for a in self.possible_agents}
        self._action_spaces = {a: spaces.Box(-1.0, 1.0, (2,), np.float32)
                               for a in self.possible_agents}

    @property
    def task(self):
        """The dm_control task (metrics, failure reason, reward terms)."""
        return self.dm_env.task

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    def state(self) -> np.ndarray:
        """The task's global state now (float32, :attr:`state_space`; entries
        :attr:`state_layout`): true positions and velocities of every vehicle, targets,
        uploads and buffers (:func:`usvauv_mj.suite.global_state.global_state`), for a
        centralised critic.

        Raises:
            RuntimeError: no episode yet (call ``reset()`` first).
        """
        return task_global_state(self.dm_env)

    def _split(self, ts):
        self._last_obs = ts.observation
        state = np.asarray(ts.observation[self.observation_kind], dtype=np.float32)
        serv = ts.observation["servicing"]
        obs = {a: state[k] for k, a in enumerate(self.possible_agents)}
        infos = {a: {"servicing": float(serv[k])} for k, a in enumerate(self.possible_agents)}
        terms = self.task.last_reward_terms if not ts.first() else {}
        for name, v in (terms or {}).items():
            v = np.broadcast_to(np.asarray(v, float).reshape(-1), (self.n_auvs,))
            for k, a in enumerate(self.possible_agents):
                infos[a].setdefault("reward_terms", {})[name] = float(v[k])
        return obs, infos

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Starts an episode; ``seed`` reseeds the task (the same seed, the same episode)."""
        if seed is not None:
            reseed(self.dm_env, seed)
        ts = self.dm_env.reset()
        self.agents = list(self.possible_agents)
        return self._split(ts)

    def step(self, actions: dict):
        """One 1 s control step for the whole team.

        Raises:
            ValueError: the episode is over (call ``reset``), an agent's action is missing or
                unknown, or an action is not 2 finite numbers in [-1, 1].
        """
        check_episode_running(bool(self.agents))
        unknown = set(actions) - set(self.agents)
        missing = set(self.agents) - set(actions)
        if unknown or missing:
            raise ValueError(f"actions for {sorted(actions)}; expected exactly "
                             f"{self.agents}")
        rows = []
        for k in self.possible_agents:
            a_k = np.asarray(actions[k], dtype=np.float64)
            if a_k.shape != (2,):
                raise ValueError(f"action of {k} has shape {a_k.shape}; expected (2,) = "
                                 "[v_norm, theta_norm]")
            rows.append(a_k)
        a = np.stack(rows)
        if self.action_frame == "target":
            from usvauv_mj.suite.actions import check_action

            a = to_task_action(check_action(a, self.n_auvs), "target", self._last_obs)
        ts = self.dm_env.step(a)
        obs, infos = self._split(ts)
        reward = np.asarray(ts.reward, float).reshape(-1)
        rewards = {k: float(reward[i]) for i, k in enumerate(self.possible_agents)}
        last = bool(ts.last())
        term = last and float(ts.discount) == 0.0
        terminations = dict.fromkeys(self.possible_agents, term)
        truncations = dict.fromkeys(self.possible_agents, last and not term)
        if last:
            metrics = dict(self.task.episode_metrics())
            for k in self.possible_agents:
                infos[k]["metrics"] = metrics
                infos[k]["failure"] = self.task.failure or None
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self):
        """The current frame, (H, W, 3) uint8, for ``render_mode="rgb_array"``; else None."""
        return render_rgb(self.dm_env, self.render_mode, self.render_kwargs)

    def close(self) -> None:
        close_dm_env(self.dm_env)

