"""Map of a FIM planning criterion over the area, with the AUVs and the optimum (paper Fig. 9)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from usvauv_mj.planning.fim import CRITERIA, criterion_cost_grid, validate_criterion
from usvauv_mj.planning.planner import DEFAULT_AREA, FimPlanner, FimPlannerConfig
from usvauv_mj.safeio import arg_float, arg_int, check_output_file, save_figure
from usvauv_mj.sensing import USBL_FREQUENCIES_HZ, UsblConfig

__all__ = ["MAX_GRID_POINTS", "MAX_NIT", "AUV_MARGIN_M", "plot_fim_map", "fim_map", "draw_fim_map",
           "add_fim_map_arguments", "run_fim_map", "parse_xy"]

MAX_GRID_POINTS = 1001 * 1001
"""Largest map (grid points): 0.2 m over the 200 m area, the finest ``--resolution-m``
(1001 x 1001 points, both ends included); the criterion grid needs ~1 kB per point and AUV,
so ~4 GB for 4 AUVs."""
AUV_MARGIN_M = 50.0
"""How far outside the area an AUV may be placed (m): the task ends an episode whose AUV
leaves the area by more (``usv_auv``: "left the area by > 50 m")."""
MAX_NIT = 1000
"""Most DE generations ``fim-map`` runs (24 is the paper's; 1000 take ~0.3 s)."""

_LABELS = {
    "paper": "log10 det(sum_k J_k)  [1/m^4]  (maximise)",
    "dopt": "sum_k log det J_k  (maximise)",
    "aopt": "RMS position CRB per AUV, sqrt(sum_k tr J_k^-1 / N) [m] (minimise)",
}


def _display(cost: np.ndarray, criterion: str, n: int) -> np.ndarray:
    """Criterion value in the units of the colour bar (see ``_LABELS``)."""
    if criterion == "paper":
        return np.log10(np.maximum(-cost, np.finfo(float).tiny))
    if criterion == "dopt":
        return -cost
    return np.sqrt(cost / n)


def plot_fim_map(
    auv_xy: Sequence[tuple[float, float]],
    out: str | Path,
    criterion: str = "aopt",
    *,
    force: bool = False,
    **map_kwargs,
) -> dict[str, object]:
    """Draws a criterion over the area with the AUVs and the DE optimum, saved to ``out``.

    Args:
        auv_xy: Horizontal AUV positions (m), world frame; AUV k uses channel k.
        out: Image path (any matplotlib format, e.g. ``.png``).
        criterion: One of ``fim.CRITERIA``.
        force: replace ``out`` even if ``fim-map`` did not make it.
        **map_kwargs: the other options of :func:`fim_map` (depth, noise, area, resolution,
            nit, seed, frequencies).

    Returns:
        ``{"optimum_xy": (2,), "grid_optimum_xy": (2,), "value": float, "path": Path}``.

    Raises:
        ValueError: as :func:`fim_map`.
        OutputError: ``out`` cannot be written or is not this command's to replace.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = fim_map(auv_xy, criterion, **map_kwargs)
    check_output_file(out, "fim-map", force)
    fig, ax = plt.subplots(figsize=(6.4, 5.4), constrained_layout=True)
    draw_fim_map(ax, m)
    try:
        path = save_figure(fig, out, "fim-map", force, dpi=120)
    finally:
        plt.close(fig)
    opt = m["optimum_xy"]
    return {"optimum_xy": opt, "grid_optimum_xy": m["grid_optimum_xy"], "value": m["value"],
            "path": path}


def fim_map(
    auv_xy: Sequence[tuple[float, float]],
    criterion: str = "aopt",
    depth_m: float | Sequence[float] = 60.0,
    sigma_rad: float = 0.02,
    usv_z: float = 0.0,
    area: tuple[tuple[float, float], tuple[float, float]] = DEFAULT_AREA,
    resolution_m: float = 1.0,
    nit: int = 24,
    seed: int = 0,
    frequencies_hz: Sequence[float] = USBL_FREQUENCIES_HZ,
) -> dict[str, object]:
    """A criterion over the area and its DE optimum, ready for :func:`draw_fim_map`.

    Args:
        auv_xy: Horizontal AUV positions (m), world frame; AUV k uses channel k.
        criterion: One of ``fim.CRITERIA``.
        depth_m: AUV depth below the surface (m), one for all or one per AUV.
        sigma_rad: Constant phase noise std (rad); scales the ``aopt`` map (the CRB in metres).
        usv_z: Array height (m).
        area: ((x_min, x_max), (y_min, y_max)) (m).
        resolution_m: Grid step of the map (m).
        nit: DE generations for the marked optimum.
        seed: DE seed.
        frequencies_hz: USBL channels (Hz).

    Raises:
        ValueError: on an unknown criterion, no AUVs, too many AUVs, mismatched depths, or a
            grid of more than :data:`MAX_GRID_POINTS` points.
    """
    xy, depth = _checked_inputs(auv_xy, criterion, depth_m, area, resolution_m, nit,
                                frequencies_hz)
    n = xy.shape[0]
    (x0, x1), (y0, y1) = area
    auv = np.column_stack([xy, -depth])
    freq = np.asarray(frequencies_hz[:n], dtype=float)
    xs = np.arange(x0, x1 + 0.5 * resolution_m, resolution_m)
    ys = np.arange(y0, y1 + 0.5 * resolution_m, resolution_m)
    cost = criterion_cost_grid(xs, ys, auv, freq, criterion, sigma_rad, usv_z)
    iy, ix = np.unravel_index(np.argmin(cost), cost.shape)
    grid_opt = np.array([xs[ix], ys[iy]])
    opt, value = _de_optimum(auv, criterion, nit, area, sigma_rad, usv_z, seed, frequencies_hz)
    return {"xs": xs, "ys": ys, "shown": _display(cost, criterion, n), "criterion": criterion,
            "auv_xy": xy, "depth_m": depth, "frequencies_hz": freq, "optimum_xy": opt,
            "grid_optimum_xy": grid_opt, "value": value, "nit": nit, "sigma_rad": sigma_rad,
            "usv_z": usv_z, "area": ((x0, x1), (y0, y1))}


def _checked_inputs(auv_xy, criterion: str, depth_m, area, resolution_m: float, nit: int,
                    frequencies_hz: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fim_map`'s inputs checked: the AUVs' horizontal positions (n, 2) and their
    depths (n,).

    Raises:
        ValueError: as :func:`fim_map`.
    """
    validate_criterion(criterion)
    xy = np.asarray(auv_xy, dtype=float).reshape(-1, 2)
    n = xy.shape[0]
    if not 1 <= n <= len(frequencies_hz):
        raise ValueError(f"auv_xy holds {n} AUVs; need 1..{len(frequencies_hz)}")
    depth = (
        np.broadcast_to(np.asarray(depth_m, dtype=float), (n,))
        if np.ndim(depth_m) == 0
        else np.asarray(depth_m, dtype=float)
    )
    if depth.shape != (n,) or not np.all(np.isfinite(depth)) or np.any(depth <= 0):
        raise ValueError(f"depth_m = {depth_m!r} must be one positive depth or {n} of them")
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m = {resolution_m!r} must be > 0")
    if not np.all(np.isfinite(xy)):
        raise ValueError(f"auv_xy = {xy.tolist()!r} must be finite")
    (x0, x1), (y0, y1) = area
    lo, hi = np.array([x0, y0]) - AUV_MARGIN_M, np.array([x1, y1]) + AUV_MARGIN_M
    if np.any(xy < lo) or np.any(xy > hi):
        raise ValueError(f"auv_xy = {xy.tolist()!r}: expected positions within "
                         f"{AUV_MARGIN_M:g} m of the area, x {lo[0]:g}..{hi[0]:g} m and y "
                         f"{lo[1]:g}..{hi[1]:g} m")
    # the lengths np.arange gives in fim_map (both ends included)
    points = (math.ceil((x1 - x0) / resolution_m + 0.5)
              * math.ceil((y1 - y0) / resolution_m + 0.5))
    if points > MAX_GRID_POINTS:
        raise ValueError(f"resolution_m = {resolution_m!r} gives a {points:.3g}-point map; "
                         f"expected at most {MAX_GRID_POINTS:.0e} points (a coarser resolution)")
    if not (isinstance(nit, int | np.integer) and 1 <= nit <= MAX_NIT):
        raise ValueError(f"nit = {nit!r}; expected an integer in 1..{MAX_NIT}")
    return xy, depth


def _de_optimum(auv: np.ndarray, criterion: str, nit: int, area, sigma_rad: float,
                usv_z: float, seed: int, frequencies_hz: Sequence[float]):
    """The FIM planner's differential-evolution optimum over the whole area (its speed
    limit the area's diagonal, from the area's centre) and its criterion value."""
    (x0, x1), (y0, y1) = area
    span = math.hypot(x1 - x0, y1 - y0)
    planner = FimPlanner(
        FimPlannerConfig(
            criterion=criterion,
            nit=nit,
            area=area,
            max_speed_m_s=span,
            replan_interval_s=1.0,
            sigma_rad=sigma_rad,
            usbl=UsblConfig(frequencies_hz=tuple(frequencies_hz)),
        )
    )
    return planner.optimise(np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1), usv_z]), auv, seed)


def draw_fim_map(ax, m: dict, title: str | None = None, fontsize: float = 8.0) -> None:
    """Draws a :func:`fim_map` on matplotlib axes ``ax``: the criterion with its colour bar,
    the AUVs and the DE optimum."""
    from matplotlib.colors import LogNorm

    xs, ys, shown, criterion = m["xs"], m["ys"], m["shown"], m["criterion"]
    xy, depth, freq, opt = m["auv_xy"], m["depth_m"], m["frequencies_hz"], m["optimum_xy"]
    (x0, x1), (y0, y1) = m["area"]
    norm = (
        LogNorm(vmin=shown.min(), vmax=min(shown.max(), 100 * shown.min()))
        if criterion == "aopt"
        else None
    )
    cmap = "viridis_r" if criterion == "aopt" else "viridis"
    mesh = ax.pcolormesh(xs, ys, shown, shading="auto", cmap=cmap, norm=norm)
    levels = np.geomspace(norm.vmin, norm.vmax, 13) if norm is not None else 12
    ax.contour(xs, ys, shown, levels=levels, colors="white", linewidths=0.4, alpha=0.6)
    label = _LABELS[criterion] + (
        f"\nconstant sigma = {m['sigma_rad']:g} rad" if criterion == "aopt" else ""
    )
    ax.figure.colorbar(mesh, ax=ax, label=label)
    for k in range(len(xy)):
        ax.plot(*xy[k], marker="^", ms=10, color="tab:red", mec="k")
        ax.annotate(
            f"AUV {k}\n{freq[k] / 1e3:.0f} kHz, {depth[k]:.0f} m",
            xy[k],
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=fontsize,
            color="w",
        )
    ax.plot(
        *opt,
        marker="*",
        ms=16,
        color="gold",
        mec="k",
        label=f"DE optimum (nit {m['nit']}): ({opt[0]:.1f}, {opt[1]:.1f}) m",
    )
    ax.legend(loc="upper right", fontsize=fontsize)
    ax.set(
        xlim=(x0, x1),
        ylim=(y0, y1),
        aspect="equal",
        xlabel="x (m)",
        ylabel="y (m)",
        title=title or f"USBL FIM criterion '{criterion}', USV at z = {m['usv_z']:g} m",
    )


def parse_xy(text: str) -> tuple[float, float]:
    """``"25,93"`` -> (25.0, 93.0); raises ``argparse.ArgumentTypeError`` otherwise."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected finite x,y, got {text!r}")
    (x0, x1), (y0, y1) = DEFAULT_AREA
    m = AUV_MARGIN_M
    if not (x0 - m <= x <= x1 + m and y0 - m <= y <= y1 + m):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected x in {x0 - m:g}..{x1 + m:g} m and y in {y0 - m:g}..{y1 + m:g} "
            f"m (the area and {m:g} m around it)")
    return (x, y)


def add_fim_map_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Adds the ``fim-map`` options to ``parser`` (``usvauv-mj fim-map --auvs 25,93 95,40``)."""
    parser.add_argument(
        "--auvs",
        type=parse_xy,
        nargs="+",
        required=True,
        metavar="X,Y",
        help="horizontal AUV positions in metres, each within 50 m of the 200 m x 200 m area "
        "(AUV k uses channel k)",
    )
    parser.add_argument("--out", default="fim.png", help="output image (default fim.png)")
    parser.add_argument(
        "--criterion", default="aopt", choices=CRITERIA, help="planning criterion (default aopt)"
    )
    parser.add_argument(
        "--depth-m",
        type=arg_float(0.0, 120.0, lo_open=True, unit="m"),
        nargs="+",
        default=[60.0],
        help="AUV depth below the surface in m: one, or one per AUV",
    )
    parser.add_argument("--resolution-m", type=arg_float(0.2, 200.0, unit="m"), default=1.0,
                        help="grid step (m, 0.2..200)")
    parser.add_argument("--nit", type=arg_int(1, MAX_NIT), default=24,
                        help=f"DE generations (1..{MAX_NIT}, default 24)")
    parser.add_argument("--seed", type=arg_int(0, 2**32 - 1), default=0, help="DE seed")
    parser.add_argument("--force", action="store_true",
                        help="replace --out even if this command did not make it")
    return parser


def run_fim_map(args: argparse.Namespace) -> int:
    """Runs ``fim-map`` from parsed arguments; prints the optimum. Returns the exit code."""
    depth = args.depth_m[0] if len(args.depth_m) == 1 else args.depth_m
    res = plot_fim_map(
        args.auvs,
        args.out,
        criterion=args.criterion,
        depth_m=depth,
        resolution_m=args.resolution_m,
        nit=args.nit,
        seed=args.seed,
        force=getattr(args, "force", False),
    )
    ox, oy = res["optimum_xy"]
    gx, gy = res["grid_optimum_xy"]
    print(
        f"{args.criterion} optimum (DE nit {args.nit}): ({ox:.2f}, {oy:.2f}) m, value "
        f"{res['value']:.6g}; grid optimum ({gx:.1f}, {gy:.1f}) m; wrote {res['path']}"
    )
    return 0


if __name__ == "__main__":
    _parser = add_fim_map_arguments(argparse.ArgumentParser(description=__doc__))
    raise SystemExit(run_fim_map(_parser.parse_args()))
