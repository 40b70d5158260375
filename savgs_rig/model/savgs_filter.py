"""The SAVGS link low pass (thesis eq. 3.51-3.52): the one definition of the filter.

    d2alpha + 2 zeta w_c dalpha + w_c^2 alpha = w_c^2 alpha*

The cut-off is an angular frequency omega_c [rad/s] here, the SI unit the state
matrices are written in (SPEC: SI inside). Scenarios and designs give the
cut-off in Hz (``controller.cutoff_hz``, f_c); :func:`angular_cutoff` checks such a
value and converts it, omega_c = 2 pi f_c, at the one boundary where Hz enters
the maths. The linear loops (:mod:`savgs_rig.model.closed_loops`) and the SAVGS
block (:mod:`savgs_rig.control.savgs_block`) both build their filter from
:func:`filter_matrices`.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.errors import LinearModelError

DEFAULT_ZETA = 0.707  # SAVGS low-pass damping ratio zeta_f (eq. 3.51, SPEC section 4)


def angular_cutoff(cutoff_hz: float) -> float:
    """omega_c = 2 pi f_c [rad/s] for a cut-off f_c [Hz] (a finite number > 0)."""
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise LinearModelError(f"cutoff_hz must be a finite number > 0, found {cutoff_hz}")
    return 2.0 * math.pi * cutoff_hz


def filter_matrices(omega_c: float, zeta: float = DEFAULT_ZETA):
    """State-space form of the link low pass (thesis eq. 3.52).

    Parameters
    ----------
    omega_c : float
        Cut-off (natural) frequency [rad/s], finite and > 0.
    zeta : float
        Damping ratio [-].

    Returns
    -------
    A_f (2, 2), B_f (2, 1), C_f (1, 2), D_f (1, 1) : ndarray
        States [alpha, d alpha / dt], input alpha*, output alpha.
    """
    if not (omega_c > 0 and math.isfinite(omega_c)):
        raise LinearModelError(f"omega_c must be a finite number > 0 [rad/s], found {omega_c}")
    A_f = np.array([[0.0, 1.0], [-omega_c**2, -2.0 * zeta * omega_c]])
    B_f = np.array([[0.0], [omega_c**2]])
    C_f = np.array([[1.0, 0.0]])
    D_f = np.array([[0.0]])
    return A_f, B_f, C_f, D_f


def step_overshoot_pct(zeta: float) -> float:
    """Percent overshoot of an underdamped 2nd-order step response [%].

    Closed form 100 exp(-zeta pi / sqrt(1 - zeta^2)); 0 for zeta >= 1.
    """
    if zeta >= 1.0:
        return 0.0
    return 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
