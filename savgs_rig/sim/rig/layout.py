"""The rig's masses and layout: what the MjSpec is built from.

The part masses that add up to a configuration's m_s and m_u (:func:`rig_masses`),
where the rig sits in the world at the build pose (:func:`rig_layout`), and the one
conversion between the link's angle and its hinge's coordinate
(:func:`link_qpos`, :func:`link_angle`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from savgs_rig.errors import RigBuildError
from savgs_rig.sim.rig import meshes
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import Configuration

# Tyre contact sphere and cam radii [m] (``roads``, where the cam's profile
# lives). A sphere of radius r on a disc of radius R with eccentricity e lifts by
# e sin(theta) + sqrt(S^2 - e^2 cos^2 theta) - sqrt(S^2 - e^2), S = R + r; the
# second term is about e^2 sin^2(theta)/(2 S), which equals the thesis's
# h_e sin(theta) (h_e = 0.15 mm) at the bump's peak for S = e^2 sin(theta_pk)/(2 h_e)
# = 56.3 mm: r = 20 mm (a 40 mm mini tyre) and R = 36 mm make the 5 mm cam's road
# follow eq. 3.69 (peak within 0.03 %). A cam of another eccentricity (the
# scenario's road.h_cam_m) is built with the same radii.
TYRE_RADIUS = meshes.TYRE_RADIUS
CAM_RADIUS = meshes.CAM_RADIUS
CAM_ECCENTRICITY = meshes.CAM_ECCENTRICITY  # h_CAM, thesis section 3.3.2

# Part masses [kg]. Table 3.1: 0.46 kg on the rail (chassis, link, servo) and
# 0.19 kg unsprung (knuckle, hub, wheel). The arms (a few grams each) swing
# between the two: each is counted half sprung and half unsprung (its kinetic
# energy for a uniform bar is m/3 (v_s^2 + v_s v_u + v_u^2), whose lumped
# equivalent puts m/2 at each end), so the chassis and the knuckle are lighter by
# half the arms' mass and the totals stay the table's.
ARM_MASS = 0.003
LINK_MASS = 0.004
WHEEL_MASS = 0.050
# The contact body beyond the tyre slide: it moves with the exciter while contact
# holds, so its mass is not in the tyre's load; a few grams keep the contact's
# penetration at micrometres (MuJoCo's contact stiffness scales with the mass).
CONTACT_MASS = 0.010
POST_MASS = 0.050
CAM_DENSITY = 1240.0  # PLA [kg/m^3]

@dataclass(frozen=True)
class RigMasses:
    """Masses of the rig's bodies [kg] (see the module's notes on counting)."""

    chassis: float
    link: float
    lower_arm: float
    upper_arm: float
    knuckle: float
    wheel: float
    contact: float
    post: float

    @property
    def sprung(self) -> float:
        """Mass on the rail, arms counted half [kg] (Table 3.1's m_s)."""
        return self.chassis + self.link + 0.5 * (self.lower_arm + self.upper_arm)

    @property
    def unsprung(self) -> float:
        """Mass above the tyre slide, arms counted half [kg] (Table 3.1's m_u)."""
        return self.knuckle + self.wheel + 0.5 * (self.lower_arm + self.upper_arm)

    @property
    def above_tyre(self) -> float:
        """Everything the tyre spring carries [kg]: m_s + m_u."""
        return (self.chassis + self.link + self.lower_arm + self.upper_arm
                + self.knuckle + self.wheel)


def rig_masses(cfg: Configuration) -> RigMasses:
    """Body masses that add up to the configuration's m_s and m_u [kg]."""
    half_arms = 0.5 * (2 * ARM_MASS)
    chassis = cfg.m_s - LINK_MASS - half_arms
    knuckle = cfg.m_u - WHEEL_MASS - half_arms
    if chassis <= 0 or knuckle <= 0:
        raise RigBuildError(
            f"{cfg.name}: masses m_s = {cfg.m_s} kg, m_u = {cfg.m_u} kg leave no mass for "
            f"the chassis ({chassis:.4f} kg) or the knuckle ({knuckle:.4f} kg); expected "
            f"m_s > {LINK_MASS + half_arms} kg and m_u > {WHEEL_MASS + half_arms} kg")
    return RigMasses(chassis=chassis, link=LINK_MASS, lower_arm=ARM_MASS,
                     upper_arm=ARM_MASS, knuckle=knuckle, wheel=WHEEL_MASS,
                     contact=CONTACT_MASS, post=POST_MASS)


@dataclass(frozen=True)
class RigLayout:
    """Where the rig sits in the world at the build pose.

    Attributes
    ----------
    points : kinematics.Points
        Hard points in the planar frame (origin D) [m].
    h_d : float
        World height of D [m]; the exciter's surface is at z = 0 at rest.
    strut_min, strut_max : float
        Strut length at its compression and extension stops [m].
    arm_range : tuple of float
        Lower-arm hinge range, relative to the build pose [rad].
    cam_axis_z : float
        World height of the cam's rotation axis [m].
    cam_eccentricity : float
        Eccentricity of the cam [m].
    """

    points: kin.Points
    h_d: float
    strut_min: float
    strut_max: float
    arm_range: tuple[float, float]
    cam_axis_z: float
    cam_eccentricity: float = CAM_ECCENTRICITY

    def world(self, p: np.ndarray) -> np.ndarray:
        """World position of a planar point (y, z) relative to D [m]."""
        return np.array([0.0, p[0], p[1] + self.h_d])


def rig_layout(cfg: Configuration, cam_eccentricity: float = CAM_ECCENTRICITY) -> RigLayout:
    """World layout of the rig at the static-equilibrium pose.

    The end stops (``strut_min``, ``strut_max``, ``arm_range``) are the corner's,
    ``vehicle.kinematics.end_stops``, which the linear model checks against too.

    Raises
    ------
    kinematics.GeometryError
        If the wishbone loop cannot close at the equilibrium angle or at the
        ends of the lower arm's travel.
    """
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    p = kin.points(cfg, a, d)  # raises GeometryError naming the lengths
    stops = kin.end_stops(cfg)  # the corner's (vehicle.kinematics), raises GeometryError
    s = CAM_RADIUS + TYRE_RADIUS
    if not 0.0 < cam_eccentricity < CAM_RADIUS:
        raise ValueError(f"cam eccentricity {cam_eccentricity} m must be in (0, {CAM_RADIUS}) "
                         f"m: the axis must lie inside the {CAM_RADIUS * 1e3:g} mm disc")
    return RigLayout(points=p, h_d=TYRE_RADIUS - float(p.I[1]), strut_min=stops.strut_min,
                     strut_max=stops.strut_max, arm_range=stops.arm_range,
                     cam_axis_z=TYRE_RADIUS - math.sqrt(s**2 - cam_eccentricity**2),
                     cam_eccentricity=cam_eccentricity)


def link_qpos(cfg: Configuration, angle):
    """The link hinge's qpos for a link angle (rotation from the minimal state) [rad].

    The hinge is built at the nominal state, so its qpos is the rotation from
    nominal. This and :func:`link_angle` are the only conversions between the two.
    """
    return angle - cfg.nominal_link


def link_angle(cfg: Configuration, qpos):
    """The link angle (rotation from the minimal state) [rad] of a link hinge qpos
    [rad]; the inverse of :func:`link_qpos`. Floats or arrays."""
    return qpos + cfg.nominal_link
