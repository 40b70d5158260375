"""The equivalent link coordinate delta = s(alpha) / Gamma0 (the MPC, the bound).

The plant's input is the actuator's stroke rate u = Gamma(alpha) dalpha/dt (eq. 3.25),
s(alpha) = int_{alpha_nom}^{alpha} Gamma the stroke (``kinematics.stroke_table``). A
QP that plans the equivalent link angle delta = s(alpha) / Gamma0 and its rate v has
u = Gamma0 v exactly: the plant's dynamics stay linear whatever Gamma does, and what
depends on Gamma(alpha) moves into the link's limits (its speed dalpha/dt = v Gamma0 /
Gamma(alpha), its torque F* Gamma(alpha)) and into the map delta -> alpha (monotonic
over the link's range; checked). The range alpha in [lo, hi] is exactly
delta in [s(lo), s(hi)] / Gamma0.
"""

from __future__ import annotations

import numpy as np

from savgs_rig.vehicle import kinematics as kin

#: Points of the tabulated inverse delta -> alpha over the link range (assumption:
#: 4001 over 140 deg is 0.035 deg spacing; linear interpolation of the smooth stroke
#: is then within 1e-8 rad).
INVERSE_POINTS = 4001
#: Points of the scan for Gamma's extremes over the link range (:meth:`EquivalentLink.gamma_range`;
#: assumption: 20001 over 140 deg is 1.2e-4 rad spacing, so a smooth maximum between two
#: points is missed by |Gamma''| h^2 / 8, about 1e-9 of Gamma0 for Gamma'' ~ Gamma0 / rad^2).
RANGE_POINTS = 20001


class EquivalentLink:
    """The map between the link angle and the equivalent coordinate of one configuration.

    Parameters
    ----------
    cfg : Configuration
    link_range : (float, float)  Link rotation from the minimal state [rad].
    gamma0 : float  Gamma at nominal [m/rad] (the prediction model's).
    nominal : float or None  The nominal link rotation [rad] (default ``cfg.nominal_link``).
    """

    def __init__(self, cfg, link_range, gamma0: float, nominal: float | None = None):
        self.nominal = float(cfg.nominal_link if nominal is None else nominal)
        self.gamma0 = float(gamma0)
        self._stroke = kin.stroke_table(cfg).at
        self.gamma_table = kin.gamma_table(cfg)
        self._s0 = self._stroke(self.nominal)
        grid = np.linspace(link_range[0], link_range[1], INVERSE_POINTS)
        strokes = np.array([self._stroke(a) for a in grid]) - self._s0
        if not np.all(np.diff(strokes) > 0):
            raise ValueError("the actuator stroke is not monotonic over the link range")
        self._inv = (strokes / self.gamma0, grid)      # delta_eq -> alpha
        self._range = (float(link_range[0]), float(link_range[1]))
        #: The link range in the equivalent coordinate [rad].
        self.delta_range = (float(strokes[0] / self.gamma0), float(strokes[-1] / self.gamma0))

    def angle(self, delta):
        """The link angle(s) [rad] whose equivalent coordinate is ``delta`` [rad]."""
        a = np.interp(np.asarray(delta, dtype=float), *self._inv)
        return float(a) if np.ndim(a) == 0 else a

    def equivalent(self, angle: float) -> float:
        """The equivalent link coordinate s(alpha) / Gamma0 of ``angle`` [rad]."""
        return (self._stroke(angle) - self._s0) / self.gamma0

    def gamma(self, delta) -> tuple[np.ndarray, np.ndarray]:
        """Gamma [m/rad] and dGamma/dalpha [m/rad^2] at the link angles of the equivalent
        angles ``delta`` [rad] (the Gamma table and its derivative)."""
        alpha = np.interp(np.asarray(delta, dtype=float), *self._inv)
        t = self.gamma_table
        return np.asarray(t(alpha), dtype=float), np.asarray(t.derivative(alpha), dtype=float)

    def gamma_range(self) -> tuple[float, float, float, float]:
        """Gamma's least and largest value over the link range relative to Gamma0, and
        the link angles where they lie: (r_min, r_max [-], alpha_min, alpha_max [rad])
        (a scan of :data:`RANGE_POINTS`; the range's ends included)."""
        grid = np.linspace(*self._range, RANGE_POINTS)
        g = np.asarray(self.gamma_table(grid), dtype=float) / self.gamma0
        i, j = int(np.argmin(g)), int(np.argmax(g))
        return float(g[i]), float(g[j]), float(grid[i]), float(grid[j])
