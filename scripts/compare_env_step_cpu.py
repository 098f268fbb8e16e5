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

import json
import os
import statistics
import subprocess
import sys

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
run(50)
print("ready", flush=True)
for line in sys.stdin:
    n = int(line)
    if n == 0:
        break
    c0 = time.process_time()
    run(n)
    print(json.dumps({"cpu_ms": (time.process_time() - c0) / n * 1e3,
                      "sha": digest.hexdigest()[:16]}), flush=True)
"""


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3, 4):
        print(__doc__.strip().splitlines()[-3], file=sys.stderr)
        return 2
    trees = {"old": argv[0], "new": argv[1]}
    rounds = int(argv[2]) if len(argv) > 2 else 40
    steps = int(argv[3]) if len(argv) > 3 else 100
    for name, tree in trees.items():
        if not os.path.isdir(os.path.join(tree, "usvauv_mj")):
            print(f"{name} tree {tree!r} is not a usvauv-mj checkout", file=sys.stderr)
            return 2
    procs = {}
    for name, tree in trees.items():
        env = dict(os.environ, PYTHONPATH=tree, MUJOCO_GL="disable")
        tmp = os.environ.get("TMPDIR", "/tmp")
        out = os.path.join(tmp, f"compare-env-step-{name}-{os.getpid()}")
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
            proc.stdin.write(f"{steps}\n")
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
    print(f"{rounds} alternating rounds x {steps} steps: old {old:.3f} ms, "
          f"new {new:.3f} ms of CPU per step (medians); "
          f"new / old {statistics.median(ratios):.3f} (per-round range {min(ratios):.3f}-"
          f"{max(ratios):.3f}), saving {statistics.median(saving):.3f} ms per step")
    same = sha["old"] == sha["new"]
    print(f"outputs: {'identical' if same else 'DIFFERENT'} (sha256 {sha['old']} / {sha['new']})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
