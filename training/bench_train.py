"""Training throughput of TD3 with the paper's settings (N = 2, ``extreme``, FIM planner).

    python -m training.bench_train [--frames 2000] [--sync]

Runs the real ``td3.py`` loop for 1280 warm-up transitions plus ``--frames`` learning steps
(one update per step), and times in isolation the environment step and the update. Prints a
summary and, as its last line, JSON with ``steps_per_s`` (environment steps per second with
learning, the rate that sets the wall time) and ``projected_minutes_paper_protocol`` (450
episodes x 1000 steps at that rate, validation excluded). The baseline in the same run is
the slower of the two parts alone: one update per step, the loop can go no faster than
``min(env alone, update alone)``; ``floor_minutes_paper_protocol`` is that bound's wall time
and ``loop_over_floor`` the loop's share of it (1.0 = the two overlap perfectly).
"""

from __future__ import annotations

import sys

if __name__ == "__main__" and not __package__:  # python training/bench_train.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.bench_train", run_name="__main__", alter_sys=True)
    sys.exit(0)

import argparse
import json
import os
import tempfile
import time

import numpy as np
import torch

from usvauv_mj.threads import set_torch_threads

from . import td3
from .cli import make_config
from .config import Config
from .envs import hide_no_display_warning, make_env
from .envs import obs_dim as obs_width
from .replay import fold_agents, make_replay_buffer

PAPER_FRAMES = 450 * 1000


def bench_update(cfg: Config, n: int = 500) -> float:
    """Updates per second of the TD3 learner alone (replay filled with random data)."""
    set_torch_threads(cfg.optim.num_threads)
    obs_dim = obs_width(cfg.env)
    learner = td3.TD3(cfg, obs_dim)
    buf = make_replay_buffer(cfg, obs_dim)
    rng = np.random.default_rng(0)
    t = 4000
    buf.extend(rng.standard_normal((t, cfg.env.n_auvs, obs_dim)),
               rng.uniform(-1, 1, (t, cfg.env.n_auvs, 2)), -100 * rng.random((t, cfg.env.n_auvs)),
               rng.standard_normal((t, cfg.env.n_auvs, obs_dim)), np.zeros(t))
    def sample():
        batch = buf.sample(cfg.replay_buffer.batch_size)
        return fold_agents(batch) if cfg.network.shared else batch

    for _ in range(20):
        learner.update(sample())
    t0 = time.perf_counter()
    for _ in range(n):
        learner.update(sample())
    return n / (time.perf_counter() - t0)


def bench_env(cfg: Config, n: int = 300) -> float:
    """Steps per second of the TorchRL environment alone under random actions."""
    env = make_env(cfg.env, seed=0)
    td = env.reset()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(n):
        td["agents", "action"] = torch.as_tensor(rng.uniform(-1, 1, (cfg.env.n_auvs, 2)),
                                                 dtype=torch.float32)
        td = env._step(td)
    return n / (time.perf_counter() - t0)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=2000, help="learning steps to time")
    p.add_argument("--n-auvs", type=int, default=2, help="AUVs, 1..4 (default 2)")
    p.add_argument("--sea", default="extreme", help="sea preset (default extreme)")
    p.add_argument("--sync", action="store_true", help="in-process collection")
    p.add_argument("--config", metavar="FILE", help="a training config file (e.g. "
                   "training/config/td3_shared_prior.json); default: the paper's settings")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="any training config key, as in python -m training.td3")
    a = p.parse_args(argv)
    hide_no_display_warning()
    with tempfile.TemporaryDirectory() as out:
        argv_train = ["--n-auvs", str(a.n_auvs), "--sea", str(a.sea), "--planner", "fim",
                      "--frames", str(1280 + a.frames), "--output-dir", out,
                      "--validate-every", "0", "--checkpoint-every", "1000", "--no-progress",
                      "--set", "logger.tensorboard=false"] + (["--sync"] if a.sync else [])
        argv_train += (["--config", a.config] if a.config else []) + [
            x for kv in a.set for x in ("--set", kv)]
        cfg, _ = make_config("td3", argv_train)
        env_rate = bench_env(cfg)
        upd_rate = bench_update(cfg)
        s = td3.main(argv_train)
    steps_per_s = s["steps_per_s_learning"]
    res = dict(
        algorithm="td3", n_auvs=a.n_auvs, sea=a.sea, async_collection=not a.sync,
        config=a.config or "paper", shared=cfg.network.shared,
        learning_frames=s["learning_frames"], learning_wall_s=round(s["learning_wall_s"], 2),
        steps_per_s=round(steps_per_s, 1),
        updates_per_s_in_loop=round(s["updates_per_s"], 1),
        env_steps_per_s_alone=round(env_rate, 1), updates_per_s_alone=round(upd_rate, 1),
        projected_minutes_paper_protocol=round(PAPER_FRAMES / steps_per_s / 60.0, 1),
        floor_minutes_paper_protocol=round(PAPER_FRAMES / min(env_rate, upd_rate) / 60.0, 1),
        loop_over_floor=round(steps_per_s / min(env_rate, upd_rate), 2),
        cpu_count=os.cpu_count(), load_avg_1min=round(os.getloadavg()[0], 2),
    )
    print(f"env alone {env_rate:.0f} steps/s, update alone {upd_rate:.0f}/s; training loop "
          f"{steps_per_s:.0f} steps/s (+1 update each) -> 450 x 1000 steps in "
          f"{res['projected_minutes_paper_protocol']:.0f} min")
    slower = "env" if env_rate <= upd_rate else "update"
    print(f"baseline: the slower part alone ({slower}) bounds the loop at "
          f"{min(env_rate, upd_rate):.0f} steps/s -> {res['floor_minutes_paper_protocol']:.0f} min "
          f"at best; the loop reaches {res['loop_over_floor']:.2f} of it")
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
