"""The training environments: ``usvauv_mj.wrappers.torchrl_env`` (a TorchRL ``EnvBase``
with an agents dimension) for collection, the dm_control env for validation."""

from __future__ import annotations

import os

from .config import EnvConfig

__all__ = ["make_env", "make_dm_env", "obs_dim", "hide_no_display_warning", "quiet_torchrl"]


def _task_kwargs(env_cfg: EnvConfig) -> dict:
    from usvauv_mj.suite.usv_auv import RewardWeights

    return dict(n_auvs=env_cfg.n_auvs, sea=env_cfg.sea, usv_planner=env_cfg.usv_planner,
                episode_steps=env_cfg.episode_steps, reward=RewardWeights(**env_cfg.reward),
                **env_cfg.task)


def obs_dim(env_cfg: EnvConfig) -> int:
    """Width of one agent's observation."""
    from usvauv_mj.suite.observations import team_dim
    from usvauv_mj.suite.usv_auv import state_dim

    if env_cfg.agent == "usv":
        from usvauv_mj.planning.usv_agent import OBS_DIM

        return OBS_DIM
    return team_dim() if env_cfg.observation == "team" else state_dim(env_cfg.n_auvs)


def make_dm_env(env_cfg: EnvConfig, seed: int):
    """The dm_control environment ``usv_auv/data_collection`` with its own RandomState."""
    from usvauv_mj.wrappers import make_dm_env as make

    return make(seed=seed, **_task_kwargs(env_cfg))


def __getattr__(name):  # UsvAuvEnv lives in the package; torchrl is imported on demand
    if name == "UsvAuvEnv":
        from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv

        return UsvAuvEnv
    raise AttributeError(name)


def make_env(env_cfg: EnvConfig, seed: int = 0):
    """The TorchRL environment :class:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv` (passes
    ``torchrl.envs.utils.check_env_specs``; done keys also under ``("agents", ...)``)."""
    if env_cfg.agent == "usv":  # the USV learns; the AUVs run the frozen policy inside
        from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

        kw = _task_kwargs(env_cfg)
        del kw["usv_planner"]
        return UsvAgentEnv(seed=seed, usv_reward=env_cfg.usv_reward,
                           auv_policy=env_cfg.auv_policy, **kw)
    from usvauv_mj.wrappers import torchrl_env

    return torchrl_env(seed=seed, observation=env_cfg.observation,
                       action_frame=env_cfg.action_frame, **_task_kwargs(env_cfg))


def hide_no_display_warning() -> None:
    """Hides GLFW's warning on a machine without a display (as ``usvauv-mj`` does): without
    ``MUJOCO_GL``, dm_control tries GLFW first even when nothing is rendered."""
    import usvauv_mj

    usvauv_mj.hide_no_display_warning()


def quiet_torchrl() -> None:
    """TorchRL logs at INFO unless ``RL_LOGGING_LEVEL`` says otherwise when it is first
    imported (its logger's level is set then); a script's ``main`` calls this before that."""
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")
