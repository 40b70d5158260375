"""Whole-body vibration measures of ISO 2631-1:1997: the Wk weighting, a_w, VDV, MTVV.

The vertical (seated) weighting Wk is the product of four analog filters
(ISO 2631-1 Annex A, parameters in SPEC section 8)::

    band limit      H_h(s) = s^2 / (s^2 + w1 s / Q1 + w1^2)           f1 = 0.4 Hz
                    H_l(s) = w2^2 / (s^2 + w2 s / Q1 + w2^2)          f2 = 100 Hz, Q1 = 1/sqrt(2)
    a-v transition  H_t(s) = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)  f3 = f4 = 12.5 Hz, Q4 = 0.63
    upward step     H_s(s) = (s^2 + w5 s/Q5 + w5^2) / (s^2 + w6 s/Q6 + w6^2)
                                                   f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91

with w = 2 pi f. H_s rises from (f5/f6)^2 = 0.50 at low frequency to 1 at high
frequency; |Wk| peaks at 1.054 near 6.3 Hz. These formulas reproduce the standard's
Table 3 (Wk in thousandths: 1 Hz 482, 2 Hz 531, 4 Hz 967, 5 Hz 1039, 6.3 Hz 1054,
8 Hz 1036, 16 Hz 768) to within its rounding (``tests/test_comfort.py``).

A sampled signal is weighted by the exact discretisation of that analog filter
for an input linear between samples (first-order hold, ``model.lti.foh``): the
output samples are the analog filter's response to the linearly interpolated
signal, so a sine of frequency f comes out with gain |Wk(f)| sinc^2(f dt)
(-0.5 % at 40 Hz with the rig's 1 ms samples, -0.13 % with 0.5 ms). The recursion
runs as second-order sections (``scipy.signal.sosfilt``) built from the discrete
system's poles and invariant zeros; the filter starts at rest.

Measures (ISO 2631-1 section 6): the weighted rms a_w = rms of the weighted
acceleration over the run (eq. 1); the vibration dose value
VDV = (integral a_w(t)^4 dt)^(1/4) [m/s^1.75] (eq. 5); the maximum transient
vibration value MTVV = max over t0 of the running rms with integration time
tau = 1 s, sqrt(1/tau integral_{t0-tau}^{t0} a_w^2 dt) (eq. 3 and 4, linear
integration). These apply Wk unscaled: the mini rig's acceleration weighted as
a full-size occupant would feel that very signal (the thesis scales neither time
nor frequency: its bump is a mini-scale road at 1 km/h, section 3.3.2).

Frequency-scaled variant (:class:`FrequencyScaling`, :func:`wk_filter_scaled`): the
mini rig read as a model of a full-size car at length scale lambda under Froude
similarity (the same g, so the same accelerations: time and 1/frequency scale by
sqrt(lambda), lengths by lambda). A rig frequency f is a full-size f sqrt(lambda), so
the scaled a_w weights the rig's signal by |Wk(f sqrt(lambda))|: the same samples,
read as full-size samples dt / sqrt(lambda) apart, through :func:`wk_filter`.
lambda is the one the mini rig's scaled roads state (``road.length_scale``, 1/15 in
the shipped scenarios: the rig's 20 mm tyre radius against a car's 0.3 m, and its
body mode 4.7 Hz against a car's 1.2 Hz, ratio 3.9 = sqrt(15)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.signal as ss

from savgs_rig.model.lti import foh
from savgs_rig.signals import rms

#: ISO 2631-1 Annex A, Table A.2, weighting Wk (SPEC section 8): corner frequencies
#: [Hz] and quality factors [-].
WK = {"f1": 0.4, "f2": 100.0, "q1": 1.0 / math.sqrt(2.0), "f3": 12.5, "f4": 12.5,
      "q4": 0.63, "f5": 2.37, "q5": 0.91, "f6": 3.35, "q6": 0.91}

#: Integration time of the running rms behind MTVV [s] (ISO 2631-1 6.3.1: 1 s).
MTVV_WINDOW_S = 1.0


def wk_sections(p: dict = WK) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four analog factors of Wk as (numerator, denominator) polynomials in s.

    Coefficients highest power first, frequencies in rad/s; their product is Wk.
    """
    w = {k: 2.0 * math.pi * v for k, v in p.items() if k.startswith("f")}
    w1, w2, w3, w4, w5, w6 = (w[f"f{i}"] for i in range(1, 7))
    q1, q4, q5, q6 = p["q1"], p["q4"], p["q5"], p["q6"]
    return [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / q1, w1**2])),          # high pass
        (np.array([w2**2]), np.array([1.0, w2 / q1, w2**2])),                  # low pass
        (np.array([w4**2 / w3, w4**2]), np.array([1.0, w4 / q4, w4**2])),      # a-v transition
        (np.array([1.0, w5 / q5, w5**2]), np.array([1.0, w6 / q6, w6**2])),   # upward step
    ]


def wk_response(f) -> np.ndarray:
    """Complex analog Wk(j 2 pi f) [-] at frequencies ``f`` [Hz]."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for num, den in wk_sections():
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return h


def wk_state_space() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Wk as one state-space system (A, b, c, d), its sections in series [s in rad/s].

    Each section is realised on its own (``scipy.signal.tf2ss``, second order, well
    conditioned) and fed by the previous one's output.
    """
    A = np.zeros((0, 0))
    b = np.zeros(0)
    c = np.zeros(0)
    d = 1.0
    for num, den in wk_sections():
        a_i, b_i, c_i, d_i = ss.tf2ss(num, den)
        b_i, c_i, d_i = b_i[:, 0], c_i[0], float(d_i[0, 0])
        n, m = A.shape[0], a_i.shape[0]
        A_new = np.zeros((n + m, n + m))
        A_new[:n, :n] = A
        A_new[n:, :n] = np.outer(b_i, c)      # section input = previous output c x + d u
        A_new[n:, n:] = a_i
        b = np.concatenate([b, b_i * d])
        c = np.concatenate([d_i * c, c_i])
        A, d = A_new, d * d_i
    return A, b, c, d


def _discrete_wk(dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Wk discretised for samples ``dt`` [s] apart, first-order hold, as a standard
    discrete system xi_k+1 = F xi_k + g u_k, y_k = h xi_k + e u_k."""
    A, b, c, d = wk_state_space()
    Ad, B0, B1 = foh(A, b, dt)
    # x_k+1 = Ad x_k + (B0 - B1) u_k + B1 u_k+1; with xi_k = x_k - B1 u_k:
    g = Ad @ B1 + B0 - B1
    return Ad, g, c, float(c @ B1 + d)


def wk_sos(dt: float) -> np.ndarray:
    """Second-order sections of the discretised Wk (:func:`_discrete_wk`) [dt in s].

    Poles: eigenvalues of the discrete state matrix; zeros: the invariant zeros
    (generalised eigenvalues of the Rosenbrock pencil); gain matched to the state
    space's response at 6.3 Hz (or a tenth of the Nyquist frequency if lower).
    """
    F, g, h, e = _discrete_wk(dt)
    n = F.shape[0]
    M = np.block([[F, g[:, None]], [h[None, :], np.array([[e]])]])
    N = np.zeros((n + 1, n + 1))
    N[:n, :n] = np.eye(n)
    zeros = sla.eigvals(M, N)
    zeros = zeros[np.isfinite(zeros)]
    poles = np.linalg.eigvals(F)
    f0 = min(6.3, 0.05 / dt)
    z0 = np.exp(2j * math.pi * f0 * dt)
    h_ss = h @ np.linalg.solve(z0 * np.eye(n) - F, g) + e
    h_zp = np.prod(z0 - zeros) / np.prod(z0 - poles)
    k = float(np.real(h_ss / h_zp))
    return ss.zpk2sos(zeros, poles, k)


def wk_filter(a, dt: float) -> np.ndarray:
    """ISO 2631-1 Wk-weighted acceleration a_w [m/s^2] of samples ``a`` [m/s^2]
    taken every ``dt`` [s], the filter starting at rest."""
    a = np.asarray(a, dtype=float)
    return ss.sosfilt(wk_sos(dt), a)


#: The scaling law of :class:`FrequencyScaling`, as the summary states it.
FROUDE_LAW = ("Froude similarity (same g): full-size time = rig time / sqrt(lambda), "
              "full-size frequency = rig frequency x sqrt(lambda), acceleration "
              "unchanged; the rig's f weighted by |Wk(f sqrt(lambda))|")


@dataclass(frozen=True)
class FrequencyScaling:
    """The mini rig read as a full-size car at length scale lambda (Froude similarity).

    Attributes
    ----------
    length_scale : float  lambda [-], 0 < lambda <= 1 (rig lengths over a car's).
    source : str  The scenario field lambda came from (``road.length_scale`` or
        ``comfort.length_scale``).
    """

    length_scale: float
    source: str

    def __post_init__(self):
        if not 0.0 < self.length_scale <= 1.0:
            raise ValueError(f"length_scale must be in (0, 1], got {self.length_scale!r}")

    @property
    def frequency_factor(self) -> float:
        """sqrt(lambda) [-]: a rig frequency f is the full-size frequency f sqrt(lambda)."""
        return math.sqrt(self.length_scale)


def wk_filter_scaled(a, dt: float, scaling: FrequencyScaling) -> np.ndarray:
    """Wk-weighted acceleration [m/s^2] of the rig's samples ``a`` [m/s^2], ``dt`` [s]
    apart, weighted as the full-size car of ``scaling`` would feel them: the same
    samples taken as full-size ones dt / sqrt(lambda) apart (:func:`wk_filter`), so a
    rig sine of frequency f comes out with gain |Wk(f sqrt(lambda))| sinc^2(f dt)."""
    return wk_filter(a, dt / scaling.frequency_factor)


def weighted_rms(a_w) -> float:
    """a_w: rms of the weighted acceleration over the run (ISO 2631-1 eq. 1) [m/s^2]."""
    return rms(a_w)


def vdv(a_w, dt: float) -> float:
    """Vibration dose value (integral a_w^4 dt)^(1/4) (ISO 2631-1 eq. 5) [m/s^1.75].

    The integral by the trapezoidal rule over samples ``dt`` [s] apart.
    """
    x4 = np.asarray(a_w, dtype=float) ** 4
    if x4.size < 2:
        return 0.0
    return float(np.trapezoid(x4, dx=dt) ** 0.25)


def mtvv(a_w, dt: float, window: float = MTVV_WINDOW_S) -> float:
    """Maximum transient vibration value (ISO 2631-1 eq. 3-4) [m/s^2]: the largest
    running rms sqrt(1/tau integral_{t0-tau}^{t0} a_w^2 dt) with tau = ``window`` [s]
    (linear integration; the trapezoidal rule over samples ``dt`` [s] apart).

    Only full windows count (t0 >= tau); a run shorter than the window gives the
    rms over the whole run, normalised by its own length.
    """
    x2 = np.asarray(a_w, dtype=float) ** 2
    if x2.size < 2:
        return 0.0
    m = int(round(window / dt))
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (x2[1:] + x2[:-1]) * dt)])
    if m >= x2.size:
        return float(math.sqrt(cum[-1] / (dt * (x2.size - 1))))
    return float(math.sqrt(np.max(cum[m:] - cum[:-m]) / (m * dt)))
