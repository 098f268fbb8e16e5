"""What a training log says, in the units the docs quote: 10-episode blocks of a
``train.csv`` (mean SSN, early ends) and the §IV.D convergence slopes of each metric.

    python -m training.train_blocks results/training-runs/td3_train.csv
"""

from __future__ import annotations

import argparse
import csv
import sys

import numpy as np

__all__ = ["blocks", "convergence_slopes", "main"]

WINDOW = 25
"""The §IV.D moving-average window and slope span (episodes), as in the training monitor."""


def _column(rows: list[dict], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] != "" else np.nan for r in rows])


def blocks(rows: list[dict], size: int = 10) -> list[tuple[int, int, float, int]]:
    """(first episode, last episode, mean SSN, early ends) per block of ``size`` episodes."""
    ssn, term = _column(rows, "SSN"), _column(rows, "terminated")
    ep = _column(rows, "episode").astype(int)
    return [(int(ep[i]), int(ep[min(i + size, len(ep)) - 1]), float(ssn[i:i + size].mean()),
             int(np.nansum(term[i:i + size]))) for i in range(0, len(rows), size)]


def convergence_slopes(rows: list[dict], name: str) -> np.ndarray:
    """``|least-squares slope|`` per episode of the 25-episode moving average over its last 25
    values, for every episode where it is defined (§IV.D; units of the metric per episode)."""
    x = _column(rows, name)
    ma = np.convolve(x, np.ones(WINDOW) / WINDOW, "valid")
    t = np.arange(WINDOW)
    return np.array([abs(np.polyfit(t, ma[i - WINDOW + 1:i + 1], 1)[0])
                     for i in range(WINDOW - 1, len(ma))])


def main(argv: list[str] | None = None) -> int:
    """Prints the blocks and the slopes' maxima and medians."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("train_csv", help="a run's train.csv")
    p.add_argument("--block", type=int, default=10, help="episodes per block (default 10)")
    args = p.parse_args(argv)
    if args.block < 1:
        print(f"train_blocks: --block = {args.block}; expected >= 1", file=sys.stderr)
        return 2
    try:
        with open(args.train_csv, newline="") as f:
            rows = list(csv.DictReader(f))
        print("| episodes | mean SSN | early ends |\n|---|---|---|")
        for a, b, s, t in blocks(rows, args.block):
            print(f"| {a}–{b} | {s:.1f} | {t} |")
        print("\n§IV.D slopes of the 25-episode moving average (per episode; the rule needs "
              "all < 0.2):\n\n| metric | max | median |\n|---|---|---|")
        for name in ("SDR_Mbps", "EC_W", "ARPT"):
            s = convergence_slopes(rows, name)
            print(f"| {name} | {s.max():.3f} | {np.median(s):.3f} |")
    except (OSError, KeyError, ValueError) as exc:
        print(f"train_blocks: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
