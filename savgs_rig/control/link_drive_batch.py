"""Many runs' link drives stepped at once, in numpy: the control of a lockstep batch.

:class:`LinkDriveBatch` steps the :class:`~savgs_rig.control.link_drive.LinkDrive` of
each of n runs (one control step of all of them per call) with arrays of one value per
run: the gain as columns of one (n, nK) array, the SAVGS block's constants
(``savgs_block.BlockConstants`` of arrays), the actuator's parameters. The maths is the
drives' own, written once for floats and arrays (``link_drive.state_feedback``,
``filter_aware_command``, ``savgs_block.block_step``, ``hardware.servo.servo_step``,
``link_load.strut_link_torque``, the ``UniformSpline`` tables' array path), so each
run's numbers are those of its drive stepped alone, bit for bit
(``tests/test_lockstep_active.py``).

What it steps (:func:`vectorisable`): the plant LQR and the filter-aware LQR, the
SAVGS block, the ``ideal`` link and the reduced servo (``servo_ideal``,
``hardware.servo.ServoMG996R``). Everything else (the MPC, the DC motors, the hobby
servo model, the rig's physical servo) keeps the drive's own one-at-a-time
:meth:`LinkDrive.step`.

A run whose numbers turn non-finite is not stopped here: :meth:`step` returns which
runs are finite, and the caller hands the others back to the one-at-a-time path,
which reports the fault as it always does.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.control.link_drive import (
    IdealLink,
    LinkDrive,
    filter_aware_command,
    state_feedback,
)
from savgs_rig.control.savgs_block import BlockConstants, block_step
from savgs_rig.elementwise import clamp_arrays, pick_arrays
from savgs_rig.hardware.link_load import strut_link_torque
from savgs_rig.hardware.servo import ServoMG996R, servo_step

#: The drive kinds (``LqrDesign.kind``) stepped together: a gain on the state.
VECTORISED_KINDS = ("plant", "filter_aware")


def vectorisable(drive: LinkDrive) -> bool:
    """Whether :class:`LinkDriveBatch` steps ``drive`` (see the module notes)."""
    return (drive.mpc is None and drive.kind in VECTORISED_KINDS
            and type(drive.actuator) in (IdealLink, ServoMG996R))


class LinkDriveBatch:
    """The link drives of n runs, one control step of all of them per :meth:`step`.

    Parameters
    ----------
    drives : list of LinkDrive
        One per run, all :func:`vectorisable`, of one kind, one actuator type, one
        control period and one configuration's Gamma table; gains, cut-offs, link
        ranges and speed caps may differ.
    dl_dd : kinematics.UniformSpline
        dl_Sus/d alpha_SL [m/rad] over the link angle: the load torque from the
        measured strut force (``link_load.MeasuredForceTorque``).

    Raises
    ------
    ValueError
        Drives that are not vectorisable or do not share what is listed above.
    """

    def __init__(self, drives: list[LinkDrive], dl_dd):
        if not drives or not all(vectorisable(d) for d in drives):
            raise ValueError("LinkDriveBatch: every drive must be a plant or filter-aware "
                             "LQR on the ideal link or the reduced servo")
        d0 = drives[0]
        for what, f in (("kind", lambda d: d.kind), ("actuator", lambda d: type(d.actuator)),
                        ("control period", lambda d: d.dt),
                        ("configuration", lambda d: d.cfg)):
            if len({f(d) for d in drives}) != 1:
                raise ValueError(f"LinkDriveBatch: the drives need one {what}")
        self.dt = d0.dt
        self.filter_aware = d0.kind == "filter_aware"
        self.gamma_table = d0.gamma_table
        self.dl_dd = dl_dd
        # the gain as columns: gain[j] holds K_j of every run
        self.gain = tuple(np.array([d.K[j] for d in drives]) for j in range(d0.K.size))
        self.start = np.array([d.start for d in drives])
        blocks = [d.block for d in drives]
        self.block = BlockConstants(*(np.array(v) for v in zip(*(b.constants for b in blocks),
                                                                  strict=True)))
        self.gamma_floor = self.block.gamma_floor
        self.lo = np.array([d.link_range[0] for d in drives])
        self.hi = np.array([d.link_range[1] for d in drives])
        self.a_star, self.z1, self.z2 = (np.array(v) for v in zip(*(b.state for b in blocks),
                                                                   strict=True))
        self.angle = np.array([d.link_angle for d in drives])
        self.servo = None
        if type(d0.actuator) is ServoMG996R:
            acts = [d.actuator for d in drives]
            # exp as the servo takes it (math.exp, once per period), per run
            self.servo = (
                np.array([math.exp(-a.position_bandwidth * self.dt) for a in acts]),
                np.array([a.no_load_speed for a in acts]),
                np.array([a.stall_torque for a in acts]),
                np.array([a.position_bandwidth for a in acts]),
                (np.array([a.angle_range[0] for a in acts]),
                 np.array([a.angle_range[1] for a in acts])))
            self.servo_angle = np.array([a.angle for a in acts])   # the servo's own

    def step(self, x, strut_force):
        """One control step of every run.

        Parameters
        ----------
        x : tuple of 4 ndarray
            The measured state [m, m, m/s, m/s], each (n,).
        strut_force : ndarray
            The measured strut force [N, compression positive], (n,).

        Returns
        -------
        angle : ndarray
            The link angle each actuator reached [rad] (the drive's ``link_angle``).
        row : tuple of ndarray
            This step's record, the columns of ``LinkDrive.arrays`` (u*, alpha*,
            angle, speed, load torque, at stop, speed limited, range clamped, alpha).
        finite : ndarray of bool
            The runs whose state, command, load and link are all finite (the
            others raise ``ControllerFault`` or ``ValueError`` when run alone).
        """
        pick, clamp = pick_arrays, clamp_arrays
        gamma_star = self.gamma_table(self.a_star)   # (one table call for both uses)
        if self.filter_aware:
            u_star = filter_aware_command(self.gain, x, self.a_star, self.z1, self.z2,
                                          self.start, gamma_star, self.gamma_floor, pick)
        else:
            u_star = state_feedback(self.gain, x)
        a1, n1, n2, _, limited, clamped, at_stop, _ = block_step(
            self.block, self.a_star, self.z1, self.z2, u_star, gamma_star, pick, clamp)
        self.a_star, self.z1, self.z2 = a1, n1, n2
        torque = strut_link_torque(strut_force, self.dl_dd(self.angle))
        if self.servo is None:
            angle, speed = n1, n2                        # IdealLink.step
        else:
            e, w0, stall, wp, rng = self.servo
            angle, speed, _, _ = servo_step(self.servo_angle, n1, n2, torque, self.dt, e, w0,
                                            stall, wp, rng, pick, clamp)
            self.servo_angle = angle
        angle = clamp(angle, self.lo, self.hi)
        self.angle = angle
        finite = np.isfinite(x[0] + x[1] + x[2] + x[3] + u_star + torque + angle + speed)
        return angle, (u_star, a1, angle, speed, torque, at_stop, limited, clamped, n1), finite
