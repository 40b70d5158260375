"""The controller's seat in the rig's loop: what it measures, how its command acts.

:class:`Measurement` turns a ``sensordata`` row into the controller's dict;
:class:`LinkCommand` calls the controller, checks and clips its angle and sets the
link hinge's speed to reach it one control period later.
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco
import numpy as np

from savgs_rig.elementwise import clamp
from savgs_rig.errors import ControllerError
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig.layout import link_angle, link_qpos


class Controller(Protocol):
    """What the rig calls to drive the link (issue 4 plugs the LQR in here).

    Attributes
    ----------
    dt : float
        Control period [s], a multiple of the physics timestep.

    Methods
    -------
    update(t, meas) -> float
        Given the time [s] and the measurements at it (dict, see
        :func:`loop.simulate_multibody`), return the link angle [rad] (rotation from
        the minimal state) to reach at ``t + dt``; the link moves at constant speed
        in between (one control period of computational delay).
    """

    dt: float

    def update(self, t: float, meas: dict[str, float]) -> float: ...


class Measurement:
    """Turns a sensordata row into the controller's measurement dict.

    Parameters
    ----------
    rig : Rig
    equilibrium_sensors : ndarray
        ``sensordata`` at the static equilibrium (the displacements' zero).
    exciter : {"post", "cam"}
    """

    def __init__(self, rig: mb.Rig, equilibrium_sensors: np.ndarray, exciter: str):
        s = rig.sensors
        self.i = {k: s[k].start for k in s}
        e = equilibrium_sensors
        self.cfg = rig.cfg
        self.k, self.c = rig.cfg.k_sus, rig.cfg.c_sus
        self.l0 = rig.statics.free_length
        self.g = -float(rig.model.opt.gravity[2])
        self.exciter = exciter
        self._eq = (float(e[self.i["chassis_z"]]), float(e[self.i["wheel_pos"] + 2]))
        self._s2 = (mb.CAM_RADIUS + mb.TYRE_RADIUS) ** 2
        self._ecc = rig.layout.cam_eccentricity
        self._root0 = math.sqrt(self._s2 - self._ecc ** 2)
        # The wheel accelerometer's vertical axis (the knuckle's frame), zeroed at the
        # equilibrium (a zeroing at standstill: gravity along the axis removed).
        self._wheel_acc0 = float(e[self.i["wheel_acc"] + 2]) if "wheel_acc" in self.i else 0.0

    def measure(self, sd: np.ndarray) -> dict[str, float]:
        """The measurements of one sensordata row ``sd`` (keys and units: see
        :func:`loop.simulate_multibody`; also ``wheel_acc`` [m/s^2], the wheel-centre
        accelerometer's axis zeroed at the equilibrium, NaN on a model without it)."""
        # Plain floats (one tolist per call): this runs at every control step.
        return self.of_row(sd.tolist())

    def measure_rows(self, rows: np.ndarray, full: bool = True) -> dict[str, np.ndarray]:
        """:meth:`measure` of many runs at once: ``rows`` (n_runs, nsensordata) gives
        a dict of arrays (one value per run), by the same arithmetic (``full``: see
        :meth:`of_row`)."""
        return self.of_row(rows.T, np.cos, np.sin, np.sqrt, full)

    def of_row(self, row, cos=math.cos, sin=math.sin, sqrt=math.sqrt,
               full: bool = True) -> dict:
        """The measurements of ``row``, indexable by sensordata address: a list of
        floats (one run) or an array whose rows are the addresses (many runs, with
        numpy's ``cos``, ``sin``, ``sqrt``): the one implementation of both.
        ``full=False``: only what the exact-state controller reads (z_s, z_u, dz_s,
        dz_u, z_r, link_angle, strut_force)."""
        i = self.i
        e = self._eq
        ex_pos, ex_vel = row[i["exciter_pos"]], row[i["exciter_vel"]]
        z_s = row[i["chassis_z"]] - e[0]
        z_u = row[i["wheel_pos"] + 2] - e[1]
        post = self.exciter == "post"
        if post:
            z_r = ex_pos
        else:
            ce, se = cos(ex_pos), sin(ex_pos)
            ecc, s2 = self._ecc, self._s2
            root = sqrt(s2 - (ecc * ce) ** 2)
            z_r = ecc * se + root - self._root0          # cam_road_height, scalar
        length, vel = row[i["strut_length"]], row[i["strut_vel"]]
        dz_s, dz_u = row[i["chassis_vz"]], row[i["wheel_vel"] + 2]
        angle = link_angle(self.cfg, row[i["link_angle"]])
        force = self.k * (self.l0 - length) - self.c * vel
        if not full:
            return {"z_s": z_s, "z_u": z_u, "dz_s": dz_s, "dz_u": dz_u, "z_r": z_r,
                    "link_angle": angle, "strut_force": force}
        dz_r = ex_vel if post else ex_vel * (ecc * ce + ecc * ecc * ce * se / root)
        #                                            (cam_road_velocity, scalar)
        return {
            "z_s": z_s, "z_u": z_u, "dz_s": dz_s, "dz_u": dz_u, "z_r": z_r, "dz_r": dz_r,
            "body_acc": row[i["chassis_acc"] + 2] - self.g,
            "tyre_defl": z_u - z_r,
            "link_angle": angle,
            "link_speed": row[i["link_speed"]],
            "strut_length": length,
            "strut_force": force,
            "wheel_acc": (row[i["wheel_acc"] + 2] - self._wheel_acc0
                          if "wheel_acc" in i else math.nan),
        }


def hinge_target(cfg, cmd: float, t: float, lo: float, hi: float, clipped: list) -> float:
    """The link hinge's coordinate for the controller's link angle ``cmd`` [rad from the
    minimal state] at time ``t`` [s], put back into the hinge's range [lo, hi]
    (``clipped[0]`` counts those); ControllerError for a non-finite command. Shared by
    the kinematic drive (:class:`LinkCommand`) and the physical servo's board
    (``servo_command.ServoCommand``)."""
    if not math.isfinite(cmd):
        raise ControllerError(
            f"the controller returned link angle {cmd} at t = {t:.4f} s; "
            f"expected a finite angle [rad] from the link's minimal state")
    target, out = hinge_coordinate(cfg, cmd, lo, hi, clamp)
    if out:
        clipped[0] += 1
    return target


def hinge_coordinate(cfg, cmd, lo, hi, clamp):
    """The link hinge's coordinate [rad] for link angle ``cmd`` [rad from the minimal
    state], put into the hinge's range [lo, hi], and whether it had to be: floats with
    ``elementwise.clamp``, or arrays of many runs with ``clamp_arrays``."""
    target = link_qpos(cfg, cmd)
    return clamp(target, lo, hi), (target < lo) | (target > hi)


class LinkCommand:
    """The control call: measure, ask the controller, move the link toward its answer.

    Unlocks the link (its equality lock) in ``d``. :attr:`apply` is the call the
    loop makes at each control instant; ``commands`` holds the commanded link angle
    [rad from the minimal state] at the samples where a control call happened (NaN
    elsewhere); :attr:`clipped` counts the commands put back into the hinge's range.

    Parameters
    ----------
    rig : Rig
    d : MjData
        The run's data (its qpos, qvel and sensordata are read and written).
    controller : Controller
    measurement : Measurement
    n_samples : int
        Number of sample intervals of the run (``commands`` has ``n_samples + 1``).
    """

    def __init__(self, rig: mb.Rig, d: mujoco.MjData, controller: Controller,
                 measurement: Measurement, n_samples: int):
        d.eq_active[rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")] = 0
        self.commands = np.full(n_samples + 1, np.nan)
        self._clipped = [0]
        self.apply = self._control_call(rig, d, controller, measurement)

    @property
    def clipped(self) -> int:
        """Commands clipped to the link hinge's range so far."""
        return self._clipped[0]

    def _control_call(self, rig: mb.Rig, d: mujoco.MjData, controller: Controller,
                      measurement: Measurement):
        # A closure over locals, not a method reading attributes: it runs at every
        # control step (``savgs-rig bench active`` measures its cost).
        cfg, commands, clipped = rig.cfg, self.commands, self._clipped
        update, measure, dt = controller.update, measurement.measure, controller.dt
        qpos, qvel, sensors = d.qpos, d.qvel, d.sensordata
        q, v = rig.qadr["link_hinge"], rig.dof["link_hinge"]
        lo, hi = rig.model.jnt_range[rig.id(mujoco.mjtObj.mjOBJ_JOINT, "link_hinge")]

        def apply(t: float, sample: int) -> None:
            """Control at time ``t`` [s], recording the command at sample ``sample``."""
            target = hinge_target(cfg, float(update(t, measure(sensors))), t, lo, hi, clipped)
            # Constant speed to the command over one control period (from now, one
            # physics step after t: the chunk's first step has been taken).
            qvel[v] = (target - qpos[q]) / dt
            commands[sample] = link_angle(cfg, target)

        return apply
