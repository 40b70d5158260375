"""The discrete prediction model a quadratic program plans with (the bound, the MPC).

States xi = [x1, x2, dz_s, dz_u, delta]: the linear plant's four (eq. 3.45-3.46,
:func:`savgs_rig.model.plant.build_linear_model`) and the link angle from nominal
delta = alpha - alpha_nom [rad]. The plant's input is u = Gamma(alpha) dalpha/dt
(SPEC section 9), linearised about the nominal link: u = Gamma0 v with v the link
speed, held over each step as the linear simulator holds u (``sim.linear``), so the
plant's step is the exact zero-order hold of :func:`savgs_rig.model.lti.zoh`.

The decision variable mu and the link's own dynamics, per step dt:

* ``ideal``: mu is the link speed, v = mu, delta_k+1 = delta_k + dt mu.
* ``servo`` (the hobby servo's small-signal model, :mod:`savgs_rig.hardware.hobby_servo`):
  mu is the position command, held over frames of ``hold`` steps; the servo's
  proportional loop (gain K) moves the link by its exact mean speed over a step,
  v = (1 - e^(-K dt)) / dt (mu - delta), so delta_k+1 = e^(-K dt) delta + (1 - e^(-K dt)) mu.
  Deadband, backlash and the clip at the torque-speed line are left out; the line
  becomes a linear constraint instead (:meth:`PredictionModel.speed_rows`).
  The first-order, inertia-free and load-free limit of the servo model.
* ``servo_torque`` (the same servo with what is linear in it: the torque-driven loop of
  :mod:`savgs_rig.hardware.hobby_servo` without deadband, backlash, gear friction and
  duty clip): a sixth state, the gear speed w [rad/s]; per sub-step h (the servo
  model's own, ``hobby_servo.substeps``) the duty is held and
  J dw/dt = (T_s K / w0)(mu - delta) - (T_s / w0) w - dT is integrated exactly, dT the
  link torque's change from the static T0 (the load droop). The torque dT = Ct xi + Dt mu
  depends on the step's mean link speed through u = Gamma0 v, which the load slows:
  solved in closed form. mu is the command *less the static droop*
  T0 / (T_s K / w0) (:attr:`PredictionModel.mu_offset`): a run sends mu + mu_offset.

* ``servo_exact`` (the bound's, with the integrated cost): the same servo as
  ``servo_torque`` with its step exact: the joint linear system of the plant and the
  gear, the duty's error held per sub-step, the link torque continuous, composed over
  the sub-steps, and its integrated cost summed over them
  (:func:`_servo_exact_model`); its speed and torque rows leave out the road's part.

* ``dc_speed`` (the DC motor of :mod:`savgs_rig.hardware.dc_motor` with its speed loop,
  speed-commanded): the loop's poles are microseconds (thesis set T(s) = 7.937e8 /
  (s^2 + 3.979e4 s + 7.937e8)), so over a step of milliseconds the link speed is the
  loop's steady state v = g v_ref - d T (``DcMotorServo.static_response``: gain g = T(0),
  droop d [rad/s per N m] of the proportional loop under the link torque T, 28.6 for
  the thesis set: 0.89 rad/s at the static 0.031 N m). T = T0 + t_x xi + c_u v depends
  on v: v (1 + d c_u) = g mu - d t_x xi with mu the speed command *less the static
  droop* d T0 / g (:attr:`PredictionModel.mu_offset`), the torque held at the step's
  start. Limits: the motor's no-load speed and stall torque at its supply (its
  torque-speed line, exact for the motor in steady state).

In all, v = Cv xi + Dv mu; outputs y = Cy xi + Dy mu = [d2z_s, x1, x2]; the link
torque T = F* Gamma (``hardware.link_load.LinearModelTorque``) linearised about the
static state, T = T0 + Ct xi + Dt mu.

The cost's outputs (``cost``): ``sampled`` weighs y at each step's start, y_k = Cy xi_k +
Dy mu_k, as SPEC section 9's bound did; ``integrated`` weighs their mean square over the
step, (1/dt) int_0^dt y(t)' W y(t) dt with the plant between samples (its states under
the held u = Gamma0 v and the held mean road velocity w), a quadratic form in
[xi_k, mu_k, w_k] per output (:attr:`PredictionModel.Yg`, :func:`output_gram`; one
Van Loan exponential, :func:`savgs_rig.model.lti.gram`). The sampled cost can be
driven to zero at the samples while the output between them is not (the DC motor's
sampled bound +100 %, +90.3 % replayed at 0.125 ms: notes/bound-mpc.md); the
integrated one is the rms a fine-stepped run of the same held inputs measures, in the
limit of a fine step: exact for the ideal link and the DC motor (their replay holds
the speed as the model does), while the servo's own speed varies within a step, which
the model's held mean leaves out (C1 bump: integrated bound +24.79 %, its plan through
the servo every 0.125 ms +22.51 %).

Scaling (SPEC section 9: the outputs span 1e-1 m/s^2 to 1e-5 m and an unscaled
problem stalls OSQP): :attr:`PredictionModel.scale_x` and ``scale_mu`` are typical
magnitudes; a QP works in xi / scale_x, mu / scale_mu (:meth:`PredictionModel.scaled`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from savgs_rig.hardware.hobby_servo import (
    MG996R_FRAME_PERIOD,
    MG996R_LOOP_GAIN,
    MG996R_REFLECTED_INERTIA,
    substeps,
)
from savgs_rig.hardware.servo import MG996R_4V8
from savgs_rig.model import plant
from savgs_rig.model.lti import gram, zoh
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import G_ACC, Configuration

#: Typical magnitudes of xi = [x1, x2, dz_s, dz_u, delta] for the scaled QP
#: (assumption: the C1/C2 bump's passive peaks, rounded to a decade: 1 mm strut,
#: 0.1 mm tyre, 10 mm/s speeds, 0.1 rad link).
STATE_SCALE = np.array([1e-3, 1e-4, 1e-2, 1e-2, 0.1])
#: Typical gear speed [rad/s] (``servo_torque``'s sixth state; assumption: the
#: bound's 0.84 rad/s link speed peak rounded to a decade).
GEAR_SPEED_SCALE = 1.0


@dataclass(frozen=True)
class LinkActuatorModel:
    """The link actuator as a QP sees it (linear).

    Attributes
    ----------
    kind : {"ideal", "servo", "servo_torque", "servo_exact", "dc_speed"}
        Speed-commanded link, or the hobby servo's position loop with framed commands
        (first-order, or torque-driven with inertia and load droop: its step's mean
        speed held, or ``servo_exact`` its exact sampled-data map within the step), or
        the DC motor's speed loop (static gain and load droop).
    max_speed : float
        No-load speed [rad/s] (SPEC section 10: MG996R 4.8 V 6.16 rad/s).
    stall_torque : float or None
        Stall torque [N m]: the torque-speed line and |T| <= stall become
        constraints; None: only |v| <= max_speed.
    loop_gain : float or None
        Servo position-loop gain [1/s] (``servo`` only).
    frame_period : float or None
        Time a position command is held [s] (``servo`` only).
    reflected_inertia : float or None
        Rotor inertia at the output [kg m^2] (``servo_torque`` only).
    speed_gain, load_droop : float or None
        The DC speed loop's static gain [-] and droop under the link torque
        [rad/s per N m] (``dc_speed`` only).
    duty_hold : float or None
        How long the servo's duty is held [s] (``servo_exact`` only): the rig's servo
        updates it every physics step; None: the servo model's own sub-steps
        (``hobby_servo.substeps``, as the Python servo of the linear model holds it).
    name : str
    """

    kind: str
    max_speed: float
    stall_torque: float | None = None
    loop_gain: float | None = None
    frame_period: float | None = None
    reflected_inertia: float | None = None
    speed_gain: float | None = None
    load_droop: float | None = None
    duty_hold: float | None = None
    name: str = ""


def servo_exact_link(duty_hold: float | None = None, **kwargs) -> LinkActuatorModel:
    """:func:`hobby_servo_link`'s torque-driven servo as ``servo_exact`` (module notes),
    its duty held ``duty_hold`` [s] (None: the servo model's own sub-steps)."""
    m = hobby_servo_link(**kwargs)
    if m.kind != "servo_torque":
        raise ValueError("servo_exact needs the torque-driven servo (a reflected inertia)")
    if duty_hold is not None and not (math.isfinite(duty_hold) and duty_hold > 0):
        raise ValueError(f"servo_exact: the duty's hold must be a positive time, found "
                         f"{duty_hold}")
    return replace(m, kind="servo_exact", duty_hold=duty_hold,
                   name=m.name + "; exact within each step (the joint sampled-data map)")


def ideal_link(max_speed: float = MG996R_4V8["no_load_speed"]) -> LinkActuatorModel:
    """A link that takes any speed within +-``max_speed`` [rad/s] at once (SPEC 9's bound)."""
    return LinkActuatorModel(kind="ideal", max_speed=float(max_speed),
                             name=f"ideal link, |speed| <= {max_speed:.4g} rad/s")


def hobby_servo_link(supply: dict = MG996R_4V8, loop_gain: float = MG996R_LOOP_GAIN,
                     frame_period: float = MG996R_FRAME_PERIOD,
                     reflected_inertia: float | None = MG996R_REFLECTED_INERTIA
                     ) -> LinkActuatorModel:
    """The MG996R hobby servo's small-signal model: frames, P loop, torque-speed line.

    ``reflected_inertia`` [kg m^2] (default the servo model's 9e-4): the torque-driven
    loop with inertia and load droop (``servo_torque``; 0 keeps the droop without
    inertia); None: the first-order, inertia- and load-free loop (``servo``).
    """
    if reflected_inertia is not None:
        return LinkActuatorModel(
            kind="servo_torque", max_speed=float(supply["no_load_speed"]),
            stall_torque=float(supply["stall_torque"]), loop_gain=float(loop_gain),
            frame_period=float(frame_period), reflected_inertia=float(reflected_inertia),
            name=(f"MG996R {supply['voltage']:g} V small-signal: {1e3 * frame_period:g} ms "
                  f"frames, torque-driven P loop {loop_gain:g} 1/s, inertia "
                  f"{reflected_inertia:g} kg m^2, load droop, torque-speed line; no "
                  "deadband, backlash, friction or duty clip"))
    return LinkActuatorModel(
        kind="servo", max_speed=float(supply["no_load_speed"]),
        stall_torque=float(supply["stall_torque"]), loop_gain=float(loop_gain),
        frame_period=float(frame_period),
        name=(f"MG996R {supply['voltage']:g} V small-signal: {1e3 * frame_period:g} ms "
              f"frames, P loop {loop_gain:g} 1/s, torque-speed line; no deadband, "
              "backlash or friction"))


def dc_motor_link(actuator) -> LinkActuatorModel:
    """The QP's model of a :class:`~savgs_rig.hardware.dc_motor.DcMotorServo` (its speed
    loop's static gain and load droop, its no-load speed and stall torque at its supply:
    ``DcMotorServo.limits``)."""
    g, d = actuator.static_response()
    lim = actuator.limits
    return LinkActuatorModel(
        kind="dc_speed", max_speed=float(lim.max_speed), stall_torque=float(lim.max_torque),
        speed_gain=g, load_droop=d,
        name=(f"{actuator.name} ({actuator.params.v_max:g} V): speed loop as its steady "
              f"state (gain {g:.7g}, droop {d:.4g} rad/s per N m), |v| <= "
              f"{lim.max_speed:.4g} rad/s, torque-speed line to {lim.max_torque:.4g} N m"))


@dataclass(frozen=True)
class PredictionModel:
    """xi_k+1 = Phi xi_k + G mu_k + E w_k (w: mean road velocity over the step [m/s]).

    Attributes
    ----------
    dt : float  Step [s].
    Phi : ndarray (n, n);  G, E : ndarray (n,)  n = 5, or 6 for ``servo_torque`` and
        ``servo_exact``
        (the gear speed [rad/s] last).
    Cy : ndarray (3, n);  Dy : ndarray (3,)  Outputs [m/s^2, m, m].
    Cv : ndarray (n,);  Dv : float  Link speed (mean over the step) [rad/s].
    Ct : ndarray (n,);  Dt : float;  T0 : float  Linearised link torque [N m].
    Tv : float  The torque's slope on the (equivalent) link speed, dT/dv = Gamma0 c_eq
        Gamma0 [N m s/rad]: Ct - Tv Cv is the torque's part without the speed (the
        strut's spring and damper on x and Gamma' on delta), which
        :meth:`HorizonQP.set_link_gamma` rescales along the plan.
    hold : int  Steps a decision is held (servo frames; 1 for ideal).
    mu_offset : float  Added to mu when it is sent [rad] (``servo_torque``: the static
        droop T0 / (T_s K / w0); 0 otherwise).
    gamma0 : float  Gamma at nominal [m/rad].
    actuator : LinkActuatorModel
    scale_x : ndarray (n,);  scale_mu : float  Typical magnitudes (see module notes).
    Yg : ndarray (3, n + 2, n + 2) or None  The ``integrated`` cost: the step's mean of
        y_i(t)^2 as a quadratic form in [xi, mu, w] per output i (module notes); None:
        the ``sampled`` cost (y_k = Cy xi_k + Dy mu_k).
    """

    dt: float
    Phi: np.ndarray
    G: np.ndarray
    E: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    Cv: np.ndarray
    Dv: float
    Ct: np.ndarray
    Dt: float
    T0: float
    hold: int
    gamma0: float
    actuator: LinkActuatorModel
    scale_x: np.ndarray
    scale_mu: float
    mu_offset: float = 0.0
    Tv: float = math.nan
    Yg: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.Phi.shape[0]

    @property
    def cost(self) -> str:
        """``integrated`` (with :attr:`Yg`) or ``sampled``."""
        return "sampled" if self.Yg is None else "integrated"

    def output_form(self, weights) -> np.ndarray:
        """The stage's weighted output cost sum_i W_i y_i^2 as a quadratic form in
        [xi, mu, w] ((n + 2, n + 2); the sampled cost has no w term)."""
        W = np.asarray(weights, dtype=float)
        if self.Yg is not None:
            return np.einsum("i,ijk->jk", W, self.Yg)
        c = np.column_stack([self.Cy, self.Dy, np.zeros(3)])
        return c.T @ (W[:, None] * c)

    def scaled(self) -> PredictionModel:
        """The same model in the scaled variables xi/scale_x, mu/scale_mu (T0 in N m,
        outputs and speed in their own units: only the variables are scaled)."""
        S, s = self.scale_x, self.scale_mu
        Yg = self.Yg
        if Yg is not None:
            d = np.concatenate([S, [s, 1.0]])
            Yg = Yg * d[None, :, None] * d[None, None, :]
        return replace(self, Phi=self.Phi * S[None, :] / S[:, None], G=self.G * s / S, Yg=Yg,
                       E=self.E / S, Cy=self.Cy * S[None, :], Dy=self.Dy * s,
                       Cv=self.Cv * S, Dv=self.Dv * s, Ct=self.Ct * S, Dt=self.Dt * s,
                       scale_x=np.ones_like(S), scale_mu=1.0)

    def step(self, xi, mu, w):
        """One step of the model (unscaled variables)."""
        return self.Phi @ xi + self.G * mu + self.E * w


def gamma_slope(cfg: Configuration, d: float | None = None, h: float = 1e-4) -> float:
    """dGamma/dalpha at the link rotation ``d`` [m/rad^2] (central difference of
    ``kinematics.gamma``, step ``h`` [rad])."""
    d = cfg.nominal_link if d is None else d
    a = cfg.alpha_la_eq
    return float((kin.gamma(cfg, a, d + h) - kin.gamma(cfg, a, d - h)) / (2.0 * h))


COSTS = ("sampled", "integrated")


def prediction_model(cfg: Configuration, dt: float, actuator: LinkActuatorModel,
                     k_eq_form: str = "simple", cost: str = "sampled") -> PredictionModel:
    """The prediction model of configuration ``cfg`` at step ``dt`` [s], with the
    ``sampled`` or ``integrated`` output cost (module notes).

    Raises ValueError when a servo frame is not a whole number of steps or the cost is
    unknown.
    """
    if cost not in COSTS:
        raise ValueError(f"QP cost must be one of {COSTS}, found {cost!r}")
    model = _prediction_model(cfg, dt, actuator, k_eq_form)
    if actuator.kind == "servo_exact":      # its own Gram over the sub-steps, or none
        return model if cost == "integrated" else replace(model, Yg=None)
    if cost == "integrated":
        lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)
        model = replace(model, Yg=output_gram(lm, model))
    return model


def step_gram(lm, dt: float) -> np.ndarray:
    """(3, 6, 6): the mean of y_i(t)^2 over a step ``dt`` [s] of the linear model ``lm``
    with its inputs held, as a quadratic form in s = [x1, x2, dz_s, dz_u, u, w] at the
    step's start (u the equivalent actuator's speed, w the road velocity [m/s]).

    Between samples ds/dt = [[A, B_u, B_w], 0, 0] s, so y_i(t) = c_i e^(A_s t) s_0 with
    c_i = [C_i, D_i, 0] and (1/dt) int_0^dt y_i^2 dt = s_0' (lti.gram(A_s, c_i' c_i,
    dt) / dt) s_0.
    """
    A_s = np.zeros((6, 6))
    A_s[:4, :4], A_s[:4, 4], A_s[:4, 5] = lm.A, lm.B_u, lm.B_w
    out = np.empty((3, 6, 6))
    for i in range(3):
        c = np.concatenate([lm.C[i], [lm.D[i], 0.0]])
        out[i] = gram(A_s, np.outer(c, c), dt) / dt
    return out


def integrated_mean_squares(lm, dt: float, x, u, w) -> np.ndarray:
    """(3,): the mean over the steps of each output's mean square within its step,
    [(m/s^2)^2, m^2, m^2], for states ``x`` (N, 4) at the steps' starts and the inputs
    ``u``, ``w`` (N,) held over them (:func:`step_gram`): the rms a fine-stepped
    simulation of the same held inputs measures, in the limit of a fine step."""
    S = np.column_stack([np.asarray(x, dtype=float), np.asarray(u, dtype=float),
                         np.asarray(w, dtype=float)])
    return np.einsum("kj,ijl,kl->i", S, step_gram(lm, dt), S) / len(S)


def output_gram(lm, model: PredictionModel) -> np.ndarray:
    """Yg (3, n + 2, n + 2): :func:`step_gram` in the model's [xi, mu, w], with
    u = Gamma0 (Cv xi + Dv mu), the step's mean link speed as the model's Phi holds it
    (unscaled)."""
    n = model.n
    T = np.zeros((6, n + 2))
    T[:4, :4] = np.eye(4)
    T[4, :n] = model.gamma0 * np.asarray(model.Cv, dtype=float)
    T[4, n] = model.gamma0 * model.Dv
    T[5, n + 1] = 1.0
    return np.einsum("ja,ijk,kb->iab", T, step_gram(lm, model.dt), T)


def _prediction_model(cfg: Configuration, dt: float, actuator: LinkActuatorModel,
                      k_eq_form: str) -> PredictionModel:
    """:func:`prediction_model` without the held-input Gram (``servo_exact`` carries
    its own, :func:`_servo_exact_model`; the others none)."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"QP step must be a finite time > 0 [s], found {dt}")
    lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)
    Ad, Bd = zoh(lm.A, np.column_stack([lm.B_u, lm.B_w]), dt)
    bu, bw = Bd[:, 0], Bd[:, 1]
    g0 = lm.gamma
    f0 = cfg.m_s * G_ACC
    T0 = f0 * g0
    c_u = g0 * lm.c_eq * g0                            # dT/dv through u = Gamma0 v
    # T = F* Gamma(alpha), F* = m_s g - k x1 - c (dz_s - u - dz_u) (link_load), about
    # the static state: T0 = m_s g Gamma0, dT = m_s g Gamma' delta + Gamma0 dF*; the
    # part without the link speed's term c_u v:
    t_x = np.array([-g0 * lm.k_eq, 0.0, -g0 * lm.c_eq, g0 * lm.c_eq, f0 * gamma_slope(cfg)])
    hold = 1
    if actuator.kind in ("servo", "servo_torque", "servo_exact"):
        hold = int(round(actuator.frame_period / dt))
        if hold < 1 or abs(hold * dt - actuator.frame_period) > 1e-9 * actuator.frame_period:
            raise ValueError(f"servo frame {actuator.frame_period} s is not a whole number "
                             f"of QP steps of {dt} s")
    if actuator.kind == "servo_torque":
        return _servo_torque_model(dt, actuator, Ad, bu, bw, lm, t_x, c_u, T0, hold)
    if actuator.kind == "servo_exact":
        return _servo_exact_model(dt, actuator, lm, t_x, c_u, T0, hold)
    if actuator.kind == "dc_speed":
        return _dc_speed_model(dt, actuator, Ad, bu, bw, lm, t_x, c_u, T0)
    if actuator.kind == "ideal":
        ad, bd, cv, dv = 1.0, dt, 0.0, 1.0
        scale_mu = 1.0                                  # [rad/s]
    elif actuator.kind == "servo":
        e = math.exp(-actuator.loop_gain * dt)
        a = (1.0 - e) / dt
        ad, bd, cv, dv = e, 1.0 - e, -a, a
        scale_mu = 0.1                                  # [rad]
    else:
        raise ValueError(f"actuator kind must be 'ideal', 'servo', 'servo_torque', "
                         f"'servo_exact' or 'dc_speed', found "
                         f"{actuator.kind!r}")
    n = 5
    Phi = np.zeros((n, n))
    Phi[:4, :4] = Ad
    Phi[:4, 4] = g0 * bu * cv
    Phi[4, 4] = ad
    G = np.concatenate([g0 * bu * dv, [bd]])
    E = np.concatenate([bw, [0.0]])
    Cy = np.column_stack([lm.C, lm.D * g0 * cv])
    Dy = lm.D * g0 * dv
    Cv = np.array([0.0, 0.0, 0.0, 0.0, cv])
    Ct = t_x + c_u * Cv
    Dt = c_u * dv
    return PredictionModel(dt=float(dt), Phi=Phi, G=G, E=E, Cy=Cy, Dy=Dy, Cv=Cv, Dv=dv,
                           Ct=Ct, Dt=Dt, T0=T0, hold=hold, gamma0=g0, actuator=actuator,
                           scale_x=STATE_SCALE.copy(), scale_mu=scale_mu, Tv=float(c_u))


def servo_step_map(actuator: LinkActuatorModel, dt: float,
                   n_sub: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The torque-driven servo loop over one step ``dt`` [s] as a linear map.

    z_k+1 = A z_k + B [mu, dT], z = [delta, w] (link angle [rad], gear speed [rad/s]),
    mu the target [rad], dT the load torque [N m] held over the step: the sub-steps of
    :func:`savgs_rig.hardware.hobby_servo.substeps` (``n_sub`` to override the count),
    the duty K (mu - delta) / w0 held over each, J dw/dt = T_s u - (T_s / w0) w - dT
    integrated exactly within it (as ``hobby_servo.HobbyServoMG996R.step`` with no
    deadband, backlash, friction or duty clip).

    Returns
    -------
    A : ndarray (2, 2);  B : ndarray (2, 2)
    """
    K, w0, ts = actuator.loop_gain, actuator.max_speed, actuator.stall_torque
    n, h = substeps(dt, K) if n_sub is None else (int(n_sub), dt / int(n_sub))
    slope = ts / w0                                      # back-EMF slope [N m s/rad]
    tc = actuator.reflected_inertia / slope              # mechanical time constant [s]
    dec = math.exp(-h / tc) if tc > 0.0 else 0.0
    g = tc * (1.0 - dec)
    # w_inf = K (mu - delta) - dT / slope; delta' = delta + w_inf (h - g) + w g;
    # w' = w_inf (1 - dec) + w dec
    a_sub = np.array([[1.0 - K * (h - g), g], [-K * (1.0 - dec), dec]])
    b_sub = np.array([[K * (h - g), -(h - g) / slope], [K * (1.0 - dec), -(1.0 - dec) / slope]])
    A, B = np.eye(2), np.zeros((2, 2))
    for _ in range(n):
        A, B = a_sub @ A, a_sub @ B + b_sub
    return A, B


def _servo_torque_model(dt, actuator, Ad, bu, bw, lm, t_x, c_u, T0, hold):
    """``prediction_model`` for ``servo_torque`` (module notes); xi = [x, delta, w]."""
    g0 = lm.gamma
    A, B = servo_step_map(actuator, dt)
    n = 6
    # dT = P + c_u v with P = t_x . xi[:5]; v = (delta_k+1 - delta_k) / dt
    #    = (a . z + bm mu + bt dT) / dt, so v (dt - bt c_u) = a . z + bm mu + bt P.
    P = np.concatenate([t_x, [0.0]])
    a_row = np.zeros(n)
    a_row[4], a_row[5] = A[0, 0] - 1.0, A[0, 1]
    den = dt - B[0, 1] * c_u
    Cv = (a_row + B[0, 1] * P) / den
    Dv = float(B[0, 0] / den)
    Ct = P + c_u * Cv
    Dt = float(c_u * Dv)
    Phi = np.zeros((n, n))
    Phi[:4, :4] = Ad
    Phi[:4] += np.outer(g0 * bu, Cv)
    Phi[4:, 4:] = A
    Phi[4:] += np.outer(B[:, 1], Ct)
    G = np.concatenate([g0 * bu * Dv, B[:, 0] + B[:, 1] * Dt])
    E = np.concatenate([bw, [0.0, 0.0]])
    Cy = np.column_stack([lm.C, np.zeros((3, 2))]) + np.outer(lm.D * g0, Cv)
    Dy = lm.D * g0 * Dv
    offset = _static_droop(actuator, T0)
    return PredictionModel(dt=float(dt), Phi=Phi, G=G, E=E, Cy=Cy, Dy=Dy, Cv=Cv, Dv=Dv,
                           Ct=Ct, Dt=Dt, T0=T0, hold=hold, gamma0=g0, actuator=actuator,
                           scale_x=np.concatenate([STATE_SCALE, [GEAR_SPEED_SCALE]]),
                           scale_mu=0.1, mu_offset=float(offset), Tv=float(c_u))


def _static_droop(actuator: LinkActuatorModel, T0: float) -> float:
    """The torque-driven servo's static droop under the static link torque ``T0``
    [N m]: T0 / (T_s K / w0) [rad] (its duty's gain; ``PredictionModel.mu_offset``)."""
    return T0 / (actuator.stall_torque * actuator.loop_gain / actuator.max_speed)


def exact_sub_steps(actuator: LinkActuatorModel, dt: float) -> tuple[int, float]:
    """(count, length [s]) of the sub-steps over which ``servo_exact`` holds the duty in
    a step ``dt``: ``actuator.duty_hold``, or the servo model's own
    (``hobby_servo.substeps``). Raises ValueError when the hold does not divide ``dt``."""
    if actuator.duty_hold is None:
        return substeps(dt, actuator.loop_gain)
    n_sub = int(round(dt / actuator.duty_hold))
    if n_sub < 1 or abs(n_sub * actuator.duty_hold - dt) > 1e-9 * dt:
        raise ValueError(f"servo_exact: the duty's hold {actuator.duty_hold} s does not "
                         f"divide the step {dt} s")
    return n_sub, dt / n_sub


def _servo_exact_model(dt, actuator, lm, t_x, c_u, T0, hold):
    """``prediction_model`` for ``servo_exact``; xi = [x, delta, w] (module notes).

    The joint linear system of the plant and the servo's gear, z = [x, delta, w]:
    dx/dt = A x + B_u Gamma0 w + B_w w_road, ddelta/dt = w, and
    tc dw/dt = K e_j - w - dT(t) / s (s = T_s / w0, tc = J / s) with the duty's error
    e_j = mu - delta_j held over each of the servo model's sub-steps
    (``hobby_servo.substeps``, or ``LinkActuatorModel.duty_hold``) and the link torque
    dT(t) = t_x [x, delta] + c_u w at every instant (``servo_torque`` holds it, and the
    link speed, at the step's mean).
    Each sub-step is the exact ZOH of [e, w_road]; the step is their composition; the
    integrated cost's form (:attr:`PredictionModel.Yg`) is the sum over the sub-steps of
    their Van Loan grams mapped back to [xi, mu, w]. The step's mean link speed
    (delta_k+1 - delta_k) / dt and the torque rows have a road term the QP's rows do not
    carry (left out: the road moves the link only through the servo's droop).
    """
    K, w0, ts, J = (actuator.loop_gain, actuator.max_speed, actuator.stall_torque,
                    actuator.reflected_inertia)
    n_sub, h = exact_sub_steps(actuator, dt)
    slope = ts / w0
    tc = J / slope
    g0 = lm.gamma
    Ac, Bc = np.zeros((6, 6)), np.zeros((6, 2))
    Ac[:4, :4], Ac[:4, 5], Ac[4, 5] = lm.A, lm.B_u * g0, 1.0
    Ac[5, :5] = -np.asarray(t_x, dtype=float) / (slope * tc)
    Ac[5, 5] = (-1.0 - c_u / slope) / tc
    Bc[5, 0], Bc[:4, 1] = K / tc, lm.B_w
    Ad, Bd = zoh(Ac, Bc, h)
    e_delta = np.eye(6)[4]
    A_sub = Ad - np.outer(Bd[:, 0], e_delta)          # e_j = mu - delta_j
    A8 = np.zeros((8, 8))
    A8[:6, :6], A8[:6, 6:] = Ac, Bc
    grams = []
    for i in range(3):
        c = np.zeros(8)
        c[:4], c[5] = lm.C[i], lm.D[i] * g0           # y = C x + D u, u = Gamma0 w
        grams.append(gram(A8, np.outer(c, c), h))
    P, g, q = np.eye(6), np.zeros(6), np.zeros(6)     # z_j = P z_0 + g mu + q w_road
    Yg = np.zeros((3, 8, 8))
    for _ in range(n_sub):
        T = np.zeros((8, 8))                          # [z_j, e_j, w] from [z_0, mu, w]
        T[:6, :6], T[:6, 6], T[:6, 7] = P, g, q
        T[6, :6], T[6, 6], T[6, 7] = -P[4], 1.0 - g[4], -q[4]
        T[7, 7] = 1.0
        Yg += np.einsum("ja,ijk,kb->iab", T, np.array(grams), T)
        P, g, q = A_sub @ P, A_sub @ g + Bd[:, 0], A_sub @ q + Bd[:, 1]
    Cv = (P[4] - e_delta) / dt
    Dv = float(g[4] / dt)
    Pt = np.concatenate([t_x, [0.0]])
    Cy = np.zeros((3, 6))
    Cy[:, :4], Cy[:, 5] = lm.C, lm.D * g0
    offset = _static_droop(actuator, T0)
    return PredictionModel(dt=float(dt), Phi=P, G=g, E=q, Cy=Cy, Dy=np.zeros(3), Cv=Cv,
                           Dv=Dv, Ct=Pt + c_u * Cv, Dt=float(c_u * Dv), T0=T0, hold=hold,
                           gamma0=g0, actuator=actuator,
                           scale_x=np.concatenate([STATE_SCALE, [GEAR_SPEED_SCALE]]),
                           scale_mu=0.1, mu_offset=float(offset), Tv=float(c_u),
                           Yg=Yg / dt)


def _dc_speed_model(dt, actuator, Ad, bu, bw, lm, t_x, c_u, T0):
    """``prediction_model`` for ``dc_speed`` (module notes); xi = [x, delta]."""
    g0 = lm.gamma
    g, d = actuator.speed_gain, actuator.load_droop
    den = 1.0 + d * c_u
    Cv = -d * t_x / den
    Dv = g / den
    n = 5
    Phi = np.zeros((n, n))
    Phi[:4, :4] = Ad
    Phi[:4] += np.outer(g0 * bu, Cv)
    Phi[4] = np.eye(n)[4] + dt * Cv
    G = np.concatenate([g0 * bu * Dv, [dt * Dv]])
    E = np.concatenate([bw, [0.0]])
    Cy = np.column_stack([lm.C, np.zeros(3)]) + np.outer(lm.D * g0, Cv)
    Dy = lm.D * g0 * Dv
    return PredictionModel(dt=float(dt), Phi=Phi, G=G, E=E, Cy=Cy, Dy=Dy, Cv=Cv,
                           Dv=float(Dv), Ct=t_x + c_u * Cv, Dt=float(c_u * Dv), T0=T0,
                           hold=1, gamma0=g0, actuator=actuator, scale_x=STATE_SCALE.copy(),
                           scale_mu=1.0, mu_offset=float(d * T0 / g), Tv=float(c_u))
