"""The shipped actors: where every actor file the package ships lies, and the manifest
(``usvauv_mj/assets/policies.json``) of the AUV actors that ``--policy auto`` picks from by
team size.

Every shipped actor path is named here and nowhere else: the AUV actors of the manifest, the
reference TD3 actor of the paper's configuration (:data:`SHIPPED_TD3_N2_EXTREME_FIM`, not in
the manifest) and the USV actors of the learned USV planners (:data:`SHIPPED_USV_ACTORS`).

The manifest lists each actor's file, the team sizes N it serves and its label. An actor of
independent learners (one network per AUV) serves only the N it was trained for; a shared
actor (its meta ``shared`` true: one network for every AUV, on an N-independent observation)
serves every N the manifest lists for it. The AUV policy does not depend on the USV planner,
so the choice depends on N alone.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

__all__ = ["ASSETS", "MANIFEST", "SHIPPED_TD3_N2_EXTREME_FIM", "SHIPPED_USV_ACTORS",
           "ShippedPolicy", "shipped_policies", "policy_for", "served"]

ASSETS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")
"""The package's folder of shipped actors (``usvauv_mj/assets``)."""
MANIFEST = os.path.join(ASSETS, "policies.json")
"""The manifest of the shipped AUV actors."""
SHIPPED_TD3_N2_EXTREME_FIM = os.path.join(ASSETS, "td3_n2_extreme_fim.npz")
"""The TD3 actor of the paper's configuration (independent learners, N = 2, ``extreme`` sea,
FIM planner): shipped for reference and ``--policy PATH``, not listed in the manifest."""
SHIPPED_USV_ACTORS = {"td3_rs": os.path.join(ASSETS, "usv_td3_rs.npz"),
                      "td3_rd": os.path.join(ASSETS, "usv_td3_rd.npz")}
"""The shipped USV actors of the learned USV planners, by ``usv_planner`` name."""


@dataclass(frozen=True)
class ShippedPolicy:
    """One manifest entry (validated against the actor file it names)."""

    path: str
    """The actor file (``.npz``, loadable by ``usvauv_mj.policies.actors.load_actor``)."""
    n_auvs: tuple[int, ...]
    """The team sizes it serves."""
    label: str
    """Its name in tables and on the terminal."""
    algorithm: str
    """The algorithm that trained it (the actor's meta)."""


def shipped_policies(manifest: str = MANIFEST) -> tuple[ShippedPolicy, ...]:
    """The manifest's entries, each checked against its actor file.

    Args:
        manifest: the manifest file (default: the package's).

    Returns:
        The entries in the manifest's order; none if there is no manifest.

    Raises:
        ValueError: a malformed manifest or entry (the message names the manifest, the entry
            and what was expected), an actor that is not readable, an independent-learner
            actor listed for another N than its own, or an N served by two entries.
    """
    from usvauv_mj.domain import MAX_AUVS
    from usvauv_mj.policies.actors import load_actor

    if not os.path.isfile(manifest):
        return ()
    where = os.path.dirname(manifest)
    try:
        with open(manifest) as f:
            data = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{manifest}: not a readable JSON manifest ({exc})") from None
    entries = data.get("policies") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise ValueError(f"{manifest}: expected an object with a list \"policies\"")
    out, seen = [], {}
    for i, e in enumerate(entries):
        what = f"{manifest}: policies[{i}]"
        if not isinstance(e, dict) or set(e) - {"file", "n_auvs", "label", "_comment"}:
            raise ValueError(f"{what} = {e!r}; expected an object with file, n_auvs, label")
        file, ns, label = e.get("file"), e.get("n_auvs"), e.get("label")
        if not isinstance(file, str) or not file or os.path.basename(file) != file:
            raise ValueError(f"{what}.file = {file!r}; expected a file name in {where}")
        if not isinstance(ns, list) or not ns or not all(
                isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_AUVS
                for n in ns) or len(set(ns)) != len(ns):
            raise ValueError(f"{what}.n_auvs = {ns!r}; expected a non-empty list of distinct "
                             f"team sizes in 1..{MAX_AUVS}")
        if not isinstance(label, str) or not label.strip():
            raise ValueError(f"{what}.label = {label!r}; expected a non-empty name")
        path = os.path.join(where, file)
        try:
            actor = load_actor(path)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{what}: the actor {path} cannot be read ({exc})") from None
        if not actor.shared and ns != [actor.n_agents]:
            raise ValueError(f"{what}.n_auvs = {ns!r}: {file} holds independent learners for "
                             f"N = {actor.n_agents} only (a shared actor can serve several N)")
        for n in ns:
            if n in seen:
                raise ValueError(f"{what}: N = {n} is already served by {seen[n]}")
            seen[n] = file
        out.append(ShippedPolicy(path=path, n_auvs=tuple(ns), label=label,
                                 algorithm=str(actor.meta.get("algorithm", "td3"))))
    return tuple(out)


def policy_for(n_auvs: int, manifest: str = MANIFEST) -> ShippedPolicy | None:
    """The shipped actor for a team of ``n_auvs`` AUVs, or None if the manifest has none.

    Raises:
        ValueError: a malformed manifest (:func:`shipped_policies`).
    """
    for p in shipped_policies(manifest):
        if n_auvs in p.n_auvs:
            return p
    return None


def served(manifest: str = MANIFEST) -> list[int]:
    """The team sizes that some shipped actor serves, ascending."""
    return sorted({n for p in shipped_policies(manifest) for n in p.n_auvs})
