"""The collection path of the training loop: the collector process's thread pools, the
actor handed out as float32 weights, the replay insert and the loop's phase accounting."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from training import collector, config, networks, replay  # noqa: E402
from training.loop import LoopPhases  # noqa: E402
from training.td3 import TD3  # noqa: E402


def _cfg(**collector_section):
    return config.override(config.Config.defaults("td3"), {
        "env": {"episode_steps": 30, "sea": "ideal"}, "collector": collector_section})


def test_the_collector_process_starts_with_one_thread_per_pool():
    """The spawned worker's NumPy (OpenBLAS), OpenMP and torch pools have one thread, set in
    the environment it starts with; the learner's own environment is left as it was."""
    names = list(collector.WORKER_THREADS_ENV)
    before = {k: os.environ.get(k) for k in names}
    col = collector.Collector(_cfg(async_collection=True))
    try:
        assert {k: os.environ.get(k) for k in names} == before
        t = col.thread_settings()
        assert t["env"] == collector.WORKER_THREADS_ENV
        assert t["torch_threads"] == 1
        try:
            import threadpoolctl  # noqa: F401
        except ImportError:
            pass
        else:  # NumPy's OpenBLAS (sized at import) and torch's OpenMP
            assert t["pools"].get("openblas") == 1 and t["pools"].get("openmp") == 1
        # ready() turns true once the chunk is in, and wait() then hands it over
        torch.manual_seed(0)
        learner = TD3(_cfg(), _obs_dim(col))
        col.start(networks.actor_weights(learner.actor), 10, 0.1)
        deadline = time.monotonic() + 120
        while not col.ready():
            assert time.monotonic() < deadline
            time.sleep(0.01)
        batch = col.wait()
        assert len(batch["obs"]) == 10 and batch["cpu_seconds"] >= 0.0
        assert batch["idle_seconds"] == 0.0  # its first chunk: nothing handed in before
        col.start(networks.actor_weights(learner.actor), 5, 0.1)
        second = col.wait()  # idle_seconds: since the first chunk went back
        assert len(second["obs"]) == 5 and second["idle_seconds"] > 0.0
    finally:
        col.close()
    assert {k: os.environ.get(k) for k in names} == before


def _obs_dim(col) -> int:
    from training.envs import obs_dim

    return obs_dim(col.cfg.env)


def test_the_threads_of_a_process_are_reported():
    t = collector.thread_settings()
    assert t["torch_threads"] == torch.get_num_threads()
    assert set(t["env"]) == set(collector.WORKER_THREADS_ENV)


def test_float32_weights_collect_the_transitions_of_the_numpy_actor():
    """The loop hands out ``actor_weights`` (float32 copies); the transitions equal those of
    the float64 NumpyActor it handed out before, bit for bit, across an episode end."""
    cfg = _cfg()
    torch.manual_seed(3)
    learner = TD3(cfg, 16)
    w32 = networks.actor_weights(learner.actor)
    w64 = networks.numpy_actor(learner.actor, cfg).weights
    assert all(w.dtype == np.float32 and b.dtype == np.float32 for w, b in w32)
    for (w, b), layer in zip(w32, learner.actor.layers, strict=True):
        np.testing.assert_array_equal(w, layer.weight.detach().numpy())
        assert not np.shares_memory(w, layer.weight.detach().numpy())  # copies
        np.testing.assert_array_equal(b, layer.bias.detach().numpy()[:, 0, :])
    a = collector._Collector(cfg.env, seed=5, stochastic_actor=False)
    b = collector._Collector(cfg.env, seed=5, stochastic_actor=False)
    for chunk in (20, 20, 20):  # the second stops at the episode end (30 steps)
        got, want = a.collect(w32, "tanh", chunk, 0.3), b.collect(w64, "tanh", chunk, 0.3)
        assert len(got["episodes"]) == len(want["episodes"])
        for k in ("obs", "act", "rew", "next_obs", "terminated", "servicing"):
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)


def _modulo_extend(buf, obs, act, rew, next_obs, terminated):
    """The insert by modulo indices (what ``extend`` did for every chunk)."""
    t = len(obs)
    idx = (buf.ptr + torch.arange(t)) % buf.capacity
    buf.obs[:, idx] = torch.as_tensor(obs, dtype=torch.float32).transpose(0, 1)
    buf.next_obs[:, idx] = torch.as_tensor(next_obs, dtype=torch.float32).transpose(0, 1)
    buf.act[:, idx] = torch.as_tensor(act, dtype=torch.float32).transpose(0, 1)
    buf.rew[:, idx] = torch.as_tensor(rew, dtype=torch.float32).transpose(0, 1)[..., None]
    buf.not_done[0, idx, 0] = 1.0 - torch.as_tensor(terminated, dtype=torch.float32)
    buf.ptr = int((buf.ptr + t) % buf.capacity)
    buf.size = min(buf.size + t, buf.capacity)


def test_the_replay_insert_equals_modulo_indexing_through_the_wrap():
    rng = np.random.default_rng(0)
    got = replay.ReplayBuffer(23, 2, 3, 2, seed=0)
    want = replay.ReplayBuffer(23, 2, 3, 2, seed=0)
    for t in (5, 10, 8, 7, 23, 1, 4):  # ends exactly at the capacity, wraps, refills whole
        chunk = (rng.standard_normal((t, 2, 3)), rng.standard_normal((t, 2, 2)),
                 rng.standard_normal((t, 2)), rng.standard_normal((t, 2, 3)),
                 rng.random(t) < 0.3)
        got.extend(*chunk)
        _modulo_extend(want, *chunk)
        assert (got.ptr, got.size) == (want.ptr, want.size)
        for k in ("obs", "next_obs", "act", "rew", "not_done"):
            assert torch.equal(getattr(got, k), getattr(want, k)), (t, k)


def test_the_loop_phases_add_up_per_step_and_per_update():
    ph = LoopPhases()
    assert ph.summary()["frames"] == 0 and "env_ms" not in ph.summary()
    obs = np.zeros((50, 2, 16))
    ph.add(0.2, 50, 0.1, 0.09, 0.08, dict(obs=obs, seconds=0.18, cpu_seconds=0.15,
                                          idle_seconds=0.01))
    ph.add(0.3, 50, 0.1, 0.1, 0.15, dict(obs=obs, seconds=0.28, cpu_seconds=0.2))  # in-process
    s = ph.summary()
    assert (s["frames"], s["updates"], s["chunks"]) == (100, 100, 2)
    assert s["step_ms"] == pytest.approx(5.0) and s["env_ms"] == pytest.approx(4.6)
    assert s["env_cpu_ms"] == pytest.approx(3.5) and s["wait_ms"] == pytest.approx(2.3)
    assert s["update_ms"] == pytest.approx(2.0) and s["update_cpu_ms"] == pytest.approx(1.9)
    # the learner's chunk less its updates and its wait: storing and handing out
    assert s["other_ms"] == pytest.approx((0.5 - 0.2 - 0.23) / 100 * 1e3)
    assert s["idle_ms"] == pytest.approx(0.1)


def test_a_command_while_a_chunk_is_collected_is_refused():
    """The state is taken between chunks: asked while one is out, the collector would answer
    with the chunk; it refuses instead, and a second start or a wait with nothing out too."""
    cfg = _cfg(async_collection=False)
    col = collector.Collector(cfg)
    try:
        with pytest.raises(RuntimeError, match=r"wait\(\) with no chunk started"):
            col.wait()
        weights = networks.actor_weights(TD3(cfg, 16).actor)
        col.start(weights, 20, 0.1)
        with pytest.raises(RuntimeError, match="'get_state' while a chunk is being collected"):
            col.get_state()
        with pytest.raises(RuntimeError, match=r"start\(\) while a chunk is being collected"):
            col.start(weights, 20, 0.1)
        assert len(col.wait()["obs"]) == 20
        col.start(weights, 20, 0.1)  # stops at the episode's end (30 steps): between episodes
        assert len(col.wait()["obs"]) == 10
        assert set(col.get_state()) == {"task_random", "noise"}
    finally:
        col.close()


def test_a_wait_interrupted_in_its_receive_keeps_the_chunk_counted_out():
    """Ctrl-C while wait() is blocked receiving: the chunk may still arrive, so the guard
    stays up and a later get_state is refused rather than answered with the chunk."""
    import multiprocessing as mp

    col = collector.Collector.__new__(collector.Collector)
    col.async_, col._result, col._in_flight = True, None, True  # a chunk was started
    ours, worker = mp.Pipe()

    class Interrupted:
        def __init__(self, conn):
            self.conn, self.calls = conn, 0

        def recv(self):
            self.calls += 1
            if self.calls == 1:
                raise KeyboardInterrupt
            return self.conn.recv()

        def send(self, msg):
            self.conn.send(msg)

    col.conn = Interrupted(ours)
    worker.send(("ok", {"obs": np.zeros((3, 1, 16)), "episodes": []}))
    with pytest.raises(KeyboardInterrupt):
        col.wait()
    with pytest.raises(RuntimeError, match="'get_state' while a chunk is being collected"):
        col.get_state()
    assert len(col.wait()["obs"]) == 3  # the chunk, taken as the chunk
    worker.send(("ok", {"task_random": 1, "noise": 2}))
    assert col.get_state() == {"task_random": 1, "noise": 2}
