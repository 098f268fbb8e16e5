"""Pictures of a sea preset: surface elevation and currents at chosen times (paper Fig. 3)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from usvauv_mj.domain import DOMAIN
from usvauv_mj.hydro.ocean import OceanSnapshot
from usvauv_mj.hydro.seas import SEA_PRESETS, Sea, make_sea
from usvauv_mj.safeio import arg_float, arg_int, check_output_file, finite_number, save_figure

__all__ = ["MAX_TIME_S", "plot_sea", "add_sea_arguments", "run_sea"]

MAX_TIME_S = 86_400.0
"""Latest instant ``sea`` draws (s): one day of simulated sea takes ~10 s to advance here
(the fields are stepped from t = 0); later instants would run for hours."""
WATER_DEPTH_M = 120.0
"""Water depth (paper Table II): the deepest current there is to draw (m)."""


def _still_sample(x, y, z):
    return OceanSnapshot().sample(x, y, z, 0.0)


def _advance_to(sea, t_now: float, t_target: float, dt_s: float):
    """Advances ``sea`` from t_now to t_target in control steps (last one partial)."""
    snap = None
    while t_target - t_now > 1e-9:
        step = min(dt_s, t_target - t_now)
        snap = sea.advance(t_now, step)
        t_now += step
    return snap, t_now


def plot_sea(
    preset: str,
    times_s: Sequence[float],
    out: str | Path,
    seed: int = 0,
    depth_m: float = 20.0,
    extent_m: tuple[float, float] = (DOMAIN.x_m, DOMAIN.y_m),
    dt_s: float = 1.0,
    n_points: int = 81,
    force: bool = False,
) -> Path:
    """Draws eta (colour) and the current at ``depth_m`` (streamlines) at each time, side by side.

    Args:
        preset: a name from :data:`~usvauv_mj.hydro.seas.SEA_PRESETS`.
        times_s: instants to draw (s), >= 0.
        out: image path (the format follows the suffix, e.g. ``.png``).
        seed: seed of the ``RandomState`` the sea is reset with.
        depth_m: depth (m, positive down) at which the current is drawn.
        extent_m: (Lx, Ly) of the drawn domain (m).
        dt_s: control interval the sea is advanced by (s).
        n_points: grid points per axis.
        force: replace ``out`` even if ``sea`` did not make it.

    Returns:
        The path written.

    Raises:
        ValueError: no times, a time outside [0, :data:`MAX_TIME_S`] or not finite, a depth
            outside [0, 120] m.
        OutputError: ``out`` cannot be written or is not this command's to replace.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = sorted(finite_number("times_s", t, 0.0, MAX_TIME_S, unit="s") for t in times_s)
    if not times:
        raise ValueError(f"times_s = {list(times_s)!r} is invalid: must be non-empty")
    depth_m = finite_number("depth_m", depth_m, 0.0, WATER_DEPTH_M, unit="m")
    finite_number("dt_s", dt_s, 0.0, 3600.0, lo_open=True, unit="s")
    check_output_file(out, "sea", force)
    sea = make_sea(preset)
    sea.reset(np.random.RandomState(seed), 0.0)
    xs = np.linspace(0.0, extent_m[0], n_points)
    ys = np.linspace(0.0, extent_m[1], n_points)
    frames = _sea_frames(sea, times, xs, ys, depth_m, dt_s)
    eta_lo = min(float(f[1].min()) for f in frames)
    eta_hi = max(float(f[1].max()) for f in frames)
    if eta_hi - eta_lo < 1e-6:
        eta_lo, eta_hi = eta_lo - 0.5, eta_hi + 0.5
    spd_hi = max(float(np.hypot(f[2], f[3]).max()) for f in frames) or 1.0
    fig, axes = plt.subplots(
        1,
        len(frames),
        figsize=(4.2 * len(frames) + 1.2, 5.2),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    mesh = None
    for ax, frame in zip(axes[0], frames, strict=True):
        mesh = _draw_frame(ax, xs, ys, frame, (eta_lo, eta_hi), spd_hi, extent_m)
    axes[0][0].set_ylabel("y (m)")
    fig.suptitle(f"sea '{preset}' (seed {seed}): eta (colour), current at {depth_m:g} m depth")
    cbar = fig.colorbar(mesh, ax=axes[0].tolist(), shrink=0.9)
    cbar.set_label("surface elevation eta (m)")
    try:
        return save_figure(fig, out, "sea", force, dpi=110)
    finally:
        plt.close(fig)


def _sea_frames(sea, times: list[float], xs: np.ndarray, ys: np.ndarray, depth_m: float,
                dt_s: float) -> list[tuple]:
    """``(t, eta, u, v, vortex centres or None)`` on the grid ``xs`` x ``ys`` at each of the
    sorted ``times``, the sea advanced from 0 in ``dt_s`` steps; the current at ``depth_m``."""
    gx, gy = np.meshgrid(xs, ys)
    frames = []
    t_now = 0.0
    for t in times:
        snap, t_now = _advance_to(sea, t_now, t, dt_s)
        if snap is None:  # t == 0: the initial state
            sampler = sea.sample_direct if isinstance(sea, Sea) else _still_sample
            vel, _ = sampler(gx, gy, -depth_m)
            _, eta = sampler(gx, gy, 0.0)
        else:
            vel, _ = snap.sample(gx, gy, -depth_m, t)
            _, eta = snap.sample(gx, gy, 0.0, t)
        centres = (
            sea.vortices.centres(t) if isinstance(sea, Sea) and sea.vortices is not None else None
        )
        frames.append((t, eta, vel[..., 0], vel[..., 1], centres))
    return frames


def _draw_frame(ax, xs: np.ndarray, ys: np.ndarray, frame: tuple,
                eta_range: tuple[float, float], spd_hi: float,
                extent_m: tuple[float, float]):
    """One panel: eta in colour over ``eta_range``, streamlines of the current (widths
    relative to ``spd_hi``), the vortex centres; returns the colour mesh."""
    t, eta, u, v, centres = frame
    mesh = ax.pcolormesh(
        xs, ys, eta, cmap="viridis", vmin=eta_range[0], vmax=eta_range[1], shading="gouraud"
    )
    speed = np.hypot(u, v)
    if speed.max() > 1e-9:
        ax.streamplot(
            xs,
            ys,
            u,
            v,
            color="white",
            density=1.1,
            linewidth=0.4 + 1.8 * speed / spd_hi,
            arrowsize=0.8,
        )
    if centres is not None and len(centres):
        ax.plot(centres[:, 0], centres[:, 1], "r+", ms=8, mew=1.5)
    ax.set_title(
        f"t = {t:g} s   |V|max = {speed.max():.2f} m/s\n"
        f"eta in [{eta.min():.2f}, {eta.max():.2f}] m",
        fontsize=9,
    )
    ax.set_xlim(0, extent_m[0])
    ax.set_ylim(0, extent_m[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    return mesh


def add_sea_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Adds the ``sea`` sub-command's options (``--preset --times --out --seed --depth``).

    Args:
        parser: the (sub-)parser to extend.

    Returns:
        The same parser.
    """
    parser.add_argument("--preset", default="extreme", choices=SEA_PRESETS, help="sea preset")
    parser.add_argument(
        "--times", type=arg_float(0.0, MAX_TIME_S, unit="s"), nargs="+",
        default=[25.0, 50.0, 75.0], help=f"instants (s, 0..{MAX_TIME_S:g})"
    )
    parser.add_argument("--out", type=Path, default=Path("sea.png"), help="image path")
    parser.add_argument("--seed", type=arg_int(0, 2**32 - 1), default=0, help="random seed")
    parser.add_argument(
        "--depth", type=arg_float(0.0, WATER_DEPTH_M, unit="m"), default=20.0,
        help="depth (m, positive down, 0..120) of the current"
    )
    parser.add_argument("--force", action="store_true",
                        help="replace --out even if this command did not make it")
    return parser


def run_sea(args: argparse.Namespace) -> int:
    """Runs the ``sea`` sub-command from parsed arguments; prints ``wrote PATH``.

    Args:
        args: the namespace from a parser built with :func:`add_sea_arguments`.

    Returns:
        Exit status 0.
    """
    path = plot_sea(args.preset, args.times, args.out, seed=args.seed, depth_m=args.depth,
                    force=getattr(args, "force", False))
    print(f"wrote {path}")
    return 0
