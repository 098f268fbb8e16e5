"""Training throughput of TD3 with the paper's settings (N = 2, ``extreme``, FIM planner).

    python -m training.bench_train [--frames 2000] [--rounds 3] [--sync]

In each of ``--rounds`` rounds (every figure is then the median of its per-round values, so
that a shared machine's drift hits the loop and its baselines alike), runs the real ``td3.py``
loop for 1280 warm-up transitions plus ``--frames`` learning steps
(one update per step), and times in the same run, in isolation:

- the environment as the collector steps it (``step_arrays``, random actions), and the bare
  physics of the same scene (``mujoco.mj_step`` over the substeps of a control step, timed
  as ``usvauv-mj bench env`` does), before and after the loop (their mean is used);
- the update (batch 64, sampling included; wall and CPU time of the thread, which a loaded
  machine's time slicing does not inflate) against its baselines, in alternating rounds
  (median of the per-round ratios): the previous update (``training.reference.ReferenceTD3``,
  plain autograd), the first written-out update (``training.reference.WrittenOutTD3``, the
  same arithmetic bit for bit, the parameter views re-made on every call, sampled by
  advanced indexing as the buffer did then) and the update's batched products alone (the
  same ``bmm`` / ``baddbmm`` calls, shapes and layouts, back to back: what the update would
  cost with no other op); 3 rounds before the loop and 3 after.

Prints a summary and, as its last line, JSON with ``steps_per_s`` (environment steps per
second with learning, the rate that sets the wall time) and
``projected_minutes_paper_protocol`` (450 episodes x 1000 steps at that rate, validation
excluded), the loop against the bare-physics rate (``loop_over_bare_physics``; the target is
>= 0.5) and against the slower of its two parts alone (``loop_over_floor``: 1.0 = the
two processes overlap perfectly), and what the loop would reach with the environment at
its target of 2 x the bare physics (``loop_steps_per_s_at_env_target``).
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
import statistics
import tempfile
import time

import numpy as np
import torch

from usvauv_mj.threads import set_torch_threads

from . import td3
from .cli import make_config
from .collector import Collector, thread_settings
from .config import Config, n_members
from .envs import hide_no_display_warning, make_env
from .envs import obs_dim as obs_width
from .networks import actor_weights
from .reference import ReferenceTD3, WrittenOutTD3
from .replay import fold_agents, make_replay_buffer

PAPER_FRAMES = 450 * 1000
ENV_TARGET_OVER_PHYSICS = 2.0
"""The target of ``usvauv-mj bench env``: a full step in at most 2 x the bare physics (N = 2)."""


def _learner_and_sampler(cfg: Config, learner_cls, indexed: bool = False):
    """A learner and a sampler over a replay buffer of random transitions; ``indexed``: the
    buffer's previous gather, advanced indexing (``x[:, idx]``: the same rows from the same
    generator stream as ``ReplayBuffer.sample``'s ``index_select``)."""
    obs_dim = obs_width(cfg.env)
    torch.manual_seed(0)
    learner = learner_cls(cfg, obs_dim)
    buf = make_replay_buffer(cfg, obs_dim)
    rng = np.random.default_rng(0)
    t, n = 4000, cfg.env.n_auvs
    buf.extend(rng.standard_normal((t, n, obs_dim)), rng.uniform(-1, 1, (t, n, 2)),
               -100 * rng.random((t, n)), rng.standard_normal((t, n, obs_dim)),
               rng.random(t) < 0.01)

    def sample():
        if indexed:
            idx = torch.randint(0, buf.size, (cfg.replay_buffer.batch_size,), generator=buf.gen)
            batch = (buf.obs[:, idx], buf.act[:, idx], buf.rew[:, idx], buf.next_obs[:, idx],
                     buf.not_done[:, idx])
        else:
            batch = buf.sample(cfg.replay_buffer.batch_size)
        return fold_agents(batch) if cfg.network.shared else batch

    return learner, sample


def _recorded_products(learner, sample) -> list:
    """The batched products (``torch.bmm`` / ``torch.baddbmm``) of two updates (TD3: one
    critic-only, one with the actor step), with their operands' shapes and strides."""
    calls = []
    real = {"bmm": torch.bmm, "baddbmm": torch.baddbmm}

    def recorder(name):
        def call(*args, **kwargs):
            calls.append((name, [(a.shape, a.stride()) for a in args]))
            return real[name](*args, **kwargs)
        return call

    torch.bmm, torch.baddbmm = recorder("bmm"), recorder("baddbmm")
    try:
        for _ in range(2):
            learner.update(sample())
    finally:
        torch.bmm, torch.baddbmm = real["bmm"], real["baddbmm"]
    ops = []
    for name, operands in calls:
        args = [torch.empty_strided(shape, stride).normal_() for shape, stride in operands]
        ops.append((real[name], args))
    return ops


class UpdateBench:
    """The update alone (sampling included) against the previous update, the first
    written-out update and its batched products alone, in alternating rounds of ``n``
    updates; :meth:`rounds` may be called before and after the training loop,
    :meth:`result` takes the medians of all."""

    def __init__(self, cfg: Config, n: int = 100) -> None:
        set_torch_threads(cfg.optim.num_threads)
        self.n = n
        self.new = _learner_and_sampler(cfg, td3.TD3)
        self.ref = _learner_and_sampler(cfg, ReferenceTD3)
        self.written = _learner_and_sampler(cfg, WrittenOutTD3, indexed=True)
        self.ops = _recorded_products(*_learner_and_sampler(cfg, td3.TD3))
        self.ms: dict[str, list] = {"new": [], "ref": [], "written": [], "written_cpu": [],
                                    "products": [], "cpu": [], "narrow": [], "narrow_t": []}
        # a critic's last layer, (2N, B, 128) @ (2N, 128, 1), as one bmm and transposed
        e, hid = 2 * n_members(cfg), cfg.network.critic_hidden[-1]
        self.narrow = (torch.randn(e, cfg.replay_buffer.batch_size, hid), torch.randn(e, hid, 1))
        for learner, sample in (self.new, self.ref, self.written):
            self._run(learner, sample)  # warm-up (the first steps build the optimisers' state)
        self._products()

    def _run(self, learner, sample) -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(self.n):
            learner.update(sample())
        return ((time.perf_counter() - t0) / self.n * 1e3,
                (time.thread_time() - c0) / self.n * 1e3)

    def _products(self) -> float:
        pairs = self.n // 2
        t0 = time.perf_counter()
        for _ in range(pairs):
            for f, args in self.ops:
                f(*args)
        return (time.perf_counter() - t0) / (2 * pairs) * 1e3

    def _narrow(self) -> tuple[float, float]:
        x, w = self.narrow
        out = []
        for f in (lambda: torch.bmm(x, w), lambda: torch.bmm(w.mT, x.mT).mT):
            t0 = time.perf_counter()
            for _ in range(200):
                f()
            out.append((time.perf_counter() - t0) / 200 * 1e6)
        return out[0], out[1]

    def rounds(self, k: int) -> None:
        for _ in range(k):
            plain, transposed = self._narrow()
            self.ms["narrow"].append(plain)
            self.ms["narrow_t"].append(transposed)
            wall, cpu = self._run(*self.new)
            self.ms["new"].append(wall)
            self.ms["cpu"].append(cpu)
            self.ms["ref"].append(self._run(*self.ref)[0])
            wall, cpu = self._run(*self.written)
            self.ms["written"].append(wall)
            self.ms["written_cpu"].append(cpu)
            self.ms["products"].append(self._products())

    def result(self) -> dict:
        ms, med = self.ms, statistics.median
        new_ms = med(ms["new"])
        return dict(ms_per_update=new_ms, updates_per_s=1e3 / new_ms,
                    cpu_ms_per_update=med(ms["cpu"]),
                    reference_ms_per_update=med(ms["ref"]),
                    update_over_reference=med(a / b for a, b in zip(ms["new"], ms["ref"],
                                                                    strict=True)),
                    written_out_ms_per_update=med(ms["written"]),
                    written_out_cpu_ms_per_update=med(ms["written_cpu"]),
                    update_over_written_out=med(a / b for a, b in zip(
                        ms["new"], ms["written"], strict=True)),
                    cpu_update_over_written_out=med(a / b for a, b in zip(
                        ms["cpu"], ms["written_cpu"], strict=True)),
                    products_ms_per_update=med(ms["products"]),
                    update_over_products=med(a / b for a, b in zip(ms["new"], ms["products"],
                                                                   strict=True)),
                    products_per_update=len(self.ops) / 2,  # averaged over policy delay 2
                    narrow_product_us=med(ms["narrow"]),
                    narrow_product_transposed_us=med(ms["narrow_t"]),
                    rounds=len(ms["new"]))


class ConcurrentBench:
    """The loop's two parts at once but not in step: the collector's process steps the
    environment (chunks of ``n`` steps with a fixed actor, as in the loop) while this process
    runs updates back to back until the chunk is in. Each part's rate with the other one
    running bounds the loop on the machine as it is at that moment (two busy processes on
    its cores, whatever else runs there); the loop's share of that bound is what its own
    hand-off costs. :meth:`rounds` before and after the loop, :meth:`result` the medians."""

    def __init__(self, cfg: Config, n: int = 200) -> None:
        set_torch_threads(cfg.optim.num_threads)
        self.n = n
        self.learner, self.sample = _learner_and_sampler(cfg, td3.TD3)
        self.weights = actor_weights(self.learner.actor)
        self.collector = Collector(cfg)
        self.ms: dict[str, list] = {"env": [], "env_cpu": [], "upd": [], "upd_cpu": []}
        self.collector.start(self.weights, 20, 0.1)  # warm-up: the first steps of a reset
        for _ in range(20):
            self.learner.update(self.sample())
        self.collector.wait()

    def rounds(self, k: int) -> None:
        for _ in range(k):
            self.collector.start(self.weights, self.n, 0.1)
            t0, c0, updates = time.perf_counter(), time.thread_time(), 0
            while not self.collector.ready():
                self.learner.update(self.sample())
                updates += 1
            wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
            batch = self.collector.wait()
            steps = len(batch["obs"])
            self.ms["env"].append(batch["seconds"] / steps * 1e3)
            self.ms["env_cpu"].append(batch["cpu_seconds"] / steps * 1e3)
            self.ms["upd"].append(wall / max(updates, 1) * 1e3)
            self.ms["upd_cpu"].append(cpu / max(updates, 1) * 1e3)

    def result(self) -> dict:
        med = statistics.median
        return dict(env_ms=med(self.ms["env"]), env_cpu_ms=med(self.ms["env_cpu"]),
                    update_ms=med(self.ms["upd"]), update_cpu_ms=med(self.ms["upd_cpu"]),
                    collector_threads=self.collector.thread_settings())

    def close(self) -> None:
        self.collector.close()


def bench_update(cfg: Config, rounds: int = 6, n: int = 100) -> dict:
    """:class:`UpdateBench`: ``rounds`` alternating rounds of ``n`` updates."""
    bench = UpdateBench(cfg, n)
    bench.rounds(rounds)
    return bench.result()


def bench_env(cfg: Config, rounds: int = 3, n: int = 100) -> dict:
    """Steps per second of the environment as the collector steps it (``step_arrays``, random
    actions), against its TorchRL ``_step`` with a TensorDict per step (what the collector
    did before) in alternating rounds of ``n`` steps of the same episode; and the bare
    physics of the same scene per control step, timed as ``usvauv-mj bench env`` does:
    ``mujoco.mj_step`` over the control step's substeps (median of 5 x 20 steps)."""
    import mujoco
    from tensordict import TensorDict

    from usvauv_mj.apps.bench.timing import timed

    env = make_env(cfg.env, seed=0)
    env.reset_arrays()
    rng = np.random.default_rng(0)
    k = env.n_agents

    cpu = []

    def arrays() -> float:
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(n):
            if env.step_arrays(rng.uniform(-1, 1, (k, 2)))[3]:
                env.reset_arrays()
        cpu.append(time.thread_time() - c0)
        return time.perf_counter() - t0

    def tensordicts() -> float:
        td = TensorDict({"agents": TensorDict({}, batch_size=[k])}, batch_size=[])
        t0 = time.perf_counter()
        for _ in range(n):
            td["agents", "action"] = torch.as_tensor(rng.uniform(-1, 1, (k, 2)),
                                                     dtype=torch.float32)
            td = env._step(td)
            if bool(td["done"]):
                env.reset_arrays()
        return time.perf_counter() - t0

    t_arr, t_td = [], []
    for _ in range(rounds):
        t_arr.append(arrays())
        t_td.append(tensordicts())
    physics = env.dm_env.physics
    m, d = physics.model.ptr, physics.data.ptr
    sub = int(round(env.task.config.control_timestep_s / m.opt.timestep))
    bare_ms = timed(lambda: mujoco.mj_step(m, d, nstep=sub * 20), 5) / 20 * 1e3
    env.close()
    return dict(env_steps_per_s=rounds * n / sum(t_arr),
                env_cpu_ms_per_step=sum(cpu) / (rounds * n) * 1e3,
                torchrl_env_steps_per_s=rounds * n / sum(t_td),
                tensordict_ms_per_step=statistics.median(
                    (b - a) / n * 1e3 for a, b in zip(t_arr, t_td, strict=True)),
                bare_physics_ms_per_step=bare_ms, bare_physics_steps_per_s=1e3 / bare_ms)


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
    p.add_argument("--rounds", type=int, default=3,
                   help="rounds of (parts alone, loop, parts alone); every figure is the "
                        "median of its per-round values (default 3)")
    a = p.parse_args(argv)
    if a.rounds < 1:
        p.error(f"--rounds {a.rounds}: expected an integer >= 1")
    hide_no_display_warning()
    results = [_round(a) for _ in range(a.rounds)]
    res = {k: (float(np.median([r[k] for r in results]))
               if isinstance(v, int | float) and not isinstance(v, bool) else v)
           for k, v in results[0].items()}
    for k in ("env_steps_per_s_alone_before_after", "bare_physics_ms_before_after"):
        res[k] = [r[k] for r in results]
    res["rounds"] = a.rounds
    res["loop_over_bare_physics_per_round"] = [r["loop_over_bare_physics"] for r in results]
    res["cpu_count"], res["load_avg_1min"] = os.cpu_count(), round(os.getloadavg()[0], 2)
    if a.rounds > 1:
        print(f"median of {a.rounds} rounds: loop {res['steps_per_s']:.0f} steps/s = "
              f"{res['loop_over_bare_physics']:.2f} of the bare physics (per round: "
              + ", ".join(f"{x:.2f}" for x in res["loop_over_bare_physics_per_round"])
              + f"; target 0.5); update {res['ms_per_update']:.2f} ms "
              f"({res['update_over_reference']:.2f} of the previous update, "
              f"{res['update_over_written_out']:.2f} of the first written-out one); env alone "
              f"{res['env_over_bare_physics']:.2f} x the bare physics; the paper protocol "
              f"projected at {res['projected_minutes_paper_protocol']:.1f} min")
    print(json.dumps(res))
    return res


def _round(a) -> dict:
    """One round: the parts alone, the real training loop, the parts alone again."""
    with tempfile.TemporaryDirectory() as out:
        argv_train = _train_argv(a, out)
        cfg, _ = make_config("td3", argv_train)
        m = _measure_round(cfg, argv_train)
    q = _round_rates(m)
    res = _round_result(a, cfg, m, q)
    _print_round(res, m, q)
    return res


def _train_argv(a, out: str) -> list[str]:
    """The training command line of a round: ``--frames`` past the learning start, into the
    temporary folder ``out``, no validation, checkpoints or TensorBoard."""
    argv_train = ["--n-auvs", str(a.n_auvs), "--sea", str(a.sea), "--planner", "fim",
                  "--frames", str(1280 + a.frames), "--output-dir", out,
                  "--validate-every", "0", "--checkpoint-every", "1000", "--no-progress",
                  "--set", "logger.tensorboard=false"] + (["--sync"] if a.sync else [])
    return argv_train + (["--config", a.config] if a.config else []) + [
        x for kv in a.set for x in ("--set", kv)]


def _measure_round(cfg: Config, argv_train: list[str]) -> dict:
    """The round's measurements: the environment and the update alone before (``env_before``)
    and after (``env_after``) the training loop, the loop's summary (``s``), the update's
    pooled rounds (``upd``) and, with asynchronous collection, both parts at once
    (``conc``, else None)."""
    # the parts alone before and after the loop (a shared machine's load drifts): the
    # environment and the bare physics as the mean of the two, the update's rounds pooled
    env_before = bench_env(cfg)
    upd_bench = UpdateBench(cfg)
    upd_bench.rounds(3)
    both = ConcurrentBench(cfg) if cfg.collector.async_collection else None
    conc = None
    try:
        if both:
            both.rounds(2)
        s = td3.main(argv_train)
        if both:
            both.rounds(2)
            conc = both.result()
    finally:
        if both:
            both.close()
    upd_bench.rounds(3)
    env_after = bench_env(cfg)
    upd = upd_bench.result()
    return dict(env_before=env_before, env_after=env_after, s=s, upd=upd, conc=conc)


def _round_rates(m: dict) -> dict:
    """The rates a round's figures derive from: the environment (mean of before and after),
    the loop's, the update's, the bare physics', the slower part's (``floor``) and the
    loop's at the environment target (``at_target``)."""
    env = {k: (m["env_before"][k] + m["env_after"][k]) / 2 for k in m["env_before"]}
    steps_per_s = m["s"]["steps_per_s_learning"]
    env_rate, upd_rate = env["env_steps_per_s"], m["upd"]["updates_per_s"]
    bare_rate = env["bare_physics_steps_per_s"]
    floor = min(env_rate, upd_rate)
    efficiency = steps_per_s / floor
    env_target = bare_rate / ENV_TARGET_OVER_PHYSICS
    # the loop's measured share of its bound, capped at 1 (above 1 is the noise of timing
    # the parts and the loop at different moments of a shared machine)
    at_target = min(efficiency, 1.0) * min(env_target, upd_rate)
    return dict(env=env, steps_per_s=steps_per_s, env_rate=env_rate, upd_rate=upd_rate,
                bare_rate=bare_rate, floor=floor, efficiency=efficiency,
                env_target=env_target, at_target=at_target)


def _round_result(a, cfg: Config, m: dict, q: dict) -> dict:
    """The round's figures (the JSON of ``main``), rounded."""
    s, upd, env, ph = m["s"], m["upd"], q["env"], m["s"]["loop_phases"]
    env_before, env_after, conc = m["env_before"], m["env_after"], m["conc"]
    steps_per_s, env_rate, upd_rate = q["steps_per_s"], q["env_rate"], q["upd_rate"]
    bare_rate, floor, efficiency = q["bare_rate"], q["floor"], q["efficiency"]
    at_target = q["at_target"]
    res = dict(
        algorithm="td3", n_auvs=a.n_auvs, sea=a.sea, async_collection=not a.sync,
        config=a.config or "paper", shared=cfg.network.shared,
        learning_frames=s["learning_frames"], learning_wall_s=round(s["learning_wall_s"], 2),
        steps_per_s=round(steps_per_s, 1),
        updates_per_s_in_loop=round(s["updates_per_s"], 1),
        env_steps_per_s_alone=round(env_rate, 1), updates_per_s_alone=round(upd_rate, 1),
        env_steps_per_s_alone_before_after=[round(env_before["env_steps_per_s"], 1),
                                            round(env_after["env_steps_per_s"], 1)],
        bare_physics_ms_before_after=[round(env_before["bare_physics_ms_per_step"], 3),
                                      round(env_after["bare_physics_ms_per_step"], 3)],
        ms_per_update=round(upd["ms_per_update"], 3),
        cpu_ms_per_update=round(upd["cpu_ms_per_update"], 3),
        reference_ms_per_update=round(upd["reference_ms_per_update"], 3),
        update_over_reference=round(upd["update_over_reference"], 3),
        written_out_ms_per_update=round(upd["written_out_ms_per_update"], 3),
        written_out_cpu_ms_per_update=round(upd["written_out_cpu_ms_per_update"], 3),
        update_over_written_out=round(upd["update_over_written_out"], 3),
        cpu_update_over_written_out=round(upd["cpu_update_over_written_out"], 3),
        products_ms_per_update=round(upd["products_ms_per_update"], 3),
        update_over_products=round(upd["update_over_products"], 2),
        products_per_update=upd["products_per_update"], update_rounds=upd["rounds"],
        narrow_product_us=round(upd["narrow_product_us"], 1),
        narrow_product_transposed_us=round(upd["narrow_product_transposed_us"], 1),
        torchrl_env_steps_per_s=round(env["torchrl_env_steps_per_s"], 1),
        tensordict_ms_per_step=round(env["tensordict_ms_per_step"], 3),
        bare_physics_ms_per_step=round(env["bare_physics_ms_per_step"], 3),
        bare_physics_steps_per_s=round(bare_rate, 1),
        loop_over_bare_physics=round(steps_per_s / bare_rate, 3),
        env_over_bare_physics=round(bare_rate / env_rate, 2),
        projected_minutes_paper_protocol=round(PAPER_FRAMES / steps_per_s / 60.0, 1),
        floor_minutes_paper_protocol=round(PAPER_FRAMES / floor / 60.0, 1),
        loop_over_floor=round(efficiency, 2),
        loop_steps_per_s_at_env_target=round(at_target, 1),
        loop_over_bare_physics_at_env_target=round(at_target / bare_rate, 3),
        projected_minutes_at_env_target=round(PAPER_FRAMES / at_target / 60.0, 1),
        env_cpu_ms_per_step_alone=round(env["env_cpu_ms_per_step"], 3),
        loop_env_ms_per_step=round(ph["env_ms"], 3),
        loop_env_cpu_ms_per_step=round(ph["env_cpu_ms"], 3),
        loop_update_ms=round(ph["update_ms"], 3),
        loop_update_cpu_ms=round(ph["update_cpu_ms"], 3),
        loop_wait_ms_per_step=round(ph["wait_ms"], 3),
        loop_other_ms_per_step=round(ph["other_ms"], 3),
        loop_collector_idle_ms_per_step=round(ph["idle_ms"], 3),
        learner_threads=thread_settings(),
    )
    if conc is not None:
        conc_floor = 1e3 / max(conc["env_ms"], conc["update_ms"])
        res.update(both_env_ms_per_step=round(conc["env_ms"], 3),
                   both_env_cpu_ms_per_step=round(conc["env_cpu_ms"], 3),
                   both_update_ms=round(conc["update_ms"], 3),
                   both_update_cpu_ms=round(conc["update_cpu_ms"], 3),
                   both_floor_steps_per_s=round(conc_floor, 1),
                   loop_over_both_floor=round(steps_per_s / conc_floor, 2),
                   both_floor_over_bare_physics=round(conc_floor / bare_rate, 3),
                   collector_threads=conc["collector_threads"])
    return res


def _print_round(res: dict, m: dict, q: dict) -> None:
    """The round's figures in words: the parts alone, the loop, its bounds."""
    upd, env, ph, both = m["upd"], q["env"], m["s"]["loop_phases"], m["conc"]
    env_before, env_after = m["env_before"], m["env_after"]
    steps_per_s, env_rate, upd_rate = q["steps_per_s"], q["env_rate"], q["upd_rate"]
    bare_rate, floor = q["bare_rate"], q["floor"]
    env_target, at_target = q["env_target"], q["at_target"]
    print(f"env alone {env_rate:.0f} steps/s (before / after the loop: "
          f"{env_before['env_steps_per_s']:.0f} / {env_after['env_steps_per_s']:.0f}; "
          f"{res['env_over_bare_physics']:.2f} x the bare physics), update alone "
          f"{upd_rate:.0f}/s ({res['ms_per_update']:.2f} ms); training loop "
          f"{steps_per_s:.0f} steps/s (+1 update each) -> 450 x 1000 steps in "
          f"{res['projected_minutes_paper_protocol']:.0f} min")
    print(f"update: {res['ms_per_update']:.3f} ms ({res['cpu_ms_per_update']:.3f} ms of CPU "
          f"time) against {res['reference_ms_per_update']:.3f} ms for the previous update "
          f"(ratio {res['update_over_reference']:.2f}, alternating rounds), "
          f"{res['written_out_ms_per_update']:.3f} ms "
          f"({res['written_out_cpu_ms_per_update']:.3f} ms of CPU) for the first written-out "
          f"update (the same arithmetic; ratio {res['update_over_written_out']:.2f}, of CPU "
          f"time {res['cpu_update_over_written_out']:.2f}) and "
          f"{res['products_ms_per_update']:.3f} ms for its "
          f"{upd['products_per_update']:.1f} batched products alone (ratio "
          f"{res['update_over_products']:.2f})")
    print(f"the collector's NumPy step against the TorchRL step with TensorDicts: "
          f"{env_rate:.0f} vs {env['torchrl_env_steps_per_s']:.0f} steps/s "
          f"({res['tensordict_ms_per_step']:.3f} ms of TensorDicts per step, alternating "
          f"rounds); a critic's last layer as one bmm {res['narrow_product_us']:.1f} µs, "
          f"transposed {res['narrow_product_transposed_us']:.1f} µs")
    print(f"bare physics (MuJoCo of the same scene, per control step, before / after the loop: "
          f"{env_before['bare_physics_ms_per_step']:.3f} / "
          f"{env_after['bare_physics_ms_per_step']:.3f} ms): "
          f"{res['bare_physics_ms_per_step']:.3f} ms = {bare_rate:.0f} steps/s; the loop runs at "
          f"{res['loop_over_bare_physics']:.2f} of it (target: 0.5)")
    slower = "env" if env_rate <= upd_rate else "update"
    print(f"baseline: the slower part alone ({slower}) bounds the loop at "
          f"{floor:.0f} steps/s -> {res['floor_minutes_paper_protocol']:.0f} min "
          f"at best; the loop reaches {res['loop_over_floor']:.2f} of it")
    print(f"in the loop, per step: the collector's env {ph['env_ms']:.3f} ms "
          f"({ph['env_cpu_ms']:.3f} ms of CPU; alone {res['env_cpu_ms_per_step_alone']:.3f}), "
          f"the update {ph['update_ms']:.3f} ms ({ph['update_cpu_ms']:.3f} ms of CPU; alone "
          f"{res['cpu_ms_per_update']:.3f}); the learner waited {ph['wait_ms']:.3f} ms for the "
          f"collector and stored / handed out chunks for {ph['other_ms']:.3f} ms, the "
          f"collector waited {ph['idle_ms']:.3f} ms between chunks")
    if both is not None:
        print(f"both parts at once, not in step (before / after the loop): env "
              f"{res['both_env_ms_per_step']:.3f} ms per step "
              f"({res['both_env_cpu_ms_per_step']:.3f} ms of CPU), update "
              f"{res['both_update_ms']:.3f} ms ({res['both_update_cpu_ms']:.3f} ms of CPU) -> "
              f"they bound the loop at {res['both_floor_steps_per_s']:.0f} steps/s = "
              f"{res['both_floor_over_bare_physics']:.2f} of the bare physics; the loop "
              f"reaches {res['loop_over_both_floor']:.2f} of it")
        print(f"threads: learner {_threads_text(res['learner_threads'])}; collector "
              f"{_threads_text(res['collector_threads'])}")
    print(f"with the env at 2 x the bare physics ({env_target:.0f} steps/s) the loop would run "
          f"at ~{at_target:.0f} steps/s = {res['loop_over_bare_physics_at_env_target']:.2f} of "
          f"the bare physics -> {res['projected_minutes_at_env_target']:.0f} min")


def _threads_text(t: dict) -> str:
    pools = ", ".join(f"{k} {v}" for k, v in sorted(t["pools"].items()))
    return (f"torch {t['torch_threads']} (inter-op {t['torch_interop_threads']})"
            + (f", {pools}" if pools else ""))


if __name__ == "__main__":
    main()
