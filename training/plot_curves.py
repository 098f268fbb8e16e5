"""Learning curves (the paper's Fig. 4 layout) over training seeds, from runs' ``train.csv``.

Usage::

    python -m training.plot_curves runs/td3_n2_extreme_fim --out curves.png
    python -m training.plot_curves "TD3, replay 2e5=runs/td3_s0,runs/td3_s1,runs/td3_s2" \\
        "SAC=runs/sac_s0,runs/sac_s1" --out curves.png

Each positional argument is one configuration: ``LABEL=PATH[,PATH...]`` or ``PATH``, where a
PATH is a run folder (with ``train.csv``, and ``config.json`` / ``summary.json`` if it has
them) or a ``train.csv`` itself, and the paths of one configuration are its training seeds.
Without ``LABEL=``, the label says what the run is from its ``config.json`` (algorithm, N,
sea, observation, replay size), else the file's name.

Per metric (SDR, EC, ARPT, SSN), per configuration: the mean over its seeds of the
``--window``-episode moving average (line) and a band of +-1 standard deviation over the seeds,
up to the episode every seed reached; a configuration with one seed shows the 25th-75th
percentile of the episodes inside the window instead (and its raw episodes, faint). Dots: the
validation rounds (mean over seeds); dashed: the convergence episode of each seed (paper
§IV.D). The y axes have robust limits (the episodes within 3 interquartile ranges of the
quartiles, Tukey's far-out fences, and every curve): an episode outside is drawn as a triangle
on the edge and counted in the panel (the legend says so), so that a few episodes that ended
with the failure penalty do not flatten a panel.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import warnings

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

__all__ = ["PANELS", "Curve", "load_curve", "parse_spec", "curves_figure", "main"]

PANELS = (("SDR_Mbps", "SDR (Mbps)"), ("EC_W", "EC (W)"), ("ARPT", "ARPT (reward per step)"),
          ("SSN", "SSN (uploads per episode)"))
_FENCE = 3.0
"""A panel shows the episodes within this many interquartile ranges of the quartiles
(Tukey's far-out fences) and every curve; an episode beyond is a triangle on the edge."""
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:gray")


def _col(rows, key):
    return np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])


class Curve:
    """One training run: its episodes' metrics, validation rounds and convergence."""

    def __init__(self, path: str, rows: list[dict], config: dict | None,
                 converged_at: int | None) -> None:
        self.path = path
        self.rows = rows
        self.config = config
        self.converged_at = converged_at
        self.episode = _col(rows, "episode")

    def values(self, key: str) -> np.ndarray:
        return _col(self.rows, key)

    def validation(self, key: str) -> np.ndarray:
        return _col(self.rows, f"val_{key}") if self.rows and f"val_{key}" in self.rows[0] \
            else np.full(len(self.rows), np.nan)


def load_curve(path: str) -> Curve:
    """A run folder (``train.csv`` inside) or a ``train.csv`` file.

    Raises:
        FileNotFoundError: no ``train.csv`` there.
        ValueError: a ``train.csv`` without episodes.
    """
    folder = path if os.path.isdir(path) else os.path.dirname(path)
    csv_path = os.path.join(path, "train.csv") if os.path.isdir(path) else path
    if not os.path.isfile(csv_path):
        raise FileNotFoundError(f"{path}: no train.csv (expected a run folder or a train.csv)")
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows or "episode" not in rows[0]:
        raise ValueError(f"{csv_path}: no episodes (expected the train.csv of a training run)")
    config = summary = None
    if os.path.isdir(path):
        for name in ("config.json", "summary.json"):
            p = os.path.join(folder, name)
            if os.path.isfile(p):
                try:
                    with open(p, encoding="utf-8") as f:
                        data = json.load(f)
                except (ValueError, RecursionError) as exc:  # not JSON, or nested too deep
                    raise ValueError(f"{p} is not a readable "
                                     f"{name.removesuffix('.json')} ({type(exc).__name__})"
                                     ) from None
                if name == "config.json":
                    config = data
                else:
                    summary = data
    conv = summary.get("converged_at") if summary else None
    if conv is None and "converged" in rows[0]:
        c = [r["converged"] for r in rows if r.get("converged")]
        conv = int(float(c[-1])) if c else None
    return Curve(path, rows, config, conv)


def describe(curve: Curve) -> str:
    """What a run is, from its config (algorithm, N, sea, observation, replay), else its
    file's name."""
    cfg = curve.config
    if not cfg:
        base = os.path.basename(os.path.normpath(curve.path))
        return os.path.basename(os.path.dirname(os.path.normpath(curve.path))) \
            if base == "train.csv" else base.removesuffix(".csv")
    env, net = cfg.get("env", {}), cfg.get("network", {})
    parts = [str(cfg.get("algorithm", "?")).upper() + (" shared" if net.get("shared") else ""),
             f"N = {env.get('n_auvs', '?')}", str(env.get("sea", "?"))]
    if env.get("observation"):
        parts.append(f"{env['observation']} observation")
    size = cfg.get("replay_buffer", {}).get("size")
    if size:
        parts.append(f"replay {size:.0e}".replace("e+0", "e"))
    return ", ".join(parts)


def parse_spec(spec: str) -> tuple[str | None, list[str]]:
    """``LABEL=PATH[,PATH...]`` or ``PATH[,PATH...]`` -> (label or None, paths).

    Raises:
        ValueError: an empty label or path.
    """
    label, sep, rest = spec.rpartition("=") if "=" in spec else (None, "", spec)
    if sep and not label.strip():
        raise ValueError(f"{spec!r}: empty label before '='; expected LABEL=PATH[,PATH...]")
    paths = [p.strip() for p in rest.split(",")]
    if not all(paths):
        raise ValueError(f"{spec!r}: an empty path; expected LABEL=PATH[,PATH...]")
    return (label.strip() if sep else None), paths


def _moving(y: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moving mean, 25th and 75th percentile over ``w`` episodes (NaN-aware), at the
    window's last episode; NaN where the window is not full."""
    n = len(y)
    mean, q1, q3 = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    for i in range(w - 1, n):
        win = y[i - w + 1: i + 1]
        win = win[np.isfinite(win)]
        if len(win):
            mean[i] = win.mean()
            q1[i], q3[i] = np.percentile(win, (25.0, 75.0))
    return mean, q1, q3


def _group_curve(curves: list[Curve], key: str, w: int):
    """(episodes, mean line, band low, band high, per-seed raw) over one configuration's
    seeds, on the union of their episodes."""
    episodes = np.unique(np.concatenate([c.episode for c in curves]))
    idx = {e: i for i, e in enumerate(episodes)}
    mas = np.full((len(curves), len(episodes)), np.nan)
    q1s, q3s = np.full_like(mas, np.nan), np.full_like(mas, np.nan)
    for s, c in enumerate(curves):
        m, q1, q3 = _moving(c.values(key), min(w, len(c.rows)))
        cols = [idx[e] for e in c.episode]
        mas[s, cols], q1s[s, cols], q3s[s, cols] = m, q1, q3
    if len(curves) == 1:  # one seed: the spread of its episodes inside the window
        return episodes, mas[0], q1s[0], q3s[0]
    count = np.isfinite(mas).sum(axis=0)
    with warnings.catch_warnings():  # episodes no seed has yet: all-NaN columns
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(mas, axis=0)
        spread = np.nanstd(mas, axis=0)
    mean[count < len(curves)] = np.nan  # the mean over the seeds: where every seed is
    spread[count < len(curves)] = np.nan
    return episodes, mean, mean - spread, mean + spread


def curves_figure(groups: list[tuple[str, list[Curve]]], window: int = 25,
                  title: str | None = None) -> Figure:
    """The figure (module docstring): one column per metric, one colour per configuration;
    ``title`` goes before the description of the lines."""
    fig = Figure(figsize=(17, 4.6), layout="constrained")  # no pyplot: nothing global
    axes = fig.subplots(1, len(PANELS))
    handles = []
    single = any(len(c) == 1 for _, c in groups)
    multi = any(len(c) > 1 for _, c in groups)
    drawn: dict[str, list[np.ndarray]] = {key: [] for key, _ in PANELS}  # what limits keep
    for gi, (label, curves) in enumerate(groups):
        color = _COLORS[gi % len(_COLORS)]
        seeds = len(curves)
        handles.append((Line2D([], [], color=color, lw=2),
                        f"{label} ({seeds} seed{'s' if seeds > 1 else ''})"))
        for ax, (key, _) in zip(axes, PANELS, strict=True):
            drawn[key] += _draw_group(ax, key, curves, color, window)
    notes = []
    for ax, (key, panel) in zip(axes, PANELS, strict=True):
        if _scale_panel(ax, key, groups, drawn[key]):
            notes.append(panel.split(" (")[0])
        ax.set_title(panel)
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    h = handles + _legend_extra(groups, single, multi, bool(notes))
    fig.legend([a for a, _ in h], [b for _, b in h], loc="outside lower center",
               ncol=min(4, len(h)), fontsize=8, frameon=False)
    what = f"{window}-episode moving average, mean over the training seeds"
    fig.suptitle(f"{title}: {what}" if title else f"Learning curves: {what}", fontsize=11)
    return fig


def _draw_group(ax, key: str, curves: list[Curve], color, window: int) -> list[np.ndarray]:
    """One configuration's curve of metric ``key`` on ``ax``: the moving average with its
    band (one seed: its episodes faint too), the validation points, the convergence
    episodes; returns the lines the axis limits must keep."""
    drawn = []
    seeds = len(curves)
    ep, mean, lo, hi = _group_curve(curves, key, window)
    if seeds == 1:
        ax.plot(curves[0].episode, curves[0].values(key), color=color, alpha=0.18,
                lw=0.7)
    ax.fill_between(ep, lo, hi, color=color, alpha=0.2, lw=0)
    ax.plot(ep, mean, color=color, lw=2)
    drawn.append(mean)  # the bands may leave the axes; the lines may not
    vals = [c.validation(key) for c in curves]
    vep = np.unique(np.concatenate([c.episode[np.isfinite(v)]
                                    for c, v in zip(curves, vals, strict=True)]))
    if len(vep):
        vmean = [np.nanmean([v[c.episode == e][0] for c, v in zip(curves, vals,
                                                                  strict=True)
                             if np.any(c.episode == e) and np.isfinite(
                                 v[c.episode == e][0])]) for e in vep]
        ax.plot(vep, vmean, "o", ms=3.5, color=color, mec="k", mew=0.3)
        drawn.append(np.asarray(vmean, float))
    for c in curves:
        if c.converged_at:
            ax.axvline(c.converged_at, ls="--", color=color, lw=1)
    return drawn


def _scale_panel(ax, key: str, groups: list[tuple[str, list[Curve]]],
                 drawn: list[np.ndarray]) -> bool:
    """The y limits of metric ``key``'s panel: the episodes within ``_FENCE`` IQR of the
    quartiles and every drawn line; the episodes beyond marked at the edge and counted in
    the corner. True when there are such off-scale episodes."""
    raw = np.concatenate([c.values(key) for _, cs in groups for c in cs])
    raw = raw[np.isfinite(raw)]
    lines = np.concatenate(drawn) if drawn else np.zeros(0)
    lines = lines[np.isfinite(lines)]
    if not len(raw):
        return False
    q1, q3 = np.percentile(raw, (25.0, 75.0))
    fence = _FENCE * (q3 - q1)
    lo, hi = max(raw.min(), q1 - fence), min(raw.max(), q3 + fence)
    lo, hi = min(lo, lines.min(initial=lo)), max(hi, lines.max(initial=hi))
    pad = 0.06 * (hi - lo if hi > lo else max(abs(hi), 1.0))
    lo, hi = lo - pad, hi + pad
    ax.set_ylim(lo, hi)
    below = int((raw < lo).sum())
    above = int((raw > hi).sum())
    for _, cs in groups:
        for c in cs:
            y = c.values(key)
            for mask, edge, mark in ((y < lo, lo, "v"), (y > hi, hi, "^")):
                if mask.any():
                    ax.plot(c.episode[mask], np.full(mask.sum(), edge), mark,
                            ms=5, color="k", clip_on=False, zorder=5)
    if not (below or above):
        return False
    words = [f"{below} below {lo:.3g}" if below else "",
             f"{above} above {hi:.3g}" if above else ""]
    ax.text(0.99, 0.02, "off-scale episodes: " + ", ".join(w for w in words if w),
            transform=ax.transAxes, ha="right", va="bottom", fontsize=7)
    return True


def _legend_extra(groups: list[tuple[str, list[Curve]]], single: bool, multi: bool,
                  off_scale: bool) -> list[tuple]:
    """The legend's entries after the configurations': validation points, the band, the
    convergence episode and the off-scale marker where they are drawn."""
    band = []
    if multi:
        band.append("band: ±1 s.d. over the seeds")
    if single:
        band.append("one seed: band 25-75 % of the episodes in the window; faint: episodes")
    extra = [(Line2D([], [], ls="", marker="o", ms=4, color="0.5", mec="k", mew=0.3),
              "validation (mean over seeds)"),
             (Patch(color="0.5", alpha=0.3), "; ".join(band))]
    if any(c.converged_at for _, cs in groups for c in cs):
        extra.append((Line2D([], [], ls="--", color="0.4"), "convergence episode"))
    if off_scale:
        extra.append((Line2D([], [], ls="", marker="v", ms=5, color="k"),
                      f"off-scale episode (beyond {_FENCE:g} IQR of the quartiles)"))
    return extra


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", metavar="[LABEL=]PATH[,PATH...]",
                   help="one configuration per argument: its runs (folders with train.csv, "
                        "or train.csv files) are its seeds; LABEL= names it")
    p.add_argument("--out", default="results/training-runs/curves.png", help="image path")
    p.add_argument("--window", type=int, default=25,
                   help="moving-average window (episodes, default 25)")
    p.add_argument("--title", help="what the runs have in common (e.g. 'N = 2, extreme sea')")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if this script did not make it")
    a = p.parse_args(argv)
    if a.window < 1:
        p.error(f"--window {a.window}: expected an integer >= 1")
    groups = []
    for spec in a.runs:
        try:
            label, paths = parse_spec(spec)
            curves = [load_curve(path) for path in paths]
        except (OSError, ValueError) as exc:
            p.error(str(exc))
        groups.append((label or describe(curves[0]), curves))
    fig = curves_figure(groups, a.window, a.title)
    from usvauv_mj.safeio import save_figure

    save_figure(fig, a.out, "plot-curves", a.force, dpi=110)
    print(f"wrote {a.out}")
    return a.out


def cli(argv=None) -> int:
    """The script's command line: a failure is one line and exit status 2."""
    import sys

    try:
        main(argv)
    except SystemExit as exc:  # argparse's own errors (usage and message printed): 2
        return exc.code if isinstance(exc.code, int) else 2
    except KeyboardInterrupt:
        print("plot_curves.py: interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, KeyError, OSError) as exc:
        print(f"plot_curves.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
