"""Every error the package raises, in one module, and what the CLI makes of each.

Imports nothing of the package: every layer raises these. Exit status (``cli``):

- **2, bad input** (:class:`InputError` and its subclasses): one line of at most
  :data:`MAX_MESSAGE_CHARS` characters naming the file and the field, nothing
  written. The line is made here, once: control characters escaped, a longer
  message cut with "...".
- **1, a run that failed** (:class:`RunError` and its subclasses, and the numerical
  failures below): one line saying what and when; no summary is written.
"""

from __future__ import annotations

MAX_MESSAGE_CHARS = 300  # one error line, file name included


def one_line(msg: str) -> str:
    """``msg`` as one printable line of at most :data:`MAX_MESSAGE_CHARS` characters."""
    if not msg.isprintable():
        msg = "".join(c if c.isprintable() else repr(c)[1:-1] for c in msg)
    if len(msg) > MAX_MESSAGE_CHARS:
        msg = msg[: MAX_MESSAGE_CHARS - 3] + "..."
    return msg


# --- bad input: exit status 2 --------------------------------------------------------

class InputError(ValueError):
    """Bad input (a file, a field, an argument): exit status 2, one line."""

    def __init__(self, message: str):
        super().__init__(one_line(str(message)))


class ScenarioError(InputError):
    """A scenario file or override is invalid (the message names the file and the
    field first)."""


class VehicleFileError(InputError):
    """A vehicle file is invalid (the message names the file and the field first)."""


class UsageError(InputError):
    """Bad command-line input."""


class OutputError(InputError):
    """An output could not be prepared or committed (one line naming the path)."""


class RecordingError(InputError):
    """A recording could not be written or read (truncated, corrupt, not an ``.rrd``)."""


class SweepError(InputError):
    """A sweep request that cannot be met; the message names the argument."""


class TuningError(ValueError):
    """A search that cannot run (bad grid, no passive reference) or found nothing."""


# --- models that cannot be built -----------------------------------------------------

class GeometryError(ValueError):
    """The linkage cannot be assembled (the four-bar does not close)."""


class LinearModelError(ValueError):
    """A linear-model request that cannot be met (bad shape, unstable loop, bad form)."""


class SynthesisError(ValueError):
    """The requested LQR design cannot be computed or does not stabilise."""


class RigBuildError(ValueError):
    """The rig's MJCF could not be built or compiled for this configuration."""


# --- runs that failed: exit status 1 -------------------------------------------------

class RunError(RuntimeError):
    """A run failed (diverged, controller fault, ...): exit status 1."""


class ControllerFault(RunError):
    """The controller produced a command that must not be applied (NaN, inf)."""


class SimulationDiverged(RuntimeError):
    """The simulation produced non-finite values or MuJoCo flagged instability."""


class ControllerError(ValueError):
    """A controller returned a value the rig cannot apply."""
