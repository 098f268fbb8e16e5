"""The global state of the data-collection task: one vector for a centralised critic.

MAPPO, MADDPG, QMIX and their kin train a critic (or a mixer) on the state of the whole task
while each actor sees only its own observation. :func:`global_state` is that state, and the
one source of PettingZoo's ``state()`` / ``state_space`` and TorchRL's ``state`` key
(:mod:`usvauv_mj.wrappers`). It is built from what the simulator knows, *true* positions and
velocities included (privileged information: a critic used only in training may read it; an
actor should not), plus what the task has decided (targets, uploads, buffers).

Layout (:func:`state_layout`, with names and units; the docs' table is generated from it):

=========================  ========  =====================================================
block                      width     entries
=========================  ========  =====================================================
task                       2         ``time_fraction`` (step / episode_steps),
                                     ``rho_overflow`` (fraction of full buffers)
``auv{k}_`` per AUV        13        true x, y (/ ||b||), z (/ D), velocity x, y (/ V_max),
                                     cos/sin true heading, target node minus true position
                                     (/ ||b||), USBL/EKF estimate error x, y (m),
                                     ``servicing``, ``upload_left`` (min)
``usv_``                   10        true x, y (/ ||b||), velocity x, y (/ 2.5 m/s), roll,
                                     pitch (rad), cos/sin yaw, waypoint minus true position
                                     (/ ||b||)
``node{j}_`` per node      5         x, y (/ ||b||), buffer fill (/ capacity), data rate
                                     (/ the largest rate), ``targeted``
=========================  ========  =====================================================

Width ``2 + 13 N + 10 + 5 n_nodes`` (188 for N = 2 and the 30 nodes of the paper). Computing
it draws nothing from the task's random state and changes nothing: an episode is the same
whether or not its state is read. It is one compiled pass (numba), beside the NumPy code it
equals (:func:`global_state_reference`, the tests' oracle), so that the TorchRL environment,
which fills it at every step, pays next to nothing for it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from usvauv_mj.control.allocation import USV_CRUISE_SPEED_M_S
from usvauv_mj.domain import DOMAIN, MAX_AUVS
from usvauv_mj.features import Feature, Layout
from usvauv_mj.suite.actions import V_MAX_M_S

__all__ = ["STATE_TASK", "STATE_AUV", "STATE_USV", "STATE_NODE", "state_dim",
           "state_layout", "global_state", "global_state_reference"]

#: The task-wide entries, first in the vector.
STATE_TASK: tuple[Feature, ...] = (
    Feature("time_fraction", "-", "control steps so far over episode_steps (0 at reset, 1 at "
            "the time limit)"),
    Feature("rho_overflow", "-", "fraction of the sensor nodes whose buffer is full"),
)

#: One AUV's entries (``auv{k}_`` + name), AUVs in index order.
STATE_AUV: tuple[Feature, ...] = (
    Feature("x", "m / ||b||", "true x of the AUV"),
    Feature("y", "m / ||b||", "true y of the AUV"),
    Feature("z", "m / D", "true z of the AUV (z up, 0 at the surface; D = 120 m, the water "
            "depth: -1 is the seabed)"),
    Feature("vx", "m/s / V_max", "true velocity over ground, x"),
    Feature("vy", "m/s / V_max", "true velocity over ground, y"),
    Feature("cos_heading", "-", "cos of the true heading (rad, from +x counter-clockwise)"),
    Feature("sin_heading", "-", "sin of the true heading"),
    Feature("target_dx", "m / ||b||", "x of the AUV's target node minus the AUV's true x "
            "(0 without a target)"),
    Feature("target_dy", "m / ||b||", "y of the same"),
    Feature("est_err_x", "m", "the USBL/EKF estimate of x (what the AUV's observation uses) "
            "minus the true x"),
    Feature("est_err_y", "m", "the same, y"),
    Feature("servicing", "-", "1 while the AUV hovers over its target uploading"),
    Feature("upload_left", "min", "upload time left (0 when not uploading)"),
)

#: The USV's entries (``usv_`` + name).
STATE_USV: tuple[Feature, ...] = (
    Feature("x", "m / ||b||", "true x of the USV"),
    Feature("y", "m / ||b||", "true y of the USV"),
    Feature("vx", "m/s / 2.5 m/s", "true velocity over ground, x, over the USV's cruise "
            "speed"),
    Feature("vy", "m/s / 2.5 m/s", "the same, y"),
    Feature("roll", "rad", "true roll (ZYX), what tilts the USBL array"),
    Feature("pitch", "rad", "true pitch (ZYX)"),
    Feature("cos_yaw", "-", "cos of the true yaw"),
    Feature("sin_yaw", "-", "sin of the true yaw"),
    Feature("waypoint_dx", "m / ||b||", "x of the planner's current waypoint minus the USV's "
            "true x"),
    Feature("waypoint_dy", "m / ||b||", "y of the same"),
)

#: One sensor node's entries (``node{j}_`` + name), nodes in index order.
STATE_NODE: tuple[Feature, ...] = (
    Feature("x", "m / ||b||", "x of the node (drawn at each reset)"),
    Feature("y", "m / ||b||", "y of the node"),
    Feature("fill", "-", "buffer content over its capacity (1: full, new data is lost)"),
    Feature("rate", "-", "the node's data rate over the largest rate of the network's "
            "choices (paper Table II: 3, 5, 8, 12 units/step)"),
    Feature("targeted", "-", "1 if some AUV has the node as its target"),
)

_B_NORM = DOMAIN.diagonal_m
_DEPTH = float(DOMAIN.depth_m)


def state_dim(n_auvs: int, n_nodes: int = 30) -> int:
    """Width of the global state: ``2 + 13 N + 10 + 5 n_nodes``."""
    return (len(STATE_TASK) + len(STATE_AUV) * int(n_auvs) + len(STATE_USV)
            + len(STATE_NODE) * int(n_nodes))


def state_layout(n_auvs: int = 2, n_nodes: int = 30) -> Layout:
    """The entries of :func:`global_state`, index by index (kind ``global_state``).

    Args:
        n_auvs: AUVs, 1..4.
        n_nodes: sensor nodes (``TaskConfig.network.n_nodes``, 30 by default), >= 1.

    Raises:
        ValueError: ``n_auvs`` outside 1..4 or ``n_nodes`` < 1.
    """
    for name, v, lo, hi in (("n_auvs", n_auvs, 1, MAX_AUVS), ("n_nodes", n_nodes, 1, None)):
        if (isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo
                or (hi is not None and v > hi)):
            want = f"an integer in {lo}..{hi}" if hi is not None else f"an integer >= {lo}"
            raise ValueError(f"{name} = {v!r}; expected {want}")
    feats = list(STATE_TASK)
    for k in range(int(n_auvs)):
        feats += [Feature(f"auv{k}_{f.name}", f.unit, f"AUV {k}: {f.meaning}")
                  for f in STATE_AUV]
    feats += [Feature(f"usv_{f.name}", f.unit, f.meaning) for f in STATE_USV]
    for j in range(int(n_nodes)):
        feats += [Feature(f"node{j}_{f.name}", f.unit, f"node {j}: {f.meaning}")
                  for f in STATE_NODE]
    return Layout("global_state", feats)


def _inputs(task, physics) -> tuple:
    if getattr(task, "estimate", None) is None or getattr(task, "_metrics", None) is None:
        raise RuntimeError("the global state needs an episode: call reset() first")
    net, up = task.network, task.uploads
    d, idx = physics.data.ptr, physics.index
    wp = task.usv_waypoint
    return (d.xpos, d.xmat, d.qvel, np.asarray(idx.auv_body, np.int64),
            np.asarray(idx.auv_dof, np.int64), int(idx.usv_body), int(idx.usv_dof),
            np.ascontiguousarray(task.estimate, dtype=np.float64),
            np.asarray(net.target, np.int64), np.asarray(up.servicing, np.bool_),
            np.asarray(up.left_s, np.float64), np.asarray(net.xy, np.float64),
            np.asarray(net.buffers, np.float64), np.asarray(net.rates, np.float64),
            float(net.config.capacity_units),
            float(max(max(net.config.rates_per_step), 1e-12)),
            min(task.step_count / task.config.episode_steps, 1.0),
            wp is not None, np.zeros(2) if wp is None else np.asarray(wp, np.float64)[:2])


def global_state(task, physics) -> np.ndarray:
    """The global state vector (:func:`state_dim`,), float64, of the task now, in one
    compiled pass (:func:`global_state_reference` is the NumPy code it equals, the tests'
    oracle).

    Args:
        task: a :class:`~usvauv_mj.suite.usv_auv.DataCollection` after a reset.
        physics: its :class:`~usvauv_mj.suite.usv_auv.Physics`.

    Raises:
        RuntimeError: no episode yet (call ``reset()`` first).
    """
    args = _inputs(task, physics)
    n, m = len(args[3]), len(args[11])
    out = np.empty(state_dim(n, m))
    _state_kernel(*args, _B_NORM, _DEPTH, V_MAX_M_S, USV_CRUISE_SPEED_M_S, out)
    return out


@numba.njit(cache=True, nogil=True)
def _state_kernel(xpos, xmat, qvel, auv_body, auv_dof, usv_body, usv_dof, est, target,
                  servicing, left_s, node_xy, buffers, rates, capacity, max_rate,
                  time_fraction, has_wp, wp, b_norm, depth, v_max, v_usv,
                  out):  # pragma: no cover - compiled
    n, m = auv_body.shape[0], node_xy.shape[0]
    n_full = 0
    for j in range(m):
        if buffers[j] >= capacity:
            n_full += 1
    out[0] = time_fraction
    out[1] = n_full / m
    c = 2
    for k in range(n):
        b = auv_body[k]
        x, y, z = xpos[b, 0], xpos[b, 1], xpos[b, 2]
        yaw = math.atan2(xmat[b, 3], xmat[b, 0])
        out[c] = x / b_norm
        out[c + 1] = y / b_norm
        out[c + 2] = z / depth
        out[c + 3] = qvel[auv_dof[k]] / v_max
        out[c + 4] = qvel[auv_dof[k] + 1] / v_max
        out[c + 5] = math.cos(yaw)
        out[c + 6] = math.sin(yaw)
        t = target[k]
        if t >= 0:
            out[c + 7] = (node_xy[t, 0] - x) / b_norm
            out[c + 8] = (node_xy[t, 1] - y) / b_norm
        else:
            out[c + 7] = 0.0
            out[c + 8] = 0.0
        out[c + 9] = est[k, 0] - x
        out[c + 10] = est[k, 1] - y
        out[c + 11] = 1.0 if servicing[k] else 0.0
        out[c + 12] = left_s[k] / 60.0 if servicing[k] else 0.0
        c += 13
    ux, uy = xpos[usv_body, 0], xpos[usv_body, 1]
    out[c] = ux / b_norm
    out[c + 1] = uy / b_norm
    out[c + 2] = qvel[usv_dof] / v_usv
    out[c + 3] = qvel[usv_dof + 1] / v_usv
    r20 = min(1.0, max(-1.0, xmat[usv_body, 6]))
    out[c + 4] = math.atan2(xmat[usv_body, 7], xmat[usv_body, 8])
    out[c + 5] = -math.asin(r20)
    yaw = math.atan2(xmat[usv_body, 3], xmat[usv_body, 0])
    out[c + 6] = math.cos(yaw)
    out[c + 7] = math.sin(yaw)
    if has_wp:
        out[c + 8] = (wp[0] - ux) / b_norm
        out[c + 9] = (wp[1] - uy) / b_norm
    else:
        out[c + 8] = 0.0
        out[c + 9] = 0.0
    c += 10
    for j in range(m):
        out[c] = node_xy[j, 0] / b_norm
        out[c + 1] = node_xy[j, 1] / b_norm
        out[c + 2] = buffers[j] / capacity
        out[c + 3] = rates[j] / max_rate
        out[c + 4] = 0.0
        c += 5
    c -= 5 * m
    for k in range(n):
        if target[k] >= 0:
            out[c + 5 * target[k] + 4] = 1.0


def global_state_reference(task, physics) -> np.ndarray:
    """:func:`global_state` in NumPy, from the task's and the physics' named accessors: the
    oracle the tests hold the compiled pass to.

    Raises:
        RuntimeError: no episode yet (call ``reset()`` first).
    """
    _inputs(task, physics)  # the same refusal
    cfg, net, up = task.config, task.network, task.uploads
    true, vel, yaw = physics.auv_positions(), physics.auv_velocities(), physics.auv_yaws()
    has = net.target >= 0
    tgt = np.where(has[:, None], net.xy[np.maximum(net.target, 0)], true[:, :2])
    auv = np.column_stack([
        true[:, :2] / _B_NORM, true[:, 2] / _DEPTH, vel[:, :2] / V_MAX_M_S, np.cos(yaw),
        np.sin(yaw), (tgt - true[:, :2]) / _B_NORM, task.estimate[:, :2] - true[:, :2],
        up.servicing.astype(float), np.where(up.servicing, up.left_s, 0.0) / 60.0])
    usv_xy = physics.usv_position()[:2]
    dof = physics.index.usv_dof
    usv_v = physics.data.ptr.qvel[dof:dof + 2]
    roll, pitch, yaw_usv = physics.usv_rpy()
    wp = usv_xy if task.usv_waypoint is None else np.asarray(task.usv_waypoint, float)[:2]
    usv = np.concatenate([usv_xy / _B_NORM, usv_v / USV_CRUISE_SPEED_M_S,
                          [roll, pitch, np.cos(yaw_usv), np.sin(yaw_usv)],
                          (wp - usv_xy) / _B_NORM])
    targeted = np.zeros(len(net.xy))
    targeted[net.target[has]] = 1.0
    nodes = np.column_stack([
        net.xy / _B_NORM, net.buffers / net.config.capacity_units,
        net.rates / max(max(net.config.rates_per_step), 1e-12), targeted])
    head = [min(task.step_count / cfg.episode_steps, 1.0), net.n_full / len(net.xy)]
    return np.concatenate([head, auv.reshape(-1), usv, nodes.reshape(-1)])
