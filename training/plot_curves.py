"""Learning curves (the paper's Fig. 4 layout) from one or more runs' ``train.csv``.

    python -m training.plot_curves runs/td3_n2_extreme_fim --out training/curves.png

Per metric (SDR, EC, ARPT, SSN): the raw episode values (faint), their 25-episode moving
average, the validation rounds (dots) and the convergence episode (dashed line, paper §IV.D).
"""

from __future__ import annotations

import argparse
import csv
import json
import os

import numpy as np
from matplotlib.figure import Figure

PANELS = (("SDR_Mbps", "SDR (Mbps)"), ("EC_W", "EC (W)"), ("ARPT", "ARPT"), ("SSN", "SSN"))


def _col(rows, key):
    return np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run directories (each with train.csv)")
    p.add_argument("--out", default="training/curves.png", help="image path")
    p.add_argument("--window", type=int, default=25,
                   help="moving-average window (episodes, default 25)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if this script did not make it")
    a = p.parse_args(argv)
    fig = Figure(figsize=(16, 3.6))  # no pyplot: no GUI backend, nothing global to set
    axes = fig.subplots(1, 4)
    for run in a.runs:
        with open(os.path.join(run, "train.csv")) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        label = os.path.basename(os.path.normpath(run))
        ep = _col(rows, "episode")
        conv = None
        summ = os.path.join(run, "summary.json")
        if os.path.exists(summ):
            try:
                with open(summ, encoding="utf-8") as f:
                    data = json.load(f)
            except (ValueError, RecursionError) as exc:  # not JSON, or nested too deep
                raise ValueError(f"{summ} is not a readable summary ({type(exc).__name__})"
                                 ) from None
            conv = data.get("converged_at") if isinstance(data, dict) else None
        else:
            c = [r["converged"] for r in rows if r.get("converged")]
            conv = int(c[-1]) if c else None
        for ax, (key, title) in zip(axes, PANELS, strict=True):
            y = _col(rows, key)
            line = ax.plot(ep, y, alpha=0.2, lw=0.8)[0]
            w = min(a.window, len(y))
            ma = np.convolve(y, np.ones(w) / w, mode="valid")
            ax.plot(ep[w - 1:], ma, color=line.get_color(), lw=2, label=f"{label} (MA{w})")
            v = _col(rows, f"val_{key}")
            ok = np.isfinite(v)
            if ok.any():
                ax.plot(ep[ok], v[ok], "o", ms=3, color=line.get_color(), label="validation")
            if conv:
                ax.axvline(conv, ls="--", color=line.get_color(), lw=1)
            ax.set_title(title)
            ax.set_xlabel("episode")
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    from usvauv_mj.safeio import save_figure

    save_figure(fig, a.out, "plot-curves", a.force, dpi=110)
    print(f"wrote {a.out}")
    return a.out


def cli(argv=None) -> int:
    """The script's command line: a failure is one line and exit status 2."""
    import sys

    try:
        main(argv)
    except KeyboardInterrupt:
        print("plot_curves.py: interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, KeyError, OSError) as exc:
        print(f"plot_curves.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
