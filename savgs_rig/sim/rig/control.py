"""The LQR in the MuJoCo rig's control loop (issue 4).

Each control step reads the rig's measurements and forms the linear model's
state x = [z_a - z_u, z_u - z_r, dz_s, dz_u]. The equivalent actuator's
position z_a is not a body of the rig: it follows from the link angle through
Gamma. By definition u = dz_s - dz_a = Gamma(alpha) dalpha (eq. 3.25), so the
actuator stroke is z_s - z_a = int_{alpha_nom}^{alpha} Gamma(d) dd and

    x1 = z_a - z_u = (z_s - z_u) - int_{alpha_nom}^{alpha} Gamma(d) dd.

With the link locked (passive) x1 is the body-to-wheel travel, as in the linear
model. Gamma is taken at the equilibrium lower-arm angle
(``kinematics.stroke_table``, the one definition of the stroke, which the rig's
trace reports its strut deflection with too; Gamma changes by about 0.3 % per
degree of arm, and the arm moves by about 1 degree under the bump), so x1
agrees with the strut's own deflection over the installation ratio,
(l - l_0)/|R|, to second order (``tests/test_active.py``).

The chain after that (controller, SAVGS block, actuator model) is the same
:class:`~savgs_rig.control.link_drive.LinkDrive` the linear runs use; the rig then moves
the link hinge along the actuator's angle (reaching it at the next control
instant), and the actuator model sees the rig's measured strut force as its load
(T_SL = -F dl/d alpha, eq. 3.3, with dl/d alpha tabulated at the equilibrium arm
angle). The torque reported in the summary is the torque the rig's drive applies
to the link hinge (``multibody``: the armature's reaction, inertia and constraint
terms included), positive along increasing link rotation; the power is that
torque times the link speed, positive when the actuator delivers power to the link.

The per-step work is plain float arithmetic on uniform tables
(``kinematics.UniformSpline.at``, no numpy calls):
the control call has to cost less than a physics step (``bench_active``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from savgs_rig.control.design import DesignSpec, DriveSpec, design_for
from savgs_rig.control.link_drive import ControllerFault, LinkDrive
from savgs_rig.control.state_feed import make_state_feed
from savgs_rig.errors import RunError
from savgs_rig.hardware.actuator_figures import actuator_figures
from savgs_rig.hardware.link_load import MeasuredForceTorque, link_stats
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import Configuration


@lru_cache(maxsize=8)
def static_travel_table(cfg: Configuration) -> kin.UniformSpline:
    """:func:`kinematics.static_travel_table` of ``cfg``, made once per process.

    257 root solves, about 0.1 s: a third of an 8 s rig bump run when made per run
    (``savgs-rig bench sweep``). The table is only read (``UniformSpline.at``), so
    every controller of the process shares it.
    """
    return kin.static_travel_table(cfg)


def measured_state(meas: dict, stroke_at) -> tuple[float, float, float, float]:
    """x = [z_a - z_u, z_u - z_r, dz_s, dz_u] from the rig's measurements [m, m/s].

    ``stroke_at(link_angle)`` is z_s - z_a [m] (``kinematics.stroke_table``), so
    x1 = (z_s - z_u) - (z_s - z_a).
    """
    z_u = meas["z_u"]
    return (meas["z_s"] - z_u - stroke_at(meas["link_angle"]), z_u - meas["z_r"],
            meas["dz_s"], meas["dz_u"])


class RigController:
    """Controller object for :func:`savgs_rig.sim.rig.loop.simulate_multibody`.

    Parameters
    ----------
    cfg : Configuration
    drive : DriveSpec
        The link drive (range, cut-off, actuator, command speed limit, nominal).
    design : DesignSpec
        The controller design (``control.design.design_for``).
    control_dt : float
        Control period [s]: a whole multiple of ``timestep``.
    timestep : float
        The rig's physics step [s].
    k_eq_form : str
        The linear model's equivalent stiffness (``build_linear_model``).
    state_spec : control.state_feed.StateSpec, optional
        The controller's state source; None: the exact measured state. Estimated:
        the sensors read the rig's accelerometer (MuJoCo's, at the chassis IMU
        site), its travel z_s - z_u and its link angle; the state from the exact
        measurements is kept as the truth the estimate is judged against (its x1 the
        travel minus ``kinematics.static_travel_table``, the estimator's x1).
    link_servo : ServoMechanics, optional
        The rig carries this physical servo: the drive's actuator passes the block's
        angle on as its pulse (``servo_command.ServoPulse``) instead of integrating
        the Python model.

    Attributes
    ----------
    dt : float
        Control period [s].
    drive : LinkDrive
        Controller, SAVGS block and actuator model.
    """

    def __init__(self, cfg: Configuration, drive: DriveSpec, design: DesignSpec, *,
                 control_dt: float, timestep: float, k_eq_form: str, state_spec=None,
                 link_servo=None, road=None):
        self.cfg = cfg
        self.dt = control_dt
        ratio = self.dt / timestep
        if abs(ratio - round(ratio)) > 1e-9:
            raise RunError(f"controller.control_dt_s ({self.dt}) must be a whole multiple of "
                           f"timestep_s ({timestep})")
        self.lm = build_linear_model(cfg, k_eq_form=k_eq_form)
        self.design = design_for(design, self.lm)
        self.stroke_table = kin.stroke_table(cfg)
        self._stroke_at = self.stroke_table.at
        # The actuator model's load: the rig's measured strut force through eq. 3.3.
        self._load = MeasuredForceTorque(cfg)
        self.drive = LinkDrive(drive, cfg, self.design, self.lm, self.dt,
                               load_torque=self._load.torque, road=road)
        # The estimator's x1 on the rig: the travel minus the static travel at the
        # measured link angle (kinematics.static_travel_table), so that the rig at rest
        # at any link angle reads x1 = 0 as the model it predicts with does. With
        # stroke_table's integral of Gamma the static responses differ by 0.7 % of the
        # stroke, which the filter integrates into the body and wheel speeds
        # (notes/hardware-sensors.md). The exact-state controller keeps stroke_table.
        self._static_at = None
        feed_stroke = self._stroke_at
        if state_spec is not None and state_spec.kind == "estimated":
            self._static_at = feed_stroke = static_travel_table(cfg).at
        self.feed = make_state_feed(state_spec, self.lm, self.dt, feed_stroke,
                                    self.lm.gamma)
        if link_servo is not None:
            from savgs_rig.sim.rig.servo_command import ServoPulse

            self.drive.use_actuator(ServoPulse(self.drive.actuator, link_servo))
        self._physical_servo = link_servo is not None
        self._steps = 0  # control steps taken
        self.times: list[float] = []
        self.states: list[tuple] = []

    def stroke(self, link_angle: float) -> float:
        """Actuator stroke z_s - z_a = int Gamma from nominal to ``link_angle`` [m]."""
        return self._stroke_at(link_angle)

    def state(self, meas: dict) -> tuple[float, float, float, float]:
        """x = [z_a - z_u, z_u - z_r, dz_s, dz_u] from the rig's measurements [m, m/s]."""
        return measured_state(meas, self._stroke_at)

    def update(self, t: float, meas: dict) -> float:
        """One control step: the link angle to reach at ``t + dt`` [rad].

        Raises
        ------
        ControllerFault
            A non-finite measured state, command or link angle (a RunError: the
            CLI exits with status 1 and says when).
        """
        x = measured_state(meas, self._stroke_at)
        if not math.isfinite(x[0] + x[1] + x[2] + x[3]):  # NaN or inf in any of them
            raise ControllerFault(f"the rig's measured state x = {x} is not finite at "
                                  f"t = {t:.6f} s; refusing to control on it")
        self._load.strut_force = meas["strut_force"]
        drive = self.drive
        if self._physical_servo:
            # The link is the rig's, not the pulse the drive sent last step.
            drive.observe_link(meas["link_angle"], meas["link_speed"])
        if self.feed.estimating:
            # The truth the estimate is judged against, in the estimator's x1.
            travel = meas["z_s"] - meas["z_u"]
            x_est_def = (travel - self._static_at(meas["link_angle"]), x[1], x[2], x[3])
            x = self.feed.state(x_est_def, meas["body_acc"], travel, meas["link_angle"],
                                meas["wheel_acc"])
        drive.step(x, self._steps)
        self.feed.applied(drive.commanded_u)
        self._steps += 1
        self.times.append(t)
        self.states.append(x)
        angle = drive.link_angle
        if not math.isfinite(angle):
            raise ControllerFault(f"the link drive returned angle {angle} at t = {t:.6f} s; "
                                  f"refusing to apply it")
        return angle

    @property
    def physical_servo(self) -> bool:
        """The link is on the rig's physical servo (``servo_command``), not kinematic."""
        return self._physical_servo

    @property
    def dl_dd_table(self):
        """dl_Sus/d alpha_SL [m/rad] over the link angle, the actuator model's load
        table (``link_load.MeasuredForceTorque``)."""
        return self._load.dl_dd_table

    def load_record(self, times, states, rows) -> None:
        """Take what this controller did as one run of a batch stepped in lockstep
        (``sim.rig.lockstep_active``): the control times [s], the states x (n_calls, 4)
        and the drive's rows (``LinkDrive.load_rows``), as :meth:`update` would have
        recorded them; :meth:`finish` then reports the run."""
        self.times = list(times)
        self.states = states
        self._steps = len(self.times)
        self.drive.load_rows(rows)

    def finish(self, trace) -> None:
        """Put the controller's signals and the link statistics into ``trace``.

        The controller's own series (u*, commanded angle, state estimate) are
        sampled onto the trace's grid by holding the last control value. The rig
        reports the link angle as hinge position + nominal; at an end stop that sum
        can miss the stop by rounding (2e-16 rad): such values are put on the stop.
        """
        lo, hi = self.drive.link_range
        ang = trace.link_angle
        snap = (np.abs(ang - lo) < 1e-12) | (np.abs(ang - hi) < 1e-12)
        trace.link_angle = np.where(snap, np.clip(ang, lo, hi), ang)
        a = self.drive.arrays()
        tc = np.asarray(self.times)
        idx = np.clip(np.searchsorted(tc, trace.t + 1e-12, side="right") - 1, 0, len(tc) - 1)
        trace.u_star = a["u_star"][idx]
        trace.u = self.drive.gamma_table(trace.link_angle) * trace.link_speed
        trace.link_angle_cmd = a["link_angle_cmd"][idx]
        limits = getattr(self.drive.actuator, "limits", None)
        stats = link_stats(trace.link_angle, trace.link_speed, trace.link_torque, limits,
                           link_range=self.drive.link_range)
        stats["actuator"] = getattr(self.drive.actuator, "name", "ideal")
        # Time at the block's limits: a design that leans on the link speed command's
        # cap is not represented by the linearised loop.
        stats.update(self.drive.saturation_times())
        if self._physical_servo:
            # The rig's own link against the block's command; the board's deadband
            # time and the play's flanks from its control calls (servo_command.py).
            calls = trace.diagnostics.pop("servo_calls", {})
            off, flank = calls.get("motor_off"), calls.get("flank")
            stats.update(actuator_figures(
                a["link_angle_ref"][idx], trace.link_angle, self.dt,
                parameters=self.drive.actuator.parameters(),
                deadband_time=None if off is None else off * self.dt,
                flank=flank).to_dict())
        else:
            stats.update(self.drive.actuator_figures())
        stats["actuator_model_torque_peak_N_m"] = float(np.max(np.abs(a["link_torque"])))
        trace.diagnostics["link"] = stats
        trace.diagnostics["controller_gain"] = self.drive.K.tolist()
        trace.diagnostics["controller_kind"] = self.drive.kind
        trace.diagnostics["control_dt_s"] = self.dt
        if self.drive.mpc is not None:
            trace.diagnostics["mpc"] = self.drive.mpc_diagnostics()
        if self.feed.estimating:
            trace.diagnostics["estimator"] = self.feed.report()
        # The load the actuator model was given (T_SL = -F dl/d alpha from the measured
        # strut force), held over each control period: the rig's own drive torque
        # (trace.link_torque) is the check on it.
        trace.series.update(lqr_state=np.asarray(self.states)[idx],
                            actuator_load_torque=a["link_torque"][idx])
