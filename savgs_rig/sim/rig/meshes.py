"""Visual meshes of the rig's parts, made with trimesh from the same dimensions.

Every part is built in its MuJoCo body frame at the build pose (the static
equilibrium: lower arm at ``cfg.alpha_la_eq``, link at nominal), so a mesh file
can be drawn at the body's world pose as it is (the Trace's ``BodyPoses``) and
the MJCF visual geoms need no offset. Body frames (see ``builder``): axes
parallel to the world's (x longitudinal, y outboard, z up) except the wheel,
turned by the knuckle angle about x so that its y axis is the axle; origins at
the joint points (chassis and lower arm at D, upper arm at C, knuckle at A,
link at G, wheel and tyre contact at I, cam on its rotation axis, post at the
plate's top centre).

Collision stays with primitives (a sphere on the tyre, a box or cylinder on the
exciter): the meshes are for the eye, and for the parts' inertia, which
:func:`inertial` computes from the closed mesh at a given mass.

Dimensions not in the thesis's tables (plate sizes, bar sections, radii) are
chosen here to look like the prototype of thesis Figs. 3.25-3.35; they do not
change the dynamics except through the arms' and wheel's inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from savgs_rig.model import roads
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import Configuration

# Circle facets: 48 keeps the tyre's silhouette smooth at the viewer's scale
# while the STL files stay around 10 kB.
SECTIONS = 48

# Shared sizes [m]. The tyre and cam radii are tuned numbers (see
# ``builder.TYRE_RADIUS``); the others are cosmetic.
TYRE_RADIUS = roads.TYRE_RADIUS
TYRE_WIDTH = 0.012
CAM_RADIUS = roads.CAM_RADIUS
CAM_ECCENTRICITY = roads.CAM_ECCENTRICITY
CAM_WIDTH = 0.020
POST_PLATE = (0.080, 0.060, 0.006)  # x, y, thickness
ARM_SECTION = (0.008, 0.004)  # bar width along x, thickness in the y-z plane
HUB_RADIUS = 0.008  # knuckle hub around the axle at I
HUB_LENGTH = 0.014
# Mass share of the hub in the knuckle's mass: a 3D-printed plate of about 12 cm^3
# of PLA (~15 g) against the steel bearings and axle (~120 g) in the hub. It puts
# the knuckle's centre of mass 3 mm from the wheel centre I; with the mass on the
# plate's centroid (27 mm from I) its weight's geometric stiffness lowered k_eq
# by 0.4 % (notes/validation-multibody.md).
HUB_MASS_FRACTION = 0.89
STRUT_BODY_RADIUS = 0.007
STRUT_ROD_RADIUS = 0.003
RAIL_RADIUS = 0.004  # 8 mm rods of the SCS8UU linear bearings (thesis 3.5.2)
RAIL_X = 0.030  # rails at x = +-30 mm
RAIL_Y = -0.045  # behind the chassis, inboard of D
RAIL_Z = (-0.100, 0.180)  # rail extent in world z


@dataclass(frozen=True)
class Part:
    """One visual part: its mesh in the body frame and the file it is written to.

    ``pieces`` optionally splits the part into (mesh, mass fraction) pieces of
    different densities for :func:`inertial` (for example the knuckle's light
    printed plate and its heavy hub with the bearings).
    """

    name: str
    mesh: trimesh.Trimesh
    filename: str
    pieces: tuple = ()


def _bar(p0, p1, width: float, thickness: float, x: float = 0.0) -> trimesh.Trimesh:
    """Box-section bar between two planar (y, z) points, centred at ``x`` [m]."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    box = trimesh.creation.box(extents=(width, length, thickness))
    ang = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    rot = trimesh.transformations.rotation_matrix(ang, (1.0, 0.0, 0.0))
    mid = 0.5 * (p0 + p1)
    rot[:3, 3] = (x, mid[0], mid[1])
    box.apply_transform(rot)
    return box


def _cylinder(radius: float, length: float, axis: str, centre=(0.0, 0.0, 0.0),
              sections: int = SECTIONS) -> trimesh.Trimesh:
    """Cylinder of ``radius`` and ``length`` along world ``axis`` about ``centre`` [m]."""
    cyl = trimesh.creation.cylinder(radius=radius, height=length, sections=sections)
    if axis == "x":
        cyl.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (0, 1, 0)))
    elif axis == "y":
        cyl.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, (1, 0, 0)))
    cyl.apply_translation(centre)
    return cyl


def _prism(points_yz, x_extent: float) -> trimesh.Trimesh:
    """Convex prism through planar (y, z) points, ``x_extent`` thick along x [m]."""
    pts = np.asarray(points_yz, float)
    verts = np.vstack([np.column_stack([np.full(len(pts), s * x_extent / 2), pts])
                       for s in (-1.0, 1.0)])
    return trimesh.convex.convex_hull(verts)


def _join(meshes) -> trimesh.Trimesh:
    return trimesh.util.concatenate(list(meshes))


def _ring(points_yz, radius: float) -> np.ndarray:
    """Points around each (y, z) point on a circle of ``radius``, for rounded prisms."""
    out = []
    for p in points_yz:
        for k in range(16):
            t = 2 * math.pi * k / 16
            out.append((p[0] + radius * math.cos(t), p[1] + radius * math.sin(t)))
    return np.array(out)


@lru_cache(maxsize=16)
def config_parts(cfg: Configuration) -> dict[str, Part]:
    """Parts whose shape follows the configuration's hard points, in body frames.

    Cached per configuration: treat the returned meshes as read-only.

    Parameters
    ----------
    cfg : Configuration
        Geometry; parts are drawn at the static-equilibrium pose.

    Returns
    -------
    dict of Part
        ``chassis``, ``lower_arm``, ``upper_arm``, ``knuckle``, ``link``.
    """
    p = kin.points(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    tag = cfg.name.lower()
    w, t = ARM_SECTION

    # Chassis: an upright plate behind the pivots (x < 0) carrying D, C and G,
    # the link servo around G, and the bearing block that rides on the rails.
    yz = [(-0.050, -0.020), (0.020, -0.020), (0.020, 0.045), (p.G[0] + 0.012, 0.060),
          (p.G[0] + 0.012, p.G[1] + 0.012), (-0.050, p.G[1] + 0.012)]
    plate = _prism(yz, 0.004)
    plate.apply_translation((-0.014, 0.0, 0.0))
    servo = trimesh.creation.box(extents=(0.020, 0.040, 0.020))  # MG996R body
    servo.apply_translation((-0.026, p.G[0] - 0.008, p.G[1]))
    bearing = trimesh.creation.box(extents=(0.090, 0.020, 0.030))  # SCS8UU pair
    bearing.apply_translation((0.0, RAIL_Y, 0.030))
    pins = [_cylinder(0.003, 0.020, "x", (-0.004, q[0], q[1])) for q in (p.D, p.C, p.G)]
    chassis = _join([plate, servo, bearing, *pins])

    # Lower arm D-A with the strut lug down to E (origin at D).
    a = cfg.alpha_la_eq
    j = cfg.dj * np.array([math.cos(a), -math.sin(a)])  # foot of E on the arm
    lower = _join([_bar(p.D, p.A, w, t), _bar(j, p.E, 0.006, 0.004)])
    # Upper arm C-B as a fork (two bars at x = +-7 mm): the strut passes between them.
    c0 = p.C
    upper = _join([_bar(p.C - c0, p.B - c0, 0.004, t, x=s * 0.007) for s in (-1.0, 1.0)])
    # Knuckle: rounded plate through A, B and the wheel centre I (origin at A), and
    # the hub (bearing housing, two bearings, axle stub) on the axle at I.
    a0 = p.A
    plate_k = _prism(_ring([p.A - a0, p.B - a0, p.I - a0], 0.005), 0.010)
    hub = _cylinder(HUB_RADIUS, HUB_LENGTH, "y")
    hub.apply_transform(trimesh.transformations.rotation_matrix(p.theta, (1.0, 0.0, 0.0)))
    hub.apply_translation((0.0, *(p.I - a0)))
    knuckle = _join([plate_k, hub])
    # Single link G-F (origin at G).
    link = _bar(np.zeros(2), p.F - p.G, 0.005, 0.004, x=0.0)
    link = _join([link, _cylinder(0.0035, 0.008, "x", (0.0, 0.0, 0.0))])

    meshes = {"chassis": chassis, "lower_arm": lower, "upper_arm": upper,
              "knuckle": knuckle, "link": link}
    parts = {k: Part(k, m, f"{tag}_{k}.stl") for k, m in meshes.items()}
    parts["knuckle"] = Part("knuckle", knuckle, f"{tag}_knuckle.stl",
                            pieces=((plate_k, 1.0 - HUB_MASS_FRACTION), (hub, HUB_MASS_FRACTION)))
    return parts


@lru_cache(maxsize=1)
def common_parts() -> dict[str, Part]:
    """Parts shared by both configurations, in their body frames (cached, read-only).

    Returns
    -------
    dict of Part
        ``wheel`` (tyre and rim, axle along y), ``cam`` (eccentric disc, rotation
        axis along y at the origin, geometric centre at +x by the eccentricity),
        ``post`` (plate, top face at z = 0, and its rod), ``rails`` (base and the
        two rods, world frame), ``strut_body`` and ``strut_rod`` (along +z from the
        origin, for drawing the strut as a telescope between E and F).
    """
    wheel = _join([_cylinder(TYRE_RADIUS, TYRE_WIDTH, "y"),
                   _cylinder(0.006, TYRE_WIDTH + 0.006, "y")])
    cam = cam_part(CAM_ECCENTRICITY).mesh
    px, py, pz = POST_PLATE
    plate = trimesh.creation.box(extents=(px, py, pz))
    plate.apply_translation((0.0, 0.0, -pz / 2))
    rod = _cylinder(0.005, 0.060, "z", (0.0, 0.0, -pz - 0.030))
    post = _join([plate, rod])
    z0, z1 = RAIL_Z
    rails = [_cylinder(RAIL_RADIUS, z1 - z0, "z", (s * RAIL_X, RAIL_Y, 0.5 * (z0 + z1)))
             for s in (-1.0, 1.0)]
    base = trimesh.creation.box(extents=(0.140, 0.300, 0.010))
    base.apply_translation((0.0, 0.060, z0 - 0.005))
    rails_mesh = _join([*rails, base])
    strut_body = _cylinder(STRUT_BODY_RADIUS, 0.045, "z", (0.0, 0.0, 0.0225))
    strut_rod = _cylinder(STRUT_ROD_RADIUS, 0.050, "z", (0.0, 0.0, 0.025))
    meshes = {"wheel": wheel, "cam": cam, "post": post, "rails": rails_mesh,
              "strut_body": strut_body, "strut_rod": strut_rod}
    return {k: Part(k, m, f"{k}.stl") for k, m in meshes.items()}


@lru_cache(maxsize=8)
def cam_part(eccentricity: float = CAM_ECCENTRICITY) -> Part:
    """The eccentric cam disc and its shaft: rotation axis along y at the origin, the
    disc's geometric centre at +x by ``eccentricity`` [m] (cached, read-only).

    The default is the committed ``meshes/cam.stl``; another eccentricity gives the
    mass and inertia of that cam (the rig uses them), drawn with the default file.
    """
    mesh = _join([_cylinder(CAM_RADIUS, CAM_WIDTH, "y", (eccentricity, 0.0, 0.0)),
                  _cylinder(0.003, CAM_WIDTH + 0.020, "y")])
    return Part("cam", mesh, "cam.stl")


def all_parts(cfg: Configuration) -> dict[str, Part]:
    """Configuration parts and shared parts together, keyed by part name."""
    return {**config_parts(cfg), **common_parts()}


def inertial(part: Part, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia of a part of given mass.

    Each piece (or the whole mesh, if the part has no pieces) has uniform
    density; overlapping primitives count twice (acceptable for the few joins
    used here).

    Parameters
    ----------
    part : Part
        The part in its body frame [m].
    mass : float
        Part mass [kg].

    Returns
    -------
    ipos : ndarray, shape (3,)
        Centre of mass in the body frame [m].
    fullinertia : ndarray, shape (6,)
        Inertia about the centre of mass, MuJoCo's order (Ixx, Iyy, Izz, Ixy,
        Ixz, Iyz) [kg m^2], rounded to 10 significant digits so that generated
        files do not depend on the last bits of the mesh integration.
    """
    pieces = part.pieces or ((part.mesh, 1.0),)
    masses = [mass * f for _, f in pieces]
    coms = [np.asarray(mesh.mass_properties.center_mass, float) for mesh, _ in pieces]
    c = sum(mi * ci for mi, ci in zip(masses, coms, strict=True)) / mass
    j = np.zeros((3, 3))
    for (mesh, _), mi, ci in zip(pieces, masses, coms, strict=True):
        props = mesh.mass_properties
        r = ci - c
        # Inertia about the piece's own centre, then the parallel-axis shift to c.
        j += np.asarray(props.inertia, float) * (mi / props.mass)
        j += mi * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    full = np.array([j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]])
    tiny = 1e-9 * float(np.max(np.abs(full[:3])))
    full[np.abs(full) < tiny] = 0.0
    c[np.abs(c) < 1e-12] = 0.0
    return _round_sig(c, 10), _round_sig(full, 10)


def _round_sig(x: np.ndarray, digits: int) -> np.ndarray:
    x = np.asarray(x, float)
    out = np.zeros_like(x)
    nz = x != 0
    mag = np.floor(np.log10(np.abs(x[nz])))
    out[nz] = np.round(x[nz] / 10**mag, digits - 1) * 10**mag
    return out


def write_meshes(cfg: Configuration, directory: Path, common: bool = True) -> list[Path]:
    """Write the configuration's parts (and the shared ones) as binary STL.

    Parameters
    ----------
    cfg : Configuration
    directory : Path
        Output directory (created if missing).
    common : bool
        Also write the shared parts.

    Returns
    -------
    list of Path
        Files written.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    parts = all_parts(cfg) if common else config_parts(cfg)
    out = []
    for part in parts.values():
        path = directory / part.filename
        path.write_bytes(part.mesh.export(file_type="stl"))
        out.append(path)
    return out
