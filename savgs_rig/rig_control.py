"""The LQR in the MuJoCo rig's control loop (issue 4).

Each control step reads the rig's measurements and forms the linear model's
state x = [z_a - z_u, z_u - z_r, dz_s, dz_u]. The equivalent actuator's
position z_a is not a body of the rig: it follows from the link angle through
Gamma. By definition u = dz_s - dz_a = Gamma(alpha) dalpha (eq. 3.25), so the
actuator stroke is z_s - z_a = int_{alpha_nom}^{alpha} Gamma(d) dd and

    x1 = z_a - z_u = (z_s - z_u) - int_{alpha_nom}^{alpha} Gamma(d) dd.

With the link locked (passive) x1 is the body-to-wheel travel, as in the linear
model. The chain after that (controller, SAVGS block, actuator model) is the
same :class:`~savgs_rig.link_drive.LinkDrive` the linear runs use; the rig then
moves the link hinge along the actuator's angle, and the actuator model sees the
rig's own strut force as its load (T_SL = -F dl/d alpha, eq. 3.3).
"""

from __future__ import annotations

import math

import numpy as np

from . import kinematics as kin
from .linear_sim import design_for, linear_model_for
from .link_drive import LinkDrive
from .link_load import link_stats, link_torque

DEFAULT_CONTROL_DT = 1e-3  # [s] 1 kHz: 100x the fastest closed-loop pole of the designs


def stroke_table(cfg, a: float | None = None, n: int = 2001):
    """Grid and cumulative integral of Gamma(d) dd from the nominal link angle [m]."""
    g = kin.GammaTable(cfg, a)
    grid = np.linspace(-0.2, math.pi + 0.2, n)
    vals = g(grid)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (vals[1:] + vals[:-1]) * np.diff(grid))))
    return grid, cum - np.interp(cfg.nominal_link, grid, cum)


class RigController:
    """Controller object for :func:`savgs_rig.multibody.simulate_multibody`.

    Parameters
    ----------
    setup : runner.Setup
        The scenario (controller weights, cut-off, range, actuator, control_dt_s).
    """

    def __init__(self, setup):
        scn, cfg = setup.scenario, setup.cfg
        self.cfg = cfg
        self.dt = scn.controller.control_dt_s or max(DEFAULT_CONTROL_DT, scn.timestep_s)
        ratio = self.dt / scn.timestep_s
        if abs(ratio - round(ratio)) > 1e-9:
            from .runner import RunError

            raise RunError(f"controller.control_dt_s ({self.dt}) must be a whole multiple of "
                           f"timestep_s ({scn.timestep_s})")
        self.lm = linear_model_for(setup)
        self.design = design_for(setup, self.lm)
        self._grid, self._stroke = stroke_table(cfg)
        self._strut_force = 0.0
        self.drive = LinkDrive(setup, self.design, self.lm, self.dt,
                               load_torque=self._load_torque)
        self._k = 0
        self.times: list[float] = []
        self.states: list[tuple] = []

    def _load_torque(self, x, angle, speed, u) -> float:
        return link_torque(self.cfg, self.cfg.alpha_la_eq, angle, self._strut_force)

    def state(self, meas: dict) -> np.ndarray:
        """x = [z_a - z_u, z_u - z_r, dz_s, dz_u] from the rig's measurements."""
        stroke = float(np.interp(meas["link_angle"], self._grid, self._stroke))
        return np.array([meas["z_s"] - meas["z_u"] - stroke, meas["z_u"] - meas["z_r"],
                         meas["dz_s"], meas["dz_u"]])

    def update(self, t: float, meas: dict) -> float:
        x = self.state(meas)
        self._strut_force = meas["strut_force"]
        self.drive.step(x, self._k)
        self._k += 1
        self.times.append(t)
        self.states.append(tuple(x))
        return self.drive._angle

    def finish(self, trace) -> None:
        """Put the controller's signals and the link statistics into ``trace``."""
        a = self.drive.arrays()
        tc = np.asarray(self.times)
        idx = np.clip(np.searchsorted(tc, trace.t + 1e-12, side="right") - 1, 0, len(tc) - 1)
        trace.u_star = a["u_star"][idx]
        gam = kin.GammaTable(self.cfg)
        trace.u = gam(trace.link_angle) * trace.link_speed
        trace.link_angle_cmd = a["link_angle_cmd"][idx]
        limits = getattr(self.drive.actuator, "limits", None)
        stats = link_stats(trace.link_angle, trace.link_speed, trace.link_torque, limits,
                           link_range=self.drive.link_range)
        stats["actuator"] = getattr(self.drive.actuator, "name", "ideal")
        stats["time_at_link_stop_s"] = float(np.sum(a["at_stop"]) * self.dt)
        stats["actuator_model_torque_peak_N_m"] = float(np.max(np.abs(a["link_torque"])))
        trace.diagnostics["link"] = stats
        trace.diagnostics["controller_gain"] = self.drive.K.tolist()
        trace.diagnostics["controller_kind"] = self.drive.kind
        trace.diagnostics["control_dt_s"] = self.dt
