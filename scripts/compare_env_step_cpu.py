"""CPU time of the training collector's environment step, two source trees side by side.

Each tree runs in its own persistent process (N = 2, extreme sea, FIM planner, the paper's
training config, uniformly random actions from a fixed seed); the two take turns, A B B A ...,
for ROUNDS bursts of STEPS steps, each burst timed with ``time.process_time``. It prints the
median CPU ms per step of each, the median of the per-round ratios and differences, and
whether the two trees produced the same observations, rewards, states and episode metrics
(a SHA-256 over all of them)::

    python scripts/compare_env_step_cpu.py OLD_TREE NEW_TREE [ROUNDS] [STEPS]

A tree is a checkout (e.g. ``git worktree add /tmp/old REV``) with the native kernels built.
"""

from __future__ import annotations

import sys

from alternate_trees import main

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from training.cli import make_config
from training.envs import hide_no_display_warning, make_env
hide_no_display_warning()
cfg, _ = make_config("td3", ["--n-auvs", "2", "--sea", "extreme", "--planner", "fim",
                             "--output-dir", sys.argv[1]])
env = make_env(cfg.env, seed=3)
env.reset_arrays()
rng = np.random.default_rng(1)
k = env.n_agents
digest = hashlib.sha256()
def run(n):
    for _ in range(n):
        a = np.clip(rng.uniform(-1.2, 1.2, (k, 2)), -1, 1).astype(np.float32)
        o, s, r, last, term = env.step_arrays(a)
        digest.update(o.tobytes()); digest.update(r.tobytes()); digest.update(s.tobytes())
        if last:
            digest.update(repr(sorted(env.task.episode_metrics().items())).encode())
            env.reset_arrays()
def after_burst():
    pass
"""


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:], __doc__, CHILD, rounds=40, n=100, unit="step",
                  outputs="outputs", marker="usvauv_mj"))
