"""Planner benchmarks: DE timing (vectorised vs scalar) and a kinematic positioning Monte Carlo.

Benchmarks are commands, not timed tests::

    python -m usvauv_mj.bench.planner timing          # bench_planner()
    python -m usvauv_mj.bench.planner positioning     # compare_planners()
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from usvauv_mj.bench.timing import timed
from usvauv_mj.planning.fim import CRITERIA
from usvauv_mj.planning.planner import (
    DEFAULT_AREA,
    FimPlanner,
    Planner,
    make_objective,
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
        wave = np.sin(omega * t + phases)
        usv_pos = np.array([usv_xy[0], usv_xy[1], cfg.heave_amp_m * wave[0]])
        rpy = np.array(
            [
                cfg.wave_roll_pitch_amp_rad * wave[1],
                cfg.wave_roll_pitch_amp_rad * wave[2],
                yaw + 0.3 * cfg.wave_roll_pitch_amp_rad * wave[3],
            ]
        )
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
            ekf_dvl.update_usbl(meas, gps, rpy_meas)
            ekf_dvl.update_velocity(
                auv_vel[step] + cfg.dvl_std_m_s * rs_dvl.standard_normal(truth.shape),
                cfg.dvl_std_m_s,
            )
            ekf_dvl.update_depth(
                truth[:, 2] + cfg.depth_std_m * rs_dvl.standard_normal(truth.shape[0]),
                cfg.depth_std_m,
            )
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
    from scipy.stats import ttest_rel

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
            p = ttest_rel(a, b).pvalue
            print(
                f"{first} vs {spec}: fix error {a.mean():.3f} vs {b.mean():.3f} m, "
                f"lower on {int(np.sum(a < b))}/{len(a)} seeds, paired t-test p = {p:.2e}"
            )
    return out


def _time(fn, repeats: int) -> float:
    """Median wall time (s) of ``repeats`` runs, no warm-up (scipy's first call is timed)."""
    return timed(fn, repeats, warmup=False)


def bench_planner(
    nits: Sequence[int] = (6, 12, 18, 24),
    n_auvs: Sequence[int] = (2, 4),
    repeats: int = 20,
    criterion: str = "aopt",
    popsize: int = 15,
    verbose: bool = True,
) -> dict[str, float]:
    """Times one DE optimisation, vectorised vs scalar objective, side by side.

    All run the same DE (``updating='deferred'``, ``tol=0``, ``polish=False``, same seed) over
    the full 200 m x 200 m area, so they return the same optimum (checked); only the objective
    differs: one numpy pass over the population per generation (vectorised), one Python call
    per candidate through :func:`fim.fisher_information` and the 2x2 matrices (scalar, the
    plain way to write it), or one call per candidate of the vectorised closed form with a
    single point (lean scalar, the fastest per-candidate variant).

    Returns:
        ``ms_nit{nit}_n{N}``, ``ms_scalar_nit{nit}_n{N}``, ``ms_lean_scalar_nit{nit}_n{N}``
        (median ms), ``speedup_vs_scalar_nit{nit}_n{N}`` and
        ``speedup_vs_lean_scalar_nit{nit}_n{N}`` for every combination.
    """
    out: dict[str, float] = {}
    geoms = {
        2: [(25, 93), (95, 40)],
        3: [(20, 90), (95, 45), (30, 14)],
        4: [(36, 93), (65, 54), (15, 19), (92, 26)],
    }
    for n in n_auvs:
        auv = np.array([[x, y, -60.0] for x, y in geoms[n]])
        freq = np.asarray(USBL_FREQUENCIES_HZ[:n])
        f_vec = make_objective(auv, freq, criterion, vectorized=True)
        f_sca = make_objective(auv, freq, criterion, vectorized=False)

        def f_lean(x: np.ndarray, f=f_vec) -> float:
            return float(f(x)[0])

        for nit in nits:
            kw = dict(
                bounds=list(DEFAULT_AREA),
                maxiter=nit,
                popsize=popsize,
                tol=0.0,
                atol=0.0,
                polish=False,
                init="latinhypercube",
                updating="deferred",
                rng=1234,
            )
            r_v = differential_evolution(f_vec, vectorized=True, **kw)
            for f_one in (f_sca, f_lean):
                r_s = differential_evolution(f_one, **kw)
                if not np.allclose(r_v.x, r_s.x, rtol=0, atol=1e-9):
                    raise RuntimeError(f"vectorised and scalar DE disagree: {r_v.x} vs {r_s.x}")
            t_v = _time(
                lambda f=f_vec, kw=kw: differential_evolution(f, vectorized=True, **kw), repeats
            )
            t_s = _time(lambda f=f_sca, kw=kw: differential_evolution(f, **kw), repeats)
            t_l = _time(lambda f=f_lean, kw=kw: differential_evolution(f, **kw), repeats)
            out[f"ms_nit{nit}_n{n}"] = 1e3 * t_v
            out[f"ms_scalar_nit{nit}_n{n}"] = 1e3 * t_s
            out[f"ms_lean_scalar_nit{nit}_n{n}"] = 1e3 * t_l
            out[f"speedup_vs_scalar_nit{nit}_n{n}"] = t_s / t_v
            out[f"speedup_vs_lean_scalar_nit{nit}_n{n}"] = t_l / t_v
    if verbose:
        print(f"DE timing, criterion {criterion}, popsize {popsize}, median of {repeats} (ms)")
        print(
            f"{'N':>3s}{'nit':>5s}{'vectorised':>12s}{'scalar':>10s}{'speedup':>9s}"
            f"{'lean scalar':>13s}{'speedup':>9s}"
        )
        for n in n_auvs:
            for nit in nits:
                key = f"nit{nit}_n{n}"
                print(
                    f"{n:3d}{nit:5d}{out[f'ms_{key}']:12.2f}{out[f'ms_scalar_{key}']:10.2f}"
                    f"{out[f'speedup_vs_scalar_{key}']:8.1f}x"
                    f"{out[f'ms_lean_scalar_{key}']:13.2f}{out[f'speedup_vs_lean_scalar_{key}']:8.1f}x"
                )
    print(json.dumps(out))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``timing`` or ``positioning``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p_t = sub.add_parser("timing", help="DE timing, vectorised vs scalar")
    p_t.add_argument("--repeats", type=int, default=20)
    p_t.add_argument("--criterion", default="aopt", choices=CRITERIA)
    p_p = sub.add_parser("positioning", help="positioning Monte Carlo of the planners")
    p_p.add_argument("--seeds", type=int, default=20)
    p_p.add_argument("--n-auvs", type=int, default=2)
    p_p.add_argument("--duration-s", type=float, default=300.0)
    args = parser.parse_args(argv)
    if args.what == "timing":
        bench_planner(repeats=args.repeats, criterion=args.criterion)
    else:
        compare_planners(
            seeds=range(args.seeds),
            cfg=ScenarioConfig(n_auvs=args.n_auvs, duration_s=args.duration_s),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
