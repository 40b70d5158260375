"""Link actuators: the thesis's DC motor with its speed LQR, and a reduced MG996R servo.

Both step with the same call, once per control step::

    angle, speed = actuator.step(angle_cmd, speed_cmd, load_torque, dt)

``angle_cmd`` [rad] and ``speed_cmd`` [rad/s] are the link rotation and speed the
SAVGS block wants at the end of the step; ``load_torque`` [N m] is the link torque
T_SL the actuator must supply to hold the link against the strut, positive along
increasing link rotation (``link_load.link_torque``; at nominal static
equilibrium it is +m_s g Gamma = +0.031 N m). Each actuator has a ``name`` saying
which model and parameter set a run used, and ``limits`` (``ActuatorLimits``) for
the metrics' ``within_limits``.

Reference tracking (both actuators). Over a step the reference is taken as the
ramp that ends at ``angle_cmd`` with slope ``speed_cmd``; a first-order position
loop of bandwidth ``position_bandwidth`` (omega_p) with speed feedforward then
asks for the mean link speed::

    w_ref = (1 - e) (angle_cmd - angle) / dt + e speed_cmd,   e = exp(-omega_p dt)

which is exact for the unconstrained loop at any dt (omega_p -> inf: reach
angle_cmd at the end of the step; omega_p = 0: pure speed following, as the
thesis's speed loop).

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

The reduced servo (MG996R, the default): rate- and torque-limited first-order
position servo on a DC-motor torque-speed line, no electrical or inertial state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

KGF_CM = 9.80665e-2   # 1 kgf cm in N m (standard gravity: a unit definition)


@dataclass(frozen=True)
class ActuatorLimits:
    """What an actuator can deliver at the link, for ``within_limits``.

    Attributes
    ----------
    name : str
        Actuator model and parameter set.
    max_speed : float
        No-load link speed [rad/s].
    max_torque : float
        Stall link torque [N m].
    """

    name: str
    max_speed: float
    max_torque: float


# --------------------------------------------------------------------------- DC motor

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
    over = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2)) if zeta < 1 else 0.0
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
    """ZOH discretisation as nested float lists (Phi rows, Gamma rows)."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = expm(big * h)
    return e[:n, :n].tolist(), e[:n, n:].tolist()


def _end_stop(angle: float, speed: float, angle_range) -> tuple[float, float, bool]:
    """Inelastic link end stops: hold the angle at a stop and zero an outward speed.

    ``speed`` may be the motor's (a positive factor of the link's): only its sign
    matters here. Returns (angle, speed, at_stop).
    """
    if angle_range is not None:
        lo, hi = angle_range
        if angle >= hi:
            return hi, min(speed, 0.0), True
        if angle <= lo:
            return lo, max(speed, 0.0), True
    return angle, speed, False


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
    """

    def __init__(self, params: DcMotorParameters, gear_ratio: float = 1.0,
                 gain: SpeedLoopGain | None = None, position_bandwidth: float = 100.0,
                 load_inertia: float = 0.0, angle_range: tuple[float, float] | None = None,
                 start: float = math.pi / 2):
        if not gear_ratio > 0.0:
            raise ValueError(f"gear_ratio must be > 0; found {gear_ratio}")
        if not position_bandwidth >= 0.0:
            raise ValueError(f"position_bandwidth must be >= 0 [rad/s]; found "
                             f"{position_bandwidth}")
        self.params = params
        self.gain = SPEED_LOOPS[params.name] if gain is None else gain
        self.gear_ratio = float(gear_ratio)
        self.position_bandwidth = float(position_bandwidth)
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
        w_ref = n * ((1.0 - e) * (angle_cmd - self.angle) / dt + e * speed_cmd)
        t_m = load_torque / n
        i, w, th = self.current, self.motor_speed, self.angle
        k1, k2 = self.gain.K
        nb = self.gain.n_bar
        v_max = self.params.v_max
        saturated = False
        fast = v_max is None
        if not fast and self._modal is not None:
            # closed-loop equilibrium for these inputs, and the bound on V(t)
            f0 = self._bw[0] * w_ref
            f1 = self._bt[1] * t_m
            ai = self._a_cl_inv
            xe0 = -(ai[0][0] * f0 + ai[0][1] * f1)
            xe1 = -(ai[1][0] * f0 + ai[1][1] * f1)
            v_eq = nb * w_ref - k1 * xe0 - k2 * xe1
            d0, d1 = i - xe0, w - xe1
            m = self._modal
            bound = abs(m[0] * d0 + m[1] * d1) + abs(m[2] * d0 + m[3] * d1)
            fast = abs(v_eq) + bound <= v_max
        if fast:
            a00, a01, a10, a11, a20, a21, c0, c1, c2 = self._affine(
                full[0], full[1], w_ref, t_m)
            i, w, th = (a00 * i + a01 * w + c0, a10 * i + a11 * w + c1,
                        th + a20 * i + a21 * w + c2)
        else:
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
        th, w, at_stop = _end_stop(th, w, self.angle_range)
        v = nb * w_ref - k1 * i - k2 * w
        if v_max is not None:
            v = min(max(v, -v_max), v_max)
        self.current, self.motor_speed, self.angle = i, w, th
        self.voltage, self.motor_torque = v, self.params.k_t * i
        self.saturated, self.at_stop = saturated, at_stop
        return th, w / n


# --------------------------------------------------------------------------- servo

# TowerPro MG996R at 4.8 V (maker's table): operating speed 0.17 s/60 deg, stall
# torque 9.4 kgf cm (at 6 V: 0.14 s/60 deg and 11 kgf cm). The 4.8 V figures are the
# conservative pair, taken as the no-load speed and the stall torque of the line.
MG996R_4V8 = {"no_load_speed": (math.pi / 3.0) / 0.17,   # 6.16 rad/s
              "stall_torque": 9.4 * KGF_CM,               # 0.922 N m
              "voltage": 4.8}
MG996R_6V = {"no_load_speed": (math.pi / 3.0) / 0.14,    # 7.48 rad/s
             "stall_torque": 11.0 * KGF_CM,               # 1.079 N m
             "voltage": 6.0}

# Position-loop bandwidth of the reduced servo [rad/s] (6.4 Hz): a hobby servo's
# small-signal position bandwidth is a few hertz; with speed feedforward it only
# sets how fast tracking errors (after saturation) decay.
MG996R_POSITION_BANDWIDTH = 40.0


class ServoMG996R:
    """Reduced hobby-servo model: position loop, speed limit on a torque-speed line.

    Parameters
    ----------
    no_load_speed : float
        Speed with no load w0 [rad/s] (default 6.16, MG996R at 4.8 V).
    stall_torque : float
        Torque at zero speed tau_s [N m] (default 0.922, MG996R at 4.8 V).
    position_bandwidth : float
        First-order position loop omega_p [rad/s].
    angle_range : (float, float) or None
        Link end stops [rad].
    start : float
        Initial link rotation [rad].
    name : str
        Reported model name.

    Notes
    -----
    The speed available in a direction falls linearly with the torque the servo
    must deliver in that direction, as on a DC motor's torque-speed line, and is
    capped at w0 when the load helps (the gear train and the servo's own loop do
    not let it run away)::

        w_max+ = w0 min(1, 1 - T/tau_s),   w_max- = -w0 min(1, 1 + T/tau_s)

    with T the load torque along +rotation. A load beyond stall back-drives the
    link along the line. Inertia and the electrical state are neglected (the
    MG996R's motor time constants are milliseconds, the SAVGS block's are above
    50 ms). The mean speed over the step is clipped to the line and the angle
    integrated with it.
    """

    def __init__(self, no_load_speed: float = MG996R_4V8["no_load_speed"],
                 stall_torque: float = MG996R_4V8["stall_torque"],
                 position_bandwidth: float = MG996R_POSITION_BANDWIDTH,
                 angle_range: tuple[float, float] | None = None,
                 start: float = math.pi / 2, name: str = "mg996r-4.8V"):
        if not (no_load_speed > 0.0 and stall_torque > 0.0 and position_bandwidth >= 0.0):
            raise ValueError(f"servo needs no_load_speed > 0 [rad/s], stall_torque > 0 "
                             f"[N m], position_bandwidth >= 0 [rad/s]; found "
                             f"{no_load_speed}, {stall_torque}, {position_bandwidth}")
        self.no_load_speed = float(no_load_speed)
        self.stall_torque = float(stall_torque)
        self.position_bandwidth = float(position_bandwidth)
        self.angle_range = None if angle_range is None else tuple(float(v) for v in angle_range)
        self.start = float(start)
        self.name = name
        self.limits = ActuatorLimits(name=name, max_speed=self.no_load_speed,
                                     max_torque=self.stall_torque)
        self._dt = None
        self._e = 1.0
        self.reset()

    def reset(self, angle: float | None = None) -> None:
        """Link at rest at ``angle`` [rad] (default ``start``)."""
        self.angle = self.start if angle is None else float(angle)
        self.speed = 0.0
        self.speed_limited = False
        self.at_stop = False

    def speed_bounds(self, load_torque: float) -> tuple[float, float]:
        """Slowest and fastest link speed available under ``load_torque`` [rad/s]."""
        w0 = self.no_load_speed
        tau = load_torque / self.stall_torque
        hi = w0 * min(1.0, 1.0 - tau)
        lo = -w0 * min(1.0, 1.0 + tau)
        if lo > hi:                     # beyond twice stall: back-driven along the line
            lo = hi = hi if tau > 0.0 else lo
        return lo, hi

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float,
             dt: float) -> tuple[float, float]:
        """Advance one control step; see the module notes for the arguments.

        Returns
        -------
        angle, speed : float
            Link rotation [rad] and speed [rad/s] at the end of the step;
            ``speed_limited`` and ``at_stop`` are left as attributes.
        """
        if not (math.isfinite(angle_cmd) and math.isfinite(speed_cmd)
                and math.isfinite(load_torque)):
            raise ValueError(f"{self.name}: commands must be finite; found angle "
                             f"{angle_cmd}, speed {speed_cmd}, load torque {load_torque}")
        if dt != self._dt:
            self._dt, self._e = dt, math.exp(-self.position_bandwidth * dt)
        e = self._e
        err = angle_cmd - speed_cmd * dt - self.angle      # error at the ramp's start
        mean = (angle_cmd - e * err - self.angle) / dt
        end = speed_cmd + self.position_bandwidth * e * err  # speed at the step's end
        lo, hi = self.speed_bounds(load_torque)
        limited = False
        if mean > hi:
            mean = end = hi
            limited = True
        elif mean < lo:
            mean = end = lo
            limited = True
        elif end > hi:
            end = hi
        elif end < lo:
            end = lo
        th = self.angle + mean * dt
        th, end, at_stop = _end_stop(th, end, self.angle_range)
        self.angle, self.speed = th, end
        self.speed_limited, self.at_stop = limited, at_stop
        return th, end


def benchmark_steps(n: int = 10_000, repeat: int = 5, seed: int = 0) -> dict:
    """Wall time of one actuator step [us], 1 kHz, smooth random commands.

    The best of ``repeat`` runs of ``n`` steps each. Returns ``{"servo": ...,
    "dc_thesis": ..., "dc_datasheet": ..., "dc_datasheet_saturating": ...}``; the
    last drives the datasheet motor with reference jumps that saturate its 12 V
    supply every step (the sub-step path).
    """
    import time

    rng = np.random.default_rng(seed)
    dt = 1e-3
    t = np.arange(n) * dt
    ang = (math.pi / 2 + 0.3 * np.sin(2 * math.pi * 1.3 * t)).tolist()
    spd = (0.3 * 2 * math.pi * 1.3 * np.cos(2 * math.pi * 1.3 * t)).tolist()
    torque = (0.031 + 0.01 * rng.standard_normal(n)).tolist()
    square = (math.pi / 2 + 0.5 * np.sign(np.sin(2 * math.pi * 250 * t))).tolist()
    cases = {"servo": (ServoMG996R(), ang, spd),
             "dc_thesis": (DcMotorServo(THESIS_DC_MOTOR), ang, spd),
             "dc_datasheet": (DcMotorServo(DATASHEET_DC_MOTOR), ang, spd),
             "dc_datasheet_saturating": (DcMotorServo(DATASHEET_DC_MOTOR), square,
                                         [0.0] * n)}
    out = {}
    for key, (act, a, s) in cases.items():
        step = act.step
        best = math.inf
        for _ in range(repeat):
            act.reset()
            t0 = time.perf_counter()
            for k in range(n):
                step(a[k], s[k], torque[k], dt)
            best = min(best, (time.perf_counter() - t0) / n * 1e6)
        out[key] = best
    return out
