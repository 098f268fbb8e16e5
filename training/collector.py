"""Collection: plays the TorchRL env with a NumPy copy of the actor, in-process or in a
second process; chunks never cross an episode end, so episode ends are clean checkpoint
points. Exploration schedule (paper Table II): sigma = max(floor, sigma0 · decay^updates)."""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np
import torch

from usvauv_mj.td3_policy import NumpyActor
from usvauv_mj.threads import set_torch_threads

from .config import Config, EnvConfig
from .envs import hide_no_display_warning, make_env

__all__ = ["Collector", "make_collector", "make_exploration"]


def make_exploration(cfg: Config):
    e = cfg.exploration

    def sigma(updates: int) -> float:
        return max(e.sigma_min, e.sigma_init * e.sigma_decay ** updates)

    return sigma


class _Collector:
    """In-process collector; the same object runs inside the worker process."""

    def __init__(self, env_cfg: EnvConfig, seed: int, stochastic_actor: bool) -> None:
        set_torch_threads(1)  # settled: the environment keeps it
        self.env = make_env(env_cfg, seed)
        self.env.set_seed(seed)
        self.noise = np.random.default_rng(seed + 7)
        self.stochastic = stochastic_actor
        self.td = None  # current TensorDict; None: reset at the next step
        self.episode_step = 0

    def collect(self, weights, head, n_steps: int, sigma: float, random_actions: bool):
        actor = NumpyActor(weights, head=head, meta={"shared": len(weights[0][0]) == 1})
        env, n = self.env, self.env.n_agents
        obs_l, act_l, rew_l, nxt_l, term_l, serv_l = [], [], [], [], [], []
        episodes = []
        t0 = time.perf_counter()
        for _ in range(n_steps):
            if self.td is None:
                self.td = env.reset()
                self.episode_step = 0
            s = self.td["agents", "observation"].numpy()
            if random_actions:
                a = self.noise.uniform(-1.0, 1.0, size=(n, 2))
            elif self.stochastic:
                a = actor.sample(s, self.noise)
            else:
                a = actor(s) + sigma * self.noise.standard_normal((n, 2))
            a = np.clip(a, -1.0, 1.0).astype(np.float32)
            self.td["agents", "action"] = torch.from_numpy(a)
            # EnvBase._step directly: the public step() adds ~0.8 ms of key/spec bookkeeping
            # per call here (~14 % of an env step); the data are the same (check_env_specs)
            nxt = env._step(self.td)
            obs_l.append(s)
            act_l.append(a)
            rew_l.append(nxt["agents", "reward"].numpy()[:, 0])
            nxt_l.append(nxt["agents", "observation"].numpy())
            term_l.append(bool(nxt["terminated"]))
            serv_l.append(self.td["agents", "servicing"].numpy()[:, 0])
            self.episode_step += 1
            if bool(nxt["done"]):
                m = dict(env.task.episode_metrics())
                m["failure"] = env.task.failure
                m["terminated"] = bool(nxt["terminated"])
                episodes.append(m)
                self.td = None
                break
            self.td = nxt
        return dict(obs=np.asarray(obs_l), act=np.asarray(act_l), rew=np.asarray(rew_l),
                    next_obs=np.asarray(nxt_l), terminated=np.asarray(term_l),
                    servicing=np.asarray(serv_l), episodes=episodes,
                    seconds=time.perf_counter() - t0)

    def get_state(self) -> dict:
        if self.td is not None:
            raise RuntimeError("collector state is only taken between episodes")
        return dict(task_random=self.env.task.random.get_state(),
                    noise=self.noise.bit_generator.state)

    def set_state(self, state: dict) -> None:
        self.env.task.random.set_state(state["task_random"])
        self.noise.bit_generator.state = state["noise"]
        self.td = None


def _worker(conn, env_cfg, seed, stochastic):
    import signal

    hide_no_display_warning()  # a spawned process starts with the default warning filters
    # Ctrl-C reaches the whole process group: the learner handles it and closes this worker
    # (which would otherwise die in recv() with a traceback of its own)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        os.nice(int(os.environ.get("USVAUV_COLLECTOR_NICE", "0")))
    except OSError:
        pass
    try:
        col = _Collector(env_cfg, seed, stochastic)
    except Exception as exc:  # noqa: BLE001 - reported to the learner, which exits cleanly
        conn.send(("error", _worker_error(exc, "starting the environment")))
        return
    conn.send(("ready", None))
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):  # the learner is gone
            return
        try:
            if cmd == "collect":
                res = col.collect(*arg)
            elif cmd == "get_state":
                res = col.get_state()
            elif cmd == "set_state":
                res = col.set_state(arg)
            elif cmd == "close":
                conn.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {cmd!r}")
            conn.send(("ok", res))
        except Exception as exc:  # report to the learner rather than hang it
            conn.send(("error", _worker_error(exc, f"running {cmd!r}")))


def _worker_error(exc: BaseException, doing: str) -> str:
    """One line for the user; the traceback too with ``USVAUV_MJ_DEBUG=1``."""
    msg = f"{type(exc).__name__} while {doing}: {exc}"
    if os.environ.get("USVAUV_MJ_DEBUG"):
        import traceback

        msg += "\n" + traceback.format_exc()
    return msg


class Collector:
    """``start(actor, n, sigma, random_actions)`` then ``wait()`` -> batch dict.

    Asynchronous: the environment steps in a spawned worker process while the caller learns
    between ``start`` and ``wait``. Synchronous: ``start`` collects, ``wait`` returns it.
    """

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.head = "tanh_gaussian" if cfg.algorithm == "sac" else "tanh"
        stochastic = cfg.algorithm == "sac"
        self.async_ = cfg.collector.async_collection
        seed = cfg.collector.seed
        if self.async_:
            ctx = mp.get_context("spawn")
            self.conn, child = ctx.Pipe()
            self.proc = ctx.Process(target=_worker, args=(child, cfg.env, seed, stochastic),
                                    daemon=True)
            self.proc.start()
            try:
                self._recv()
            except BaseException:
                self.close()
                raise
        else:
            self.local = _Collector(cfg.env, seed, stochastic)
        self._result = None

    def _recv(self):
        try:
            status, res = self.conn.recv()
        except (EOFError, OSError):
            self.proc.join(timeout=5)
            code = self.proc.exitcode
            how = (f"was killed by signal {-code}" if code is not None and code < 0
                   else f"exited with status {code}" if code is not None else "stopped answering")
            raise RuntimeError(f"the collector process {how} (out of memory?); the run can "
                               "continue from its last checkpoint with --resume") from None
        if status == "error":
            raise RuntimeError(f"the collector process failed: {res}")
        return res

    def _send(self, msg) -> None:
        try:
            self.conn.send(msg)
        except (BrokenPipeError, EOFError, OSError):
            self._recv()  # raises with the worker's exit status
            raise

    def _call(self, cmd, arg=None):
        if self.async_:
            self._send((cmd, arg))
            return self._recv()
        return getattr(self.local, cmd)(*(() if arg is None else (arg,)))

    def start(self, actor: NumpyActor, n_steps: int, sigma: float, random_actions: bool):
        arg = (actor.weights, self.head, n_steps, sigma, random_actions)
        if self.async_:
            self._send(("collect", arg))
        else:
            self._result = self.local.collect(*arg)

    def wait(self) -> dict:
        if self.async_:
            return self._recv()
        res, self._result = self._result, None
        return res

    def get_state(self) -> dict:
        return self._call("get_state")

    def set_state(self, state: dict) -> None:
        self._call("set_state", state)

    def close(self) -> None:
        if self.async_ and self.proc.is_alive():
            try:
                self.conn.send(("close", None))
                self.conn.recv()
            except (OSError, EOFError):
                pass
            self.proc.join(timeout=5)
            if self.proc.is_alive():
                self.proc.terminate()


def make_collector(cfg: Config) -> Collector:
    return Collector(cfg)
