"""Paired comparisons of two policies on the same held-out seeds, from evaluate.py's
``episodes.csv``: per metric, on how many seeds policy A beats policy B, and the mean paired
difference with its standard deviation.

    python -m training.paired training/results/current/episodes.csv --sea extreme \
        --a "TD3 (ESC-trained) final ep 450" --b greedy random
"""

from __future__ import annotations

import argparse
import csv
import sys

import numpy as np

__all__ = ["paired", "main"]

METRICS = ("ARPT", "SSN", "SDR_Mbps")


def paired(rows: list[dict], a: str, b: str, sea: str, metric: str,
           n_auvs: int | None = None) -> tuple[int, int, float, float]:
    """(wins of ``a``, seeds compared, mean of a − b, std of a − b) for one metric, over the
    (N, seed) pairs both have (``n_auvs``: that team size only)."""
    def by_seed(policy):
        return {(r["N"], r["seed"]): float(r[metric]) for r in rows
                if r["policy"] == policy and r["sea"] == sea
                and (n_auvs is None or int(r["N"]) == n_auvs)}
    ra, rb = by_seed(a), by_seed(b)
    keys = sorted(set(ra) & set(rb))
    if not keys:
        raise ValueError(f"no common seeds for {a!r} and {b!r} in the {sea} sea")
    d = np.array([ra[k] - rb[k] for k in keys])
    return int(np.sum(d > 0)), len(keys), float(d.mean()), float(d.std(ddof=1) if len(d) > 1
                                                                   else 0.0)


def main(argv: list[str] | None = None) -> int:
    """Prints a Markdown table of paired comparisons."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("episodes", help="episodes.csv written by evaluate.py")
    p.add_argument("--a", required=True, help="the policy compared (its name in the CSV)")
    p.add_argument("--b", nargs="+", required=True, help="the policies it is compared with")
    p.add_argument("--sea", nargs="+", default=["extreme", "ideal"], help="sea presets")
    p.add_argument("--n-auvs", nargs="+", type=int, default=[None],
                   help="one comparison per team size (default: all the pairs together)")
    args = p.parse_args(argv)
    try:
        with open(args.episodes, newline="") as f:
            rows = list(csv.DictReader(f))
        print(f"Paired on the same seeds: {args.a} vs each baseline (wins = seeds where it is "
              "higher; difference = mean ± std of the per-seed differences).\n")
        print("| baseline | sea | N | metric | wins | n | difference |")
        print("|---|---|---|---|---|---|---|")
        for b in args.b:
            for sea in args.sea:
                for n_auvs in args.n_auvs:
                    for m in METRICS:
                        w, n, mu, sd = paired(rows, args.a, b, sea, m, n_auvs)
                        print(f"| {b} | {sea} | {n_auvs or 'all'} | {m} | {w} | {n} | "
                              f"{mu:+.2f} ± {sd:.2f} |")
    except (OSError, KeyError, ValueError) as exc:
        print(f"paired: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
