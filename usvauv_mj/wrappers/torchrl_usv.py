"""The TorchRL environment of the USV as a learning agent (TD3-R/S, TD3-R/D; paper Table V).

It has the interface of :class:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv` with one agent, the
USV, so the training stack trains it with an environment switch only. One step of this
environment is one USV decision: the action becomes a waypoint
(:func:`usvauv_mj.planning.usv_agent.action_to_waypoint`), then the data-collection task runs
one replan interval (``replan_interval_steps`` control steps, 10 s) with the AUVs driven by a
frozen AUV policy; the reward is the mean of the USV reward over those steps
(:func:`usvauv_mj.planning.usv_agent.usv_reward`). Importing this module imports torch and
torchrl.
"""

from __future__ import annotations

import numpy as np
import torch
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.planning.usv_agent import (
    OBS_DIM,
    UsvAgentConfig,
    action_to_waypoint,
    usv_observation,
    usv_reward,
)
from usvauv_mj.policies.resolve import frozen_auv_policy
from usvauv_mj.suite.actions import check_action
from usvauv_mj.suite.observations import (
    USV_OBSERVATIONS,
    Layout,
    check_observation,
    observation_layout,
)
from usvauv_mj.threads import configure_torch_threads
from usvauv_mj.wrappers.common import check_episode_running, close_dm_env, make_dm_env, reseed
from usvauv_mj.wrappers.torchrl_api import STATE_KEY, ArrayStepping, state_spec, team_done_spec

__all__ = ["UsvAgentEnv", "frozen_auv_policy"]


class UsvAgentEnv(ArrayStepping, EnvBase):
    """TorchRL view of the USV deciding its waypoints in ``usv_auv/data_collection``.

    ==============================  ======  ==================================================
    key                             shape   meaning
    ==============================  ======  ==================================================
    ("agents", "observation")       (1, D)  :func:`usvauv_mj.planning.usv_agent.usv_observation`
                                            (D = 26 for every N)
    ("agents", "servicing")         (1, 1)  always 0 (the USV never hovers to upload)
    "state"                         (S,)    the task's global state, as in ``UsvAuvEnv``
    ("agents", "action")            (1, 2)  waypoint step in [-1, 1]^2 of the reach square
    ("agents", "reward")            (1, 1)  mean R/S or R/D over the decision's steps
    done / terminated / truncated   (1,)    the task's episode end (time limit: truncated;
                                            a failure: terminated)
    ("agents", done / ...)          (1, 1)  the same, per agent
    ==============================  ======  ==================================================

    Args:
        n_auvs: AUVs, 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        seed: seed of the task's random state (``set_seed`` reseeds it).
        usv_reward: ``rs`` or ``rd``.
        auv_policy: the frozen AUV policy (:func:`frozen_auv_policy`): ``auto``, ``greedy``,
            or an actor path.
        agent: the agent's action bound and reward parameters (its ``reward`` and
            ``decision_interval_s`` are set from ``usv_reward`` and the task).
        observation: what the USV observes: ``usv`` (its own view, the only one: the AUVs'
            ``state`` and ``team`` are what the frozen AUV policy reads).
        **task_kwargs: other ``TaskConfig`` fields (``sea_overrides``, ``sea_ranges``,
            ``reward`` ...; ``usv_planner`` is refused: the environment steers the USV
            itself).

    The first environment of a process sets torch to one thread unless the user chose
    (:func:`usvauv_mj.threads.configure_torch_threads`).

    Raises:
        ValueError: a bad configuration.
    """

    batch_locked = True

    def __init__(self, n_auvs: int = 2, sea: str | SeaConfig = "extreme", seed: int = 0,
                 usv_reward: str = "rs", auv_policy: str = "auto",
                 agent: UsvAgentConfig | None = None, observation: str = "usv",
                 **task_kwargs) -> None:
        configure_torch_threads(once=True)
        check_observation(observation, USV_OBSERVATIONS)
        if "usv_planner" in task_kwargs:
            raise ValueError("usv_planner is not an option of the USV environment: the agent "
                             "steers the USV (the task runs the 'external' planner)")
        super().__init__(device="cpu", batch_size=torch.Size([]))
        self.dm_env = make_dm_env(n_auvs, sea, "external", seed, **task_kwargs)
        cfg = self.dm_env.task.config
        self.decision_steps = int(cfg.replan_interval_steps)
        base = agent if agent is not None else UsvAgentConfig()
        fields = {f: getattr(base, f) for f in base.__dataclass_fields__}
        fields.update(reward=usv_reward,
                      decision_interval_s=self.decision_steps * cfg.control_timestep_s)
        self.agent = UsvAgentConfig(**fields)
        self.auv_policy, self.auv_policy_description = frozen_auv_policy(
            auv_policy, cfg.n_auvs, seed)
        self.n_agents, self.obs_dim = 1, OBS_DIM
        self.observation_key = observation
        self.observation_layout: Layout = observation_layout(observation)
        """The entries of the observation row (names, units, slices)."""
        self.state_layout: Layout = self.task.state_layout()
        """The entries of the ``"state"`` key."""
        self.observation_spec = Composite(
            agents=Composite(
                observation=Unbounded(shape=(1, OBS_DIM), dtype=torch.float32),
                servicing=Unbounded(shape=(1, 1), dtype=torch.float32), shape=(1,)),
            **{STATE_KEY: state_spec(self.state_layout)})
        self.action_spec = Composite(agents=Composite(
            action=Bounded(-1.0, 1.0, shape=(1, 2), dtype=torch.float32), shape=(1,)))
        self.reward_spec = Composite(agents=Composite(
            reward=Unbounded(shape=(1, 1), dtype=torch.float32), shape=(1,)))
        self.done_spec = team_done_spec(1)
        self._ts = None
        self._running = False  # an episode to step: set by reset, cleared at its end
        self.last_waypoint: np.ndarray | None = None
        """The waypoint of the last decision (m)."""
        self.last_rewards: np.ndarray | None = None
        """The USV reward of each control step of the last decision."""

    @property
    def task(self):
        """The dm_control task (metrics, failure reason)."""
        return self.dm_env.task

    def _obs_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        o = usv_observation(self.task.usv_view())
        return np.asarray(o, dtype=np.float32)[None], np.zeros(1, dtype=np.float32)

    def reset_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``reset`` without TensorDicts: the observation (1, D) and ``servicing`` (1,),
        float32 (as :meth:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv.reset_arrays`)."""
        if hasattr(self.auv_policy, "reset"):
            self.auv_policy.reset()
        self._ts = self.dm_env.reset()
        self._running = True
        return self._obs_arrays()

    def step_arrays(self, action) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, bool]:
        """One decision without TensorDicts: (observation (1, D), servicing (1,), reward (1,),
        done, terminated), as :meth:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv.step_arrays`.

        Raises:
            ValueError: no episode is running (call ``reset``), or an action that is not
                finite or outside [-1, 1] (refused, as every interface does).
        """
        check_episode_running(self._running)
        a = check_action(np.asarray(action, dtype=np.float64).reshape(1, -1), 1).reshape(-1)
        task = self.task
        wp = action_to_waypoint(a, task.usv_view().gps_xy, self.agent)
        task.set_usv_waypoint(self.dm_env.physics, wp)
        self.last_waypoint = wp
        rewards = []
        ts = self._ts
        for _ in range(self.decision_steps):
            ts = self.dm_env.step(self.auv_policy(ts))
            rewards.append(usv_reward(task, self.agent))
            if ts.last():
                break
        self._ts = ts
        self.last_rewards = np.asarray(rewards)
        obs, servicing = self._obs_arrays()
        last = bool(ts.last())
        self._running = not last
        return (obs, servicing, np.array([float(np.mean(rewards))], dtype=np.float32), last,
                last and float(ts.discount) == 0.0)

    def _set_seed(self, seed: int | None) -> None:
        reseed(self.dm_env, seed)

    def close(self, *, raise_if_closed: bool = True) -> None:
        close_dm_env(self.dm_env)
        super().close(raise_if_closed=raise_if_closed)
