"""The thesis's DC motor with its state-feedback speed loop, driving the link.

DC motor (thesis section 3.2.3, Table 3.2, eq. 3.53-3.63; SPEC section 4)::

    L di/dt = V - k_e w - r i,     J dw/dt = k_t i - b w - T_L / N,   V = N_bar w_ref - K x

states x = [i, w] (motor current and speed), N the gear ratio (link speed = w / N).
The thesis's reference structure is eq. 3.59, x' = (A - B K) x + B u_dc with the
speed command itself as u_dc: N_bar = 1. Its K_dc = [2.7556, 0.82134] has unit DC
gain by construction: K_2 = 1 - k_e - (r + K_1) b / k_e makes the steady-state
error vanish, to -1.35e-6 with the rounded gains (the thesis's 1.975e-5 came from a
rounded expression, SPEC section 4). A proportional speed loop droops under load:
w_ss = T(0) (w_ref - (r + K_1) T_L / (N^2 k_t N_bar)) at the link (28.6 rad/s per
N m for the thesis set at N = 1, 29.5 for the datasheet set); the outer position loop
removes the drift but leaves an angle error of droop / omega_p (about 0.5 deg at the
0.031 N m static preload with the default omega_p = 100 rad/s and N = 1).

Reference tracking and the step call: :mod:`savgs_rig.hardware.actuator_common`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from savgs_rig.hardware.actuator_common import ActuatorLimits, end_stop
from savgs_rig.model.lti import zoh
from savgs_rig.model.savgs_filter import step_overshoot_pct


@dataclass(frozen=True)
class DcMotorParameters:
    """One DC-motor parameter set (thesis Table 3.2 form).

    Attributes
    ----------
    name : str
        Short name of the set ("thesis", "datasheet").
    J : float
        Rotor inertia [kg m^2].
    b : float
        Viscous friction [N m s].
    k_e : float
        Back-emf constant [V s/rad].
    k_t : float
        Torque constant [N m/A].
    r : float
        Armature resistance [Ohm].
    L : float
        Armature inductance [H].
    v_max : float or None
        Supply voltage limit |V| <= v_max [V]; None for none.
    source : str
        Where the numbers come from.
    """

    name: str
    J: float
    b: float
    k_e: float
    k_t: float
    r: float
    L: float
    v_max: float | None
    source: str

    def no_load_speed(self, voltage: float | None = None) -> float:
        """Steady speed with no load at ``voltage`` (default v_max) [rad/s].

        w0 = k_t V / (r b + k_e k_t), eq. 3.55-3.56 in steady state.
        """
        v = self.v_max if voltage is None else voltage
        return self.k_t * v / (self.r * self.b + self.k_e * self.k_t)

    def stall_torque(self, voltage: float | None = None) -> float:
        """Torque at zero speed at ``voltage`` (default v_max) [N m]: k_t V / r."""
        v = self.v_max if voltage is None else voltage
        return self.k_t * v / self.r


# Thesis Table 3.2 as the thesis used it: k_e = 0.1214 V s/rad for both constants
# ("we will use k_e to represent both", section 3.2.3.2). 0.1214 is 2 pi times the
# table's k_t = 0.01933 N m/A, most likely a unit slip (SPEC section 4); kept here
# because it reproduces the thesis's step response (eq. 3.62-3.63). The thesis has
# no voltage limit; 12 V is the motor's nominal voltage (never reached by its 1 rad/s
# step, which starts at 1 V).
THESIS_DC_MOTOR = DcMotorParameters(
    name="thesis", J=1.7e-6, b=2e-3, k_e=0.1214, k_t=0.1214, r=0.72, L=9e-5, v_max=12.0,
    source="thesis Table 3.2 with k_t = k_e = 0.1214 as in section 3.2.3.2")

# FAULHABER 2657W012CXR made consistent (SPEC section 4):
# - J 1.7e-6 kg m^2 (17 g cm^2), r 0.72 Ohm, L 9e-5 H: Table 3.2 (these match the
#   maker's figures for the 12 V winding);
# - k_t = k_e = 0.01933 (Table 3.2's k_t, 19.33 mN m/A; in SI the two are equal,
#   2.02 mV/rpm): 12 V then gives (12 - r I0)/k_e = 618.0 rad/s = 5901 rpm, the
#   datasheet's no-load speed of about 5900 rpm;
# - b from the no-load current I0 = 0.075 A (the figure the project brief quotes
#   for this winding; it could not be re-read from a datasheet here, and the
#   no-load speed cannot pin it: 5900 +- 50 rpm allows 0 to 0.5 A). All friction is
#   lumped as viscous at no-load speed: b = k_t I0 / w0 = 2.35e-6 N m s (the real
#   motor's friction is mostly Coulomb, so b underestimates friction at low speed);
# - the 12 V supply limit.
_I0_DATASHEET = 0.075                                   # no-load current [A]
_W0_DATASHEET = (12.0 - 0.72 * _I0_DATASHEET) / 0.01933  # no-load speed [rad/s]
DATASHEET_DC_MOTOR = DcMotorParameters(
    name="datasheet", J=1.7e-6, b=0.01933 * _I0_DATASHEET / _W0_DATASHEET,
    k_e=0.01933, k_t=0.01933, r=0.72, L=9e-5, v_max=12.0,
    source="FAULHABER 2657W012CXR: Table 3.2 J, r, L, k_t; k_e = k_t; b from "
           "no-load current 0.075 A at 618 rad/s; 12 V")

DC_MOTORS = {"thesis": THESIS_DC_MOTOR, "datasheet": DATASHEET_DC_MOTOR}

# Assumption: an incremental encoder of 512 lines on the motor shaft, decoded in
# quadrature (x 4): 2048 counts per motor turn (the thesis names no sensor; 512 lines
# is a common option on FAULHABER 2657 motors' encoders). At N = 1 one count is
# 2 pi / 2048 = 3.07e-3 rad = 0.176 deg of link.
DC_ENCODER_COUNTS = 512 * 4


@dataclass(frozen=True)
class SpeedLoopGain:
    """State-feedback speed loop V = n_bar w_ref - K [i, w].

    Attributes
    ----------
    K : (float, float)
        Gains on current [V/A] and motor speed [V s/rad].
    n_bar : float
        Reference gain [V s/rad].
    source : str
        Where the gain comes from.
    """

    K: tuple[float, float]
    n_bar: float
    source: str


THESIS_SPEED_LOOP = SpeedLoopGain(
    K=(2.7556, 0.82134), n_bar=1.0,
    source="thesis section 3.2.3.3 (LQR gain K_dc); reference enters as u_dc, eq. 3.59")


def dc_motor_matrices(params: DcMotorParameters):
    """Open-loop DC motor (eq. 3.57-3.58) with states [i, w].

    Returns
    -------
    A : ndarray, shape (2, 2)
    B : ndarray, shape (2,)
        Voltage input [1/H, 0].
    E : ndarray, shape (2,)
        Load-torque input at the motor shaft [0, -1/J].
    """
    p = params
    A = np.array([[-p.r / p.L, -p.k_e / p.L], [p.k_t / p.J, -p.b / p.J]])
    return A, np.array([1.0 / p.L, 0.0]), np.array([0.0, -1.0 / p.J])


def speed_loop(params: DcMotorParameters, K, n_bar: float = 1.0):
    """Closed speed loop x' = A_cl x + B_cl w_ref, w = C x (eq. 3.59).

    Parameters
    ----------
    params : DcMotorParameters
    K : sequence of 2 floats
        State-feedback gain on [i [A], w [rad/s]].
    n_bar : float
        Reference gain [V s/rad].

    Returns
    -------
    A_cl : ndarray, shape (2, 2)
    B_cl : ndarray, shape (2,)
    C : ndarray, shape (2,)
        Speed output [0, 1].
    """
    A, B, _ = dc_motor_matrices(params)
    K = np.asarray(K, dtype=float).reshape(2)
    return A - np.outer(B, K), B * n_bar, np.array([0.0, 1.0])


def speed_loop_metrics(params: DcMotorParameters, K, n_bar: float = 1.0) -> dict:
    """Second-order figures of the closed speed loop (eq. 3.60-3.63).

    T(s) = C (sI - A_cl)^-1 B_cl = (k_t n_bar / (J L)) / (s^2 + 2 zeta w_n s + w_n^2)
    has no zero, so the overshoot is the closed form 100 exp(-zeta pi/sqrt(1-zeta^2)).

    Returns
    -------
    dict
        omega_n [rad/s], zeta [-], overshoot_pct [%], dc_gain [-],
        steady_state_error [-] (1 - dc_gain, unit step), num (T's numerator
        constant [1/s^2]), den ([1, a1 [1/s], a0 [1/s^2]]), peak_time [s].
    """
    A_cl, B_cl, C = speed_loop(params, K, n_bar)
    a0 = float(np.linalg.det(A_cl))
    a1 = float(-np.trace(A_cl))
    num = float(A_cl[1, 0] * B_cl[0])   # C adj(sI - A_cl) B_cl, with B_cl = [n_bar/L, 0]
    if a0 <= 0.0 or a1 <= 0.0:
        raise ValueError(f"speed loop is not stable: s^2 + {a1:.4g} s + {a0:.4g}")
    w_n = math.sqrt(a0)
    zeta = a1 / (2.0 * w_n)
    dc = num / a0
    over = step_overshoot_pct(zeta)
    t_peak = math.pi / (w_n * math.sqrt(1.0 - zeta**2)) if zeta < 1 else math.inf
    return {"omega_n": w_n, "zeta": zeta, "overshoot_pct": over, "dc_gain": dc,
            "steady_state_error": 1.0 - dc, "num": num, "den": [1.0, a1, a0],
            "peak_time": t_peak}


def design_speed_loop(params: DcMotorParameters, omega_n: float, zeta: float) -> SpeedLoopGain:
    """Speed-loop gain placing the closed-loop poles at (omega_n, zeta), unit DC gain.

    From det(sI - A + B K) = s^2 + 2 zeta w_n s + w_n^2:
    K_1 = L (2 zeta w_n - b/J) - r, K_2 = (w_n^2 J L - (r + K_1) b)/k_t - k_e,
    and n_bar = w_n^2 J L / k_t gives T(0) = 1.

    Parameters
    ----------
    params : DcMotorParameters
    omega_n : float
        Closed-loop natural frequency [rad/s].
    zeta : float
        Closed-loop damping ratio [-].
    """
    p = params
    k1 = p.L * (2.0 * zeta * omega_n - p.b / p.J) - p.r
    k2 = (omega_n**2 * p.J * p.L - (p.r + k1) * p.b) / p.k_t - p.k_e
    n_bar = omega_n**2 * p.J * p.L / p.k_t
    return SpeedLoopGain(K=(k1, k2), n_bar=n_bar,
                         source=f"poles placed at omega_n {omega_n:.5g} rad/s, zeta "
                                f"{zeta:.4g}; n_bar for unit DC gain ({p.name} set)")


_THESIS_METRICS = speed_loop_metrics(THESIS_DC_MOTOR, THESIS_SPEED_LOOP.K)
# The datasheet motor with the thesis's closed loop: same T(s) (omega_n 2.817e4 rad/s,
# zeta 0.706), hence the same step response; the thesis's own K_dc would give it a DC
# gain of 1.19 (0.833 with the thesis's b = 2e-3, SPEC section 4). Its 1 rad/s step
# needs n_bar = 6.28 V at t = 0, inside the 12 V supply; larger reference jumps
# saturate at 12 V, which DcMotorServo integrates.
DATASHEET_SPEED_LOOP = design_speed_loop(DATASHEET_DC_MOTOR, _THESIS_METRICS["omega_n"],
                                         _THESIS_METRICS["zeta"])

SPEED_LOOPS = {"thesis": THESIS_SPEED_LOOP, "datasheet": DATASHEET_SPEED_LOOP}


def _discretise(a: np.ndarray, b: np.ndarray, h: float) -> tuple[list, list]:
    """:func:`savgs_rig.model.lti.zoh` as nested float lists (Phi rows, Gamma rows)."""
    phi, gam = zoh(a, b, h)
    return phi.tolist(), gam.tolist()


class DcMotorServo:
    """DC motor with a state-feedback speed loop driving the link, stepped per control step.

    Parameters
    ----------
    params : DcMotorParameters
        Motor parameter set (``THESIS_DC_MOTOR`` or ``DATASHEET_DC_MOTOR``).
    gear_ratio : float
        Motor turns per link turn N [-].
    gain : SpeedLoopGain or None
        Speed loop; default ``SPEED_LOOPS[params.name]`` (the thesis's K_dc for the
        thesis set, the pole-placed gain for the datasheet set).
    position_bandwidth : float
        Outer position loop omega_p [rad/s] (0: follow ``speed_cmd`` only).
    load_inertia : float
        Link-side inertia added to the rotor, reflected as J_load / N^2 [kg m^2].
    encoder_counts : int or None
        Counts per motor turn of the encoder the outer position loop reads the angle
        from (``DC_ENCODER_COUNTS`` for a scenario's ``dc_*``); None: the exact angle.
    angle_range : (float, float) or None
        Link end stops [rad]: the angle is held there and an outward speed zeroed.
    start : float
        Initial link rotation [rad].

    Notes
    -----
    The linear part is integrated exactly: each regime (speed loop active, or the
    supply saturated at +-v_max) is a linear system discretised with the matrix
    exponential, with the link angle as a third state. A whole control step is
    taken in one closed-loop jump when a bound on the voltage along the exact
    trajectory, |V_eq| + sum_k |beta_k| (the modal amplitudes of V, each decaying),
    stays within v_max; otherwise the step is split into sub-steps of at most
    0.2 / |lambda|_max, each in the regime its start is in.

    Feedback. The outer position loop reads the link angle from the encoder,
    quantised to the nearest count (2 pi / (encoder_counts N) at the link), once per
    control step. The inner speed loop's current and speed feedback stay continuous:
    the thesis's K_dc is a continuous-time law closing at 2.8e4 rad/s, which no
    encoder speed estimate at a control rate of 1 kHz could close (an analogue
    speed loop, or a tachometer, is what it stands for).
    """

    def __init__(self, params: DcMotorParameters, gear_ratio: float = 1.0,
                 gain: SpeedLoopGain | None = None, position_bandwidth: float = 100.0,
                 load_inertia: float = 0.0, encoder_counts: int | None = None,
                 angle_range: tuple[float, float] | None = None,
                 start: float = math.pi / 2):
        if not gear_ratio > 0.0:
            raise ValueError(f"gear_ratio must be > 0; found {gear_ratio}")
        if encoder_counts is not None and not (isinstance(encoder_counts, int)
                                               and not isinstance(encoder_counts, bool)
                                               and encoder_counts > 0):
            raise ValueError(f"encoder_counts must be a positive int or None; found "
                             f"{encoder_counts!r}")
        if not position_bandwidth >= 0.0:
            raise ValueError(f"position_bandwidth must be >= 0 [rad/s]; found "
                             f"{position_bandwidth}")
        self.params = params
        self.gain = SPEED_LOOPS[params.name] if gain is None else gain
        self.gear_ratio = float(gear_ratio)
        self.position_bandwidth = float(position_bandwidth)
        self.encoder_counts = encoder_counts
        # One encoder count at the link [rad] (0: the exact angle).
        self.angle_quantum = 0.0 if encoder_counts is None else \
            2.0 * math.pi / (encoder_counts * self.gear_ratio)
        self.angle_range = None if angle_range is None else tuple(float(v) for v in angle_range)
        self.name = f"dc-motor-{params.name}"
        self.start = float(start)
        n = self.gear_ratio
        j = params.J + load_inertia / n**2
        self._p = replace(params, J=j)
        self.limits = ActuatorLimits(
            name=self.name,
            max_speed=(params.no_load_speed() / n) if params.v_max is not None else math.inf,
            max_torque=(params.stall_torque() * n) if params.v_max is not None else math.inf)
        k1, k2 = self.gain.K
        A, B, E = dc_motor_matrices(self._p)
        a_cl = A - np.outer(B, [k1, k2])
        eig_cl = np.linalg.eigvals(a_cl)
        if np.any(eig_cl.real >= 0.0):
            raise ValueError(f"speed loop of {self.name} is not stable: poles {eig_cl}")
        # 3-state systems [i, w, link angle]; inputs [w_ref or V, motor load torque]
        self._a_cl3 = np.zeros((3, 3))
        self._a_cl3[:2, :2] = a_cl
        self._a_cl3[2, 1] = 1.0 / n
        self._b_cl3 = np.zeros((3, 2))
        self._b_cl3[:2, 0] = B * self.gain.n_bar
        self._b_cl3[:2, 1] = E
        self._a_ol3 = self._a_cl3.copy()
        self._a_ol3[:2, :2] = A
        self._b_ol3 = self._b_cl3.copy()
        self._b_ol3[:2, 0] = B
        self._a_cl, self._bw, self._bt = a_cl, B * self.gain.n_bar, E
        fast = max(np.max(np.abs(eig_cl)), np.max(np.abs(np.linalg.eigvals(A))))
        self._h_max = 0.2 / fast
        # Modal bound on V(t) - V_eq = -K exp(A_cl t) e0 = sum_k beta_k exp(lambda_k t)
        s = np.linalg.eig(a_cl)[1]
        self._modal = None
        if np.linalg.cond(s) < 1e8:
            w = (-np.array([k1, k2]) @ s)[:, None] * np.linalg.inv(s)   # beta = w @ e0
            self._modal = [complex(v) for v in w.ravel()]
        self._a_cl_inv = np.linalg.inv(a_cl).tolist()
        self._cache: dict[float, tuple] = {}
        self.reset()

    def reset(self, angle: float | None = None) -> None:
        """Motor at rest, no current, link at ``angle`` [rad] (default ``start``)."""
        self.angle = self.start if angle is None else float(angle)
        self.current = 0.0
        self.motor_speed = 0.0
        self.voltage = 0.0
        self.motor_torque = 0.0
        self.saturated = False
        self.at_stop = False

    @property
    def speed(self) -> float:
        """Link speed w / N [rad/s]."""
        return self.motor_speed / self.gear_ratio

    def measured_angle(self) -> float:
        """The link angle as the encoder reads it [rad]: the nearest count."""
        q = self.angle_quantum
        return self.angle if q == 0.0 else q * math.floor(self.angle / q + 0.5)

    def parameters(self) -> dict:
        """The parameters as run, SI units in the keys (for the summary's link block)."""
        p = self.params
        return {"model": f"dc_{p.name}", "source": p.source, "J_kg_m2": p.J,
                "b_N_m_s": p.b, "k_e_V_s_rad": p.k_e, "k_t_N_m_A": p.k_t, "r_ohm": p.r,
                "L_H": p.L, "supply_V": p.v_max, "gear_ratio": self.gear_ratio,
                "speed_loop_K": list(self.gain.K), "speed_loop_n_bar": self.gain.n_bar,
                "position_bandwidth_rad_s": self.position_bandwidth,
                "encoder_counts_per_rev": self.encoder_counts}

    def static_response(self) -> tuple[float, float]:
        """The speed loop's steady state at the link: v = g v_ref - d T_L.

        From A_cl x + B_cl w_ref + E T_m = 0 (eq. 3.59 with the load), w_ref = N v_ref,
        T_m = T_L / N, v = w / N. The loop's poles are microseconds (thesis set: w_n
        2.8e4 rad/s), so at a control step of milliseconds this is the link's speed
        (the voltage inside the supply).

        Returns
        -------
        g : float
            Speed gain T(0) [-] (thesis set 1 + 1.35e-6).
        d : float
            Load droop [rad/s per N m] at the link (thesis set 28.6).
        """
        n = self.gear_ratio
        inv = np.linalg.inv(self._a_cl)
        g = float(-(inv @ self._bw)[1])
        d = float((inv @ self._bt)[1]) / n**2
        return g, d

    def _matrices(self, dt: float):
        m = self._cache.get(dt)
        if m is None:
            n_sub = max(1, math.ceil(dt / self._h_max))
            h = dt / n_sub
            m = (_discretise(self._a_cl3, self._b_cl3, dt),
                 _discretise(self._a_cl3, self._b_cl3, h),
                 _discretise(self._a_ol3, self._b_ol3, h), n_sub,
                 math.exp(-self.position_bandwidth * dt))
            self._cache[dt] = m
        return m

    @staticmethod
    def _affine(phi, gam, u0, u1):
        """Flattened x' = Phi x + c for held inputs (the angle column of Phi is [0,0,1])."""
        c = [gam[k][0] * u0 + gam[k][1] * u1 for k in range(3)]
        return (phi[0][0], phi[0][1], phi[1][0], phi[1][1], phi[2][0], phi[2][1],
                c[0], c[1], c[2])

    def _within_supply(self, i: float, w: float, w_ref: float, t_m: float) -> bool:
        """True when the voltage stays within v_max along the whole closed-loop step.

        The bound |V_eq| + sum_k |beta_k| on V(t) (modal amplitudes about the
        closed-loop equilibrium for these inputs, each decaying); False without a
        modal decomposition (then the step is always sub-stepped).
        """
        if self._modal is None:
            return False
        k1, k2 = self.gain.K
        f0 = self._bw[0] * w_ref
        f1 = self._bt[1] * t_m
        ai = self._a_cl_inv
        xe0 = -(ai[0][0] * f0 + ai[0][1] * f1)
        xe1 = -(ai[1][0] * f0 + ai[1][1] * f1)
        v_eq = self.gain.n_bar * w_ref - k1 * xe0 - k2 * xe1
        d0, d1 = i - xe0, w - xe1
        m = self._modal
        bound = abs(m[0] * d0 + m[1] * d1) + abs(m[2] * d0 + m[3] * d1)
        return abs(v_eq) + bound <= self.params.v_max

    def _substeps(self, i, w, th, w_ref, t_m, sub_cl, sub_ol, n_sub):
        """``n_sub`` sub-steps, each in the regime (loop or +-v_max) its start is in.

        Returns (i, w, th, saturated).
        """
        k1, k2 = self.gain.K
        nb = self.gain.n_bar
        v_max = self.params.v_max
        saturated = False
        cl = self._affine(sub_cl[0], sub_cl[1], w_ref, t_m)
        op = self._affine(sub_ol[0], sub_ol[1], v_max, t_m)
        on = self._affine(sub_ol[0], sub_ol[1], -v_max, t_m)
        for _ in range(n_sub):
            v = nb * w_ref - k1 * i - k2 * w
            if v > v_max:
                a00, a01, a10, a11, a20, a21, c0, c1, c2 = op
                saturated = True
            elif v < -v_max:
                a00, a01, a10, a11, a20, a21, c0, c1, c2 = on
                saturated = True
            else:
                a00, a01, a10, a11, a20, a21, c0, c1, c2 = cl
            i, w, th = (a00 * i + a01 * w + c0, a10 * i + a11 * w + c1,
                        th + a20 * i + a21 * w + c2)
        return i, w, th, saturated

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float,
             dt: float) -> tuple[float, float]:
        """Advance one control step.

        Parameters
        ----------
        angle_cmd : float
            Link rotation wanted at the end of the step [rad].
        speed_cmd : float
            Link speed wanted at the end of the step [rad/s].
        load_torque : float
            Link torque the actuator must supply, along +link rotation [N m].
        dt : float
            Step [s].

        Returns
        -------
        angle, speed : float
            Link rotation [rad] and speed [rad/s] at the end of the step. The
            current [A], voltage [V], motor torque k_t i [N m], ``saturated`` and
            ``at_stop`` of the step are left as attributes.
        """
        if not (math.isfinite(angle_cmd) and math.isfinite(speed_cmd)
                and math.isfinite(load_torque)):
            raise ValueError(f"{self.name}: commands must be finite; found angle "
                             f"{angle_cmd}, speed {speed_cmd}, load torque {load_torque}")
        full, sub_cl, sub_ol, n_sub, e = self._matrices(dt)
        n = self.gear_ratio
        w_ref = n * ((1.0 - e) * (angle_cmd - self.measured_angle()) / dt + e * speed_cmd)
        t_m = load_torque / n
        i, w, th = self.current, self.motor_speed, self.angle
        k1, k2 = self.gain.K
        nb = self.gain.n_bar
        v_max = self.params.v_max
        saturated = False
        if v_max is None or self._within_supply(i, w, w_ref, t_m):
            a00, a01, a10, a11, a20, a21, c0, c1, c2 = self._affine(
                full[0], full[1], w_ref, t_m)
            i, w, th = (a00 * i + a01 * w + c0, a10 * i + a11 * w + c1,
                        th + a20 * i + a21 * w + c2)
        else:
            i, w, th, saturated = self._substeps(i, w, th, w_ref, t_m, sub_cl, sub_ol, n_sub)
        th, w, at_stop = end_stop(th, w, self.angle_range)
        v = nb * w_ref - k1 * i - k2 * w
        if v_max is not None:
            v = min(max(v, -v_max), v_max)
        self.current, self.motor_speed, self.angle = i, w, th
        self.voltage, self.motor_torque = v, self.params.k_t * i
        self.saturated, self.at_stop = saturated, at_stop
        return th, w / n
