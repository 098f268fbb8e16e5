"""MCAP logging: round trip with schema validation, a killed writer, determinism, water."""

from __future__ import annotations

import dataclasses
import io
import os
import signal
import struct
import sys
import textwrap

import numpy as np
import pytest

import usvauv_mj
from tests._proc import sigkill_when_ready
from usvauv_mj import suite
from usvauv_mj.hydro.water import water_at
from usvauv_mj.logging import (
    ALL_SCHEMAS,
    TOPICS,
    LogConfig,
    LogError,
    McapLogger,
    read_log,
    validate_log,
)
from usvauv_mj.policies import make_policy

STEPS = 30


def _env(steps: int = STEPS, seed: int = 0, sea: str = "extreme"):
    return suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea=sea, usv_planner="fim", random=seed, episode_steps=steps))


def _logged_episode(path, steps=STEPS, physics_rate=False, seed=0):
    env = _env(steps, seed)
    policy = make_policy("greedy", 2, seed)
    ts = env.reset()
    with McapLogger(path, env, metadata={"seed": seed},
                    config=LogConfig(physics_rate=physics_rate)) as log:
        log.log_reset()
        while not ts.last():
            ts = env.step(policy(ts))
            log.log_step()
    return env


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    env = _logged_episode(path, physics_rate=True)
    return path, env


def test_round_trip_every_channel_decodes_and_validates(logged):
    path, env = logged
    log = read_log(path)
    assert log.complete and log.problems == []
    assert set(log.messages) == set(TOPICS)  # physics-rate logging: every topic is present
    assert validate_log(log, max_errors=5) == []
    for topic, name in TOPICS.items():
        assert log.schemas[topic][0] == name
        assert log.schemas[topic][1] == ALL_SCHEMAS[name]  # the schemas are embedded
    # one message per control step (0 = the reset) on the per-step channels
    for topic in ("/vehicles", "/localisation", "/planning", "/task", "/task/metrics"):
        assert [m["step"] for m in log.topic(topic)] == list(range(STEPS + 1)), topic
    assert len(log.topic("/water")) == STEPS  # the first ocean snapshot comes with step 1
    # the physics-rate channel: every autopilot tick (10 Hz)
    rate = env.physics.autopilot.config.rate_hz
    assert len(log.topic("/physics/vehicles")) == STEPS * rate


def test_encodings_and_metadata(logged):
    from mcap.reader import make_reader

    path, env = logged
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        assert {s.name for s in summary.schemas.values()} >= {
            "foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.PosesInFrame",
            "foxglove.PoseInFrame"}
    log = read_log(path)
    start = log.start
    assert start["version"] == usvauv_mj.__version__
    assert start["seed"] == 0
    assert start["task_config"]["n_auvs"] == 2 and start["task_config"]["sea"] == "extreme"
    assert log.end["steps"] == STEPS
    assert log.end["metrics"] == env.task.metrics  # JSON floats round-trip exactly


def test_timestamps_are_simulated_time(logged):
    path, _ = logged
    log = read_log(path)
    t = log.times_s("/vehicles")
    np.testing.assert_allclose(t, np.arange(STEPS + 1) * 1.0, atol=1e-9)
    for (t_ns, m) in log.messages["/tf"]:
        for tr in m["transforms"]:
            assert tr["timestamp"]["sec"] * 10**9 + tr["timestamp"]["nsec"] == t_ns
    ticks = log.times_s("/physics/vehicles")
    assert np.all(np.diff(ticks) > 0) and ticks[-1] < STEPS


def test_logged_state_is_the_simulation_state(logged):
    path, env = logged
    log = read_log(path)
    last = log.topic("/vehicles")[-1]
    np.testing.assert_array_equal(last["auv"]["position_m"], env.physics.auv_positions())
    np.testing.assert_array_equal(last["usv"]["position_m"], env.physics.usv_position())
    np.testing.assert_array_equal(last["auv"]["energy_j"], env.physics.energy_j)
    task = log.topic("/task")[-1]
    assert task["target"] == env.task.network.target.tolist()
    np.testing.assert_array_equal(task["buffers_units"], env.task.network.buffers)
    for k, v in env.task.last_reward_terms.items():
        np.testing.assert_array_equal(task["reward_terms"][k], v)
    np.testing.assert_allclose(task["reward"], sum(env.task.last_reward_terms.values()))
    loc = log.topic("/localisation")[-1]
    np.testing.assert_array_equal(loc["estimate_m"], env.task.estimate)
    plan = log.topic("/planning")[-1]
    np.testing.assert_array_equal(plan["waypoint_m"], env.task.usv_waypoint)
    assert plan["criterion_value"] == env.task.criterion_value


def test_scene_entities_follow_the_tf_frames(logged):
    path, env = logged
    log = read_log(path)
    frames = {tr["child_frame_id"] for m in log.topic("/tf") for tr in m["transforms"]}
    assert frames == {"usv", "auv0", "auv1"}
    first = log.topic("/scene")[0]["entities"]
    ids = {e["id"] for e in first}
    assert {"world", "usv", "auv0", "auv1", "nodes"} <= ids
    for e in first:
        assert e["frame_id"] == "world" or (e["frame_locked"] and e["frame_id"] in frames)
    nodes = next(e for e in first if e["id"] == "nodes")
    assert len(nodes["spheres"]) == env.task.network.config.n_nodes


_KILLED_WRITER = textwrap.dedent("""
    import sys
    from usvauv_mj import suite
    from usvauv_mj.logging import LogConfig, McapLogger
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner="fim", random=0, episode_steps=100000))
    policy = make_policy("greedy", 2, 0)
    ts = env.reset()
    log = McapLogger(sys.argv[1], env, config=LogConfig(flush_interval_steps=10))
    log.log_reset()
    k = 0
    while True:
        ts = env.step(policy(ts))
        log.log_step()
        k += 1
        if k == 35:
            print("ready", flush=True)
""")


class _NonSeekable(io.RawIOBase):
    """A stream that cannot seek, so mcap's ``make_reader`` streams it."""

    def __init__(self, data: bytes) -> None:
        self._b = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readinto(self, buf) -> int:
        data = self._b.read(len(buf))
        buf[: len(data)] = data
        return len(data)


def _stream_messages(data: bytes) -> list:
    """What a standard streaming MCAP reader recovers from ``data``."""
    import orjson
    from mcap.reader import make_reader

    out = []
    reader = make_reader(_NonSeekable(data))
    try:
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            out.append((channel.topic, orjson.loads(message.data)))
    except Exception:  # noqa: BLE001 - the stream ends where the kill cut it
        pass
    return out


def test_killed_writer_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, MUJOCO_GL="disable")
    rc = sigkill_when_ready([sys.executable, "-c", _KILLED_WRITER, str(path)], env)
    assert rc == -signal.SIGKILL
    msgs = _stream_messages(path.read_bytes())
    steps = sorted({m["step"] for t, m in msgs if t == "/vehicles"})
    assert steps[:31] == list(range(31))  # flushed every 10 steps: at least 0..30
    log = read_log(path)
    assert not log.complete and log.end is None
    assert any("interrupted" in p for p in log.problems)
    assert validate_log(log, max_errors=3) == []


@pytest.mark.parametrize("where", ["start", "register_channel", "add_metadata"])
def test_an_interrupt_while_the_log_opens_leaves_a_readable_file(tmp_path, monkeypatch,
                                                                  where):
    """Ctrl-C / SIGTERM can land after the file is created and before its header is written
    (seen in ``usvauv-mj run``): the file must still be an MCAP file that readers read."""
    from mcap.reader import make_reader

    import usvauv_mj.logging.mcap_log as mcap_log

    real = getattr(mcap_log._StepWriter, where)

    class Interrupting(mcap_log._StepWriter):
        pass

    fired = []

    def interrupt(self, *a, **kw):  # one signal: the first call is interrupted
        if fired:
            return real(self, *a, **kw)
        fired.append(where)
        raise KeyboardInterrupt

    setattr(Interrupting, where, interrupt)
    monkeypatch.setattr(mcap_log, "_StepWriter", Interrupting)
    env = _env(steps=2)
    env.reset()
    path = tmp_path / "opening.mcap"
    with pytest.raises(KeyboardInterrupt):
        McapLogger(path, env)
    monkeypatch.undo()
    with open(path, "rb") as f:
        assert list(make_reader(f).iter_messages()) == []  # the default reader: no error
    log = read_log(path)
    assert log.complete and log.metadata["episode_aborted"]["reason"] == "KeyboardInterrupt"
    assert any("aborted after 0 steps" in p for p in log.problems)


def test_truncated_copy_reads_up_to_the_last_chunk(logged, tmp_path):
    path, _ = logged
    data = path.read_bytes()
    full = read_log(path)
    n_full = sum(len(v) for v in full.messages.values())
    for frac in (0.35, 0.7, 0.95):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        log = read_log(cut)
        n = sum(len(v) for v in log.messages.values())
        assert 0 < n <= n_full  # a cut inside the summary section loses no message
        if frac < 0.5:
            assert n < n_full
        assert not log.complete and any("truncated" in p for p in log.problems)
        assert len(_stream_messages(cut.read_bytes())) == n
        for topic, msgs in log.messages.items():  # a prefix of the full log, message by message
            assert msgs == full.messages[topic][: len(msgs)]


def test_not_an_mcap_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_text("this is not an MCAP file\n" * 10)
    with pytest.raises(LogError, match="not an MCAP file"):
        read_log(bad)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match="not a readable MCAP file"):
        read_log(empty)
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "missing.mcap")


def test_logging_never_changes_the_simulation(tmp_path):
    """Same seed, same trajectory bit for bit, with and without a (physics-rate) log."""
    steps = 50
    env_a, env_b = _env(steps), _env(steps)
    pol_a, pol_b = make_policy("greedy", 2, 0), make_policy("greedy", 2, 0)
    ts_a, ts_b = env_a.reset(), env_b.reset()
    log = McapLogger(tmp_path / "det.mcap", env_b, config=LogConfig(physics_rate=True))
    log.log_reset()
    for _ in range(steps):
        ts_a = env_a.step(pol_a(ts_a))
        ts_b = env_b.step(pol_b(ts_b))
        log.log_step()
        np.testing.assert_array_equal(env_a.physics.data.qpos, env_b.physics.data.qpos)
        np.testing.assert_array_equal(env_a.physics.data.qvel, env_b.physics.data.qvel)
        np.testing.assert_array_equal(env_a.task.estimate, env_b.task.estimate)
        np.testing.assert_array_equal(ts_a.reward, ts_b.reward)
    log.close()
    assert "tick" not in vars(env_b.physics.autopilot)  # the hook is gone
    sa, sb = env_a.task.random.get_state(), env_b.task.random.get_state()
    np.testing.assert_array_equal(sa[1], sb[1])
    assert sa[2:] == sb[2:]
    assert env_a.task.metrics == env_b.task.metrics


@pytest.mark.parametrize("sea", ["ideal", "tide", "extreme"])
def test_water_at_matches_the_snapshot_sampler(sea):
    env = _env(10, sea=sea)
    env.reset()
    for _ in range(3):
        env.step(np.zeros((2, 2)))
    snap = env.physics.simulation.snapshot
    rng = np.random.RandomState(1)
    pts = np.column_stack([rng.uniform(-20, 220, 300), rng.uniform(-20, 220, 300),
                           rng.uniform(-125, 3, 300)])
    t = float(env.physics.data.time)
    for tt in (t, t - 0.4, t + 2.0):
        vel, eta = snap.sample(pts[:, 0], pts[:, 1], pts[:, 2], tt)
        v2, e2 = water_at(snap, pts, tt)
        np.testing.assert_allclose(v2, vel, rtol=0, atol=1e-12)
        np.testing.assert_allclose(e2, eta, rtol=0, atol=1e-12)


def test_water_at_falls_back_on_an_unknown_snapshot():
    from usvauv_mj.hydro.ocean import OceanSnapshot

    @dataclasses.dataclass
    class Newer(OceanSnapshot):
        swell_m: float = 1.0

        def water(self, x, y, z, t):
            w = super().water(x, y, z, t)
            w["eta"] = w["eta"] + self.swell_m
            return w

    snap = Newer(current_world=np.array([0.1, 0.0, 0.0]))
    vel, eta = water_at(snap, np.array([[10.0, 20.0, -5.0]]), 0.0)
    np.testing.assert_allclose(eta, [1.0])
    np.testing.assert_allclose(vel, [[0.1, 0.0, 0.0]])

    class OwnSample(OceanSnapshot):  # no new field, but a sampler of its own
        def sample(self, x, y, z, t):
            vel, eta = super().sample(x, y, z, t)
            return vel + 1.0, eta + 1.0

    snap = OwnSample(current_world=np.array([0.1, 0.0, 0.0]))
    vel, eta = water_at(snap, np.array([[10.0, 20.0, -5.0]]), 0.0)
    np.testing.assert_allclose(eta, [1.0])
    np.testing.assert_allclose(vel, [[1.1, 1.0, 1.0]])


@pytest.mark.parametrize("field,value", [("scene_interval_steps", 0),
                                         ("flush_interval_steps", -1),
                                         ("compression", "gzip"), ("field_points", 1)])
def test_log_config_is_validated(field, value):
    with pytest.raises(ValueError, match=field):
        LogConfig(**{field: value})


def _mcap_bytes(fast: bool, messages, chunk_size: int, chunked: bool = True,
                flush_every: int = 0) -> bytes:
    """An MCAP file of ``messages`` ((channel index, time, data, sequence), 3 channels)
    written with the logger's ``_StepWriter.add_json`` or with mcap's ``add_message``."""
    from mcap.writer import CompressionType, Writer

    from usvauv_mj.logging.mcap_log import _StepWriter

    out = io.BytesIO()
    w = (_StepWriter if fast else Writer)(out, chunk_size=chunk_size,
                                          compression=CompressionType.LZ4,
                                          use_chunking=chunked)
    w.start(profile="", library="test")
    schema = w.register_schema(name="s", encoding="jsonschema", data=b"{}")
    channels = [w.register_channel(topic=f"/t{k}", message_encoding="json", schema_id=schema)
                for k in range(3)]
    for n, (k, t, data, seq) in enumerate(messages):
        if fast:
            w.add_json(channels[k], t, data, seq)
        else:
            w.add_message(channels[k], log_time=t, data=data, publish_time=t, sequence=seq)
        if flush_every and n % flush_every == flush_every - 1:
            w.flush()
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("chunked", [True, False])
def test_the_loggers_message_path_writes_what_mcaps_add_message_writes(chunked):
    """The logger's per-message path (``_StepWriter.add_json``) against mcap's own
    ``add_message``: the same file byte for byte (records, message indexes, chunk indexes,
    statistics), over several channels, chunks closed by size and by flushes, times up to
    2^64 - 1 ns that go back (a file may hold them), sequences up to 2^32 - 1 and empty
    messages; an unchunked writer takes ``add_message`` itself."""
    from usvauv_mj.logging.mcap_log import _StepWriter

    rng = np.random.default_rng(7)
    big_t, big_seq = 2**64 - 1, 2**32 - 1
    messages = [(int(rng.integers(3)),
                 int(rng.integers(0, 10**9)) if k % 3 else big_t - int(rng.integers(10**6)),
                 rng.bytes(int(rng.integers(0, 400))) if k % 7 else b"",
                 k if k % 5 else big_seq - k)
                for k in range(400)]
    fast = _mcap_bytes(True, messages, 4096, chunked, flush_every=97)
    assert fast == _mcap_bytes(False, messages, 4096, chunked, flush_every=97)
    assert (_StepWriter(io.BytesIO(), use_chunking=chunked)._chunk is None) is (not chunked)
    assert len(fast) > 400 * 22  # every message is in it
    # a chunk closes when it grows past chunk_size, not when it reaches it: every size
    # where ten 10-byte messages cross the limit
    ten = [(k % 3, k, b"0123456789", k) for k in range(10)]
    for size in range(0, 400):
        assert _mcap_bytes(True, ten, size) == _mcap_bytes(False, ten, size), size
    # a value out of its field's range raises before anything is counted
    w = _StepWriter(io.BytesIO())
    w.start(profile="", library="test")
    with pytest.raises(struct.error):
        w.add_json(1, 0, b"x", 2**32)
    assert w._stats.message_count == 0 and not w._chunk.message_indices
