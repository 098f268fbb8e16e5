"""The bilinear interpolant of every node grid of the sea fields (FDM state, snapshots)."""

from __future__ import annotations

__all__ = ["bilinear", "bilinear_gradient"]


def bilinear(a, i, j, fx, fy):
    """``a`` (ny, nx) bilinearly at cell (i, j) (x index, y index) with fractions (fx, fy).

    All index and weight arguments broadcast; ``a[j, i]`` is the node at x index i, y index j.
    """
    return (
        a[j, i] * (1 - fx) * (1 - fy)
        + a[j, i + 1] * fx * (1 - fy)
        + a[j + 1, i] * (1 - fx) * fy
        + a[j + 1, i + 1] * fx * fy
    )


def bilinear_gradient(a, i, j, fx, fy):
    """(d/dfx, d/dfy) of :func:`bilinear` (per unit of the cell fraction)."""
    a00, a10, a01, a11 = a[j, i], a[j, i + 1], a[j + 1, i], a[j + 1, i + 1]
    return (a10 - a00) * (1 - fy) + (a11 - a01) * fy, (a01 - a00) * (1 - fx) + (a11 - a10) * fx
