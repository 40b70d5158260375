"""A user's vehicle: a vehicle file loaded, converted to SI and its geometry checked.

``configuration`` names a vehicle as ``C1``, ``C2`` (the shipped files) or a path to
a vehicle file of the same form (``vehicle/data/c1.yaml`` is the model; fields in
``vehicle.schema``). :func:`load_vehicle_file` reads it through the one loader
(``schema.read_vehicle_data``: size cap, duplicate keys, aliases, strict finite
numbers, no unknown key), converts it with ``configuration.from_vehicle_data`` and
checks that the wishbone loop closes over the lower arm's travel (the end stops of
``kinematics.end_stops`` and the equilibrium and "static" angles), so a corner that
cannot be assembled is refused when it is loaded, naming the lengths, instead of
failing when a model is built. Every refusal is a
:class:`~savgs_rig.errors.VehicleFileError`: exit status 2, one line naming the file
and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from savgs_rig.errors import GeometryError, VehicleFileError
from savgs_rig.vehicle import kinematics
from savgs_rig.vehicle.configuration import (
    SHIPPED,
    Configuration,
    from_vehicle_data,
    get_configuration,
)
from savgs_rig.vehicle.schema import GEOMETRY_FIELDS, VehicleData, read_vehicle_data
from savgs_rig.yaml_input import source_name, validation_message

#: Suffixes that make a ``configuration`` value a path (as does a path separator).
VEHICLE_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class VehicleFile:
    """A loaded vehicle file: its configuration (SI), the path it was read from
    (as given), the SHA-256 of its bytes and its validated fields."""

    configuration: Configuration
    path: str
    sha256: str
    data: VehicleData | None = None  # its fields as read (the file's units)


def is_vehicle_path(value: str) -> bool:
    """Whether a ``configuration`` value names a file (not ``C1``/``C2``)."""
    return value.lower().endswith(VEHICLE_SUFFIXES) or "/" in value or "\\" in value


#: Points of the link range the stroke's monotonicity is checked at (1 deg apart over
#: SPEC section 4's case 1, 20-160 deg).
STROKE_CHECK_POINTS = 141


def _stroke_rises(cfg: Configuration) -> None:
    """GeometryError unless Gamma = d(z_s - z_a)/dd > 0 over the link's case-1 range
    at the equilibrium arm angle: the stroke rises monotonically, so the SAVGS block
    and the MPC can invert it (a link that turns the strut past its lever's dead centre
    inside the range makes one stroke two link angles)."""
    lo, hi = cfg.link_range_case1
    d = np.linspace(lo, hi, STROKE_CHECK_POINTS)
    g = np.asarray(kinematics.gamma(cfg, cfg.alpha_la_eq, d), dtype=float)
    bad = ~(np.isfinite(g) & (g > 0.0))
    if bad.any():
        at = float(d[np.argmax(bad)])
        raise GeometryError(f"the actuator stroke is not monotonic over link_range_case1_deg "
                            f"[{math.degrees(lo):g}, {math.degrees(hi):g}]: Gamma "
                            f"{float(g[np.argmax(bad)]):.3g} m/rad at {math.degrees(at):.4g} "
                            f"deg (the link passes its lever's dead centre)")


def geometry_problem(cfg: Configuration) -> tuple[str, str] | None:
    """(the fields at fault, what is wrong) unless the wishbone loop closes at the
    equilibrium and "static" angles and at both ends of the lower arm's travel
    (:func:`kinematics.end_stops`), the arm has a static equilibrium with the link at
    its minimal state (the kinematics report solves it) and the link's stroke rises
    over its case-1 range; None for a corner that can be built."""
    checks = (("ab_mm, bc_mm (alpha_la_eq_deg)",
               lambda: kinematics.knuckle_angle(cfg, cfg.alpha_la_eq)),
              ("ab_mm, bc_mm (alpha_la_static_deg)",
               lambda: kinematics.knuckle_angle(cfg, cfg.alpha_la_static)),
              ("ab_mm, bc_mm (alpha_la_max_defl_deg)", lambda: kinematics.end_stops(cfg)),
              ("l_sl_mm, dj_mm, ej_mm (the link's minimal state)",
               lambda: kinematics.equilibrium_arm_angle(cfg, 0.0)),
              ("l_sl_mm, alpha_sl_min_deg, dg_y_mm, dg_z_mm (the link's stroke)",
               lambda: _stroke_rises(cfg)))
    for where, check in checks:
        try:
            check()
        except GeometryError as exc:
            return where, str(exc).removeprefix(f"{cfg.name}: ")
    return None


def check_geometry(cfg: Configuration, source: str | Path) -> None:
    """VehicleFileError naming the file, the field and the lengths for a corner
    :func:`geometry_problem` finds fault with."""
    problem = geometry_problem(cfg)
    if problem is not None:
        raise VehicleFileError(f"{source_name(source)}: {problem[0]}: {problem[1]}")


def vehicle_with_geometry(data: VehicleData, changes: dict[str, float],
                          prefix: str) -> Configuration:
    """The corner of ``data`` with geometry fields replaced, checked as a vehicle file.

    ``changes`` maps vehicle-file fields (:data:`schema.GEOMETRY_FIELDS`, the file's
    units) to values; the whole corner is revalidated by the schema's rules
    (:class:`VehicleData`: positive lengths, the nominal link inside both link ranges)
    and :func:`geometry_problem`, so an override is refused exactly where a vehicle
    file with that value would be.

    Raises
    ------
    ValueError
        One line starting ``<prefix><field>:`` (the changed field at fault; every
        changed field when the fault is the corner's as a whole).
    """
    unknown = sorted(set(changes) - set(GEOMETRY_FIELDS))
    if unknown:
        raise ValueError(f"{prefix}{unknown[0]}: not a geometry field; valid: "
                         f"{', '.join(GEOMETRY_FIELDS)}")
    names = ", ".join(prefix + k for k in changes)
    try:
        new = VehicleData.model_validate({**data.model_dump(), **changes})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        if loc in changes:
            raise ValueError(validation_message(err, prefix + loc)) from None
        raise ValueError(f"{names}: the vehicle's {validation_message(err, loc)}") from None
    cfg = from_vehicle_data(new)
    problem = geometry_problem(cfg)
    if problem is not None:
        raise ValueError(f"{names}: {problem[1]} ({problem[0]})")
    return cfg


def load_vehicle_file(path: str | Path) -> VehicleFile:
    """Read, validate and geometry-check a vehicle file (VehicleFileError if bad)."""
    data, sha = read_vehicle_data(path)
    cfg = from_vehicle_data(data)
    check_geometry(cfg, path)
    return VehicleFile(configuration=cfg, path=str(path), sha256=sha, data=data)


def resolve_configuration(value: str) -> Configuration:
    """The configuration a ``configuration`` value names: ``C1``, ``C2`` or a path to
    a vehicle file (relative to the working directory). VehicleFileError for a bad
    file or an unknown name."""
    if is_vehicle_path(value):
        return load_vehicle_file(value).configuration
    try:
        return get_configuration(value)
    except ValueError:
        raise VehicleFileError(f"unknown configuration {value!r}; valid: "
                               f"{', '.join(SHIPPED)} or a path to a vehicle file "
                               f"({', '.join(VEHICLE_SUFFIXES)})") from None
