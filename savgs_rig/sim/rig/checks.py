"""The rig's run checks: MuJoCo's warnings, a finite state, a closed wishbone loop.

Each check raises :class:`~savgs_rig.errors.SimulationDiverged` with the simulated
time of the failure; :func:`warning_summary` makes the one line that reports
MuJoCo's warnings.
"""

from __future__ import annotations

from contextlib import contextmanager

import mujoco
import numpy as np

from savgs_rig.errors import SimulationDiverged

# A loop residual above this [m] means the step no longer resolves the constraints
# (measured: 0.4 um at the default step, 40-240 um where a too-coarse step turns
# the run into numerical garbage without a MuJoCo warning).
LOOP_BROKEN = 1e-5


@contextmanager
def collect_mujoco_warnings():
    """Catch MuJoCo's warning messages instead of printing each (process-global).

    Yields the list the messages are appended to; the previous handler is restored
    on exit. :func:`warning_summary` turns them and the data's counters into one line.
    """
    got: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(got.append)
    try:
        yield got
    finally:
        mujoco.set_mju_user_warning(previous)


def message_count(messages: list[str], noun: str = "message") -> str:
    """'<n> <noun>(s); first: <the first>' for a non-empty list of MuJoCo messages."""
    n = len(messages)
    return f"{n} {noun}{'s' if n != 1 else ''}; first: {messages[0].strip()!r}"


def warning_summary(d: mujoco.MjData | None, messages: list[str] | None = None) -> str:
    """One line: each MuJoCo warning type with its count (``d.warning[i].number``)
    and, if ``messages`` is given, how many messages MuJoCo emitted and the first of
    them; '' if there is nothing to say."""
    counts = warning_counts(d) if d is not None else {}
    parts = [f"{k} x{v}" for k, v in counts.items() if v > 0]
    if not parts and not messages:
        return ""
    line = f"MuJoCo warnings: {', '.join(parts) or 'none counted in the run data'}"
    if messages:
        line += f" ({message_count(messages)})"
    return line


def warning_counts(d: mujoco.MjData) -> dict[str, int]:
    """Count of each MuJoCo warning type in ``d``, keyed by its short name."""
    return {mujoco.mjtWarning(i).name.removeprefix("mjWARN_").lower(): int(d.warning[i].number)
            for i in range(int(mujoco.mjtWarning.mjNWARNING))}


def check_finite(d: mujoco.MjData, t: float, where: str) -> None:
    """Raise SimulationDiverged if MuJoCo flagged a bad qacc/qpos/qvel or the state is
    not finite; ``t`` [s] and ``where`` go into the message."""
    bad = [mujoco.mjtWarning(i).name for i in (mujoco.mjtWarning.mjWARN_BADQACC,
                                               mujoco.mjtWarning.mjWARN_BADQPOS,
                                               mujoco.mjtWarning.mjWARN_BADQVEL)
           if d.warning[i].number > 0]
    if bad or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
        raise SimulationDiverged(
            f"the multibody simulation diverged during {where} at t = {t:.4f} s "
            f"({warning_summary(d) or 'no MuJoCo warning'}; non-finite state)")


def check_run(d: mujoco.MjData, recorded: np.ndarray, first: int, t: float,
              sample_dt: float) -> None:
    """Raise SimulationDiverged, with the time of the first bad sample, if the run blew up.

    ``recorded`` holds the samples since the last check, the first being number
    ``first``; ``t`` [s] is the time now, ``sample_dt`` [s] the sampling period.
    """
    finite = np.all(np.isfinite(recorded), axis=1)
    if np.all(finite):
        try:
            check_finite(d, t, "the run")
        except SimulationDiverged:
            pass
        else:
            return
    t_bad = (first + float(np.argmax(~finite))) * sample_dt if not np.all(finite) else t
    check_finite(d, t_bad, "the run")
    raise SimulationDiverged(
        f"the multibody simulation diverged during the run at t = {t_bad:.4f} s "
        f"(non-finite sensor values)")


def check_loop(loop_residual: np.ndarray, sample_dt: float, timestep: float) -> None:
    """Raise SimulationDiverged if the wishbone loop opened beyond :data:`LOOP_BROKEN`.

    ``loop_residual`` [m] per sample, ``sample_dt`` [s] its period, ``timestep`` [s]
    the physics step (named in the message).
    """
    worst = float(np.max(loop_residual))
    if worst > LOOP_BROKEN:
        bad = int(np.argmax(loop_residual > LOOP_BROKEN))
        raise SimulationDiverged(
            f"the multibody simulation diverged at t = {bad * sample_dt:.4f} s: the wishbone "
            f"loop opened by {worst * 1e6:.1f} um (expected < 1 um; above "
            f"{LOOP_BROKEN * 1e6:.0f} um the step {timestep} s does not resolve the "
            f"constraints: use a finer timestep)")


def grid(step: float, timestep: float, what: str) -> int:
    """``step / timestep`` as an int; ValueError if ``step`` [s] is not a positive
    multiple of ``timestep`` [s] (``what`` names it in the message)."""
    n = step / timestep
    if abs(n - round(n)) > 1e-6 * n or round(n) < 1:
        raise ValueError(f"{what} = {step} s must be a positive multiple of the timestep "
                         f"{timestep} s")
    return int(round(n))
