"""What an actuator did over a run: tracking error, deadband, backlash, saturation.

The figures the summary's ``link`` block carries for the actuator itself (one
implementation, used by the linear model's and the rig's link drive):

- ``tracking_error_rms_rad``, ``tracking_error_peak_rad``: the angle the SAVGS block
  commanded at the link (its filtered output alpha, what the actuator is asked to
  reach) minus the link angle the actuator reached, per control step [rad];
- ``time_in_deadband_s``: time the hobby servo's motor was off in its deadband [s]
  (None for actuators without one);
- ``backlash_reversals``: how often the link changed flank in the gear play (None
  without backlash); ``time_in_play_s``: time the link touched neither flank [s]
  (the link is massless, so only with zero load; None without backlash);
- ``time_at_supply_limit_s``: time the DC motor's voltage sat at its supply [s]
  (None for the other actuators);
- ``actuator_parameters``: the actuator's parameters as run (its ``parameters()``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class ActuatorFigures:
    """The actuator's own figures over a run (see the module notes for each key)."""

    tracking_error_rms_rad: float
    tracking_error_peak_rad: float
    time_in_deadband_s: float | None
    backlash_reversals: int | None
    time_in_play_s: float | None
    time_at_supply_limit_s: float | None
    actuator_parameters: dict

    def to_dict(self) -> dict:
        return asdict(self)


def backlash_reversals(flank) -> int:
    """Changes of flank (-1 lower, +1 upper; 0, in the play, skipped) in ``flank``."""
    f = np.asarray(flank)
    f = f[f != 0]
    return int(np.count_nonzero(f[1:] != f[:-1]))


def actuator_figures(reference, angle, dt: float, *, parameters: dict,
                     deadband_time=None, flank=None, supply_limited=None) -> ActuatorFigures:
    """The figures of one run from its per-control-step series.

    Parameters
    ----------
    reference, angle : array_like
        Commanded and reached link angle per control step [rad].
    dt : float
        Control period [s].
    parameters : dict
        The actuator's parameters as run.
    deadband_time : array_like or None
        Time with the motor off in each step [s] (hobby servo).
    flank : array_like or None
        The link's flank in the play after each step (-1, 0, +1) (hobby servo).
    supply_limited : array_like or None
        Whether the supply limited each step (DC motor).
    """
    err = np.asarray(reference, dtype=float) - np.asarray(angle, dtype=float)
    rms = float(np.sqrt(np.mean(err**2))) if err.size else 0.0
    peak = float(np.max(np.abs(err))) if err.size else 0.0
    f = None if flank is None else np.asarray(flank)
    return ActuatorFigures(
        tracking_error_rms_rad=rms, tracking_error_peak_rad=peak,
        time_in_deadband_s=None if deadband_time is None else float(np.sum(deadband_time)),
        backlash_reversals=None if f is None else backlash_reversals(f),
        time_in_play_s=None if f is None else float(np.count_nonzero(f == 0) * dt),
        time_at_supply_limit_s=None if supply_limited is None else
        float(np.count_nonzero(supply_limited) * dt),
        actuator_parameters=dict(parameters))
