"""The validators every config and public function uses: each raises a ``ValueError`` that
names the value, what it was and what was expected."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check", "check_finite_positive", "check_vec3", "check_points"]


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
