"""Training runs side by side, from their ``train.csv`` logs: per block of episodes the mean
ARPT, SSN and collisions and the early ends, plus every validation round (held-out seeds
100000+). This is what the "what each change did" table of docs/training.md is made of.

    python -m training.compare_runs \
        "no prior, N=4=results/training-runs/variants/noprior_n4_train.csv" \
        "greedy prior, N=4=runs/prior_n4/train.csv" --block 20
"""

from __future__ import annotations

import argparse
import csv
import sys

import numpy as np

__all__ = ["summarise_run", "main"]


def _f(row: dict, key: str) -> float:
    v = row.get(key, "")
    return float(v) if v not in ("", None) else float("nan")


def summarise_run(rows: list[dict], block: int) -> list[dict]:
    """One dict per block of ``block`` episodes: first/last episode, mean ARPT, SSN,
    collisions, early ends, and the validation rounds that fall in it."""
    out = []
    for i in range(0, len(rows), block):
        b = rows[i:i + block]
        val = [(int(r["episode"]), _f(r, "val_ARPT"), _f(r, "val_SSN")) for r in b
               if r.get("val_ARPT", "") != ""]
        out.append(dict(
            first=int(b[0]["episode"]), last=int(b[-1]["episode"]),
            ARPT=float(np.mean([_f(r, "ARPT") for r in b])),
            SSN=float(np.mean([_f(r, "SSN") for r in b])),
            collisions=float(np.mean([_f(r, "collisions") for r in b])),
            early_ends=int(sum(r.get("terminated") == "True" for r in b)), validation=val))
    return out


def main(argv: list[str] | None = None) -> int:
    """Prints a Markdown table: one line per run and block."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="LABEL=path/to/train.csv")
    p.add_argument("--block", type=int, default=20, help="episodes per block (default 20)")
    args = p.parse_args(argv)
    if args.block < 1:
        p.error(f"--block {args.block}: expected >= 1")
    print("| run | episodes | ARPT | SSN | collisions | early ends | validation (episode: ARPT, "
          "SSN) |")
    print("|---|---|---|---|---|---|---|")
    for spec in args.runs:
        label, sep, path = spec.rpartition("=")
        if not sep or not label:
            p.error(f"{spec!r}: expected LABEL=path/to/train.csv")
        try:
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError as exc:
            print(f"compare_runs: {path}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        if not rows:
            print(f"compare_runs: {path}: no episodes logged", file=sys.stderr)
            return 2
        try:
            blocks = summarise_run(rows, args.block)
        except (KeyError, ValueError) as exc:
            print(f"compare_runs: {path} is not a train.csv ({exc})", file=sys.stderr)
            return 2
        for b in blocks:
            val = "; ".join(f"{e}: {a:+.2f}, {s:.1f}" for e, a, s in b["validation"])
            print(f"| {label} | {b['first']}–{b['last']} | {b['ARPT']:+.2f} | {b['SSN']:.1f} | "
                  f"{b['collisions']:.1f} | {b['early_ends']} | {val} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
