"""Load on the single link: torque (thesis eq. 3.3), power, and their statistics.

Sign convention. ``link_torque`` is the torque the actuator must apply to the link
about G, positive along increasing link rotation d (clockwise from the minimal
state). By virtual work the strut's compressive force F does work F dl_Sus on the
link, so the actuator supplies

    T_SL = -F dl_Sus/d alpha_SL                                   (eq. 3.3)

which is eq. 3.3 with the sign chosen so that T_SL d(alpha_SL)/dt = F* u (eq. 3.2)
is the power the actuator delivers. Since dl_Sus/d alpha_SL = Gamma R (eq. 3.26)
and R < 0, T_SL = F |R| Gamma = F* Gamma with F* = |R| F the equivalent model's
strut force (eq. 3.24). At static equilibrium F* = m_s g, so the preload is
m_s g Gamma: 0.031 N m (C1) and 0.034 N m (C2) at nominal, turning the link
towards larger d (it shortens the strut there, dl/dd < 0, against the spring).

``link_power`` is T_SL times the link speed: positive when the actuator drives
the suspension, negative when the strut drives the actuator.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.signals import rms
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import G_ACC, Configuration


def link_torque(cfg: Configuration, a, d, strut_force):
    """Torque the actuator applies to hold the link, T_SL = -F dl_Sus/d alpha_SL [N m].

    Parameters
    ----------
    cfg : Configuration
    a : float or array
        Lower-arm angle alpha_LA [rad].
    d : float or array
        Link rotation from the minimal state [rad].
    strut_force : float or array
        Strut force, compression positive, static load included [N].

    Returns
    -------
    float or ndarray
        T_SL [N m], positive along increasing d (module notes).
    """
    t = -np.asarray(strut_force, dtype=float) * kin.dl_dd(cfg, a, d)
    return float(t) if np.ndim(t) == 0 else t


class MeasuredForceTorque:
    """Per-step link load from a measured strut force (the rig's actuator model).

    :func:`link_torque` one control step at a time with plain floats, T_SL = -F
    dl_Sus/d alpha_SL, with dl/d alpha_SL (``kinematics.dl_dd``) tabulated at the
    equilibrium lower-arm angle (the arm moves about a degree under the bump, dl/dd
    by ~0.3 % per degree); ``tests/test_mutants_link_load.py`` holds the two equal.
    Set ``strut_force`` [N] (compression positive) before each control step;
    :meth:`torque` is the link drive's load ``(x, angle, speed, u) -> T_SL [N m]``
    (a bound method: a call through ``__call__`` costs ~50 ns more per step).
    """

    def __init__(self, cfg: Configuration):
        a = cfg.alpha_la_eq
        self.dl_dd_table = kin.UniformSpline.of(lambda d: kin.dl_dd(cfg, a, d),
                                                *kin.TABLE_RANGE, kin.TABLE_POINTS)
        self._dl_dd_at = self.dl_dd_table.at
        self.strut_force = 0.0

    def torque(self, x, angle: float, speed: float, u: float) -> float:
        """T_SL [N m] at link rotation ``angle`` [rad] under ``strut_force``."""
        return strut_link_torque(self.strut_force, self._dl_dd_at(angle))


def strut_link_torque(strut_force, dl_dd):
    """T_SL = -F dl_Sus/d alpha_SL [N m] (eq. 3.3) from the strut force ``strut_force``
    [N, compression positive] and ``dl_dd`` [m/rad]: floats, or arrays of many runs."""
    return -strut_force * dl_dd


def static_link_torque(cfg: Configuration, d: float | None = None,
                       a: float | None = None) -> float:
    """Static preload on the link at rotation ``d`` [N m] (about m_s g Gamma).

    ``d`` defaults to nominal; ``a`` to the lower-arm angle at which the strut
    (free length set for the nominal state) holds m_s g with the link at ``d``.
    """
    d = cfg.nominal_link if d is None else d
    if a is None:
        a = cfg.alpha_la_eq if d == cfg.nominal_link else kin.equilibrium_arm_angle(cfg, d)
    return link_torque(cfg, a, d, kin.static_strut_force(cfg, a, d))


def link_power(torque, speed):
    """Mechanical power the actuator delivers to the link, T_SL * d alpha/dt [W]."""
    return np.asarray(torque, dtype=float) * np.asarray(speed, dtype=float)


def equivalent_strut_force(cfg: Configuration, x, u, k_eq: float | None = None,
                           c_eq: float | None = None):
    """Strut force of the linear equivalent model, compression positive [N].

    From eq. 3.30: F* = m_s g - k_eq x1 - c_eq dx1/dt with x1 = z_a - z_u and
    dx1/dt = dz_a - dz_u = x3 - u - x4 (u = dz_s - dz_a), the static part m_s g
    included.

    Parameters
    ----------
    cfg : Configuration
    x : array, shape (4,) or (n, 4)
        Linear-model state [x1 [m], x2 [m], dz_s [m/s], dz_u [m/s]].
    u : float or array, shape (n,)
        Achieved equivalent actuator speed [m/s] (0 when passive).
    k_eq, c_eq : float or None
        Equivalent stiffness [N/m] and damping [N s/m]; default k R^2 and c R^2
        at the nominal equilibrium (the linear model's values).
    """
    a, dn = cfg.alpha_la_eq, cfg.nominal_link
    k = kin.k_eq_simple(cfg, a, dn) if k_eq is None else k_eq
    c = kin.c_eq(cfg, a, dn) if c_eq is None else c_eq
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    x1, x3, x4 = x[..., 0], x[..., 2], x[..., 3]
    return cfg.m_s * G_ACC - k * x1 - c * (x3 - u - x4)


def strut_force_linear(cfg: Configuration, x, u, k_eq: float | None = None,
                       c_eq: float | None = None, link_angle=None):
    """Physical strut force from the linear model's state, F = F*/|R| (eq. 3.24) [N].

    ``link_angle`` [rad] (float or array like ``u``) evaluates |R| at the lower
    arm's nominal equilibrium angle and that link rotation (R changes with the
    link, Figs. 3.11-3.14); None uses the nominal link. See
    ``equivalent_strut_force`` for the other arguments.
    """
    d = cfg.nominal_link if link_angle is None else np.asarray(link_angle, dtype=float)
    r = np.abs(kin.installation_ratio(cfg, cfg.alpha_la_eq, d))
    return equivalent_strut_force(cfg, x, u, k_eq, c_eq) / r


def link_torque_linear(cfg: Configuration, x, u, link_angle, gamma_of,
                       k_eq: float | None = None, c_eq: float | None = None):
    """Link torque of a linear-model run, T_SL = F* Gamma(alpha_SL) [N m]; vectorised.

    Parameters
    ----------
    x, u, k_eq, c_eq
        As in ``equivalent_strut_force``.
    link_angle : float or array
        Link rotation from the minimal state [rad].
    gamma_of : callable
        Gamma(d) [m/rad] on arrays, e.g. ``kinematics.gamma_table(cfg)``.

    Notes
    -----
    Equivalent to -F dl_Sus/d alpha_SL with F = F*/|R(alpha_SL)| (module notes,
    ``strut_force_linear`` with ``link_angle``); then
    T_SL d(alpha_SL)/dt = F* u when u = Gamma d(alpha_SL)/dt (eq. 3.2).
    :class:`LinearModelTorque` is the same torque one control step at a time.
    """
    g = np.asarray(gamma_of(np.asarray(link_angle, dtype=float)), dtype=float)
    return equivalent_strut_force(cfg, x, u, k_eq, c_eq) * g


class LinearModelTorque:
    """Per-step link load of a linear-model run, T_SL = F* Gamma(alpha) [N m].

    :func:`link_torque_linear` one control step at a time with plain floats, with
    this run's k_eq, c_eq (k R^2 or the full eq. 3.29) and the tabulated Gamma;
    ``tests/test_mutants_link_load.py`` holds the two equal. :meth:`torque` is the
    link drive's load ``(x, angle, speed, u) -> T_SL``, x = [x1, x2, dz_s, dz_u]
    [m, m/s] and u the equivalent actuator speed of the last step [m/s].

    Parameters
    ----------
    cfg : Configuration
    k_eq, c_eq : float
        Equivalent stiffness [N/m] and damping [N s/m].
    gamma_table : kinematics.UniformSpline
        Gamma(d) [m/rad].
    """

    def __init__(self, cfg: Configuration, k_eq: float, c_eq: float, gamma_table):
        self.f_static = cfg.m_s * G_ACC
        self.k_eq, self.c_eq = float(k_eq), float(c_eq)
        self._gamma_at = gamma_table.at

    def torque(self, x, angle: float, speed: float, u: float) -> float:
        """T_SL = F* Gamma(angle) [N m], F* = m_s g - k_eq x1 - c_eq (dz_s - u - dz_u)."""
        return (self.f_static - self.k_eq * x[0] - self.c_eq * (x[2] - u - x[3])) \
            * self._gamma_at(angle)


def _rms(v: np.ndarray) -> float:
    return rms(v, empty=0.0)


def _peak(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0


def link_stats(angle, speed, torque, limits, link_range: tuple[float, float] | None = None,
               power=None) -> dict:
    """Link statistics of a run and whether the actuator's limits held.

    Parameters
    ----------
    angle : array
        Link rotation from the minimal state [rad].
    speed : array
        Link speed [rad/s].
    torque : array
        Link torque T_SL [N m] (``link_torque``; static preload included).
    limits : ActuatorLimits or None
        Actuator ``limits`` (max_speed [rad/s], max_torque [N m], name); None to
        report without a verdict on speed and torque.
    link_range : (float, float) or None
        Link range [rad]; when given, leaving it is a broken limit.
    power : array or None
        Link power [W]; default torque * speed.

    Returns
    -------
    dict
        angle_min_rad, angle_max_rad, angle_start_rad, angle_end_rad (the first and last
        samples: a link that ends away from where it started has moved the car's ride
        height; on the linear model the first is the drive's after its first control
        step), speed_peak_rad_per_s, speed_rms_rad_per_s,
        torque_peak_N_m, torque_rms_N_m, torque_mean_N_m, power_peak_W,
        power_rms_W, power_mean_W, within_limits (bool), limits_broken (list of
        "speed", "torque", "range", "non-finite"), limits (what was checked).
    """
    angle = np.asarray(angle, dtype=float).ravel()
    speed = np.asarray(speed, dtype=float).ravel()
    torque = np.asarray(torque, dtype=float).ravel()
    power = link_power(torque, speed) if power is None else np.asarray(power, float).ravel()
    broken = []
    if not all(np.all(np.isfinite(v)) for v in (angle, speed, torque, power)):
        broken.append("non-finite")
    out = {
        "angle_min_rad": float(np.min(angle)) if angle.size else math.nan,
        "angle_max_rad": float(np.max(angle)) if angle.size else math.nan,
        "angle_start_rad": float(angle[0]) if angle.size else math.nan,
        "angle_end_rad": float(angle[-1]) if angle.size else math.nan,
        "speed_peak_rad_per_s": _peak(speed),
        "speed_rms_rad_per_s": _rms(speed),
        "torque_peak_N_m": _peak(torque),
        "torque_rms_N_m": _rms(torque),
        "torque_mean_N_m": float(np.mean(torque)) if torque.size else 0.0,
        "power_peak_W": _peak(power),
        "power_rms_W": _rms(power),
        "power_mean_W": float(np.mean(power)) if power.size else 0.0,
    }
    tol = 1e-9   # relative: a servo running exactly at its limit is inside it
    checked = {"actuator": None, "max_speed_rad_per_s": None, "max_torque_N_m": None,
               "range_rad": None if link_range is None else [float(v) for v in link_range]}
    if limits is not None:
        checked.update(actuator=getattr(limits, "name", None),
                       max_speed_rad_per_s=float(limits.max_speed),
                       max_torque_N_m=float(limits.max_torque))
        if out["speed_peak_rad_per_s"] > limits.max_speed * (1 + tol):
            broken.append("speed")
        if out["torque_peak_N_m"] > limits.max_torque * (1 + tol):
            broken.append("torque")
    if link_range is not None and angle.size:
        lo, hi = link_range
        span = tol * max(1.0, abs(hi - lo))
        if out["angle_min_rad"] < lo - span or out["angle_max_rad"] > hi + span:
            broken.append("range")
    out["within_limits"] = not broken
    out["limits_broken"] = broken
    out["limits"] = checked
    return out
