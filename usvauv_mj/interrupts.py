"""Interrupts as exit statuses: Ctrl-C (SIGINT) ends a command with status 130 and SIGTERM
(a scheduler's stop, ``kill``) with 143, each with one line and without a traceback, in the
command's process and in its worker processes.

* :func:`install` makes SIGTERM raise :class:`Terminated` (a ``KeyboardInterrupt``) in the
  main thread, so that the ``finally`` clauses and context managers of the command run (open
  logs are closed, temporary files removed, worker pools stopped) exactly as on Ctrl-C.
* :func:`status` is the exit status of an interrupt: 128 + the signal's number.
* :func:`quiet_worker` is the initializer of a worker process: the worker ignores SIGINT
  (Ctrl-C reaches the whole process group; the parent handles it and stops its workers) and
  dies of SIGTERM without a traceback; :func:`process_pool` is a pool of such workers that
  is terminated, not drained, when the parent is interrupted.
"""

from __future__ import annotations

import contextlib
import signal

__all__ = ["Terminated", "install", "handled", "status", "name", "received", "quiet_worker",
           "process_pool"]

_received: int | None = None


class Terminated(KeyboardInterrupt):
    """SIGTERM received (a ``KeyboardInterrupt``: whatever cleans up on Ctrl-C runs)."""


def _on_signal(signum, frame) -> None:
    global _received
    _received = signum
    if signum == signal.SIGTERM:
        raise Terminated
    raise KeyboardInterrupt


def install() -> bool:
    """Makes SIGINT and SIGTERM interrupts that :func:`status` tells apart.

    Returns:
        True; False when not called from the main thread (signals cannot be handled there;
        the process keeps its handlers).
    """
    global _received
    _received = None
    try:
        signal.signal(signal.SIGTERM, _on_signal)
        signal.signal(signal.SIGINT, _on_signal)
    except ValueError:  # not the main thread (a test runner's worker, a Ray actor thread)
        return False
    return True


@contextlib.contextmanager
def handled():
    """:func:`install` for the duration of a ``with`` block; the previous handlers are
    restored after it (a command run in-process, e.g. by a test or a Ray worker, leaves the
    caller's handlers as they were)."""
    old = {}
    try:
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # pragma: no cover - not a platform with these signals
        old = {}
    ok = install()
    try:
        yield ok
    finally:
        if ok:
            for s, h in old.items():
                if h is not None:
                    signal.signal(s, h)


def received() -> int | None:
    """The signal that interrupted the command since :func:`install` (None: none yet)."""
    return _received


def status(exc: BaseException | None = None) -> int:
    """The exit status of an interrupt: 143 for SIGTERM, 130 for SIGINT (and any other
    ``KeyboardInterrupt``)."""
    if isinstance(exc, Terminated) or _received == signal.SIGTERM:
        return 128 + int(signal.SIGTERM)
    return 128 + int(signal.SIGINT)


def name(exc: BaseException | None = None) -> str:
    """``interrupted`` or ``terminated (SIGTERM)``: the word of the one-line message."""
    return "terminated (SIGTERM)" if status(exc) == 128 + int(signal.SIGTERM) else \
        "interrupted"


def quiet_worker(init=None, *args) -> None:
    """A worker process's initializer: SIGINT ignored, SIGTERM fatal and silent; then
    ``init(*args)`` if given."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if init is not None:
        init(*args)


@contextlib.contextmanager
def process_pool(workers: int, init=None):
    """A ``multiprocessing`` pool of ``workers`` spawned :func:`quiet_worker` processes
    (``init`` runs in each). A clean exit closes and joins it; an exception (an interrupt
    included) terminates the workers at once, so that neither a traceback of theirs nor a
    leaked semaphore is left."""
    import multiprocessing as mp

    # a spawned worker runs its bootstrap (imports, unpickling) before the initializer: it
    # inherits an ignored SIGINT from here, so a Ctrl-C then gives no traceback either
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        old = None
    try:
        pool = mp.get_context("spawn").Pool(workers, initializer=quiet_worker,
                                            initargs=(init,))
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
    try:
        yield pool
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()

