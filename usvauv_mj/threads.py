"""CPU threads for reinforcement learning on this environment: one torch thread by default.

An RL step here is a few small matrix products (the policy and critics, 128-unit layers)
and one control step of native physics in the same process. torch's default, one intra-op
thread per core, gains nothing on such products and its worker threads compete with the
physics for the cores, whose OpenMP workers spin while the physics runs (Stable-Baselines3's
TD3 on the Gymnasium env ran several times slower with torch's default threads than with one
on a 2-core machine). ``training/`` sets its count itself (``optim.num_threads``, default 1; its
collector sets 1) with :func:`set_torch_threads`; :func:`configure_torch_threads` is the same
default for code that uses the environment from another library, and the torch-based
wrappers (TorchRL, and Gymnasium / PettingZoo when torch is already imported) call it once
per process when an environment is built, without overriding a choice the user made
through the environment variables below or :func:`set_torch_threads`.

The rule, in order:

* ``USVAUV_MJ_TORCH_THREADS=keep`` (or ``0``): leave torch alone;
* ``USVAUV_MJ_TORCH_THREADS=N``: N threads;
* ``OMP_NUM_THREADS`` or ``MKL_NUM_THREADS`` set: leave torch alone (torch already follows
  them: the user chose);
* otherwise one thread.

Nothing happens unless torch is already imported: :func:`configure_torch_threads` never
imports it. With ``once=True`` (what the wrappers pass) it acts only the first time in a
process that it finds torch, and not at all after :func:`set_torch_threads`: a count set with
``torch.set_num_threads`` *after* the first environment is built stays; one set *before* it is
replaced by the rule above (use ``USVAUV_MJ_TORCH_THREADS`` or :func:`set_torch_threads`).
"""

from __future__ import annotations

import os
import sys

__all__ = ["configure_torch_threads", "set_torch_threads", "THREADS_ENV_VAR"]

#: The environment variable that overrides (``N``) or disables (``keep``) the default.
THREADS_ENV_VAR = "USVAUV_MJ_TORCH_THREADS"

_settled = False
"""Whether this process's torch thread count has been settled: by a call that found torch,
or by :func:`set_torch_threads`; ``configure_torch_threads(once=True)`` then does nothing."""


def configure_torch_threads(default: int = 1, *, once: bool = False) -> int | None:
    """Sets torch's intra-op thread count by the rule of the module docstring.

    Args:
        default: the count when neither ``USVAUV_MJ_TORCH_THREADS`` nor ``OMP_NUM_THREADS`` /
            ``MKL_NUM_THREADS`` says otherwise, >= 1.
        once: do nothing if the count was already settled in this process (by an earlier
            call that found torch imported, or by :func:`set_torch_threads`).

    Returns:
        The count now in force if this function set it, None if it left torch alone (torch
        not imported, ``keep``, the user's OpenMP/MKL setting, or ``once`` and settled).

    Raises:
        ValueError: ``USVAUV_MJ_TORCH_THREADS`` neither ``keep``, ``0`` nor an integer >= 1,
            or ``default`` < 1.
    """
    global _settled
    if isinstance(default, bool) or not isinstance(default, int) or default < 1:
        raise ValueError(f"default = {default!r}; expected an integer >= 1")
    if once and _settled:
        return None
    spec = os.environ.get(THREADS_ENV_VAR, "").strip()
    if spec.lower() in ("keep", "0"):
        _settled = _settled or "torch" in sys.modules
        return None
    if spec:
        try:
            n = int(spec)
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"{THREADS_ENV_VAR} = {spec!r}; expected 'keep', 0 or an integer "
                             ">= 1 (torch threads)")
    elif os.environ.get("OMP_NUM_THREADS") or os.environ.get("MKL_NUM_THREADS"):
        _settled = _settled or "torch" in sys.modules
        return None
    else:
        n = default
    torch = sys.modules.get("torch")
    if torch is None:
        return None
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    _settled = True
    return n


def set_torch_threads(n: int) -> int:
    """Sets torch's intra-op thread count to ``n`` (a deliberate choice, e.g. the training
    scripts' ``optim.num_threads``) and marks it settled, so that environments built later in
    this process (``configure_torch_threads(once=True)``) leave it. Imports torch.

    Args:
        n: threads, >= 1.

    Returns:
        ``n``.

    Raises:
        ValueError: ``n`` not an integer >= 1.
    """
    global _settled
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"torch threads = {n!r}; expected an integer >= 1")
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    _settled = True
    return n
