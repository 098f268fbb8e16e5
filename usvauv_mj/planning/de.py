"""The FIM planner's differential evolution as one compiled (numba) kernel, and its oracle.

:func:`solve` runs the algorithm that :class:`~usvauv_mj.planning.planner.FimPlanner` ran with
``scipy.optimize.differential_evolution`` (scipy 1.17, ``_differentialevolution.py``) with the
planner's options: strategy ``best1bin``, mutation ``(0.5, 1)`` dithered once per generation,
recombination 0.7, ``updating='deferred'``, ``tol = atol = 0``, ``maxiter = nit``,
``popsize * 2`` members, ``init`` one of ``latinhypercube`` (default), ``random``, ``sobol``,
``halton``, and optionally ``polish`` (L-BFGS-B, as scipy does). The FIM objective
(:func:`~usvauv_mj.planning.fim._fim_entries` and
:func:`~usvauv_mj.planning.fim.cost_from_fim`, every criterion of ``fim.CRITERIA``) is
evaluated inside the kernel, so one solve is one call. :func:`solve_reference` is the same
algorithm as plain Python loops over NumPy arrays with the NumPy objective: the kernel's test
oracle.

The algorithm, on the population ``P`` (S x D, D = 2, S from :func:`population_size`, in the unit
square and scaled to the box ``[lo, hi]`` as scipy does: ``x = (lo + hi) / 2 + (p - 0.5)
|hi - lo|``):

1. Initial population (see the draws below), its energies ``E``; the lowest energy is
   swapped into row 0 (``np.argmin``: the first minimum, a NaN counts as the minimum).
2. Each generation ``g = 1..nit``: the mutation scale ``F = 0.5 + 0.5 u``; for every member
   ``i`` two distinct members ``r0 != r1``, both ``!= i``, give ``b = P[0] + F (P[r0] -
   P[r1])``; the trial takes ``b[j]`` where ``u_j < 0.7`` or ``j`` is the forced index, else
   ``P[i, j]``; a trial entry outside ``[0, 1]`` is re-sampled uniformly in ``[0, 1)``
   (scipy's ``_ensure_constraint``). All ``S`` trials are evaluated, then (deferred
   updating) every trial with ``E_trial <= E[i]`` replaces member ``i``, and the lowest
   energy is swapped into row 0.
3. With ``tol = atol = 0`` scipy stops early only when the energies' standard deviation is 0;
   here: when every energy is the same finite number. Otherwise all ``nit`` generations run.
4. The result is row 0: ``x`` and ``fun``; with ``polish`` scipy's L-BFGS-B from ``x`` in the
   box, accepted if it lowers ``fun``, succeeded and stays in the box.

Random draws: everything random comes from ``np.random.default_rng(seed)``. For ``sobol`` and
``halton`` the initial population is first drawn by ``scipy.stats.qmc`` (``Sobol`` /
``Halton`` with ``seed`` = that generator, ``S`` rounded up to a power of 2 for Sobol, as
scipy does). Then one call ``rng.random(n)`` gives all the uniforms ``u`` in ``[0, 1)``, used
in this order (``K = 3 + 2 D`` per member):

* initial block: ``latinhypercube``: ``S * D`` offsets within the strata, row-major (member
  ``i``, dimension ``j``: ``sample[i, j] = (u + i) / S`` as ``u / S + i / S``), then per
  dimension ``j`` the ``S - 1`` draws of a Fisher-Yates shuffle of the strata (``k = S - 1,
  S - 2, ..., 1``: swap ``perm[k]`` with ``perm[floor(u (k + 1))]``, ``perm`` starting as
  ``0..S-1``), and ``P[m, j] = sample[perm[m], j]``; ``random``: ``S * D`` uniforms,
  row-major; ``sobol`` / ``halton``: none.
* then per generation one block of ``1 + S * K``: the dither ``u`` of ``F``, then per member
  ``i``: ``r0`` (``floor(u (S - 1))``-th of the members other than ``i``), ``r1``
  (``floor(u (S - 2))``-th of those other than ``i`` and ``r0``), the forced index
  (``floor(u D)``), ``D`` crossover draws, ``D`` re-sampling draws (the one of dimension
  ``j`` replaces the trial's entry ``j`` if it left ``[0, 1]``; unused otherwise).

Every ``floor(u n)`` is capped at ``n - 1``. The draws are scipy's in distribution, not in
sequence (scipy shuffles an index array per member and draws its re-samples only for the
entries that left the box), so the kernel's optimum for a seed is not scipy's for that seed;
the tests check that both reach the dense grid's minimum.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.optimize import OptimizeResult
from scipy.optimize._optimize import _status_message

from usvauv_mj.planning.fim import CRITERIA, REGULARISER, _fim_entries, cost_from_fim

__all__ = [
    "CRITERION_CODES",
    "INITS",
    "MUTATION",
    "RECOMBINATION",
    "population_size",
    "draw_count",
    "draw_uniforms",
    "fim_cost",
    "solve",
    "solve_reference",
]

#: Kernel code of each criterion of ``fim.CRITERIA``.
CRITERION_CODES = {name: i for i, name in enumerate(CRITERIA)}
#: Initial populations (scipy's ``init`` strings) and their kernel codes: 0 Latin hypercube,
#: 1 uniform random, 2 handed in (Sobol, Halton from ``scipy.stats.qmc``).
INITS = {"latinhypercube": 0, "random": 1, "sobol": 2, "halton": 2}
#: scipy's default mutation ``(min, max)``: dithered once per generation.
MUTATION = (0.5, 1.0)
#: scipy's default recombination (crossover probability).
RECOMBINATION = 0.7

_D = 2  # the FIM planner searches the horizontal position


def population_size(popsize: int, init: str, varying: int = _D) -> int:
    """Members of the population: scipy's ``max(5, popsize * max(1, varying))`` (``varying``:
    the dimensions whose bounds differ), for Sobol rounded up to a power of 2.

    Raises:
        ValueError: an unknown ``init`` or ``popsize < 1``.
    """
    if init not in INITS:
        raise ValueError(f"init = {init!r}; expected one of {', '.join(INITS)}")
    if not (isinstance(popsize, (int, np.integer)) and popsize >= 1):
        raise ValueError(f"popsize = {popsize!r}; expected an integer >= 1")
    s = max(5, int(popsize) * max(1, int(varying)))
    if init == "sobol":
        s = int(2 ** math.ceil(math.log2(s)))
    return s


def draw_count(members: int, nit: int, init: str, dims: int = _D) -> int:
    """Number of uniforms :func:`draw_uniforms` draws (the layout in the module docstring)."""
    code = INITS[init]
    first = members * dims + dims * (members - 1) if code == 0 else (
        members * dims if code == 1 else 0)
    return first + nit * (1 + members * (3 + 2 * dims))


def draw_uniforms(seed: int, members: int, nit: int, init: str,
                  dims: int = _D) -> tuple[np.ndarray | None, np.ndarray]:
    """All random numbers of one solve, from ``np.random.default_rng(seed)``.

    Returns:
        (initial population (members, dims) for ``sobol``/``halton``, else None; the
        uniforms (``draw_count``,) in the order of the module docstring).
    """
    rng = np.random.default_rng(int(seed))
    pop = None
    if INITS[init] == 2:
        from scipy.stats import qmc

        engine = (qmc.Sobol if init == "sobol" else qmc.Halton)(d=dims, seed=rng)
        pop = np.ascontiguousarray(engine.random(n=members), dtype=np.float64)
    return pop, rng.random(draw_count(members, nit, init, dims))


# -- the kernel ------------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _cost(x, y, auv, usv_z, scale2, crit):
    """Cost of one candidate (x, y): ``cost_from_fim(*_fim_entries(...))``, term by term."""
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    acc = 0.0
    for k in range(auv.shape[0]):
        dx = auv[k, 0] - x
        dy = auv[k, 1] - y
        dzk = auv[k, 2] - usv_z
        dz2 = dzk * dzk
        dx2 = dx * dx
        dy2 = dy * dy
        dxy = dx * dy
        s2 = dx2 + dy2 + dz2
        w = scale2[k] / (s2 * s2 * s2)
        a = s2 - dx2
        b = s2 - dy2
        j00 = w * (a * a + dxy * dxy)
        j11 = w * (b * b + dxy * dxy)
        j01 = -w * dxy * (a + b)
        if crit == 0:  # paper: det of the summed FIM
            s00 += j00
            s01 += j01
            s11 += j11
        else:
            eps = REGULARISER * 0.5 * (j00 + j11)
            r00 = j00 + eps
            r11 = j11 + eps
            det = r00 * r11 - j01 * j01
            if crit == 1:  # dopt
                acc += math.log(det)
            else:  # aopt
                acc += (r00 + r11) / det
    if crit == 0:
        return -(s00 * s11 - s01 * s01)
    if crit == 1:
        return -acc
    return acc


@numba.njit(cache=True)
def fim_cost(xy, auv, usv_z, scale2, crit):
    """Costs (P,) of the candidates ``xy`` (P, 2): the kernel's objective.

    Args:
        xy: candidate horizontal positions (m), (P, 2).
        auv: AUV positions (m), (N, 3), finite.
        usv_z: array height (m).
        scale2: ``(2 pi f d / (c sigma))^2`` per AUV, (N,).
        crit: :data:`CRITERION_CODES` of the criterion.
    """
    out = np.empty(xy.shape[0])
    for i in range(xy.shape[0]):
        out[i] = _cost(xy[i, 0], xy[i, 1], auv, usv_z, scale2, crit)
    return out


@numba.njit(cache=True, inline="always")
def _argmin(e):
    """``np.argmin``: the first minimum; the first NaN if there is one."""
    best = 0
    if math.isnan(e[0]):
        return 0
    for i in range(1, e.shape[0]):
        if math.isnan(e[i]):
            return i
        if e[i] < e[best]:
            best = i
    return best


@numba.njit(cache=True, inline="always")
def _promote(pop, energies):
    """Swaps the lowest energy (and its member) into row 0."""
    lo = _argmin(energies)
    if lo != 0:
        t = energies[0]
        energies[0] = energies[lo]
        energies[lo] = t
        for j in range(pop.shape[1]):
            t = pop[0, j]
            pop[0, j] = pop[lo, j]
            pop[lo, j] = t


@numba.njit(cache=True, inline="always")
def _energies(pop, out, c, r, auv, usv_z, scale2, crit):
    for i in range(pop.shape[0]):
        out[i] = _cost(c[0] + (pop[i, 0] - 0.5) * r[0], c[1] + (pop[i, 1] - 0.5) * r[1],
                       auv, usv_z, scale2, crit)


@numba.njit(cache=True, inline="always")
def _pick(u, n):
    k = int(u * n)
    return n - 1 if k > n - 1 else k


@numba.njit(cache=True)
def _de_kernel(lo, hi, auv, usv_z, scale2, crit, nit, init_code, pop, u, cr, f_lo, f_hi):
    """The whole DE (module docstring); ``pop`` (S, 2) is the initial population on entry
    when ``init_code == 2`` and the final one (best first) on exit. Returns (energies (S,),
    generations run)."""
    s, d = pop.shape
    c = 0.5 * (lo + hi)
    r = np.abs(lo - hi)
    pos = 0
    if init_code == 0:  # Latin hypercube
        seg = 1.0 / s
        samples = np.empty((s, d))
        for i in range(s):
            for j in range(d):
                samples[i, j] = seg * u[pos] + i * seg
                pos += 1
        perm = np.empty(s, np.int64)
        for j in range(d):
            for i in range(s):
                perm[i] = i
            for k in range(s - 1, 0, -1):
                m = _pick(u[pos], k + 1)
                pos += 1
                t = perm[k]
                perm[k] = perm[m]
                perm[m] = t
            for i in range(s):
                pop[i, j] = samples[perm[i], j]
    elif init_code == 1:  # uniform
        for i in range(s):
            for j in range(d):
                pop[i, j] = u[pos]
                pos += 1
    energies = np.empty(s)
    _energies(pop, energies, c, r, auv, usv_z, scale2, crit)
    _promote(pop, energies)
    trial = np.empty((s, d))
    trial_e = np.empty(s)
    done = 0
    for _g in range(nit):
        f = f_lo + (f_hi - f_lo) * u[pos]
        pos += 1
        for i in range(s):
            k0 = _pick(u[pos], s - 1)
            r0 = k0 + 1 if k0 >= i else k0
            k1 = _pick(u[pos + 1], s - 2)
            a = min(i, r0)
            b = max(i, r0)
            r1 = k1 + 1 if k1 >= a else k1
            r1 = r1 + 1 if r1 >= b else r1
            fill = _pick(u[pos + 2], d)
            for j in range(d):
                if u[pos + 3 + j] < cr or j == fill:
                    t = pop[0, j] + f * (pop[r0, j] - pop[r1, j])
                else:
                    t = pop[i, j]
                if t > 1.0 or t < 0.0:
                    t = u[pos + 3 + d + j]
                trial[i, j] = t
            pos += 3 + 2 * d
        _energies(trial, trial_e, c, r, auv, usv_z, scale2, crit)
        for i in range(s):
            if trial_e[i] <= energies[i]:
                energies[i] = trial_e[i]
                for j in range(d):
                    pop[i, j] = trial[i, j]
        _promote(pop, energies)
        done += 1
        same = math.isfinite(energies[0])
        for i in range(1, s):
            if energies[i] != energies[0]:
                same = False
                break
        if same:
            break
    return energies, done


# -- the Python side -------------------------------------------------------------------------
def _check(bounds, auv_xyz, scale2, criterion, nit, init):
    """Validated (lo (2,), hi (2,), auv (N, 3), scale2 (N,)) float64 arrays (few numpy calls:
    this runs at every replan)."""
    if criterion not in CRITERION_CODES:
        raise ValueError(f"criterion = {criterion!r}; expected one of {', '.join(CRITERIA)}")
    if init not in INITS:
        raise ValueError(f"init = {init!r}; expected one of {', '.join(INITS)}")
    if not (isinstance(nit, (int, np.integer)) and nit >= 1):
        raise ValueError(f"nit = {nit!r}; expected an integer >= 1")
    try:
        (x0, x1), (y0, y1) = bounds
        x0, x1, y0, y1 = float(x0), float(x1), float(y0), float(y1)
    except (TypeError, ValueError):
        x0 = x1 = y0 = y1 = math.nan
    if not (math.isfinite(x0 + x1 + y0 + y1) and x0 <= x1 and y0 <= y1):
        raise ValueError(f"bounds = {bounds!r}; expected 2 finite (min, max) pairs, "
                         "min <= max")
    auv = np.ascontiguousarray(auv_xyz, dtype=np.float64)
    s2 = np.ascontiguousarray(scale2, dtype=np.float64)
    if auv.ndim != 2 or auv.shape[1] != 3 or auv.shape[0] < 1 or s2.shape != (auv.shape[0],):
        raise ValueError(f"auv_xyz {auv.shape} and scale2 {s2.shape} must be (N, 3) and (N,)")
    if not math.isfinite(float(auv.sum()) + float(s2.sum())):
        raise ValueError(f"auv_xyz = {auv.tolist()} and scale2 = {s2.tolist()} must be finite")
    return np.array((x0, y0)), np.array((x1, y1)), auv, s2


def _result(lo, hi, pop, energies, nit_run, nit, polish, auv, usv_z, scale2, criterion):
    """scipy's ``OptimizeResult`` of the final population (and its polish)."""

    c = 0.5 * (lo + hi)
    r = np.abs(lo - hi)
    scaled = c + (pop - 0.5) * r
    res = OptimizeResult(
        x=scaled[0].copy(), fun=float(energies[0]), nfev=pop.shape[0] * (nit_run + 1),
        nit=nit_run, success=nit_run < nit,
        message=_status_message["success" if nit_run < nit else "maxiter"],
        population=scaled, population_energies=energies)
    if polish:
        from scipy.optimize import Bounds, minimize

        def f(x):
            return float(cost_from_fim(*_fim_entries(np.atleast_2d(x), usv_z, auv, scale2),
                                       criterion)[0])

        pr = minimize(f, np.copy(res.x), method="L-BFGS-B", bounds=Bounds(lb=lo, ub=hi))
        res.nfev += pr.get("nfev", 0)
        if pr.fun < res.fun and pr.success and np.all(pr.x <= hi) and np.all(lo <= pr.x):
            res.fun = float(pr.fun)
            res.x = pr.x
            res.jac = pr.get("jac", None)
            energies[0] = pr.fun
            scaled[0] = pr.x
    return res


def solve(bounds, auv_xyz, scale2, criterion: str, usv_z: float = 0.0, *, nit: int = 24,
          popsize: int = 15, init: str = "latinhypercube", seed: int = 0,
          polish: bool = False):
    """Minimises the FIM criterion's cost over ``bounds`` with the compiled DE.

    Args:
        bounds: ``[(x_min, x_max), (y_min, y_max)]`` (m), the search box.
        auv_xyz: AUV positions (m), (N, 3), finite.
        scale2: ``(2 pi f_k d / (c sigma))^2`` per AUV, (N,) (as ``make_objective`` builds).
        criterion: one of ``fim.CRITERIA``.
        usv_z: array height (m).
        nit: generations (scipy ``maxiter``).
        popsize: population multiplier (``popsize * 2`` members; as in scipy, a dimension
            with equal bounds does not count).
        init: initial population, one of :data:`INITS`.
        seed: seed of ``np.random.default_rng`` (all draws, module docstring).
        polish: finish with scipy's L-BFGS-B as scipy's ``polish`` does.

    Returns:
        ``scipy.optimize.OptimizeResult`` with ``x`` (2,), ``fun``, ``nit`` (generations run),
        ``nfev`` (objective evaluations: members x (generations + 1), plus the polish's),
        ``population`` (S, 2, in metres, best first), ``population_energies``, ``success``
        and ``message`` as scipy's (``success`` is False after all ``nit`` generations,
        True after an early stop).

    Raises:
        ValueError: bad bounds, shapes, criterion, ``nit`` or ``init``.
    """
    lo, hi, auv, s2 = _check(bounds, auv_xyz, scale2, criterion, nit, init)
    members = population_size(popsize, init, int(np.count_nonzero(lo != hi)))
    pop0, u = draw_uniforms(seed, members, int(nit), init)
    pop = pop0 if pop0 is not None else np.empty((members, _D))
    energies, done = _de_kernel(lo, hi, auv, float(usv_z), s2, CRITERION_CODES[criterion],
                                int(nit), INITS[init], pop, u, RECOMBINATION, MUTATION[0],
                                MUTATION[1])
    return _result(lo, hi, pop, energies, int(done), int(nit), polish, auv, float(usv_z), s2,
                   criterion)


def solve_reference(bounds, auv_xyz, scale2, criterion: str, usv_z: float = 0.0, *,
                    nit: int = 24, popsize: int = 15, init: str = "latinhypercube",
                    seed: int = 0, polish: bool = False):
    """:func:`solve` as plain Python loops over NumPy arrays, with the NumPy objective
    (``cost_from_fim(*_fim_entries(...))`` on the whole population): the kernel's oracle.

    Same arguments, draws and result as :func:`solve`.
    """
    lo, hi, auv, s2 = _check(bounds, auv_xyz, scale2, criterion, nit, init)
    s = population_size(popsize, init, int(np.count_nonzero(lo != hi)))
    d = _D
    pop0, u = draw_uniforms(seed, s, int(nit), init)
    c = 0.5 * (lo + hi)
    r = np.abs(lo - hi)

    def energy(p):
        return cost_from_fim(*_fim_entries(c + (p - 0.5) * r, usv_z, auv, s2), criterion)

    def pick(v, n):
        return min(int(v * n), n - 1)

    pos = 0
    if init == "latinhypercube":
        samples = (1.0 / s) * u[: s * d].reshape(s, d) + np.arange(s)[:, None] * (1.0 / s)
        pos = s * d
        pop = np.empty((s, d))
        for j in range(d):
            perm = list(range(s))
            for k in range(s - 1, 0, -1):
                m = pick(u[pos], k + 1)
                pos += 1
                perm[k], perm[m] = perm[m], perm[k]
            pop[:, j] = samples[perm, j]
    elif init == "random":
        pop = u[: s * d].reshape(s, d).copy()
        pos = s * d
    else:
        pop = pop0.copy()

    def promote(pop, e):
        best = int(np.argmin(e))
        e[[0, best]] = e[[best, 0]]
        pop[[0, best]] = pop[[best, 0]]

    e = energy(pop)
    promote(pop, e)
    done = 0
    for _ in range(int(nit)):
        f = MUTATION[0] + (MUTATION[1] - MUTATION[0]) * u[pos]
        pos += 1
        trial = np.empty((s, d))
        for i in range(s):
            others = [m for m in range(s) if m != i]
            r0 = others[pick(u[pos], s - 1)]
            r1 = [m for m in others if m != r0][pick(u[pos + 1], s - 2)]
            fill = pick(u[pos + 2], d)
            for j in range(d):
                if u[pos + 3 + j] < RECOMBINATION or j == fill:
                    t = pop[0, j] + f * (pop[r0, j] - pop[r1, j])
                else:
                    t = pop[i, j]
                trial[i, j] = u[pos + 3 + d + j] if (t > 1.0 or t < 0.0) else t
            pos += 3 + 2 * d
        te = energy(trial)
        better = te <= e
        pop = np.where(better[:, None], trial, pop)
        e = np.where(better, te, e)
        promote(pop, e)
        done += 1
        if np.isfinite(e[0]) and np.all(e == e[0]):
            break
    return _result(lo, hi, pop, e, done, int(nit), polish, auv, float(usv_z), s2, criterion)
