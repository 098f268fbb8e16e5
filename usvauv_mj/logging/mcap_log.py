"""MCAP log of an episode: every control step of the vehicles, water, localisation, planning
and task, as JSON channels with embedded JSON Schemas, Foxglove-ready.

Design (an MCAP log of every step):

* **Time** is simulated time: every message's ``log_time`` and ``publish_time`` are
  ``round(physics time * 1e9)`` ns, and the Foxglove ``timestamp`` is the same instant.
* **Observation only**: the logger reads the simulation core (``env.physics.simulation``)
  and the task's typed per-step record (``env.task.last_record``,
  :class:`usvauv_mj.suite.record.StepRecord`) and never writes to them, never steps them and
  never draws a random number, so a logged run is bit-for-bit the run without a log
  (tested). Physics-rate logging is an observer of the simulation
  (:meth:`usvauv_mj.sim.Simulation.add_observer`), removed on :meth:`close`.
* **Robust to a kill**: chunked writing, with a chunk closed and committed every
  ``flush_interval_steps`` control steps; each commit ends the file with a ``DataEnd`` and a
  footer without a summary (:class:`_CrashSafeSink`), which the next commit overwrites. A
  run killed at any moment (SIGKILL, a full disk) leaves a file that MCAP's default reader
  (``make_reader(f).iter_messages()``) reads up to its last commit; an exception or Ctrl-C
  ends it through :meth:`McapLogger.abort`, with a summary and an ``episode_aborted``
  record. ``usvauv-mj log repair`` rewrites a damaged file (e.g. from another writer).
* **Cheap**: orjson with native NumPy serialisation, messages packed straight into the MCAP
  chunk (:class:`_StepWriter`), precomputed static parts, the 3-D scene
  entities sent once and updated every ``scene_interval_steps`` (the vehicles' shapes ride
  on their ``/tf`` frames, so they need no per-step scene update) and a fast water sampler
  (:func:`usvauv_mj.hydro.water.water_at`).

Channels: :data:`usvauv_mj.logging.schemas.TOPICS`. Metadata records: ``usvauv_mj`` (at the
start: package version, seed, episode, the task configuration and any caller-given entries)
and ``episode_end`` (at :meth:`close`: the final metrics, the failure, the number of steps).
Every metadata value is a JSON string.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import errno
import itertools
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import mcap
import numpy as np
import orjson
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

import usvauv_mj
from usvauv_mj.control.thrusters import accumulate_auv_energy_j
from usvauv_mj.domain import DOMAIN
from usvauv_mj.hydro.water import water_at
from usvauv_mj.logging.schemas import ALL_SCHEMAS, REWARD_TERMS, TOPICS
from usvauv_mj.validate import Bounds, choice, constrained, integer_in, validate_fields

__all__ = ["LogConfig", "McapLogger", "PROFILE", "dumps"]

PROFILE = ""
"""MCAP profile: none (JSON channels need none)."""

_OPT = orjson.OPT_SERIALIZE_NUMPY
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


def _default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, set | frozenset):
        return sorted(obj)
    raise TypeError(f"cannot encode {type(obj).__name__} as JSON")


def dumps(obj) -> bytes:
    """JSON bytes of ``obj`` (NumPy arrays and scalars included; NaN and inf become null)."""
    return orjson.dumps(obj, default=_default, option=_OPT)


@dataclass(frozen=True)
class LogConfig:
    """What the log records and how it is written."""

    physics_rate: bool = False
    """Also log the vehicles (``/physics/vehicles``) and ``/tf`` at every autopilot tick."""
    scene_interval_steps: int = integer_in(1, 10**6, 10, kinds=(int,))
    """Control steps between two updates of the 3-D scene (nodes, targets, path segments)."""
    path_interval_steps: int = integer_in(1, 10**6, 50, kinds=(int,))
    """Control steps between two messages of the USV's whole path (``/usv/path``)."""
    path_max_poses: int = constrained(
        500, Bounds(ge=1, le=10**5, kinds=(int,), expected="an integer in 1..100000"),
        Bounds(ge=2))
    """Most poses in one ``/usv/path`` message: when the path grows past it, every other pose
    is dropped and poses are kept at twice the spacing, so the message covers the whole track
    at a bounded size and the log grows linearly with the episode (not quadratically)."""
    field_interval_steps: int = integer_in(1, 10**6, 100, kinds=(int,))
    """Control steps between two pictures of the sea field (``/water/field``)."""
    field_points: int = integer_in(2, 500, 26, kinds=(int,))
    """Grid points per axis of ``/water/field``."""
    field_z_m: float = constrained(-100.0, ge=DOMAIN.seabed_z_m, le=0.0, kinds=(int, float),
                                   message="{name} = {value}; expected {expected}",
                                   expected=f"[{DOMAIN.seabed_z_m:g}, 0] m")
    """Height (m, z up) at which ``/water/field`` samples the current: the AUVs' cruise depth."""
    flush_interval_steps: int = integer_in(1, 10**6, 25, kinds=(int,))
    """Control steps between two chunk flushes: at most this much is lost to a kill."""
    chunk_size_bytes: int = integer_in(1, 64 * 2**20, 512 * 1024, kinds=(int,))
    """A chunk is also closed when its uncompressed size exceeds this (bytes)."""
    compression: str = choice("lz4", _COMPRESSION)
    """Chunk compression: ``zstd``, ``lz4`` or ``none``."""

    def __post_init__(self) -> None:
        validate_fields(self)


def _trailer() -> bytes:
    """``DataEnd`` + a ``Footer`` without a summary + the closing magic (50 bytes): what a
    file needs at its end for ``mcap.reader.make_reader(f).iter_messages()`` to read it (the
    seeking reader reads the footer first; with ``summary_start = 0`` it falls back to a linear
    read of the whole file)."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import DataEnd, Footer

    b = RecordBuilder()
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    return bytes(b.end()) + b"\x89MCAP0\r\n"


_TRAILER = _trailer()

_MESSAGE = struct.Struct("<BQHIQQ")
"""A Message record's head: opcode 0x05, the record's length, then its fixed fields (channel
id, sequence, log time, publish time) ahead of the data (the MCAP specification,
https://mcap.dev/spec#message-op0x05)."""
_MESSAGE_FIELDS_BYTES = 22


_MCAP_VERSION = getattr(mcap, "__version__", "")
_FAST_MCAP_VERSIONS = ("1.6.",)
"""The ``mcap`` versions whose writer internals :class:`_StepWriter` is tested against."""


class _PackedMessageIndex(MessageIndex):
    """A chunk's ``MessageIndex`` written with one ``struct`` pack of all its entries (mcap
    writes them two calls per message): the same bytes."""

    def write(self, stream) -> None:
        records = self.records
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(records) * 16)
        stream.write(struct.pack(f"<{2 * len(records)}Q", *itertools.chain.from_iterable(
            records)))
        stream.finish_record()


class _StepWriter(Writer):
    """``mcap.writer.Writer`` with :meth:`add_json`, the logger's per-message path: the bytes,
    message indexes and statistics that ``add_message`` gives (tested byte for byte), for
    one ``struct`` pack instead of a record object and six stream writes per message (and
    one per chunk's message index, :class:`_PackedMessageIndex`).

    It writes into the chunk that the writer holds, so it needs ``mcap.writer.Writer``'s
    chunk builder, statistics and chunk limit as ``mcap`` 1.6 has them
    (:data:`_FAST_MCAP_VERSIONS`); an unchunked writer, or another ``mcap`` version, takes
    ``add_message`` instead.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not _MCAP_VERSION.startswith(_FAST_MCAP_VERSIONS):
            self._chunk = None
            return
        self._chunk = getattr(self, "_Writer__chunk_builder", None)
        self._stats = getattr(self, "_Writer__statistics", None)
        self._chunk_limit = getattr(self, "_Writer__chunk_size", None)
        self._close_chunk = getattr(self, "_Writer__finalize_chunk", None)
        record_writer = getattr(self._chunk, "record_writer", None)
        if (self._stats is None or self._chunk_limit is None or self._close_chunk is None
                or not hasattr(record_writer, "_buffer")
                or not hasattr(self._chunk, "message_indices")):
            self._chunk = None

    def add_json(self, channel_id: int, t_ns: int, data: bytes, sequence: int) -> None:
        """``add_message(channel_id, log_time=t_ns, data=data, publish_time=t_ns,
        sequence=sequence)``."""
        chunk = self._chunk
        if chunk is None:
            self.add_message(channel_id, log_time=t_ns, data=data, publish_time=t_ns,
                             sequence=sequence)
            return
        # packed first: a value out of its field's range raises before anything is counted
        head = _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel_id,
                             sequence, t_ns, t_ns)
        stats = self._stats
        if stats.message_count == 0 or t_ns < stats.message_start_time:
            stats.message_start_time = t_ns
        if t_ns > stats.message_end_time:
            stats.message_end_time = t_ns
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0 or t_ns < chunk.message_start_time:
            chunk.message_start_time = t_ns
        if t_ns > chunk.message_end_time:
            chunk.message_end_time = t_ns
        buf = chunk.record_writer._buffer  # a new BytesIO after every chunk
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = _PackedMessageIndex(
                channel_id=channel_id, records=[])
        index.records.append((t_ns, buf.tell()))
        chunk.num_messages += 1
        buf.write(head)
        buf.write(data)
        if buf.tell() > self._chunk_limit:
            self._close_chunk()


class _CrashSafeSink:
    """The log file, kept readable by MCAP's *default* reader at every moment.

    ``mcap.writer.Writer`` writes through this object (it is not a ``RawIOBase``, so the
    writer does not buffer it). Bytes are held until :meth:`commit`, which writes them
    followed by :data:`_TRAILER` and moves the write position back to the trailer's start,
    so that the next commit replaces it (in an order that keeps the file readable throughout,
    see :meth:`commit`). The file on disk is always a complete MCAP file without a summary; a
    SIGKILL loses at most what was written since the last commit (the logger commits every
    ``flush_interval_steps``). A failed write (a full disk) cuts the file back to the last
    commit and its trailer and raises; every later write is dropped, so the file stays
    readable.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        self._pos = 0  # committed bytes (the trailer starts here)
        self._buf = bytearray()
        self.broken: OSError | None = None
        self._pwrite = os.pwrite

    def write(self, data) -> int:
        if self.broken is None:
            self._buf += data
        return len(data)

    def tell(self) -> int:
        return self._pos + len(self._buf)

    def flush(self) -> None:
        pass

    def _write_all(self, data: bytes, offset: int, pwrite=None) -> None:
        pwrite = pwrite or self._pwrite
        view = memoryview(data)
        while view.nbytes:
            n = pwrite(self._fd, view, offset)
            if n <= 0:
                raise OSError(errno.EIO, "short write")
            view, offset = view[n:], offset + n

    def commit(self, final: bool = False) -> None:
        """Writes the held bytes (and the trailer unless ``final``) to the file.

        In two writes, so that the file is a complete MCAP file after each: first everything
        but the held bytes' first 50 goes *behind* the current trailer, followed by a new
        trailer (the default reader reads the footer at the end, falls back to a linear read
        and stops at the old trailer: the old content); then the first 50 bytes overwrite
        the old trailer (now it reads through to the new one). A kill between or during the
        two writes leaves one of the two readable files (a 50-byte write is not torn).

        Raises:
            OSError: the write failed; the file is cut back to the last commit.
        """
        if self.broken is not None or self._fd < 0:
            return
        data, k = bytes(self._buf), len(_TRAILER)
        try:
            if final:
                self._write_all(data, self._pos)
                os.ftruncate(self._fd, self._pos + len(data))
            elif len(data) > k:
                self._write_all(data[k:] + _TRAILER, self._pos + k)
                self._write_all(data[:k], self._pos)
            elif data:
                self._write_all(data + _TRAILER, self._pos)
        except OSError as exc:
            self.broken = exc
            self._buf.clear()
            with contextlib.suppress(OSError):  # the old trailer's bytes were there before
                os.ftruncate(self._fd, self._pos)
                self._write_all(_TRAILER, self._pos, os.pwrite)
            raise OSError(exc.errno, f"writing the log failed ({exc.strerror or exc}); "
                                     "it is kept readable up to its last flushed step") from None
        self._pos += len(data)
        self._buf.clear()

    def restart(self) -> None:
        """Drops everything: held bytes and the file's content (a new file begins)."""
        self._buf.clear()
        os.ftruncate(self._fd, 0)
        self._pos = 0

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _aborted_record(steps: int, t_s: float, reason, message_count: int, metrics,
                    failure) -> dict[str, str]:
    """The ``episode_aborted`` metadata record (JSON-encoded values)."""
    info = {"steps": steps, "t_s": t_s, "reason": reason, "message_count": message_count,
            "metrics": metrics, "failure": failure}
    return {k: dumps(v).decode() for k, v in info.items()}


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ZERO = {"sec": 0, "nsec": 0}


def _xyz(p) -> dict:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _pose(p, q_wxyz=None) -> dict:
    if q_wxyz is None:
        return {"position": _xyz(p), "orientation": _IDENTITY}
    return {"position": _xyz(p), "orientation": {"x": float(q_wxyz[1]), "y": float(q_wxyz[2]),
                                                 "z": float(q_wxyz[3]), "w": float(q_wxyz[0])}}


def _rgba(r, g, b, a=1.0) -> dict:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(stamp: dict, frame_id: str, entity_id: str, frame_locked: bool = False, **prims
            ) -> dict:
    """A ``foxglove.SceneEntity`` with every primitive list present (Foxglove's schema
    requires them all)."""
    e = {"timestamp": stamp, "frame_id": frame_id, "id": entity_id, "lifetime": _ZERO,
         "frame_locked": frame_locked, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        e[kind] = prims.get(kind, [])
    return e


def _line(points: list[dict], color: dict, thickness: float = 2.0, loop: bool = False,
          line_list: bool = False) -> dict:
    return {"type": 2 if line_list else (1 if loop else 0),
            "pose": _pose((0.0, 0.0, 0.0)), "thickness": thickness, "scale_invariant": True,
            "points": points, "color": color, "colors": [], "indices": []}


def _label(text: str, z_offset_m: float, color: dict) -> dict:
    return {"pose": _pose((0.0, 0.0, z_offset_m)), "billboard": True, "font_size": 14.0,
            "scale_invariant": True, "color": color, "text": text}


_AUV_COLORS = (_rgba(0.95, 0.45, 0.1), _rgba(0.1, 0.6, 0.95), _rgba(0.6, 0.2, 0.9),
               _rgba(0.2, 0.75, 0.3))
_USV_COLOR = _rgba(0.9, 0.9, 0.9)


_NODE_SIZE = {"x": 2.0, "y": 2.0, "z": 2.0}
"""A sensor node's sphere in the 3-D scene (m)."""


def _fill_color(fill: float) -> dict:
    """Green (empty) to red (full) for a node's buffer fill in [0, 1]."""
    f = min(max(float(fill), 0.0), 1.0)
    return _rgba(f, 1.0 - 0.8 * f, 0.15, 0.9)


class McapLogger:
    """Writes one episode of a ``usv_auv`` environment to an MCAP file.

    Call :meth:`log_reset` once after ``env.reset()``, :meth:`log_step` after every
    ``env.step()``, and :meth:`close` at the end (or use the logger as a context manager).

    Args:
        path: the ``.mcap`` file to write (its folder must exist).
        env: the environment (``suite.load("usv_auv", ...)``); only read.
        metadata: extra entries of the ``usvauv_mj`` metadata record (e.g. ``seed``,
            ``policy``); values are JSON-encoded.
        config: what to record and how.

    Raises:
        ValueError: a bad configuration.
    """

    def __init__(self, path: str | os.PathLike, env, metadata: dict | None = None,
                 config: LogConfig | None = None) -> None:
        self.config = cfg = config or LogConfig()
        self.path = Path(path)
        self.env = env
        self.physics, self.task = env.physics, env.task
        self.sim = sim = getattr(env.physics, "simulation", None)
        if sim is None or sim.index is None:
            raise ValueError("the environment has no simulation core (a usv_auv env?)")
        idx = sim.index
        self.n = idx.n_auvs
        self._ap = sim.autopilot
        self._idx = idx
        self._usv_b = int(idx.usv_body)
        self._auv_b = np.asarray(idx.auv_body)
        ud = int(idx.usv_dof)
        self._usv_lin, self._usv_ang = slice(ud, ud + 3), slice(ud + 3, ud + 6)
        dof = np.asarray(idx.auv_dof)
        self._auv_lin = (dof[:, None] + np.arange(3)).ravel()
        self._auv_ang = (dof[:, None] + np.arange(3, 6)).ravel()
        self._names = idx.names
        self._bodies = idx.bodies
        self._steps = 0
        self._closed = False
        self._path_usv: list[dict] = []
        self._path_poses: list[dict] = []
        self._path_stride = 1  # every how many control steps a pose is kept (doubles)
        self._path_seen = 0
        self._path_last: dict | None = None
        self._path_auv: list[list[dict]] = [[] for _ in range(self.n)]
        self._segment = 0
        self._last_plan: tuple | None = None
        self._last_tf_ns = -1
        self._node_poses: tuple[np.ndarray, list[dict]] | None = None  # (positions, poses)
        self.message_count = 0

        self._sink = _CrashSafeSink(self.path)
        try:
            self._writer = _StepWriter(self._sink, chunk_size=cfg.chunk_size_bytes,
                                       compression=_COMPRESSION[cfg.compression])
            self._writer.start(profile=PROFILE, library=f"usvauv-mj/{usvauv_mj.__version__}")
            schema_ids = {}
            self._channels: dict[str, int] = {}
            for topic, name in TOPICS.items():
                if topic == "/physics/vehicles" and not cfg.physics_rate:
                    continue
                if name not in schema_ids:
                    schema_ids[name] = self._writer.register_schema(
                        name=name, encoding="jsonschema", data=dumps(ALL_SCHEMAS[name]))
                self._channels[topic] = self._writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=schema_ids[name])
            self._writer.add_metadata("usvauv_mj", self._start_metadata(metadata or {}))
            self._sink.commit()
        except BaseException as exc:  # e.g. Ctrl-C while the file was being opened
            self._abort_opening(f"{type(exc).__name__}: {exc}" if str(exc)
                                else type(exc).__name__)
            raise
        self._observer = None
        if cfg.physics_rate:
            self._observer = sim.add_observer(self._on_tick)

    # -- setup ---------------------------------------------------------------------------
    def _start_metadata(self, extra: dict) -> dict[str, str]:
        import mujoco

        task = self.task
        meta = {
            "version": usvauv_mj.__version__,
            "mujoco_version": mujoco.__version__,
            "created_utc": datetime.datetime.now(datetime.UTC).isoformat(
                timespec="seconds"),
            "task_config": dataclasses.asdict(task.config),
            # the episode's sea parameters: the overrides and this episode's draws from
            # sea_ranges (empty for a preset as it is)
            "sea_parameters": (task.sea_parameters.as_dict()
                               if getattr(task, "sea_parameters", None) is not None else {}),
            "control_timestep_s": task.config.control_timestep_s,
            "physics_timestep_s": float(self.physics.model.opt.timestep),
            "autopilot_rate_hz": float(self._ap.config.rate_hz),
            "physics_log": self.config.physics_rate,
            "log_config": dataclasses.asdict(self.config),
            "topics": TOPICS,
        }
        meta.update(extra)
        return {k: dumps(v).decode() for k, v in meta.items()}

    def _on_tick(self, sim) -> None:
        """The physics-rate observer: the vehicles at every autopilot tick."""
        del sim
        t_ns = self._t_ns()
        self._write(self._channels["/physics/vehicles"], t_ns, self._vehicles_msg(t_ns))
        if t_ns != self._last_tf_ns:  # the step's first tick is the control-rate state
            self._write(self._channels["/tf"], t_ns, self._tf_msg(t_ns))
            self._last_tf_ns = t_ns

    def _remove_observer(self) -> None:
        if self._observer is not None:
            self.sim.remove_observer(self._observer)
            self._observer = None

    # -- helpers -------------------------------------------------------------------------
    def _t_ns(self) -> int:
        return int(round(float(self.physics.data.ptr.time) * 1e9))

    def _write(self, channel: int, t_ns: int, msg: dict) -> None:
        self._writer.add_json(channel, t_ns, dumps(msg), self.message_count)
        self.message_count += 1

    def _send(self, topic: str, t_ns: int, msg: dict) -> None:
        self._write(self._channels[topic], t_ns, msg)

    # -- messages ------------------------------------------------------------------------
    def _vehicles_msg(self, t_ns: int) -> dict:
        ph, ap, idx, sim = self.physics, self._ap, self._idx, self.sim
        d = ph.data.ptr
        thrust = d.actuator_force[idx.auv_act]
        n = self.n
        power = np.zeros(n)  # the energy meter's compiled power over a 1 s interval: watts
        accumulate_auv_energy_j(d.actuator_force, idx.auv_act, sim.power, 1.0, power)
        return {
            "t_s": t_ns * 1e-9, "step": self._steps,
            "usv": {
                "position_m": d.xpos[self._usv_b], "quaternion_wxyz": d.xquat[self._usv_b],
                "rpy_rad": ph.usv_rpy(), "v_world_m_s": d.qvel[self._usv_lin],
                "omega_body_rad_s": d.qvel[self._usv_ang],
                "thrust_cmd_n": np.ascontiguousarray(ap.usv_thrust, dtype=np.float64),
                "thrust_n": d.actuator_force[idx.usv_act],
            },
            "auv": {
                "position_m": d.xpos[self._auv_b], "quaternion_wxyz": d.xquat[self._auv_b],
                "v_world_m_s": d.qvel[self._auv_lin].reshape(n, 3),
                "omega_body_rad_s": d.qvel[self._auv_ang].reshape(n, 3),
                "thrust_cmd_n": np.ascontiguousarray(ap.auv_thrust, dtype=np.float64),
                "thrust_n": thrust,
                "power_w": power,
                "energy_j": sim.energy_j,
            },
        }

    def _tf_msg(self, t_ns: int) -> dict:
        d = self.physics.data.ptr
        stamp = _stamp(t_ns)
        pos, quat = d.xpos[self._bodies].tolist(), d.xquat[self._bodies].tolist()
        return {"transforms": [
            {"timestamp": stamp, "parent_frame_id": "world", "child_frame_id": name,
             "translation": {"x": p[0], "y": p[1], "z": p[2]},
             "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}}
            for name, p, q in zip(self._names, pos, quat, strict=True)]}

    def _water_msg(self, t_ns: int) -> dict | None:
        snap = self.sim.snapshot
        if snap is None:  # the first snapshot is made by the first step
            return None
        d = self.physics.data.ptr
        vel, eta = water_at(snap, d.xpos[self._bodies], float(d.time))
        return {"t_s": t_ns * 1e-9, "step": self._steps, "usv_current_m_s": vel[0],
                "usv_eta_m": float(eta[0]), "auv_current_m_s": vel[1:]}

    def _field_msg(self, t_ns: int) -> dict | None:
        snap = self.sim.snapshot
        if snap is None:
            return None
        cfg = self.config
        xs = np.linspace(0.0, DOMAIN.x_m, cfg.field_points)
        ys = np.linspace(0.0, DOMAIN.y_m, cfg.field_points)
        gx, gy = np.meshgrid(xs, ys)
        points = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, cfg.field_z_m)], axis=1)
        # the compiled sampler (water_at takes the snapshot's own sample() where it has one
        # of its own); the surface elevation does not depend on the depth
        vel, eta = water_at(snap, points, float(self.physics.data.ptr.time))
        shape = gx.shape
        return {"t_s": t_ns * 1e-9, "step": self._steps, "z_m": cfg.field_z_m, "x_m": xs,
                "y_m": ys, "u_m_s": np.ascontiguousarray(vel[:, 0]).reshape(shape),
                "v_m_s": np.ascontiguousarray(vel[:, 1]).reshape(shape),
                "eta_m": eta.reshape(shape)}

    def _localisation_msg(self, t_ns: int, true: np.ndarray, rec) -> dict:
        meas = rec.usbl
        est = rec.estimate_m
        diff = est - true
        return {
            "t_s": t_ns * 1e-9, "step": self._steps,
            "phase_diff_rad": np.asarray(meas.phase_diff_rad, dtype=np.float64),
            "slant_range_m": np.asarray(meas.slant_range_m, dtype=np.float64),
            "snr_db": np.asarray(meas.snr_db, dtype=np.float64),
            "sigma_rad": np.asarray(meas.sigma_rad, dtype=np.float64),
            "detected": np.asarray(meas.detected, dtype=bool),
            "gps_m": rec.gps_m,
            "fix_m": rec.fix_m,
            "estimate_m": est, "true_m": true,
            "error_m": np.hypot(diff[:, 0], diff[:, 1]),
            "error_3d_m": np.sqrt((diff * diff).sum(axis=1)),
        }

    def _planning_msg(self, t_ns: int, rec) -> dict:
        wp = rec.waypoint_m
        wp = None if wp is None else np.asarray(wp, dtype=np.float64)[:2].tolist()
        crit = float(rec.criterion_value)
        key = (None if wp is None else tuple(wp), None if math.isnan(crit) else crit)
        new = key != self._last_plan
        self._last_plan = key
        return {"t_s": t_ns * 1e-9, "step": self._steps, "planner": rec.planner,
                "new_plan": new, "criterion_value": crit, "waypoint_m": wp}

    def _task_msg(self, t_ns: int, rec) -> dict:
        return {"t_s": t_ns * 1e-9, "step": self._steps,
                "buffers_units": rec.buffers_units, "n_full": rec.n_full,
                "target": rec.target, "servicing": rec.servicing,
                "service_rate_bps": rec.service_rate_bps,
                "reward": rec.reward, "reward_terms": {k: rec.reward_terms[k]
                                                       for k in REWARD_TERMS},
                "failure": rec.failure}

    def _metrics_msg(self, t_ns: int, rec) -> dict:
        return {"t_s": t_ns * 1e-9, "step": self._steps, **rec.metrics}

    # -- the 3-D scene -------------------------------------------------------------------
    def _static_scene(self, t_ns: int) -> dict:
        stamp = _stamp(t_ns)
        bed_z = float(self.task.config.network.seabed_z_m)
        cx, cy = DOMAIN.x_m / 2, DOMAIN.y_m / 2
        corners = [(0.0, 0.0), (DOMAIN.x_m, 0.0), (DOMAIN.x_m, DOMAIN.y_m), (0.0, DOMAIN.y_m)]
        world = _entity(
            stamp, "world", "world",
            cubes=[
                {"pose": _pose((cx, cy, bed_z - 0.25)),
                 "size": {"x": DOMAIN.x_m, "y": DOMAIN.y_m, "z": 0.5},
                 "color": _rgba(0.76, 0.70, 0.50, 1.0)},
                {"pose": _pose((cx, cy, 0.0)),
                 "size": {"x": DOMAIN.x_m, "y": DOMAIN.y_m, "z": 0.05},
                 "color": _rgba(0.2, 0.45, 0.8, 0.15)},
            ],
            lines=[_line([_xyz((x, y, z)) for x, y in corners], _rgba(1.0, 1.0, 1.0, 0.6),
                         loop=True, thickness=1.5) for z in (0.0, bed_z)],
            texts=[_label("seabed", 0.0, _rgba(1, 1, 1, 0.5))])
        world["texts"][0]["pose"] = _pose((0.0, 0.0, bed_z))
        # vehicles: drawn in their own frames (moved by /tf), shaped as their MuJoCo visuals
        # (the render twin's geoms as Foxglove primitives) + a label
        from usvauv_mj.rendering.foxglove import vehicle_primitives
        from usvauv_mj.rendering.visuals import render_twin

        visual_model = render_twin(self.physics).model.ptr
        usv = _entity(stamp, "usv", "usv", frame_locked=True,
                      texts=[_label("USV", 2.0, _USV_COLOR)],
                      **vehicle_primitives(visual_model, "usv"))
        auvs = [_entity(stamp, f"auv{k}", f"auv{k}", frame_locked=True,
                        texts=[_label(f"AUV {k}", 1.5, _AUV_COLORS[k % 4])],
                        **vehicle_primitives(visual_model, f"auv{k}"))
                for k in range(self.n)]
        return {"deletions": [], "entities": [world, usv, *auvs, self._nodes_entity(stamp)]}

    def _record(self):
        rec = self.task.last_record
        if rec is None:
            raise ValueError("the task has emitted no record: call env.reset() first")
        return rec

    def _nodes_entity(self, stamp: dict) -> dict:
        rec = self._record()
        fill = rec.buffers_units / self.task.config.network.capacity_units
        positions = rec.node_positions_m  # drawn at the reset: the poses are made once
        if self._node_poses is None or self._node_poses[0] is not positions:
            self._node_poses = (positions, [_pose(p) for p in positions.tolist()])
        spheres = [{"pose": pose, "size": _NODE_SIZE, "color": _fill_color(f)}
                   for pose, f in zip(self._node_poses[1], fill.tolist(), strict=True)]
        return _entity(stamp, "world", "nodes", spheres=spheres)

    def _dynamic_scene(self, t_ns: int, true: np.ndarray) -> dict:
        stamp = _stamp(t_ns)
        rec = self._record()
        pts = []
        for k, node in enumerate(rec.target.tolist()):
            if node >= 0:
                pts += [_xyz(true[k]), _xyz(rec.node_positions_m[node])]
        entities = [self._nodes_entity(stamp),
                    _entity(stamp, "world", "targets",
                            lines=[_line(pts, _rgba(1.0, 1.0, 0.3, 0.5), 1.0, line_list=True)]
                            if pts else [])]
        # the paths since the last update, as persistent segments (constant cost per update)
        i = self._segment
        if len(self._path_usv) > 1:
            entities.append(_entity(stamp, "world", f"usv_path/{i}",
                                    lines=[_line(self._path_usv, _USV_COLOR)]))
        for k, path in enumerate(self._path_auv):
            if len(path) > 1:
                entities.append(_entity(stamp, "world", f"auv{k}_path/{i}",
                                        lines=[_line(path, _AUV_COLORS[k % 4])]))
        self._segment += 1
        self._path_usv = self._path_usv[-1:]
        self._path_auv = [p[-1:] for p in self._path_auv]
        return {"deletions": [], "entities": entities}

    # -- public ----------------------------------------------------------------------------
    def log_reset(self) -> None:
        """Logs the episode's initial state (step 0), the sensor field and the static scene."""
        self._steps = 0
        t_ns = self._t_ns()
        rec, net_cfg = self._record(), self.task.config.network
        self._send("/task/nodes", t_ns, {
            "t_s": t_ns * 1e-9, "step": 0,
            "positions_m": np.asarray(rec.node_positions_m, float),
            "rates_per_step": np.asarray(rec.node_rates_per_step, dtype=np.float64),
            "capacity_units": float(net_cfg.capacity_units),
            "bits_per_unit": float(net_cfg.bits_per_unit)})
        self._send("/scene", t_ns, self._static_scene(t_ns))
        self._log_state(t_ns)
        self._flush()

    def log_step(self) -> None:
        """Logs the state after one ``env.step()``."""
        self._steps += 1
        t_ns = self._t_ns()
        self._log_state(t_ns)
        if self._steps % self.config.flush_interval_steps == 0:
            self._flush()

    def _flush(self) -> None:
        """Closes the chunk in progress and commits the file (readable as it is on disk)."""
        self._writer.flush()
        self._sink.commit()

    def _log_state(self, t_ns: int) -> None:
        cfg, step = self.config, self._steps
        true = self.physics.auv_positions()
        self._send("/vehicles", t_ns, self._vehicles_msg(t_ns))
        self._send("/tf", t_ns, self._tf_msg(t_ns))
        self._last_tf_ns = t_ns
        water = self._water_msg(t_ns)
        if water is not None:
            self._send("/water", t_ns, water)
        if step == 1 or (step > 0 and step % cfg.field_interval_steps == 0):
            field = self._field_msg(t_ns)
            if field is not None:
                self._send("/water/field", t_ns, field)
        rec = self._record()
        loc = self._localisation_msg(t_ns, true, rec)
        self._send("/localisation", t_ns, loc)
        est = loc["estimate_m"]
        ok = np.isfinite(est).all(axis=1)
        self._send("/localisation/estimates", t_ns, {
            "timestamp": _stamp(t_ns), "frame_id": "world",
            "poses": [_pose(p) for p in est[ok].tolist()]})
        plan = self._planning_msg(t_ns, rec)
        self._send("/planning", t_ns, plan)
        if plan["new_plan"] and plan["waypoint_m"] is not None:
            x, y = plan["waypoint_m"]
            self._send("/planning/waypoint", t_ns, {
                "timestamp": _stamp(t_ns), "frame_id": "world", "pose": _pose((x, y, 0.0))})
        self._send("/task", t_ns, self._task_msg(t_ns, rec))
        self._send("/task/metrics", t_ns, self._metrics_msg(t_ns, rec))
        # paths for the scene
        usv_p = self.physics.data.ptr.xpos[self._usv_b].tolist()
        self._path_usv.append({"x": usv_p[0], "y": usv_p[1], "z": usv_p[2]})
        pose = self._path_last = _pose(usv_p)
        if self._path_seen % self._path_stride == 0:
            self._path_poses.append(pose)
            if len(self._path_poses) > cfg.path_max_poses:
                self._path_poses = self._path_poses[::2]
                self._path_stride *= 2
        self._path_seen += 1
        for k, p in enumerate(true.tolist()):
            self._path_auv[k].append({"x": p[0], "y": p[1], "z": p[2]})
        if step > 0 and step % cfg.scene_interval_steps == 0:
            self._send("/scene", t_ns, self._dynamic_scene(t_ns, true))
        if step > 0 and step % cfg.path_interval_steps == 0:
            self._send_path(t_ns)

    def _send_path(self, t_ns: int) -> None:
        poses = self._path_poses
        if poses and poses[-1] is not self._path_last:
            poses = [*poses, self._path_last]  # the path always reaches the USV
        self._send("/usv/path", t_ns, {"timestamp": _stamp(t_ns), "frame_id": "world",
                                       "poses": poses})

    def close(self, extra: dict | None = None) -> None:
        """Writes the ``episode_end`` metadata and the MCAP summary, and closes the file.

        Args:
            extra: more entries of the ``episode_end`` record (JSON-encoded).
        """
        if self._closed:
            return
        self._closed = True
        self._remove_observer()
        try:
            t_ns = self._t_ns()
            if self._steps % self.config.scene_interval_steps:
                self._send("/scene", t_ns, self._dynamic_scene(t_ns,
                                                               self.physics.auv_positions()))
            if self._steps % self.config.path_interval_steps:
                self._send_path(t_ns)
            rec = self.task.last_record
            end = {"steps": self._steps,
                   "metrics": None if rec is None else rec.metrics,
                   "failure": None if rec is None else rec.failure, "t_s": t_ns * 1e-9,
                   "message_count": self.message_count}
            end.update(extra or {})
            self._writer.add_metadata("episode_end", {k: dumps(v).decode()
                                                      for k, v in end.items()})
            self._writer.finish()
            self._sink.commit(final=True)
        finally:
            self._sink.close()

    def _abort_opening(self, reason: str) -> None:
        """Leaves a complete MCAP file with no messages and an ``episode_aborted`` record
        when opening the log failed or was interrupted (the file exists from the first
        instruction of ``__init__``: an empty file is not one that every reader reads).
        Never raises; closes the file."""
        sink = self._sink
        try:
            if sink.broken is None:
                sink.restart()  # whatever the half-opened writer held
                w = Writer(sink, compression=CompressionType.NONE)
                w.start(profile=PROFILE, library=f"usvauv-mj/{usvauv_mj.__version__}")
                w.add_metadata("episode_aborted", _aborted_record(0, 0.0, reason, 0, None, None))
                w.finish()
                sink.commit(final=True)
        except Exception:  # noqa: BLE001 - nothing more can be done for the file
            pass
        finally:
            sink.close()
            self._closed = True

    def abort(self, reason: str | None = None) -> None:
        """Ends the log after a crash or an interrupt: an ``episode_aborted`` metadata record
        (the reason, the steps and the metrics so far) and the MCAP summary, when the file
        can still be written; otherwise the file stays as it was at its last commit, which
        every MCAP reader reads. Never raises.

        Args:
            reason: why the episode stopped (e.g. ``"KeyboardInterrupt"``).
        """
        if self._closed:
            return
        self._closed = True
        self._remove_observer()
        try:
            if self._sink.broken is None:
                rec = getattr(self.task, "last_record", None)  # the last completed step
                self._writer.add_metadata("episode_aborted", _aborted_record(
                    self._steps, self._t_ns() * 1e-9, reason, self.message_count,
                    None if rec is None else rec.metrics, None if rec is None else rec.failure))
                self._writer.finish()
                self._sink.commit(final=True)
        except Exception:  # noqa: BLE001 - the file stays readable at its last commit
            pass
        finally:
            self._sink.close()

    def __enter__(self) -> McapLogger:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort(f"{exc_type.__name__}: {exc}")
