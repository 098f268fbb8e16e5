"""Gymnasium environments: one AUV (``usvauv_mj/DataCollection-v0``) and the whole team as
one agent with joint vectors (``usvauv_mj/MultiAUV-v0``), for single-agent libraries.

=============  ====================================  =========================================
what           space                                 meaning
=============  ====================================  =========================================
observation    ``Box(-inf, inf, (D,))`` float32;     the task's ``state`` (D = 14 for one AUV)
               ``MultiAUV``: ``(N D,)``              or ``team`` (D = 32) of each AUV, AUV 0
                                                     first (``env.observation_layout``)
action         ``Box(-1, 1, (2,))`` float32;         ``[v_norm, theta_norm]`` per AUV (eq. 22;
               ``MultiAUV``: ``(2 N,)``              ``action_frame="target"``: theta relative
                                                     to the target's bearing), AUV 0 first
reward         float                                 the AUV's reward; ``MultiAUV``: the sum
                                                     (or mean, ``team_reward="mean"``) of the
                                                     AUVs' rewards
terminated     bool                                  a failure: left the water or the area by
                                                     > 50 m, or a diverged simulation
truncated      bool                                  the time limit (``episode_steps``, 1000)
=============  ====================================  =========================================

``info`` carries ``reward_terms`` (they sum to the reward), ``servicing`` (1.0 while the AUV
hovers uploading: its action is unused; ``MultiAUV``: one per AUV) and, on the last step,
``metrics`` (``task.episode_metrics()``) and ``failure`` (the reason, or ``None``);
``MultiAUV`` adds ``agent_rewards`` (N,) and ``agent_reward_terms`` ({term: (N,)}).
``env.global_state()`` is the task's global state (``env.state_layout``).
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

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
from usvauv_mj.wrappers.layouts import joint_layout

__all__ = ["DataCollectionEnv", "MultiAuvEnv", "TEAM_REWARDS"]

#: How :class:`MultiAuvEnv` makes one reward of the AUVs' rewards.
TEAM_REWARDS = ("sum", "mean")


class MultiAuvEnv(gymnasium.Env):
    """N AUVs as one agent: joint observation and joint action (see the module docstring).

    Args:
        n_auvs: AUVs, 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: ``fim``, ``fixed_origin``, ``fixed_center`` or ``external``.
        seed: seed of the task's random state until ``reset(seed=...)`` gives another.
        observation: each AUV's part of the observation: ``state`` or ``team``.
        action_frame: ``absolute`` (eq. 22) or ``target`` (theta relative to the target's
            bearing, :func:`usvauv_mj.suite.actions.from_target_frame`).
        team_reward: ``sum`` or ``mean`` of the AUVs' rewards.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        render_kwargs: ``camera`` (default ``overview``), ``height``, ``width``, ``overlay``
            of ``usvauv_mj.rendering.video.render_frame``.
        **task_kwargs: other ``TaskConfig`` fields (``sea_overrides``, ``sea_ranges``,
            ``reward``, ``episode_steps`` ...).

    If torch is already imported (a torch learner such as Stable-Baselines3), the first
    environment of the process sets it to one thread
    (:func:`usvauv_mj.threads.configure_torch_threads`).

    Raises:
        ValueError: a bad task configuration, observation, action frame, team reward or
            render mode.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1}

    def __init__(self, n_auvs: int = 2, sea: str | SeaConfig = "extreme",
                 usv_planner: str = "fim", seed: int | None = None,
                 observation: str = "state", action_frame: str = "absolute",
                 team_reward: str = "sum", render_mode: str | None = None,
                 render_kwargs: dict | None = None, **task_kwargs) -> None:
        configure_torch_threads(once=True)  # only if torch is imported; never imports it
        check_render_mode(render_mode)
        self.observation_kind = check_observation(observation, OBSERVATIONS)
        self.action_frame = check_action_frame(action_frame)
        if not isinstance(team_reward, str) or team_reward not in TEAM_REWARDS:
            raise ValueError(f"team_reward = {team_reward!r}; expected one of "
                             f"{', '.join(repr(t) for t in TEAM_REWARDS)}")
        self.team_reward = team_reward
        self.render_kwargs = dict(render_kwargs or {})
        self.render_mode = render_mode
        self.dm_env = make_dm_env(n_auvs, sea, usv_planner, seed, **task_kwargs)
        self.n_auvs = n = self.dm_env.task.n
        self._running = False  # an episode to step: set by reset, cleared at its end
        self._last_obs = None
        self.observation_layout: Layout = self._layout()
        """The observation's entries, index by index (names, units, slices)."""
        self.state_layout: Layout = self.task.state_layout()
        """The entries of :meth:`global_state`."""
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_layout),),
                                            np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2 * n,), np.float32)

    def _layout(self) -> Layout:
        return joint_layout(self.observation_kind, self.n_auvs)

    @property
    def task(self):
        """The dm_control task (metrics, failure reason, reward terms)."""
        return self.dm_env.task

    def global_state(self) -> np.ndarray:
        """The task's global state now (float32, layout :attr:`state_layout`): true
        positions and velocities of every vehicle, targets, uploads, buffers, for a critic.

        Raises:
            RuntimeError: no episode yet (call ``reset()`` first).
        """
        return task_global_state(self.dm_env)

    def _obs(self, ts) -> np.ndarray:
        self._last_obs = ts.observation
        return np.asarray(ts.observation[self.observation_kind],
                          dtype=np.float32).reshape(-1)

    def _team(self, values) -> float:
        v = np.asarray(values, float).reshape(-1)
        return float(v.sum() if self.team_reward == "sum" else v.mean())

    def _info(self, ts) -> dict:
        info = {"servicing": np.asarray(ts.observation["servicing"], float).copy()}
        terms = getattr(self.task, "last_reward_terms", None)
        if terms and not ts.first():
            per = {k: np.broadcast_to(np.asarray(v, float).reshape(-1), (self.n_auvs,)).copy()
                   for k, v in terms.items()}
            info["reward_terms"] = {k: self._team(v) for k, v in per.items()}
            info["agent_reward_terms"] = per
            info["agent_rewards"] = np.asarray(ts.reward, float).reshape(-1).copy()
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode; ``seed`` reseeds the task (the same seed, the same episode)."""
        super().reset(seed=seed)
        if seed is not None:
            reseed(self.dm_env, seed)
        ts = self.dm_env.reset()
        self._running = True
        return self._obs(ts), self._info(ts)

    def _task_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        n = self.n_auvs
        if a.shape != (2 * n,):
            raise ValueError(f"action shape {a.shape}; expected ({2 * n},) = [v_norm, "
                             "theta_norm] of each AUV, AUV 0 first")
        return a.reshape(n, 2)

    def step(self, action):
        """One 1 s control step.

        Raises:
            ValueError: no episode is running (it ended: call ``reset``), or the action is
                not the action space's shape of finite numbers in [-1, 1].
        """
        check_episode_running(self._running)
        a = self._task_action(action)
        if self.action_frame == "target":
            from usvauv_mj.suite.actions import check_action

            a = to_task_action(check_action(a, self.n_auvs), "target", self._last_obs)
        ts = self.dm_env.step(a)
        last = bool(ts.last())
        self._running = not last
        terminated = last and float(ts.discount) == 0.0
        info = self._info(ts)
        if last:
            info["metrics"] = dict(self.task.episode_metrics())
            info["failure"] = self.task.failure or None
        return self._obs(ts), self._team(ts.reward), terminated, last and not terminated, info

    def render(self):
        """The current frame, (H, W, 3) uint8, for ``render_mode="rgb_array"``; else None."""
        return render_rgb(self.dm_env, self.render_mode, self.render_kwargs)

    def close(self) -> None:
        close_dm_env(self.dm_env)


class DataCollectionEnv(MultiAuvEnv):
    """One AUV, the USV and its planner, in a chosen sea (see the module docstring).

    Args:
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: ``fim``, ``fixed_origin``, ``fixed_center`` or ``external``.
        seed: seed of the task's random state until ``reset(seed=...)`` gives another.
        observation: ``state`` (14) or ``team`` (32; its mate slots stay empty with one AUV).
        action_frame: ``absolute`` (eq. 22) or ``target``.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        render_kwargs: ``camera`` (default ``overview``), ``height``, ``width``, ``overlay``
            of ``usvauv_mj.rendering.video.render_frame``.
        **task_kwargs: other ``TaskConfig`` fields (``sea_overrides``, ``sea_ranges``,
            ``reward`` ...; ``n_auvs``, if given, must be 1: N AUVs are
            ``usvauv_mj/MultiAUV-v0``).

    If torch is already imported (a torch learner such as Stable-Baselines3), the first
    environment of the process sets it to one thread
    (:func:`usvauv_mj.threads.configure_torch_threads`).

    Raises:
        ValueError: a bad task configuration, observation, ``n_auvs`` != 1 or a render mode.
    """

    def __init__(self, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                 seed: int | None = None, render_mode: str | None = None,
                 render_kwargs: dict | None = None, observation: str = "state",
                 action_frame: str = "absolute", **task_kwargs) -> None:
        n = task_kwargs.pop("n_auvs", 1)
        if n != 1:
            raise ValueError(f"n_auvs = {n!r}; the Gymnasium environment has one AUV (for N "
                             "AUVs as one agent use gymnasium.make('usvauv_mj/MultiAUV-v0', "
                             "n_auvs=N), as N agents usvauv_mj.wrappers.parallel_env or "
                             "torchrl_env)")
        super().__init__(n_auvs=1, sea=sea, usv_planner=usv_planner, seed=seed,
                         observation=observation, action_frame=action_frame,
                         render_mode=render_mode, render_kwargs=render_kwargs, **task_kwargs)

    def _layout(self) -> Layout:
        return self.task.observation_layout(self.observation_kind)

    def _info(self, ts) -> dict:
        info = {"servicing": float(ts.observation["servicing"][0])}
        terms = getattr(self.task, "last_reward_terms", None)
        if terms and not ts.first():
            info["reward_terms"] = {k: float(np.asarray(v).reshape(-1)[0])
                                    for k, v in terms.items()}
        return info

    def _task_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action shape {a.shape}; expected (2,) = [v_norm, theta_norm]")
        return a[None, :]
