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

import json
import os
import statistics
import subprocess
import sys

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
run(50)
print("ready", flush=True)
for line in sys.stdin:
    n = int(line)
    if n == 0:
        break
    c0 = time.process_time()
    run(n)
    cpu_ms = (time.process_time() - c0) / n * 1e3
    params()
    print(json.dumps({"cpu_ms": cpu_ms, "sha": digest.hexdigest()[:16]}), flush=True)
"""


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3, 4):
        print(__doc__.strip().splitlines()[-3], file=sys.stderr)
        return 2
    trees = {"old": argv[0], "new": argv[1]}
    rounds = int(argv[2]) if len(argv) > 2 else 20
    updates = int(argv[3]) if len(argv) > 3 else 200
    for name, tree in trees.items():
        if not os.path.isdir(os.path.join(tree, "training")):
            print(f"{name} tree {tree!r} is not a usvauv-mj checkout", file=sys.stderr)
            return 2
    procs = {}
    for name, tree in trees.items():
        env = dict(os.environ, PYTHONPATH=tree, MUJOCO_GL="disable")
        tmp = os.environ.get("TMPDIR", "/tmp")
        out = os.path.join(tmp, f"compare-update-{name}-{os.getpid()}")
        procs[name] = subprocess.Popen([sys.executable, "-c", CHILD, out], cwd=tree, env=env,
                                       stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    for name, proc in procs.items():
        line = proc.stdout.readline().strip()
        if line != "ready":
            print(f"the {name} tree's process did not start (printed {line!r})", file=sys.stderr)
            return 1
    cpu = {"old": [], "new": []}
    sha = {}
    for r in range(rounds):
        for name in ("old", "new") if r % 2 == 0 else ("new", "old"):
            proc = procs[name]
            proc.stdin.write(f"{updates}\n")
            proc.stdin.flush()
            reply = json.loads(proc.stdout.readline())
            cpu[name].append(reply["cpu_ms"])
            sha[name] = reply["sha"]
    for proc in procs.values():
        proc.stdin.write("0\n")
        proc.stdin.flush()
        proc.wait()
    ratios = [n / o for n, o in zip(cpu["new"], cpu["old"], strict=True)]
    saving = [o - n for n, o in zip(cpu["new"], cpu["old"], strict=True)]
    old, new = statistics.median(cpu["old"]), statistics.median(cpu["new"])
    print(f"{rounds} alternating rounds x {updates} updates: old {old:.3f} ms, "
          f"new {new:.3f} ms of CPU per update (medians); "
          f"new / old {statistics.median(ratios):.3f} (per-round range {min(ratios):.3f}-"
          f"{max(ratios):.3f}), saving {statistics.median(saving):.3f} ms per update")
    same = sha["old"] == sha["new"]
    print(f"losses and parameters: {'identical' if same else 'DIFFERENT'} "
          f"(sha256 {sha['old']} / {sha['new']})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
