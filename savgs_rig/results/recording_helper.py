"""The helper process that imports the Rerun SDK while the run simulates.

:class:`RecordingWriter` starts it and hands it each write; ``_send``/``_receive``
are the pipe protocol (length-prefixed pickles), ``_serve`` its loop.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys

from savgs_rig.paths import REPO_ROOT as _REPO_ROOT
from savgs_rig.results.recording_writer import write_comparison_recording, write_recording

#: The functions a request may name (the module functions the helper runs).
_WRITERS = {"write_recording": write_recording,
            "write_comparison_recording": write_comparison_recording}


class RecordingWriter:
    """Writes recordings from a helper process that imports the Rerun SDK in advance.

    Create it when a run starts (``savgs-rig run`` without ``--no-record``); the
    helper imports the SDK while the run simulates. :meth:`write_recording` and
    :meth:`write_comparison_recording` take the module functions' arguments,
    send them to the helper (pickled, through a pipe) and return when the file is
    complete, raising what the write raised. If the helper cannot be started or
    dies, the write happens in this process instead, with the same result.
    Both return the file's SHA-256. The helper runs in its own session, so a
    Ctrl-C reaches only this process, which then kills and joins the helper
    (leaving the context manager with an exception does the same).
    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self):
        self._proc = None
        env = dict(os.environ)  # the helper imports this package from where we did
        env["PYTHONPATH"] = os.pathsep.join(
            [str(_REPO_ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c",
                 "from savgs_rig.results.recording_helper import _serve; _serve()"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                start_new_session=True)
        except OSError:
            self._proc = None

    def write_recording(self, path, trace, **kwargs) -> str:
        """As :func:`write_recording`, written by the helper process."""
        return self._call("write_recording", path, trace, kwargs)

    def write_comparison_recording(self, path, traces, **kwargs) -> str:
        """As :func:`write_comparison_recording`, written by the helper process."""
        return self._call("write_comparison_recording", path, traces, kwargs)

    def _call(self, name, path, data, kwargs) -> str:
        from savgs_rig.results.outputs import TempFile

        target = path if isinstance(path, TempFile) else str(path)
        reply = None
        if self._proc is not None and self._proc.poll() is None:
            try:
                _send(self._proc.stdin, (name, target, data, kwargs))
                reply = _receive(self._proc.stdout)
            except (OSError, EOFError, pickle.PickleError, struct.error):
                reply = None
        if reply is None:  # no helper: write here
            self.close()
            return _WRITERS[name](path, data, **kwargs)
        status, value = reply
        if status != "ok":
            raise value
        return value

    def close(self, *, kill: bool = False) -> None:
        """Stop the helper process: it exits when its input closes; ``kill``: at once."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if kill:
                proc.kill()
            else:
                proc.stdin.close()
            proc.wait(timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            proc.kill()
            proc.wait()
        finally:
            for stream in (proc.stdin, proc.stdout):
                try:
                    stream.close()
                except OSError:
                    pass

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(kill=exc_type is not None)

    def __del__(self):
        if getattr(self, "_proc", None) is not None:
            self.close()


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream):
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError("helper process closed its output")
    (size,) = struct.unpack("<Q", head)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("helper process closed its output mid-reply")
    return pickle.loads(data)


def _serve() -> None:
    """Helper process: import the SDK, then write each recording it is sent."""
    import rerun  # noqa: F401  (the point: paid before the first request)
    import rerun.blueprint  # noqa: F401

    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing may write into the reply stream
    while True:
        try:
            name, path, data, kwargs = _receive(stdin)
        except EOFError:
            return
        try:
            digest = _WRITERS[name](path, data, **kwargs)
            reply = ("ok", digest)
        except Exception as exc:  # sent back and raised in the caller
            try:
                pickle.dumps(exc)
                reply = ("error", exc)
            except Exception:
                reply = ("error", RuntimeError(f"{type(exc).__name__}: {exc}"))
        _send(stdout, reply)
