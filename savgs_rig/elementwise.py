"""Selections that work on floats and on numpy arrays alike: one step's maths, two paths.

The per-step maths of the link drive (``control.savgs_block.block_step``,
``hardware.servo.servo_step``, ``hardware.actuator_common.end_stop``) is written once,
with plain arithmetic and comparisons, which give identical results on Python floats
and on float64 arrays (elementwise IEEE operations). Its branches go through the two
selections here, passed in by the caller: :func:`pick` and :func:`clamp` on floats
(one run's control call, as fast as an ``if``), :func:`pick_arrays` and
:func:`clamp_arrays` on arrays (many runs of one batch at once,
``sim.rig.lockstep_active``). Each array form makes exactly the comparisons of its
float form, so both give the same value, signed zeros included.
"""

from __future__ import annotations

import numpy as np


def pick(cond, a, b):
    """``a`` if ``cond`` else ``b`` (floats)."""
    return a if cond else b


def clamp(x, lo, hi):
    """``x`` put into [lo, hi]: ``hi`` if x > hi, else ``lo`` if x < lo, else ``x``
    (floats; NaN stays NaN)."""
    return hi if x > hi else (lo if x < lo else x)


def pick_arrays(cond, a, b):
    """:func:`pick` elementwise (``numpy.where``)."""
    return np.where(cond, a, b)


def clamp_arrays(x, lo, hi):
    """:func:`clamp` elementwise, with its comparisons in its order."""
    return np.where(x > hi, hi, np.where(x < lo, lo, x))
