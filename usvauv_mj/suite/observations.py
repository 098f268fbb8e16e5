"""The per-AUV observations of the data-collection task, as pure functions.

``state`` (paper eq. 21 + navigation) lists every team-mate, so its width grows with N and a
policy trained at one N cannot run at another. ``team`` has the same own-AUV part and a fixed
number of team-mate slots (the ``k_nearest`` nearest mates *within* :data:`MATE_RANGE_M`,
nearest first, with a mask), so its width does not depend on N, and an AUV whose mates are
all far away sees exactly what a lone AUV sees: one shared policy serves N = 1..4.

Everything here is computed from *estimates* (USBL/EKF positions, DVL velocities, compass
headings): what the AUV could know.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from usvauv_mj.features import Feature, Layout

__all__ = ["OBSERVATIONS", "USV_OBSERVATIONS", "OWN_DIM", "MATE_DIM", "K_NEAREST",
           "MATE_RANGE_M", "team_dim", "own_features", "team_features", "target_bearing",
           "observe", "OWN_FEATURES", "MATE_FEATURES", "observation_layout",
           "check_observation"]

#: The per-AUV observations a learner can read: keys of the task's observation dict, and the
#: ``observation=`` choices of every AUV interface.
OBSERVATIONS = ("state", "team")
#: The observation of the USV as a learning agent
#: (:func:`usvauv_mj.planning.usv_agent.usv_observation`): the ``observation=`` choice of
#: :class:`usvauv_mj.wrappers.torchrl_usv.UsvAgentEnv`.
USV_OBSERVATIONS = ("usv",)
#: Width of the own-AUV part: relative target (2), position (2), rho (1), I_border (1),
#: velocity (2), cos/sin of heading, of the target bearing and of their difference (6).
OWN_DIM = 14
#: Width of one team-mate slot: unit vector to the mate (2), closeness (1), relative velocity
#: (2), mask (1).
MATE_DIM = 6
#: Team-mate slots of ``team``: 3 = every mate of the largest team (N = 4).
K_NEAREST = 3
#: Distance at which a mate's closeness reaches 0 (m): 5 x the 12 m range of the reward's
#: collision term (paper eq. 24), so the closeness resolves the range where the penalty lives,
#: which a position normalised by the area's 283 m diagonal hardly does (12 m is 0.042 of it).
MATE_RANGE_M = 60.0


#: The own-AUV part (:data:`OWN_DIM` entries), in order: the same in ``state`` and ``team``.
OWN_FEATURES: tuple[Feature, ...] = (
    Feature("target_dx", "m / ||b||", "x of the target node minus the AUV's estimated x"),
    Feature("target_dy", "m / ||b||", "y of the target node minus the AUV's estimated y"),
    Feature("own_x", "m / ||b||", "the AUV's USBL/EKF-estimated x"),
    Feature("own_y", "m / ||b||", "the AUV's USBL/EKF-estimated y"),
    Feature("rho_overflow", "-", "fraction of the sensor nodes whose buffer is full"),
    Feature("border", "-", "I_border: 1 if the position predicted one step ahead from the "
            "commanded speed and heading lies outside the area, else 0"),
    Feature("vx", "m/s / V_max", "the AUV's estimated velocity over ground, x (DVL/EKF)"),
    Feature("vy", "m/s / V_max", "the AUV's estimated velocity over ground, y (DVL/EKF)"),
    Feature("cos_heading", "-", "cos psi, psi the AHRS heading (rad, from +x counter-clockwise)"),
    Feature("sin_heading", "-", "sin psi"),
    Feature("cos_bearing", "-", "cos beta, beta the bearing from the AUV to its target"),
    Feature("sin_bearing", "-", "sin beta"),
    Feature("cos_rel_bearing", "-", "cos(beta - psi): the target's bearing off the heading"),
    Feature("sin_rel_bearing", "-", "sin(beta - psi)"),
)

#: One team-mate slot of ``team`` (:data:`MATE_DIM` entries), in order.
MATE_FEATURES: tuple[Feature, ...] = (
    Feature("ux", "-", "x of the unit vector from the AUV to the mate"),
    Feature("uy", "-", "y of the unit vector from the AUV to the mate"),
    Feature("closeness", "-", "1 - d / 60 m, d the estimated horizontal distance"),
    Feature("dvx", "m/s / V_max", "the mate's estimated velocity minus the AUV's, x"),
    Feature("dvy", "m/s / V_max", "the mate's estimated velocity minus the AUV's, y"),
    Feature("mask", "-", "1 if the slot holds a mate within 60 m, else 0 (and the slot is 0)"),
)


def check_observation(observation, choices: tuple[str, ...] = OBSERVATIONS) -> str:
    """Returns ``observation`` if it is one of ``choices``.

    Raises:
        ValueError: anything else, naming the value and the choices.
    """
    if not isinstance(observation, str) or observation not in choices:
        raise ValueError(f"observation = {observation!r}; expected one of "
                         f"{', '.join(repr(c) for c in choices)}")
    return observation


def observation_layout(kind: str = "state", n_auvs: int = 2,
                       k_nearest: int = K_NEAREST) -> Layout:
    """The entries of one agent's observation vector, index by index.

    ``state`` (paper eq. 21 + navigation) starts with the other AUVs' positions relative to
    this one (in index order, this AUV left out) and then has the own part
    (:data:`OWN_FEATURES`); ``team`` has the own part and then ``k_nearest`` mate slots
    (:data:`MATE_FEATURES`, nearest first); ``usv`` is the USV agent's observation
    (:data:`usvauv_mj.planning.usv_agent.USV_FEATURES`). The layout of an interface's vector
    (a joint one included): :func:`usvauv_mj.wrappers.observation_layout`; of the global
    state: :func:`usvauv_mj.suite.global_state.state_layout`.

    Args:
        kind: ``state``, ``team`` or ``usv``.
        n_auvs: team size N, 1..4 (``state`` only; ``team`` and ``usv`` do not depend on it).
        k_nearest: mate slots of ``team``.

    Raises:
        ValueError: an unknown ``kind`` or an ``n_auvs`` outside 1..4.
    """
    if kind not in OBSERVATIONS + USV_OBSERVATIONS:
        raise ValueError(f"kind = {kind!r}; expected one of "
                         f"{', '.join(OBSERVATIONS + USV_OBSERVATIONS)}")
    if isinstance(n_auvs, bool) or not isinstance(n_auvs, int | np.integer) or not 1 <= n_auvs <= 4:
        raise ValueError(f"n_auvs = {n_auvs!r}; expected an integer in 1..4")
    if kind == "usv":
        from usvauv_mj.planning.usv_agent import USV_FEATURES

        return Layout("usv", USV_FEATURES)
    if kind == "team":
        return Layout("team", OWN_FEATURES + tuple(
            Feature(f"mate{j + 1}_{f.name}", f.unit, f"slot {j + 1} (nearest first): {f.meaning}")
            for j in range(k_nearest) for f in MATE_FEATURES))
    others = tuple(
        Feature(f"other{j + 1}_{axis}", "m / ||b||",
                f"{axis[1]} of the {_ORDINAL[j]} other AUV (index order, self left out) minus "
                f"the AUV's, both estimated")
        for j in range(int(n_auvs) - 1) for axis in ("dx", "dy"))
    return Layout("state", others + OWN_FEATURES)


_ORDINAL = ("first", "second", "third")


def team_dim(k_nearest: int = K_NEAREST) -> int:
    """Width of the ``team`` observation (independent of N)."""
    return OWN_DIM + MATE_DIM * k_nearest


def target_bearing(position_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """Bearing (rad, world frame) from each AUV's estimated position to its target (N,)."""
    d = np.asarray(target_xy, float) - np.asarray(position_xy, float)
    return np.arctan2(d[:, 1], d[:, 0])


def own_features(p_norm: np.ndarray, rel_tgt_norm: np.ndarray, rho: float, border: np.ndarray,
                 vel_norm: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """The own-AUV part (N, :data:`OWN_DIM`) shared by ``state`` and ``team``.

    Args:
        p_norm: estimated positions / ||b|| (N, 2).
        rel_tgt_norm: (target - position) / ||b|| (N, 2).
        rho: the fraction of nodes with a full buffer.
        border: I_border (N,).
        vel_norm: estimated velocities / V_max (N, 2).
        heading: estimated headings (rad) (N,).
    """
    n = len(p_norm)
    beta = np.arctan2(rel_tgt_norm[:, 1], rel_tgt_norm[:, 0])
    return np.concatenate([
        rel_tgt_norm, p_norm, np.full((n, 1), rho), np.asarray(border, float)[:, None], vel_norm,
        np.column_stack([np.cos(heading), np.sin(heading), np.cos(beta), np.sin(beta),
                         np.cos(beta - heading), np.sin(beta - heading)])], axis=1)


def team_features(own: np.ndarray, position_m: np.ndarray, velocity_m_s: np.ndarray,
                  v_max_m_s: float, k_nearest: int = K_NEAREST,
                  mate_range_m: float = MATE_RANGE_M) -> np.ndarray:
    """The ``team`` observation (N, :func:`team_dim`): ``own`` then ``k_nearest`` mate slots.

    Slot j of AUV k holds its j-th nearest mate m closer than ``mate_range_m`` (estimated
    horizontal distance d, ties by index): ``[(x_m - x_k)/d, (y_m - y_k)/d,
    1 - d/mate_range_m, (v_m - v_k)/v_max (2), 1]``; the other slots are all zeros, mask
    included.

    Args:
        own: :func:`own_features` (N, OWN_DIM).
        position_m: estimated positions (N, >= 2) (m).
        velocity_m_s: estimated velocities (N, >= 2) (m/s).
        v_max_m_s: the velocity scale.
    """
    n = len(own)
    xy = np.asarray(position_m, float)[:, :2]
    v = np.asarray(velocity_m_s, float)[:, :2]
    out = np.zeros((n, OWN_DIM + MATE_DIM * k_nearest))
    out[:, :OWN_DIM] = own
    for k in range(n):
        diff = np.delete(xy, k, axis=0) - xy[k]
        dv = (np.delete(v, k, axis=0) - v[k]) / v_max_m_s
        d = np.hypot(diff[:, 0], diff[:, 1])
        order = [m for m in np.argsort(d, kind="stable") if d[m] < mate_range_m][:k_nearest]
        for j, m in enumerate(order):
            s = OWN_DIM + MATE_DIM * j
            unit = diff[m] / d[m] if d[m] > 0 else np.zeros(2)
            out[k, s:s + 2] = unit
            out[k, s + 2] = 1.0 - d[m] / mate_range_m
            out[k, s + 3:s + 5] = dv[m]
            out[k, s + 5] = 1.0
    return out


@numba.njit(cache=True, nogil=True)
def _observe_kernel(est, vel, heading, tgt_xy, rho, border, b_norm, v_max, k_nearest,
                    mate_range, state, team):  # pragma: no cover - compiled
    n = est.shape[0]
    own = np.empty((n, OWN_DIM))
    p = np.empty((n, 2))
    for k in range(n):
        p[k, 0] = est[k, 0] / b_norm
        p[k, 1] = est[k, 1] / b_norm
    for k in range(n):
        rx = tgt_xy[k, 0] / b_norm - p[k, 0]
        ry = tgt_xy[k, 1] / b_norm - p[k, 1]
        beta = math.atan2(ry, rx)
        h = heading[k]
        o = own[k]
        o[0], o[1], o[2], o[3] = rx, ry, p[k, 0], p[k, 1]
        o[4], o[5] = rho, border[k]
        o[6], o[7] = vel[k, 0] / v_max, vel[k, 1] / v_max
        o[8], o[9] = math.cos(h), math.sin(h)
        o[10], o[11] = math.cos(beta), math.sin(beta)
        o[12], o[13] = math.cos(beta - h), math.sin(beta - h)
        # state: the others' relative normalised positions (index order), then own
        c = 0
        for j in range(n):
            if j != k:
                state[k, c] = p[j, 0] - p[k, 0]
                state[k, c + 1] = p[j, 1] - p[k, 1]
                c += 2
        for i in range(OWN_DIM):
            state[k, c + i] = o[i]
        # team: own, then the nearest mates in range (stable by distance, ties by index)
        team[k, :] = 0.0
        for i in range(OWN_DIM):
            team[k, i] = o[i]
        mates = np.empty(n, np.int64)
        dist = np.empty(n)
        m = 0
        for j in range(n):
            if j == k:
                continue
            d = math.hypot(est[j, 0] - est[k, 0], est[j, 1] - est[k, 1])
            if d < mate_range:  # NaN never is
                i = m
                while i > 0 and dist[i - 1] > d:  # insertion: equal distances keep index order
                    dist[i] = dist[i - 1]
                    mates[i] = mates[i - 1]
                    i -= 1
                dist[i] = d
                mates[i] = j
                m += 1
        for slot in range(min(m, k_nearest)):
            j, d = mates[slot], dist[slot]
            s0 = OWN_DIM + MATE_DIM * slot
            if d > 0:
                team[k, s0] = (est[j, 0] - est[k, 0]) / d
                team[k, s0 + 1] = (est[j, 1] - est[k, 1]) / d
            team[k, s0 + 2] = 1.0 - d / mate_range
            team[k, s0 + 3] = (vel[j, 0] - vel[k, 0]) / v_max
            team[k, s0 + 4] = (vel[j, 1] - vel[k, 1]) / v_max
            team[k, s0 + 5] = 1.0


def observe(position_m: np.ndarray, velocity_m_s: np.ndarray, heading_rad: np.ndarray,
            target_xy_m: np.ndarray, rho: float, border: np.ndarray, b_norm_m: float,
            v_max_m_s: float, k_nearest: int = K_NEAREST,
            mate_range_m: float = MATE_RANGE_M) -> tuple[np.ndarray, np.ndarray]:
    """The ``state`` and ``team`` observations in one compiled pass: the same quantities as
    :func:`own_features` and :func:`team_features` (the NumPy oracle of the tests) and the
    ``state`` layout of :mod:`usvauv_mj.suite.usv_auv` (the others' normalised positions
    relative to the AUV, in index order, then :func:`own_features`).

    Args:
        position_m: estimated positions (N, >= 2) (m, world).
        velocity_m_s: estimated velocities (N, >= 2) (m/s, world).
        heading_rad: estimated headings (N,) (rad).
        target_xy_m: each AUV's target (N, 2) (m, world).
        rho: the fraction of nodes with a full buffer.
        border: I_border (N,).
        b_norm_m: ||b||, the area's diagonal (m) (eq. 21).
        v_max_m_s: the velocity scale (m/s).
        k_nearest: team-mate slots of ``team``.
        mate_range_m: distance at which a mate's closeness reaches 0 (m).

    Returns:
        ``(state, team)``: (N, 2(N-1) + OWN_DIM) and (N, :func:`team_dim`).
    """
    est = np.ascontiguousarray(position_m, dtype=np.float64)
    vel = np.ascontiguousarray(velocity_m_s, dtype=np.float64)
    n = len(est)
    state = np.empty((n, 2 * (n - 1) + OWN_DIM))
    team = np.empty((n, team_dim(k_nearest)))
    _observe_kernel(est, vel, np.ascontiguousarray(heading_rad, dtype=np.float64),
                    np.ascontiguousarray(target_xy_m, dtype=np.float64), float(rho),
                    np.ascontiguousarray(border, dtype=np.float64), float(b_norm_m),
                    float(v_max_m_s), int(k_nearest), float(mate_range_m), state, team)
    return state, team
