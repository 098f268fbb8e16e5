"""The USV as a learning agent (the paper's TD3-R/S and TD3-R/D baselines, Table V).

The paper steers its USV by the FIM planner and compares it with two USVs steered by TD3
alone, one trained on a sparse reward that "emphasises coverage of the target sensor nodes"
(R/S) and one on a dense reward "from the SNR of the AUVs' acoustic signals received at the
USV" (R/D); it gives no formula for either. This module holds the agent's interface, as pure
functions of what the USV knows (its GPS fix, the attitude sensor's heading, the AUVs'
USBL/EKF estimates and the targets the task assigned), so that the TorchRL environment
(:mod:`usvauv_mj.wrappers.torchrl_usv`) and the deployed planner
(:class:`usvauv_mj.planning.planner.LearnedUsvPlanner`) compute exactly the same thing.

One decision = one replan interval (10 s): the action is a waypoint step inside the square the
USV can reach before the next decision (the FIM planner's search box), the USV's LOS guidance
turns it into thrust, as for the FIM planner.

Observation (:data:`OBS_DIM` = 26 for every N, slots of absent AUVs are zeros):

==========  =====  =============================================================
index       width  meaning (-)
==========  =====  =============================================================
0:2         2      USV GPS position, centred and halved: (p - c) / (L/2), in [-1, 1]
2:4         2      USV velocity over ground (GPS differences) / cruise speed (2.5 m/s)
4:6         2      cos, sin of the USV heading (attitude sensor)
6 + 5k ...  5      slot k = 0..3: (p_k - p_usv) / (L/2) (2), (t_k - p_usv) / (L/2) (2),
                   mask 1; p_k the AUV's USBL/EKF estimate, t_k its target node
==========  =====  =============================================================

Rewards, per control step (mean over the decision's steps; true positions, the ping's SNR):

* **R/S** (sparse): ``r = (1/N) sum_k 1[|p_usv - t_k| <= R_cov]`` with the horizontal
  distance to AUV k's target node and ``R_cov`` = 25 m (:attr:`UsvAgentConfig.coverage_radius_m`):
  nothing at all until a target node lies under the USV.
* **R/D** (dense): ``r = (1/N) sum_k (SNR_k - SNR_k(S_ref)) / 10 dB`` with ``SNR_k`` the
  in-band SNR of AUV k's USBL reply at the USV from the sonar equation the USBL model uses
  (:meth:`usvauv_mj.sensing.usbl.Usbl.noise_model`: SL - TL(S, f_k) - NL(f_k) + DI) and
  ``S_ref`` = 100 m, the slant range to an AUV at cruise depth right under the USV: 0 there,
  -0.6 per doubling of the range (spherical spreading) and Thorp's absorption beyond.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from usvauv_mj.control.allocation import USV_CRUISE_SPEED_M_S
from usvauv_mj.domain import DOMAIN, MAX_AUVS

__all__ = [
    "USV_REWARDS",
    "LEARNED_USV_PLANNERS",
    "OBS_DIM",
    "USV_DIM",
    "USV_FEATURES",
    "SLOT_DIM",
    "UsvAgentConfig",
    "UsvView",
    "usv_observation",
    "action_to_waypoint",
    "coverage_reward",
    "snr_reward",
    "usv_reward",
    "load_usv_actor",
]

#: The USV rewards: ``rs`` (sparse, target coverage) and ``rd`` (dense, USBL SNR).
USV_REWARDS = ("rs", "rd")
#: The learned USV planners (``usv_planner=`` names) and the reward each was trained on.
LEARNED_USV_PLANNERS = {"td3_rs": "rs", "td3_rd": "rd"}
#: Width of the USV's own part of the observation.
USV_DIM = 6
#: Width of one AUV slot: relative estimate (2), relative target (2), mask (1).
SLOT_DIM = 5
#: Width of the observation: the same for every N (slots for :data:`MAX_AUVS` AUVs).
OBS_DIM = USV_DIM + SLOT_DIM * MAX_AUVS

_HALF = np.array([DOMAIN.x_m, DOMAIN.y_m]) / 2.0  # L/2: the normaliser of positions (m)
_CENTRE = np.array(DOMAIN.center_xy)


def _usv_features():
    from usvauv_mj.features import Feature

    own = (
        Feature("usv_x", "m / (L/2)", "x of the USV's GPS fix minus the area's centre"),
        Feature("usv_y", "m / (L/2)", "y of the USV's GPS fix minus the area's centre"),
        Feature("usv_vx", "m/s / 2.5 m/s", "the USV's velocity over ground from its last two "
                "GPS fixes, x, over its cruise speed"),
        Feature("usv_vy", "m/s / 2.5 m/s", "the same, y"),
        Feature("usv_cos_heading", "-", "cos of the USV's heading (attitude sensor)"),
        Feature("usv_sin_heading", "-", "sin of the USV's heading"),
    )
    slot = (("dx", "x of the AUV's USBL/EKF estimate minus the USV's GPS fix"),
            ("dy", "y of the same"),
            ("target_dx", "x of the AUV's target node minus the USV's GPS fix"),
            ("target_dy", "y of the same"),
            ("mask", "1 if the team has this AUV, else 0 (and the slot is 0)"))
    return own + tuple(
        Feature(f"auv{k}_{name}", "-" if name == "mask" else "m / (L/2)", meaning)
        for k in range(MAX_AUVS) for name, meaning in slot)


#: The entries of :func:`usv_observation`, index by index (L/2 = 100 m: half the area's side;
#: the area's centre is (100, 100) m).
USV_FEATURES = _usv_features()


@dataclass(frozen=True)
class UsvAgentConfig:
    """The USV agent's action bound and rewards (validated)."""

    reward: str = "rs"
    """``rs`` (sparse: target nodes within ``coverage_radius_m``) or ``rd`` (dense: SNR)."""
    coverage_radius_m: float = 25.0
    """R_cov of R/S (m): one decision's reach (2.5 m/s x 10 s), so that a target node next to
    the USV can always be brought under it by the next decision; at it, an AUV at cruise depth
    (100 m below) over its node is 14 deg off the array's vertical."""
    snr_reference_range_m: float = 100.0
    """S_ref of R/D (m): the slant range of an AUV at cruise depth (-100 m) right under the
    USV, where R/D is 0."""
    snr_scale_db: float = 10.0
    """dB per unit of R/D: the SNR loss of spherical spreading over a range x 3.16."""
    decision_interval_s: float = 10.0
    """Time between two decisions (s): the FIM planner's replan interval."""
    max_speed_m_s: float = USV_CRUISE_SPEED_M_S
    """Speed that bounds a decision's step (m/s): the USV guidance's cruise speed, as the FIM
    planner's search box."""

    def __post_init__(self) -> None:
        from usvauv_mj.safeio import finite_number

        if self.reward not in USV_REWARDS:
            raise ValueError(f"reward = {self.reward!r}; expected one of {', '.join(USV_REWARDS)}")
        finite_number("coverage_radius_m", self.coverage_radius_m, 0.0, 500.0, lo_open=True,
                      unit="m")
        finite_number("snr_reference_range_m", self.snr_reference_range_m, 1.0, 1000.0,
                      unit="m")
        finite_number("snr_scale_db", self.snr_scale_db, 0.0, 100.0, lo_open=True, unit="dB")
        finite_number("decision_interval_s", self.decision_interval_s, 0.0, 3600.0,
                      lo_open=True, unit="s")
        finite_number("max_speed_m_s", self.max_speed_m_s, 0.0, 20.0, lo_open=True,
                      unit="m/s")

    @property
    def reach_m(self) -> float:
        """Half-width of the square a decision can move the waypoint in (m)."""
        return self.max_speed_m_s * self.decision_interval_s


@dataclass(frozen=True)
class UsvView:
    """What the USV knows at a decision (all world frame)."""

    gps_xy: np.ndarray
    """The USV's GPS fix (m), (2,)."""
    velocity_xy: np.ndarray
    """The USV's velocity over ground from its last two GPS fixes (m/s), (2,)."""
    heading_rad: float
    """The USV's heading from its attitude sensor (rad)."""
    auv_xy: np.ndarray
    """The AUVs' USBL/EKF position estimates (m), (N, 2)."""
    target_xy: np.ndarray
    """Each AUV's target node (m), (N, 2); an AUV without a target: its own estimate."""


def usv_observation(view: UsvView) -> np.ndarray:
    """The observation (:data:`OBS_DIM`,) of the module docstring's table.

    Raises:
        ValueError: more than :data:`MAX_AUVS` AUVs, or mismatched shapes.
    """
    auv = np.asarray(view.auv_xy, float).reshape(-1, 2)
    tgt = np.asarray(view.target_xy, float).reshape(-1, 2)
    n = len(auv)
    if not 1 <= n <= MAX_AUVS or tgt.shape != auv.shape:
        raise ValueError(f"auv_xy {auv.shape} and target_xy {tgt.shape}: expected the same "
                         f"(N, 2) with N in 1..{MAX_AUVS}")
    usv = np.asarray(view.gps_xy, float)[:2]
    out = np.zeros(OBS_DIM)
    out[0:2] = (usv - _CENTRE) / _HALF
    out[2:4] = np.asarray(view.velocity_xy, float)[:2] / USV_CRUISE_SPEED_M_S
    out[4:6] = math.cos(view.heading_rad), math.sin(view.heading_rad)
    slots = out[USV_DIM:].reshape(MAX_AUVS, SLOT_DIM)
    slots[:n, 0:2] = (auv - usv) / _HALF
    slots[:n, 2:4] = (tgt - usv) / _HALF
    slots[:n, 4] = 1.0
    return out


def action_to_waypoint(action, usv_xy, config: UsvAgentConfig = UsvAgentConfig(),
                       area=DOMAIN.area) -> np.ndarray:
    """The waypoint (2,) (m) of an action ``[a_x, a_y]`` in [-1, 1]^2.

    ``wp = clip(c + reach * a, area)`` with ``c`` the USV position clipped into the area: the
    FIM planner's search box (the area intersected with the square of half-width ``reach``
    around the USV), covered linearly by the action.

    Raises:
        ValueError: an action of another shape, non-finite, or outside [-1, 1].
    """
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0 + 1e-9):
        raise ValueError(f"USV action = {np.asarray(action).tolist()}; expected 2 finite numbers "
                         "in [-1, 1]")
    lo = np.array([area[0][0], area[1][0]], float)
    hi = np.array([area[0][1], area[1][1]], float)
    c = np.clip(np.asarray(usv_xy, float)[:2], lo, hi)
    return np.clip(c + config.reach_m * np.clip(a, -1.0, 1.0), lo, hi)


def coverage_reward(usv_xy, target_xy, has_target, radius_m: float) -> float:
    """R/S of one step: the fraction of AUVs whose target node lies within ``radius_m``
    (horizontally) of the USV; an AUV without a target counts as not covered."""
    d = np.hypot(*(np.asarray(target_xy, float)[:, :2] - np.asarray(usv_xy, float)[:2]).T)
    covered = (d <= radius_m) & np.asarray(has_target, bool)
    return float(np.mean(covered))


def snr_reward(snr_db, snr_ref_db, scale_db: float) -> float:
    """R/D of one step: ``mean_k (SNR_k - SNR_ref,k) / scale_db``."""
    return float(np.mean((np.asarray(snr_db, float) - np.asarray(snr_ref_db, float))
                         / scale_db))


def usv_reward(task, config: UsvAgentConfig) -> float:
    """The USV's reward of the task's last step (``config.reward``), from the task's state:
    the true USV and the targets (R/S) or the last ping's SNR (R/D).

    Args:
        task: a :class:`~usvauv_mj.suite.usv_auv.DataCollection` after a step.
        config: the agent's configuration.
    """
    if config.reward == "rs":
        net = task.network
        has = net.target >= 0
        tgt = net.xy[np.maximum(net.target, 0)]
        return coverage_reward(task.usv_true_xy, tgt, has, config.coverage_radius_m)
    meas = task.last_measurement
    ref = task.usbl.noise_model(config.snr_reference_range_m, meas.frequency_hz)[0]
    return snr_reward(meas.snr_db, ref, config.snr_scale_db)


def load_usv_actor(actor, name: str):
    """The USV actor of planner ``name`` (``td3_rs`` / ``td3_rd``), checked.

    Args:
        actor: None (the shipped file of ``name``,
            :data:`usvauv_mj.policies.manifest.SHIPPED_USV_ACTORS`), a path to an exported
            ``.npz``, or a :class:`usvauv_mj.policies.actors.NumpyActor`.
        name: the planner, whose reward the actor must have been trained on.

    Returns:
        The :class:`~usvauv_mj.policies.actors.NumpyActor`.

    Raises:
        FileNotFoundError: no such file (for the shipped one: how to make it).
        ValueError: not a USV actor (its meta ``agent``), another reward, another width.
    """
    from usvauv_mj.policies import manifest
    from usvauv_mj.policies.actors import NumpyActor, load_actor

    want = LEARNED_USV_PLANNERS.get(name)
    if want is None:
        raise ValueError(f"planner {name!r} has no USV actor; expected td3_rs or td3_rd")
    where = "the given actor"
    if actor is None or isinstance(actor, str | os.PathLike):
        path = manifest.SHIPPED_USV_ACTORS[name] if actor is None else os.fspath(actor)
        where = path
        if not os.path.isfile(path):
            hint = (f"; train one with `python -m training.td3 --config "
                    f"training/config/td3_usv.json --set env.usv_reward={want}` and copy its "
                    "actor.npz there, or pass planner_kwargs={'actor': PATH}"
                    ) if actor is None else ""
            raise FileNotFoundError(f"USV actor for planner {name!r} not found: {path}{hint}")
        actor = load_actor(path)
    if not isinstance(actor, NumpyActor):
        raise ValueError(f"actor = {actor!r}; expected None, a path or a NumpyActor")
    meta = actor.meta
    if meta.get("agent") != "usv":
        raise ValueError(f"{where} is not a USV actor (meta agent = {meta.get('agent')!r}, "
                         "expected 'usv'): an AUV policy cannot steer the USV")
    if meta.get("usv_reward") != want:
        raise ValueError(f"{where} was trained on reward {meta.get('usv_reward')!r}; planner "
                         f"{name!r} is the {want!r} one")
    if actor.obs_dim != OBS_DIM or actor.action_dim != 2 or actor.n_agents != 1:
        raise ValueError(f"{where} reads {actor.obs_dim} inputs and gives "
                         f"{actor.action_dim} outputs for {actor.n_agents} agent(s); a USV "
                         f"actor reads {OBS_DIM} and gives 2 for 1")
    return actor
