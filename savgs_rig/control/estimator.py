"""Steady-state Kalman filter of the quarter car's state from the rig's sensors.

Model (the energy-equivalent linear plant, ``model.plant``, discretised exactly at
the control period dt with u held over it, ``model.lti.zoh``)::

    x_k+1 = Ad x_k + Bu u_k + e_k,          e_k ~ N(0, Qd)   (road velocity w)
    y_k   = C x_k + D u_k-1 + v_k,          v_k ~ N(0, R)

with x = [x1, x2, dz_s, dz_u] (and, optionally, the accelerometer's bias b as a
random walk, x5 = b). Measurements: y1 = x1 = travel - stroke(alpha) (the travel
sensor minus the link's stroke at the measured link angle) and y2 = the body
acceleration A[2] x + B_u[2] u (+ b); the acceleration sampled at t_k sees the input
applied before the control call, u_k-1.

The road velocity is white noise of intensity V [m^2/s] (an assumption on any road
but the white-noise highway): held over ``road_hold_dt`` (the highway's samples;
then Qd is exact: the sum over the sub-steps of Ah^j Bwh Bwh^T Ah^jT V / h), or
continuous white noise (Van Loan 1978: Qd = int_0^dt e^(As) Bw V Bw^T e^(A^T s) ds).

Gain: the prior covariance P solves the DARE (``scipy.linalg.solve_discrete_are``),
L = P C^T (C P C^T + R)^-1. With ``delay`` d, the measurement used at step k was
taken at k - d: the filter updates its estimate of x_k-d, then predicts d steps
with the inputs it applied since (stored). Both are one linear map of
[x_f(k-d-1), y, u_k-d-1 .. u_k-1], precomputed (:attr:`SteadyStateKalman.M`), so
a step is one small matrix-vector product.

Predicted error covariance of the estimate the controller gets:
P_out = Ad^d P_f Ad^dT + sum_j<d Ad^j Qd Ad^jT with P_f = (I - L C) P.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from savgs_rig.model.lti import zoh

#: Smallest measurement std the filter assumes [m, m/s^2]: ideal sensors have no
#: noise, which leaves the Riccati equation singular; a numerical floor, not a sensor.
R_FLOOR_STD = (1e-9, 1e-6)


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
    """

    road_intensity: float
    road_hold_dt: float | None = None
    bias_walk: float = 0.0


def process_noise(lm, dt: float, intensity: float, hold_dt: float | None) -> np.ndarray:
    """Qd [4x4] of the road velocity over one period ``dt`` [s] (see module docstring)."""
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
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = np.outer(Bw, Bw) * intensity
    M[n:, n:] = A.T
    E = sla.expm(M * dt)
    Ad = E[n:, n:].T
    Q = Ad @ E[:n, n:]
    return (Q + Q.T) / 2


class SteadyStateKalman:
    """The steady-state Kalman filter of the module docstring, one call per control step.

    Parameters
    ----------
    lm : plant.LinearModel
        A, B_u, B_w of the design model.
    dt : float
        Control period [s].
    spec : EstimatorSpec
    noise_std : (float, float)
        Std of the x1 measurement [m] and of the acceleration [m/s^2] (floored at
        :data:`R_FLOOR_STD`).
    delay : int
        Control periods between a measurement and its use.
    bias0 : float
        Start value of the bias state [m/s^2] (when there is one).

    Attributes
    ----------
    P, L : ndarray
        DARE prior covariance and the Kalman gain.
    P_out : ndarray
        Predicted error covariance of the estimate returned (the delay's prediction
        included).
    M : ndarray, shape (2n, n + 2 + d + 1)
        The step's linear map.
    """

    def __init__(self, lm, dt: float, spec: EstimatorSpec, noise_std: tuple[float, float],
                 delay: int = 0, bias0: float = 0.0):
        A, Bu = np.asarray(lm.A, float), np.asarray(lm.B_u, float)
        Ad4, Bd4 = zoh(A, Bu, dt)
        Q4 = process_noise(lm, dt, spec.road_intensity, spec.road_hold_dt)
        bias = spec.bias_walk > 0
        n = 5 if bias else 4
        Ad, Bd, Qd = np.eye(n), np.zeros(n), np.zeros((n, n))
        Ad[:4, :4], Bd[:4], Qd[:4, :4] = Ad4, Bd4, Q4
        C = np.zeros((2, n))
        C[0, 0] = 1.0
        C[1, :4] = A[2]
        D = np.array([0.0, Bu[2]])
        if bias:
            C[1, 4] = 1.0
            Qd[4, 4] = spec.bias_walk ** 2 * dt
        std = [max(s, f) for s, f in zip(noise_std, R_FLOOR_STD, strict=True)]
        R = np.diag(np.square(std))
        P = sla.solve_discrete_are(Ad.T, C.T, Qd, R)
        P = (P + P.T) / 2
        L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        ImLC = np.eye(n) - L @ C
        Pf = ImLC @ P @ ImLC.T + L @ R @ L.T  # Joseph form (= (I - L C) P at the optimum)
        P_out, Adj = Pf, np.eye(n)
        for _ in range(delay):
            P_out = Ad @ P_out @ Ad.T + Qd
        # The step: xf = F xf_prev + L y + g u0; x_out = Ad^d xf + sum Ad^(d-1-j) Bd u_j+1.
        F, g = ImLC @ Ad, ImLC @ Bd - L @ D
        M = np.zeros((2 * n, n + 2 + delay + 1))
        M[:n, :n], M[:n, n:n + 2], M[:n, n + 2] = F, L, g
        Adj = np.linalg.matrix_power(Ad, delay)
        M[n:, :] = Adj @ M[:n, :]
        for j in range(delay):
            M[n:, n + 3 + j] += np.linalg.matrix_power(Ad, delay - 1 - j) @ Bd
        self.n, self.delay, self.dt = n, delay, dt
        self.Ad, self.Bd, self.C, self.D, self.Qd, self.R = Ad, Bd, C, D, Qd, R
        self.P, self.L, self.P_f, self.P_out, self.M = P, L, Pf, P_out, M
        self.spec = spec
        self._xf = [0.0] * n
        if bias:
            self._xf[4] = bias0
        self._u: deque[float] = deque([0.0] * (delay + 1), maxlen=delay + 1)
        self._n = n

    @property
    def predicted_std(self) -> np.ndarray:
        """Predicted error std of each estimated state [SI units of the state]."""
        return np.sqrt(np.diag(self.P_out))

    @property
    def bias_estimate(self) -> float | None:
        """The filter's current bias estimate [m/s^2] (None without a bias state)."""
        return self._xf[4] if self._n == 5 else None

    def estimate(self, y_x1: float, y_acc: float) -> tuple[float, float, float, float]:
        """The state estimate for now from the measurements of ``delay`` steps ago
        (x1 [m], body acceleration [m/s^2]); call :meth:`applied` with the input next."""
        out = (self.M @ np.array([*self._xf, y_x1, y_acc, *self._u])).tolist()
        n = self._n
        self._xf = out[:n]
        return out[n], out[n + 1], out[n + 2], out[n + 3]

    def applied(self, u: float) -> None:
        """The input u [m/s] applied from this step on."""
        self._u.append(u)
