"""Road inputs: each gives the road height z_r(t) [m] and its velocity [m/s].

Sources: cam bump, thesis eq. 3.69-3.71, or the exact profile of the rig's cam;
highway white noise, eq. 3.64-3.66 with the intensity convention of SPEC section 5;
ISO 8608 random roads of a class (SPEC section 8), at full or reduced length scale;
a sine for frequency checks; a measured height profile over distance or time
(:class:`ProfileRoad`, from a CSV file read at the scenario boundary).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

# The rig's eccentric cam (SPEC section 6) [m]: the tyre contact sphere's radius (a
# 40 mm mini tyre), the cam disc's radius and the default eccentricity h_CAM. With
# S = R + r = 56 mm the 5 mm cam's geometric term e^2 sin^2(theta) / 2S equals the
# thesis's h_e sin(theta) (h_e = 0.15 mm) at the bump's peak: that cam follows eq. 3.69
# (peak +0.024 %). ``sim.rig.builder`` and ``sim.rig.meshes`` build the cam from these numbers.
TYRE_RADIUS = 0.020
CAM_RADIUS = 0.036
CAM_ECCENTRICITY = 0.005

PROFILES = ("eq_3_69", "cam_geometry")


def cam_road_height(theta, *, eccentricity: float = CAM_ECCENTRICITY,
                    radius_sum: float = CAM_RADIUS + TYRE_RADIUS):
    """Height of a spherical tyre's centre on the eccentric cam, from rest [m].

    z(theta) = e sin(theta) + sqrt(S^2 - e^2 cos^2 theta) - sqrt(S^2 - e^2), with e
    the eccentricity and S the sum of the cam's and the tyre's radii: the cam's
    geometric centre is at (e cos theta, e sin theta) from its axis, the tyre's
    centre straight above the axis (the rig has no longitudinal motion). This is
    the road the cam gives the tyre for a rigid contact. The one implementation of
    the cam's profile: the rig and the linear model both use it.

    Parameters
    ----------
    theta : float or ndarray
        Cam angle [rad] (0: geometric centre level with the axis).
    eccentricity, radius_sum : float
        e and S [m], e < S.
    """
    theta = np.asarray(theta, float)
    e, s = eccentricity, radius_sum
    return e * np.sin(theta) + np.sqrt(s**2 - (e * np.cos(theta))**2) - math.sqrt(s**2 - e**2)


def cam_road_velocity(theta, rate, *, eccentricity: float = CAM_ECCENTRICITY,
                      radius_sum: float = CAM_RADIUS + TYRE_RADIUS):
    """Time derivative of :func:`cam_road_height` [m/s] for cam speed ``rate`` [rad/s]."""
    theta, rate = np.asarray(theta, float), np.asarray(rate, float)
    e, s = eccentricity, radius_sum
    c, sn = np.cos(theta), np.sin(theta)
    return rate * (e * c + e**2 * c * sn / np.sqrt(s**2 - (e * c)**2))


def cam_contact_normal_z(theta, *, eccentricity: float = CAM_ECCENTRICITY,
                         radius_sum: float = CAM_RADIUS + TYRE_RADIUS):
    """Vertical component of the unit contact normal between the cam and the tyre [-].

    The normal runs from the disc's centre (e cos theta, e sin theta) to the tyre's
    centre (0, z): its horizontal part is -e cos(theta) over S, so
    n_z = sqrt(1 - (e cos(theta) / S)^2) (0.996 at rest for the 5 mm cam).
    """
    theta = np.asarray(theta, float)
    return np.sqrt(1.0 - (eccentricity * np.cos(theta) / radius_sum) ** 2)


@dataclass(frozen=True)
class CamBump:
    """Smooth bump of the eccentric cam (eq. 3.69-3.71, or the cam's exact geometry).

    The cam's angle is theta_cam = theta_amp (1 - cos(2 pi f_r t)) for
    start_periods*T <= t <= (start_periods+1)*T, T = 1/f_r, else 0 (eq. 3.70). The
    road height under the tyre is, by ``profile``:

    - ``"eq_3_69"``: z_r = (h_cam + h_e) sin(theta_cam), the thesis's two-parameter
      description of its own cam (what a road post driven by the formula applies);
    - ``"cam_geometry"``: :func:`cam_road_height` of a cam of eccentricity h_cam and
      radius sum ``radius_sum`` (what a physical cam applies; h_e plays no part).
      For h_cam = 5 mm it is eq. 3.69 to 0.024 % in peak; a cam of another
      eccentricity does not follow eq. 3.69 (2.5 mm: about 4 % below it).

    Attributes
    ----------
    h_cam : float  Cam eccentricity [m] (5 mm).
    h_e : float  The thesis's offset term [m] (0.15 mm), eq. 3.69 only.
    f_r : float  Cam motion frequency [Hz] (1.984).
    theta_amp : float  Half the cam's angle swing [rad] (0.3708).
    start_periods : float  Bump starts after this many periods T (6).
    profile : str  ``"cam_geometry"`` (default: the rig's default exciter is the cam,
        so ``CamBump()`` is the road a default bump scenario applies) or ``"eq_3_69"``
        (what ``runner.road_for`` gives a bump on the post exciter).
    radius_sum : float  Cam radius plus tyre radius [m] (cam geometry only).
    """

    h_cam: float = 5e-3
    h_e: float = 0.15e-3
    f_r: float = 1.984
    theta_amp: float = 0.3708
    start_periods: float = 6.0
    profile: str = "cam_geometry"
    radius_sum: float = CAM_RADIUS + TYRE_RADIUS

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ValueError(f"unknown bump profile {self.profile!r}; valid: "
                             f"{', '.join(PROFILES)}")
        if self.profile == "cam_geometry" and not self.h_cam < self.radius_sum:
            raise ValueError(f"cam eccentricity {self.h_cam} m must be below the cam and "
                             f"tyre radii's sum {self.radius_sum} m")

    @property
    def period(self) -> float:
        return 1.0 / self.f_r

    @property
    def start_time(self) -> float:
        """t0 = start_periods T, when the cam starts to turn [s]."""
        return self.start_periods * self.period

    @property
    def peak_time(self) -> float:
        """When the road peaks [s]: theta_cam reaches the profile's peak angle."""
        return self.start_time + math.acos(1.0 - self.peak_angle / self.theta_amp) \
            / (2 * math.pi * self.f_r)

    def _window(self, t):
        """Time since t0 [s] and the mask of the bump's one period."""
        tau = np.asarray(t, dtype=float) - self.start_time
        return tau, (tau >= 0.0) & (tau <= self.period)

    def cam_angle(self, t):
        """theta_cam(t) (eq. 3.70) [rad], timed from t0: the thesis's whole-period start
        makes 1 - cos(2 pi f_r t) the same; with a fractional ``start_periods`` only the
        time since t0 starts the cam from rest (no step in the road)."""
        tau, w = self._window(t)
        return np.where(w, self.theta_amp * (1.0 - np.cos(2 * math.pi * self.f_r * tau)), 0.0)

    def cam_rate(self, t):
        """d theta_cam/dt [rad/s]."""
        tau, w = self._window(t)
        om = 2 * math.pi * self.f_r
        return np.where(w, self.theta_amp * om * np.sin(om * tau), 0.0)

    def height_at_angle(self, theta):
        """Road height for cam angle ``theta`` [m], by ``profile``."""
        if self.profile == "cam_geometry":
            return cam_road_height(theta, eccentricity=self.h_cam, radius_sum=self.radius_sum)
        return (self.h_cam + self.h_e) * np.sin(np.asarray(theta, float))

    def velocity_at_angle(self, theta, rate):
        """Road velocity for cam angle ``theta`` [rad] and speed ``rate`` [rad/s] [m/s]."""
        if self.profile == "cam_geometry":
            return cam_road_velocity(theta, rate, eccentricity=self.h_cam,
                                     radius_sum=self.radius_sum)
        return (self.h_cam + self.h_e) * np.asarray(rate, float) * np.cos(
            np.asarray(theta, float))

    def formula_height(self, t):
        """Eq. 3.69's road height, whatever the profile [m]."""
        return (self.h_cam + self.h_e) * np.sin(self.cam_angle(t))

    def formula_velocity(self, t):
        """Eq. 3.71's road velocity, whatever the profile [m/s]."""
        return (self.h_cam + self.h_e) * self.cam_rate(t) * np.cos(self.cam_angle(t))

    def height(self, t):
        """Road height z_r [m] (eq. 3.69 or the cam's geometry, by ``profile``)."""
        return self.height_at_angle(self.cam_angle(t))

    def velocity(self, t):
        """Road velocity dz_r [m/s] (eq. 3.71 or the cam's geometry, by ``profile``)."""
        return self.velocity_at_angle(self.cam_angle(t), self.cam_rate(t))

    @property
    def peak_angle(self) -> float:
        """Cam angle of the highest road point [rad]: 2 theta_amp, or pi/2 beyond it.

        Both profiles rise monotonically up to theta = pi/2 (dz/dtheta has the factor
        cos theta) and fall after it.
        """
        return min(2.0 * self.theta_amp, 0.5 * math.pi)

    @property
    def bump_height(self) -> float:
        """Peak road height of this profile [m] (3.479 mm for the thesis's values)."""
        return float(self.height_at_angle(self.peak_angle))

    @property
    def peak_cam_speed(self) -> float:
        """Peak cam speed theta_amp 2 pi f_r [rad/s] (4.622 rad/s for eq. 3.70)."""
        return self.theta_amp * 2.0 * math.pi * self.f_r


@dataclass(frozen=True)
class WhiteNoiseHighway:
    """Road velocity as white noise of intensity V (eq. 3.64-3.66, SPEC section 5).

    E[w(t) w(t+tau)] = V delta(tau), V = 2 pi eps_f v. In discrete time each
    sample is N(0, V/dt), held over its step [dt]; z_r is its exact integral
    (piecewise linear between samples), starting at 0.

    Attributes
    ----------
    eps_f : float  Roughness factor [m] (4.9e-6, medium-quality road).
    speed : float  Vehicle speed v [m/s] (25).
    dt : float  Sample (hold) time of the noise [s].
    duration : float  Length of the realisation [s].
    seed : int  Seed of the generator (numpy PCG64).
    """

    eps_f: float = 4.9e-6
    speed: float = 25.0
    dt: float = 1e-3
    duration: float = 6.0
    seed: int = 0

    @property
    def intensity(self) -> float:
        """White-noise intensity V = 2 pi eps_f v [m^2/s]."""
        return 2 * math.pi * self.eps_f * self.speed

    def samples(self) -> np.ndarray:
        """The held road-velocity samples w_k [m/s], k = 0 .. ceil(duration/dt)."""
        n = int(math.ceil(self.duration / self.dt - 1e-9)) + 1
        rng = np.random.default_rng(self.seed)
        return rng.standard_normal(n) * math.sqrt(self.intensity / self.dt)

    def _index(self, t):
        t = np.asarray(t, dtype=float)
        w = self.samples()
        k = np.clip(np.floor(t / self.dt + 1e-9).astype(int), 0, len(w) - 1)
        return t, w, k

    def velocity(self, t):
        """Road velocity, the sample held over [k dt, (k+1) dt) [m/s]."""
        _, w, k = self._index(t)
        return w[k]

    def height(self, t):
        """Road height, the exact integral of the held velocity [m]."""
        t, w, k = self._index(t)
        z_k = np.concatenate(([0.0], np.cumsum(w) * self.dt))
        return z_k[k] + w[k] * (t - k * self.dt)


@dataclass(frozen=True)
class SineRoad:
    """z_r = amplitude sin(2 pi f t) [m], starting at rest height 0.

    Attributes
    ----------
    amplitude : float  [m]
    frequency : float  [Hz]
    """

    amplitude: float = 1e-3
    frequency: float = 2.0

    def height(self, t):
        t = np.asarray(t, dtype=float)
        return self.amplitude * np.sin(2 * math.pi * self.frequency * t)

    def velocity(self, t):
        t = np.asarray(t, dtype=float)
        om = 2 * math.pi * self.frequency
        return self.amplitude * om * np.cos(om * t)


#: ISO 8608 road classes: the geometric mean of each class's displacement PSD at
#: n0 = 0.1 cycles/m, G_d(n0) [m^3] (SPEC section 8; the class limits are half and
#: twice these: the means are the class).
ISO8608_GD_N0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6,
                 "F": 16384e-6, "G": 65536e-6, "H": 262144e-6}
#: Reference spatial frequency n0 [cycles/m] and the band the standard defines the
#: PSD over [cycles/m], at full scale (SPEC section 8).
ISO8608_N0 = 0.1
ISO8608_BAND = (0.011, 2.83)
#: The number of sinusoids a road may have (the band over the spatial frequency
#: step 1/L of its length L); the scenario boundary refuses longer, faster roads.
ISO8608_MAX_COMPONENTS = 200_000


def iso8608_components(speed: float, duration: float, length_scale: float = 1.0) -> int:
    """The number of sinusoids of an ISO 8608 road [-] (see :class:`Iso8608Road`)."""
    length = speed * duration
    lo, hi = (b / length_scale for b in ISO8608_BAND)
    return max(0, math.floor(hi * length) - math.ceil(lo * length) + 1)


@dataclass(frozen=True)
class Iso8608Road:
    """A random road of an ISO 8608 class, driven at constant speed (SPEC section 8).

    Full scale, the class's displacement PSD (one-sided, waviness 2) is
    G_d(n) = G_d(n0) (n / n0)^-2 for 0.011 <= n <= 2.83 cycles/m, n0 = 0.1 cycles/m,
    G_d(n0) the class's geometric mean (:data:`ISO8608_GD_N0`). At length scale
    ``length_scale`` = lambda (heights and lengths times lambda: a 1:15 model road
    for lambda = 1/15) the road is z_lambda(x) = lambda z_1(x / lambda): its band is
    0.011/lambda .. 2.83/lambda cycles/m and its PSD
    G_lambda(n) = lambda^3 G_d(lambda n) = lambda G_d(n0) (n / n0)^-2. Driven at speed
    lambda v it is the full-scale road at v with every height times lambda.

    Generated as a sum of sinusoids over the road length L = v T (the run's
    length): at each spatial frequency n_k = k / L of the band, a_k cos(2 pi n_k x)
    + b_k sin(2 pi n_k x) with a_k, b_k independent N(0, G(n_k) / L) (numpy PCG64,
    ``seed``): a Gaussian road whose expected periodogram is G(n_k) and whose
    variance is the PSD's integral over the band. Height and velocity are exact
    at any time; the height is offset to start at 0 (a constant: the PSD is that of
    z at every n > 0).

    With waviness 2 the road velocity is white in the band: its one-sided PSD is
    4 pi^2 G(n0) n0^2 v, the thesis's highway of intensity V = 2 pi eps_f v with
    eps_f = pi G(n0) n0^2 (so the thesis's eps_f = 4.9e-6 m is G_d(n0) = 156e-6 m^3,
    inside class C).

    Attributes
    ----------
    road_class : str  "A" .. "H".
    speed : float  Speed over the road [m/s] (the scaled road's own speed).
    duration : float  Length of the run [s]: the road is L = speed * duration long.
    length_scale : float  lambda [-] (1: full scale).
    seed : int  Seed of the generator.
    """

    road_class: str = "C"
    speed: float = 25.0
    duration: float = 6.0
    length_scale: float = 1.0
    seed: int = 0

    def __post_init__(self):
        if self.road_class not in ISO8608_GD_N0:
            raise ValueError(f"unknown ISO 8608 class {self.road_class!r}; valid: "
                             f"{', '.join(ISO8608_GD_N0)}")

    @property
    def gd_n0(self) -> float:
        """The scaled road's PSD at n0, lambda G_d(n0) [m^3]."""
        return self.length_scale * ISO8608_GD_N0[self.road_class]

    @property
    def band(self) -> tuple[float, float]:
        """The scaled road's band [cycles/m]."""
        return tuple(b / self.length_scale for b in ISO8608_BAND)

    @property
    def length(self) -> float:
        """L = speed * duration [m]."""
        return self.speed * self.duration

    @property
    def n_components(self) -> int:
        """The number of sinusoids [-]."""
        return int(self._components[0].size)

    def psd(self, n):
        """The scaled road's displacement PSD G(n) [m^3] (0 outside the band)."""
        n = np.asarray(n, dtype=float)
        lo, hi = self.band
        inside = (n >= lo) & (n <= hi)
        return np.where(inside, self.gd_n0 * (np.where(inside, n, 1.0) / ISO8608_N0) ** -2,
                        0.0)

    @cached_property
    def _components(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spatial frequencies n_k [cycles/m] and coefficients a_k, b_k [m]."""
        L = self.length
        lo, hi = self.band
        k = np.arange(math.ceil(lo * L), math.floor(hi * L) + 1)
        n = k / L
        rng = np.random.default_rng(self.seed)
        sd = np.sqrt(self.psd(n) / L)
        return n, rng.standard_normal(n.size) * sd, rng.standard_normal(n.size) * sd

    def _sum(self, t, derivative: bool):
        t = np.asarray(t, dtype=float)
        n, a, b = self._components
        flat = t.reshape(-1)
        out = np.empty(flat.size)
        om = 2 * math.pi * n * self.speed  # temporal angular frequency of each [rad/s]
        step = max(1, 2_000_000 // max(1, n.size))
        for i in range(0, flat.size, step):
            ph = np.outer(flat[i:i + step], om)
            c, s = np.cos(ph), np.sin(ph)
            out[i:i + step] = (s @ (-a * om) + c @ (b * om)) if derivative else (c @ a + s @ b)
        return out.reshape(t.shape)

    def height(self, t):
        """Road height z_r(t) = z(speed t) - z(0) [m]: from rest height 0 at t = 0, as
        every road here (the models start at their equilibrium on z_r = 0)."""
        return self._sum(t, derivative=False) - float(self._sum(0.0, derivative=False))

    def velocity(self, t):
        """Road velocity dz_r/dt [m/s]."""
        return self._sum(t, derivative=True)


#: What a profile's samples are over: distance [m] (driven at a speed) or time [s].
PROFILE_ABSCISSAE = ("distance", "time")


@dataclass(frozen=True, eq=False)
class ProfileRoad:
    """A measured road height profile, linearly interpolated between its samples.

    Over distance (``over="distance"``), the samples z_i [m] at x_i [m] are a road at
    full scale, driven at ``speed`` [m/s] over the road scaled by ``length_scale`` =
    lambda (as :class:`Iso8608Road`: heights and lengths times lambda, ``speed`` the
    scaled road's own speed): z_r(t) = lambda (z(x_0 + speed t / lambda) - z(x_0)),
    z the piecewise-linear interpolant of the samples (``numpy.interp``, exact at
    them). Over time (``over="time"``) the samples are z_i at t_i [s]:
    z_r(t) = z(t_0 + t) - z(t_0) (no speed, no scale). The height is offset by the
    first sample's, so that every road starts at rest height 0 (the models start at
    their equilibrium on z_r = 0; :attr:`start_offset_m` says by how much).

    The road velocity is the interpolant's slope: constant over each segment, so the
    mean road velocity over any step, (z_r(t + dt) - z_r(t)) / dt (what the models
    apply on their step grid), is the integral of :meth:`velocity` over the step:
    height and velocity are one road. Outside the samples the road is not defined:
    the scenario boundary refuses a profile shorter than the run (and its preview),
    and :meth:`height` and :meth:`velocity` raise beyond it.

    Attributes
    ----------
    abscissa : ndarray  x_i [m] or t_i [s], strictly increasing, at least 2.
    heights : ndarray  z_i [m] at full scale.
    over : str  ``"distance"`` or ``"time"``.
    speed : float or None  Speed over the scaled road [m/s] (distance only).
    length_scale : float  lambda [-] (distance only; 1 over time).
    """

    abscissa: np.ndarray
    heights: np.ndarray
    over: str = "distance"
    speed: float | None = None
    length_scale: float = 1.0

    def __post_init__(self):
        x = np.asarray(self.abscissa, dtype=float)
        z = np.asarray(self.heights, dtype=float)
        if self.over not in PROFILE_ABSCISSAE:
            raise ValueError(f"unknown profile abscissa {self.over!r}; valid: "
                             f"{', '.join(PROFILE_ABSCISSAE)}")
        if x.ndim != 1 or x.shape != z.shape or x.size < 2:
            raise ValueError("a profile needs two 1-D arrays of the same length, >= 2")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            raise ValueError("a profile's samples must be finite")
        if not np.all(np.diff(x) > 0):
            raise ValueError("a profile's abscissa must increase strictly")
        if self.over == "distance":
            if self.speed is None or not self.speed > 0:
                raise ValueError("a profile over distance needs a speed > 0")
            if not 0 < self.length_scale <= 1:
                raise ValueError("length_scale must be in (0, 1]")
        elif self.speed is not None or self.length_scale != 1.0:
            raise ValueError("a profile over time takes no speed and no length scale")
        x.flags.writeable = False
        z.flags.writeable = False
        object.__setattr__(self, "abscissa", x)
        object.__setattr__(self, "heights", z)

    @property
    def samples(self) -> int:
        """The number of samples [-]."""
        return int(self.abscissa.size)

    @property
    def rate(self) -> float:
        """d(abscissa)/dt: speed / lambda [m/s of the file's road] or 1 (time) [-]."""
        return self.speed / self.length_scale if self.over == "distance" else 1.0

    @property
    def scale(self) -> float:
        """The height factor lambda (1 over time) [-]."""
        return self.length_scale if self.over == "distance" else 1.0

    @property
    def span_s(self) -> float:
        """The time the profile lasts when driven [s]."""
        return float(self.abscissa[-1] - self.abscissa[0]) / self.rate

    @property
    def start_offset_m(self) -> float:
        """The first sample's height, taken off the road (full scale) [m]."""
        return float(self.heights[0])

    def _position(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        span = self.span_s
        if np.any(t < -1e-9 * span) or np.any(t > span * (1 + 1e-9)):
            raise ValueError(f"road profile asked outside its {span:g} s "
                             f"(t in [{float(np.min(t)):g}, {float(np.max(t)):g}] s)")
        return self.abscissa[0] + self.rate * t

    def height(self, t):
        """Road height z_r(t) [m] (linear between the samples)."""
        s = self._position(t)
        return self.scale * (np.interp(s, self.abscissa, self.heights) - self.heights[0])

    def velocity(self, t):
        """Road velocity dz_r/dt [m/s]: the slope of the segment t lies in (at a sample,
        the segment that starts there; at the last sample, the last segment)."""
        s = self._position(t)
        x = self.abscissa
        k = np.clip(np.searchsorted(x, s, side="right") - 1, 0, x.size - 2)
        slope = np.diff(self.heights) / np.diff(x)
        return self.scale * self.rate * slope[k]


Road = CamBump | WhiteNoiseHighway | SineRoad | Iso8608Road | ProfileRoad
