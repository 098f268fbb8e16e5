"""Planner benchmarks: DE timing (native kernel vs scipy) and a kinematic positioning Monte Carlo.

Benchmarks are commands, not timed tests::

    python -m usvauv_mj.apps.bench.planner timing          # bench_planner()
    python -m usvauv_mj.apps.bench.planner positioning     # compare_planners()
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usvauv_mj.planning.fim import CRITERIA
from usvauv_mj.planning.planner import (
    DEFAULT_AREA,
    FimPlanner,
    FimPlannerConfig,
    Planner,
    make_planner,
)
from usvauv_mj.sensing import (
    USBL_FREQUENCIES_HZ,
    AuvEkf,
    Usbl,
    UsblConfig,
    UsvNavConfig,
    UsvNavSensors,
)

__all__ = [
    "ScenarioConfig",
    "auv_trajectories",
    "run_positioning_scenario",
    "compare_planners",
    "bench_planner",
    "main",
]


@dataclass(frozen=True)
class ScenarioConfig:
    """Kinematic positioning scenario: AUVs on straight legs, a USV that follows a planner."""

    n_auvs: int = 2
    """Number of AUVs (1..4)."""
    duration_s: float = 300.0
    """Simulated time (s)."""
    dt_s: float = 1.0
    """Step and USBL ping interval (s) (the control interval, paper Table II)."""
    auv_speed_range_m_s: tuple[float, float] = (0.5, 1.0)
    """Each leg's speed is uniform in this range (m/s)."""
    auv_depth_range_m: tuple[float, float] = (30.0, 100.0)
    """Each AUV keeps one depth, uniform in this range (m below the surface)."""
    waypoint_margin_m: float = 10.0
    """AUV waypoints are uniform in the area shrunk by this margin (m)."""
    usv_start_xy: tuple[float, float] = (100.0, 100.0)
    """Start of a moving USV (m); a fixed planner's USV starts at its own point."""
    usv_max_speed_m_s: float = 2.0
    """USV speed toward its waypoint (m/s)."""
    wave_roll_pitch_amp_rad: float = math.radians(5.0)
    """Amplitude of the USV's wave-induced roll and pitch (rad)."""
    wave_period_s: float = 7.0
    """Period of the roll/pitch/heave motion (s)."""
    heave_amp_m: float = 0.5
    """Heave amplitude of the USV (m)."""
    dvl_std_m_s: float = 0.02
    """Std of the AUVs' DVL velocity in world frame (m/s), used by the EKF+DVL variant."""
    depth_std_m: float = 0.05
    """Std of the AUVs' pressure depth (m), used by the EKF+DVL variant."""
    dvl_variant: bool = True
    """Also run the EKF with DVL velocity and depth (``ekf_dvl_*`` metrics; NaN if off)."""
    area: tuple[tuple[float, float], tuple[float, float]] = DEFAULT_AREA
    """Operating area (m)."""

    def __post_init__(self) -> None:
        if not 1 <= self.n_auvs <= len(USBL_FREQUENCIES_HZ):
            raise ValueError(f"n_auvs = {self.n_auvs} must be in [1, {len(USBL_FREQUENCIES_HZ)}]")
        for name in ("duration_s", "dt_s", "usv_max_speed_m_s", "wave_period_s"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} must be finite and > 0")
        lo, hi = self.auv_speed_range_m_s
        if not 0 < lo <= hi:
            raise ValueError(
                f"auv_speed_range_m_s = {self.auv_speed_range_m_s!r} needs 0 < lo <= hi"
            )
        lo, hi = self.auv_depth_range_m
        if not 0 < lo <= hi:
            raise ValueError(f"auv_depth_range_m = {self.auv_depth_range_m!r} needs 0 < lo <= hi")


def _streams(seed: int, n: int) -> list[np.random.RandomState]:
    """Independent RandomStates from one seed (SeedSequence.spawn), one per concern."""
    return [
        np.random.RandomState(np.random.MT19937(s)) for s in np.random.SeedSequence(seed).spawn(n)
    ]


def auv_trajectories(
    cfg: ScenarioConfig, random: np.random.RandomState
) -> tuple[np.ndarray, np.ndarray]:
    """AUV positions and velocities at every step: straight legs between random waypoints.

    Returns:
        ``(pos (T+1, N, 3), vel (T+1, N, 3))`` in the world frame (m, m/s).
    """
    n_steps = int(round(cfg.duration_s / cfg.dt_s))
    (x0, x1), (y0, y1) = cfg.area
    m = cfg.waypoint_margin_m
    lo = np.array([x0 + m, y0 + m])
    hi = np.array([x1 - m, y1 - m])
    n = cfg.n_auvs
    depth = random.uniform(*cfg.auv_depth_range_m, size=n)
    xy = random.uniform(lo, hi, size=(n, 2))
    goal = random.uniform(lo, hi, size=(n, 2))
    speed = random.uniform(*cfg.auv_speed_range_m_s, size=n)
    pos = np.empty((n_steps + 1, n, 3))
    vel = np.zeros((n_steps + 1, n, 3))
    for t in range(n_steps + 1):
        d = goal - xy
        dist = np.linalg.norm(d, axis=1)
        arrive = dist <= speed * cfg.dt_s
        for k in np.flatnonzero(arrive):
            goal[k] = random.uniform(lo, hi)
            speed[k] = random.uniform(*cfg.auv_speed_range_m_s)
        d = goal - xy
        dist = np.linalg.norm(d, axis=1)
        v = d / np.maximum(dist, 1e-9)[:, None] * speed[:, None]
        pos[t, :, :2] = xy
        pos[t, :, 2] = -depth
        vel[t, :, :2] = v
        xy = xy + v * cfg.dt_s
    return pos, vel


def run_positioning_scenario(
    planner: Planner,
    seed: int,
    cfg: ScenarioConfig | None = None,
    usbl_config: UsblConfig | None = None,
    nav_config: UsvNavConfig | None = None,
) -> dict[str, float]:
    """One episode of the kinematic Monte Carlo; paired across planners by ``seed``.

    The AUV trajectories, the sea state and the sensor noise come from separate streams of
    ``seed``, so two planners run with the same seed see the same AUVs. Every step the USV
    moves toward its planner's waypoint at ``usv_max_speed_m_s`` (a fixed planner's USV starts
    on its point), rolls and pitches in the waves; the USBL pings every AUV from the TRUE pose;
    the fix uses the MEASURED GPS and attitude. The planner sees the EKF estimates.

    Returns:
        ``fix_err_m``: mean horizontal error of the raw fixes; ``ekf_err_m``: of the EKF
        (constant velocity + fixes); ``ekf_dvl_err_m``: of the EKF with DVL velocity and
        depth too; ``*_rms_m``: the RMS versions; ``usv_path_m``: USV track length;
        ``mean_slant_m``: mean slant range.
    """
    cfg = cfg if cfg is not None else ScenarioConfig()
    rs_traj, rs_sea, rs_noise, rs_plan, rs_dvl = _streams(seed, 5)
    auv_pos, auv_vel = auv_trajectories(cfg, rs_traj)
    usbl = Usbl(usbl_config)
    nav = UsvNavSensors(nav_config)
    ekf = AuvEkf(usbl, cfg.n_auvs)
    ekf_dvl = AuvEkf(usbl, cfg.n_auvs)
    planner.reset(rs_plan)
    start = getattr(planner, "waypoint", None)
    usv_xy = np.array(start if start is not None else cfg.usv_start_xy, dtype=float)
    phases = rs_sea.uniform(0.0, 2.0 * np.pi, size=4)
    yaw = rs_sea.uniform(-np.pi, np.pi)
    omega = 2.0 * np.pi / cfg.wave_period_s
    fix_e, ekf_e, dvl_e, slant = [], [], [], []
    path = 0.0
    n_steps = auv_pos.shape[0] - 1
    for step in range(n_steps + 1):
        t = step * cfg.dt_s
        usv_pos, rpy = _usv_pose(cfg, usv_xy, yaw, np.sin(omega * t + phases))
        truth = auv_pos[step]
        meas = usbl.measure(usv_pos, rpy, truth, rs_noise)
        gps, rpy_meas = nav.measure(usv_pos, rpy, rs_noise)
        fix = usbl.estimate(meas, gps, rpy_meas)
        if step > 0:
            ekf.predict(cfg.dt_s)
            if cfg.dvl_variant:
                ekf_dvl.predict(cfg.dt_s)
        ekf.update_usbl(meas, gps, rpy_meas)
        # The DVL variant draws its own noise after everything else, so switching it off
        # leaves the other metrics unchanged.
        if cfg.dvl_variant:
            _update_dvl_ekf(ekf_dvl, cfg, meas, gps, rpy_meas, truth, auv_vel[step], rs_dvl)
            dvl_e.append(np.linalg.norm(ekf_dvl.position[:, :2] - truth[:, :2], axis=1))
        fix_e.append(np.linalg.norm(fix[:, :2] - truth[:, :2], axis=1))
        ekf_e.append(np.linalg.norm(ekf.position[:, :2] - truth[:, :2], axis=1))
        slant.append(meas.slant_range_m)
        # Plan from the USV's own GPS fix and the filtered AUV estimates, then move.
        wp = planner.plan(gps, ekf.position, t)
        d = wp - usv_xy
        dist = float(np.linalg.norm(d))
        stepped = min(dist, cfg.usv_max_speed_m_s * cfg.dt_s)
        if dist > 1e-12:
            usv_xy = usv_xy + d / dist * stepped
            yaw = math.atan2(d[1], d[0])
        path += stepped
    return _positioning_errors(fix_e, ekf_e, dvl_e, slant, path)


def _usv_pose(cfg: ScenarioConfig, usv_xy: np.ndarray, yaw: float,
              wave: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The USV's position (heaving) and roll, pitch, yaw (rad; rolling, pitching and yawing
    in the waves) at wave phase ``wave = sin(omega t + phases)``."""
    usv_pos = np.array([usv_xy[0], usv_xy[1], cfg.heave_amp_m * wave[0]])
    rpy = np.array(
        [
            cfg.wave_roll_pitch_amp_rad * wave[1],
            cfg.wave_roll_pitch_amp_rad * wave[2],
            yaw + 0.3 * cfg.wave_roll_pitch_amp_rad * wave[3],
        ]
    )
    return usv_pos, rpy


def _update_dvl_ekf(ekf_dvl: AuvEkf, cfg: ScenarioConfig, meas, gps, rpy_meas,
                    truth: np.ndarray, auv_vel: np.ndarray, rs_dvl) -> None:
    """The DVL variant's EKF update: the USBL fix, then the DVL velocity and the depth, their
    noise drawn from ``rs_dvl``."""
    ekf_dvl.update_usbl(meas, gps, rpy_meas)
    ekf_dvl.update_velocity(
        auv_vel + cfg.dvl_std_m_s * rs_dvl.standard_normal(truth.shape),
        cfg.dvl_std_m_s,
    )
    ekf_dvl.update_depth(
        truth[:, 2] + cfg.depth_std_m * rs_dvl.standard_normal(truth.shape[0]),
        cfg.depth_std_m,
    )


def _positioning_errors(fix_e: list, ekf_e: list, dvl_e: list, slant: list,
                        path: float) -> dict[str, float]:
    """:func:`run_positioning_scenario`'s result from the per-step errors."""
    fe, ee = np.concatenate(fix_e), np.concatenate(ekf_e)
    de = np.concatenate(dvl_e) if dvl_e else None
    nan = float("nan")
    return {
        "fix_err_m": float(np.nanmean(fe)),
        "ekf_err_m": float(np.nanmean(ee)),
        "ekf_dvl_err_m": float(np.nanmean(de)) if de is not None else nan,
        "fix_rms_m": float(np.sqrt(np.nanmean(fe**2))),
        "ekf_rms_m": float(np.sqrt(np.nanmean(ee**2))),
        "ekf_dvl_rms_m": float(np.sqrt(np.nanmean(de**2))) if de is not None else nan,
        "usv_path_m": path,
        "mean_slant_m": float(np.mean(np.concatenate(slant))),
    }


def compare_planners(
    planners: Sequence[str] = ("fim:aopt", "fim:dopt", "fim:paper", "fixed_origin", "fixed_center"),
    seeds: Sequence[int] = tuple(range(20)),
    cfg: ScenarioConfig | None = None,
    verbose: bool = True,
) -> dict[str, dict[str, np.ndarray]]:
    """Runs the positioning Monte Carlo for several planners on the same seeds.

    Args:
        planners: ``fim:<criterion>`` or any :func:`make_planner` name.
        seeds: Episode seeds (paired across planners).
        cfg: Scenario; defaults to :class:`ScenarioConfig()`.
        verbose: Print a table (mean over seeds +- std) and paired comparisons.

    Returns:
        ``{planner: {metric: (len(seeds),) array}}``.
    """
    from usvauv_mj.stats import paired_difference

    cfg = cfg if cfg is not None else ScenarioConfig()
    out: dict[str, dict[str, np.ndarray]] = {}
    for spec in planners:
        name, _, crit = spec.partition(":")
        rows = []
        for seed in seeds:
            p = make_planner(name, criterion=crit) if crit else make_planner(name)
            if isinstance(p, FimPlanner):
                p = FimPlanner(p.config, max_speed_m_s=cfg.usv_max_speed_m_s)
            rows.append(run_positioning_scenario(p, seed, cfg))
        out[spec] = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    if verbose:
        keys = ("fix_err_m", "ekf_err_m", "ekf_dvl_err_m", "mean_slant_m")
        print(
            f"positioning Monte Carlo: N={cfg.n_auvs} AUVs, {len(seeds)} seeds, "
            f"{cfg.duration_s:.0f} s, mean horizontal error (m), mean +- std over seeds"
        )
        print(f"{'planner':14s}" + "".join(f"{k:>18s}" for k in keys))
        for spec, m in out.items():
            print(f"{spec:14s}" + "".join(f"{m[k].mean():10.3f} +-{m[k].std():5.2f}" for k in keys))
        first = planners[0]
        for spec in planners[1:]:
            a, b = out[first]["fix_err_m"], out[spec]["fix_err_m"]
            p = paired_difference(a, b, higher_is_better=False)
            print(
                f"{first} vs {spec}: fix error {a.mean():.3f} vs {b.mean():.3f} m, "
                f"lower on {p.better}/{p.n} seeds, paired t-test p = {p.p_t:.2e}"
            )
    return out


_GEOMETRIES = {  # the paper's Fig. 9 layouts (sec. V); N = 1: the first AUV of N = 2
    1: [(25, 93)],
    2: [(25, 93), (95, 40)],
    3: [(20, 90), (95, 45), (30, 14)],
    4: [(36, 93), (65, 54), (15, 19), (92, 26)],
}


def _gap(cost: float, best: float) -> float:
    """How far a cost is above the grid's minimum, relative to its size (%)."""
    return 100.0 * (cost - best) / abs(best)


def bench_planner(
    nits: Sequence[int] = (6, 12, 18, 24),
    n_auvs: Sequence[int] = (1, 2, 3, 4),
    rounds: int = 20,
    criterion: str = "aopt",
    popsize: int = 15,
    depth_m: float = 60.0,
    grid_m: float = 0.5,
    verbose: bool = True,
) -> dict[str, float]:
    """One FIM optimisation: the compiled DE kernel vs ``scipy.optimize.differential_evolution``.

    Both are :meth:`FimPlanner.optimise` (validation, objective and DE: what a replan costs),
    ``optimiser="native"`` and ``optimiser="scipy"``, the same options (``nit``, ``popsize``,
    ``polish=False``) over the whole 200 m x 200 m area, on the paper's Fig. 9 layouts at
    ``depth_m``. They run side by side in ``rounds`` rounds, the order alternating, each
    round with its own seed (the same for both): the time of each is the median over the
    rounds, the speed-up the median of the per-round ratios, so that a shared machine's
    load hits both alike. Agreement: each optimum's cost above the minimum of a ``grid_m``
    grid of the same objective over the same box, in % of it (negative: below the grid's
    minimum), its median and worst over the rounds, and the median distance between the two
    optimisers' waypoints.

    Returns:
        for every ``N`` and ``nit``: ``ms_native_nit{nit}_n{N}``, ``ms_scipy_nit{nit}_n{N}``
        (median ms), ``speedup_nit{nit}_n{N}``, ``gap_native_pct_nit{nit}_n{N}``,
        ``gap_scipy_pct_nit{nit}_n{N}`` (worst over the rounds, %) and
        ``distance_m_nit{nit}_n{N}`` (median).
    """
    out: dict[str, float] = {}
    rows = []
    usv = np.array([100.0, 100.0, 0.0])
    reach = 300.0  # max_speed * interval >= the area's span: the box is the whole area
    for n in n_auvs:
        auv = np.array([[x, y, -depth_m] for x, y in _GEOMETRIES[n]])
        for nit in nits:
            planners = {
                name: FimPlanner(criterion=criterion, nit=nit, popsize=popsize,
                                 max_speed_m_s=reach / 10.0, replan_interval_s=10.0,
                                 optimiser=name)
                for name in ("native", "scipy")
            }
            best = _grid_minimum(planners["native"], usv, auv, criterion, grid_m)
            times, gaps, dist = _alternating_rounds(planners, usv, auv, best, rounds)
            key = f"nit{nit}_n{n}"
            t_n, t_s = np.array(times["native"]), np.array(times["scipy"])
            out[f"ms_native_{key}"] = 1e3 * float(np.median(t_n))
            out[f"ms_scipy_{key}"] = 1e3 * float(np.median(t_s))
            out[f"speedup_{key}"] = float(np.median(t_s / t_n))
            out[f"gap_native_pct_{key}"] = float(np.max(gaps["native"]))
            out[f"gap_scipy_pct_{key}"] = float(np.max(gaps["scipy"]))
            out[f"distance_m_{key}"] = float(np.median(dist))
            rows.append((n, nit, float(np.median(gaps["native"])),
                         float(np.median(gaps["scipy"]))))
    if verbose:
        _print_planner_table(out, rows, criterion, popsize, depth_m, rounds, grid_m)
    print(json.dumps(out))
    return out


def _grid_minimum(planner: FimPlanner, usv: np.ndarray, auv: np.ndarray, criterion: str,
                  grid_m: float) -> float:
    """The minimum of ``planner``'s objective on a ``grid_m`` grid over its search box."""
    from usvauv_mj.planning.fim import criterion_cost_grid

    cfg = planner.config
    freq = np.asarray(USBL_FREQUENCIES_HZ[:len(auv)])
    (x0, x1), (y0, y1) = planner.bounds(usv)
    xs = np.arange(x0, x1 + 0.5 * grid_m, grid_m)
    ys = np.arange(y0, y1 + 0.5 * grid_m, grid_m)
    return float(criterion_cost_grid(
        xs, ys, auv, freq, criterion, cfg.sigma_rad, usv[2],
        sound_speed_m_s=cfg.usbl.sound_speed_m_s, spacing_m=cfg.usbl.spacing_m).min())


def _alternating_rounds(planners: dict[str, FimPlanner], usv: np.ndarray, auv: np.ndarray,
                        best: float, rounds: int) -> tuple[dict, dict, list[float]]:
    """``rounds`` optimisations by each planner, the order alternating, round ``r`` on seed
    ``1000 + r`` for both (after a warm-up each): their times (s), their gaps to ``best``
    (%) and the distances between their waypoints (m)."""
    times = {k: [] for k in planners}
    gaps = {k: [] for k in planners}
    dist = []
    for p in planners.values():
        p.optimise(usv, auv, 0)  # warm-up (the kernel is compiled already)
    for r in range(rounds):
        order = ("native", "scipy") if r % 2 == 0 else ("scipy", "native")
        wp = {}
        for k in order:
            t0 = time.perf_counter()
            wp[k], _ = planners[k].optimise(usv, auv, 1000 + r)
            times[k].append(time.perf_counter() - t0)
            gaps[k].append(_gap(float(planners[k].last_result.fun), best))
        dist.append(float(np.linalg.norm(wp["native"] - wp["scipy"])))
    return times, gaps, dist


def _print_planner_table(out: dict[str, float], rows: list[tuple], criterion: str,
                         popsize: int, depth_m: float, rounds: int, grid_m: float) -> None:
    """:func:`bench_planner`'s table, and its verdict at the planner's default ``nit``."""
    print(f"FIM planner DE, criterion {criterion}, popsize {popsize}, 200 m x 200 m box, "
          f"depth {depth_m:g} m; {rounds} alternating rounds (median); gap: cost above the "
          f"{grid_m:g} m grid's minimum (%), median / worst over the rounds")
    print(f"{'N':>3s}{'nit':>5s}{'native ms':>11s}{'scipy ms':>10s}{'speed-up':>10s}"
          f"{'gap native':>20s}{'gap scipy':>20s}{'|native-scipy| m':>18s}")
    for n, nit, g_n, g_s in rows:
        key = f"nit{nit}_n{n}"
        print(f"{n:3d}{nit:5d}{out[f'ms_native_{key}']:11.3f}{out[f'ms_scipy_{key}']:10.2f}"
              f"{out[f'speedup_{key}']:9.1f}x"
              f"{g_n:10.4f} /{out[f'gap_native_pct_{key}']:8.4f}"
              f"{g_s:10.4f} /{out[f'gap_scipy_pct_{key}']:8.4f}"
              f"{out[f'distance_m_{key}']:18.3f}")
    nit0 = FimPlannerConfig().nit
    at = [v for k, v in out.items() if k.startswith(f"speedup_nit{nit0}_")]
    if at:
        def worst(name):
            return max(v for k, v in out.items()
                       if k.startswith(f"gap_{name}_pct_nit{nit0}_"))

        print(f"at the planner's nit = {nit0}: speed-up over scipy {min(at):.1f}x or more "
              f"(required: >= 20x); worst gap to the grid: native {worst('native'):.4f} %, "
              f"scipy {worst('scipy'):.4f} %")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``timing`` or ``positioning``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p_t = sub.add_parser("timing", help="DE timing, native kernel vs scipy")
    p_t.add_argument("--rounds", type=int, default=20)
    p_t.add_argument("--criterion", default="aopt", choices=CRITERIA)
    p_p = sub.add_parser("positioning", help="positioning Monte Carlo of the planners")
    p_p.add_argument("--seeds", type=int, default=20)
    p_p.add_argument("--n-auvs", type=int, default=2)
    p_p.add_argument("--duration-s", type=float, default=300.0)
    args = parser.parse_args(argv)
    if args.what == "timing":
        bench_planner(rounds=args.rounds, criterion=args.criterion)
    else:
        compare_planners(
            seeds=range(args.seeds),
            cfg=ScenarioConfig(n_auvs=args.n_auvs, duration_s=args.duration_s),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
