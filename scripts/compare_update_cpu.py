"""CPU time of the TD3 update (the replay sample included), two source trees side by side.

Each tree runs in its own persistent process: the learner and replay buffer of
``python -m training.bench_train``'s update bench (N = 2, the paper's training config, batch
64, a buffer of 4000 random transitions, seeds fixed), one thread. The two take turns,
A B B A ..., for ROUNDS bursts of UPDATES updates, each burst timed with
``time.process_time`` (a loaded machine's time slicing does not inflate it). It prints the
median CPU ms per update of each, the median of the per-round ratios and differences, and
whether the two trees computed the same losses and parameters bit for bit (a SHA-256 over
every update's losses and, after each burst, every parameter of every network)::

    python scripts/compare_update_cpu.py OLD_TREE NEW_TREE [ROUNDS] [UPDATES]

A tree is a checkout (e.g. ``git worktree add /tmp/old REV``).
"""

from __future__ import annotations

import sys

from alternate_trees import main

CHILD = r"""
import hashlib, json, sys, time
import torch
from training import td3
from training.bench_train import _learner_and_sampler
from training.cli import make_config
from usvauv_mj.threads import set_torch_threads
cfg, _ = make_config("td3", ["--n-auvs", "2", "--sea", "extreme", "--planner", "fim",
                             "--output-dir", sys.argv[1]])
set_torch_threads(cfg.optim.num_threads)
learner, sample = _learner_and_sampler(cfg, td3.TD3)
torch.manual_seed(7)
digest = hashlib.sha256()
def run(n):
    for _ in range(n):
        out = learner.update(sample())
        for k in sorted(out):
            digest.update(out[k].detach().numpy().tobytes())
def params():
    for net in (learner.actor, learner.critic, learner.actor_target, learner.critic_target):
        for p in net.parameters():
            digest.update(p.detach().numpy().tobytes())
after_burst = params
"""


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:], __doc__, CHILD, rounds=20, n=200, unit="update",
                  outputs="losses and parameters", marker="training"))
