"""Collection: plays the TorchRL env (through its NumPy interface, ``step_arrays``) with a
NumPy copy of the actor, in-process or in a second process, into preallocated arrays; chunks
never cross an episode end, so episode ends are clean checkpoint points. Exploration schedule
(paper Table II): sigma = max(floor, sigma0 · decay^updates)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
import time

import numpy as np

from usvauv_mj.policies.actors import NumpyActor
from usvauv_mj.threads import set_torch_threads

from .config import Config, EnvConfig
from .envs import hide_no_display_warning, make_env

__all__ = ["Collector", "make_collector", "make_exploration", "WORKER_THREADS_ENV",
           "thread_settings"]

WORKER_THREADS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                      "MKL_NUM_THREADS": "1"}
"""The thread pools of the collector process: one thread each (OpenMP: torch's intra-op
pool; OpenBLAS: NumPy's; MKL: torch's products), in the environment it is spawned with, so
that they hold from its first import of NumPy and torch (a spawned process imports them
again before any of its code runs, and NumPy sizes its OpenBLAS pool at import). It steps
one environment, whose products are small; a second thread would only contend for the core
of the learner, which runs the updates at the same time."""


def make_exploration(cfg: Config):
    e = cfg.exploration

    def sigma(updates: int) -> float:
        return max(e.sigma_min, e.sigma_init * e.sigma_decay ** updates)

    return sigma


class _Collector:
    """In-process collector; the same object runs inside the worker process.

    It steps the environment through its NumPy interface (``reset_arrays`` /
    ``step_arrays`` of the TorchRL env: the values ``reset()`` / ``step()`` put in their
    TensorDicts, without building them) and writes each transition into preallocated
    arrays; a chunk leaves as one dict of arrays (through the pipe in the asynchronous
    case), so no TensorDict is made anywhere on the collection path.
    """

    def __init__(self, env_cfg: EnvConfig, seed: int, stochastic_actor: bool) -> None:
        set_torch_threads(1)  # settled: the environment keeps it
        self.env = make_env(env_cfg, seed)
        self.env.set_seed(seed)
        self.noise = np.random.default_rng(seed + 7)
        self.stochastic = stochastic_actor
        self.obs = None  # current observation (N, D); None: reset at the next step
        self.servicing = None
        self.episode_step = 0
        self._buf: dict | None = None

    def _buffers(self, n_steps: int) -> dict:
        """The chunk arrays, made once (and again only for a longer chunk)."""
        if self._buf is None or len(self._buf["obs"]) < n_steps:
            n, d = self.env.n_agents, self.env.obs_dim
            f32 = np.float32
            self._buf = dict(obs=np.empty((n_steps, n, d), f32), act=np.empty((n_steps, n, 2), f32),
                             rew=np.empty((n_steps, n), f32),
                             next_obs=np.empty((n_steps, n, d), f32),
                             terminated=np.empty(n_steps, bool),
                             servicing=np.empty((n_steps, n), f32))
        return self._buf

    def collect(self, weights, head, n_steps: int, sigma: float) -> dict:
        """Up to ``n_steps`` steps (fewer at an episode end) with the actor ``weights``:
        Gaussian exploration noise of std ``sigma`` (the paper explores with it from the
        start), or the actor's own sampling for SAC. The chunk's ``seconds`` and
        ``cpu_seconds`` are its wall and CPU time (this process's, all threads); from the
        worker process, ``idle_seconds`` is the time it waited for this chunk's start since
        it handed in the previous one."""
        actor = NumpyActor(weights, head=head, meta={"shared": len(weights[0][0]) == 1})
        env, n = self.env, self.env.n_agents
        buf = self._buffers(n_steps)
        obs_b, act_b, rew_b = buf["obs"], buf["act"], buf["rew"]
        next_b, term_b, serv_b = buf["next_obs"], buf["terminated"], buf["servicing"]
        episodes = []
        t = 0
        t0, c0 = time.perf_counter(), time.process_time()
        while t < n_steps:
            if self.obs is None:
                self.obs, self.servicing = env.reset_arrays()
                self.episode_step = 0
            s = self.obs
            if self.stochastic:
                a = actor.sample(s, self.noise)
            else:
                a = actor(s) + sigma * self.noise.standard_normal((n, 2))
            a = np.clip(a, -1.0, 1.0).astype(np.float32)
            obs_b[t], act_b[t], serv_b[t] = s, a, self.servicing
            nxt, servicing, reward, last, terminated = env.step_arrays(a)
            rew_b[t], next_b[t], term_b[t] = reward, nxt, terminated
            t += 1
            self.episode_step += 1
            if last:
                m = dict(env.task.episode_metrics())
                m["failure"] = env.task.failure
                m["terminated"] = terminated
                m["reward_terms"] = env.task.episode_reward_terms()  # for the training log
                episodes.append(m)
                self.obs = self.servicing = None
                break
            self.obs, self.servicing = nxt, servicing
        # copies: the arrays are written again by the next chunk
        return dict(obs=obs_b[:t].copy(), act=act_b[:t].copy(), rew=rew_b[:t].copy(),
                    next_obs=next_b[:t].copy(), terminated=term_b[:t].copy(),
                    servicing=serv_b[:t].copy(), episodes=episodes,
                    seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0)

    def get_state(self) -> dict:
        if self.obs is not None:
            raise RuntimeError("collector state is only taken between episodes")
        return dict(task_random=self.env.task.random.get_state(),
                    noise=self.noise.bit_generator.state)

    def set_state(self, state: dict) -> None:
        self.env.task.random.set_state(state["task_random"])
        self.noise.bit_generator.state = state["noise"]
        self.obs = self.servicing = None


def _worker(conn, env_cfg, seed, stochastic):
    import signal

    hide_no_display_warning()  # a spawned process starts with the default warning filters
    # Ctrl-C reaches the whole process group: the learner handles it and closes this worker
    # (which would otherwise die in recv() with a traceback of its own)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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
    handed_in = None  # when the last chunk went back to the learner
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):  # the learner is gone
            return
        try:
            if cmd == "collect":
                idle = 0.0 if handed_in is None else time.perf_counter() - handed_in
                res = col.collect(*arg)
                res["idle_seconds"] = idle
            elif cmd == "get_state":
                res = col.get_state()
            elif cmd == "set_state":
                res = col.set_state(arg)
            elif cmd == "threads":
                res = thread_settings()
            elif cmd == "close":
                conn.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {cmd!r}")
            conn.send(("ok", res))
            if cmd == "collect":
                handed_in = time.perf_counter()
        except Exception as exc:  # report to the learner rather than hang it
            conn.send(("error", _worker_error(exc, f"running {cmd!r}")))


def thread_settings() -> dict:
    """This process's thread pools: torch's intra- and inter-op thread counts (None without
    torch imported), each native pool that ``threadpoolctl`` finds (``{"openblas": 1,
    "openmp": 1, ...}``, empty without it) and the thread variables of
    :data:`WORKER_THREADS_ENV` as set (None: unset)."""
    torch = sys.modules.get("torch")
    pools = {}
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # an optional report: the settings themselves need no threadpoolctl
        pass
    else:
        for info in threadpool_info():
            pools[info["internal_api"]] = info["num_threads"]
    return dict(torch_threads=torch.get_num_threads() if torch else None,
                torch_interop_threads=torch.get_num_interop_threads() if torch else None,
                pools=pools, env={k: os.environ.get(k) for k in WORKER_THREADS_ENV})


@contextlib.contextmanager
def _environment(values: dict):
    """``os.environ`` with ``values`` set, restored after (what a process spawned inside
    starts with)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_error(exc: BaseException, doing: str) -> str:
    """One line for the user; the traceback too with ``USVAUV_MJ_DEBUG=1``."""
    msg = f"{type(exc).__name__} while {doing}: {exc}"
    if os.environ.get("USVAUV_MJ_DEBUG"):
        import traceback

        msg += "\n" + traceback.format_exc()
    return msg


class Collector:
    """``start(weights, n, sigma)`` then ``wait()`` -> batch dict of NumPy arrays (obs, act,
    rew, next_obs, terminated, servicing: (T, N, ...)) and the finished episodes' metrics.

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
            with _environment(WORKER_THREADS_ENV):
                self.proc.start()
            try:
                self._recv()
            except BaseException:
                self.close()
                raise
        else:
            self.local = _Collector(cfg.env, seed, stochastic)
        self._result = None
        self._in_flight = False  # a chunk started and not yet waited for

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
        if self._in_flight:  # its answer would be taken for this command's
            raise RuntimeError(f"collector: {cmd!r} while a chunk is being collected; "
                               "wait() for it first")
        if self.async_:
            self._send((cmd, arg))
            return self._recv()
        return getattr(self.local, cmd)(*(() if arg is None else (arg,)))

    def start(self, weights, n_steps: int, sigma: float) -> None:
        """Collects up to ``n_steps`` steps with the actor ``weights`` (per layer ``(W, b)``
        arrays, e.g. :func:`training.networks.actor_weights`, or a :class:`NumpyActor`),
        in the worker while the caller goes on (asynchronous) or now."""
        if isinstance(weights, NumpyActor):
            weights = weights.weights
        if self._in_flight:
            raise RuntimeError("collector: start() while a chunk is being collected; wait() "
                               "for it first")
        arg = (weights, self.head, n_steps, sigma)
        if self.async_:
            self._send(("collect", arg))
        else:
            self._result = self.local.collect(*arg)
        self._in_flight = True

    def ready(self) -> bool:
        """Whether :meth:`wait` would return at once (the chunk, or an error, is in)."""
        return not self.async_ or self.conn.poll()

    def wait(self) -> dict:
        if not self._in_flight:
            raise RuntimeError("collector: wait() with no chunk started")
        if self.async_:
            try:
                res = self._recv()
            except RuntimeError:  # the worker failed or is gone: nothing is out any more
                self._in_flight = False
                raise
            # (interrupted in recv, the chunk may still come: the guard stays up)
        else:
            res, self._result = self._result, None
        self._in_flight = False
        return res

    def get_state(self) -> dict:
        return self._call("get_state")

    def set_state(self, state: dict) -> None:
        self._call("set_state", state)

    def thread_settings(self) -> dict:
        """:func:`thread_settings` of the process that steps the environment."""
        return self._call("threads") if self.async_ else thread_settings()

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
