"""Domain ``usv_auv``: one USV guiding N AUVs; task ``data_collection`` (paper §IV.A, IV.C).

Observation (dict), per AUV k, computed from **USBL-estimated** positions (paper eq. 21):

=====================  ===============  ======================================================
key                    shape            meaning (units)
=====================  ===============  ======================================================
``state``              (N, 14+2(N-1))   [(p_j - p_k)/||b|| for j != k, (p_target - p_k)/||b||,
                                        p_k/||b||, rho_overflow, I_border] (-) (eq. 21),
                                        then [v_k/V_max (x, y), cos psi_k, sin psi_k] from
                                        the AUV's DVL/EKF and AHRS (a dynamic vehicle's
                                        state: eq. 21 suffices only for a kinematic one)
                                        and [cos, sin] of the target's bearing beta_k and
                                        of beta_k - psi_k (what a navigator reads off)
``position_estimate``  (N, 3)           USBL/EKF estimate of each AUV (m, world)
``target_position``    (N, 2)           assigned sensor node (m, world)
``servicing``          (N,)             1 while hovering over the target uploading (-)
``usv_position``       (3,)             the USV's GPS fix (m, world)
=====================  ===============  ======================================================

Action: (N, 2) in [-1, 1]: ``[v_norm, theta_norm]`` per AUV, mapped to a speed over ground in
[V_min, V_max] and a heading in [-pi, pi] (eq. 22) and handed to the autopilots. Actions
outside [-1, 1] are refused (the spec is enforced: clip exploration noise in the agent).

Reward: (N,), eq. 24 with SPEC §2's weights, except for the documented changes of
``RewardWeights``: ``0.6 (d_prev - d_target) - 0.05 N_DO + 12 I_TL - 2.5e-4 E_k -
sum_{j != k} 6 (12 - d_kj)^+ - 0.1 I_border - 100 I_failure``, with d in m (true positions)
and E_k the electrical energy of AUV k over the step in J (its T200s plus hotel load);
``RewardWeights.paper()`` gives eq. 24 literally. The terms are in
``task.last_reward_terms``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_control.utils import containers  # noqa: E402
from dm_env import specs  # noqa: E402

from usvauv_mj.control.autopilot import (  # noqa: E402
    V_MAX_M_S,
    V_MIN_M_S,
    Autopilot,
    AutopilotConfig,
    action_to_command,
)
from usvauv_mj.control.thrusters import AuvPowerConfig  # noqa: E402
from usvauv_mj.hydro.native import Hydrodynamics  # noqa: E402
from usvauv_mj.planning.planner import PLANNERS, Planner, make_planner  # noqa: E402
from usvauv_mj.scene import (  # noqa: E402
    DOMAIN_X_M,
    DOMAIN_Y_M,
    MAX_AUVS,
    SceneConfig,
    build_scene_xml,
)
from usvauv_mj.sim import (  # noqa: E402
    SimulationDiverged,
    check_state,
    default_vehicle_params,
    place_on_surface,
)
from usvauv_mj.suite.iout import NetworkConfig, SensorNetwork, UplinkConfig, uplink_rate_bps  # noqa: E402
from usvauv_mj.usbl import AuvEkf, Usbl, UsvNavSensors  # noqa: E402

__all__ = [
    "Physics",
    "DataCollection",
    "TaskConfig",
    "RewardWeights",
    "Environment",
    "data_collection",
    "SUITE",
]

SUITE = containers.TaggedTasks()

_B_NORM = math.hypot(DOMAIN_X_M, DOMAIN_Y_M)  # ||b||, b = [X_max, Y_max] (eq. 21)
# Dead-reckoning sensors fused by the EKF: a DVL (velocity over ground; ~0.2-1 % of speed
# for a Nortek DVL1000-class unit, taken as 0.02 m/s) and a pressure depth sensor (Bar30:
# +-2 mbar ~ 0.02 m; 0.05 m with calibration error).
_DVL_STD_M_S = 0.02
_DEPTH_STD_M = 0.05
# Heading of an AHRS (magnetic compass + gyros): 1 deg (1 sigma), the order of a MEMS AHRS's
# magnetic heading accuracy.
_HEADING_STD_RAD = math.radians(1.0)


def state_dim(n_auvs: int) -> int:
    """Width of the ``state`` observation: eq. 21's 6 + 2(N - 1), plus the AUV's own velocity
    and heading (4) and the bearing of its target, absolute and relative to the heading (4)."""
    return 6 + 2 * (n_auvs - 1) + 8


@numba.njit(cache=True)
def _accumulate_energy(force, act, fwd_max, rev_max, kf, nf, kr, nr, idle, hotel, dt,
                       energy):  # pragma: no cover - compiled
    """energy[k] += dt * (sum_i P(T_ki) + hotel): the compiled twin of
    :func:`usvauv_mj.control.thrusters.auv_electrical_power_w` (tested equal)."""
    for k in range(act.shape[0]):
        p = hotel
        for i in range(act.shape[1]):
            t = min(max(force[act[k, i]], -rev_max), fwd_max)
            if t >= 0.0:
                p += kf * t**nf + idle
            else:
                p += kr * (-t) ** nr + idle
        energy[k] += p * dt


class Physics(dm_mujoco.Physics):
    """The scene's physics with named accessors, native hydrodynamics and the autopilots.

    :meth:`step` runs the autopilot at its rate between physics steps, integrates every
    AUV's electrical energy, and turns a divergence into ``self.failure`` (the state is
    rolled back to the last valid one so that observations stay finite).
    """

    hydro: Hydrodynamics | None = None
    autopilot: Autopilot | None = None
    power_config: AuvPowerConfig = AuvPowerConfig()
    failure: str | None = None

    def attach(self, autopilot_config: AutopilotConfig, n_auvs: int) -> None:
        self.hydro = Hydrodynamics(self.model.ptr, default_vehicle_params(self.model.ptr))
        self.autopilot = Autopilot(self.model.ptr, n_auvs, autopilot_config)
        self.n_auvs = n_auvs
        self.energy_j = np.zeros(n_auvs)
        self._auv_qpos = np.array([self.model.ptr.jnt_qposadr[self.model.ptr.body_jntadr[b]]
                                   for b in self.autopilot.auv_body])

    def step(self, nstep: int = 1) -> None:
        m, d = self.model.ptr, self.data.ptr
        ap = self.autopilot
        if ap is None:
            mujoco.mj_step(m, d, nstep)
            return
        k = int(round(ap.config.dt_s / m.opt.timestep))
        if k < 1 or nstep % k:
            raise ValueError(f"{nstep} physics steps are not a whole number of {k}-step ticks")
        qpos, qvel, act, t = d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time
        dt_tick = k * m.opt.timestep
        try:
            pc = self.power_config
            t200 = pc.thruster
            for _ in range(nstep // k):
                ap.tick(d)
                mujoco.mj_step(m, d, k)
                _accumulate_energy(d.actuator_force, ap.auv_act, t200.max_forward_thrust_n,
                                   t200.max_reverse_thrust_n, t200.power_coeff_forward,
                                   t200.power_exponent_forward, t200.power_coeff_reverse,
                                   t200.power_exponent_reverse, t200.idle_power_w,
                                   pc.hotel_load_w, dt_tick, self.energy_j)
            check_state(m, d)
        except SimulationDiverged as exc:
            self.failure = f"simulation diverged: {exc}"
            d.qpos[:], d.qvel[:], d.act[:], d.time = qpos, qvel, act, t
            mujoco.mj_forward(m, d)

    # -- rendering ------------------------------------------------------------------------
    scene_config: SceneConfig | None = None
    """The scene this physics was built from (its render twin adds the visuals to it)."""
    render_source = None
    """What :meth:`render` draws of the task (nodes, targets, the sea surface): the task sets
    itself here at each episode start; None draws the model alone."""

    def set_render_source(self, source) -> None:
        """Draw ``source``'s nodes, targets and sea from now on (a new episode: nothing
        rendered before it is reused)."""
        self.render_source = source
        visuals = getattr(getattr(self, "_usvauv_twin", self), "_usvauv_visuals", None)
        if visuals is not None:
            visuals.invalidate()

    def render(self, height=240, width=320, camera_id=-1, overlays=(), depth=False,
               segmentation=False, scene_option=None, render_flag_overrides=None,
               scene_callback=None):
        """``dm_control``'s ``Physics.render`` with the sea surface, sensor nodes and targets
        of the running episode (:func:`usvauv_mj.rendering.visuals.render`, the one render
        path of the project). Cameras: ``overview``, ``usv_track``, ``auv{k}_track``,
        ``auv{k}_fpv``; headless it needs ``MUJOCO_GL=egl`` or ``osmesa``."""
        from usvauv_mj.rendering.visuals import render

        return render(self, height, width, camera_id, source=self.render_source,
                      overlays=overlays, depth=depth, segmentation=segmentation,
                      scene_option=scene_option, render_flag_overrides=render_flag_overrides,
                      scene_callback=scene_callback)

    # -- named accessors ------------------------------------------------------------------
    def auv_position(self, k: int) -> np.ndarray:
        """True position of AUV k (m, world)."""
        return self.data.ptr.xpos[self.autopilot.auv_body[k]].copy()

    def auv_positions(self) -> np.ndarray:
        """True positions of all AUVs (N, 3) (m, world)."""
        return self.data.ptr.xpos[self.autopilot.auv_body].copy()

    def auv_velocities(self) -> np.ndarray:
        """World linear velocities of all AUVs (N, 3) (m/s)."""
        d = self.autopilot.auv_dof
        return np.stack([self.data.ptr.qvel[i : i + 3] for i in d])

    def auv_yaws(self) -> np.ndarray:
        """True headings of all AUVs (N,) (rad, world, from +x counter-clockwise)."""
        R = self.data.ptr.xmat[self.autopilot.auv_body].reshape(-1, 3, 3)
        return np.arctan2(R[:, 1, 0], R[:, 0, 0])

    def usv_position(self) -> np.ndarray:
        """True position of the USV (m, world)."""
        return self.data.ptr.xpos[self.autopilot.usv_body].copy()

    def usv_rpy(self) -> np.ndarray:
        """True roll, pitch, yaw of the USV (rad), ZYX convention."""
        R = self.data.ptr.xmat[self.autopilot.usv_body].reshape(3, 3)
        return np.array([math.atan2(R[2, 1], R[2, 2]),
                         -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                         math.atan2(R[1, 0], R[0, 0])])

    def auv_thrusts(self) -> np.ndarray:
        """Actual (lagged) thrust of every AUV thruster (N, 8) (N)."""
        return self.data.ptr.actuator_force[self.autopilot.auv_act].copy()

    def set_auv_positions(self, positions: np.ndarray) -> None:
        q = self.data.ptr.qpos
        for k, a in enumerate(self._auv_qpos):
            q[a : a + 3] = positions[k]
            q[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)

    def set_usv_position(self, xy: np.ndarray) -> None:
        m = self.model.ptr
        a = m.jnt_qposadr[m.body_jntadr[self.autopilot.usv_body]]
        self.data.ptr.qpos[a : a + 2] = xy


@dataclass(frozen=True)
class RewardWeights:
    """Weights and form of the reward terms (paper eq. 24, SPEC §2); distances in m, energy in J.

    ``RewardWeights.paper()`` is eq. 24 to the letter: ``-0.6 d_target`` and ``-0.085 E_k``.
    On this task that reward is maximised by *not* collecting (README, "Reward"): a finished
    upload hands the AUV a new, farther target, so the absolute-distance term punishes every
    service, and the physical energy of eight T200s (~1 kJ per 1 s step at full speed, against
    the paper's ~150 W) outweighs everything else. The defaults therefore keep the paper's
    terms and weights but

    - reward *progress* toward the target, ``0.6 (d_prev - d)`` with both distances to the
      current target (``approach="progress"``): the paper's "approaching target SNs" group
      without the penalty on a target hand-over; and
    - weigh the physical energy with ``energy = 2.5e-4`` per J, so that it stays a real part of
      the balance (about half of what moving earns at full speed) without outweighing the
      task (README, "Reward");

    and add a one-off ``failure`` penalty for the AUV that ends the episode (this environment
    terminates; the paper's did not).
    """

    target_distance: float = 0.6
    overflow: float = 0.05
    transmission: float = 12.0
    energy: float = 2.5e-4
    collision: float = 6.0
    collision_range_m: float = 12.0
    border: float = 0.1
    failure: float = 100.0
    """Paid once by each AUV that ends the episode (leaves the water or the area by > 50 m;
    a divergence: all). Not in eq. 24, whose toolkit never terminated; without it ending
    the episode would be the best thing to do whenever the expected rewards are negative."""
    approach: str = "progress"
    """``progress``: ``+w (d_prev - d)``; ``distance``: the paper's ``-w d``."""

    APPROACH_FORMS = ("progress", "distance")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "approach":
                if v not in self.APPROACH_FORMS:
                    raise ValueError(f"reward approach = {v!r}; expected one of "
                                     f"{', '.join(self.APPROACH_FORMS)}")
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v >= 0):
                raise ValueError(f"reward weight {f.name} = {v!r}; expected a finite value >= 0")

    @classmethod
    def with_overrides(cls, overrides: dict, name: str = "reward") -> RewardWeights:
        """The defaults with ``overrides`` (field -> value) applied.

        Raises:
            ValueError: not a dict, an unknown field (named after ``name``), or a bad value.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(overrides, dict) or set(overrides) - known:
            raise ValueError(f"{name} = {overrides!r}; expected a dict with keys among "
                             f"{', '.join(sorted(known))}")
        return cls(**overrides)

    @classmethod
    def paper(cls) -> RewardWeights:
        """Eq. 24 with SPEC §2's weights, literally (absolute distance, 0.085 per J, no
        termination penalty)."""
        return cls(energy=0.085, approach="distance", failure=0.0)


@dataclass(frozen=True)
class TaskConfig:
    """Everything the data-collection task can be configured with (validated)."""

    n_auvs: int = 2
    """Number of AUVs, 1..4."""
    sea: str = "extreme"
    """Sea preset (``usvauv_mj.hydro.seas.SEA_PRESETS``)."""
    usv_planner: str = "fim"
    """``fim``, ``fixed_origin``, ``fixed_center`` or ``external``."""
    planner_kwargs: dict = field(default_factory=dict)
    """Extra arguments of the planner (e.g. ``nit``, ``criterion``)."""
    replan_interval_steps: int = 10
    """Control steps between two USV replans."""
    control_timestep_s: float = 1.0
    """One RL step (s) (SPEC §2)."""
    episode_steps: int = 1000
    """Steps per episode (SPEC §2)."""
    physics_timestep_s: float = 0.01
    min_speed_m_s: float = V_MIN_M_S
    """Speed of ``v_norm = -1`` (eq. 22; the top is ``V_MAX_M_S``) (m/s)."""
    cruise_depth_m: float = -100.0
    """AUV cruise depth (m): 20 m above the seabed, close enough for the node uplink."""
    service_radius_m: float = 6.0
    """R_dc: horizontal distance to the target at which the upload starts (m)."""
    collision_distance_m: float = 5.0
    """Distance below which two AUVs count as colliding (metric) (m)."""
    use_ekf: bool = True
    """Fuse dead reckoning with the USBL fixes (False: raw fixes)."""
    reward: RewardWeights = field(default_factory=RewardWeights)
    """Weights and form of the reward terms (``RewardWeights.paper()``: eq. 24 literally)."""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    uplink: UplinkConfig = field(default_factory=UplinkConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.n_auvs, int | np.integer) or not 1 <= self.n_auvs <= MAX_AUVS:
            raise ValueError(f"n_auvs = {self.n_auvs!r}; expected an integer in 1..{MAX_AUVS}")
        from usvauv_mj.hydro.seas import SEA_PRESETS

        if self.sea not in SEA_PRESETS:
            raise ValueError(f"unknown sea {self.sea!r}; known presets: {', '.join(SEA_PRESETS)}")
        if self.usv_planner not in PLANNERS:
            raise ValueError(
                f"unknown usv_planner {self.usv_planner!r}; known: {', '.join(PLANNERS)}"
            )
        for name in ("replan_interval_steps", "episode_steps"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} = {v!r}; expected an integer >= 1")
        ratio = self.control_timestep_s / self.physics_timestep_s
        if self.control_timestep_s <= 0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"control_timestep_s = {self.control_timestep_s} must be a positive multiple "
                f"of physics_timestep_s = {self.physics_timestep_s}"
            )
        if not (isinstance(self.min_speed_m_s, int | float)
                and 0.0 <= self.min_speed_m_s < V_MAX_M_S):
            raise ValueError(f"min_speed_m_s = {self.min_speed_m_s!r}; expected [0, "
                             f"{V_MAX_M_S}) m/s")
        if not -115.0 < self.cruise_depth_m < -2.0:
            raise ValueError(f"cruise_depth_m = {self.cruise_depth_m}; expected (-115, -2) m")


@dataclass
class _Metrics:
    service_rates_bps: list = field(default_factory=list)
    service_events: int = 0
    energy_j: np.ndarray | None = None
    reward_sum: float = 0.0
    steps: int = 0
    path_m: np.ndarray | None = None
    collisions: int = 0
    border_violations: int = 0
    position_error_sum_m: np.ndarray | None = None
    position_error_count: np.ndarray | None = None


class DataCollection(base.Task):
    """Multi-AUV data collection from seabed sensor nodes with a USV positioning the AUVs."""

    def __init__(self, config: TaskConfig, random=None) -> None:
        super().__init__(random=random)
        self.config = config
        self.n = config.n_auvs
        self.network = SensorNetwork(config.network)
        self.usbl = Usbl()
        self.nav = UsvNavSensors()
        self.planner: Planner = make_planner(config.usv_planner, **config.planner_kwargs)
        self.sea = None  # built on first reset (needs the seas module)
        self.failure: str | None = None
        self.last_reward_terms: dict[str, np.ndarray] = {}
        self.metrics: dict | None = None

    # -- episode -----------------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        from usvauv_mj.hydro.seas import make_sea

        cfg, rnd, n = self.config, self.random, self.n
        if physics.autopilot is None:
            physics.attach(AutopilotConfig(), n)
        if self.sea is None:
            self.sea = make_sea(cfg.sea)
        physics.failure = None
        physics.set_render_source(self)
        self.failure = None
        self.sea.reset(rnd, 0.0)
        self.network.reset(rnd, n)
        self.planner.reset(rnd)
        # AUVs start at cruise depth, spread inside the area; the USV near the centre
        start = rnd.uniform(30.0, 170.0, size=(n, 2))
        physics.set_auv_positions(np.column_stack([start, np.full(n, cfg.cruise_depth_m)]))
        physics.set_usv_position(rnd.uniform(80.0, 120.0, size=2))
        place_on_surface(physics.model.ptr, physics.data.ptr, self.sea)
        physics.energy_j[:] = 0.0
        ap = physics.autopilot
        ap.reset()
        ap.track(np.zeros(n), np.zeros(n), np.full(n, cfg.cruise_depth_m))
        mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        self.step_count = 0
        self.servicing = np.zeros(n, dtype=bool)
        self.service_left_s = np.zeros(n)
        self.service_rate = np.zeros(n)
        self.commanded = np.zeros((n, 2))  # speed (m/s), heading (rad) of the last action
        self.ekf = AuvEkf(self.usbl, n) if cfg.use_ekf else None
        self._ping(physics, first=True)
        self.network.assign(self.estimate[:, :2], np.arange(n))
        self._prev_true = physics.auv_positions()
        m = _Metrics()
        m.energy_j = np.zeros(n)
        m.path_m = np.zeros(n)
        m.position_error_sum_m = np.zeros(n)
        m.position_error_count = np.zeros(n)
        self._m = m
        self.metrics = None
        self.last_reward_terms = {}
        self.usv_waypoint = None
        self.criterion_value = float("nan")
        self._plan(physics)

    def _ping(self, physics: Physics, first: bool = False) -> None:
        """One USBL ping of every AUV from the USV, and the position estimate."""
        rnd = self.random
        true = physics.auv_positions()
        meas = self.usbl.measure(physics.usv_position(), physics.usv_rpy(), true, rnd)
        gps, rpy = self.nav.measure(physics.usv_position(), physics.usv_rpy(), rnd)
        fix = self.usbl.estimate(meas, gps, rpy)
        self.last_measurement, self.gps, self.fix = meas, gps, fix
        prev = getattr(self, "estimate", None)
        if first:
            # deployment: the launch positions are known (surveyed at the surface)
            prev = true
        # a DVL (velocity over ground) and an AHRS (heading) on every AUV; at deployment the
        # AUVs are at rest
        vel = (np.zeros((self.n, 3)) if first else physics.auv_velocities()
               + rnd.normal(0.0, _DVL_STD_M_S, size=(self.n, 3)))
        self.heading_estimate = physics.auv_yaws() + rnd.normal(0.0, _HEADING_STD_RAD, self.n)
        if self.ekf is None:
            est = np.where(np.isnan(fix), prev, fix)
            self.velocity_estimate = vel
        else:
            if not first:
                self.ekf.predict(self.config.control_timestep_s)
                self.ekf.update_velocity(vel, std_m_s=_DVL_STD_M_S)
                depth = true[:, 2] + rnd.normal(0.0, _DEPTH_STD_M, size=self.n)
                self.ekf.update_depth(depth, std_m=_DEPTH_STD_M)
            self.ekf.update_usbl(meas, gps, rpy)
            est = self.ekf.position
            est = np.where(np.isnan(est), prev, est)
            self.velocity_estimate = vel if first else self.ekf.velocity
        self.estimate = est

    def _plan(self, physics: Physics) -> None:
        wp = self.planner.plan(self.gps, self.estimate, float(physics.data.time))
        self.usv_waypoint = np.asarray(wp, float)
        value = getattr(self.planner, "last_criterion_value", None)
        self.criterion_value = math.nan if value is None else float(value)
        physics.autopilot.set_usv_waypoint(self.usv_waypoint)

    # -- specs -------------------------------------------------------------------------------
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        del physics
        return specs.BoundedArray((self.n, 2), np.float64, -1.0, 1.0, name="action")

    def observation_spec(self, physics: Physics) -> dict:
        del physics
        n = self.n
        return {
            "state": specs.Array((n, state_dim(n)), np.float64, name="state"),
            "position_estimate": specs.Array((n, 3), np.float64, name="position_estimate"),
            "target_position": specs.Array((n, 2), np.float64, name="target_position"),
            "servicing": specs.Array((n,), np.float64, name="servicing"),
            "usv_position": specs.Array((3,), np.float64, name="usv_position"),
        }

    def reward_spec(self) -> specs.Array:
        return specs.Array((self.n,), np.float64, name="reward")

    # -- step --------------------------------------------------------------------------------
    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.n, 2):
            raise ValueError(f"action must have shape ({self.n}, 2), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        if np.any(np.abs(a) > 1.0 + 1e-9):
            raise ValueError(f"action outside [-1, 1]: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def before_step(self, action, physics: Physics) -> None:
        cfg = self.config
        a = self._check_action(action)
        speed, heading = action_to_command(a, v_min=cfg.min_speed_m_s)
        self.commanded = np.column_stack([speed, heading])
        ap = physics.autopilot
        moving = np.flatnonzero(~self.servicing)
        if moving.size:
            ap.track(speed[moving], heading[moving], cfg.cruise_depth_m, which=moving)
        if self.step_count % cfg.replan_interval_steps == 0 and self.step_count > 0:
            self._plan(physics)
        snap = self.sea.advance(float(physics.data.time), cfg.control_timestep_s)
        physics.hydro.set_ocean(snap)
        self.snapshot = snap
        self._energy_before = physics.energy_j.copy()

    def after_step(self, physics: Physics) -> None:
        cfg, n, net = self.config, self.n, self.network
        self.step_count += 1
        if physics.failure:
            self.failure = physics.failure
        true = physics.auv_positions()
        energy = physics.energy_j - self._energy_before
        net.generate(self.random)
        self._ping(physics)
        # service: upload while hovering, then empty the buffer and pick a new target
        transmitted = np.zeros(n)
        done = []
        for k in range(n):
            node = net.target[k]
            if node < 0:
                continue
            if self.servicing[k]:
                self.service_left_s[k] -= cfg.control_timestep_s
                if self.service_left_s[k] <= 1e-9:
                    self.servicing[k] = False
                    net.buffers[node] = 0.0
                    transmitted[k] = 1.0
                    self._m.service_rates_bps.append(self.service_rate[k])
                    self._m.service_events += 1
                    done.append(k)
            elif np.hypot(*(true[k, :2] - net.xy[node])) < cfg.service_radius_m:
                dist = np.linalg.norm(true[k] - net.positions[node])
                rate = float(uplink_rate_bps(dist, cfg.uplink))
                bits = net.buffers[node] * cfg.network.bits_per_unit
                self.servicing[k] = True
                self.service_rate[k] = rate
                self.service_left_s[k] = max(cfg.control_timestep_s,
                                             math.ceil(bits / rate / cfg.control_timestep_s)
                                             * cfg.control_timestep_s)
                physics.autopilot.hold(net.xy[node][None], cfg.cruise_depth_m, which=[k])
        idle = [k for k in range(n) if net.target[k] < 0 and k not in done]
        if done or idle:
            net.assign(self.estimate[:, :2], np.array(done + idle))
            moving = np.array([k for k in done + idle if not self.servicing[k]], dtype=int)
            physics.autopilot.track(self.commanded[moving, 0], self.commanded[moving, 1],
                                    cfg.cruise_depth_m, which=moving)
        # reward terms (true geometry)
        has = net.target >= 0
        tgt = np.where(has[:, None], net.xy[np.maximum(net.target, 0)], true[:, :2])
        d_target = np.linalg.norm(true[:, :2] - tgt, axis=1)
        w = cfg.reward
        if w.approach == "progress":  # both distances to the *current* target: no hand-over jump
            d_prev = np.linalg.norm(self._prev_true[:, :2] - tgt, axis=1)
            approach = w.target_distance * np.where(has, d_prev - d_target, 0.0)
        else:
            approach = -w.target_distance * d_target
        diff = true[:, None, :] - true[None, :, :]
        d_kj = np.linalg.norm(diff, axis=-1)
        np.fill_diagonal(d_kj, np.inf)
        collide = np.sum(w.collision * np.maximum(w.collision_range_m - d_kj, 0.0), axis=1)
        border = self._border = self._border_flags(self.estimate)
        n_do = net.n_full
        # terminations: the AUVs that caused one pay for it (a divergence: all of them)
        failed = np.zeros(n, dtype=bool)
        if physics.failure:
            failed[:] = True
        surfaced = np.flatnonzero(true[:, 2] > -0.5)
        if surfaced.size:
            self.failure = self.failure or f"AUV(s) {surfaced.tolist()} left the water"
        far = np.flatnonzero((np.abs(true[:, :2] - 100.0) > 150.0).any(axis=1))
        if far.size:
            self.failure = self.failure or f"AUV(s) {far.tolist()} left the area by > 50 m"
        failed[surfaced] = failed[far] = True
        terms = {
            "target_distance": approach,
            "overflow": np.full(n, -w.overflow * n_do),
            "transmission": w.transmission * transmitted,
            "energy": -w.energy * energy,
            "collision": -collide,
            "border": -w.border * border,
            "failure": -w.failure * failed,
        }
        self.last_reward_terms = terms
        self.reward = sum(terms.values())
        # metrics
        m = self._m
        m.steps += 1
        m.energy_j += energy
        m.reward_sum += float(self.reward.sum())
        m.path_m += np.linalg.norm(true - self._prev_true, axis=1)
        self._prev_true = true
        iu = np.triu_indices(n, 1)
        m.collisions += int(np.count_nonzero(d_kj[iu] < cfg.collision_distance_m))
        m.border_violations += int(np.count_nonzero(
            (true[:, 0] < 0) | (true[:, 0] > DOMAIN_X_M) | (true[:, 1] < 0)
            | (true[:, 1] > DOMAIN_Y_M)))
        err = np.linalg.norm(self.estimate[:, :2] - true[:, :2], axis=1)
        ok = np.isfinite(err)
        m.position_error_sum_m[ok] += err[ok]
        m.position_error_count[ok] += 1
        self.metrics = self.episode_metrics()

    def _border_flags(self, est: np.ndarray) -> np.ndarray:
        """I_border: the next position predicted from the commanded speed and heading lies
        outside [0, X_max] x [0, Y_max] (paper §IV.C)."""
        dt = self.config.control_timestep_s
        v, th = self.commanded[:, 0], self.commanded[:, 1]
        nxt = est[:, :2] + (v * dt)[:, None] * np.column_stack([np.cos(th), np.sin(th)])
        return ((nxt[:, 0] < 0) | (nxt[:, 0] > DOMAIN_X_M) | (nxt[:, 1] < 0)
                | (nxt[:, 1] > DOMAIN_Y_M)).astype(float)

    def episode_metrics(self) -> dict:
        """SDR (Mbps), EC (W), ARPT, SSN, trajectory lengths, collisions, border violations
        and mean USBL positioning error per AUV, over the steps so far."""
        m = self._m
        t = max(m.steps, 1) * self.config.control_timestep_s
        with np.errstate(invalid="ignore"):
            err = m.position_error_sum_m / m.position_error_count
        return {
            "SDR_Mbps": float(np.sum(m.service_rates_bps) / 1e6),
            "EC_W": float(m.energy_j.mean() / t),
            "ARPT": m.reward_sum / max(m.steps, 1),
            "SSN": m.service_events,
            "trajectory_length_m": m.path_m.tolist(),
            "collisions": m.collisions,
            "border_violations": m.border_violations,
            "positioning_error_m": err.tolist(),
            "steps": m.steps,
        }

    # -- outputs -----------------------------------------------------------------------------
    def get_observation(self, physics: Physics) -> dict:
        n, net = self.n, self.network
        est = self.estimate
        p = est[:, :2] / _B_NORM
        others = [np.delete(p, k, axis=0) - p[k] for k in range(n)]
        tgt_xy = net.xy[np.maximum(net.target, 0)]
        rel_tgt = tgt_xy / _B_NORM - p
        rho = net.n_full / net.config.n_nodes
        border = self._border if self.step_count else self._border_flags(est)
        psi = self.heading_estimate
        beta = np.arctan2(rel_tgt[:, 1], rel_tgt[:, 0])  # bearing of the target
        state = np.concatenate([
            np.stack([o.reshape(-1) for o in others]) if n > 1 else np.zeros((1, 0)),
            rel_tgt, p, np.full((n, 1), rho), border[:, None],
            self.velocity_estimate[:, :2] / V_MAX_M_S,
            np.column_stack([np.cos(psi), np.sin(psi), np.cos(beta), np.sin(beta),
                             np.cos(beta - psi), np.sin(beta - psi)])], axis=1)
        return {
            "state": state,
            "position_estimate": est.copy(),
            "target_position": tgt_xy.copy(),
            "servicing": self.servicing.astype(np.float64),
            "usv_position": np.asarray(self.gps, float).copy(),
        }

    def get_reward(self, physics: Physics) -> np.ndarray:
        del physics
        return self.reward

    def get_termination(self, physics: Physics):
        del physics
        if self.failure:
            return 0.0
        return None


class Environment(control.Environment):
    """``control.Environment`` whose reward spec is the task's per-AUV array."""

    def reward_spec(self):
        return self._task.reward_spec()


@SUITE.add("benchmarking")
def data_collection(n_auvs: int = 2, sea: str = "extreme", usv_planner: str = "fim",
                    random=None, environment_kwargs=None, **config) -> control.Environment:
    """The IoUT data-collection task (see the module docstring)."""
    cfg = TaskConfig(n_auvs=n_auvs, sea=sea, usv_planner=usv_planner, **config)
    scene = SceneConfig(n_auvs=cfg.n_auvs, timestep_s=cfg.physics_timestep_s)
    physics = Physics.from_xml_string(build_scene_xml(scene))
    physics.scene_config = scene
    physics.attach(AutopilotConfig(), cfg.n_auvs)
    task = DataCollection(cfg, random=random)
    kw = dict(environment_kwargs or {})
    return Environment(physics, task, time_limit=cfg.episode_steps *
                               cfg.control_timestep_s - 1e-9,
                               control_timestep=cfg.control_timestep_s, legacy_step=False, **kw)

