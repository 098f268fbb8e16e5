"""What the wrappers share: building the dm_control environment and reseeding its task."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from usvauv_mj.hydro.seas import SeaConfig

__all__ = ["make_dm_env", "reseed", "close_dm_env", "render_rgb", "RENDER_MODES",
           "NO_EPISODE", "check_episode_running", "check_action_frame", "to_task_action",
           "check_dm_observation", "task_global_state"]

NO_EPISODE = ("step() with no episode running (the last one ended, or reset() was never "
              "called); call reset() first")
"""What every wrapper's ``step`` says when there is no episode to step (a ``ValueError``):
the dm_control environment underneath would start a new episode silently instead."""


def check_episode_running(running: bool) -> None:
    """Raises ``ValueError(NO_EPISODE)`` unless an episode is running."""
    if not running:
        raise ValueError(NO_EPISODE)

RENDER_MODES: tuple[str, ...] = ("rgb_array",)
"""Render modes the wrappers accept: ``rgb_array`` returns
``usvauv_mj.rendering.video.render_frame(env)`` (needs a GL backend: ``MUJOCO_GL=egl`` or
``osmesa``, set before anything imports dm_control)."""


def make_dm_env(n_auvs: int = 2, sea: str | SeaConfig = "extreme", usv_planner: str = "fim",
                seed: int | None = 0, **task_kwargs):
    """``suite.load("usv_auv", "data_collection", ...)`` with a task seeded by ``seed``.

    Args:
        n_auvs: AUVs, 1..4.
        sea: a preset name (``ideal``, ``tide``, ``extreme``) or a
            :class:`~usvauv_mj.hydro.seas.SeaConfig`; ``sea_overrides`` / ``sea_ranges`` /
            ``reward`` pass through to ``TaskConfig`` with the other task keywords.
        usv_planner: USV planner.
        seed: seed of the task's ``RandomState`` (``None``: fresh entropy).
        **task_kwargs: other ``TaskConfig`` fields, e.g. ``sea_overrides``, ``sea_ranges``,
            ``reward``, ``episode_steps`` (``random`` is refused: use ``seed``).

    Raises:
        ValueError: a bad configuration (the task's own message), or ``random`` given.
    """
    from usvauv_mj import suite

    if "random" in task_kwargs:
        raise ValueError("pass seed=..., not random=..., to the wrappers")
    return suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, random=np.random.RandomState(seed),
        **task_kwargs))


def reseed(dm_env, seed: int | None) -> None:
    """Gives the task a fresh ``RandomState(seed)``: the next reset draws from it."""
    # the task's public reseed takes an int or a RandomState (None: fresh entropy)
    dm_env.task.reseed(np.random.RandomState(None) if seed is None else seed)


def check_render_mode(render_mode: str | None) -> None:
    """Raises ``ValueError`` for a render mode the wrappers do not serve."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode = {render_mode!r}; expected None or one of "
                         f"{', '.join(RENDER_MODES)}")


def render_rgb(dm_env, render_mode: str | None, render_kwargs: dict):
    """The frame a wrapper's ``render()`` returns: (H, W, 3) uint8 for ``rgb_array``, else
    ``None`` (``render_kwargs``: ``camera``, ``height``, ``width``, ``overlay`` of
    ``render_frame``)."""
    if render_mode != "rgb_array":
        return None
    from usvauv_mj.rendering.video import render_frame

    return render_frame(dm_env, **render_kwargs)


def close_dm_env(dm_env) -> None:
    """Releases the environment's native hydrodynamics registration (idempotent)."""
    hydro = getattr(dm_env.physics, "hydro", None)
    if hydro is not None and not hydro.closed:
        hydro.close()


def check_action_frame(action_frame) -> str:
    """Returns ``action_frame`` if it is one of ``usvauv_mj.suite.actions.ACTION_FRAMES``.

    Raises:
        ValueError: anything else, naming the value and the choices.
    """
    from usvauv_mj.suite.actions import ACTION_FRAMES

    if not isinstance(action_frame, str) or action_frame not in ACTION_FRAMES:
        raise ValueError(f"action_frame = {action_frame!r}; expected one of "
                         f"{', '.join(repr(f) for f in ACTION_FRAMES)}")
    return action_frame


def to_task_action(action: np.ndarray, action_frame: str, last_observation) -> np.ndarray:
    """The task's (eq. 22) action of an (N, 2) action given in ``action_frame``: ``target``
    turns the heading relative to each AUV's target bearing, read from the last observation
    (:func:`usvauv_mj.suite.actions.from_target_frame`); ``absolute`` is unchanged."""
    if action_frame != "target":
        return action
    from usvauv_mj.suite.actions import from_target_frame

    o = last_observation
    return from_target_frame(action, o["position_estimate"], o["target_position"])


def check_dm_observation(dm_env, observation: str) -> None:
    """Raises ``ValueError`` if ``dm_env``'s observation dict leaves ``observation`` out
    (``TaskConfig.observation`` set to the other kind)."""
    keep = getattr(dm_env.task.config, "observation", None)
    if keep is not None and keep != observation:
        raise ValueError(f"observation = {observation!r}, but the task was built with "
                         f"observation = {keep!r}, which leaves {observation!r} out of its "
                         "observation dict")


def task_global_state(dm_env) -> np.ndarray:
    """The task's global state (float32) now: ``dm_env.task.global_state(dm_env.physics)``
    (:func:`usvauv_mj.suite.global_state.global_state`).

    Raises:
        RuntimeError: no episode yet (call ``reset()`` first).
    """
    return dm_env.task.global_state(dm_env.physics).astype(np.float32)
