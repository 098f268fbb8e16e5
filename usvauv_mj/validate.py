"""The validators every config and public function uses: each raises a ``ValueError`` that
names the value, what it was and what was expected.

A config dataclass declares each field's range once, with the field, and checks them all in
``__post_init__`` with one call::

    @dataclasses.dataclass(frozen=True)
    class Config:
        spacing_m: float = positive(0.01)                   # > 0
        shipping_activity: float = in_range(0.0, 1.0, 0.5)  # in [0, 1]
        mode: str = choice("fast", ("fast", "exact"))
        n_steps: int = integer_in(1, 1000, 10)
        gain: float = dataclasses.field(default=1.0, metadata=bounds(ge=0.0, lt=10.0))
        lo_m: float = 0.0
        hi_m: float = 1.0

        def __post_init__(self) -> None:
            validate_fields(self)  # the types, then every declared range
            if not self.lo_m < self.hi_m:  # only checks across fields are written out
                raise ValueError(f"lo_m = {self.lo_m} must be < hi_m = {self.hi_m}")

:func:`validate_fields` first checks every field's type against its annotation
(:func:`check_field_types`), then each :class:`Bounds` in the fields' metadata, in field order.
A refusal names the field, the value and what is allowed; its wording is the ``Bounds``'s
``message`` (:data:`DEFAULT_MESSAGE`: ``n_steps = 0; expected an integer in 1..1000``, or one
of :data:`MUST_BE`, :data:`MUST_BE_FINITE`, :data:`INVALID`, :data:`GOT`, :data:`UNKNOWN`).
Like ``pydantic.Field(gt=...)`` or an attrs validator, the constraint lives beside the field;
unlike them it is plain :mod:`dataclasses` metadata, so the classes stay frozen stdlib
dataclasses and a test can list every constraint (:func:`field_bounds`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Callable

import numpy as np

__all__ = [
    "BOUNDS_KEY",
    "Bounds",
    "DEFAULT_MESSAGE",
    "GOT",
    "INVALID",
    "MUST_BE",
    "MUST_BE_FINITE",
    "UNKNOWN",
    "FieldTypeError",
    "bounds",
    "check",
    "check_field_types",
    "check_finite_positive",
    "check_points",
    "check_vec3",
    "choice",
    "constrained",
    "field_bounds",
    "finite_in",
    "in_range",
    "integer_in",
    "positive",
    "validate_fields",
]


class FieldTypeError(TypeError, ValueError):
    """A configuration value of the wrong type. Both a ``TypeError`` and a ``ValueError``, so
    callers that catch either (older code expects ``ValueError`` for any bad value) see it."""


def check(cond: bool, name: str, value, allowed: str) -> None:
    """Raises ``ValueError("<name> = <value> is invalid: must be <allowed>")`` unless ``cond``."""
    if not cond:
        raise ValueError(f"{name} = {value!r} is invalid: must be {allowed}")


def check_finite_positive(name: str, value: float, allow_zero: bool = False) -> None:
    """Raises ``ValueError`` unless ``value`` is finite and > 0 (>= 0 with ``allow_zero``)."""
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} = {value!r} must be finite and {bound}")


def check_vec3(name: str, value: np.ndarray) -> np.ndarray:
    """``value`` as a finite float array of shape (3,).

    Raises:
        ValueError: another shape, or NaN/inf.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} = {arr.tolist()} contains NaN or inf")
    return arr


def check_points(name: str, value: np.ndarray) -> np.ndarray:
    """``value`` as a finite float array of shape (N, 3), N >= 1.

    Raises:
        ValueError: another shape, or NaN/inf.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ValueError(f"{name} must have shape (N, 3) with N >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


# -- config fields: types from the annotations, ranges from the metadata --------------------
def check_field_types(obj) -> None:
    """Checks every field of a config dataclass against its annotation, so that a wrong type
    is a ``TypeError`` naming the field before any range check or arithmetic sees it.

    ``float`` fields take a real number (not a bool), NaN never and infinity only where the
    default is infinite; ``int`` fields an integer (not a bool); ``bool`` fields a bool;
    ``str`` fields a string; ``tuple[float, ...]``-like fields a tuple or list of such
    numbers; ``X | None`` also None. Other annotations are left to the class's own checks.

    Raises:
        TypeError: a value of the wrong type.
        ValueError: NaN (or an unexpected infinity) in a float field.
    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        _check_value(f.name, v, hints.get(f.name), f.default)


def _describe(hint) -> str:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in typing.get_args(hint))
    if hint is type(None):
        return "None"
    if origin is tuple:
        return "a tuple of numbers"
    return {bool: "True or False", int: "an integer", float: "a finite number",
            str: "a string"}.get(hint, f"a {getattr(hint, '__name__', hint)}")


def _check_value(name: str, v, hint, default) -> None:
    if hint is None:
        return
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if v is None and type(None) in args:
            return
        errors = []
        for member in (a for a in args if a is not type(None)):
            try:
                _check_value(name, v, member, default)
                return  # one member of the union accepts it
            except (TypeError, ValueError) as exc:
                errors.append(exc)
        if errors:
            raise FieldTypeError(f"{name} = {v!r}; expected {_describe(hint)}") from None
        return
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(v, hint):
            raise FieldTypeError(f"{name} = {v!r}; expected a {hint.__name__}")
    elif hint is bool:
        if not isinstance(v, bool | np.bool_):
            raise FieldTypeError(f"{name} = {v!r}; expected True or False")
    elif hint is int:
        if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Integral):
            raise FieldTypeError(f"{name} = {v!r}; expected an integer")
    elif hint is float:
        if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
            raise FieldTypeError(f"{name} = {v!r}; expected a number")
        infinite_ok = isinstance(default, numbers.Real) and math.isinf(default)
        if math.isnan(v) or (math.isinf(v) and not infinite_ok):
            raise ValueError(f"{name} = {v!r}; expected a finite number")
    elif hint is str:
        if not isinstance(v, str):
            raise FieldTypeError(f"{name} = {v!r}; expected a string")
    elif origin is tuple:
        args = typing.get_args(hint)
        if isinstance(v, np.ndarray):
            v = v.tolist() if v.ndim else v
        if not isinstance(v, tuple | list):
            raise FieldTypeError(f"{name} = {v!r}; expected a tuple")
        if len(args) == 2 and args[1] is Ellipsis:
            elem = [args[0]] * len(v)
        else:
            if len(v) != len(args):
                raise ValueError(f"{name} = {v!r}; expected {len(args)} values")
            elem = list(args)
        for i, (x, h) in enumerate(zip(v, elem, strict=True)):
            _check_value(f"{name}[{i}]", x, h, None)


BOUNDS_KEY = "bounds"
"""The key of a field's metadata that holds its :class:`Bounds` (a tuple, checked in order)."""

DEFAULT_MESSAGE = "{name} = {value!r}; expected {expected}"
"""How a :class:`Bounds` words a refusal unless it is given its own ``message``."""
MUST_BE = "{name} = {value!r} must be {expected}"
"""A refusal worded ``x = -1.0 must be in [0, 1]``."""
MUST_BE_FINITE = "{name} = {number!r} must be finite and {expected}"
"""A refusal worded as :func:`check_finite_positive` words it: ``x = 0.0 must be finite and
> 0``."""
INVALID = "{name} = {value!r} is invalid: must be {expected}"
"""A refusal worded as :func:`check` words it: ``x = 0.0 is invalid: must be > 0``."""
GOT = "{name} must be {expected}, got {value}"
"""A refusal worded ``x must be > 0, got 0.0``."""
UNKNOWN = "unknown {name} {value!r}; known: {expected}"
"""A refusal of a name worded ``unknown criterion 'x'; known: aopt, dopt``."""


@dataclasses.dataclass(frozen=True)
class Bounds:
    """One declared constraint of a config field: a numeric range, a set of choices, or both.

    A value passes when it is one of ``choices`` and an instance of ``kinds`` (where given) and
    satisfies every bound given
    (``gt`` < value, ``ge`` <= value, value < ``lt``, value <= ``le``); NaN satisfies none.
    ``None`` always passes (a field typed ``X | None`` may be unset). With ``each`` the
    constraint applies to every element of a sequence field, each named ``name[k]``.

    The refusal is a ``ValueError(message.format(name=..., value=..., number=...,
    expected=...))``: ``value`` is the value as given, ``number`` the same as a float where it
    is a real number (``0`` shows as ``0.0``), ``expected`` is ``expected`` or, without it, the
    range in words (``"> 0"``, ``"in [0, 1]"``, ``"one of a, b"``).
    """

    gt: float | None = None
    """Exclusive lower bound."""
    ge: float | None = None
    """Inclusive lower bound."""
    lt: float | None = None
    """Exclusive upper bound."""
    le: float | None = None
    """Inclusive upper bound."""
    choices: tuple | None = None
    """The allowed values (compared with ``in``)."""
    each: bool = False
    """Apply to each element of a sequence, not to the sequence."""
    kinds: tuple[type, ...] | None = None
    """Only instances of these pass: ``(int,)`` refuses a NumPy integer that the type check
    (any ``numbers.Integral``) lets through."""
    expected: str | None = None
    """What the message says is allowed (default: the range in words)."""
    message: str = DEFAULT_MESSAGE
    """The refusal's format string, with ``{name}``, ``{value}``, ``{number}``, ``{expected}``."""

    def __post_init__(self) -> None:
        if self.gt is not None and self.ge is not None:
            raise ValueError(f"Bounds(gt={self.gt!r}, ge={self.ge!r}): give one lower bound")
        if self.lt is not None and self.le is not None:
            raise ValueError(f"Bounds(lt={self.lt!r}, le={self.le!r}): give one upper bound")
        if self.choices is not None:
            object.__setattr__(self, "choices", tuple(self.choices))

    @property
    def lower(self) -> float | None:
        """The lower bound (exclusive when ``gt`` gave it), or None."""
        return self.gt if self.gt is not None else self.ge

    @property
    def upper(self) -> float | None:
        """The upper bound (exclusive when ``lt`` gave it), or None."""
        return self.lt if self.lt is not None else self.le

    def admits(self, value) -> bool:
        """Whether one value (one element with ``each``) passes."""
        if value is None:
            return True
        if self.choices is not None and value not in self.choices:
            return False
        if self.kinds is not None and not isinstance(value, self.kinds):
            return False
        try:
            return ((self.gt is None or value > self.gt) and (self.ge is None or value >= self.ge)
                    and (self.lt is None or value < self.lt)
                    and (self.le is None or value <= self.le))
        except TypeError:  # not comparable with a number
            return False

    def describe(self) -> str:
        """What is allowed, in words: ``expected`` or the range."""
        if self.expected is not None:
            return self.expected
        parts = []
        if self.kinds is not None:
            parts.append(" or ".join(f"a {k.__name__}" for k in self.kinds))
        if self.choices is not None:
            parts.append("one of " + ", ".join(map(str, self.choices)))
        lo, hi = self.lower, self.upper
        if lo is not None and hi is not None:
            parts.append(f"in {'(' if self.gt is not None else '['}{lo:g}, "
                         f"{hi:g}{')' if self.lt is not None else ']'}")
        elif lo is not None:
            parts.append(f"{'>' if self.gt is not None else '>='} {lo:g}")
        elif hi is not None:
            parts.append(f"{'<' if self.lt is not None else '<='} {hi:g}")
        return " and ".join(parts) or "any value"

    def check(self, name: str, value) -> None:
        """Raises ``ValueError`` (the ``message``) unless ``value`` passes.

        Raises:
            ValueError: the value, or with ``each`` one element, is outside the bounds.
        """
        if self.each and value is not None:
            for k, v in enumerate(value):
                self._check_one(f"{name}[{k}]", v)
        else:
            self._check_one(name, value)

    def _check_one(self, name: str, value) -> None:
        if not self.admits(value):
            number = (float(value) if isinstance(value, numbers.Real)
                      and not isinstance(value, bool | np.bool_) else value)
            raise ValueError(self.message.format(name=name, value=value, number=number,
                                                 expected=self.describe()))


def bounds(**kw) -> dict[str, tuple[Bounds, ...]]:
    """Field metadata with one :class:`Bounds`:
    ``dataclasses.field(default=1.0, metadata=bounds(gt=0.0))``."""
    return {BOUNDS_KEY: (Bounds(**kw),)}


def constrained(default=dataclasses.MISSING, *checks: Bounds,
                default_factory: Callable | type[dataclasses.MISSING] = dataclasses.MISSING,
                **kw) -> dataclasses.Field:
    """A dataclass field with its constraints: the ``checks`` given, then one
    ``Bounds(**kw)`` if any keyword is given (``constrained(2, ge=1, le=9)``)."""
    all_checks = checks + ((Bounds(**kw),) if kw else ())
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={BOUNDS_KEY: all_checks})


def positive(default=dataclasses.MISSING, *, allow_zero: bool = False,
             **kw) -> dataclasses.Field:
    """A field that must be > 0 (>= 0 with ``allow_zero``); ``kw`` as :class:`Bounds`;
    no ``default``: a required field."""
    return constrained(default, **({"ge": 0} if allow_zero else {"gt": 0}), **kw)


def in_range(lo: float, hi: float, default=dataclasses.MISSING, *, lo_open: bool = False,
             hi_open: bool = False, **kw) -> dataclasses.Field:
    """A field that must lie in ``[lo, hi]`` (either end open on request)."""
    lower = {"gt": lo} if lo_open else {"ge": lo}
    upper = {"lt": hi} if hi_open else {"le": hi}
    return constrained(default, **lower, **upper, **kw)


def finite_in(lo: float, hi: float, default=dataclasses.MISSING, *, lo_open: bool = False,
              hi_open: bool = False, unit: str = "", **kw) -> dataclasses.Field:
    """A number field in ``[lo, hi]`` (ends open on request), refused in the words of
    ``safeio.finite_number``: ``dt_s = 0.0; expected a finite number in (0, 0.1] s``."""
    rng = (f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
           + (f" {unit}" if unit else ""))
    return in_range(lo, hi, default, lo_open=lo_open, hi_open=hi_open,
                    **{"expected": f"a finite number in {rng}", **kw})


def integer_in(lo: int, hi: int, default=dataclasses.MISSING, **kw) -> dataclasses.Field:
    """An integer field in ``lo..hi``, refused as ``n = 0; expected an integer in 1..4``."""
    return constrained(default, ge=lo, le=hi, **{"expected": f"an integer in {lo}..{hi}", **kw})


def choice(default, options, **kw) -> dataclasses.Field:
    """A field that must be one of ``options``."""
    return constrained(default, choices=tuple(options), **kw)


def field_bounds(f: dataclasses.Field) -> tuple[Bounds, ...]:
    """The constraints declared on one dataclass field (empty when none)."""
    return tuple(f.metadata.get(BOUNDS_KEY, ()))


def validate_fields(obj) -> None:
    """Checks a config dataclass: every field's type (:func:`check_field_types`), then every
    declared :class:`Bounds`, field by field in declaration order.

    Raises:
        TypeError: a value of the wrong type (a :class:`FieldTypeError`).
        ValueError: a value outside its declared range; the message names the field, the
            value and what is allowed.
    """
    check_field_types(obj)
    for f in dataclasses.fields(obj):
        for b in field_bounds(f):
            b.check(f.name, getattr(obj, f.name))
