"""What every sweep shares: its constants, the checked inputs and the scenario's setting.

:func:`parse_values` and :func:`checked_axis` turn a command-line string or a list
into a checked 1-d array (a :class:`~savgs_rig.errors.SweepError` names the option);
:func:`sweep_context` derives a :class:`SweepContext` once from the scenario (road,
design, cut-off, weights, the MG996R's limits, the link range, the timing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from savgs_rig.errors import SweepError
from savgs_rig.model.roads import WhiteNoiseHighway
from savgs_rig.model.savgs_filter import DEFAULT_ZETA
from savgs_rig.vehicle.configuration import Configuration
from savgs_rig.vehicle.schema import GEOMETRY_FIELDS as VEHICLE_GEOMETRY_FIELDS

SCHEMA = "savgs-rig.sweep/1"
KINDS = ("weights", "bandwidth", "geometry")
WEIGHT_NAMES = ("r1", "r2", "r3")
DESIGNS = ("lqr", "lqr_filter_aware")

#: Geometry fields a sweep may vary, with their unit (SI, as in Configuration): the
#: vehicle file's geometry fields (``vehicle.schema.GEOMETRY_FIELDS``; a sweep file
#: varies them as ``vehicle.geometry.<file field>`` in the file's mm and deg).
GEOMETRY_FIELDS = {cfg_field: "rad" if file_field.endswith("_deg") else "m"
                   for file_field, cfg_field in VEHICLE_GEOMETRY_FIELDS.items()}

#: Default bandwidth sweep (SPEC section 7: f_c 0.1..5 Hz).
DEFAULT_CUTOFFS_HZ = (0.1, 5.0, 25)
#: Default carpets (SPEC section 7): (fixed weight, value, axes and their ranges).
DEFAULT_CARPETS = {
    "highway": {"fixed": ("r1", 1.0), "x": ("r2", 1e-2, 1e14, 33), "y": ("r3", 1e-2, 1e14, 33)},
    "bump": {"fixed": ("r2", 1.0), "x": ("r1", 1e-10, 1e-3, 29), "y": ("r3", 10.0, 1e6, 26)},
}
MAX_AXIS_POINTS = 200
MAX_GEOMETRY_POINTS = 200
DESIGN_CHUNK = 2500  # designs per batched solve (memory: the Kronecker Lyapunov form is n^4)

# Performance outputs compared with passive (PC, eq. 3.67).
PC_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl")
RMS_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed")
OUTPUT_UNITS = {"body_acc": "m/s^2", "strut_defl": "m", "susp_defl": "m", "tyre_defl": "m",
                "control_u": "m/s", "link_speed": "rad/s"}


# --- argument checking --------------------------------------------------------------

def parse_values(text: str, name: str, *, log: bool = True) -> np.ndarray:
    """Sweep values from a command-line string.

    ``"a,b,c"`` is a list; ``"lo:hi:n"`` n points from lo to hi, log-spaced when
    ``log`` (the default for weights and cut-offs) else linear; a fourth field
    ``:log`` or ``:lin`` chooses explicitly.

    Raises
    ------
    SweepError
        Naming ``name`` and what was expected.
    """
    s = str(text).strip()
    if not s:
        raise SweepError(f"{name}: expected 'a,b,c' or 'lo:hi:n[:log|lin]', found an empty value")
    if ":" in s:
        parts = s.split(":")
        if len(parts) not in (3, 4):
            raise SweepError(f"{name}: expected 'lo:hi:n[:log|lin]', found {s!r}")
        if len(parts) == 4:
            if parts[3] not in ("log", "lin"):
                raise SweepError(f"{name}: spacing must be 'log' or 'lin', found {parts[3]!r}")
            log = parts[3] == "log"
        try:
            lo, hi = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise SweepError(f"{name}: expected numbers in 'lo:hi:n', found {s!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SweepError(f"{name}: range ends must be finite, found {s!r}")
        if n < 1:
            raise SweepError(f"{name}: need n >= 1 points, found {n}")
        if log:
            if not (lo > 0 and hi > 0):
                raise SweepError(f"{name}: a log range needs lo, hi > 0, found {s!r} "
                                 f"(add ':lin' for a linear range)")
            return np.logspace(math.log10(lo), math.log10(hi), n)
        return np.linspace(lo, hi, n)
    try:
        return np.array([float(v) for v in s.split(",")])
    except ValueError:
        raise SweepError(f"{name}: expected comma-separated numbers, found {s!r}") from None


def checked_axis(values, name: str, *, positive: bool, limit: int = MAX_AXIS_POINTS,
                 minimum: float | None = None) -> np.ndarray:
    if isinstance(values, str):
        values = parse_values(values, name)
    try:
        v = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise SweepError(f"{name}: expected a list of numbers, found {values!r}") from None
    if v.ndim != 1 or v.size == 0:
        raise SweepError(f"{name}: expected a non-empty 1-d list of numbers, found shape "
                         f"{v.shape}")
    if v.size > limit:
        raise SweepError(f"{name}: at most {limit} values, found {v.size}")
    if not np.all(np.isfinite(v)):
        raise SweepError(f"{name}: values must be finite, found {v[~np.isfinite(v)][0]}")
    if positive and np.any(v <= 0):
        raise SweepError(f"{name}: values must be > 0, found {v[v <= 0][0]:g}")
    if minimum is not None and np.any(v < minimum):
        raise SweepError(f"{name}: values must be >= {minimum:g}, found {v[v < minimum][0]:g}")
    return v


# --- the scenario's setting -----------------------------------------------------------

@dataclass(frozen=True)
class SweepContext:
    """Everything a sweep derives once from the scenario."""

    scn: object
    cfg: Configuration
    road_type: str
    road: object
    V: float | None         # highway intensity [m^2/s]
    design: str
    cutoff_hz: float
    zeta: float
    weights: tuple[float, float, float]
    regularisation: float
    link_stroke_weight: float | None
    command_weight: float | None
    max_speed: float        # link actuator's no-load speed [rad/s]
    max_torque: float       # its stall torque [N m]
    link_range: tuple[float, float]
    duration: float
    dt: float
    other_config: str | None  # the other shipped configuration; None for a vehicle file


def sweep_context(scn, design: str | None) -> SweepContext:
    from savgs_rig.control.link_drive import make_actuator
    from savgs_rig.runner import configuration_for, road_for

    road_type = scn.road.type
    if road_type not in ("highway", "bump"):
        raise SweepError(f"road.type: sweeps support 'highway' (exact statistics) and 'bump' "
                         f"(simulated), found {road_type!r}")
    c = scn.controller
    if design is None:
        design = c.type if c.type in DESIGNS else "lqr"
    if design not in DESIGNS:
        raise SweepError(f"design: unknown value {design!r}; valid: {', '.join(DESIGNS)}")
    road = road_for(scn)
    V = road.intensity if isinstance(road, WhiteNoiseHighway) else None
    # The scenario's actuator's limits (the ideal actuator has none: inf).
    link_range = tuple(math.radians(v) for v in c.link_range_deg)
    lim = getattr(make_actuator(c.actuator, math.pi / 2, link_range,
                                ideal_speed_limit=c.ideal_speed_limit_rad_s), "limits", None)
    return SweepContext(
        scn=scn, cfg=configuration_for(scn), road_type=road_type, road=road, V=V,
        design=design, cutoff_hz=float(c.cutoff_hz), zeta=DEFAULT_ZETA,
        weights=(c.weights.r1, c.weights.r2, c.weights.r3),
        regularisation=float(c.regularisation), link_stroke_weight=c.link_stroke_weight,
        command_weight=c.command_weight,
        max_speed=math.inf if lim is None else float(lim.max_speed),
        max_torque=math.inf if lim is None else float(lim.max_torque),
        link_range=link_range,
        duration=float(scn.duration_s), dt=float(scn.timestep_s),
        other_config={"C1": "C2", "C2": "C1"}.get(scn.configuration))


def other_configuration(ctx: SweepContext) -> Configuration:
    """The other shipped configuration with the scenario's mass, strut and tyre
    overrides but its own geometry: ``vehicle.geometry`` names one corner's hard
    points (in the geometry study, as in ``sweep SCENARIO geometry``, the reference
    is the other corner as shipped)."""
    from savgs_rig.runner import configuration_for
    from savgs_rig.scenario.models import VehicleGeometry

    vehicle = ctx.scn.vehicle.model_copy(update={"geometry": VehicleGeometry()})
    return configuration_for(ctx.scn.model_copy(update={"configuration": ctx.other_config,
                                                        "vehicle": vehicle}))
