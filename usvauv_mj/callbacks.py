"""A reference-counted installation of process-global MuJoCo callbacks.

MuJoCo's ``mjcb_*`` callbacks are process-global (one per process, MuJoCo's documentation).
Every live object that needs one
(each :class:`~usvauv_mj.hydro.native.Hydrodynamics`, each set of native actuators) acquires
the shared installation; the first installs the callback through a context manager that
restores what was there before, the last release restores it.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["SharedInstall"]


class SharedInstall:
    """Keeps a callback installed while at least one owner holds it.

    Args:
        install: returns a fresh context manager that installs the callback(s) on enter and
            restores the previous ones on exit.
        current: returns the callback now installed (``None`` when another library cleared
            it, in which case the next :meth:`acquire` installs it again).
    """

    def __init__(self, install: Callable[[], Any], current: Callable[[], Any]) -> None:
        self._install = install
        self._current = current
        self.count = 0
        self.ctx = None
        self.lock = threading.Lock()

    def acquire(self) -> None:
        """Takes one hold, installing the callback if it is not (or no longer) installed."""
        with self.lock:
            if self.count == 0 or self._current() is None:
                if self.ctx is not None:
                    with contextlib.suppress(Exception):
                        self.ctx.__exit__(None, None, None)
                self.ctx = self._install()
                self.ctx.__enter__()
            self.count += 1

    def release(self) -> None:
        """Drops one hold; the last restores the previous callback."""
        with self.lock:
            self.count -= 1
            if self.count == 0 and self.ctx is not None:
                self.ctx.__exit__(None, None, None)
                self.ctx = None
