"""Reading a log back, streaming and tolerant: a truncated file gives what it holds.

The reader walks the file's records in order (``mcap.stream_reader.StreamReader``), so it
needs neither the summary nor the footer: a file whose writer was killed reads up to its last
complete chunk, and :attr:`RunLog.complete` / :attr:`RunLog.problems` say what was missing.

It is also safe on hostile files, in time and in memory:

* **bytes**: chunks are decompressed by this module with a bound on the output
  (:data:`MAX_CHUNK_BYTES` per chunk and :data:`MAX_EXPANSION` times the file's size in all,
  at least :data:`MIN_TOTAL_BYTES`), so a small crafted file cannot expand into gigabytes (a
  "decompression bomb"); a record longer than the file is damage, not an allocation; a
  chunk's records are decoded one at a time, not listed;
* **objects**: JSON is decoded into Python objects only within a budget of
  :data:`MAX_OBJECTS_PER_BYTE` objects per byte of file (at least :data:`MIN_OBJECTS`),
  counted from the bytes of each message *before* it is parsed (every value needs a ``,``,
  ``[``, ``{`` or ``:`` before it, so their count bounds the objects) and each message
  counts for its own record; ``[{},{},...]`` packed into lz4 chunks (three bytes a dict of
  64) therefore ends the reading at the budget, like damage, instead of building a
  hundred million dicts. A real log uses ~0.15 objects per byte of file.

:func:`repair_log` rewrites whatever is readable into a complete file.
"""

from __future__ import annotations

import io
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import orjson
from mcap.data_stream import ReadDataStream
from mcap.exceptions import InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

__all__ = ["LogError", "MAX_CHUNK_BYTES", "MAX_EXPANSION", "MIN_TOTAL_BYTES",
           "MAX_OBJECTS_PER_BYTE", "MIN_OBJECTS", "ObjectBudget", "RunLog", "iter_records",
           "read_log", "repair_log", "validate_log"]

MAX_CHUNK_BYTES = 64 * 2**20
"""Largest uncompressed chunk read (bytes); the logger writes ~0.5 MiB chunks
(``LogConfig.chunk_size_bytes``, at most this)."""
MAX_EXPANSION = 100
"""Most uncompressed bytes per byte of file (the logger's lz4 chunks expand ~4-8 x)."""
MIN_TOTAL_BYTES = 256 * 2**20
"""Uncompressed bytes any file may expand to, whatever its size."""
MAX_OBJECTS_PER_BYTE = 1
"""Python objects (JSON values and keys, and 3 per message: the message, its tuple and its
time) the reader may build per byte of file; a real log needs ~0.15."""
MIN_OBJECTS = 2**21
"""Objects any file may build, whatever its size (2 M: ~150 MB of empty dicts at worst)."""


class LogError(ValueError):
    """The file is missing, not an MCAP file, or holds nothing usable."""


@dataclass
class RunLog:
    """The decoded content of one log.

    Attributes:
        path: the file.
        metadata: metadata records by name, each value JSON-decoded (``usvauv_mj`` at the
            start, ``episode_end`` at a clean close).
        messages: per topic, ``(log_time_ns, message)`` in file order.
        schemas: per topic, ``(schema name, JSON Schema)``.
        complete: the file ends with an MCAP summary and footer (the writer closed it; the
            logger's commit trailer, a footer without a summary, does not count).
        problems: what was wrong or missing, in words.
    """

    path: Path
    metadata: dict[str, dict] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, dict]]] = field(default_factory=dict)
    schemas: dict[str, tuple[str, dict]] = field(default_factory=dict)
    complete: bool = False
    problems: list[str] = field(default_factory=list)

    def topic(self, name: str) -> list[dict]:
        """The messages of ``name`` (empty if none were logged)."""
        return [m for _, m in self.messages.get(name, [])]

    def times_s(self, name: str) -> np.ndarray:
        """The log times (s, simulated) of the messages of ``name``."""
        return np.array([t for t, _ in self.messages.get(name, [])], dtype=np.int64) * 1e-9

    @property
    def start(self) -> dict:
        """The ``usvauv_mj`` metadata record (empty if the file has none)."""
        return self.metadata.get("usvauv_mj", {})

    @property
    def end(self) -> dict | None:
        """The ``episode_end`` metadata record, or None (the run did not close its log)."""
        return self.metadata.get("episode_end")


class ObjectBudget:
    """How many Python objects decoding a file may still build (see the module docstring).

    Args:
        file_size: the file's size in bytes.
    """

    def __init__(self, file_size: int) -> None:
        self.limit = max(MIN_OBJECTS, MAX_OBJECTS_PER_BYTE * int(file_size))
        self.left = self.limit

    def take(self, n: int) -> None:
        """Spends ``n`` objects.

        Raises:
            McapError: the budget is spent (the reading ends there, like damage).
        """
        self.left -= n
        if self.left < 0:
            raise McapError(f"the file's JSON would build more than {self.limit} Python "
                            f"objects ({MAX_OBJECTS_PER_BYTE} per byte of file, at least "
                            f"{MIN_OBJECTS}); the rest is not decoded")

    def loads(self, data):
        """``orjson.loads(data)`` once its worst-case object count is paid for."""
        b = data.encode() if isinstance(data, str) else bytes(data)
        self.take(1 + b.count(b",") + b.count(b"[") + b.count(b"{") + b.count(b":"))
        return orjson.loads(b)


def _decode_metadata(record: Metadata, budget: ObjectBudget) -> dict:
    out = {}
    for k, v in record.metadata.items():
        budget.take(2)
        try:
            out[k] = budget.loads(v)
        except orjson.JSONDecodeError:
            out[k] = v
    return out


def _decompress(chunk: Chunk, limit: int) -> bytes:
    """The chunk's records, decompressed with at most ``min(declared size, limit)`` bytes of
    output (a chunk that expands further is refused, not allocated)."""
    size = int(chunk.uncompressed_size)
    if size > limit:
        raise McapError(f"a chunk declares {size} bytes uncompressed, more than the "
                        f"{limit} this file may expand to")
    if chunk.compression == "":
        data = bytes(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard

        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as r:
            data = r.read(size + 1)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    else:
        raise McapError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) != size:
        raise McapError(f"a chunk holds {'more' if len(data) > size else 'fewer'} bytes than "
                        f"the {size} it declares")
    return data


def iter_records(f, file_size: int):
    """The records of an MCAP stream in file order, chunks opened with bounded output.

    Args:
        f: the file, open for binary reading at its start.
        file_size: its size in bytes (bounds records and the total expansion).

    Yields:
        ``mcap.records`` objects (the records inside chunks, not the chunks).

    Raises:
        McapError, InvalidMagic, EndOfFile, ...: the file is damaged from there on.
    """
    budget = max(MIN_TOTAL_BYTES, MAX_EXPANSION * file_size)
    reader = StreamReader(f, emit_chunks=True, validate_crcs=True,
                          record_size_limit=max(file_size, 64))
    for record in reader.records:
        if isinstance(record, Chunk):
            data = _decompress(record, min(MAX_CHUNK_BYTES, budget))
            budget -= len(data)
            if record.uncompressed_crc != 0 and zlib.crc32(data) != record.uncompressed_crc:
                raise McapError("a chunk's CRC does not match its content")
            yield from _chunk_records(data)
        else:
            yield record


def _chunk_records(data: bytes):
    """The records of a decompressed chunk, one at a time (``mcap.stream_reader.
    breakup_chunk`` lists them all first: millions of tiny records in one chunk)."""
    stream = ReadDataStream(io.BytesIO(data))
    end = len(data)
    while stream.count < end:
        if end - stream.count < 9:
            raise McapError("a chunk ends inside a record header")
        opcode = stream.read1()
        length = stream.read8()
        if length > end - stream.count:
            raise McapError(f"a chunk record declares {length} bytes, more than the chunk "
                            "holds")
        start = stream.count
        if opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.MESSAGE:
            if length < 22:
                raise McapError(f"a message record of {length} bytes (at least 22)")
            yield Message.read(stream, length)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        else:  # unknown chunk record type
            stream.read(length)
        if stream.count != start + length:
            raise McapError(f"a chunk record (opcode {opcode}) is not the {length} bytes it "
                            "declares")


def read_log(path: str | os.PathLike, topics: set[str] | None = None) -> RunLog:
    """Reads a log, tolerating truncation.

    Args:
        path: the ``.mcap`` file.
        topics: read only these topics (default: all).

    Returns:
        The :class:`RunLog`; a truncated or damaged file gives the messages before the damage,
        ``complete = False`` and the reason in ``problems``.

    Raises:
        LogError: no such file, not an MCAP file, or a file without a single readable record.
    """
    p = Path(path)
    if not p.exists():
        raise LogError(f"{p}: no such file")
    if not p.is_file():
        raise LogError(f"{p}: not a file")
    log = RunLog(path=p)
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    n_records = 0
    bad_json = 0
    try:
        f = open(p, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise LogError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    budget = ObjectBudget(p.stat().st_size)
    with f:
        try:
            for record in iter_records(f, p.stat().st_size):
                n_records += 1
                if isinstance(record, Schema):
                    budget.take(8)
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    budget.take(8)
                    channels[record.id] = record
                    schema = schemas.get(record.schema_id)
                    if schema is not None:
                        try:
                            body = budget.loads(schema.data) if schema.data else {}
                        except orjson.JSONDecodeError:
                            body = {}
                        log.schemas[record.topic] = (schema.name, body)
                elif isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is None:
                        raise McapError(f"message on unknown channel {record.channel_id}")
                    if topics is not None and ch.topic not in topics:
                        continue
                    budget.take(3)  # the tuple, its time and the list's slot
                    try:
                        msg = budget.loads(record.data)
                    except orjson.JSONDecodeError:
                        bad_json += 1
                        continue
                    log.messages.setdefault(ch.topic, []).append((record.log_time, msg))
                elif isinstance(record, Metadata):
                    log.metadata[record.name] = _decode_metadata(record, budget)
                elif isinstance(record, Footer):
                    # the logger's commit trailer has no summary: only close() writes one
                    log.complete = record.summary_start != 0
        except InvalidMagic:
            if n_records == 0:
                raise LogError(f"{p}: not an MCAP file (its first bytes are not the MCAP "
                               f"magic)") from None
            log.problems.append("the file does not end with the MCAP magic")
        except Exception as exc:  # noqa: BLE001 - any damage ends the stream, keep the rest
            if n_records == 0:
                raise LogError(f"{p}: not a readable MCAP file ({type(exc).__name__}: "
                               f"{exc})") from None
            n_msgs = sum(len(v) for v in log.messages.values())
            log.problems.append(
                f"the file is truncated or damaged after {n_msgs} messages "
                f"({type(exc).__name__}{': ' + str(exc) if str(exc) else ''}); "
                f"read up to the last complete chunk")
    if bad_json:
        log.problems.append(f"{bad_json} messages were not valid JSON and were skipped")
    if not log.complete and not log.problems:
        log.problems.append("the file has no MCAP summary (the writer did not finish it; "
                            "read up to its last commit)")
    if "usvauv_mj" not in log.metadata:
        log.problems.append("no 'usvauv_mj' metadata record: not a usvauv-mj log?")
    aborted = log.metadata.get("episode_aborted")
    if aborted is not None:
        log.problems.append(f"the episode was aborted after {aborted.get('steps')} steps "
                            f"({aborted.get('reason')})")
    elif log.end is None:
        log.problems.append("no 'episode_end' record: the run was interrupted before the "
                            "end of its episode")
    return log


def repair_log(src: str | os.PathLike, dst: str | os.PathLike) -> dict:
    """Rewrites everything readable in ``src`` into a new, complete MCAP file ``dst`` (with a
    summary and indexes), for readers that need one; ``src`` is left untouched.

    Args:
        src: a log, e.g. truncated by a crash or written by another tool.
        dst: the new file; it must not exist.

    Returns:
        ``{"messages": int, "metadata": int, "complete": bool, "problem": str | None}``:
        what was copied, whether ``src`` was complete, and the damage that ended the copy.

    Raises:
        LogError: ``src`` is missing, a folder, or holds no readable record or no readable
            message (then nothing is written: a copy without messages repairs nothing).
        FileExistsError: ``dst`` exists.
    """
    from mcap.writer import CompressionType, Writer

    from usvauv_mj.safeio import atomic_write

    p, out = Path(src), Path(dst)
    if p.is_dir():
        raise LogError(f"{p}: a folder, not a log file")
    if not p.is_file():
        raise LogError(f"{p}: no such file")
    if out.exists() or out.is_symlink():
        raise FileExistsError(f"{out} exists; choose another output")
    counts = {"messages": 0, "metadata": 0, "complete": False, "problem": None}
    n_records = 0
    with open(p, "rb") as f, atomic_write(out) as g:
        w = Writer(g, compression=CompressionType.LZ4)
        w.start(profile="", library="usvauv-mj log repair")
        schema_ids: dict[int, int] = {0: 0}
        channel_ids: dict[int, int] = {}
        try:
            for record in iter_records(f, p.stat().st_size):
                n_records += 1
                if isinstance(record, Schema):
                    schema_ids[record.id] = w.register_schema(record.name, record.encoding,
                                                              record.data)
                elif isinstance(record, Channel):
                    channel_ids[record.id] = w.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    w.add_message(channel_ids[record.channel_id], record.log_time,
                                  record.data, record.publish_time, record.sequence)
                    counts["messages"] += 1
                elif isinstance(record, Metadata):
                    w.add_metadata(record.name, dict(record.metadata))
                    counts["metadata"] += 1
                elif isinstance(record, Footer):
                    counts["complete"] = True
        except Exception as exc:  # noqa: BLE001 - the damage ends the copy
            if n_records == 0:
                raise LogError(f"{p}: not a readable MCAP file ({type(exc).__name__}: "
                               f"{exc})") from None
            counts["problem"] = f"{type(exc).__name__}: {exc}" if str(exc) else type(
                exc).__name__
        if counts["messages"] == 0:  # raised inside the atomic write: nothing is left behind
            raise LogError(f"{p}: no readable message to copy" + (
                f" (the file is damaged from its start: {counts['problem']})"
                if counts["problem"] else "") + f"; {out} not written")
        w.finish()
    return counts


def validate_log(log: RunLog, max_errors: int = 20) -> list[str]:
    """Validates every message against its channel's embedded JSON Schema.

    Args:
        log: a log read with :func:`read_log`.
        max_errors: stop after this many errors.

    Returns:
        The errors, ``"topic[i]: message"`` (empty when every message validates).

    Raises:
        ImportError: ``jsonschema`` is not installed (a dev dependency).
    """
    import jsonschema

    errors: list[str] = []
    for topic, msgs in log.messages.items():
        name, schema = log.schemas.get(topic, ("", {}))
        if not schema:
            errors.append(f"{topic}: no schema")
            continue
        cls = jsonschema.validators.validator_for(schema)
        cls.check_schema(schema)
        validator = cls(schema)
        for i, (_, m) in enumerate(msgs):
            err = jsonschema.exceptions.best_match(validator.iter_errors(m))
            if err is not None:
                errors.append(f"{topic}[{i}] ({name}): {err.message} at "
                              f"{'/'.join(map(str, err.absolute_path))}")
                if len(errors) >= max_errors:
                    return errors
    return errors
