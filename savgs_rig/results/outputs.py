"""How savgs-rig commits its outputs: whole or not at all.

This module is the one place that creates, names, commits and removes output
files. The rules:

* **Temporary files** have unique names in the target folder
  (``<name>.<random>.part``), are created exclusively (``O_CREAT | O_EXCL |
  O_NOFOLLOW``, so never through a symlink planted at that name) with mode
  ``0o666`` (the umask applies as for any other tool: 0644 typically), and are
  removed on every error and on Ctrl-C.
* **A run's outputs are a pair**: ``summary.json`` and ``recording.rrd`` (a
  comparison: ``compare.json`` and ``recording.rrd``). The recording is written to
  its temporary file first and its SHA-256 computed; the JSON is written last and
  names the recording (``recording``: its file name, ``recording_sha256``: its
  digest; both ``null`` without a recording). :meth:`RunOutputs.commit` then
  renames, with SIGINT blocked so that Ctrl-C cannot split it: the old JSON is
  removed, the recording renamed in, the new JSON renamed in last. At every
  moment a JSON file in the folder names the recording beside it (or none).
* **Which recording belongs to whom**: ``summary.json`` and ``compare.json`` share
  the name ``recording.rrd``. A commit with a recording replaces it; if the
  *other* command's JSON is in the folder and names a recording, that JSON is
  removed too (its pair was overwritten). A commit without a recording removes
  an old ``recording.rrd`` unless the other command's JSON names one (then that
  recording is the other pair's and is left alone). So ``run --no-record`` never
  leaves a stale recording beside a new summary, and a ``compare`` never breaks a
  ``run`` pair it does not overwrite.
* **One run per folder**: :class:`RunOutputs` holds ``DIR/.savgs-rig.lock``
  (``fcntl.flock``, non-blocking) from before the run starts until after the
  commit; a second run into that folder fails at once with :class:`OutputError`.
  The lock file stays (removing it would let two runs lock different files).
* **Default folders** are ``runs/<safe_name(name)>``; :func:`default_folder`
  proves the resolved folder lies inside the resolved root.

Every failure is an :class:`OutputError`: one line naming the path (exit
status 2 in the CLI), and nothing half-written.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import secrets
import signal
import stat
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from savgs_rig.errors import OutputError

__all__ = ["OutputError", "TempFile", "RunOutputs", "FolderLock", "safe_name",
           "default_folder", "check_folder", "create_temp", "open_temp", "write_json_atomic",
           "write_files_atomic",
           "json_text", "jsonable", "sha256_file", "LOCK_NAME", "RECORDING", "SUMMARY",
           "COMPARE"]

LOCK_NAME = ".savgs-rig.lock"
RECORDING = "recording.rrd"
SUMMARY = "summary.json"
COMPARE = "compare.json"
PAIR_JSONS = (SUMMARY, COMPARE)
"""The JSON files that may name ``recording.rrd``."""

NAME_MAX = 80
"""Longest file name :func:`safe_name` returns."""

_FILE_MODE = 0o666
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)


# --------------------------------------------------------------------------- names and folders

def safe_name(name: str) -> str:
    """A scenario name reduced to a safe file name.

    Characters outside ``[A-Za-z0-9._-]`` become ``_`` (runs collapsed),
    leading dots and separators are dropped (no hidden, ``.`` or ``..`` names),
    and the result is at most :data:`NAME_MAX` characters; ``"run"`` if nothing
    is left.
    """
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name))
    s = re.sub(r"_+", "_", s).lstrip("._-")[:NAME_MAX].rstrip("._-")
    return s or "run"


def default_folder(name: str, root: str | os.PathLike = "runs", *parts: str) -> Path:
    """``root/<safe_name(name)>/<parts...>``, checked to resolve inside ``root``.

    Raises
    ------
    OutputError
        If the resolved folder is not inside the resolved root (e.g. a symlink
        at ``runs/<name>`` pointing elsewhere).
    """
    root = Path(root)
    folder = root / safe_name(name)
    for p in parts:
        folder = folder / safe_name(p)
    inside(folder, root)
    return folder


def inside(path: str | os.PathLike, root: str | os.PathLike) -> Path:
    """``path`` if it resolves inside ``root``; OutputError otherwise."""
    path, root = Path(path), Path(root)
    real, real_root = path.resolve(), root.resolve()
    if real != real_root and real_root not in real.parents:
        raise OutputError(f"{path}: resolves to {real}, outside the output root {root}")
    return path


def check_folder(folder: str | os.PathLike, names: tuple[str, ...] = (),
                 what: str = "--out") -> Path:
    """Check an output folder before anything runs.

    The folder must be a directory or not exist yet (then its first existing
    ancestor must be a writable directory); no component may be a dangling
    symlink; none of ``names`` inside it may be a directory.

    Raises
    ------
    OutputError
        One line naming the path and what is wrong with it.
    """
    folder = Path(folder)
    label = f"{what} {folder}" if what else str(folder)
    probe = folder
    while True:
        if os.path.lexists(probe):
            if not probe.exists():
                raise OutputError(f"{label}: {probe} is a dangling symlink")
            break
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{label}: {probe} exists and is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{label}: {probe} is not writable")
    if probe == folder:
        for name in names:  # a symlink at a file name is replaced, never followed
            p = folder / name
            if p.is_dir() and not p.is_symlink():
                raise OutputError(f"{label}: {p} is a directory, not a file")
    return folder


# --------------------------------------------------------------------------- temporary files

@dataclass(frozen=True)
class TempFile:
    """A temporary file created exclusively by :func:`create_temp`.

    ``dev``/``ino`` identify the file created, so that a writer opening ``path``
    (the recording helper process) can prove it writes into that file and not
    into whatever was put at that name since.
    """

    path: str
    dev: int
    ino: int

    def __fspath__(self) -> str:
        return self.path

    def __str__(self) -> str:
        return self.path


def _temp_name(name: str) -> str:
    return f"{name}.{secrets.token_hex(6)}.part"


def create_temp(folder: str | os.PathLike, name: str, *, dir_fd: int | None = None
                ) -> tuple[int, TempFile]:
    """Create ``folder/<name>.<random>.part`` exclusively; return (fd, TempFile).

    The fd is open for writing. ``O_EXCL | O_NOFOLLOW``: never an existing file,
    never through a symlink. Mode 0o666 before the umask.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC
    for _ in range(100):
        tmp = _temp_name(name)
        target = tmp if dir_fd is not None else os.path.join(folder, tmp)
        try:
            fd = os.open(target, flags, _FILE_MODE, dir_fd=dir_fd)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"{Path(folder) / tmp}: cannot create: "
                              f"{exc.strerror or exc}") from None
        st = os.fstat(fd)
        return fd, TempFile(os.path.join(os.fspath(folder), tmp), st.st_dev, st.st_ino)
    raise OutputError(f"{Path(folder) / name}: could not find a free temporary name")


def open_temp(temp: TempFile) -> int:
    """Open a :class:`TempFile` for writing (truncated), refusing anything else at its name.

    Never follows a symlink, never creates a file, and checks that the file is
    the regular file :func:`create_temp` made (same device and inode).
    """
    try:
        fd = os.open(temp.path, os.O_WRONLY | _NOFOLLOW | _CLOEXEC)
    except OSError as exc:
        raise OutputError(f"{temp.path}: cannot open the temporary file: "
                          f"{exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or (st.st_dev, st.st_ino) != (temp.dev, temp.ino):
        os.close(fd)
        raise OutputError(f"{temp.path}: not the temporary file created for this output")
    os.ftruncate(fd, 0)
    return fd


def write_fd(fd: int, data: bytes, *, path: str = "") -> str:
    """Write all of ``data`` to ``fd``, fsync, close; return its SHA-256 (hex)."""
    try:
        with os.fdopen(fd, "wb", closefd=True) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise OutputError(f"{path}: write failed: {exc.strerror or exc}") from None
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike, *, dir_fd: int | None = None) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    fd = os.open(os.fspath(path), os.O_RDONLY | _NOFOLLOW | _CLOEXEC, dir_fd=dir_fd)
    with os.fdopen(fd, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --------------------------------------------------------------------------- JSON

def jsonable(x):
    """``x`` with numpy values as Python ones and non-finite floats as None."""
    import numpy as np

    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


def json_text(data, *, indent: int | None = 2) -> str:
    """Valid JSON (null for NaN and infinities, never ``NaN``)."""
    return json.dumps(jsonable(data), indent=indent, allow_nan=False)


def write_json_atomic(path: str | os.PathLike, data) -> None:
    """Write JSON to a unique temporary file beside ``path``, then rename onto it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot create the folder: "
                          f"{exc.strerror or exc}") from None
    text = json_text(data) + "\n"
    fd, tmp = create_temp(path.parent, path.name)
    try:
        write_fd(fd, text.encode(), path=tmp.path)
        _replace(tmp.path, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp.path)
        raise


def write_files_atomic(folder: str | os.PathLike, blobs: Mapping[str, bytes],
                       remove: tuple[str, ...] = ()) -> list[Path]:
    """Write a set of files into ``folder``: all or none.

    Every file is written to its own unique temporary file in ``folder`` first;
    then, with SIGINT held, the names in ``remove`` are removed (stale files of an
    earlier set; missing ones are fine) and the temporary files renamed in, in the
    order of ``blobs`` (put the file whose presence means "complete" last). On any
    error before the renames the temporary files are removed and nothing changes.

    Returns
    -------
    list of Path
        The files written, in the order of ``blobs``.
    """
    folder = Path(folder)
    temps: list[tuple[str, TempFile]] = []
    try:
        for name, data in blobs.items():
            fd, t = create_temp(folder, name)
            temps.append((name, t))
            write_fd(fd, data, path=t.path)
        with sigint_blocked():
            for name in remove:
                _unlink_quiet(folder / name)
            for name, t in temps:
                _replace(t.path, folder / name)
        temps = []
    finally:
        for _, t in temps:
            with contextlib.suppress(OSError):
                os.unlink(t.path)
    return [folder / n for n in blobs]


def _replace(src, dst, *, dir_fd: int | None = None, where=None) -> None:
    try:
        os.replace(src, dst, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except OSError as exc:
        shown = Path(where) / dst if where is not None else dst
        raise OutputError(f"{shown}: cannot rename into place: "
                          f"{exc.strerror or exc}") from None


def _unlink_quiet(path, *, dir_fd: int | None = None, where=None) -> None:
    try:
        os.unlink(path, dir_fd=dir_fd)
    except FileNotFoundError:
        pass
    except OSError as exc:
        shown = Path(where) / path if where is not None else path
        raise OutputError(f"{shown}: cannot remove: {exc.strerror or exc}") from None


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """Hold SIGINT (Ctrl-C) back for the duration; delivered once when it ends.

    Two layers. The calling thread's signal mask blocks it, so no system call of the
    section is interrupted. But a SIGINT sent to the process goes to any thread that
    does not block it (threads that numpy, MuJoCo or an SDK started earlier), and
    CPython then runs the Python handler in the main thread at once, mask or not: so in
    the main thread the handler is also swapped for one that only records the signal,
    and a recorded signal is raised again after the old handler is back
    (tests/test_outputs.py runs it with a second thread)."""
    in_main = threading.current_thread() is threading.main_thread()
    caught: list[int] = []
    # None: a handler set from C, which Python cannot put back; then the mask alone
    old_handler = signal.getsignal(signal.SIGINT) if in_main else None
    swap = old_handler is not None
    mask = None
    try:
        if swap:
            signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
        if hasattr(signal, "pthread_sigmask"):
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        yield
    finally:
        # both calls below run pending Python handlers first, and another signal's
        # handler may raise there: the handler's restore must not be skipped
        try:
            if mask is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        finally:
            if swap:
                signal.signal(signal.SIGINT, old_handler)
        if swap and caught:
            signal.raise_signal(signal.SIGINT)


# --------------------------------------------------------------------------- lock

class FolderLock:
    """An exclusive, non-blocking ``flock`` on ``folder/.savgs-rig.lock``."""

    def __init__(self, folder: str | os.PathLike, *, dir_fd: int | None = None):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._dir_fd = dir_fd
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        import fcntl

        try:
            fd = os.open(LOCK_NAME if self._dir_fd is not None else self.path,
                         os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, _FILE_MODE,
                         dir_fd=self._dir_fd)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot open the lock file: "
                              f"{exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(f"{self.folder}: in use by another savgs-rig run (lock "
                                  f"{self.path} is held); wait for it or choose another "
                                  "--out") from None
            raise OutputError(f"{self.path}: cannot lock: {exc.strerror or exc}") from None
        self._fd = fd
        return self

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)  # closing the only descriptor releases the flock

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


# --------------------------------------------------------------------------- run outputs

class RunOutputs:
    """The outputs of one run (or comparison) in one folder, committed as a whole.

    Use as a context manager around the whole run::

        with RunOutputs(out) as outs:          # folder created, lock taken
            ...simulate...
            tmp = outs.temp("recording.rrd")   # exclusive, unique, empty
            writer.write_recording(tmp, ...)   # the helper writes into it
            outs.commit({"recording.rrd": tmp, "summary.json": summary})

    On leaving the block (error, Ctrl-C or after the commit) every temporary
    file still present is removed and the lock released. Without a commit the
    folder's old files are untouched.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self._dir_fd: int | None = None
        self._lock: FolderLock | None = None
        self._temps: list[TempFile] = []
        self._created = False
        self.committed: dict[str, Path] = {}

    # context ---------------------------------------------------------------
    def __enter__(self) -> RunOutputs:
        self._created = not os.path.lexists(self.folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.folder}: cannot create the output folder: "
                              f"{exc.strerror or exc}") from None
        try:
            self._dir_fd = os.open(self.folder, os.O_RDONLY | _DIRECTORY | _CLOEXEC)
        except OSError as exc:
            raise OutputError(f"{self.folder}: cannot open the output folder: "
                              f"{exc.strerror or exc}") from None
        try:
            self._lock = FolderLock(self.folder, dir_fd=self._dir_fd).acquire()
        except BaseException:
            os.close(self._dir_fd)
            self._dir_fd = None
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Remove leftover temporary files, release the lock.

        A folder this object created and never committed to is removed again
        (lock file included, while the lock is still held), so a failed or
        interrupted run into a new folder leaves nothing behind.
        """
        with sigint_blocked():
            for t in self._temps:
                with contextlib.suppress(OSError):
                    os.unlink(os.path.basename(t.path), dir_fd=self._dir_fd)
            self._temps = []
            if self._created and not self.committed and self._dir_fd is not None:
                with contextlib.suppress(OSError):
                    os.unlink(LOCK_NAME, dir_fd=self._dir_fd)
                    os.rmdir(self.folder)  # only if empty: someone else's files stay
            if self._lock is not None:
                self._lock.release()
                self._lock = None
            if self._dir_fd is not None:
                os.close(self._dir_fd)
                self._dir_fd = None

    # files -----------------------------------------------------------------
    def temp(self, name: str) -> TempFile:
        """An empty temporary file for ``name``, created exclusively in the folder."""
        self._need_open()
        fd, t = create_temp(self.folder, name, dir_fd=self._dir_fd)
        os.close(fd)
        self._temps.append(t)
        return t

    def commit(self, files: Mapping[str, object]) -> dict[str, Path]:
        """Commit a pair: temporary files (TempFile) and JSON documents (dict).

        ``files`` maps final names to a :class:`TempFile` from :meth:`temp` (or
        ``(TempFile, sha256)`` to check the writer's digest) or to a dict to be
        written as JSON. Every JSON document gets ``recording`` (file name) and
        ``recording_sha256`` of the recording committed with it, or None for
        both. Temporary files are all complete before the first rename; the
        renames (and removals, see the module's rules) run with SIGINT blocked.

        Returns
        -------
        dict
            Final name -> path of each committed file.
        """
        self._need_open()
        blobs: dict[str, tuple[TempFile, str]] = {}
        docs: dict[str, dict] = {}
        for name, value in files.items():
            if "/" in name or name in ("", ".", "..", LOCK_NAME):
                raise OutputError(f"{self.folder / name}: not a plain output file name")
            expect = None
            if isinstance(value, tuple):
                value, expect = value
            if isinstance(value, TempFile):
                if value not in self._temps:
                    raise OutputError(f"{value.path}: not a temporary file of {self.folder}")
                digest = sha256_file(os.path.basename(value.path), dir_fd=self._dir_fd)
                if expect is not None and digest != expect:
                    raise OutputError(f"{value.path}: changed after it was written (SHA-256 "
                                      f"{digest}, the writer reported {expect})")
                blobs[name] = (value, digest)
            elif isinstance(value, Mapping):
                docs[name] = dict(value)
            else:
                raise OutputError(f"{self.folder / name}: cannot commit a "
                                  f"{type(value).__name__}")
        if len(blobs) > 1 or (blobs and RECORDING not in blobs):
            raise OutputError(f"{self.folder}: a commit holds at most one file, "
                              f"{RECORDING}; found {sorted(blobs)}")
        rec = blobs.get(RECORDING)
        for doc in docs.values():
            doc["recording"] = RECORDING if rec else None
            doc["recording_sha256"] = rec[1] if rec else None
        staged: dict[str, TempFile] = {}
        for name, doc in docs.items():
            text = json_text(doc) + "\n"
            fd, t = create_temp(self.folder, name, dir_fd=self._dir_fd)
            self._temps.append(t)
            write_fd(fd, text.encode(), path=t.path)
            staged[name] = t
        removals = self._removals(set(docs), has_recording=rec is not None)
        d = self._dir_fd
        with sigint_blocked():
            for name in list(docs) + removals:  # old JSON first: never beside a new recording
                _unlink_quiet(name, dir_fd=d, where=self.folder)
            if rec is not None:
                _replace(os.path.basename(rec[0].path), RECORDING, dir_fd=d, where=self.folder)
                self._temps.remove(rec[0])
            for name, t in staged.items():  # JSON last: its presence means complete
                _replace(os.path.basename(t.path), name, dir_fd=d, where=self.folder)
                self._temps.remove(t)
            with contextlib.suppress(OSError):
                os.fsync(d)
        self.committed = {name: self.folder / name for name in [*blobs, *docs]}
        return dict(self.committed)

    def _removals(self, writing: set[str], *, has_recording: bool) -> list[str]:
        """Files a commit removes beyond the ones it replaces (the module's rules)."""
        others = [n for n in PAIR_JSONS if n not in writing and self._names_recording(n)]
        if has_recording:
            return others  # their recording is being overwritten: their pair is gone
        if others:
            return []  # the recording is another pair's: leave both
        return [RECORDING] if self._exists(RECORDING) else []

    def _exists(self, name: str) -> bool:
        try:
            os.stat(name, dir_fd=self._dir_fd, follow_symlinks=False)
            return True
        except FileNotFoundError:
            return False

    def _names_recording(self, name: str) -> bool:
        """Whether the JSON ``name`` in the folder exists and names a recording."""
        if not self._exists(name):
            return False
        try:
            fd = os.open(name, os.O_RDONLY | _NOFOLLOW | _CLOEXEC, dir_fd=self._dir_fd)
            with os.fdopen(fd, "rb") as f:
                doc = json.loads(f.read())
        except (OSError, ValueError):
            return True  # unreadable: assume it does, so it is not silently broken
        return isinstance(doc, dict) and doc.get("recording") is not None

    def _need_open(self) -> None:
        if self._dir_fd is None:
            raise OutputError(f"{self.folder}: outputs not opened (use RunOutputs as a "
                              "context manager)")
