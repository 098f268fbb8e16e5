"""Paired comparisons on the same seeds: the one statistics helper of every table.

Two policies (or two USV planners, or two nit values) played on the same held-out seeds give
one difference per seed, ``d_i = a_i − b_i``. :func:`paired_difference` reports their number,
mean and sample standard deviation, the two-sided 95 % confidence interval of the mean from
Student's t with n − 1 degrees of freedom (``mean ± t_{0.975, n−1} · std / √n``), the paired
t-test's and the Wilcoxon signed-rank test's two-sided p-values (scipy), and on how many seeds
``a`` is better in the metric's direction. ``usvauv-mj experiment`` (every table) and
``python -m training.paired`` use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PairedDifference", "paired_difference", "mean_std", "mean_ci", "format_diff",
           "format_ci"]


@dataclass(frozen=True)
class PairedDifference:
    """A − B over the seeds both have (see :func:`paired_difference`)."""

    n: int
    """Seeds compared."""
    mean: float
    """Mean of the differences A − B (NaN without any seed)."""
    std: float
    """Their sample standard deviation (ddof 1; NaN below 2 seeds)."""
    ci_low: float
    """Lower end of the 95 % confidence interval of the mean (t; NaN below 2 seeds)."""
    ci_high: float
    """Upper end of it."""
    p_t: float
    """Paired t-test, two-sided (NaN below 2 seeds or where the differences do not vary:
    then the interval is the mean itself)."""
    p_wilcoxon: float
    """Wilcoxon signed-rank test, two-sided (NaN below 2 seeds or where every difference is
    zero)."""
    better: int
    """Seeds on which A is better: higher (or lower, for a lower-is-better metric)."""

    @property
    def excludes_zero(self) -> bool:
        """True if the confidence interval lies entirely on one side of zero."""
        return bool(self.ci_low > 0.0 or self.ci_high < 0.0)


def paired_difference(a, b, higher_is_better: bool = True,
                      confidence: float = 0.95) -> PairedDifference:
    """The paired difference ``a − b`` of two equally long sequences (one value per seed).

    Args:
        a: the values of A, one per seed.
        b: the values of B on the same seeds, in the same order.
        higher_is_better: the metric's direction (for :attr:`PairedDifference.better`).
        confidence: of the interval, in (0, 1).

    Returns:
        The :class:`PairedDifference`.

    Raises:
        ValueError: sequences of different lengths, non-finite values or a confidence
            outside (0, 1).
    """
    va, vb = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if va.shape != vb.shape:
        raise ValueError(f"paired values: {va.size} of A against {vb.size} of B; expected one "
                         "value of each per seed")
    if not (np.all(np.isfinite(va)) and np.all(np.isfinite(vb))):
        raise ValueError("paired values: expected finite numbers (a seed without a value "
                         "must be left out of both)")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}; expected a number in (0, 1)")
    d = va - vb
    n = int(d.size)
    better = int(np.sum(d > 0) if higher_is_better else np.sum(d < 0))
    nan = math.nan
    if n == 0:
        return PairedDifference(0, nan, nan, nan, nan, nan, nan, 0)
    mean = float(d.mean())
    if n == 1:
        return PairedDifference(1, mean, nan, nan, nan, nan, nan, better)
    from scipy import stats

    std = float(d.std(ddof=1))
    # differences equal to round-off: no test, and the interval is the mean itself
    if std <= 1e-12 * max(1.0, float(np.abs(d).max())):
        p_w = nan if np.all(d == 0.0) else float(stats.wilcoxon(d).pvalue)
        return PairedDifference(n, mean, 0.0, mean, mean, nan, p_w, better)
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / math.sqrt(n)
    p_t = float(stats.ttest_rel(va, vb).pvalue)
    p_w = nan if np.all(d == 0.0) else float(stats.wilcoxon(d).pvalue)
    return PairedDifference(n, mean, std, mean - half, mean + half, p_t, p_w, better)


def mean_std(values) -> tuple[float, float, int]:
    """Mean, sample std (ddof 1; NaN for one value) and n, of the finite values: the mean ±
    spread of a table's cell."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if n > 1 else math.nan, n


def mean_ci(values, confidence: float = 0.95) -> tuple[float, float, float, int]:
    """The mean of ``values`` (the finite ones) with its t confidence interval: (mean, low,
    high, n); the interval is NaN below 2 values.

    Raises:
        ValueError: a confidence outside (0, 1).
    """
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    p = paired_difference(v, np.zeros_like(v), confidence=confidence)
    return p.mean, p.ci_low, p.ci_high, p.n


def format_diff(x: float) -> str:
    """A difference for a table: 3 decimals, or 3 significant digits below 0.01 (positioning
    errors differ by a tenth of a millimetre: not 0.000); ``–`` for NaN."""
    if math.isnan(x):
        return "–"
    return f"{x:.3f}" if x == 0.0 or abs(x) >= 0.01 else f"{x:.3g}"


def format_ci(p: PairedDifference) -> str:
    """``[low, high]`` of the interval (``–`` below 2 seeds)."""
    if math.isnan(p.ci_low):
        return "–"
    return f"[{format_diff(p.ci_low)}, {format_diff(p.ci_high)}]"
