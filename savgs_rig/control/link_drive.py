"""The controller, the SAVGS block and the link actuator, as one per-step chain.

Shared by the linear and the multibody simulations: each control step takes the
measured state x = [z_a - z_u, z_u - z_r, dz_s, dz_u] and the link's load
torque, and returns the link's angle and speed as the actuator achieves them.

    u* = -K x                   (plant LQR; or v = -K z, filter-aware)
    SAVGS block: u*/Gamma -> integrate -> clamp -> low pass -> (alpha_f, dalpha_f)
    actuator follows (alpha_f, dalpha_f) under the load torque -> (alpha, dalpha)
    u = Gamma(alpha) * dalpha   (the equivalent actuator speed actually applied)

An MPC design (``controller.type: mpc``, ``mpc_preview``) replaces the controller and
the SAVGS block: ``control.mpc_link.MpcLink`` turns the state and the link angle into
the actuator's command directly (no filter, no command cap: the plan keeps the
actuator's limits itself).
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.control.design import MPC_KINDS, DriveSpec
from savgs_rig.control.savgs_block import SavgsBlock
from savgs_rig.elementwise import clamp, pick
from savgs_rig.errors import ControllerFault
from savgs_rig.hardware.actuator_figures import actuator_figures
from savgs_rig.hardware.dc_motor import DC_ENCODER_COUNTS
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R, HobbyServoParameters
from savgs_rig.hardware.link_load import LinearModelTorque, link_stats
from savgs_rig.vehicle import kinematics as kin


def state_feedback(gain, x):
    """u* = -K x [m/s] for the plant state x (the first four gains): floats, or arrays
    of many runs (each ``gain[j]`` and ``x[j]`` one value per run)."""
    return -(gain[0] * x[0] + gain[1] * x[1] + gain[2] * x[2] + gain[3] * x[3])


def filter_aware_command(gain, x, a_star, a, da, start, gamma_star, gamma_floor, pick):
    """The filter-aware LQR's u* [m/s]: v = -K z over z = [x, alpha* - alpha_0, alpha -
    alpha_0, dalpha] (block state alpha*, alpha [rad], dalpha [rad/s]; ``start``
    alpha_0), passed on as v max(Gamma(alpha*), floor) (``gamma_star`` [m/rad]) so that
    the block, which divides by the same, integrates v. Floats with
    ``elementwise.pick`` or arrays with ``pick_arrays`` (``savgs_rig.elementwise``)."""
    u = state_feedback(gain, x)
    u -= gain[4] * (a_star - start) + gain[5] * (a - start) + gain[6] * da
    return u * pick(gamma_star > gamma_floor, gamma_star, gamma_floor)


class IdealLink:
    """An actuator that follows the filtered command exactly (the thesis's linear runs).

    It has no limits of its own; its ``limits`` are the prototype's MG996R servo's,
    so that an ideal run still says whether a real link actuator could follow it.
    """

    name = "ideal (checked against MG996R limits)"

    def __init__(self, max_speed: float | None = None):
        """``max_speed`` [rad/s]: the speed limit it is checked against (and an MPC
        plans within) instead of the MG996R's no-load speed; the torque stays the
        MG996R's stall torque."""
        from dataclasses import replace

        from savgs_rig.hardware.actuators import ServoMG996R

        self.limits = ServoMG996R().limits
        if max_speed is not None:
            self.limits = replace(self.limits, max_speed=float(max_speed),
                                  name=f"ideal link, speed limit {max_speed:.4g} rad/s")
            self.name = f"ideal (checked against {max_speed:.4g} rad/s and the MG996R's torque)"

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float, dt: float):
        return angle_cmd, speed_cmd

    def reset(self, angle: float) -> None:
        pass

    def parameters(self) -> dict:
        """The parameters as run (none of its own)."""
        return {"model": "ideal"}


def make_actuator(kind: str, start: float, link_range: tuple[float, float],
                  servo: HobbyServoParameters | None = None,
                  encoder_counts: int | None = DC_ENCODER_COUNTS,
                  ideal_speed_limit: float | None = None):
    """Link actuator by scenario name.

    ``ideal`` (the filtered command, exactly), ``servo_ideal`` (the reduced MG996R on
    the torque-speed line of ``servo.supply``, the default), ``dc_thesis`` /
    ``dc_datasheet`` (the DC motor of Table 3.2 with its speed loop, thesis or
    datasheet parameter set, driving the link directly, its angle read by an
    encoder), ``mg996r`` (the hobby servo as it is driven: 50 Hz position frames,
    deadband, backlash, gear friction, rotor inertia, all from ``servo``;
    ``hardware.hobby_servo``; ignores the speed command). ``servo`` defaults to
    :class:`~savgs_rig.hardware.hobby_servo.HobbyServoParameters` (); ``encoder_counts``
    (the DC motor's, counts per motor turn; None: the exact angle) to
    ``dc_motor.DC_ENCODER_COUNTS``; ``ideal_speed_limit`` (``ideal`` only) the ideal
    link's speed limit [rad/s] (None: the MG996R's).
    """
    if kind == "ideal":
        return IdealLink(ideal_speed_limit)
    from savgs_rig.hardware import actuators

    servo = HobbyServoParameters() if servo is None else servo
    if kind == "servo_ideal":
        line = actuators.SERVO_SUPPLIES[servo.supply]
        return actuators.ServoMG996R(no_load_speed=line["no_load_speed"],
                                     stall_torque=line["stall_torque"],
                                     angle_range=link_range, start=start,
                                     name=f"mg996r-{servo.supply}")
    if kind in ("dc_thesis", "dc_datasheet"):
        params = actuators.DC_MOTORS[kind.removeprefix("dc_")]
        return actuators.DcMotorServo(params, angle_range=link_range, start=start,
                                      encoder_counts=encoder_counts)
    if kind == "mg996r":
        return HobbyServoMG996R.from_parameters(servo, angle_range=link_range, start=start)
    raise ValueError(f"unknown actuator {kind!r}; valid: ideal, servo_ideal, dc_thesis, "
                     f"dc_datasheet, mg996r")


class LinkDrive:
    """Controller + SAVGS block + actuator for one run.

    Parameters
    ----------
    spec : DriveSpec
    cfg : Configuration
        For the Gamma table (``kinematics.gamma_table``, equilibrium arm angle) and
        the linear load's m_s g.
    design : synthesis.LqrDesign
    lm : linear_model.LinearModel
        Its k_eq, c_eq give the linear load (when ``load_torque`` is None).
    dt : float
        Control period [s].
    load_torque : callable (x, angle, speed, u) -> torque [N m], optional
        The link's load; default the linear model's, T_SL = F* Gamma
        (``link_load.LinearModelTorque.torque``); the multibody rig passes its own.
    road : roads object, optional
        The run's road (an MPC with preview reads the road ahead from it).
    timer : callable, optional
        The MPC's wall clock for its overrun check (tests inject one).
    """

    def __init__(self, spec: DriveSpec, cfg, design, lm, dt: float, load_torque=None,
                 road=None, timer=None):
        self.spec = spec
        self.cfg = cfg
        self.dt = dt
        self.kind = design.kind
        self.K = np.asarray(design.K, dtype=float)
        self._gains = tuple(self.K.tolist())  # plain floats: the per-step dot product
        self.start = spec.nominal_link
        self.gamma_table = kin.gamma_table(cfg)
        self._gamma_at = self.gamma_table.at
        lo, hi = (float(v) for v in spec.link_range)
        self.actuator = make_actuator(spec.actuator, self.start, (lo, hi), spec.servo,
                                      spec.encoder_counts, spec.ideal_speed_limit)
        limits = getattr(self.actuator, "limits", None)
        # A real actuator's no-load speed caps the link speed command; the ideal one
        # follows any command (its limits are only checked, not enforced); the
        # scenario may set the cap itself (controller.command_speed_limit_rad_s).
        ideal = isinstance(self.actuator, IdealLink)
        speed_limit = None if (limits is None or ideal) else limits.max_speed
        if spec.command_speed_limit is not None:
            speed_limit = spec.command_speed_limit
        self.block = SavgsBlock(self.gamma_table, (lo, hi), spec.cutoff_hz, dt,
                                speed_limit=speed_limit, start=self.start)
        self.link_range = (lo, hi)
        self.load_torque = load_torque or LinearModelTorque(cfg, lm.k_eq, lm.c_eq,
                                                            self.gamma_table).torque
        self.lm = lm
        self._angle = self.start
        self._speed = 0.0
        self._u = 0.0  # u = Gamma(alpha) dalpha of the last step [m/s]
        # The u the controller commanded for the last step [m/s], what it knows of the
        # step before the sensors read it (the state feed's input): the block's output
        # Gamma(alpha) dalpha/dt, or the MPC's planned stroke rate. The actuator's
        # achieved u is the physics' (the rig's servo is the rig's own).
        self.commanded_u = 0.0
        self._lo, self._hi = lo, hi
        self._filter_aware = self.kind == "filter_aware"
        self._rows: list[tuple] = []
        self.mpc = None
        if self.kind in MPC_KINDS:
            from savgs_rig.control.mpc_link import MpcLink

            self.mpc = MpcLink(spec.mpc, design.weights, design.regularisation, cfg,
                               lm.k_eq_form, dt, self.actuator, (lo, hi), self.start,
                               road=road, timer=timer, ideal=ideal)
            self.K = np.asarray(self.mpc.K, dtype=float)
            self._actuator_limited = 0
        self.use_actuator(self.actuator)

    def use_actuator(self, act) -> None:
        """Drive through ``act`` (the block's speed cap stays the one set at
        construction); the rig passes its physical servo's pulse through here."""
        # What the actuator reports of each step beyond its angle: (time with the
        # motor off [s], flank in the play, supply limited) (actuator_figures).
        self.actuator = act
        self._hobby = isinstance(act, HobbyServoMG996R)
        self._dc = hasattr(act, "saturated")
        if self._hobby:
            self._extra = lambda: (act.deadband_time, act.flank, False)
        elif self._dc:
            self._extra = lambda: (0.0, 0, act.saturated)
        else:
            self._extra = lambda: (0.0, 0, False)

    def observe_link(self, angle: float, speed: float) -> None:
        """The link's measured rotation [rad] and speed [rad/s] now, before a step.

        For a physical actuator whose link the drive does not move itself (the rig's
        servo: its actuator object only passes the pulse on, ``sim/rig/
        servo_command.ServoPulse``): the MPC's link state and the load torque's
        angle are then the link's, not the last pulse. Without it the MPC read its
        own last pulse as the link angle, which a servo reaches within a 20 ms frame
        but not within a 4 ms one (notes/hardware-servo.md: C1 preview, 250 Hz
        frames, rig -307 % against the linear model's +72 %).
        """
        self._angle, self._speed = float(angle), float(speed)
        self._u = self._gamma_at(self._angle) * self._speed

    @property
    def link_angle(self) -> float:
        """The link rotation the actuator reached at the last step [rad] (on the rig's
        physical servo: the pulse the step sent, ``ServoPulse``)."""
        return self._angle

    @property
    def link_speed(self) -> float:
        """The link speed the actuator reached at the last step [rad/s]."""
        return self._speed

    def command(self, x) -> float:
        """The controller's u* [m/s] for measured state x.

        Filter-aware: v = -K z over z = [x, alpha* - alpha_0, alpha - alpha_0,
        dalpha], passed to the block as u* = v Gamma(alpha*) (the block divides by
        the same Gamma, so it integrates v itself).
        """
        gain = self._gains
        if self._filter_aware:
            blk = self.block
            a_star, a, da = blk.state
            return filter_aware_command(gain, x, a_star, a, da, self.start,
                                        self._gamma_at(a_star), blk.gamma_floor, pick)
        return state_feedback(gain, x)

    def step(self, x, step_index: int) -> float:
        """One control step (number ``step_index``); returns u = Gamma(alpha) dalpha [m/s]."""
        if self.mpc is not None:
            return self._mpc_step(x, step_index)
        u_star = float(self.command(x))
        if not math.isfinite(u_star):
            raise ControllerFault(f"controller returned u* = {u_star} at step {step_index} "
                                  f"(t = {step_index * self.dt:.6f} s); refusing to apply it")
        out = self.block.step(u_star)
        torque = self.load_torque(x, self._angle, self._speed, self._u)
        angle, speed = self.actuator.step(out.alpha, out.alpha_dot, torque, self.dt)
        angle = clamp(angle, self._lo, self._hi)
        self._angle, self._speed = angle, speed
        self._u = u = self._gamma_at(angle) * speed
        self.commanded_u = self._gamma_at(out.alpha) * out.alpha_dot
        self._rows.append((u_star, out.alpha_star, angle, speed, torque, out.at_stop,
                           out.speed_limited, out.range_clamped, out.alpha, *self._extra()))
        return u

    def _mpc_step(self, x, step_index: int) -> float:
        """One control step of the MPC: its command straight to the actuator."""
        torque = self.load_torque(x, self._angle, self._speed, self._u)
        angle_cmd, speed_cmd, u_plan = self.mpc.command(x, self._angle, step_index, torque)
        if not (math.isfinite(angle_cmd) and math.isfinite(speed_cmd)):
            raise ControllerFault(f"the MPC returned angle {angle_cmd}, speed {speed_cmd} at "
                                  f"step {step_index} (t = {step_index * self.dt:.6f} s); "
                                  f"refusing to apply it")
        angle, speed = self.actuator.step(angle_cmd, speed_cmd, torque, self.dt)
        clamped = not (self._lo <= angle <= self._hi)
        angle = min(max(angle, self._lo), self._hi)
        self._angle, self._speed = angle, speed
        self._u = u = self._gamma_at(angle) * speed
        self.commanded_u = u_plan
        act = self.actuator
        stop = bool(getattr(act, "at_stop", False)) or clamped
        # no SAVGS block: never at its command cap; the actuator's own clip is counted
        self._actuator_limited += bool(getattr(act, "speed_limited", False))
        self._rows.append((u_plan, angle_cmd, angle, speed, torque, stop, False, False,
                           angle_cmd, *self._extra()))
        return u

    def load_rows(self, rows: np.ndarray) -> None:
        """Take the per-step record of this drive stepped in a batch of runs
        (``control.link_drive_batch.LinkDriveBatch``): ``rows`` (n_steps, 12) in the
        columns of :meth:`arrays`, replacing what :meth:`step` recorded."""
        self._rows = rows

    def arrays(self) -> dict[str, np.ndarray]:
        a = np.array(self._rows, dtype=float)
        return {"u_star": a[:, 0], "link_angle_cmd": a[:, 1], "link_angle": a[:, 2],
                "link_speed": a[:, 3], "link_torque": a[:, 4], "at_stop": a[:, 5],
                "speed_limited": a[:, 6], "range_clamped": a[:, 7],
                "link_angle_ref": a[:, 8], "deadband_time": a[:, 9], "flank": a[:, 10],
                "supply_limited": a[:, 11]}

    def saturation_times(self) -> dict[str, float]:
        """Time the SAVGS block spent at each of its limits [s]: the link's end stop,
        the cap on the link speed command, the range clamp of the commanded angle."""
        a = self.arrays()
        return {"time_at_link_stop_s": float(np.sum(a["at_stop"]) * self.dt),
                "time_at_command_speed_limit_s": float(np.sum(a["speed_limited"]) * self.dt),
                "time_at_range_clamp_s": float(np.sum(a["range_clamped"]) * self.dt)}

    def actuator_figures(self) -> dict:
        """The actuator's own figures (``hardware.actuator_figures``): tracking error
        of the link angle the actuator reached against the block's command alpha,
        time in the deadband, backlash reversals and time in the play (hobby servo),
        time at the supply limit (DC motor), its parameters as run."""
        a = self.arrays()
        act = self.actuator
        backlash = self._hobby and act.backlash > 0.0
        return actuator_figures(
            a["link_angle_ref"], a["link_angle"], self.dt, parameters=act.parameters(),
            deadband_time=a["deadband_time"] if self._hobby else None,
            flank=a["flank"] if backlash else None,
            supply_limited=a["supply_limited"] if self._dc else None).to_dict()

    def fill(self, trace, u, index=None) -> None:
        """Put the drive's signals into ``trace``; ``index`` maps samples to control steps."""
        a = self.arrays()
        if index is not None:
            a = {k: v[index] for k, v in a.items()}
        trace.u_star = a["u_star"]
        trace.u = np.asarray(u, dtype=float)
        trace.link_angle_cmd = a["link_angle_cmd"]
        trace.link_angle = a["link_angle"]
        trace.link_speed = a["link_speed"]
        trace.link_torque = a["link_torque"]
        trace.link_power = a["link_torque"] * a["link_speed"]

    def diagnostics(self) -> dict:
        a = self.arrays()
        limits = getattr(self.actuator, "limits", None)
        stats = link_stats(a["link_angle"], a["link_speed"], a["link_torque"], limits,
                           link_range=self.link_range)
        stats.update(self.saturation_times())
        stats["actuator"] = getattr(self.actuator, "name", "ideal")
        stats.update(self.actuator_figures())
        out = {"link": stats, "controller_gain": self.K.tolist(),
               "controller_kind": self.kind}
        if self.mpc is not None:
            out["mpc"] = self.mpc_diagnostics()
        return out

    def mpc_diagnostics(self) -> dict:
        """The MPC's report (``MpcLink.diagnostics``) and the time the actuator clipped
        its speed at the torque-speed line [s]."""
        d = self.mpc.diagnostics()
        d["time_actuator_speed_limited_s"] = self._actuator_limited * self.dt
        return d
