"""Poisson draws of a ``RandomState``, bit for bit, at a fraction of its per-call cost.

The sensor network draws its nodes' data every control step with ``random.poisson(rates)``
for 30 rates; NumPy spends ~20 us on that call, of which ~3 us is the sampling: the rest is
its argument checks (NumPy reductions), broadcasting and the output array.
:class:`PoissonDraws` calls NumPy's own sampler (``random_poisson`` from the static library
NumPy ships for extensions, ``numpy/random/lib/libnpyrandom.a``, the very function
``RandomState.poisson`` runs) on the generator's bit stream through a small C shim
(``_poisson.c``), with the rates checked in C: the same values come out and the stream is
left in the same state (``tests/test_poisson.py`` compares both over many draws). Where the
shim cannot be had (no static library in this NumPy, no C compiler, a random state that is
not a ``RandomState``) it calls ``random.poisson`` itself.
"""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import numpy as np

__all__ = ["PoissonDraws", "poisson_library", "POISSON_LAM_MAX"]

_SRC = Path(__file__).with_name("_poisson.c")
#: The largest mean ``RandomState.poisson`` accepts (``numpy.random._common``).
POISSON_LAM_MAX = float(np.iinfo("l").max - np.sqrt(np.iinfo("l").max) * 10)
_lock = threading.Lock()
_lib: list = []  # [the CDLL, or None where it cannot be built]


def _numpy_random_library() -> Path:
    return Path(np.random.__file__).parent / "lib" / "libnpyrandom.a"


def poisson_library() -> ctypes.CDLL | None:
    """Compiles (once, cached by content) and loads the shim; None where NumPy ships no
    ``libnpyrandom.a`` or it cannot be compiled or linked (then :class:`PoissonDraws` uses
    ``random.poisson``)."""
    from usvauv_mj.hydro.native import NativeBuildError, compile_library

    with _lock:
        if not _lib:
            lib = None
            static = _numpy_random_library()
            if static.is_file():
                try:
                    lib = ctypes.CDLL(str(compile_library(_SRC, "libusvauv_poisson",
                                                          (static,))))
                    lib.poisson_fill.argtypes = [ctypes.c_void_p, ctypes.c_void_p,
                                                 ctypes.c_void_p, ctypes.c_int,
                                                 ctypes.c_double]
                    lib.poisson_fill.restype = ctypes.c_int
                except (NativeBuildError, OSError, AttributeError):
                    lib = None
            _lib.append(lib)
        return _lib[0]


def poisson_library_path() -> Path | None:
    """Where the compiled shim is cached (None where NumPy ships no static library)."""
    from usvauv_mj.hydro.native import library_path

    static = _numpy_random_library()
    return library_path(_SRC, "libusvauv_poisson", (static,)) if static.is_file() else None


class PoissonDraws:
    """``random.poisson(lam)`` for one fixed array of means, drawn into a given array.

    Args:
        lam: the means: the array is kept and read at every draw, not copied (one that is
            not a contiguous 1-D float64 array is drawn from by ``random.poisson``).
    """

    def __init__(self, lam) -> None:
        self.lam = lam
        self._fill = None
        if (isinstance(lam, np.ndarray) and lam.ndim == 1 and lam.dtype == np.float64
                and lam.flags.c_contiguous):
            lib = poisson_library()
            if lib is not None:
                self._fill = lib.poisson_fill
        # the random state and output array of the last draw, and the shim's arguments for
        # them (None: random.poisson draws)
        self._seen: tuple = (None, None)
        self._args: tuple | None = None
        self._lock = None

    def _prepare(self, random, out: np.ndarray) -> None:
        self._seen = (random, out)
        self._args = None
        if (self._fill is None or type(random) is not np.random.RandomState
                or not isinstance(out, np.ndarray) or out.dtype != np.int64
                or out.shape != self.lam.shape or not out.flags.c_contiguous
                or not out.flags.writeable):
            return
        bg = random._bit_generator
        self._lock = bg.lock
        self._args = (ctypes.c_void_p(bg.ctypes.bit_generator.value),
                      ctypes.c_void_p(self.lam.ctypes.data), ctypes.c_void_p(out.ctypes.data),
                      ctypes.c_int(len(out)), ctypes.c_double(POISSON_LAM_MAX))

    def draw(self, random: np.random.RandomState, out: np.ndarray) -> np.ndarray:
        """Draws ``random.poisson(self.lam)`` into ``out`` (int64, of ``lam``'s shape) and
        returns it.

        Raises:
            ValueError: a mean that ``RandomState.poisson`` refuses (NaN, < 0, too large);
                nothing is drawn.
        """
        seen = self._seen
        if random is not seen[0] or out is not seen[1]:
            self._prepare(random, out)
        args = self._args
        if args is None:
            out[...] = random.poisson(self.lam)
            return out
        with self._lock:
            bad = self._fill(*args)
        if bad >= 0:
            v = float(self.lam[bad])
            why = "value too large" if v > POISSON_LAM_MAX else "< 0 or lam is NaN"
            raise ValueError(f"lam[{bad}] = {v!r}: lam {why} (expected 0 <= lam <= "
                             f"{POISSON_LAM_MAX:.6g})")
        return out

    def __reduce__(self):
        # a copy (deepcopy, pickle) is built anew: the shim's function and the lock of the
        # last random state seen are not copied
        return (PoissonDraws, (self.lam,))
