"""Steady-state Kalman filter of the quarter car's state from the rig's sensors.

Model (the energy-equivalent linear plant, ``model.plant``, discretised exactly at
the control period dt with u held over it, ``model.lti.zoh``)::

    x_k+1 = Ad x_k + Bu u_k + e_k,          e_k ~ N(0, Qd)   (road velocity w)
    y_k   = C x_k + D u_k-1 + v_k,          v_k ~ N(0, R)

with x = [x1, x2, dz_s, dz_u] (and, optionally, each accelerometer's bias as a
random walk, x5 = b, x6 = b_wheel). Measurements: y1 = x1 = travel - stroke(alpha)
(the travel sensor minus the link's stroke at the measured link angle), y2 = the
body acceleration A[2] x + B_u[2] u (+ b) and, optionally, y3 = the wheel
acceleration A[3] x + B_u[3] u + B_w[3] w (+ b_wheel); an acceleration sampled at
t_k sees the input applied before the control call, u_k-1. The wheel's sees the
road velocity w through the tyre damping (B_w[3] = c_t/m_u): its road part is
measurement noise correlated with the process noise (cross-covariance S,
:func:`measurement_road_noise`), which the DARE and the prediction carry.

The road velocity is white noise of intensity V [m^2/s] (an assumption on any road
but the white-noise highway): held over ``road_hold_dt`` (the highway's samples;
then Qd is exact: the sum over the sub-steps of Ah^j Bwh Bwh^T Ah^jT V / h), or
continuous white noise (Van Loan 1978: Qd = int_0^dt e^(As) Bw V Bw^T e^(A^T s) ds).

Gain: the prior covariance P solves the DARE (``scipy.linalg.solve_discrete_are``
with the cross term S), L = P C^T (C P C^T + R)^-1; the prediction adds
G = S (C P C^T + R)^-1 times the innovation (0 without S). With ``delay`` d, the
measurement used at step k was taken at k - d: the filter updates its estimate
of x_k-d, then predicts d steps with the inputs it applied since (stored). Both
are one linear map of [z, y, u_k-d-1 .. u_k-1] (z the prior of x_k-d before its
input), precomputed (:attr:`SteadyStateKalman.M`), so
a step is one small matrix-vector product.

Predicted error covariance of the estimate the controller gets: P_f = (I - L C) P
for d = 0, else P_out = Ad^(d-1) P Ad^(d-1)T + sum_j<d-1 Ad^j Qd Ad^jT (the prior one
step on is the DARE's P).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import RunError
from savgs_rig.model.lti import gram, zoh

#: Smallest measurement std the filter assumes [m, m/s^2, m/s^2]: ideal sensors have no
#: noise, which leaves the Riccati equation singular; a numerical floor, not a sensor.
R_FLOOR_STD = (1e-9, 1e-6, 1e-6)
#: The same with the wheel accelerometer: it tells the road velocity from the
#: wheel's, so with ideal sensors nothing disturbs the body and the wheel moving up
#: together (the filter's slow mode) and at 1e-9 m the DARE's pencil has eigenvalues
#: on the unit circle to rounding; 1e-8 m leaves that mode at |lambda| = 1 - 8e-8.
R_FLOOR_STD_WHEEL = (1e-8, 1e-6, 1e-6)


#: The estimator's tuning on a road other than the white-noise highway (the bump), an
#: assumption picked by a search on the linear model (scenarios/bump-c1.yaml, shipped
#: design, realistic sensors, seeds 0-2, mean body-acceleration rms; grid V 1e-7..7.7e-4
#: m^2/s, tau none/0.1/0.3/1 s, bias walk 1e-3..1e-1 m/s^2/sqrt(s);
#: notes/hardware-sensors.md): road intensity V [m^2/s], road leak time tau [s], bias
#: random walk [m/s^2/sqrt(s)].
#: The share of the encoder's stroke in the filter's input (``EstimatorSpec.stroke_gain``;
#: assumption, scanned on the rig's four MG996R MPC files, notes/hardware-sensors.md:
#: the commanded u alone is 37 % off the link's motion in rms on the C1 preview, the
#: 12-bit encoder's differences alone put its 0.088 deg steps into the damper's force).
#: The steady-state Kalman gain of the stroke as a random walk driven by that error
#: (0.42 mm/s rms per 4 ms step) and read through the encoder (Gamma^2 q^2 / 12) is 0.42
#: (C1) / 0.39 (C2), inside the scan's plateau.
STROKE_GAIN = 0.3
BUMP_TUNING = {"road_intensity": 1e-6, "road_leak_time": 0.3, "bias_walk": 1e-2}
#: The bias walk on the highway (assumption; the road's own V and no leak there, so
#: that the process model is the road's).
HIGHWAY_BIAS_WALK = 1e-3


class EstimatorError(RunError):
    """The filter cannot be designed for the tuning asked (a RunError: exit 1, one line)."""


@dataclass(frozen=True)
class EstimatorSpec:
    """The estimator's tuning.

    Attributes
    ----------
    road_intensity : float
        Assumed intensity V of the road velocity as white noise [m^2/s].
    road_hold_dt : float or None
        Hold time of the road velocity [s] (a divisor of the control period);
        None: continuous white noise.
    bias_walk : float
        Random-walk intensity of the accelerometer's bias [m/s^2/sqrt(s)];
        0: no bias state.
    road_leak_time : float or None
        Time constant tau [s] of a mean-reverting road height (:func:`road_model`);
        None: the road height is the white road velocity's integral (a random walk).
    force_walk : float
        Random-walk intensity of an unknown force in the suspension (in the
        equivalent model's coordinate: it adds to k_eq x1 + c_eq dx1/dt, pushing the
        body and the wheel apart) [N/sqrt(s)]; 0: no force state. The strut's dry
        friction is such a force: with the strut stuck the filter's spring and damper
        alone cannot explain the accelerations (notes/bound-mpc.md).
    road_input : bool
        The road velocity is known (a look-ahead sensor's reading of the road now under
        the wheel: the preview's): it enters the model as an input, w_k over each step
        (Ed w in the prediction, B_w[3] w in the wheel acceleration), and the intensity
        V is then that of the known road's error. Not with a leaky road.
    stroke_gain : float
        The filter's input u = Gamma dalpha/dt over each measured step
        (``control.state_feed.EstimatedState``): the stroke it takes as the link's moves
        by the commanded u and this share of the difference to the encoder's reading
        of the stroke (a complementary filter); 1: the encoder's stroke differences,
        0: the commanded u. Default :data:`STROKE_GAIN`.
    """

    road_intensity: float
    road_hold_dt: float | None = None
    bias_walk: float = 0.0
    road_leak_time: float | None = None
    force_walk: float = 0.0
    road_input: bool = False
    stroke_gain: float = STROKE_GAIN


def process_noise(lm, dt: float, intensity: float, hold_dt: float | None) -> np.ndarray:
    """Qd [n x n] of the road velocity over one period ``dt`` [s] (see module
    docstring); ``lm`` gives A and B_w (a LinearModel or a :class:`RoadModel`)."""
    A, Bw = np.asarray(lm.A, float), np.asarray(lm.B_w, float)
    n = A.shape[0]
    if hold_dt is not None:
        m = int(round(dt / hold_dt))
        if m < 1 or abs(m * hold_dt - dt) > 1e-9 * dt:
            raise ValueError(f"road_hold_dt {hold_dt} must divide the period {dt}")
        Ah, Bh = zoh(A, Bw, dt / m)
        Q = np.zeros((n, n))
        G = np.outer(Bh, Bh) * intensity / (dt / m)
        Aj = np.eye(n)
        for _ in range(m):
            Q += Aj @ G @ Aj.T
            Aj = Ah @ Aj
        return Q
    return gram(A.T, np.outer(Bw, Bw) * intensity, dt)


@dataclass(frozen=True)
class RoadModel:
    """The estimator's plant: A, B_u, B_w over its state (4 or 5 entries)."""

    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray


def road_model(lm, leak_time: float | None) -> RoadModel:
    """The plant the estimator predicts with, with or without a leaky road.

    None: the design model's A, B_u, B_w (the road velocity w white). A time
    constant tau [s]: the road height z_r is a first-order Gauss-Markov process,
    dz_r/dt = -z_r/tau + w, so that body, wheel and road cannot drift up together at
    a constant speed. z_r = z_u - x2 needs the wheel's height, the fifth state
    (dz_u/dt = x4); the road velocity w + (x2 - z_u)/tau then enters wherever B_w
    does: A5[:4, :4] = A + B_w [0, 1/tau, 0, 0], A5[:4, 4] = -B_w/tau, A5[4, 3] = 1.
    """
    A, Bu, Bw = (np.asarray(v, float) for v in (lm.A, lm.B_u, lm.B_w))
    if leak_time is None:
        return RoadModel(A, Bu, Bw)
    if not leak_time > 0:
        raise ValueError(f"road_leak_time must be > 0 s, got {leak_time}")
    A5 = np.zeros((5, 5))
    A5[:4, :4] = A
    A5[:4, 1] += Bw / leak_time
    A5[:4, 4] = -Bw / leak_time
    A5[4, 3] = 1.0
    return RoadModel(A5, np.append(Bu, 0.0), np.append(Bw, 0.0))


def measurement_road_noise(lm, dt: float, intensity: float, hold_dt: float | None
                           ) -> tuple[np.ndarray, float]:
    """The road velocity's part in a wheel-acceleration sample: (S, r).

    The wheel acceleration A[3] x + B_u[3] u + B_w[3] w sees the road velocity w of
    the hold interval starting at the sample (the rig's exciter convention: its
    velocity is set at each instant to the mean to the next), the same w that drives
    the first sub-step of the period's process noise e. With w held over h (``hold_dt``;
    None: h = dt) of variance V / h: S = E[e v] = Ah^(m-1) Bwh B_w[3] V / h [n], and
    r = B_w[3]^2 V / h, its variance in the reading [(m/s^2)^2].
    """
    A, Bw = np.asarray(lm.A, float), np.asarray(lm.B_w, float)
    h = dt if hold_dt is None else hold_dt
    m = int(round(dt / h))
    Ah, Bh = zoh(A, Bw, h)
    var_w = intensity / h
    S = np.linalg.matrix_power(Ah, m - 1) @ Bh * Bw[3] * var_w
    return S, float(Bw[3] ** 2 * var_w)


class SteadyStateKalman:
    """The steady-state Kalman filter of the module docstring, one call per control step.

    Parameters
    ----------
    lm : plant.LinearModel
        A, B_u, B_w of the design model.
    dt : float
        Control period [s].
    spec : EstimatorSpec
    noise_std : (float, float) or (float, float, float)
        Std of the x1 measurement [m], of the body acceleration [m/s^2] and, when
        given, of the wheel acceleration [m/s^2] (each floored at
        :data:`R_FLOOR_STD`). Three: the wheel accelerometer is a measurement
        (y3 = A[3] x + B_u[3] u_k-1 + B_w[3] w, its road part correlated with the
        process noise: :func:`measurement_road_noise`; with a continuous road the
        road is then taken as held over the period, so that both are defined).
    delay : int
        Control periods between a measurement and its use.
    bias0 : float or sequence of float
        Start value of the bias state(s) [m/s^2] (body, then wheel accelerometer).

    Attributes
    ----------
    P, L : ndarray
        DARE prior covariance and the Kalman gain.
    S : ndarray
        Cross-covariance of the process and the measurement noise (0 without the
        wheel accelerometer).
    P_out : ndarray
        Predicted error covariance of the estimate returned (the delay's prediction
        included).
    M : ndarray, shape (2n, n + m + d + 1 + nw)
        The step's linear map of [z, y, u_k-d-1 .. u_k-1 (, w_k-d-1 .. w_k)] to
        [z_next, x_out], z the prior before the input (Ad x_f + S Re^-1 innovation);
        nw = d + 2 road columns with ``road_input``, else 0.
    """

    def __init__(self, lm, dt: float, spec: EstimatorSpec, noise_std,
                 delay: int = 0, bias0=0.0):
        if spec.road_input and spec.road_leak_time is not None:
            raise ValueError("a known road input does not go with a leaky road model")
        plant = road_model(lm, spec.road_leak_time)
        A, Bu = plant.A, plant.B_u
        nx = len(Bu)  # 4, or 5 with the leaky road's z_u
        wheel = len(noise_std) == 3
        hold = spec.road_hold_dt if (spec.road_hold_dt is not None or not wheel) else dt
        Adx, Bdx = zoh(A, Bu, dt)
        Qx = process_noise(plant, dt, spec.road_intensity, hold)
        nm = 3 if wheel else 2
        nb = (nm - 1) if spec.bias_walk > 0 else 0
        nf = 1 if spec.force_walk > 0 else 0
        n = nx + nb + nf
        Ad, Bd, Qd = np.eye(n), np.zeros(n), np.zeros((n, n))
        Ad[:nx, :nx], Bd[:nx], Qd[:nx, :nx] = Adx, Bdx, Qx
        C, D = np.zeros((nm, n)), np.zeros(nm)
        C[0, 0] = 1.0
        C[1, :nx], D[1] = A[2], Bu[2]
        if wheel:
            C[2, :nx], D[2] = A[3], Bu[3]
        for j in range(nb):
            C[1 + j, nx + j] = 1.0
            Qd[nx + j, nx + j] = spec.bias_walk ** 2 * dt
        if nf:
            # the force f, held over the step: -f/m_s on the body, +f/m_u on the wheel
            bf = np.zeros(nx)
            bf[2], bf[3] = -1.0 / lm.m_s, 1.0 / lm.m_u
            k = nx + nb
            Ad[:nx, k] = zoh(A, bf, dt)[1]
            C[1, k] = bf[2]
            if wheel:
                C[2, k] = bf[3]
            Qd[k, k] = spec.force_walk ** 2 * dt
        floor = R_FLOOR_STD_WHEEL if wheel else R_FLOOR_STD[:2]
        std = [max(v, f) for v, f in zip(noise_std, floor, strict=True)]
        R = np.diag(np.square(std))
        S = np.zeros((n, nm))
        if wheel:
            S[:nx, 2], r_road = measurement_road_noise(plant, dt, spec.road_intensity, hold)
            R[2, 2] += r_road
        try:
            P = sla.solve_discrete_are(Ad.T, C.T, Qd, R, s=S)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise EstimatorError(f"the estimator's Riccati equation has no stabilising "
                                 f"solution at measurement std {std} and road intensity "
                                 f"{spec.road_intensity} m^2/s ({exc})") from None
        P = (P + P.T) / 2
        Re_inv = np.linalg.inv(C @ P @ C.T + R)
        L = P @ C.T @ Re_inv
        G = S @ Re_inv
        ImLC = np.eye(n) - L @ C
        Pf = ImLC @ P @ ImLC.T + L @ R @ L.T  # Joseph form (= (I - L C) P at the optimum)
        # The estimate d steps on: the prior one step on (the DARE's P), then d - 1
        # plain predictions.
        P_out = Pf
        if delay >= 1:
            P_out = P
            for _ in range(delay - 1):
                P_out = Ad @ P_out @ Ad.T + Qd
        # The step on v = [z, y, u0 .. ud (, w0 .. wd+1)]: prior = z + Bd u0 (+ Ed w0),
        # innovation y - C prior - D u0 (- Dw w1, the road under the wheel from the
        # sample on), x_f = prior + L innov, z_next = Ad x_f + G innov; the delay's
        # predictions add Bd u_j (+ Ed w_j).
        nw = delay + 2 if spec.road_input else 0
        N = n + nm + delay + 1 + nw
        iw = n + nm + delay + 1                     # column of w0
        Ed, Dw = np.zeros(n), np.zeros(nm)
        prior = np.zeros((n, N))
        prior[:, :n], prior[:, n + nm] = np.eye(n), Bd
        if nw:
            Ed[:nx] = zoh(A, plant.B_w, dt)[1]
            if wheel:
                Dw[2] = plant.B_w[3]
            prior[:, iw] = Ed
        innov = -C @ prior
        innov[:, n:n + nm] += np.eye(nm)
        innov[:, n + nm] -= D
        if nw:
            innov[:, iw + 1] -= Dw
        XF = prior + L @ innov
        Z = Ad @ XF + G @ innov
        if delay == 0:
            OUT = XF
        else:
            OUT = Z.copy()
            OUT[:, n + nm + 1] += Bd
            if nw:
                OUT[:, iw + 1] += Ed
            for j in range(2, delay + 1):
                OUT = Ad @ OUT
                OUT[:, n + nm + j] += Bd
                if nw:
                    OUT[:, iw + j] += Ed
        M = np.vstack([Z, OUT])
        self.n, self.nx, self.nm, self.delay, self.dt = n, nx, nm, delay, dt
        self.Ad, self.Bd, self.C, self.D, self.Qd, self.R, self.S = Ad, Bd, C, D, Qd, R, S
        self.P, self.L, self.G, self.P_f, self.P_out, self.M = P, L, G, Pf, P_out, M
        self.spec = spec
        b0 = [float(bias0)] * nb if np.ndim(bias0) == 0 else [float(v) for v in bias0][:nb]
        self._z = [0.0] * nx + b0 + [0.0] * nf
        self.nb, self.nf = nb, nf
        self._u: deque[float] = deque([0.0] * (delay + 1), maxlen=delay + 1)
        self._w: deque[float] = deque([0.0] * nw, maxlen=nw)
        self.nw, self.Ed, self.Dw = nw, Ed, Dw
        self._n = n

    @property
    def predicted_std(self) -> np.ndarray:
        """Predicted error std of x1, x2, dz_s, dz_u [m, m, m/s, m/s], then of the
        model's further states (the leaky road's z_u [m], the biases [m/s^2], the
        suspension force [N])."""
        return np.sqrt(np.diag(self.P_out))

    @property
    def bias_estimate(self) -> float | None:
        """The filter's current estimate of the body accelerometer's bias [m/s^2]
        (None without a bias state)."""
        return self._z[self.nx] if self.nb >= 1 else None

    @property
    def force_estimate(self) -> float | None:
        """The filter's current estimate of the suspension's unknown force [N, the
        equivalent coordinate] (None without the force state)."""
        return self._z[self.nx + self.nb] if self.nf else None

    @property
    def wheel_bias_estimate(self) -> float | None:
        """The same for the wheel accelerometer [m/s^2] (None without its state)."""
        return self._z[self.nx + 1] if self.nb >= 2 else None

    def estimate(self, y_x1: float, y_acc: float, y_wheel_acc: float | None = None
                 ) -> tuple[float, float, float, float]:
        """The state estimate for now from the measurements of ``delay`` steps ago
        (x1 [m], body acceleration [m/s^2], wheel acceleration [m/s^2] when the filter
        has it); call :meth:`applied` with the input next."""
        y = (y_x1, y_acc) if self.nm == 2 else (y_x1, y_acc, y_wheel_acc)
        out = (self.M @ np.array([*self._z, *y, *self._u, *self._w])).tolist()
        n = self._n
        self._z = out[:n]
        return out[n], out[n + 1], out[n + 2], out[n + 3]

    def applied(self, u: float) -> None:
        """The input u [m/s] applied from this step on."""
        self._u.append(u)

    @property
    def input_before(self) -> float:
        """The input [m/s] the filter has for the step that ends at the sample of the
        measurement :meth:`estimate` is given next (u_k-d-1)."""
        return self._u[0]

    def measured_input(self, u: float) -> None:
        """The input u [m/s] over the step that ends at the sample of the measurement
        :meth:`estimate` is given next (u_k-d-1), as measured: it replaces the one
        :meth:`applied` gave for that step (call before :meth:`estimate`)."""
        self._u[0] = float(u)

    def road(self, w: float) -> None:
        """With ``road_input``: the known road velocity [m/s] over the control step
        starting at this call's time t_k (``delay`` steps after the sample of the
        measurement :meth:`estimate` is given next; call once per step, before it; the
        filter keeps the last ``delay + 2``, w_k-d-1 .. w_k)."""
        if not self.nw:
            raise ValueError("the filter has no road input")
        self._w.append(float(w))
