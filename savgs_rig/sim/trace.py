"""The time series every simulation (linear or multibody) returns.

One plain container so that metrics, summaries and recordings do not care which
model produced the run. Deflections are measured from static equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class BodyPoses:
    """World poses of one rig body over the trace's sample times.

    Attributes
    ----------
    pos : ndarray, shape (n, 3)
        Body frame origin [m].
    quat : ndarray, shape (n, 4)
        Orientation, MuJoCo order (w, x, y, z).
    mesh : str or None
        Mesh file in ``meshes/`` (repository-relative) to draw the body with.
    t : ndarray or None
        Sample times of the poses [s] when they are decimated from the trace's.
    """

    pos: np.ndarray
    quat: np.ndarray
    mesh: str | None = None
    t: np.ndarray | None = None


@dataclass
class Trace:
    """Sampled signals of one run; every array has the shape of ``t``.

    Attributes
    ----------
    t : sample times [s]
    z_r, dz_r : road height [m] and velocity [m/s]
    z_s, z_u : body and wheel displacement from equilibrium [m]
    dz_s, dz_u : their velocities [m/s]
    body_acc : sprung-mass acceleration d2z_s [m/s^2]
    susp_defl : body-to-wheel travel z_s - z_u [m]
    strut_defl : equivalent spring deflection x1 = z_a - z_u [m]
    tyre_defl : tyre deflection z_u - z_r [m]
    tyre_force : vertical force between the tyre and the road, compression positive,
        static load included [N]: on the rig the contact's normal force (zero when the
        tyre has lifted off), on the linear model the tyre spring-damper force (which
        goes negative where a real tyre would lift off). Lift-off is computed from this
        signal only (``metrics.liftoff_s``).
    u_star, u : commanded and achieved equivalent actuator speed [m/s] (None if passive)
    link_angle, link_angle_cmd : link rotation from the minimal state [rad]
    link_speed [rad/s], link_torque [N m], link_power [W]
    strut_stop, arm_stop : bool per sample: the strut at an end stop of its stroke, the
        lower arm at an end stop of its travel (None where a model cannot tell)
    bodies : world poses of rig bodies (multibody runs), keyed by body name
    diagnostics : free-form numbers the model reports (steps, residuals, ...)
    """

    t: np.ndarray
    z_r: np.ndarray
    dz_r: np.ndarray
    z_s: np.ndarray
    z_u: np.ndarray
    dz_s: np.ndarray
    dz_u: np.ndarray
    body_acc: np.ndarray
    susp_defl: np.ndarray
    strut_defl: np.ndarray
    tyre_defl: np.ndarray
    tyre_force: np.ndarray
    u_star: np.ndarray | None = None
    u: np.ndarray | None = None
    link_angle: np.ndarray | None = None
    link_angle_cmd: np.ndarray | None = None
    link_speed: np.ndarray | None = None
    link_torque: np.ndarray | None = None
    link_power: np.ndarray | None = None
    strut_stop: np.ndarray | None = None
    arm_stop: np.ndarray | None = None
    bodies: dict[str, BodyPoses] = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)

    SIGNALS = ("z_r", "dz_r", "z_s", "z_u", "dz_s", "dz_u", "body_acc", "susp_defl",
               "strut_defl", "tyre_defl", "tyre_force", "u_star", "u", "link_angle",
               "link_angle_cmd", "link_speed", "link_torque", "link_power")

    def signals(self) -> dict[str, np.ndarray]:
        """The signals that are present, by name."""
        return {k: getattr(self, k) for k in self.SIGNALS if getattr(self, k) is not None}
