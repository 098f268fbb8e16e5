"""Paired comparisons of two policies on the same held-out seeds, from evaluate.py's
``episodes.csv``: per metric, on how many seeds policy A beats policy B, and the mean paired
difference with its standard deviation and 95 % confidence interval
(:func:`usvauv_mj.stats.paired_difference`, the helper of every table).

    python -m training.paired results/training-runs/current/episodes.csv --sea extreme \
        --a "TD3 (ESC-trained) final ep 450" --b greedy random
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

from usvauv_mj.stats import paired_difference

__all__ = ["paired", "paired_ci", "main"]

METRICS = ("ARPT", "SSN", "SDR_Mbps")


def _pairs(rows: list[dict], a: str, b: str, sea: str, metric: str,
           n_auvs: int | None) -> tuple[list[float], list[float]]:
    """The values of ``a`` and ``b`` on the (N, seed) pairs both have, in the same order."""
    def by_seed(policy):
        return {(r["N"], r["seed"]): float(r[metric]) for r in rows
                if r["policy"] == policy and r["sea"] == sea
                and (n_auvs is None or int(r["N"]) == n_auvs)}
    ra, rb = by_seed(a), by_seed(b)
    keys = sorted(set(ra) & set(rb))
    if not keys:
        raise ValueError(f"no common seeds for {a!r} and {b!r} in the {sea} sea")
    return [ra[k] for k in keys], [rb[k] for k in keys]


def paired(rows: list[dict], a: str, b: str, sea: str, metric: str,
           n_auvs: int | None = None) -> tuple[int, int, float, float]:
    """(wins of ``a``, seeds compared, mean of a − b, std of a − b) for one metric, over the
    (N, seed) pairs both have (``n_auvs``: that team size only); the std is
    :func:`usvauv_mj.stats.paired_difference`'s (NaN below 2 seeds, 0 where the differences do
    not vary), as in every table."""
    p = paired_difference(*_pairs(rows, a, b, sea, metric, n_auvs))
    return p.better, p.n, p.mean, p.std


def paired_ci(rows: list[dict], a: str, b: str, sea: str, metric: str,
              n_auvs: int | None = None) -> str:
    """The 95 % confidence interval of the mean difference (t), ``[lo, hi]`` (``–`` below 2
    seeds or where the differences do not vary), over the same pairs as :func:`paired`."""
    p = paired_difference(*_pairs(rows, a, b, sea, metric, n_auvs))
    return "–" if p.n < 2 else f"[{p.ci_low:+.2f}, {p.ci_high:+.2f}]"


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
              "higher; difference = mean ± std of the per-seed differences; 95 % CI of the "
              "mean from t).\n")
        print("| baseline | sea | N | metric | wins | n | difference | 95 % CI |")
        print("|---|---|---|---|---|---|---|---|")
        for b in args.b:
            for sea in args.sea:
                for n_auvs in args.n_auvs:
                    for m in METRICS:
                        w, n, mu, sd = paired(rows, args.a, b, sea, m, n_auvs)
                        ci = paired_ci(rows, args.a, b, sea, m, n_auvs)
                        spread = "" if math.isnan(sd) else f" ± {sd:.2f}"
                        print(f"| {b} | {sea} | {n_auvs or 'all'} | {m} | {w} | {n} | "
                              f"{mu:+.2f}{spread} | {ci} |")
    except (OSError, KeyError, ValueError) as exc:
        print(f"paired: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
