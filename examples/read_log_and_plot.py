"""Write an MCAP log of an episode, read it back into NumPy arrays, plot the trajectories.

    python examples/read_log_and_plot.py --steps 300 --out runs/examples/log

Every topic and field of a log: the docs' Logs page (``docs/logs.md``). ``read_log`` also
reads a log whose writer was killed, up to its last commit.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from usvauv_mj import suite  # noqa: E402
from usvauv_mj.logging import McapLogger, read_log  # noqa: E402
from usvauv_mj.policies import make_policy  # noqa: E402


def record(path: Path, steps: int, seed: int) -> None:
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=2, sea="extreme", random=seed, episode_steps=steps))
    policy = make_policy("greedy", n_auvs=2)
    with McapLogger(path, env, metadata={"seed": seed}) as log:
        ts = env.reset()
        log.log_reset()
        while not ts.last():
            ts = env.step(policy(ts))
            log.log_step()
    env.close()


def arrays(path: Path) -> dict[str, np.ndarray]:
    """The log's vehicle states and localisation as arrays over time."""
    run = read_log(path)
    vehicles = run.topic("/vehicles")
    loc = run.topic("/localisation")
    return {
        "t_s": np.array([m["t_s"] for m in vehicles]),
        "usv_m": np.array([m["usv"]["position_m"] for m in vehicles]),            # (T, 3)
        "auv_m": np.array([m["auv"]["position_m"] for m in vehicles]),            # (T, N, 3)
        "power_w": np.array([m["auv"]["power_w"] for m in vehicles]),             # (T, N)
        "error_m": np.array([m["error_m"] for m in loc], dtype=float),            # (T, N)
        "nodes_m": np.array(run.topic("/task/nodes")[0]["positions_m"]),          # (30, 3)
    }


def main(steps: int, out: str, seed: int = 0) -> dict[str, np.ndarray]:
    folder = Path(out)
    log, png = folder / "episode.mcap", folder / "trajectories.png"
    for p in (log, png):
        if p.exists():
            sys.exit(f"read_log_and_plot: {p} exists; choose another --out folder")
    folder.mkdir(parents=True, exist_ok=True)
    record(log, steps, seed)
    a = arrays(log)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.scatter(a["nodes_m"][:, 0], a["nodes_m"][:, 1], s=12, c="grey", label="sensor nodes")
    ax.plot(a["usv_m"][:, 0], a["usv_m"][:, 1], "k-", label="USV")
    for k in range(a["auv_m"].shape[1]):
        ax.plot(a["auv_m"][:, k, 0], a["auv_m"][:, k, 1], label=f"AUV {k}")
    ax.set(xlim=(0, 200), ylim=(0, 200), xlabel="x (m)", ylabel="y (m)", aspect="equal",
           title=f"{len(a['t_s'])} steps, mean USBL/EKF error "
                 f"{np.nanmean(a['error_m']):.2f} m")
    ax.legend(loc="upper right", fontsize=8)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    print(f"wrote {log} and {png}; arrays: "
          + ", ".join(f"{k} {v.shape}" for k, v in a.items()))
    return a


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 300)))
    p.add_argument("--out", default="runs/examples/log", help="output folder")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    main(a.steps, a.out, a.seed)
