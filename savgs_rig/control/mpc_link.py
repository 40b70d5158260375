"""The MPC in the run's control loop: state in, the link actuator's command out.

:class:`MpcLink` replaces the controller and the SAVGS block of
:class:`~savgs_rig.control.link_drive.LinkDrive` when the scenario asks for
``controller.type: mpc`` or ``mpc_preview``. It builds the QP prediction model of the
actuator the run has (``control.qp_model``; parameters read from the actuator object
``link_drive.make_actuator`` made):

* ``mg996r`` (:class:`~savgs_rig.hardware.hobby_servo.HobbyServoMG996R`): the small-signal
  servo model (its frame, loop gain, no-load speed and stall torque). The MPC is called
  once per frame, on the frame boundary (the servo latches a pulse only there): its first
  decision, a position of the link, becomes the servo's pulse; the servo's trim (the
  gear's lead over the link on the flank the static load holds: ``hobby_servo``,
  ``sim/rig/servo_command.py``) makes the link, not the gear, go where the plan says.
* ``dc_thesis`` / ``dc_datasheet`` (:class:`~savgs_rig.hardware.dc_motor.DcMotorServo`):
  the speed loop as its steady state with its droop under the link's load
  (``qp_model.dc_motor_link``), called every QP step; the command is the plan's link
  speed plus the droop under the link torque the drive passes (the motor's current
  reads it), sent with the encoder's angle as the position loop's reference (so that
  loop adds nothing to the speed command).
* ``servo`` (the reduced MG996R, speed-commanded): a speed-bounded link with the
  torque-speed line and the stall torque; ``ideal``: a link bounded only by the MG996R's
  no-load speed (SPEC 9's bound). Called every QP step; the first decision, a link
  speed v, is held over the QP step: each control step commands speed v and the angle
  the link reaches with it.

Gamma(alpha) at the link: the QP plans with Gamma at nominal (``qp_model``), in the
*equivalent* link coordinate delta = s(alpha) / Gamma0, s the actuator stroke
int_{alpha_nom}^{alpha} Gamma (``kinematics.stroke_table``), so that the plan's stroke
Gamma0 delta is the stroke the link makes. The plan is mapped to the link exactly:
the servo's target is s^-1(Gamma0 mu) (a table inverse; s is monotonic over the
range), the speed-commanded link's speed is v Gamma0 / Gamma(alpha) (clipped to the
no-load speed as a guard; the clip is counted, with the most it removed). The link's
limits follow Gamma along the plan (``MpcController(link_gamma=)``, this class's
:meth:`MpcLink.link_gamma`): each call the speed bound of step k is the link's limit
at alpha_k, |v_k| <= w0 Gamma(alpha_k) / Gamma0, and the torque-speed line's and the
stall torque's rows are re-linearised at alpha_k (T = F* Gamma(alpha)), alpha_k from the
previous plan shifted, the measured angle at step 0 (``HorizonQP.set_link_gamma``).
What stays linearised: the servo loop's dynamics in delta and the prediction model's
own link torque (the servo's load droop, the DC motor's), first order in Gamma's change.
Measured on the C1 bump, linear model, ideal link: the plan applied as a link angle
(no mapping) +84.2 %, mapped +91 %; a plant with Gamma held at nominal +91.4 %.

The hobby servo's model (``MpcSpec.servo_model``): ``torque``, the default, the
torque-driven loop (``servo_torque``: inertia and load droop, a sixth state, the gear
speed, taken as the link angle's difference over the last control step; the command is
the plan's mu plus the static droop, ``PredictionModel.mu_offset``), or ``first_order``
(``servo``: the inertia- and load-free loop, worse on every shipped file).

State: xi = [x, s(alpha) / Gamma0] with x from the run's state feed (measured or
estimated, the same as the LQR's) and the link angle the actuator reports: the Python
servo's on the linear model, the rig's measured link angle on the rig's physical servo
(``LinkDrive.observe_link``; its drive object only passes the pulse on, and reading that
pulse back as the link angle made the fast-frame rig runs diverge:
notes/hardware-servo.md, "Fast frames").

Preview (``mpc_preview``): the road height over the next ``preview_s`` at the QP's
steps, ``road.height(t + k h)`` (the cam's profile on both models, a random road's
realisation ahead), plus a seeded Gaussian error of ``preview_noise_m`` per height
read; the mean road velocity over each step enters the prediction, zero past the
preview.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.control.design import DEFAULT_SERVO_MODEL, MpcSpec
from savgs_rig.control.horizon_qp import SoftBound
from savgs_rig.control.mpc import MPC_SETTINGS, MpcController
from savgs_rig.control.qp_model import LinkActuatorModel, dc_motor_link, prediction_model

#: The MPC plans the link this many of OSQP's primal tolerances inside each end of its
#: range (as the speed rows keep mpc.SPEED_MARGIN_TOLS): OSQP meets the angle rows only
#: to that tolerance (eps_abs + eps_rel |A z|, on the scaled delta), and the run clamps
#: an angle past an end and counts it as time at the stop. Measured without it (linear C1
#: bump, ideal link at 1 rad/s, range 85-95 deg, input weight 1e-6): 2.9e-6 / 3.5e-5 /
#: 2.8e-4 rad past the end at eps 1e-5 / 1e-4 / 1e-3, 0.08 s at the stop at 1e-5
#: (review3); the inset is 2 eps (s_delta + |delta|_max) [rad], 7.5e-6 rad there at 1e-5.
RANGE_MARGIN_TOLS = 2.0


def actuator_model(actuator, ideal: bool = False,
                   servo_model: str = DEFAULT_SERVO_MODEL) -> LinkActuatorModel:
    """The QP's linear model of a run's link actuator object (see the module notes);
    ``ideal``: the actuator is ``link_drive.IdealLink`` (its limits only checked);
    ``servo_model``: the hobby servo's ``"torque"`` loop (inertia, load droop) or its
    ``"first_order"`` limit."""
    from savgs_rig.hardware.dc_motor import DcMotorServo
    from savgs_rig.hardware.hobby_servo import HobbyServoMG996R

    if isinstance(actuator, DcMotorServo):
        return dc_motor_link(actuator)
    if servo_model not in ("torque", "first_order"):
        raise ValueError(f"servo_model must be 'torque' or 'first_order', found "
                         f"{servo_model!r}")
    if isinstance(actuator, HobbyServoMG996R) and servo_model == "torque":
        return LinkActuatorModel(
            kind="servo_torque", max_speed=actuator.no_load_speed,
            stall_torque=actuator.stall_torque, loop_gain=actuator.loop_gain,
            frame_period=actuator.frame_period,
            reflected_inertia=actuator.reflected_inertia,
            name=f"{actuator.name}: small-signal (frames, torque-driven P loop with "
                 "inertia and load droop, torque-speed line)")
    if isinstance(actuator, HobbyServoMG996R):
        return LinkActuatorModel(
            kind="servo", max_speed=actuator.no_load_speed,
            stall_torque=actuator.stall_torque, loop_gain=actuator.loop_gain,
            frame_period=actuator.frame_period,
            name=f"{actuator.name}: small-signal (frames, P loop, torque-speed line)")
    limits = actuator.limits
    if ideal:
        return LinkActuatorModel(kind="ideal", max_speed=limits.max_speed,
                                 name=f"ideal link, |speed| <= {limits.max_speed:.4g} rad/s")
    return LinkActuatorModel(kind="ideal", max_speed=limits.max_speed,
                             stall_torque=limits.max_torque,
                             name=f"{limits.name}: speed-commanded, torque-speed line")


class MpcLink:
    """The MPC for one run; see the module notes.

    Parameters
    ----------
    spec : MpcSpec
    weights : (r1, r2, r3);  regularisation : float  The cost (``DesignSpec``).
    cfg : Configuration;  k_eq_form : str
    control_dt : float  Control period [s].
    actuator : object  The run's link actuator (``link_drive.make_actuator``).
    link_range : (float, float);  nominal : float  Link rotation [rad].
    road : object with ``height(t)`` [m], optional  Needed for the preview.
    timer : callable, optional  Clock of the overrun check (tests inject one).
    ideal : bool  The actuator is the ideal link (``link_drive.IdealLink``).
    gamma_update : bool  The QP's link limits follow Gamma(alpha) along the plan (each
        call; ``MpcController(link_gamma=)``); False: at nominal Gamma (kept to measure
        what the update does).
    """

    def __init__(self, spec: MpcSpec, weights, regularisation: float, cfg, k_eq_form: str,
                 control_dt: float, actuator, link_range, nominal: float, road=None,
                 timer=None, ideal: bool = False, gamma_update: bool = True):
        self.spec = spec
        self.act = actuator_model(actuator, ideal, spec.servo_model)
        self.model = prediction_model(cfg, spec.step_s, self.act, k_eq_form, spec.cost)
        self.per_step = int(round(spec.step_s / control_dt))      # control steps per QP step
        self.N = int(round(spec.horizon_s / spec.step_s))
        self.nominal = float(nominal)
        if self.act.kind not in ("ideal", "servo", "servo_torque", "dc_speed"):
            raise ValueError(f"the MPC has no link drive for the QP model kind "
                             f"{self.act.kind!r} (servo_exact is the bound's)")
        self.servo = self.act.kind in ("servo", "servo_torque")
        self._torque = self.act.kind == "servo_torque"
        self._dc = self.act.kind == "dc_speed"
        self._last_delta: float | None = None     # equivalent link angle last step [rad]
        self.actuator = actuator
        stride = self.model.hold                                  # servo: once per frame
        self.calls_every = stride * self.per_step                 # control steps
        self.call_period = stride * spec.step_s
        from savgs_rig.control.equivalent_link import EquivalentLink

        try:
            self.link = EquivalentLink(cfg, link_range, self.model.gamma0, self.nominal)
        except ValueError as exc:
            raise ValueError(f"MPC: {exc}") from None
        self._gamma = self.link.gamma_table.at
        # the plan's range, RANGE_MARGIN_TOLS of OSQP's primal tolerance inside each end
        d_lo, d_hi = self.link.delta_range
        inset = RANGE_MARGIN_TOLS * spec.eps * (self.model.scale_x[4] + max(-d_lo, d_hi))
        delta_range = (d_lo + inset, d_hi - inset)
        self.clipped_steps = 0
        self.clip_max_excess = 0.0        # largest |link speed| - v_max the clip removed
        self.gamma_update = bool(gamma_update)
        soft = (SoftBound("rattle space |y2| <= y2_max", 1, -cfg.y2_max, cfg.y2_max,
                          spec.soft_weight),
                SoftBound("tyre contact y3 <= y3_max", 2, -math.inf, cfg.y3_max,
                          spec.soft_weight))
        settings = dict(MPC_SETTINGS, eps_abs=spec.eps, eps_rel=spec.eps)
        self.mpc = MpcController(
            self.model, self.N, weights, delta_range,
            input_weight=self._input_weight(weights, spec.input_weight),
            regularisation=regularisation, angle_weight=spec.angle_weight,
            settings=settings, soft=soft, stride=stride, period=self.call_period,
            timer=timer, overrun_falls_back=spec.on_overrun == "fallback",
            link_gamma=self.link_gamma if self.gamma_update else None)
        self.road = road
        if spec.preview_s is not None and road is None:
            raise ValueError("MPC preview needs the road")
        self.preview_steps = 0 if spec.preview_s is None else \
            min(self.N, int(round(spec.preview_s / spec.step_s)))
        self._rng = np.random.default_rng([spec.seed, 0x4D5043])   # "MPC": its own stream
        self._ahead = np.arange(self.preview_steps + 1) * spec.step_s
        self._held = 0.0          # decision held between calls
        self._dt = control_dt

    def _input_weight(self, weights, frac: float) -> float:
        from savgs_rig.control.mpc import stage_cost

        Q0, _, _ = stage_cost(self.model.scaled(), weights, 0.0, 0.0, 0.0)
        return frac * float(np.trace(Q0))

    @property
    def K(self) -> np.ndarray:
        """The fallback LQR's gain on the scaled xi (``MpcController.K``)."""
        return self.mpc.K

    def preview(self, t: float) -> np.ndarray | None:
        """Mean road velocity over each QP step of the horizon from ``t`` [m/s]; zero
        past the preview (None without preview)."""
        if not self.preview_steps:
            return None
        z = np.asarray(self.road.height(t + self._ahead), dtype=float)
        if self.spec.preview_noise_m > 0:
            z = z + self._rng.normal(0.0, self.spec.preview_noise_m, z.size)
        w = np.zeros(self.N)
        w[:self.preview_steps] = np.diff(z) / self.spec.step_s
        return w

    def command(self, x, angle: float, step_index: int,
                torque: float | None = None) -> tuple[float, float, float]:
        """The actuator's (angle, speed) command at control step ``step_index``, and
        the plan's u over this control step, Gamma0 v [m/s]. ``torque``: the link
        torque the actuator supplies now [N m] (the DC motor's droop is fed forward
        from it; default the QP's linearised torque).

        A call step (every ``calls_every`` control steps) solves the QP; in between the
        last decision is held (the servo's target; the link speed).
        """
        delta = self.equivalent(angle)
        xi = [x[0], x[1], x[2], x[3], delta]
        if self._torque:
            # the gear speed: the link angle's difference over the last control step
            # (the servo's potentiometer; no speed sensor)
            last = delta if self._last_delta is None else self._last_delta
            xi.append((delta - last) / self._dt)
        self._last_delta = delta
        if step_index % self.calls_every == 0:
            self._held = self.mpc.step(tuple(xi), self.preview(step_index * self._dt))
        m = self.model
        if self.servo:
            v = float(m.Cv @ np.asarray(xi) + m.Dv * self._held)   # the loop's mean speed
            # A link angle (plus the static droop of the torque model): the servo's trim
            # takes the gear to the flank the load holds (hardware/hobby_servo.py,
            # sim/rig/servo_command.py).
            return self.link_angle(self._held + m.mu_offset), 0.0, m.gamma0 * v
        if self._dc:
            # the planned (equivalent) speed v, at the link v Gamma0 / Gamma(alpha); the
            # loop gives g cmd - d T under the link torque T (the motor's current reads
            # it): cmd adds the droop back. With the QP's linearised T instead, the
            # link ran to its end stop after the bump (Gamma' far from nominal).
            xa = np.asarray(xi)
            v = float(m.Cv @ xa + m.Dv * self._held)
            if torque is None:
                torque = m.T0 + float(m.Ct @ xa) + m.Dt * self._held
            act = self.act
            link = (v * m.gamma0 / self._gamma(angle) + act.load_droop * torque) / act.speed_gain
        else:
            v = self._held
            link = v * m.gamma0 / self._gamma(angle)
        vmax = self.act.max_speed
        u = m.gamma0 * v
        if abs(link) > vmax:
            self.clipped_steps += 1
            self.clip_max_excess = max(self.clip_max_excess, abs(link) - vmax)
            link = math.copysign(vmax, link)
            # the commanded u is the clipped command's stroke rate: the DC loop gives
            # g cmd - d T under the link torque T, the speed-commanded link cmd
            speed = (self.act.speed_gain * link - self.act.load_droop * torque
                     if self._dc else link)
            u = self._gamma(angle) * speed
        if self._dc:
            # the motor's position loop adds (1 - e)(angle_cmd - encoder angle) / dt to
            # the speed command: measured from the encoder's angle it adds nothing
            return self.actuator.measured_angle() + link * self._dt, link, u
        return angle + link * self._dt, link, u

    def link_gamma(self, delta) -> tuple[np.ndarray, np.ndarray]:
        """Gamma [m/rad] and dGamma/dalpha [m/rad^2] at the link angles of the
        equivalent angles ``delta`` [rad] (``EquivalentLink.gamma``)."""
        return self.link.gamma(delta)

    def equivalent(self, angle: float) -> float:
        """The equivalent link coordinate s(alpha) / Gamma0 [rad]."""
        return self.link.equivalent(angle)

    def link_angle(self, delta: float) -> float:
        """The link angle whose equivalent coordinate is ``delta`` [rad]."""
        return float(self.link.angle(delta))

    def diagnostics(self) -> dict:
        """The MPC's settings as applied, calls, fallbacks and solve times."""
        d = self.mpc.diagnostics()
        d.update(model=self.act.name, horizon_steps=self.N, step_s=self.spec.step_s,
                 call_period_s=self.call_period, preview_steps=self.preview_steps,
                 max_fallback_share=self.spec.max_fallback_share,
                 on_overrun=self.spec.on_overrun, cost=self.spec.cost,
                 gamma=(("planned in the equivalent coordinate s(alpha)/Gamma0, mapped to "
                         "the link through the stroke table; the link's speed, torque-speed "
                         "and torque limits at Gamma(alpha) along the previous plan, "
                         "updated each call") if self.gamma_update else
                        ("planned at nominal Gamma in the equivalent coordinate s(alpha)/"
                         "Gamma0, mapped to the link through the stroke table; the limits "
                         "at nominal Gamma")),
                 speed_clipped_steps=self.clipped_steps,
                 speed_clip_max_excess_rad_s=self.clip_max_excess)
        return d
