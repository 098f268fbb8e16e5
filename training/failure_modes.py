"""How trained actors end their episodes: each trial record's actor replayed on the record's
own held-out evaluation episodes, with where a failed episode's AUVs left the area and how
often the heading sits at the action's bound.

Eq. 22 maps the heading action to π θ_norm, so the bound θ_norm = ±1 of a tanh actor is due
west (−x), and ``|θ_norm| ≥ 0.9`` is within 18° of west: 10 % of the AUV-steps of headings drawn
uniformly. Each replayed episode is checked against the record's ``episodes.csv`` (its steps,
nodes served and failure), so the table describes the episodes the experiment tables count.

    python -m training.failure_modes results/records/trials/450x1000/td3-extreme-n2-*

Prints a Markdown table, one row per record (records without an actor file are named and
skipped).
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys

import numpy as np

__all__ = ["replay_record", "exit_edges", "main"]

WEST_BAND = 0.9
"""``|θ_norm|`` at or above this is a heading within (1 − 0.9) × 180° = 18° of west."""
BOUND = 0.99
"""``|actor output|`` at or above this is at the action's bound (a saturated tanh)."""
_EDGES = ("west", "east", "south", "north")


def exit_edges(xy: np.ndarray, size_m: tuple[float, float],
               margin_m: float | None = None) -> list:
    """Where each AUV is, by the task's own rule for leaving the area: more than ``margin_m``
    past an edge in x or in y (``usvauv_mj.suite.step_kernel``'s termination).

    Args:
        xy: positions (k, 2) (m, world; x east, y north).
        size_m: the area [0, X] × [0, Y] (m).
        margin_m: how far past an edge counts as out (default the task's ``FAR_MARGIN_M``,
            50 m).

    Returns:
        Per position the edge (west, east, south, north) it is furthest past, among those
        it is more than ``margin_m`` past; None for a position that is not out.
    """
    if margin_m is None:
        from usvauv_mj.suite.step_kernel import FAR_MARGIN_M

        margin_m = FAR_MARGIN_M
    out = []
    for x, y in np.asarray(xy, dtype=float).reshape(-1, 2):
        beyond = np.array((-x, x - size_m[0], -y, y - size_m[1])) - margin_m
        out.append(_EDGES[int(np.argmax(beyond))] if beyond.max() > 0.0 else None)
    return out


def _record(path: str) -> tuple[dict, list[dict]]:
    """A record's ``trial.json`` and its actor's rows of ``episodes.csv`` (not the
    baselines')."""
    with open(os.path.join(path, "trial.json"), encoding="utf-8") as f:
        meta = json.load(f)
    with open(os.path.join(path, "episodes.csv"), newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r.get("policy") not in ("greedy", "random")]
    return meta, rows


def replay_record(path: str) -> dict:
    """One row: the record at ``path`` replayed (its actor on its evaluation episodes).

    Args:
        path: a trial record's folder (``results/records/trials/<budget>/<trial>/``).

    Returns:
        The record's name, N, seed, its actor's action frame, the episodes, how many of them
        replayed as recorded (steps, nodes served and failure), how many failed, the AUVs
        out at the end of a failed episode by edge, the shares of AUV-steps with the
        commanded heading within 18° of west and with the actor's heading output at its
        bound, and the AUV-steps.

    Raises:
        FileNotFoundError: the record has no actor (its size limit left it out).
        OSError: ``trial.json`` or ``episodes.csv`` cannot be read.
        ValueError: they are not a trial record's (a missing field, no episode of the actor).
    """
    from training.evaluate import _make_env, reward_weights
    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.policies.resolve import ActorPolicy
    from usvauv_mj.wrappers.common import close_dm_env

    meta, recorded = _record(path)
    actor_file = os.path.join(path, "actor.npz")
    if not os.path.isfile(actor_file):
        raise FileNotFoundError(f"{path}: no actor.npz in the record")
    if not recorded:
        raise ValueError(f"{path}: episodes.csv holds no episode of the trial's actor")
    try:
        ident, ev = meta["identity"], meta["evaluation"]
        reward = reward_weights(json.dumps(ident["reward"])) if ident.get("reward") else None
        options = tuple(sorted(dict(ident.get("planner_options") or {}).items()))
        n_auvs, sea, planner = int(ident["n_auvs"]), str(ident["sea"]), str(ident["planner"])
        steps_max, first_seed = int(ev["steps"]), int(ev["first_seed"])
        seeds = [int(r["seed"]) for r in recorded]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{path}: trial.json or episodes.csv is not a trial record's "
                         f"({type(exc).__name__}: {exc}); expected identity.n_auvs, sea, "
                         "planner, evaluation.steps, first_seed and a seed per episode") from None
    policy = ActorPolicy(load_actor(actor_file))
    env = _make_env(n_auvs, sea, planner, steps_max, reward, first_seed, options)
    try:
        c = _replay(env, policy, recorded, seeds)
    finally:
        close_dm_env(env)
    edges = c["edges"]
    return {"record": os.path.basename(os.path.normpath(path)), "N": n_auvs,
            "seed": ident.get("seed"), "frame": policy.actor.action_frame,
            "episodes": len(recorded), "replayed as recorded": c["matched"],
            "failed": c["failed"],
            "AUVs out, by edge": ", ".join(f"{e} {edges[e]}" for e in _EDGES if e in edges)
            or "–",
            "commanded heading within 18° of west": round(c["west"] / max(1, c["steps"]), 3),
            "heading output at its bound": round(c["bound"] / max(1, c["steps"]), 3),
            "AUV-steps": c["steps"]}


class _Counting:
    """``policy`` as the evaluation plays it, counting the AUV-steps whose commanded heading
    is near west and whose own-frame heading output is at its bound."""

    def __init__(self, policy) -> None:
        self.policy, self.west, self.bound, self.steps = policy, 0, 0, 0

    def __call__(self, ts) -> np.ndarray:
        own = np.clip(self.policy.actor_action(ts.observation), -1.0, 1.0)
        act = np.clip(self.policy(ts), -1.0, 1.0)
        self.west += int(np.sum(np.abs(act[:, 1]) >= WEST_BAND))
        self.bound += int(np.sum(np.abs(own[:, 1]) >= BOUND))
        self.steps += act.shape[0]
        return act


def _replay(env, policy, recorded: list[dict], seeds: list[int]) -> dict:
    """:func:`replay_record`'s episodes on ``env``, each played by the evaluation's own loop
    (``training.episodes.play_episode``): its counts."""
    from training.episodes import play_episode
    from usvauv_mj.domain import DOMAIN

    counting, matched, failed = _Counting(policy), 0, 0
    edges: dict[str, int] = {}
    for row, seed in zip(recorded, seeds, strict=True):
        m = play_episode(env, counting, seed, no_failure="")
        failure = m["failure"]
        try:
            matched += int(int(m["steps"]) == int(row["steps"]) and int(m["SSN"]) == int(
                float(row["SSN"])) and failure == (row.get("failure") or ""))
        except (KeyError, TypeError, ValueError):
            pass  # a row without its steps or nodes is not replayed as recorded
        if failure:
            failed += 1
            for e in exit_edges(env.physics.auv_positions()[:, :2], (DOMAIN.x_m, DOMAIN.y_m)):
                if e is not None:
                    edges[e] = edges.get(e, 0) + 1
    return dict(west=counting.west, bound=counting.bound, steps=counting.steps,
                matched=matched, failed=failed, edges=edges)


def main(argv: list[str] | None = None) -> int:
    """The command line: prints the table of the records named (exit 0), or says which
    argument is not a readable trial record and what was expected (exit 2)."""
    p = argparse.ArgumentParser(prog="python -m training.failure_modes",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("records", nargs="+", help="trial record folders (glob patterns ok)")
    args = p.parse_args(argv)
    paths = sorted({q for pat in args.records for q in (glob.glob(pat) or [pat])})
    rows, skipped = [], []
    for path in paths:
        if not os.path.isfile(os.path.join(path, "trial.json")):
            print(f"failure_modes: {path} is not a trial record (no trial.json); expected a "
                  "folder of results/records/trials/<budget>/", file=sys.stderr)
            return 2
        try:
            rows.append(replay_record(path))
        except FileNotFoundError as exc:
            if not os.path.isfile(os.path.join(path, "actor.npz")):
                skipped.append(str(exc))
                continue
            print(f"failure_modes: {exc}", file=sys.stderr)
            return 2
        except (OSError, ValueError) as exc:
            print(f"failure_modes: {exc}", file=sys.stderr)
            return 2
        print(f"failure_modes: {len(rows)} of {len(paths)} replayed", file=sys.stderr)
    if not rows:
        print("failure_modes: no record with an actor: " + "; ".join(skipped), file=sys.stderr)
        return 2
    from usvauv_mj.apps.experiments.records import markdown_table

    print(markdown_table(rows))
    for s in skipped:
        print(f"\nskipped: {s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
