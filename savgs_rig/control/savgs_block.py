"""The SAVGS nonlinear block of the thesis's Figure 3.16, stepped once per control step.

Chain (SPEC section 4, thesis eq. 3.51-3.52)::

    u*  ->  u*/Gamma(alpha*)  ->  integrate  ->  clamp to the link range  ->  alpha*
    alpha*  ->  2nd-order low pass (zeta_f, omega_c)  ->  link stops  ->  alpha, alpha_dot
    u = Gamma(alpha) * alpha_dot

u* is the equivalent linear actuator speed the LQR commands [m/s], alpha* the
commanded link rotation and alpha the link rotation from the minimal state [rad].

Discretisation: over one control step the link speed command u*/Gamma is held
(zero-order hold), so alpha* ramps linearly and the filter sees a ramp. The
integrator and the filter together are a linear system [alpha*, alpha, alpha_dot]
driven by the held speed; it is discretised exactly once with the matrix
exponential, so with constant Gamma the block's u equals the continuous
low pass of the zero-order-held u* at every sample (tested against
``scipy.signal.lsim``).

Staying finite near Gamma's zeros (about 1.25 and 181.25 deg, SPEC section 2):

* the divisor is ``max(Gamma(alpha*), gamma_floor)``. Gamma is negative only in
  the first ~1.25 deg of case 2 and there |Gamma| < 0.15 mm/rad. Dividing by the
  true, negative value would reverse the link's response to the command and trap
  the link at Gamma's zero (for u* < 0 the zero attracts from both sides, with a
  link speed command that grows without bound); the floor with the nominal
  branch's (positive) sign instead keeps alpha* a monotone, saturating integral
  of u* that runs cleanly into the range end and leaves it as soon as u* turns;
* the link speed command is limited to ``speed_limit`` (and, in any case, to the
  speed that crosses the whole range in one step, so nothing overflows);
* alpha* is clamped to the range shrunk by ``range_margin``;
* the filter overshoots (4.3 % at zeta 0.707; a step to 180 deg peaks near
  184 deg), so the link itself has end stops: when the filter state reaches the
  range end it is held there and a speed pointing out of the range is zeroed
  (an inelastic stop), so the output angle never leaves the range.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from savgs_rig.elementwise import clamp, pick
from savgs_rig.model.lti import zoh
from savgs_rig.model.savgs_filter import (  # noqa: F401 (re-exported for callers)
    DEFAULT_ZETA,
    filter_matrices,
    step_overshoot_pct,
)
from savgs_rig.vehicle.kinematics import UniformSpline

DEFAULT_GAMMA_FLOOR = 3e-4    # [m/rad]: 4 % of nominal Gamma; |Gamma| is below it only
#                               within ~3.5 deg of its zeros (the very ends of case 2)
_TABLE_POINTS = 4097          # a Gamma that is not a table is tabulated on the link range


class BlockOutput(NamedTuple):
    """One step of the SAVGS block.

    Attributes
    ----------
    alpha_star : float
        Commanded link rotation after integration and clamping [rad].
    alpha : float
        Link rotation (filter output after the end stops) [rad].
    alpha_dot : float
        Link speed [rad/s].
    u : float
        Achieved equivalent actuator speed Gamma(alpha) * alpha_dot [m/s].
    speed_cmd : float
        Link speed command u*/Gamma actually integrated, after limits [rad/s].
    speed_limited : bool
        The link speed command was limited this step.
    range_clamped : bool
        alpha* was clamped to the (margin-shrunk) link range this step.
    at_stop : bool
        The link is held at an end stop this step.
    gamma_floored : bool
        Gamma(alpha*) was below ``gamma_floor`` and the floor was used.
    """

    alpha_star: float
    alpha: float
    alpha_dot: float
    u: float
    speed_cmd: float
    speed_limited: bool
    range_clamped: bool
    at_stop: bool
    gamma_floored: bool


def discrete_chain(omega_c: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of integrator + low pass with the link speed command held.

    States [alpha*, alpha, alpha_dot], input d alpha*/dt held over ``dt`` [s];
    the low pass is :func:`savgs_rig.model.savgs_filter.filter_matrices` at
    ``omega_c`` [rad/s], discretised by :func:`savgs_rig.model.lti.zoh`.

    Returns
    -------
    Phi : ndarray, shape (3, 3)
    Gam : ndarray, shape (3,)
    """
    A_f, B_f, _, _ = filter_matrices(omega_c, zeta)
    a = np.zeros((3, 3))
    a[1:, 0] = B_f[:, 0]               # the filter's input is alpha*
    a[1:, 1:] = A_f
    return zoh(a, np.array([1.0, 0.0, 0.0]), dt)  # d alpha*/dt = input


class BlockConstants(NamedTuple):
    """What one step of the block needs, fixed for a run (:func:`block_step`).

    Floats for one run (``SavgsBlock.constants``), or arrays of one value per run
    for many runs stepped at once (``control.link_drive_batch``).

    Attributes
    ----------
    p10, p11, p12, g1, p20, p21, p22, g2 : float
        The alpha and alpha_dot rows of :func:`discrete_chain`'s Phi and Gam.
    dt : float
        Control step [s].
    gamma_floor : float
        Smallest divisor of u* [m/rad].
    vmax : float
        Cap on the link speed command [rad/s].
    lo_c, hi_c : float
        Range alpha* is clamped to [rad].
    lo, hi : float
        The link's end stops [rad].
    """

    p10: float
    p11: float
    p12: float
    g1: float
    p20: float
    p21: float
    p22: float
    g2: float
    dt: float
    gamma_floor: float
    vmax: float
    lo_c: float
    hi_c: float
    lo: float
    hi: float


def block_step(k: BlockConstants, a0, z1, z2, u_star, gamma_a0, pick, clamp):
    """One step of the block from state (alpha* ``a0``, alpha ``z1`` [rad], alpha_dot
    ``z2`` [rad/s]) under the command ``u_star`` [m/s]; ``gamma_a0`` is Gamma(a0)
    [m/rad].

    The block's one implementation: plain arithmetic and comparisons, its branches
    through ``pick`` and ``clamp`` (``savgs_rig.elementwise``), so that the same code
    steps one run on floats (:meth:`SavgsBlock.step`) or many on arrays (``k`` then
    holds arrays), with identical results.

    Returns
    -------
    tuple
        (alpha*, alpha, alpha_dot, speed_cmd, speed_limited, range_clamped,
        at_stop, gamma_floored), as :class:`BlockOutput` names them.
    """
    p10, p11, p12, g1, p20, p21, p22, g2, dt, floor, vmax, lo_c, hi_c, lo, hi = k
    floored = gamma_a0 < floor
    rate = u_star / pick(floored, floor, gamma_a0)
    limited = (rate > vmax) | (rate < -vmax)
    rate = clamp(rate, -vmax, vmax)
    a1 = a0 + rate * dt
    clamped = (a1 > hi_c) | (a1 < lo_c)
    a1 = clamp(a1, lo_c, hi_c)
    r = pick(clamped, (a1 - a0) / dt, rate)    # the ramp actually followed this step
    n1 = p10 * a0 + p11 * z1 + p12 * z2 + g1 * r
    n2 = p20 * a0 + p21 * z1 + p22 * z2 + g2 * r
    # The link's end stops: held at the stop, a speed out of the range zeroed.
    top, bottom = n1 >= hi, n1 <= lo
    n2 = pick((top & (n2 > 0.0)) | (bottom & (n2 < 0.0)), 0.0, n2)
    n1 = pick(top, hi, pick(bottom, lo, n1))
    return a1, n1, n2, r, limited, clamped, top | bottom, floored


class SavgsBlock:
    """Discrete-time SAVGS block (thesis Figure 3.16), one call per control step.

    Parameters
    ----------
    gamma : kinematics.UniformSpline or callable
        Gamma(d) [m/rad] for link rotation d [rad], for example
        ``kinematics.gamma_table(cfg)`` (used as it is); any other callable is
        tabulated once on the link range (``UniformSpline`` on 4097 points), so
        ``step`` costs no kinematics.
    link_range : (float, float)
        Link range from the minimal state [rad] (case 1: 20-160 deg, case 2: 0-180).
    cutoff_hz : float
        Low-pass cut-off f_c [Hz]; omega_c = 2 pi f_c (eq. 3.51).
    dt : float
        Control step [s].
    zeta : float
        Filter damping ratio zeta_f [-] (0.707, eq. 3.51).
    speed_limit : float or None
        Limit on the link speed command |u*/Gamma| [rad/s]; None for no limit
        beyond the range-crossing speed (link range width / dt).
    start : float
        Initial link rotation [rad] (nominal 90 deg).
    gamma_floor : float
        Smallest divisor used in u*/Gamma [m/rad] (see the module notes on sign).
    range_margin : float
        alpha* is clamped to the range shrunk by this much at each end [rad];
        the link's own stops stay at the full range.

    Raises
    ------
    ValueError
        For a non-positive cut-off, step, floor or speed limit, an empty range, a
        negative margin that leaves no room, or a start outside the range.
    """

    def __init__(self, gamma: Callable, link_range: tuple[float, float], cutoff_hz: float,
                 dt: float, zeta: float = DEFAULT_ZETA, speed_limit: float | None = None,
                 start: float = math.pi / 2, gamma_floor: float = DEFAULT_GAMMA_FLOOR,
                 range_margin: float = 0.0):
        lo, hi = (float(v) for v in link_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"link_range must be (low, high) with low < high [rad]; "
                             f"found {link_range}")
        if not (cutoff_hz > 0.0 and math.isfinite(cutoff_hz)):
            raise ValueError(f"cutoff_hz must be > 0 [Hz]; found {cutoff_hz}")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be > 0 [s]; found {dt}")
        if not zeta > 0.0:
            raise ValueError(f"zeta must be > 0; found {zeta}")
        if not gamma_floor > 0.0:
            raise ValueError(f"gamma_floor must be > 0 [m/rad]; found {gamma_floor}")
        if speed_limit is not None and not speed_limit > 0.0:
            raise ValueError(f"speed_limit must be > 0 [rad/s] or None; found {speed_limit}")
        if not (range_margin >= 0.0 and 2.0 * range_margin < hi - lo):
            raise ValueError(f"range_margin must be in [0, {(hi - lo) / 2:.4f}) rad; "
                             f"found {range_margin}")
        if not lo <= start <= hi:
            raise ValueError(f"start must lie in the link range [{lo:.4f}, {hi:.4f}] rad; "
                             f"found {start}")
        self.link_range = (lo, hi)
        self.cutoff_hz = float(cutoff_hz)
        self.omega_c = 2.0 * math.pi * self.cutoff_hz
        self.zeta = float(zeta)
        self.dt = float(dt)
        self.speed_limit = None if speed_limit is None else float(speed_limit)
        self.gamma_floor = float(gamma_floor)
        self.range_margin = float(range_margin)
        self.start = float(start)
        if isinstance(gamma, UniformSpline):
            if not (gamma.lo <= lo and hi <= gamma.hi):
                raise ValueError(f"the Gamma table [{gamma.lo:.4f}, {gamma.hi:.4f}] rad must "
                                 f"cover the link range [{lo:.4f}, {hi:.4f}] rad")
            self.gamma_table = gamma
        else:
            self.gamma_table = UniformSpline.of(gamma, lo, hi, _TABLE_POINTS)
        self._gamma_at = self.gamma_table.at

        phi, gam = discrete_chain(self.omega_c, self.zeta, self.dt)
        cap = (hi - lo) / self.dt
        # Rows of alpha and alpha_dot; the alpha* row is [1, 0, 0 | dt].
        self.constants = BlockConstants(
            *phi[1].tolist(), float(gam[1]), *phi[2].tolist(), float(gam[2]),
            dt=self.dt, gamma_floor=self.gamma_floor,
            vmax=cap if self.speed_limit is None else min(self.speed_limit, cap),
            lo_c=lo + self.range_margin, hi_c=hi - self.range_margin, lo=lo, hi=hi)
        self._vmax = self.constants.vmax
        self._lo_c, self._hi_c = self.constants.lo_c, self.constants.hi_c
        self.reset()

    def reset(self, start: float | None = None) -> None:
        """Put the link at rest at ``start`` [rad] (default: the constructor's)."""
        s = self.start if start is None else float(start)
        lo, hi = self.link_range
        if not lo <= s <= hi:
            raise ValueError(f"start must lie in the link range [{lo:.4f}, {hi:.4f}] rad; "
                             f"found {s}")
        self._alpha_star = min(max(s, self._lo_c), self._hi_c)
        self._z1 = s
        self._z2 = 0.0

    @property
    def state(self) -> tuple[float, float, float]:
        """(alpha* [rad], alpha [rad], alpha_dot [rad/s])."""
        return self._alpha_star, self._z1, self._z2

    def step(self, u_star: float) -> BlockOutput:
        """Advance one control step with the commanded equivalent speed ``u_star`` [m/s].

        Raises
        ------
        ValueError
            If ``u_star`` is NaN or infinite (a controller fault must not be
            integrated into the link command).
        """
        u_star = float(u_star)
        if not math.isfinite(u_star):
            raise ValueError(f"SAVGS block: commanded equivalent speed u* must be finite "
                             f"[m/s]; found {u_star}")
        a0 = self._alpha_star
        a1, n1, n2, r, limited, clamped, at_stop, floored = block_step(
            self.constants, a0, self._z1, self._z2, u_star, self._gamma_at(a0), pick, clamp)
        self._alpha_star, self._z1, self._z2 = a1, n1, n2
        return BlockOutput(a1, n1, n2, self._gamma_at(n1) * n2, r, limited, clamped,
                           at_stop, floored)


def benchmark_step(n: int = 50_000, repeat: int = 5, seed: int = 0) -> float:
    """Wall time of one ``SavgsBlock.step`` [us] (C1 Gamma, case 2, 1 kHz).

    A benchmark, not a test: the best of ``repeat`` runs of ``n`` steps (the
    least disturbed by other load), with commands random in +-5 cm/s so the
    limits and stops are exercised now and then, as in a run.
    """
    import time

    from savgs_rig.vehicle.configuration import C1
    from savgs_rig.vehicle.kinematics import gamma_table

    block = SavgsBlock(gamma_table(C1), C1.link_range_case2, 2.9, 1e-3, speed_limit=6.0)
    cmds = np.random.default_rng(seed).uniform(-0.05, 0.05, n).tolist()
    step = block.step
    best = math.inf
    for _ in range(repeat):
        block.reset()
        t0 = time.perf_counter()
        for c in cmds:
            step(c)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best
