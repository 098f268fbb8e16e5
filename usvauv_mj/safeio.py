"""Safe outputs: atomic writes, no overwriting of what a command did not make, checked numbers.

Every command that writes files goes through :class:`OutputGuard`:

* **Atomic**: a file is written to a temporary name in its own folder, flushed, ``fsync``-ed
  and renamed over the target (``os.replace``), so a reader (or a crash) sees the old file or
  the new one, never half of one, and a failed write leaves no temporary file behind.
* **Ownership**: each folder a command writes into holds a manifest,
  ``.usvauv-mj-outputs.json``, with the name, the SHA-256 and the command of every file the
  project wrote there. A command may replace a file only if the manifest says *that command*
  made it and the file is unchanged since (same hash); anything else — a file of another
  command (``analyze --out RUN`` over ``run``'s own ``metrics.csv``), a file edited by hand, a
  file of unknown origin — is refused with :class:`OutputExistsError` unless ``force=True``
  (the CLI's ``--force``).
* **Up-front**: :meth:`OutputGuard.check` refuses before any work is done, so a long
  computation never ends in a refused write; folders that cannot be created or written give
  an ``OutputError`` that names the path.
* **One writer**: :class:`FolderLock` (an ``flock`` on ``.usvauv-mj.lock`` in the folder,
  released by the kernel when its process ends, however it ends) lets one command at a time
  write a run folder (``train``, ``train --resume``, ``evaluate --out``); a second is refused
  with :class:`FolderBusyError`, which names the holder (pid, host, command).

Also :func:`finite_number` / :func:`bounded_int`: the range checks used where numbers enter
(CLI options, configuration fields).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import numbers
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import orjson

from usvauv_mj.validate import FieldTypeError, check_field_types

__all__ = [
    "MANIFEST",
    "FieldTypeError",
    "FolderBusyError",
    "FolderLock",
    "LOCK_FILE",
    "OutputError",
    "OutputExistsError",
    "OutputGuard",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "arg_float",
    "arg_int",
    "bounded_int",
    "check_field_types",
    "check_output_file",
    "file_sha256",
    "finite_number",
    "save_figure",
]

MANIFEST = ".usvauv-mj-outputs.json"
"""Name of the per-folder manifest of the files the project wrote there."""
MAX_MANIFEST_BYTES = 4 * 2**20
"""A larger manifest is not read (it counts as none: every file in the folder is then of
unknown origin); one entry is ~120 bytes."""
LOCK_FILE = ".usvauv-mj.lock"
"""Name of the lock file of :class:`FolderLock` (removed by the holder when it is done)."""


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()  # what open() would give (mkstemp makes 0600 files)


class OutputError(OSError):
    """An output cannot be written (the folder is a file, read-only, ...); names the path."""


class OutputExistsError(OutputError, FileExistsError):
    """An output would replace a file the command did not make (``--force`` to allow)."""


class FolderBusyError(OutputError):
    """Another process writes into the folder now (:class:`FolderLock`); names it."""


class FolderLock:
    """One writer per folder: an exclusive ``flock`` on :data:`LOCK_FILE` in ``folder``.

    The lock is the kernel's: it is released when the holder's process ends, however it
    ends (a crash, SIGKILL), so a stale lock file never blocks anyone; the file only says
    who holds it (pid, host, command, since), for the message of the one refused. A clean
    :meth:`release` removes the file.

    Args:
        folder: the folder (created if missing).
        command: what holds it, e.g. ``usvauv-mj train td3``, for the message.

    Example::

        lock = FolderLock("runs/td3", "usvauv-mj train td3").acquire()
        try:
            ...  # write into runs/td3
        finally:
            lock.release()
    """

    def __init__(self, folder: str | os.PathLike, command: str) -> None:
        self.folder = Path(folder)
        self.command = command
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        """Takes the lock (at once or never: it does not wait).

        Raises:
            FolderBusyError: another process holds it.
            OutputError: the folder cannot be created or written.
        """
        import fcntl
        import json
        import socket
        import sys
        import time

        if self._fd is not None:
            return self
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the folder {self.folder}: "
                              f"{_describe_os_error(exc)}") from None
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, _FILE_MODE)
            except OSError as exc:
                raise OutputError(f"cannot write into {self.folder} (its lock file "
                                  f"{LOCK_FILE}): {_describe_os_error(exc)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # held by another open file: another writer
                holder = os.pread(fd, 4096, 0).decode("utf-8", "replace")
                os.close(fd)
                raise FolderBusyError(f"{self.folder} is in use by {_describe_holder(holder)};"
                                      " one writer at a time: wait for it to end (or stop "
                                      "it), or choose another folder") from None
            except OSError as exc:  # a file system without locks (ENOLCK, EINVAL)
                os.close(fd)
                raise OutputError(f"cannot lock {self.path} ({_describe_os_error(exc)}): "
                                  "this file system does not support flock") from None
            try:  # the file we locked must still be the folder's (a releaser unlinks it)
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                "argv": " ".join(sys.argv)[:500],
                "since": time.strftime("%Y-%m-%d %H:%M:%S")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Releases the lock and removes its file (idempotent)."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self._fd)  # closing the descriptor releases the flock
        self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _describe_holder(text: str) -> str:
    import json

    try:
        h = json.loads(text)
        return (f"{h.get('command', 'a usvauv-mj command')} (pid {h.get('pid')} on "
                f"{h.get('host')}, since {h.get('since')})")
    except (ValueError, TypeError, AttributeError):
        return "another process (it has not said which yet)"


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb"):
    """Opens a temporary file beside ``path``; on a clean exit it is fsync-ed and renamed
    over ``path``, on an exception it is removed (``path`` untouched).

    Args:
        path: the final file.
        mode: ``"wb"`` or ``"w"`` (text, UTF-8, ``newline=""``).

    Yields:
        The open temporary file.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)
        kw = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Writes ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _describe_os_error(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


class OutputGuard:
    """The outputs of one command in one folder: checked first, written atomically, recorded.

    Args:
        folder: where the files go (created if missing).
        command: the command's name (``run``, ``analyze``, ``sea``, ...), recorded per file.
        force: replace any existing file (the CLI's ``--force``).
        advice: what a refusal tells the user to do (default: another ``--out`` or
            ``--force``; a command without ``--force`` says what it has instead).

    Raises:
        OutputError: the folder cannot be created or is not writable.
    """

    def __init__(self, folder: str | os.PathLike, command: str, force: bool = False,
                 advice: str | None = None) -> None:
        self.folder = Path(folder)
        self.command = command
        self.force = bool(force)
        self.advice = advice or "choose another output (--out) or pass --force to replace"
        for parent in (self.folder, *self.folder.parents):
            if parent.exists():
                if not parent.is_dir():
                    raise OutputError(f"cannot write into {self.folder}: {parent} is a file, "
                                      "not a folder")
                break
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the folder {self.folder}: "
                              f"{_describe_os_error(exc)}") from None
        if not os.access(self.folder, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write into {self.folder}: permission denied")

    # -- manifest ------------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.folder / MANIFEST

    def _manifest(self) -> dict:
        try:
            with open(self.manifest_path, "rb") as f:
                raw = f.read(MAX_MANIFEST_BYTES + 1)
            if len(raw) > MAX_MANIFEST_BYTES:  # not ours: ours stays far smaller
                return {}
            data = orjson.loads(raw)
        except (OSError, orjson.JSONDecodeError):
            return {}
        files = data.get("files") if isinstance(data, dict) else None
        return files if isinstance(files, dict) else {}

    def owned(self, name: str) -> bool:
        """True if ``name`` was made by this command and is unchanged since."""
        entry = self._manifest().get(name)
        if not isinstance(entry, dict) or entry.get("command") != self.command:
            return False
        path = self.folder / name
        try:
            return file_sha256(path) == entry.get("sha256")
        except OSError:
            return False

    def check(self, names: Iterable[str]) -> None:
        """Refuses, before any work, to replace a file this command did not make.

        Args:
            names: file names (in :attr:`folder`) the command will write.

        Raises:
            OutputExistsError: one of them exists and is not this command's (and no force).
        """
        if self.force:
            return
        manifest = self._manifest()
        bad = []
        for name in names:
            path = self.folder / name
            if not (path.exists() or path.is_symlink()):
                continue
            entry = manifest.get(name)
            if (isinstance(entry, dict) and entry.get("command") == self.command
                    and path.is_file() and not path.is_symlink()
                    and file_sha256(path) == entry.get("sha256")):
                continue
            who = (f"made by '{entry.get('command')}'" if isinstance(entry, dict)
                   and entry.get("command") != self.command else
                   "changed since it was written" if isinstance(entry, dict)
                   else "not made by usvauv-mj")
            bad.append(f"{path} ({who})")
        if bad:
            raise OutputExistsError(
                f"usvauv-mj {self.command} would overwrite {', '.join(bad)}; {self.advice}")

    def _record(self, name: str, path: Path) -> None:
        files = self._manifest()
        files[name] = {"command": self.command, "sha256": file_sha256(path)}
        atomic_write_bytes(self.manifest_path, orjson.dumps({"files": files},
                                                            option=orjson.OPT_INDENT_2))

    # -- writing -------------------------------------------------------------------------
    def write_bytes(self, name: str, data: bytes) -> Path:
        """Writes one file atomically after :meth:`check`; records it in the manifest."""
        return self.write_with(name, lambda f: f.write(data))

    def write_text(self, name: str, text: str) -> Path:
        """Writes one UTF-8 text file (see :meth:`write_bytes`)."""
        return self.write_bytes(name, text.encode("utf-8"))

    def write_with(self, name: str, writer: Callable) -> Path:
        """Calls ``writer(binary file)`` into a temporary file, then renames it to ``name``.

        Raises:
            OutputExistsError: ``name`` is not this command's to replace.
            OutputError: the write failed (full disk, ...); nothing is left behind.
        """
        self.check([name])
        path = self.folder / name
        try:
            with atomic_write(path, "wb") as f:
                writer(f)
            self._record(name, path)
        except OutputError:
            raise
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {_describe_os_error(exc)}") from None
        return path

    def save_figure(self, name: str, fig, **savefig_kw) -> Path:
        """Saves a Matplotlib figure atomically (format from the name's suffix)."""
        fmt = Path(name).suffix.lstrip(".") or "png"
        return self.write_with(name, lambda f: fig.savefig(f, format=fmt, **savefig_kw))


# -- numbers --------------------------------------------------------------------------------
def finite_number(name: str, value, lo: float = -math.inf, hi: float = math.inf,
                  lo_open: bool = False, hi_open: bool = False, unit: str = "") -> float:
    """``value`` as a float, checked finite and in range.

    Raises:
        TypeError: not a real number (a bool, a string, None, ...).
        ValueError: NaN, infinite or out of range; the message names ``name``.
    """
    rng = (f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
           + (f" {unit}" if unit else ""))
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FieldTypeError(f"{name} = {value!r}; expected a finite number in {rng}")
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (
            hi_open and v == hi):
        raise ValueError(f"{name} = {value!r}; expected a finite number in {rng}")
    return v


def bounded_int(name: str, value, lo: int, hi: int) -> int:
    """``value`` as an int, checked in ``lo..hi``.

    Raises:
        TypeError: not an integer (bools, floats and strings are refused).
        ValueError: out of range; the message names ``name``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FieldTypeError(f"{name} = {value!r}; expected an integer in {lo}..{hi}")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{name} = {value!r}; expected an integer in {lo}..{hi}")
    return int(value)


def save_figure(fig, path: str | os.PathLike, command: str, force: bool = False,
                **savefig_kw) -> Path:
    """Saves a Matplotlib figure to ``path`` through an :class:`OutputGuard` of ``command``.

    Raises:
        OutputExistsError: ``path`` exists and ``command`` did not make it (and no force).
        OutputError: the folder cannot be created or written.
    """
    path = Path(path)
    return OutputGuard(path.parent, command, force).save_figure(path.name, fig, **savefig_kw)


def check_output_file(path: str | os.PathLike, command: str, force: bool = False,
                      advice: str | None = None) -> Path:
    """Refuses ``path`` before any work (see :meth:`OutputGuard.check`); returns it."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path} is a folder; expected a file name")
    OutputGuard(path.parent, command, force, advice).check([path.name])
    return path


# -- argparse types ---------------------------------------------------------------------------
def arg_float(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
              unit: str = ""):
    """An argparse ``type=`` for a finite float in range (a bad value: argparse's message)."""
    import argparse

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        try:
            return finite_number("value", v, lo, hi, lo_open=lo_open, unit=unit)
        except ValueError:
            rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")
            raise argparse.ArgumentTypeError(
                f"expected a finite number in {rng}, got {text!r}") from None

    parse.__name__ = "number"
    return parse


def arg_int(lo: int, hi: int):
    """An argparse ``type=`` for an integer in ``lo..hi``."""
    import argparse

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}, got "
                                             f"{text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}, got {v}")
        return v

    parse.__name__ = "integer"
    return parse
