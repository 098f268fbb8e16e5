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

``TaskConfig.observation`` (``None``: both) keeps one of ``state`` / ``team`` in the dict.
The entries of each vector by name and unit:
:func:`~usvauv_mj.suite.observations.observation_layout` (``task.observation_layout()``).
The global state of the whole task, for centralised critics: ``task.global_state(physics)``
(:mod:`~usvauv_mj.suite.global_state`).

Action: (N, 2) in [-1, 1]: ``[v_norm, theta_norm]`` per AUV, mapped to a speed over ground in
[V_min, V_max] and a heading in [-pi, pi] (eq. 22) and handed to the autopilots. Actions
outside [-1, 1] are refused (the spec is enforced: clip exploration noise in the agent).

Reward: (N,), eq. 24 with the paper's Table II weights, except for the documented changes of
``RewardWeights``: ``0.6 (d_prev - d_target) - 0.05 N_DO + 12 I_TL - 2.5e-4 E_k -
sum_{j != k} 6 (12 - d_kj)^+ - 0.1 I_border - 100 I_failure``, with d in m (true positions)
and E_k the electrical energy of AUV k over the step in J (its T200s plus hotel load);
``RewardWeights.paper()`` gives eq. 24 literally. The terms are in
``task.last_reward_terms`` and in the step's record, and summed over the episode so far in
``task.episode_reward_terms()``.

The task is assembled from parts, each in its own module: the action mapping
(:mod:`~usvauv_mj.suite.actions`), the reward terms (:mod:`~usvauv_mj.suite.reward`), the
sensor network and its upload protocol (:mod:`~usvauv_mj.suite.sensor_network`), the episode
metrics (:mod:`~usvauv_mj.suite.metrics`) and the typed per-step record it emits
(:mod:`~usvauv_mj.suite.record`, ``task.last_record``). The physics below it is one
:class:`~usvauv_mj.sim.Simulation`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from usvauv_mj.control.autopilot import Autopilot, AutopilotConfig
from usvauv_mj.control.thrusters import AuvPowerConfig
from usvauv_mj.domain import DOMAIN, MAX_AUVS
from usvauv_mj.hydro.native import Hydrodynamics
from usvauv_mj.hydro.sea_params import SeaParameters, SeaRandomization
from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.planning.planner import PLANNERS, Planner, make_planner
from usvauv_mj.scene import SceneConfig, SceneIndex, build_scene_xml
from usvauv_mj.sensing import (
    AuvEkf,
    AuvNavConfig,
    AuvNavSensors,
    Usbl,
    UsblConfig,
    UsvNavConfig,
    UsvNavSensors,
)
from usvauv_mj.sensing.ping import UsblPing, ping_reference
from usvauv_mj.sim import Simulation, place_on_surface
from usvauv_mj.suite.actions import V_MAX_M_S, V_MIN_M_S, action_to_command, check_action
from usvauv_mj.suite.metrics import EpisodeMetrics
from usvauv_mj.suite.observations import (
    OBSERVATIONS,
    Layout,
    check_observation,
    observation_layout,
    observe,
    own_features,
    team_dim,
    team_features,
)
from usvauv_mj.suite.record import StepRecord
from usvauv_mj.suite.reward import REWARD_TERMS, RewardWeights
from usvauv_mj.suite.sensor_network import NetworkConfig, SensorNetwork, UplinkConfig, Uploads
from usvauv_mj.suite.step_kernel import step_bookkeeping
from usvauv_mj.validate import (
    UNKNOWN,
    choice,
    finite_in,
    in_range,
    integer_in,
    validate_fields,
)

__all__ = [
    "Physics",
    "DataCollection",
    "TaskConfig",
    "RewardWeights",
    "Environment",
    "data_collection",
    "state_dim",
    "SUITE",
]

SUITE = containers.TaggedTasks()

_B_NORM = DOMAIN.diagonal_m  # ||b||, b = [X_max, Y_max] (eq. 21)


def state_dim(n_auvs: int) -> int:
    """Width of the ``state`` observation: eq. 21's 6 + 2(N - 1), plus the AUV's own velocity
    and heading (4) and the bearing of its target, absolute and relative to the heading (4)."""
    return 6 + 2 * (n_auvs - 1) + 8


class Physics(dm_mujoco.Physics):
    """The scene's physics with named accessors; :meth:`step` is one control interval of the
    :class:`~usvauv_mj.sim.Simulation` (ocean refresh, autopilot ticks, energy meter,
    rollback of a divergence into :attr:`failure`)."""

    simulation: Simulation | None = None

    def attach(self, autopilot_config: AutopilotConfig, n_auvs: int,
               power: AuvPowerConfig | None = None) -> None:
        """Builds the simulation core on this physics's model and data, with autopilots."""
        self.simulation = Simulation(model=self.model.ptr, data=self.data.ptr, power=power)
        if self.simulation.n_auvs != n_auvs:
            raise ValueError(f"the scene holds {self.simulation.n_auvs} AUVs, not {n_auvs}")
        self.simulation.attach_autopilot(autopilot_config)
        self.n_auvs = n_auvs

    _NO_COPY = ("usv_auv physics cannot be copied or pickled: the native hydrodynamics and "
                "autopilots are bound to this process's MuJoCo model (a copy would step with "
                "neither); build another with suite.load('usv_auv', ...) and the same "
                "task_kwargs and seed, which replays the same episode")

    def copy(self, share_model: bool = False):
        """Refused once the hydrodynamics are attached (a copy would silently lose them).

        Raises:
            TypeError: always, for an attached physics.
        """
        if self.hydro is not None:
            raise TypeError(self._NO_COPY)
        return super().copy(share_model=share_model)

    def __reduce_ex__(self, protocol):
        raise TypeError(self._NO_COPY)

    def __deepcopy__(self, memo):
        raise TypeError(self._NO_COPY)

    def step(self, nstep: int = 1) -> None:
        """Advances ``nstep`` control intervals of the simulation core (plain ``mj_step``
        physics steps before :meth:`attach`)."""
        if self.simulation is None:
            mujoco.mj_step(self.model.ptr, self.data.ptr, nstep)
            return
        self.simulation.step_control(nstep)

    # -- the core's parts ----------------------------------------------------------------
    @property
    def index(self) -> SceneIndex:
        """Body, dof, qpos and actuator ids by vehicle."""
        return self.simulation.index

    @property
    def autopilot(self) -> Autopilot | None:
        return None if self.simulation is None else self.simulation.autopilot

    @property
    def hydro(self) -> Hydrodynamics | None:
        return None if self.simulation is None else self.simulation.hydro

    @property
    def energy_j(self) -> np.ndarray:
        """Electrical energy of each AUV since the episode began (J)."""
        return self.simulation.energy_j

    @property
    def failure(self) -> str | None:
        """Why the last step was rolled back (None: it was not)."""
        return None if self.simulation is None else self.simulation.failure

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
    def auv_positions(self) -> np.ndarray:
        """True positions of all AUVs (N, 3) (m, world)."""
        return self.data.ptr.xpos[self.index.auv_body]  # an index array: a copy

    def auv_velocities(self) -> np.ndarray:
        """World linear velocities of all AUVs (N, 3) (m/s)."""
        index = self.index
        cached = self._auv_velocity_index
        if cached is None or cached[0] is not index:
            d = np.asarray(index.auv_dof, dtype=np.intp)
            cached = self._auv_velocity_index = (index, d[:, None] + np.arange(3))
        return self.data.ptr.qvel[cached[1]]  # (N, 3) rows qvel[i : i + 3], a copy

    _auv_velocity_index = None  # (the SceneIndex, its (N, 3) qvel indices)

    def auv_yaws(self) -> np.ndarray:
        """True headings of all AUVs (N,) (rad, world, from +x counter-clockwise)."""
        R = self.data.ptr.xmat[self.index.auv_body].reshape(-1, 3, 3)
        return np.arctan2(R[:, 1, 0], R[:, 0, 0])

    def usv_position(self) -> np.ndarray:
        """True position of the USV (m, world)."""
        return self.data.ptr.xpos[self.index.usv_body].copy()

    def usv_rpy(self) -> np.ndarray:
        """True roll, pitch, yaw of the USV (rad), ZYX convention."""
        R = self.data.ptr.xmat[self.index.usv_body].reshape(3, 3)
        return np.array([math.atan2(R[2, 1], R[2, 2]),
                         -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                         math.atan2(R[1, 0], R[0, 0])])

    def auv_thrusts(self) -> np.ndarray:
        """Actual (lagged) thrust of every AUV thruster (N, 8) (N)."""
        return self.data.ptr.actuator_force[self.index.auv_act].copy()

    def set_auv_positions(self, positions: np.ndarray) -> None:
        """Places the AUVs at ``positions`` (N, 3) (m, world), level and facing +x."""
        q = self.data.ptr.qpos
        for k, a in enumerate(self.index.auv_qpos):
            q[a : a + 3] = positions[k]
            q[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)

    def set_usv_position(self, xy: np.ndarray) -> None:
        """Moves the USV horizontally to ``xy`` (m, world)."""
        a = self.index.usv_qpos
        self.data.ptr.qpos[a : a + 2] = xy


@dataclass(frozen=True)
class TaskConfig:
    """Everything the data-collection task can be configured with (validated)."""

    n_auvs: int = integer_in(1, MAX_AUVS, 2)
    """Number of AUVs, 1..4."""
    sea: str | SeaConfig = "extreme"
    """Sea preset (``usvauv_mj.hydro.seas.SEA_PRESETS``), or a full
    :class:`~usvauv_mj.hydro.seas.SeaConfig`."""
    sea_overrides: SeaParameters | dict = field(default_factory=SeaParameters)
    """Sea parameters set over the preset, e.g. ``{"hs_m": 5.0, "vortex_count": 2}``
    (:class:`~usvauv_mj.hydro.sea_params.SeaParameters`; a dict is converted; names and
    ranges: ``SEA_PARAMETER_RANGES``)."""
    sea_ranges: SeaRandomization | dict = field(default_factory=SeaRandomization)
    """Domain randomisation: ``{parameter: (lo, hi)}`` drawn uniformly at every reset from
    the task's random state, before any other draw of the episode, in the order of
    ``SEA_PARAMETERS`` (:class:`~usvauv_mj.hydro.sea_params.SeaRandomization`); empty: the
    sea is drawn as the preset always was."""
    usv_planner: str = choice("fim", PLANNERS, message=UNKNOWN, expected=", ".join(PLANNERS))
    """``fim``, ``fixed_origin``, ``fixed_center``, ``external``, or a learned USV: ``td3_rs``,
    ``td3_rd`` (:class:`~usvauv_mj.planning.planner.LearnedUsvPlanner`)."""
    planner_kwargs: dict = field(default_factory=dict)
    """Extra arguments of the planner (e.g. ``nit``, ``criterion``)."""
    replan_interval_steps: int = integer_in(1, 10**7, 10)
    """Control steps between two USV replans."""
    control_timestep_s: float = finite_in(0.0, 3600.0, 1.0, lo_open=True, unit="s")
    """One RL step (s) (paper Table II)."""
    episode_steps: int = integer_in(1, 10**7, 1000)
    """Steps per episode (paper Table II)."""
    physics_timestep_s: float = finite_in(0.0, 0.1, 0.01, lo_open=True, unit="s")
    min_speed_m_s: float = in_range(0.0, V_MAX_M_S, V_MIN_M_S, hi_open=True, kinds=(int, float),
                                    expected=f"[0, {V_MAX_M_S}) m/s")
    """Speed of ``v_norm = -1`` (eq. 22; the top is ``V_MAX_M_S``) (m/s)."""
    cruise_depth_m: float = finite_in(-115.0, -2.0, -100.0, lo_open=True, hi_open=True, unit="m")
    """AUV cruise depth (m): 20 m above the seabed, close enough for the node uplink."""
    service_radius_m: float = finite_in(0.0, 50.0, 6.0, lo_open=True, unit="m")
    """R_dc: horizontal distance to the target at which the upload starts (m)."""
    collision_distance_m: float = finite_in(0.0, 100.0, 5.0, unit="m")
    """Distance below which two AUVs count as colliding (metric) (m)."""
    use_ekf: bool = True
    """Fuse dead reckoning with the USBL fixes (False: raw fixes)."""
    observation: str | None = None
    """Which per-AUV observation the observation dict carries: ``state`` or ``team``
    (``OBSERVATIONS``), or None for both. The wrappers take their own ``observation=``."""
    reward: RewardWeights | dict | str = field(default_factory=RewardWeights)
    """Weights and form of the reward terms: a :class:`RewardWeights`, a dict of its fields
    over the defaults (e.g. ``{"energy": 0.0, "collision": 2.0}``), ``"default"`` or
    ``"paper"`` (``RewardWeights.paper()``: eq. 24 literally). Converted to a
    ``RewardWeights``."""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    """The sensor field."""
    auv_nav: AuvNavConfig = field(default_factory=AuvNavConfig)
    """The AUVs' DVL, depth sensor and AHRS (fused by the EKF)."""
    usbl: UsblConfig = field(default_factory=UsblConfig)
    """The USV's USBL (the FIM planner models the same one)."""
    usv_nav: UsvNavConfig = field(default_factory=UsvNavConfig)
    """The USV's GNSS and attitude sensors."""
    uplink: UplinkConfig = field(default_factory=UplinkConfig)

    def __post_init__(self) -> None:
        validate_fields(self)  # the types, then each field's declared range
        self._normalise_sea_and_reward()
        if not isinstance(self.planner_kwargs, dict) or not all(
                isinstance(k, str) for k in self.planner_kwargs):
            raise TypeError(f"planner_kwargs = {self.planner_kwargs!r}; expected a dict of "
                            "planner options (e.g. {'nit': 12})")
        for name, cls in (("reward", RewardWeights), ("network", NetworkConfig),
                          ("uplink", UplinkConfig), ("auv_nav", AuvNavConfig),
                          ("usbl", UsblConfig), ("usv_nav", UsvNavConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} = {getattr(self, name)!r}; expected a {cls.__name__}")
        if isinstance(self.planner_kwargs, dict) and "usbl" in self.planner_kwargs:
            raise ValueError("planner_kwargs['usbl'] is not an option: the planner models the "
                             "task's USBL; set TaskConfig.usbl")
        if self.n_auvs > len(self.usbl.frequencies_hz):
            raise ValueError(f"n_auvs = {self.n_auvs} needs as many USBL channels; "
                             f"usbl.frequencies_hz has {len(self.usbl.frequencies_hz)}")
        ratio = self.control_timestep_s / self.physics_timestep_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"control_timestep_s = {self.control_timestep_s} must be a positive multiple "
                f"of physics_timestep_s = {self.physics_timestep_s}"
            )
        if self.observation is not None:
            check_observation(self.observation, OBSERVATIONS)
        for name, cls in (("reward", RewardWeights), ("network", NetworkConfig),
                          ("uplink", UplinkConfig)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"{name} = {getattr(self, name)!r}; expected a {cls.__name__}")

    def _normalise_sea_and_reward(self) -> None:
        """Converts ``sea_overrides``, ``sea_ranges`` and ``reward`` given as dicts (or a
        reward name) to their dataclasses and checks that the sea can take them, at every
        draw the ranges allow (their corners bound the joint limits)."""
        from usvauv_mj.hydro.sea_params import preset_config, resolve_sea_config
        from usvauv_mj.hydro.seas import SEA_PRESETS

        if isinstance(self.sea, str):
            if self.sea not in SEA_PRESETS:
                raise ValueError(f"unknown sea {self.sea!r}; known presets: "
                                 f"{', '.join(SEA_PRESETS)}")
        elif not isinstance(self.sea, SeaConfig):
            raise TypeError(f"sea = {self.sea!r}; expected a preset name "
                            f"({', '.join(SEA_PRESETS)}) or a SeaConfig")
        if isinstance(self.sea_overrides, dict):
            object.__setattr__(self, "sea_overrides", SeaParameters.from_dict(self.sea_overrides))
        elif not isinstance(self.sea_overrides, SeaParameters):
            raise TypeError(f"sea_overrides = {self.sea_overrides!r}; expected a dict or a "
                            "SeaParameters")
        if isinstance(self.sea_ranges, dict):
            object.__setattr__(self, "sea_ranges", SeaRandomization.from_dict(self.sea_ranges))
        elif not isinstance(self.sea_ranges, SeaRandomization):
            raise TypeError(f"sea_ranges = {self.sea_ranges!r}; expected a dict "
                            "{parameter: (lo, hi)} or a SeaRandomization")
        both = sorted(set(self.sea_overrides.as_dict()) & set(self.sea_ranges.names))
        if both:
            raise ValueError(f"sea parameter(s) {', '.join(both)} both fixed in sea_overrides "
                             "and randomised in sea_ranges; give each in one of them")
        base = preset_config(self.sea)
        draws = self.sea_ranges.corners() if self.sea_ranges else (SeaParameters(),)
        for corner in draws:
            try:
                resolve_sea_config(base, self.sea_overrides.merged(corner))
            except ValueError as exc:
                if not self.sea_ranges:
                    raise
                raise ValueError(f"sea_ranges allow a draw the sea cannot take "
                                 f"({corner.as_dict()}): {exc}") from None
        if isinstance(self.reward, str):
            forms = {"default": RewardWeights, "paper": RewardWeights.paper}
            if self.reward not in forms:
                raise ValueError(f"reward = {self.reward!r}; expected a RewardWeights, a dict "
                                 "of its fields, 'default' or 'paper'")
            object.__setattr__(self, "reward", forms[self.reward]())
        elif isinstance(self.reward, dict):
            object.__setattr__(self, "reward", RewardWeights.with_overrides(self.reward))

    def episode_sea_parameters(self, random: np.random.RandomState) -> SeaParameters:
        """The sea parameters of a new episode: ``sea_overrides`` with the ranges' draws
        from ``random`` on top (no draw without ranges)."""
        if not self.sea_ranges:
            return self.sea_overrides
        return self.sea_overrides.merged(self.sea_ranges.draw(random))


class DataCollection(base.Task):
    """Multi-AUV data collection from seabed sensor nodes with a USV positioning the AUVs."""

    def __init__(self, config: TaskConfig, random=None) -> None:
        super().__init__(random=random)
        self.config = config
        self.n = config.n_auvs
        self.network = SensorNetwork(config.network)
        self.uploads = Uploads(self.network, config.uplink, config.service_radius_m,
                               config.control_timestep_s)
        self.usbl = Usbl(config.usbl)
        self.nav = UsvNavSensors(config.usv_nav)
        self.auv_nav = AuvNavSensors(config.auv_nav)
        self.planner: Planner = make_planner(config.usv_planner, usbl=self.usbl.config,
                                             **config.planner_kwargs)
        self.sea = None  # built on first reset (at every reset with sea_ranges)
        self.sea_parameters: SeaParameters = config.sea_overrides
        """The sea parameters of the current episode (``sea_overrides`` and this episode's
        draws from ``sea_ranges``)."""
        self.failure: str | None = None
        self.last_reward_terms: dict[str, np.ndarray] = {}
        self._reward_term_sums: dict[str, np.ndarray] | None = None
        self._metrics: EpisodeMetrics | None = None
        self._record: StepRecord | None = None
        self._record_fields: dict | None = None  # the next record's fields, until read
        self.profile: dict[str, float] | None = None
        """If a dict, the seconds spent planning (``planner``) and in the USBL ping, navigation
        sensors and EKF (``usbl_ekf``) accumulate in it (``usvauv-mj bench env``)."""

    # -- seeding -----------------------------------------------------------------------------
    def reseed(self, seed) -> None:
        """Replaces the task's random state (``self.random``), from which every random draw
        of the next episode comes: an int seed or a ``numpy.random.RandomState``.

        Raises:
            ValueError: neither an int nor a RandomState.
        """
        if isinstance(seed, np.random.RandomState):
            self._random = seed
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            self._random = np.random.RandomState(int(seed))
        else:
            raise ValueError(f"seed = {seed!r}; expected an int or a numpy.random.RandomState")

    # -- the parts' state, read-only ---------------------------------------------------------
    @property
    def servicing(self) -> np.ndarray:
        """Whether each AUV hovers over its target uploading (N,) bool."""
        return self.uploads.servicing

    @property
    def service_rate(self) -> np.ndarray:
        """Rate of each AUV's current or last upload (N,) (bit/s)."""
        return self.uploads.rate_bps

    # -- episode -----------------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        from usvauv_mj.hydro.sea_params import build_sea

        cfg, rnd, n = self.config, self.random, self.n
        if physics.simulation is None:
            physics.attach(AutopilotConfig(), n)
        if self.sea is None or cfg.sea_ranges:
            # the ranges' draws come first, before the sea's own (none without ranges)
            self.sea_parameters = cfg.episode_sea_parameters(rnd)
            self.sea = build_sea(cfg.sea, self.sea_parameters)
        sim = physics.simulation
        sim.sea = self.sea
        sim.snapshot = None
        sim.failure = None
        physics.set_render_source(self)
        self.failure = None
        self.sea.reset(rnd, 0.0)
        self.network.reset(rnd, n)
        self.planner.reset(rnd)
        # AUVs start at cruise depth, spread inside the area (30 m from its edges); the USV
        # within 20 m of the centre
        size = np.array([DOMAIN.x_m, DOMAIN.y_m])
        start = rnd.uniform(np.full(2, 30.0), size - 30.0, size=(n, 2))
        physics.set_auv_positions(np.column_stack([start, np.full(n, cfg.cruise_depth_m)]))
        physics.set_usv_position(rnd.uniform(size / 2 - 20.0, size / 2 + 20.0, size=2))
        place_on_surface(physics.model.ptr, physics.data.ptr, self.sea)
        sim.reset_energy()
        ap = physics.autopilot
        ap.reset()
        ap.track(np.zeros(n), np.zeros(n), np.full(n, cfg.cruise_depth_m))
        mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        self.step_count = 0
        self.uploads.reset(n)
        self.commanded = np.zeros((n, 2))  # speed (m/s), heading (rad) of the last action
        self.ekf = AuvEkf(self.usbl, n) if cfg.use_ekf else None
        self.estimate = None
        self._ping(physics, first=True)
        self.network.assign(self.estimate[:, :2], np.arange(n))
        self._prev_true = physics.auv_positions()
        self._metrics = EpisodeMetrics(n, cfg.control_timestep_s, cfg.collision_distance_m)
        self.last_reward_terms = {}
        # the sums by name are the rows of one array, to which a step adds its terms at once
        self._reward_term_table = np.zeros((len(REWARD_TERMS), n))
        self._reward_term_sums = dict(zip(REWARD_TERMS, self._reward_term_table, strict=True))
        self.reward = np.zeros(n)
        self.usv_waypoint = None
        self.criterion_value = float("nan")
        self._plan(physics)
        self._border = self._border_flags(self.estimate)
        self._emit(physics, self._prev_true)

    def _ping(self, physics: Physics, first: bool = False, true: np.ndarray | None = None
              ) -> None:
        """One USBL ping of every AUV from the USV, the AUVs' own navigation sensors, and the
        position estimate: one compiled call (:class:`usvauv_mj.sensing.ping.UsblPing`).
        ``true``: ``physics.auv_positions()`` if the caller has it (read, never written)."""
        self._run_ping(physics, first, reference=False, true=true)

    def _ping_reference(self, physics: Physics, first: bool = False,
                        true: np.ndarray | None = None) -> None:
        """:meth:`_ping` through the NumPy code the kernel reproduces
        (:func:`usvauv_mj.sensing.ping.ping_reference`: the same draws and, on x86-64 with
        FMA, the same bits); tests swap it in for ``_ping``."""
        self._run_ping(physics, first, reference=True, true=true)

    def _run_ping(self, physics: Physics, first: bool, reference: bool,
                  true: np.ndarray | None = None) -> None:
        usv, rpy = physics.usv_position(), physics.usv_rpy()
        if true is None:
            true = physics.auv_positions()
        args = (usv, rpy, true, None if first else physics.auv_velocities(),
                physics.auv_yaws(), self.random)
        prev = (None, None) if first else (self.estimate, self.gps)
        if reference:
            r = ping_reference(self.usbl, self.nav, self.auv_nav, self.ekf,
                               self.config.control_timestep_s, *args, first, *prev)
        else:
            if first or getattr(self, "_pinger", None) is None:
                self._pinger = UsblPing(self.usbl, self.nav, self.auv_nav, self.n,
                                        self.config.control_timestep_s)
            r = self._pinger.ping(*args, self.ekf, first, *prev)
        # the USV's own navigation (what an RL-driven USV observes, usv_agent.UsvView):
        # velocity over ground from the GPS fixes, heading from the attitude sensor
        self.usv_velocity_estimate, self.usv_rpy_estimate = r.usv_velocity, r.rpy
        self.usv_true_xy = usv[:2]
        self.last_measurement, self.gps, self.fix = r.measurement, r.gps, r.fix
        self.heading_estimate = r.heading
        self.velocity_estimate, self.estimate = r.velocity_estimate, r.estimate

    def _timed(self, part: str, fn, *args) -> None:
        prof = self.profile
        if prof is None:
            fn(*args)
            return
        t0 = time.perf_counter()
        fn(*args)
        prof[part] = prof.get(part, 0.0) + (time.perf_counter() - t0)

    def usv_view(self):
        """What the USV knows now (:class:`usvauv_mj.planning.usv_agent.UsvView`): its GPS fix
        and GPS velocity, its measured heading, the AUVs' estimates and their targets."""
        from usvauv_mj.planning.usv_agent import UsvView

        net, est = self.network, self.estimate
        has = net.target >= 0
        tgt = np.where(has[:, None], net.xy[np.maximum(net.target, 0)], est[:, :2])
        return UsvView(gps_xy=np.asarray(self.gps, float)[:2].copy(),
                       velocity_xy=self.usv_velocity_estimate.copy(),
                       heading_rad=float(self.usv_rpy_estimate[2]),
                       auv_xy=est[:, :2].copy(), target_xy=tgt)

    def set_usv_waypoint(self, physics: Physics, xy) -> None:
        """Steers the USV to ``xy`` (m) now, for an ``external`` planner (which then holds it
        at its replans): what an agent outside the task does at a decision.

        Raises:
            ValueError: another planner, or not 2 finite numbers.
        """
        if not hasattr(self.planner, "set_waypoint"):
            raise ValueError(f"set_usv_waypoint needs usv_planner='external', not "
                             f"{self.config.usv_planner!r}")
        self.planner.set_waypoint(xy)
        self.usv_waypoint = np.asarray(xy, float).copy()
        physics.autopilot.set_usv_waypoint(self.usv_waypoint)

    def _plan(self, physics: Physics) -> None:
        observe = getattr(self.planner, "observe", None)
        if observe is not None:  # a learned USV decides from the task's state (usv_agent)
            observe(self.usv_view())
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
        return self._learner_keys({
            "state": specs.Array((n, state_dim(n)), np.float64, name="state"),
            "team": specs.Array((n, team_dim()), np.float64, name="team"),
            "position_estimate": specs.Array((n, 3), np.float64, name="position_estimate"),
            "target_position": specs.Array((n, 2), np.float64, name="target_position"),
            "servicing": specs.Array((n,), np.float64, name="servicing"),
            "usv_position": specs.Array((3,), np.float64, name="usv_position"),
        })

    def _learner_keys(self, obs: dict) -> dict:
        """``obs`` without the per-AUV observation ``TaskConfig.observation`` leaves out."""
        keep = self.config.observation
        if keep is not None:
            for kind in OBSERVATIONS:
                if kind != keep:
                    del obs[kind]
        return obs

    def reward_spec(self) -> specs.Array:
        return specs.Array((self.n,), np.float64, name="reward")

    # -- step --------------------------------------------------------------------------------
    def before_step(self, action, physics: Physics) -> None:
        cfg = self.config
        a = check_action(action, self.n)
        physics.hydro.check_callback()  # refuse before any state changes
        speed, heading = action_to_command(a, v_min=cfg.min_speed_m_s)
        commanded = self.commanded = np.empty((len(speed), 2))  # column_stack's values
        commanded[:, 0] = speed
        commanded[:, 1] = heading
        ap = physics.autopilot
        if not self.servicing.any():  # every AUV moves (which=None: all, in index order)
            ap.track(speed, heading, cfg.cruise_depth_m)
        else:
            moving = np.flatnonzero(~self.servicing)
            if moving.size:
                ap.track(speed[moving], heading[moving], cfg.cruise_depth_m, which=moving)
        if self.step_count % cfg.replan_interval_steps == 0 and self.step_count > 0:
            self._timed("planner", self._plan, physics)
        # the ocean is refreshed by the simulation at the start of the physics step
        self._energy_before = physics.energy_j.copy()

    def after_step(self, physics: Physics) -> None:
        cfg, net = self.config, self.network
        self.step_count += 1
        if physics.failure:
            self.failure = physics.failure
        true = physics.auv_positions()
        energy = physics.energy_j - self._energy_before
        net.generate(self.random)
        self._timed("usbl_ekf", self._ping, physics, False, true)
        # service: upload while hovering, then empty the buffer and pick a new target
        ev = self.uploads.step(true, self.estimate[:, :2])
        for k in ev.finished:
            self._metrics.add_service(self.service_rate[k])
        for k, node in ev.started:
            physics.autopilot.hold(net.xy[node][None], cfg.cruise_depth_m, which=[k])
        if ev.reassigned:
            moving = np.array([k for k in ev.reassigned if not self.servicing[k]], dtype=int)
            physics.autopilot.track(self.commanded[moving, 0], self.commanded[moving, 1],
                                    cfg.cruise_depth_m, which=moving)
        # reward terms (true geometry), I_border, terminations and the metrics' accumulators
        # in one compiled pass (step_kernel; bit for bit the NumPy functions of reward.py,
        # metrics.py and the task's border prediction and terminations, its oracle)
        out = step_bookkeeping(
            cfg.reward, self._metrics, true_m=true, prev_true_m=self._prev_true,
            estimate_m=self.estimate, target=net.target, node_xy_m=net.xy,
            commanded=self.commanded, energy_j=energy, transmitted=ev.transmitted,
            n_full=net.n_full, diverged=bool(physics.failure),
            control_timestep_s=cfg.control_timestep_s)
        self._border = out.border
        if out.surfaced.size:
            self.failure = self.failure or f"AUV(s) {out.surfaced.tolist()} left the water"
        if out.far.size:
            self.failure = self.failure or f"AUV(s) {out.far.tolist()} left the area by > 50 m"
        self.last_reward_terms = out.terms
        self._reward_term_table += out.table  # each term's sum, as sums[k] += term adds it
        self.reward = out.reward
        self._prev_true = true
        self._emit(physics, true)

    def _border_flags(self, est: np.ndarray) -> np.ndarray:
        """I_border: the next position predicted from the commanded speed and heading lies
        outside [0, X_max] x [0, Y_max] (paper §IV.C)."""
        dt = self.config.control_timestep_s
        v, th = self.commanded[:, 0], self.commanded[:, 1]
        nxt = est[:, :2] + (v * dt)[:, None] * np.column_stack([np.cos(th), np.sin(th)])
        return DOMAIN.outside(nxt).astype(float)

    @property
    def metrics(self) -> dict | None:
        """The episode metrics after the last step (None before the first step of an
        episode): :meth:`episode_metrics`, computed when read."""
        rec = self.last_record
        if rec is None or rec.step == 0 or getattr(self, "_metrics", None) is None:
            return None
        return rec.metrics

    def episode_metrics(self) -> dict:
        """SDR (Mbps), EC (W), ARPT, SSN, trajectory lengths, collisions, border violations
        and mean USBL positioning error per AUV, over the steps so far
        (:class:`~usvauv_mj.suite.metrics.EpisodeMetrics`).

        Raises:
            RuntimeError: no episode yet (call ``env.reset()`` first).
        """
        if getattr(self, "_metrics", None) is None:
            raise RuntimeError("episode_metrics() needs an episode: call env.reset() first")
        return self._metrics.as_dict()

    def episode_reward_terms(self) -> dict[str, list[float]]:
        """Each reward term (:data:`~usvauv_mj.suite.reward.REWARD_TERMS`, signs included)
        summed over the steps of the episode so far, per AUV: the parts of each AUV's return
        (summed over the terms, they give it).

        Raises:
            RuntimeError: no episode yet (call ``env.reset()`` first).
        """
        if self._reward_term_sums is None:
            raise RuntimeError("episode_reward_terms() needs an episode: call env.reset() "
                               "first")
        return {k: v.tolist() for k, v in self._reward_term_sums.items()}

    @property
    def last_record(self) -> StepRecord | None:
        """The record of the last step (or of the reset; None before the first reset),
        built when first read from what the step left (:meth:`_emit`)."""
        fields = self._record_fields
        if fields is not None:
            self._record = StepRecord.from_fields(fields)
            self._record_fields = None
        return self._record

    def _emit(self, physics: Physics, true: np.ndarray) -> None:
        """Gathers :attr:`last_record`'s fields (the record itself is built when read).
        The arrays the task replaces every step (positions, estimates, the ping, the
        command, the reward and its terms) are handed over as they are, since nothing
        writes into them afterwards; the ones it updates in place (buffers, targets, upload
        state) are copied now."""
        net = self.network
        terms = self.last_reward_terms or {k: np.zeros(self.n) for k in REWARD_TERMS}
        self._record = None
        self._record_fields = dict(
            step=self.step_count, t_s=float(physics.data.ptr.time), auv_true_m=true,
            estimate_m=self.estimate, velocity_estimate_m_s=self.velocity_estimate,
            heading_estimate_rad=self.heading_estimate, usbl=self.last_measurement,
            gps_m=self.gps, fix_m=self.fix, commanded=self.commanded,
            planner=self.config.usv_planner, waypoint_m=self.usv_waypoint,
            criterion_value=float(self.criterion_value),
            node_positions_m=net.positions, node_rates_per_step=net.rates,
            buffers_units=net.buffers.copy(), n_full=net.n_full, target=net.target.copy(),
            servicing=self.servicing.copy(), service_rate_bps=self.service_rate.copy(),
            reward=self.reward, reward_terms=dict(terms), failure=self.failure,
            metrics_snapshot=self._metrics.snapshot())

    # -- outputs -----------------------------------------------------------------------------
    def get_observation(self, physics: Physics) -> dict:
        net = self.network
        est = self.estimate
        tgt_xy = net.xy[np.maximum(net.target, 0)]
        state, team = observe(est, self.velocity_estimate, self.heading_estimate, tgt_xy,
                              net.n_full / net.config.n_nodes, self._border, _B_NORM,
                              V_MAX_M_S)
        return self._learner_keys({
            "state": state,
            "team": team,
            "position_estimate": est.copy(),
            "target_position": tgt_xy,
            "servicing": self.servicing.astype(np.float64),
            "usv_position": np.asarray(self.gps, float).copy(),
        })

    def observation_layout(self, kind: str | None = None) -> Layout:
        """The entries of one AUV's ``kind`` vector (default: ``TaskConfig.observation``, or
        ``state``) for this task's N: :func:`~usvauv_mj.suite.observations.observation_layout`.

        Raises:
            ValueError: an unknown kind.
        """
        kind = kind or self.config.observation or "state"
        return observation_layout(check_observation(kind, OBSERVATIONS), self.n)

    def state_layout(self) -> Layout:
        """The entries of :meth:`global_state`
        (:func:`~usvauv_mj.suite.global_state.state_layout` for this N and node count)."""
        from usvauv_mj.suite.global_state import state_layout

        return state_layout(self.n, self.config.network.n_nodes)

    def global_state(self, physics: Physics) -> np.ndarray:
        """The global state of the task now, for a centralised critic (true positions and
        velocities of every vehicle, targets, uploads, buffers; layout
        :meth:`state_layout`): :func:`usvauv_mj.suite.global_state.global_state`. It reads
        and draws nothing that the episode depends on.

        Raises:
            RuntimeError: no episode yet (call ``env.reset()`` first).
        """
        from usvauv_mj.suite.global_state import global_state

        return global_state(self, physics)

    def observation_reference(self) -> dict:
        """``state`` and ``team`` computed with the NumPy functions
        (:func:`~usvauv_mj.suite.observations.own_features`,
        :func:`~usvauv_mj.suite.observations.team_features`): the oracle of the compiled
        :func:`~usvauv_mj.suite.observations.observe` that :meth:`get_observation` uses."""
        n, net = self.n, self.network
        est = self.estimate
        p = est[:, :2] / _B_NORM
        others = [np.delete(p, k, axis=0) - p[k] for k in range(n)]
        tgt_xy = net.xy[np.maximum(net.target, 0)]
        rel_tgt = tgt_xy / _B_NORM - p
        rho = net.n_full / net.config.n_nodes
        vel = self.velocity_estimate[:, :2]
        own = own_features(p, rel_tgt, rho, self._border, vel / V_MAX_M_S,
                           self.heading_estimate)
        state = np.concatenate([
            np.stack([o.reshape(-1) for o in others]) if n > 1 else np.zeros((1, 0)),
            own], axis=1)
        return {"state": state, "team": team_features(own, est, vel, V_MAX_M_S)}

    def get_reward(self, physics: Physics) -> np.ndarray:
        del physics
        return self.reward

    def get_termination(self, physics: Physics):
        del physics
        if self.failure:
            return 0.0
        return None


class Environment(control.Environment):
    """``control.Environment`` whose reward spec is the task's per-AUV array.

    It cannot be copied or pickled (``TypeError``, see :meth:`Physics.copy`): vectorised or
    remote workers build their own with ``suite.load`` and a seed.
    """

    def __reduce_ex__(self, protocol):
        raise TypeError(Physics._NO_COPY.replace("physics", "environments", 1))

    def __deepcopy__(self, memo):
        raise TypeError(Physics._NO_COPY.replace("physics", "environments", 1))

    def reward_spec(self):
        return self._task.reward_spec()


def _check_random(random) -> None:
    if random is None or isinstance(random, np.random.RandomState):
        return
    if isinstance(random, bool) or not isinstance(random, int | np.integer):
        raise TypeError(f"random = {random!r}; expected None, an integer seed in 0..2**32 - 1 "
                        "or a numpy.random.RandomState")
    if not 0 <= int(random) <= 2**32 - 1:
        raise ValueError(f"random = {random!r}; expected an integer seed in 0..2**32 - 1")


@SUITE.add("benchmarking")
def data_collection(n_auvs: int = 2, sea: str = "extreme", usv_planner: str = "fim",
                    random=None, environment_kwargs=None, **config) -> control.Environment:
    """The IoUT data-collection task (see the module docstring).

    Raises:
        ValueError, TypeError: a bad option (the message names it), including ``random``,
            which must be None, an integer seed in 0..2**32 - 1 or a ``numpy`` RandomState.
    """
    _check_random(random)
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

