"""CPU threads for reinforcement learning on this environment: one torch thread by default.

An RL step here is a few small matrix products (the policy, a 256-unit critic) and one
control step of native physics in the same process. torch's default, one intra-op thread per
core, gains nothing on such products and its worker threads compete with the physics for the
cores, whose OpenMP workers spin while the physics runs (issue 31 reports
Stable-Baselines3's TD3 on the Gymnasium env several times slower with torch's default
threads than with one on a 2-core machine). ``training/`` sets one
thread itself (``optim.num_threads``, default 1; its collector process sets 1 too);
:func:`configure_torch_threads` is the same default for code that uses the environment from
another library, without overriding a choice the user made.

The rule, in order:

* ``USVAUV_MJ_TORCH_THREADS=keep`` (or ``0``): leave torch alone;
* ``USVAUV_MJ_TORCH_THREADS=N``: N threads;
* ``OMP_NUM_THREADS`` or ``MKL_NUM_THREADS`` set: leave torch alone (torch already follows
  them: the user chose);
* otherwise one thread.

Nothing happens unless torch is already imported: this module never imports it.
"""

from __future__ import annotations

import os
import sys

__all__ = ["configure_torch_threads", "THREADS_ENV_VAR"]

#: The environment variable that overrides (``N``) or disables (``keep``) the default.
THREADS_ENV_VAR = "USVAUV_MJ_TORCH_THREADS"


def configure_torch_threads(default: int = 1) -> int | None:
    """Sets torch's intra-op thread count by the rule of the module docstring.

    Args:
        default: the count when neither ``USVAUV_MJ_TORCH_THREADS`` nor ``OMP_NUM_THREADS`` /
            ``MKL_NUM_THREADS`` says otherwise, >= 1.

    Returns:
        The count now in force if this function set it, None if it left torch alone (torch
        not imported, ``keep``, or the user's OpenMP/MKL setting).

    Raises:
        ValueError: ``USVAUV_MJ_TORCH_THREADS`` neither ``keep``, ``0`` nor an integer >= 1,
            or ``default`` < 1.
    """
    if isinstance(default, bool) or not isinstance(default, int) or default < 1:
        raise ValueError(f"default = {default!r}; expected an integer >= 1")
    spec = os.environ.get(THREADS_ENV_VAR, "").strip()
    if spec.lower() in ("keep", "0"):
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
        return None
    else:
        n = default
    torch = sys.modules.get("torch")
    if torch is None:
        return None
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return n
