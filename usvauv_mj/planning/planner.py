"""USV waypoint planners: the FIM planner (differential evolution) and fixed baselines.

Every planner implements :class:`Planner`: ``reset(random)`` at the start of an episode,
``plan(usv_xyz, auv_xyz_estimates, t_s)`` at every control step (it returns the current
waypoint and replans only every ``replan_interval_s``), and ``last_criterion_value``. An
RL-driven USV implements the same interface (:class:`LearnedUsvPlanner`, the paper's TD3-R/S
and TD3-R/D) or drives :class:`ExternalPlanner` (the TorchRL environment that trains it).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from usvauv_mj.control.allocation import USV_CRUISE_SPEED_M_S
from usvauv_mj.domain import DOMAIN
from usvauv_mj.planning import de
from usvauv_mj.planning.fim import (
    CRITERIA,
    CRITERION_SENSE,
    _fim_entries,
    cost_from_fim,
    criterion_value,
    validate_criterion,
)
from usvauv_mj.planning.usv_agent import (
    LEARNED_USV_PLANNERS,
    UsvAgentConfig,
    action_to_waypoint,
    load_usv_actor,
    usv_observation,
)
from usvauv_mj.sensing import HYDROPHONE_SPACING_M, SOUND_SPEED_M_S, UsblConfig
from usvauv_mj.validate import (
    MUST_BE,
    UNKNOWN,
    check_vec3,
    choice,
    constrained,
    validate_fields,
)

__all__ = [
    "DEFAULT_AREA",
    "PLANNERS",
    "RUN_PLANNERS",
    "Planner",
    "FimPlannerConfig",
    "FimPlanner",
    "FixedPlanner",
    "ExternalPlanner",
    "LearnedUsvPlanner",
    "LEARNED_USV_PLANNERS",
    "make_planner",
    "make_objective",
    "OPTIMISERS",
]

#: Operating area ((x_min, x_max), (y_min, y_max)) in metres (paper Table II).
DEFAULT_AREA = DOMAIN.area
#: The FIM planner's optimisers: the compiled DE (:mod:`usvauv_mj.planning.de`) and scipy's.
OPTIMISERS = ("native", "scipy")
#: Names accepted by :func:`make_planner`.
PLANNERS = ("fim", "fixed_origin", "fixed_center", "external", *LEARNED_USV_PLANNERS)
#: The planners that steer the USV alone, every one but ``external`` (which needs a caller that
#: sets the waypoints): the ``--planner`` choices of ``usvauv-mj run`` and the training scripts.
RUN_PLANNERS = tuple(p for p in PLANNERS if p != "external")

Area = tuple[tuple[float, float], tuple[float, float]]


def _check_area(area: Area) -> Area:
    try:
        (x0, x1), (y0, y1) = area
    except (TypeError, ValueError):
        raise ValueError(f"area = {area!r} must be ((x_min, x_max), (y_min, y_max))") from None
    vals = (float(x0), float(x1), float(y0), float(y1))
    if not all(math.isfinite(v) for v in vals) or not (vals[0] < vals[1] and vals[2] < vals[3]):
        raise ValueError(f"area = {area!r} must be finite with x_min < x_max and y_min < y_max")
    return ((vals[0], vals[1]), (vals[2], vals[3]))


class Planner(abc.ABC):
    """Interface of a USV waypoint planner (FIM, fixed, RL-driven)."""

    #: Short name used in logs and tables.
    name: str = "planner"

    def __init__(self) -> None:
        self.last_criterion_value: float | None = None
        """Value of the planner's criterion at its last waypoint (None if it has none)."""
        self._random: np.random.RandomState | None = None

    def reset(self, random: np.random.RandomState) -> None:
        """Starts an episode; every random draw of the planner comes from ``random``."""
        if not isinstance(random, np.random.RandomState):
            raise ValueError(f"random must be a numpy.random.RandomState, got {type(random)!r}")
        self._random = random
        self.last_criterion_value = None

    @abc.abstractmethod
    def plan(self, usv_xyz: np.ndarray, auv_xyz_estimates: np.ndarray, t_s: float) -> np.ndarray:
        """Waypoint for the USV.

        Args:
            usv_xyz: USV position (m), (3,), world frame (its own GPS fix).
            auv_xyz_estimates: Estimated AUV positions (m), (N, 3), world; AUV k uses USBL
                channel k; rows with NaN (no fix yet) are ignored.
            t_s: Simulation time (s).

        Returns:
            Horizontal waypoint (m), (2,), world frame.
        """


@dataclass(frozen=True)
class FimPlannerConfig:
    """Parameters of :class:`FimPlanner`."""

    criterion: str = choice("aopt", CRITERIA, message=UNKNOWN, expected=", ".join(CRITERIA))
    """Planning criterion, one of ``fim.CRITERIA`` (aopt gave the lowest positioning error)."""
    nit: int = constrained(24, ge=1, message=MUST_BE, expected="an integer >= 1")
    """Differential-evolution generations (scipy ``maxiter``); paper: 6/12/18/24."""
    popsize: int = constrained(15, ge=2, message=MUST_BE, expected="an integer >= 2")
    """Population multiplier (scipy ``popsize``): 15 x 2 = 30 candidates per generation."""
    max_speed_m_s: float = constrained(USV_CRUISE_SPEED_M_S, gt=0, message=MUST_BE,
                                       expected="finite and > 0")
    """USV speed (m/s) that bounds the reachable square between two replans: the guidance's
    cruise speed (:data:`~usvauv_mj.control.autopilot.USV_CRUISE_SPEED_M_S`)."""
    replan_interval_s: float = constrained(10.0, gt=0, message=MUST_BE, expected="finite and > 0")
    """Time between two optimisations (s); the waypoint is held in between."""
    area: Area = DEFAULT_AREA
    """Operating area ((x_min, x_max), (y_min, y_max)) (m)."""
    usbl: UsblConfig = field(default_factory=UsblConfig)
    """The USBL whose channels (AUV k: ``frequencies_hz[k]``), sound speed and hydrophone
    spacing the FIM models: the task hands in its own, so the two never disagree."""
    sigma_rad: float = constrained(0.02, gt=0, message=MUST_BE, expected="finite and > 0")
    """Constant phase noise std (rad) of the FIM; it does not move the optimum."""
    polish: bool = False
    """Finish with L-BFGS-B (scipy ``polish``, both optimisers); off: DE alone meets the 1 m
    test, faster."""
    init: str = choice("latinhypercube", ("latinhypercube", "sobol", "halton", "random"),
                       message=MUST_BE, expected="latinhypercube, sobol, halton or random")
    """scipy DE ``init`` strategy (``latinhypercube``, ``sobol``, ``halton``, ``random``)."""
    optimiser: str = choice("native", OPTIMISERS)
    """``native``: the DE as one compiled kernel (:func:`usvauv_mj.planning.de.solve`, about
    100 x faster); ``scipy``: ``scipy.optimize.differential_evolution``. The same algorithm
    and options; their random streams differ, so a seed gives each its own optimum."""

    @property
    def frequencies_hz(self) -> tuple[float, ...]:
        """USBL channel of AUV k (Hz), from :attr:`usbl`."""
        return tuple(self.usbl.frequencies_hz)

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (usbl a UsblConfig), then each field's range
        object.__setattr__(self, "area", _check_area(self.area))


def make_objective(
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    criterion: str,
    sigma_rad: float = 0.02,
    usv_z: float = 0.0,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
    vectorized: bool = True,
) -> Callable[[np.ndarray], np.ndarray | float]:
    """Objective for ``scipy.optimize.differential_evolution`` (inputs not re-validated).

    The native optimiser evaluates the same cost inside its kernel
    (:func:`usvauv_mj.planning.de.fim_cost`).

    Args:
        auv_xyz: AUV positions (m), (N, 3), finite.
        frequency_hz: Channel of each AUV (Hz), (N,).
        criterion: One of ``fim.CRITERIA``.
        sigma_rad: Constant phase noise (rad).
        usv_z: Array height (m).
        sound_speed_m_s: Speed of sound (m/s).
        spacing_m: Hydrophone spacing (m).
        vectorized: True: ``f(x)`` with ``x`` of shape (2, S) returns (S,) costs in one numpy
            pass (scipy's ``vectorized=True`` layout); False: the plain scalar objective of one
            candidate (2,), through the per-AUV FIM matrices, for comparison.

    Returns:
        The objective (cost to minimise).
    """
    validate_criterion(criterion)
    auv = np.ascontiguousarray(auv_xyz, dtype=float)
    freq = np.asarray(frequency_hz, dtype=float)
    scale2 = (2.0 * np.pi * freq * spacing_m / (sound_speed_m_s * sigma_rad)) ** 2
    if vectorized:

        def objective(x: np.ndarray) -> np.ndarray:
            return cost_from_fim(*_fim_entries(x.reshape(2, -1).T, usv_z, auv, scale2), criterion)

        return objective

    from usvauv_mj.planning.fim import fisher_information

    def scalar_objective(x: np.ndarray) -> float:
        j = fisher_information(
            np.array([x[0], x[1], usv_z]), auv, freq, sigma_rad, sound_speed_m_s, spacing_m
        )
        return float(cost_from_fim(j[:, 0, 0], j[:, 0, 1], j[:, 1, 1], criterion))

    return scalar_objective


class FimPlanner(Planner):
    """Moves the USV to the reachable point that optimises a FIM criterion (paper sec. III-B).

    Every ``replan_interval_s`` it runs differential evolution (best1bin, dithered mutation
    (0.5, 1), recombination 0.7, ``maxiter = nit``, ``tol = atol = 0`` so that all ``nit``
    generations run, ``updating='deferred'``, seeded by an integer drawn from the episode's
    random state) over the area intersected with the square of half-width ``max_speed_m_s *
    replan_interval_s`` around the USV (its position clipped into the area): by default the
    compiled kernel :func:`usvauv_mj.planning.de.solve`, with ``optimiser="scipy"``
    ``scipy.optimize.differential_evolution`` with a vectorised objective. Between replans it
    returns the held waypoint.
    """

    name = "fim"

    def __init__(self, config: FimPlannerConfig | None = None, **overrides: object) -> None:
        """Args:
        config: Planner parameters; defaults to :class:`FimPlannerConfig()`.
        **overrides: Field overrides of ``config`` (e.g. ``criterion="dopt", nit=12``).
        """
        super().__init__()
        base = config if config is not None else FimPlannerConfig()
        if overrides:
            fields = {f: getattr(base, f) for f in base.__dataclass_fields__}
            unknown = sorted(set(overrides) - set(fields))
            if unknown:
                raise ValueError(f"unknown FimPlanner options {unknown}; known: {sorted(fields)}")
            fields.update(overrides)
            base = FimPlannerConfig(**fields)
        self.config = base
        self._waypoint: np.ndarray | None = None
        self._t_last: float = -math.inf
        self.last_result = None
        """The last optimisation's ``scipy.optimize.OptimizeResult`` (``x``, ``fun``, ``nit``,
        ``nfev``, ``population``, ...; both optimisers; None before the first replan or when
        no AUV had an estimate). ``nfev`` counts objective calls: for scipy's vectorised
        objective one per generation (plus one), for the kernel one per candidate."""

    def reset(self, random: np.random.RandomState) -> None:
        """Starts an episode: forgets the waypoint, stores the random state."""
        super().reset(random)
        self._waypoint = None
        self._t_last = -math.inf
        self.last_result = None

    def bounds(self, usv_xyz: np.ndarray) -> list[tuple[float, float]]:
        """Search box: the area intersected with the square reachable before the next replan."""
        cfg = self.config
        reach = cfg.max_speed_m_s * cfg.replan_interval_s
        out = []
        for i, (lo, hi) in enumerate(cfg.area):
            c = min(max(float(usv_xyz[i]), lo), hi)
            out.append((max(lo, c - reach), min(hi, c + reach)))
        return out

    def optimise(
        self, usv_xyz: np.ndarray, auv_xyz: np.ndarray, seed: int
    ) -> tuple[np.ndarray, float]:
        """One DE optimisation (``config.optimiser``) seeded by ``seed``; returns (waypoint
        (2,), criterion value at it)."""
        cfg = self.config
        usv = check_vec3("usv_xyz", usv_xyz)
        auv = np.asarray(auv_xyz, dtype=float)
        if auv.ndim != 2 or auv.shape[1] != 3 or not 1 <= auv.shape[0] <= len(cfg.frequencies_hz):
            raise ValueError(
                f"auv_xyz_estimates must have shape (N, 3) with 1 <= N <= "
                f"{len(cfg.frequencies_hz)}, got {auv.shape}"
            )
        ok = np.all(np.isfinite(auv), axis=1)
        freq = np.asarray(cfg.frequencies_hz[: auv.shape[0]], dtype=float)[ok]
        if not np.any(ok):
            self.last_result = None
            return usv[:2].copy(), float("nan")
        if cfg.optimiser == "native":
            scale2 = (2.0 * np.pi * freq * cfg.usbl.spacing_m
                      / (cfg.usbl.sound_speed_m_s * cfg.sigma_rad)) ** 2
            res = de.solve(self.bounds(usv), auv[ok], scale2, cfg.criterion, float(usv[2]),
                           nit=cfg.nit, popsize=cfg.popsize, init=cfg.init, seed=int(seed),
                           polish=cfg.polish)
            return self._finish(res)
        from scipy.optimize import differential_evolution

        objective = make_objective(
            auv[ok],
            freq,
            cfg.criterion,
            cfg.sigma_rad,
            float(usv[2]),
            cfg.usbl.sound_speed_m_s,
            cfg.usbl.spacing_m,
        )
        res = differential_evolution(
            objective,
            self.bounds(usv),
            maxiter=cfg.nit,
            popsize=cfg.popsize,
            tol=0.0,
            atol=0.0,
            polish=cfg.polish,
            init=cfg.init,
            vectorized=True,
            updating="deferred",
            rng=int(seed),
        )
        return self._finish(res)

    def _finish(self, res) -> tuple[np.ndarray, float]:
        self.last_result = res
        sense = -1.0 if CRITERION_SENSE[self.config.criterion] > 0 else 1.0
        return np.asarray(res.x, dtype=float), float(res.fun) * sense

    def plan(self, usv_xyz: np.ndarray, auv_xyz_estimates: np.ndarray, t_s: float) -> np.ndarray:
        """Replans if ``replan_interval_s`` has elapsed since the last optimisation.

        Raises:
            RuntimeError: if :meth:`reset` was never called.
            ValueError: on bad shapes or a non-finite USV position.
        """
        if self._random is None:
            raise RuntimeError("FimPlanner.plan called before reset(random)")
        t_s = float(t_s)
        due = t_s - self._t_last >= self.config.replan_interval_s * (1.0 - 1e-9)
        if self._waypoint is None or due:
            seed = int(self._random.randint(0, 2**31 - 1))
            self._waypoint, self.last_criterion_value = self.optimise(
                usv_xyz, auv_xyz_estimates, seed
            )
            self._t_last = t_s
        return self._waypoint.copy()


class FixedPlanner(Planner):
    """Keeps the USV at one point (the paper's baselines: origin and centre of the area)."""

    def __init__(
        self,
        xy: tuple[float, float],
        name: str = "fixed",
        criterion: str | None = None,
        usbl: UsblConfig | None = None,
    ) -> None:
        """Args:
        xy: The fixed waypoint (m), world frame.
        name: Name in logs.
        criterion: If given, ``last_criterion_value`` reports this criterion (``fim.CRITERIA``)
            at the USV's position, for comparison with the FIM planner.
        usbl: The USBL (channels, sound speed, spacing) of ``criterion``; default
            :class:`UsblConfig()`.
        """
        super().__init__()
        wp = np.asarray(xy, dtype=float)
        if wp.shape != (2,) or not np.all(np.isfinite(wp)):
            raise ValueError(f"xy = {xy!r} must be 2 finite numbers")
        if criterion is not None:
            validate_criterion(criterion)
        self.waypoint = wp
        self.name = name
        self.criterion = criterion
        self.usbl = usbl if usbl is not None else UsblConfig()

    def plan(self, usv_xyz: np.ndarray, auv_xyz_estimates: np.ndarray, t_s: float) -> np.ndarray:
        """Returns the fixed waypoint (and evaluates the criterion if one was given)."""
        if self.criterion is not None:
            usv = check_vec3("usv_xyz", usv_xyz)
            auv = np.asarray(auv_xyz_estimates, dtype=float)
            ok = np.all(np.isfinite(auv), axis=1)
            if np.any(ok):
                freq = np.asarray(self.usbl.frequencies_hz[: auv.shape[0]])[ok]
                self.last_criterion_value = float(
                    criterion_value(usv[None], auv[ok], freq, self.criterion,
                                    sound_speed_m_s=self.usbl.sound_speed_m_s,
                                    spacing_m=self.usbl.spacing_m)[0]
                )
        return self.waypoint.copy()


class ExternalPlanner(Planner):
    """A planner whose waypoint is set from outside (RL-driven USV baselines)."""

    name = "external"

    def __init__(self) -> None:
        super().__init__()
        self._waypoint: np.ndarray | None = None

    def reset(self, random: np.random.RandomState) -> None:
        """Starts an episode and forgets the waypoint."""
        super().reset(random)
        self._waypoint = None

    def set_waypoint(self, xy: np.ndarray) -> None:
        """Sets the waypoint (m), (2,), world frame."""
        wp = np.asarray(xy, dtype=float)
        if wp.shape != (2,) or not np.all(np.isfinite(wp)):
            raise ValueError(f"waypoint must be 2 finite numbers, got {np.asarray(xy).tolist()}")
        self._waypoint = wp

    def plan(self, usv_xyz: np.ndarray, auv_xyz_estimates: np.ndarray, t_s: float) -> np.ndarray:
        """The waypoint last set, or the USV's own position (hold) if none was set."""
        if self._waypoint is None:
            return check_vec3("usv_xyz", usv_xyz)[:2].copy()
        return self._waypoint.copy()


def _criterion_at(criterion: str, usbl: UsblConfig, usv_xyz, auv_xyz_estimates) -> float | None:
    """The FIM criterion at the USV's position (None without a finite estimate)."""
    usv = check_vec3("usv_xyz", usv_xyz)
    auv = np.asarray(auv_xyz_estimates, dtype=float)
    ok = np.all(np.isfinite(auv), axis=1)
    if not np.any(ok):
        return None
    freq = np.asarray(usbl.frequencies_hz[: auv.shape[0]])[ok]
    return float(criterion_value(usv[None], auv[ok], freq, criterion,
                                 sound_speed_m_s=usbl.sound_speed_m_s,
                                 spacing_m=usbl.spacing_m)[0])


class LearnedUsvPlanner(Planner):
    """A USV steered by a trained actor (TD3-R/S or TD3-R/D, paper Table V).

    At every replan it builds the observation of :func:`usvauv_mj.planning.usv_agent.
    usv_observation` from the task's :meth:`~usvauv_mj.suite.usv_auv.DataCollection.usv_view`
    (the task hands it in through :meth:`observe` before each :meth:`plan`), runs the actor and
    turns its action into a waypoint inside the reachable square
    (:func:`~usvauv_mj.planning.usv_agent.action_to_waypoint`), exactly as the TorchRL
    environment it was trained in (:mod:`usvauv_mj.wrappers.torchrl_usv`) does.
    """

    def __init__(self, name: str = "td3_rs", actor=None, criterion: str | None = None,
                 usbl: UsblConfig | None = None, replan_interval_s: float = 10.0,
                 max_speed_m_s: float = USV_CRUISE_SPEED_M_S, area: Area = DEFAULT_AREA) -> None:
        """Args:
        name: ``td3_rs`` or ``td3_rd`` (:data:`LEARNED_USV_PLANNERS`).
        actor: the actor: None for the shipped one of ``name``
            (:data:`usvauv_mj.policies.manifest.SHIPPED_USV_ACTORS`), a path to an exported
            ``.npz``, or a :class:`usvauv_mj.policies.actors.NumpyActor`.
        criterion: if given, ``last_criterion_value`` reports this FIM criterion at the USV
            (as :class:`FixedPlanner` does), for comparison with the FIM planner.
        usbl: the USBL of ``criterion``.
        replan_interval_s: time between two decisions (s).
        max_speed_m_s: the speed that bounds a decision's step (m/s).
        area: operating area.

        Raises:
            ValueError: an unknown name, or an actor that is not a USV actor of this reward.
            FileNotFoundError: no shipped actor for ``name`` (and none given).
        """
        super().__init__()
        if name not in LEARNED_USV_PLANNERS:
            raise ValueError(f"name = {name!r}; expected one of "
                             f"{', '.join(LEARNED_USV_PLANNERS)}")
        if criterion is not None:
            validate_criterion(criterion)
        self.name = name
        self.agent = UsvAgentConfig(reward=LEARNED_USV_PLANNERS[name],
                                    decision_interval_s=float(replan_interval_s),
                                    max_speed_m_s=float(max_speed_m_s))
        self.actor = load_usv_actor(actor, name)
        self.criterion = criterion
        self.usbl = usbl if usbl is not None else UsblConfig()
        self.area = _check_area(area)
        self._view = None
        self._waypoint: np.ndarray | None = None
        self._t_last = -math.inf
        self.last_action: np.ndarray | None = None
        """The actor's last action (2,) in [-1, 1]."""

    def reset(self, random: np.random.RandomState) -> None:
        """Starts an episode: forgets the waypoint and the task's view."""
        super().reset(random)
        self._view = None
        self._waypoint = None
        self._t_last = -math.inf
        self.last_action = None

    def observe(self, view) -> None:
        """The task's :class:`~usvauv_mj.planning.usv_agent.UsvView` for the next :meth:`plan`."""
        self._view = view

    def plan(self, usv_xyz: np.ndarray, auv_xyz_estimates: np.ndarray, t_s: float) -> np.ndarray:
        """The actor's waypoint, recomputed when ``replan_interval_s`` has elapsed.

        Raises:
            RuntimeError: no :meth:`reset`, or no :meth:`observe` before a replan.
        """
        if self._random is None:
            raise RuntimeError(f"{type(self).__name__}.plan called before reset(random)")
        t_s = float(t_s)
        due = t_s - self._t_last >= self.agent.decision_interval_s * (1.0 - 1e-9)
        if self._waypoint is None or due:
            if self._view is None:
                raise RuntimeError(f"{self.name}: plan() needs the task's view first "
                                   "(observe(task.usv_view())); the data-collection task "
                                   "hands it in")
            obs = usv_observation(self._view)
            a = np.clip(self.actor(obs[None])[0], -1.0, 1.0)
            self.last_action = a
            self._waypoint = action_to_waypoint(a, self._view.gps_xy, self.agent, self.area)
            self._t_last = t_s
        if self.criterion is not None:
            self.last_criterion_value = _criterion_at(self.criterion, self.usbl, usv_xyz,
                                                      auv_xyz_estimates)
        return self._waypoint.copy()


def make_planner(name: str, usbl: UsblConfig | None = None, **kwargs: object) -> Planner:
    """Planner factory.

    Args:
        name: ``fim`` (options of :class:`FimPlannerConfig`), ``fixed_origin`` (0, 0),
            ``fixed_center`` (the centre of the area), ``external``, or a learned USV
            ``td3_rs`` / ``td3_rd`` (options of :class:`LearnedUsvPlanner`, e.g. ``actor``).
        usbl: The USBL the planner models (default :class:`UsblConfig()`).
        **kwargs: Options of that planner.

    Raises:
        ValueError: for an unknown name (the message lists the known ones) or bad options.
    """
    if name == "fim":
        return FimPlanner(**kwargs) if usbl is None else FimPlanner(usbl=usbl, **kwargs)
    if name == "fixed_origin":
        return FixedPlanner((0.0, 0.0), name="fixed_origin", usbl=usbl, **kwargs)
    if name == "fixed_center":
        return FixedPlanner(DOMAIN.center_xy, name="fixed_center", usbl=usbl, **kwargs)
    if name in LEARNED_USV_PLANNERS:
        return LearnedUsvPlanner(name, usbl=usbl, **kwargs)
    if name == "external":
        if kwargs:
            raise ValueError(f"external planner takes no options, got {sorted(kwargs)}")
        return ExternalPlanner()
    raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}")
