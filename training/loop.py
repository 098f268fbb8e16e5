"""The training loop shared by the three scripts (each script owns its learner's update):
collect → store → update, with checkpoints, validation, logs and convergence."""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import time

import numpy as np
import torch

from usvauv_mj.threads import set_torch_threads

from .checkpoints import make_checkpointer, rng_state, save_config, set_rng_state
from .collector import make_collector, make_exploration
from .config import Config, n_agents
from .convergence import make_convergence_monitor
from .envs import obs_dim
from .eval_video import eval_video_wanted, film_eval_video
from .networks import actor_weights, export_actor, numpy_actor
from .replay import fold_agents, make_replay_buffer
from .train_log import json_safe, make_logger, outputs_line
from .validation import make_validator

__all__ = ["train", "LoopPhases"]


class LoopPhases:
    """Where the learning phase of this run's loop spent its time (not checkpointed: the
    process's own timing): per chunk the learner's updates (wall and CPU time of its thread),
    its wait for the collector and the rest of its chunk (storing, logging, the hand-off),
    the collector's stepping of the chunk (wall and CPU time of its process) and the
    collector's idle time before it (from handing in the previous chunk to receiving this
    one's start)."""

    def __init__(self) -> None:
        self.t = dict(wall_s=0.0, updates=0, update_s=0.0, update_cpu_s=0.0, wait_s=0.0,
                      env_s=0.0, env_cpu_s=0.0, idle_s=0.0, frames=0, chunks=0)

    def add(self, wall_s: float, updates: int, update_s: float, update_cpu_s: float,
            wait_s: float, batch: dict) -> None:
        t = self.t
        t["wall_s"] += wall_s
        t["updates"] += updates
        t["update_s"] += update_s
        t["update_cpu_s"] += update_cpu_s
        t["wait_s"] += wait_s
        t["env_s"] += batch["seconds"]
        t["env_cpu_s"] += batch.get("cpu_seconds", 0.0)
        t["idle_s"] += batch.get("idle_seconds", 0.0)
        t["frames"] += len(batch["obs"])
        t["chunks"] += 1

    def summary(self) -> dict:
        """The sums, and per environment step (ms): ``update_ms`` / ``update_cpu_ms`` (per
        update), ``env_ms`` / ``env_cpu_ms``, ``wait_ms`` (the learner idle, waiting for the
        collector), ``other_ms`` (the learner's chunk less its updates and its wait: storing
        a chunk, counting, logging, handing out the next), ``idle_ms`` (the collector idle
        between chunks: the hand-off on the collector's side)."""
        t = dict(self.t)
        f, u = t["frames"], t["updates"]
        if f:
            t.update(env_ms=t["env_s"] / f * 1e3, env_cpu_ms=t["env_cpu_s"] / f * 1e3,
                     wait_ms=t["wait_s"] / f * 1e3, step_ms=t["wall_s"] / f * 1e3,
                     other_ms=(t["wall_s"] - t["update_s"] - t["wait_s"]) / f * 1e3,
                     idle_ms=t["idle_s"] / f * 1e3)
        if u:
            t.update(update_ms=t["update_s"] / u * 1e3, update_cpu_ms=t["update_cpu_s"] / u * 1e3)
        return t


def train(cfg: Config, args: argparse.Namespace, learner_factory) -> dict:
    """Collect → store → update, with checkpoints, validation, logs and convergence.

    ``learner_factory(cfg, obs_dim)`` returns an object with ``actor`` (EnsembleMLP),
    ``update(batch) -> dict`` of float losses, ``state_dict()`` and ``load_state_dict()``.
    Returns a summary dict (also written to ``summary.json``).
    """
    from tqdm import tqdm

    set_torch_threads(cfg.optim.num_threads)  # settled: the environments built later keep it
    resume = bool(args.resume)
    save_ckpt, load_ckpt = make_checkpointer(cfg)
    torch.manual_seed(cfg.collector.seed)
    np.random.seed(cfg.collector.seed)  # noqa: NPY002
    random.seed(cfg.collector.seed)
    width = obs_dim(cfg.env)
    learner = learner_factory(cfg, width)
    buffer = make_replay_buffer(cfg, width)

    def sample():
        batch = buffer.sample(cfg.replay_buffer.batch_size)
        return fold_agents(batch) if cfg.network.shared else batch
    sigma_of = make_exploration(cfg)
    monitor = make_convergence_monitor(cfg)
    validate = make_validator(cfg)
    c = dict(frames=0, updates=0, episodes=0, owed=0.0, wall_s=0.0, best=-math.inf,
             best_episode=None, last_losses={}, learn_s=0.0, learning_wall_s=0.0,
             learning_frames=0)
    collector_state = None
    if resume:
        ck = load_ckpt("last.pt")
        learner.load_state_dict(ck["learner"])
        buffer.load_state_dict(ck["replay_buffer"])
        monitor.load_state_dict(ck["convergence"])
        c.update(ck["counters"])
        set_rng_state(ck["rng"])
        collector_state = ck["collector"]
    else:
        save_config(cfg)
    logger = make_logger(cfg, c["episodes"] if resume else None)
    video, filmed = eval_video_wanted(cfg), []  # a missing GL backend is said now
    collector = make_collector(cfg)
    if collector_state is not None:
        collector.set_state(collector_state)
    col = cfg.collector
    episode_frames = cfg.env.episode_steps

    def done() -> bool:
        if col.total_frames > 0:
            return c["frames"] >= col.total_frames
        return c["episodes"] >= col.total_episodes

    def checkpoint(name: str) -> None:
        save_ckpt(name, dict(
            learner=learner.state_dict(), replay_buffer=buffer.state_dict(),
            convergence=monitor.state_dict(), counters=dict(c), rng=rng_state(),
            collector=collector.get_state(), config=cfg.to_dict()))

    total = (math.ceil(col.total_frames / episode_frames) if col.total_frames > 0
             else col.total_episodes)
    bar = tqdm(total=total, initial=c["episodes"], unit="ep", dynamic_ncols=True,
               disable=not cfg.logger.progress_bar, desc=cfg.algorithm.upper())
    t_start = time.perf_counter() - c["wall_s"]
    ep_updates, ep_update_s, ep_losses = 0, 0.0, []
    phases = LoopPhases()
    def hand_out() -> None:
        """Starts the next chunk with the actor as it is now."""
        n = cfg.collector.frames_per_batch
        if col.total_frames > 0:
            n = min(n, col.total_frames - c["frames"])
        collector.start(actor_weights(learner.actor), n, sigma_of(c["updates"]))

    handed_out = False  # the next chunk started already, as soon as the previous one came in
    t_chunk = time.perf_counter()
    try:
        while not done():
            if not handed_out:
                hand_out()
            handed_out = False
            # learn while the worker steps the environment
            t0, cpu0 = time.perf_counter(), time.thread_time()
            k = int(c["owed"])
            for _ in range(k):
                ep_losses.append(learner.update(sample()))
                c["updates"] += 1
            c["owed"] -= k
            ep_updates += k
            t1, cpu1 = time.perf_counter(), time.thread_time()
            ep_update_s += t1 - t0
            c["learn_s"] += t1 - t0
            batch = collector.wait()
            t2 = time.perf_counter()
            if c["frames"] >= col.init_random_frames:
                c["learning_wall_s"] += t2 - t_chunk
                c["learning_frames"] += len(batch["obs"])
                phases.add(t2 - t_chunk, k, t1 - t0, cpu1 - cpu0, t2 - t1, batch)
            t_chunk = t2
            t = len(batch["obs"])
            before = c["frames"]
            c["frames"] += t
            if not batch["episodes"] and not done():
                # within an episode (no logs, validation or checkpoint to come), the next
                # chunk leaves before this one is stored: the same weights, sigma and length
                # as at the top of the loop (no update in between), and the collector does
                # not wait while the learner stores and counts
                hand_out()
                handed_out = True
            buffer.extend(batch["obs"], batch["act"], batch["rew"], batch["next_obs"],
                          batch["terminated"])
            logger.add_rewards(batch["rew"])
            learn_frames = max(0, c["frames"] - max(before, col.init_random_frames))
            c["owed"] += learn_frames * cfg.optim.utd_ratio
            c["ep_return"] = c.get("ep_return", 0.0) + float(batch["rew"].sum())
            c["ep_env_s"] = c.get("ep_env_s", 0.0) + batch["seconds"]
            c["ep_frames"] = c.get("ep_frames", 0) + t
            for m in batch["episodes"]:
                c["episodes"] += 1
                c["wall_s"] = time.perf_counter() - t_start
                ep = c["episodes"]
                monitor.update(ep, m)
                losses = _mean_losses(ep_losses) or c["last_losses"]
                c["last_losses"] = losses
                row = dict(m, episode=ep, frames=c["frames"], updates=c["updates"],
                           wall_s=c["wall_s"],
                           sigma=None if cfg.algorithm == "sac" else sigma_of(c["updates"]),
                           converged=monitor.converged_at,
                           env_steps_per_s=c["ep_frames"] / max(c["ep_env_s"], 1e-9),
                           updates_per_s=ep_updates / ep_update_s if ep_update_s else None,
                           **losses)
                row["return"] = c["ep_return"] / n_agents(cfg)
                row["terminated"] = int(m["terminated"])
                lg = cfg.logger
                if lg.validation_every_episodes and ep % lg.validation_every_episodes == 0:
                    v = validate(numpy_actor(learner.actor, cfg))
                    row.update({f"val_{k}": v[k] for k in ("ARPT", "SDR_Mbps", "EC_W", "SSN",
                                                           "usv_reward") if k in v})
                    score = v[lg.validation_metric]
                    if score > c["best"]:
                        c["best"], c["best_episode"] = score, ep
                        export_actor(learner.actor, cfg, os.path.join(lg.output_dir,
                                     "best_actor.npz"), episode=ep, validation=v)
                        checkpoint("best.pt")
                logger.log(row)
                bar.update(1)
                bar.set_postfix(ret=f"{row['return']:.0f}", SDR=f"{m['SDR_Mbps']:.2f}",
                                SSN=m["SSN"], refresh=False)
                ep_updates, ep_update_s, ep_losses = 0, 0.0, []
                c["ep_return"], c["ep_env_s"], c["ep_frames"] = 0.0, 0.0, 0
                if ep % cfg.logger.checkpoint_every_episodes == 0 or done():
                    checkpoint("last.pt")
                if cfg.logger.stop_on_convergence and monitor.converged_at is not None:
                    break
            if cfg.logger.stop_on_convergence and monitor.converged_at is not None:
                break
        # pay the updates still owed for the last chunk (for the exported actor); last.pt
        # keeps them owed, so that a resumed run replays exactly what this one would have done
        k = int(c["owed"])
        t0 = time.perf_counter()
        for _ in range(k):
            learner.update(sample())
            c["updates"] += 1
        c["owed"] -= k
        c["learn_s"] += time.perf_counter() - t0
        c["wall_s"] = time.perf_counter() - t_start
        export_actor(learner.actor, cfg, os.path.join(cfg.logger.output_dir, "actor.npz"),
                     episodes=c["episodes"], frames=c["frames"])
        if video:
            filmed = film_eval_video(cfg, numpy_actor(learner.actor, cfg), c["episodes"], logger)
    finally:
        bar.close()
        collector.close()
        logger.close()
    summary = dict(algorithm=cfg.algorithm, episodes=c["episodes"], frames=c["frames"],
                   updates=c["updates"], wall_s=c["wall_s"], converged_at=monitor.converged_at,
                   best_validation=c["best"], best_episode=c["best_episode"],
                   losses=c["last_losses"], learn_s=c["learn_s"],
                   updates_per_s=c["updates"] / c["learn_s"] if c["learn_s"] else None,
                   learning_frames=c["learning_frames"],
                   learning_wall_s=c["learning_wall_s"],
                   steps_per_s_learning=(c["learning_frames"] / c["learning_wall_s"]
                                         if c["learning_wall_s"] else None),
                   loop_phases=phases.summary())
    from usvauv_mj.safeio import atomic_write_text

    atomic_write_text(os.path.join(cfg.logger.output_dir, "summary.json"),  # JSON: no ±inf
                      json.dumps(json_safe(summary), indent=2, allow_nan=False))
    summary["outputs"] = outputs_line(cfg, logger, filmed)  # the command's last line
    return summary


def _mean_losses(items: list) -> dict:
    if not items:
        return {}
    out = {}
    for k in items[0]:
        v = np.array([float(i[k]) for i in items])
        v = v[np.isfinite(v)]  # e.g. no actor update yet in TD3's first critic step
        out[k] = float(v.mean()) if v.size else float("nan")
    return out
