"""usvauv-mj: a MuJoCo simulator and research toolkit for USV-guided multi-AUV missions.

With gymnasium installed, importing the package registers ``usvauv_mj/DataCollection-v0``
(``gymnasium.make("usvauv_mj/DataCollection-v0", sea=..., usv_planner=..., seed=...)``, one
AUV) and ``usvauv_mj/MultiAUV-v0`` (``gymnasium.make("usvauv_mj/MultiAUV-v0", n_auvs=N, ...)``,
the team as one agent with joint observation and action).

Importing it prints nothing: without ``MUJOCO_GL``, dm_control tries GLFW first even when
nothing is rendered, and GLFW warns on a machine without a display; that one warning is
hidden here as the ``usvauv-mj`` command does (rendering headless needs ``MUJOCO_GL=egl`` or
``osmesa``, and the render functions say so). ``MUJOCO_GL`` itself is never set or changed.
"""

__version__ = "0.1.0"
__all__ = ["__version__", "GYMNASIUM_ID", "GYMNASIUM_MULTI_ID", "hide_no_display_warning"]

GYMNASIUM_ID = "usvauv_mj/DataCollection-v0"
"""The Gymnasium id of the single-AUV environment (:func:`usvauv_mj.wrappers.gymnasium_env`)."""

GYMNASIUM_MULTI_ID = "usvauv_mj/MultiAUV-v0"
"""The Gymnasium id of the team as one agent (:func:`usvauv_mj.wrappers.multi_auv_env`)."""


def hide_no_display_warning() -> None:
    """Ignores GLFW's "DISPLAY environment variable is missing" warning: without
    ``MUJOCO_GL``, dm_control tries GLFW first even when nothing is rendered, and GLFW warns on
    a machine without a display (the commands and the training scripts hide it; a command
    that renders says what to set, :mod:`usvauv_mj.rendering.video`)."""
    import warnings

    warnings.filterwarnings("ignore", message=r".*DISPLAY environment variable is missing")


def _hide_no_display_warning() -> None:
    """:func:`hide_no_display_warning` when the user chose no GL backend (``MUJOCO_GL``
    unset) and there is no display: it says nothing about what they asked for. With
    ``MUJOCO_GL`` set (``glfw`` included), warnings are left alone."""
    import os

    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY"):
        return
    hide_no_display_warning()


def _register_envs() -> None:
    """Registers :data:`GYMNASIUM_ID` and :data:`GYMNASIUM_MULTI_ID` with gymnasium when
    gymnasium is installed (by name: nothing of the package is imported until
    ``gymnasium.make`` builds one)."""
    import importlib.util

    if importlib.util.find_spec("gymnasium") is None:
        return
    from gymnasium.envs.registration import register, registry

    # no max_episode_steps: the task's own time limit truncates (TaskConfig.episode_steps)
    for env_id, cls in ((GYMNASIUM_ID, "DataCollectionEnv"),
                        (GYMNASIUM_MULTI_ID, "MultiAuvEnv")):
        if env_id not in registry:
            register(id=env_id, entry_point=f"usvauv_mj.wrappers.gymnasium_api:{cls}")


_hide_no_display_warning()
_register_envs()
