"""A single-AUV Gymnasium environment: ``gymnasium.make("usvauv_mj/DataCollection-v0")``.

=============  =================================  ============================================
what           space                              meaning
=============  =================================  ============================================
observation    ``Box(-inf, inf, (14,))`` float32  the task's ``state`` of the one AUV (eq. 21 +
                                                  navigation; index by index:
                                                  ``usvauv_mj.suite.observations``)
action         ``Box(-1, 1, (2,))`` float32       ``[v_norm, theta_norm]`` (eq. 22)
reward         float                              the AUV's reward (eq. 24 with the default
                                                  changes of ``RewardWeights``; terms in
                                                  ``info``)
terminated     bool                               a failure: left the water or the area by
                                                  > 50 m, or a diverged simulation
truncated      bool                               the time limit (``episode_steps``, 1000)
=============  =================================  ============================================

``info`` carries ``reward_terms`` (they sum to the reward), ``servicing`` (1.0 while the AUV
hovers uploading: its action is unused) and, on the last step, ``metrics``
(``task.episode_metrics()``) and ``failure`` (the reason, or ``None``).
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.suite.usv_auv import state_dim
from usvauv_mj.threads import configure_torch_threads
from usvauv_mj.wrappers.common import (
    RENDER_MODES,
    check_episode_running,
    check_render_mode,
    close_dm_env,
    make_dm_env,
    render_rgb,
    reseed,
)

__all__ = ["DataCollectionEnv"]


class DataCollectionEnv(gymnasium.Env):
    """One AUV, the USV and its planner, in a chosen sea (see the module docstring).

    Args:
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: ``fim``, ``fixed_origin``, ``fixed_center`` or ``external``.
        seed: seed of the task's random state until ``reset(seed=...)`` gives another.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the frame).
        render_kwargs: ``camera`` (default ``overview``), ``height``, ``width``, ``overlay``
            of ``usvauv_mj.rendering.video.render_frame``.
        **task_kwargs: other ``TaskConfig`` fields (``sea_overrides``, ``sea_ranges``,
            ``reward`` ...; ``n_auvs``, if given, must be 1).

    If torch is already imported (a torch learner such as Stable-Baselines3), the first
    environment of the process sets it to one thread
    (:func:`usvauv_mj.threads.configure_torch_threads`).

    Raises:
        ValueError: a bad task configuration, ``n_auvs`` != 1 or a render mode.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1}

    def __init__(self, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                 seed: int | None = None, render_mode: str | None = None,
                 render_kwargs: dict | None = None, **task_kwargs) -> None:
        configure_torch_threads(once=True)  # only if torch is imported; never imports it
        check_render_mode(render_mode)
        self.render_kwargs = dict(render_kwargs or {})
        n = task_kwargs.pop("n_auvs", 1)
        if n != 1:
            raise ValueError(f"n_auvs = {n!r}; the Gymnasium environment has one AUV (for N "
                             "AUVs use usvauv_mj.wrappers.parallel_env or torchrl_env)")
        self.render_mode = render_mode
        self.dm_env = make_dm_env(1, sea, usv_planner, seed, **task_kwargs)
        self._running = False  # an episode to step: set by reset, cleared at its end
        self.observation_space = spaces.Box(-np.inf, np.inf, (state_dim(1),), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    @property
    def task(self):
        """The dm_control task (metrics, failure reason, reward terms)."""
        return self.dm_env.task

    def _obs(self, ts) -> np.ndarray:
        return np.asarray(ts.observation["state"][0], dtype=np.float32)

    def _info(self, ts) -> dict:
        info = {"servicing": float(ts.observation["servicing"][0])}
        terms = getattr(self.task, "last_reward_terms", None)
        if terms and not ts.first():
            info["reward_terms"] = {k: float(np.asarray(v).reshape(-1)[0])
                                    for k, v in terms.items()}
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode; ``seed`` reseeds the task (the same seed, the same episode)."""
        super().reset(seed=seed)
        if seed is not None:
            reseed(self.dm_env, seed)
        ts = self.dm_env.reset()
        self._running = True
        return self._obs(ts), self._info(ts)

    def step(self, action):
        """One 1 s control step.

        Raises:
            ValueError: no episode is running (it ended: call ``reset``), or the action is
                not 2 finite numbers in [-1, 1].
        """
        check_episode_running(self._running)
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action shape {a.shape}; expected (2,) = [v_norm, theta_norm]")
        ts = self.dm_env.step(a[None, :])
        last = bool(ts.last())
        self._running = not last
        terminated = last and float(ts.discount) == 0.0
        info = self._info(ts)
        if last:
            info["metrics"] = dict(self.task.episode_metrics())
            info["failure"] = self.task.failure or None
        return (self._obs(ts), float(np.asarray(ts.reward).reshape(-1)[0]), terminated,
                last and not terminated, info)

    def render(self):
        """The current frame, (H, W, 3) uint8, for ``render_mode="rgb_array"``; else None."""
        return render_rgb(self.dm_env, self.render_mode, self.render_kwargs)

    def close(self) -> None:
        close_dm_env(self.dm_env)
