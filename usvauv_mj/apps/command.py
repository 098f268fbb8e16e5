"""The boundary of every ``usvauv-mj`` command: a failure is one line and an exit status.

:func:`run_command` is what ``usvauv-mj`` (:func:`usvauv_mj.apps.cli.main`) runs each command
through, and what the experiment grid runs each trial's training and evaluation through, in
its worker process (:mod:`usvauv_mj.apps.experiments.tasks`): the same statuses, the same
messages.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from usvauv_mj import interrupts

__all__ = ["CommandUnavailable", "run_command"]


class CommandUnavailable(Exception):
    """A command could not start: a missing extra, or missing training scripts (the message
    says what to install)."""


def run_command(command: str, fn: Callable[[], int | None]) -> int:
    """Runs ``fn()`` as ``usvauv-mj COMMAND``: its status, or one line on stderr and the
    status of the failure.

    Exit status: 0 success, 2 bad input or an output that cannot or may not be written (or a
    missing extra), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM), 1 any other failure
    (``USVAUV_MJ_DEBUG=1`` shows its traceback).
    """
    from usvauv_mj.hydro.native import NativeBuildError

    try:
        # SIGTERM ends every command like Ctrl-C does (logs closed, temporary files removed,
        # workers stopped), with its own status: 143, 130 for Ctrl-C
        with interrupts.handled():
            return int(fn() or 0)
    except (NativeBuildError, CommandUnavailable) as exc:  # what to install: exit 2
        print(f"usvauv-mj {command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"usvauv-mj {command}: {interrupts.name(exc)}", file=sys.stderr)
        return interrupts.status(exc)
    except (ValueError, TypeError, OSError) as exc:
        print(f"usvauv-mj {command}: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"usvauv-mj {command}: error: out of memory", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: a message, never a traceback
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        print(f"usvauv-mj {command}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
