"""The RL action of the data-collection task, paper eq. 22: ``[v_norm, theta_norm]`` per AUV.

The action is the task's interface to a learner; the autopilots below it take speeds and
headings (:meth:`usvauv_mj.control.autopilot.Autopilot.track`).
"""

from __future__ import annotations

import math

import numpy as np

from usvauv_mj.control.autopilot import CRUISE_SPEED_MAX_M_S

__all__ = ["V_MAX_M_S", "V_MIN_M_S", "ACTION_FRAMES", "action_to_command", "check_action",
           "from_target_frame", "to_target_frame"]

#: How a learner's heading action is expressed: ``absolute`` = eq. 22 (theta = pi theta_norm,
#: world frame); ``target`` = relative to the bearing of the AUV's target from its estimated
#: position (theta = beta + pi delta_norm), so that [1, 0] is the greedy policy.
ACTION_FRAMES = ("absolute", "target")

#: Fastest commanded speed (m/s): the BlueROV2 model's cruise limit
#: (:data:`usvauv_mj.control.autopilot.CRUISE_SPEED_MAX_M_S`, measured).
V_MAX_M_S = CRUISE_SPEED_MAX_M_S
#: Slowest commanded speed: the action range maps linearly onto [V_MIN, V_MAX] (paper eq. 22).
#: The paper's AUVs always move (its Table III: ~1.35 km per AUV per 1000 s episode) but its
#: text gives no [V_min, V_max]; 0.436 m/s = 0.8 x 1.2/2.2 keeps the ratio of the 1.2-2.2 m/s
#: kinematic range this project's first README attributed to it (unverified against the paper).
#: What matters is V_min > 0: with V_min = 0 a learner can stop, and a stopped AUV's heading
#: earns nothing, so the heading gradient vanishes (measured; docs/task.md, "Reward").
V_MIN_M_S = V_MAX_M_S * 1.2 / 2.2


def action_to_command(action, v_min: float = V_MIN_M_S, v_max: float = V_MAX_M_S):
    """Paper eq. 22: ``[v_norm, theta_norm]`` in [-1, 1]^2 -> (speed (m/s), heading (rad)).

    ``v = V_min + (v_norm + 1)(V_max - V_min)/2`` and ``theta = pi * theta_norm``.
    """
    a = np.asarray(action, dtype=np.float64)
    speed = v_min + (a[..., 0] + 1.0) * 0.5 * (v_max - v_min)
    return speed, math.pi * a[..., 1]


def check_action(action, n_auvs: int) -> np.ndarray:
    """The action as a float (N, 2) array in [-1, 1].

    Raises:
        ValueError: another shape, NaN/inf, or a value outside [-1, 1] (the spec is enforced:
            clip exploration noise in the agent).
        TypeError: not an array of numbers.
    """
    try:
        a = np.asarray(action, dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise TypeError(f"action must be an array of numbers of shape ({n_auvs}, 2), got "
                        f"{action!r} ({exc})") from None
    if a.shape != (n_auvs, 2):
        raise ValueError(f"action must have shape ({n_auvs}, 2), got {a.shape}")
    # one reduction for the common case: max |a| is NaN if any entry is NaN, inf if any is
    # inf, and <= 1 when nothing needs clipping (then a copy is what np.clip would return)
    peak = float(np.abs(a).max()) if a.size else 0.0
    if peak <= 1.0:
        return a.copy()
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action contains NaN or inf: {a.tolist()}")
    if np.any(np.abs(a) > 1.0 + 1e-9):
        raise ValueError(f"action outside [-1, 1]: {a.tolist()}")
    return np.clip(a, -1.0, 1.0)


def from_target_frame(action, position_xy, target_xy) -> np.ndarray:
    """A target-frame action ``[v_norm, delta_norm]`` (N, 2) -> the eq. 22 action (N, 2).

    ``theta = beta + pi delta_norm`` with ``beta`` the bearing from the estimated position to
    the target, wrapped into [-pi, pi); the speed part is unchanged. ``[1, 0]`` is the
    greedy policy (:class:`usvauv_mj.policies.GreedyPolicy`).
    """
    from usvauv_mj.suite.observations import target_bearing

    a = np.array(action, dtype=np.float64)
    beta = target_bearing(np.asarray(position_xy)[:, :2], target_xy)
    a[:, 1] = (beta / math.pi + a[:, 1] + 1.0) % 2.0 - 1.0
    return a


def to_target_frame(action, position_xy, target_xy) -> np.ndarray:
    """The inverse of :func:`from_target_frame` (delta wrapped into [-1, 1))."""
    from usvauv_mj.suite.observations import target_bearing

    a = np.array(action, dtype=np.float64)
    beta = target_bearing(np.asarray(position_xy)[:, :2], target_xy)
    a[:, 1] = (a[:, 1] - beta / math.pi + 1.0) % 2.0 - 1.0
    return a
