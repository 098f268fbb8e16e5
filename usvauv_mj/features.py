"""Named vector layouts: what each index of an observation or state vector is.

A :class:`Layout` is a sequence of :class:`Feature` (name, unit, meaning) with the look-ups a
program needs (by name, by prefix, as rows or JSON). It sits at the bottom of the package so
that every layer that defines a vector (the task's observations and global state, the learned
USV's observation in :mod:`usvauv_mj.planning.usv_agent`, the interfaces' joint vectors) can
describe it with the same type.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Feature", "Layout"]


@dataclass(frozen=True)
class Feature:
    """One entry of an observation vector.

    Attributes:
        name: a short identifier (``own_x``, ``mate1_dx`` ...).
        unit: how it is scaled (``m / ||b||``: metres over the area's diagonal
            ``||b||`` = 282.8 m; ``m/s / V_max``: over 0.8 m/s; ``-``: dimensionless).
        meaning: what it is, in words.
    """

    name: str
    unit: str
    meaning: str



class Layout(Sequence):
    """An observation (or state) vector's entries in order: what index ``i`` of the vector is.

    A sequence of :class:`Feature` (``layout[i].name``, ``.unit``, ``.meaning``), with the
    look-ups a program needs::

        layout = env.observation_layout
        obs[layout.index("vx")]            # one entry by name
        obs[layout.slice("mate1_")]        # a block: every entry whose name starts so
        for name, unit, where in layout.rows(): ...

    Attributes:
        kind: what the vector is (``state``, ``team``, ``usv``, ``global_state``, or an
            interface's joint vector such as ``joint_state``).
        features: the entries, in order.
    """

    def __init__(self, kind: str, features) -> None:
        self.kind = str(kind)
        self.features: tuple[Feature, ...] = tuple(features)
        self._index = {f.name: i for i, f in enumerate(self.features)}
        if len(self._index) != len(self.features):
            raise ValueError(f"layout {kind!r} repeats a name")

    def __len__(self) -> int:
        return len(self.features)

    def __getitem__(self, i):
        return self.features[i]

    def __iter__(self):
        return iter(self.features)

    def __eq__(self, other) -> bool:
        if isinstance(other, Layout):
            return self.kind == other.kind and self.features == other.features
        return NotImplemented

    def __hash__(self) -> int:
        return hash((self.kind, self.features))

    def __repr__(self) -> str:
        return f"Layout({self.kind!r}, width {len(self)})"

    @property
    def width(self) -> int:
        """Number of entries (the vector's length)."""
        return len(self.features)

    @property
    def names(self) -> tuple[str, ...]:
        """The entries' names, in order."""
        return tuple(f.name for f in self.features)

    def index(self, name: str) -> int:
        """The index of the entry called ``name``.

        Raises:
            ValueError: no entry has that name.
        """
        if name not in self._index:
            raise ValueError(f"no entry {name!r} in the {self.kind} layout; its entries: "
                             f"{', '.join(self.names[:8])}{' ...' if len(self) > 8 else ''}")
        return self._index[name]

    def slice(self, name: str) -> slice:
        """Where ``name`` is: the entry of that name (a slice of width 1), or else the block
        of every entry whose name starts with ``name`` (e.g. ``"mate1_"``, ``"auv0."``).

        Raises:
            ValueError: no entry matches, or the matching entries are not contiguous.
        """
        if name in self._index:
            i = self._index[name]
            return slice(i, i + 1)
        hits = [i for i, f in enumerate(self.features) if f.name.startswith(name)]
        if not hits:
            raise ValueError(f"no entry named {name!r} or starting with it in the {self.kind} "
                             "layout")
        if hits != list(range(hits[0], hits[-1] + 1)):
            raise ValueError(f"the entries starting with {name!r} are not contiguous in the "
                             f"{self.kind} layout")
        return slice(hits[0], hits[-1] + 1)

    def rows(self) -> list[tuple[str, str, slice]]:
        """``(name, unit, slice)`` of every entry, in order."""
        return [(f.name, f.unit, slice(i, i + 1)) for i, f in enumerate(self.features)]

    def as_dicts(self) -> list[dict]:
        """Every entry as ``{"index", "name", "unit", "meaning"}`` (JSON-ready)."""
        return [dict(index=i, name=f.name, unit=f.unit, meaning=f.meaning)
                for i, f in enumerate(self.features)]

    def prefixed(self, prefix: str, kind: str | None = None) -> Layout:
        """The same entries with ``prefix`` before each name (a block of a joint vector)."""
        return Layout(kind or self.kind,
                      (Feature(prefix + f.name, f.unit, f.meaning) for f in self.features))

    @staticmethod
    def joint(kind: str, parts) -> Layout:
        """The layout of the concatenation of ``parts`` (layouts), in order."""
        return Layout(kind, (f for part in parts for f in part))
