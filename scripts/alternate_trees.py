"""The driver both ``compare_*_cpu.py`` scripts share: two source trees, each in its own
persistent process running the same measurement, take turns (A B B A ...) for ROUNDS bursts
of N operations; each process times its burst with ``time.process_time`` and answers one JSON
line ``{"cpu_ms": per-operation CPU ms, "sha": digest of everything it computed so far}``."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

#: appended to every measurement: the child defines ``digest`` (a hashlib object), ``run(n)``
#: and ``after_burst()`` (what to fold into the digest after a timed burst, untimed)
CHILD_LOOP = r"""
run(50)
print("ready", flush=True)
for line in sys.stdin:
    n = int(line)
    if n == 0:
        break
    c0 = time.process_time()
    run(n)
    cpu_ms = (time.process_time() - c0) / n * 1e3
    after_burst()
    print(json.dumps({"cpu_ms": cpu_ms, "sha": digest.hexdigest()[:16]}), flush=True)
"""


def main(argv: list[str], doc: str, child: str, *, rounds: int, n: int, unit: str,
         outputs: str, marker: str) -> int:
    """The command line of a ``compare_*_cpu.py`` script: ``OLD_TREE NEW_TREE [ROUNDS] [N]``
    (the usage line is ``doc``'s third line from the end)."""
    if len(argv) not in (2, 3, 4):
        print(doc.strip().splitlines()[-3], file=sys.stderr)
        return 2
    try:
        rounds = int(argv[2]) if len(argv) > 2 else rounds
        n = int(argv[3]) if len(argv) > 3 else n
    except ValueError:
        print(f"ROUNDS and N must be whole numbers, got {argv[2:]}", file=sys.stderr)
        return 2
    if rounds < 1 or n < 1:
        print(f"ROUNDS and N must be >= 1, got {rounds} and {n}", file=sys.stderr)
        return 2
    return compare({"old": argv[0], "new": argv[1]}, child + CHILD_LOOP, rounds, n,
                   unit=unit, outputs=outputs, marker=marker)


def compare(trees: dict[str, str], child: str, rounds: int, n: int, *, unit: str,
            outputs: str, marker: str = "usvauv_mj") -> int:
    """Runs ``child`` (Python source; ``sys.argv[1]`` is a scratch folder) in each of the
    ``{"old": path, "new": path}`` trees, alternates ``rounds`` bursts of ``n`` ``unit``s,
    prints the medians, the per-round ratio and saving, and whether the ``outputs`` agree.

    Returns:
        The exit status: 0 when both trees computed the same digests, 1 when not or when a
        process did not start, 2 when a tree is not a checkout.
    """
    for name, tree in trees.items():
        if not os.path.isdir(os.path.join(tree, marker)):
            print(f"{name} tree {tree!r} is not a usvauv-mj checkout", file=sys.stderr)
            return 2
    procs = {}
    for name, tree in trees.items():
        env = dict(os.environ, PYTHONPATH=tree, MUJOCO_GL="disable")
        scratch = os.path.join(os.environ.get("TMPDIR", "/tmp"),
                               f"compare-{unit}-{name}-{os.getpid()}")
        procs[name] = subprocess.Popen([sys.executable, "-c", child, scratch], cwd=tree,
                                       env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                       text=True)
    for name, proc in procs.items():
        line = proc.stdout.readline().strip()
        if line != "ready":
            print(f"the {name} tree's process did not start (printed {line!r})", file=sys.stderr)
            return 1
    cpu: dict[str, list[float]] = {"old": [], "new": []}
    sha = {}
    for r in range(rounds):
        for name in ("old", "new") if r % 2 == 0 else ("new", "old"):
            proc = procs[name]
            proc.stdin.write(f"{n}\n")
            proc.stdin.flush()
            reply = json.loads(proc.stdout.readline())
            cpu[name].append(reply["cpu_ms"])
            sha[name] = reply["sha"]
    for proc in procs.values():
        proc.stdin.write("0\n")
        proc.stdin.flush()
        proc.wait()
    ratios = [b / a for b, a in zip(cpu["new"], cpu["old"], strict=True)]
    saving = [a - b for b, a in zip(cpu["new"], cpu["old"], strict=True)]
    old, new = statistics.median(cpu["old"]), statistics.median(cpu["new"])
    print(f"{rounds} alternating rounds x {n} {unit}s: old {old:.3f} ms, "
          f"new {new:.3f} ms of CPU per {unit} (medians); "
          f"new / old {statistics.median(ratios):.3f} (per-round range {min(ratios):.3f}-"
          f"{max(ratios):.3f}), saving {statistics.median(saving):.3f} ms per {unit}")
    same = sha["old"] == sha["new"]
    print(f"{outputs}: {'identical' if same else 'DIFFERENT'} (sha256 {sha['old']} / {sha['new']})")
    return 0 if same else 1
