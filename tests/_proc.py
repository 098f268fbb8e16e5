"""Subprocess helpers shared by the crash-safety tests."""

from __future__ import annotations

import os
import signal
import subprocess


def sigkill_when_ready(argv: list[str], env: dict) -> int:
    """Starts ``argv``, waits for it to print ``ready``, SIGKILLs it; returns its exit code."""
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode
