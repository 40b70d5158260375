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

from dataclasses import dataclass
from pathlib import Path

from savgs_rig.errors import GeometryError, VehicleFileError
from savgs_rig.vehicle import kinematics
from savgs_rig.vehicle.configuration import (
    SHIPPED,
    Configuration,
    from_vehicle_data,
    get_configuration,
)
from savgs_rig.vehicle.schema import read_vehicle_data
from savgs_rig.yaml_input import source_name

#: Suffixes that make a ``configuration`` value a path (as does a path separator).
VEHICLE_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class VehicleFile:
    """A loaded vehicle file: its configuration (SI), the path it was read from
    (as given) and the SHA-256 of its bytes."""

    configuration: Configuration
    path: str
    sha256: str


def is_vehicle_path(value: str) -> bool:
    """Whether a ``configuration`` value names a file (not ``C1``/``C2``)."""
    return value.lower().endswith(VEHICLE_SUFFIXES) or "/" in value or "\\" in value


def check_geometry(cfg: Configuration, source: str | Path) -> None:
    """VehicleFileError (naming the file, the field and the lengths) unless the
    wishbone loop closes at the equilibrium and "static" angles and at both ends of
    the lower arm's travel (:func:`kinematics.end_stops`), and the arm has a static
    equilibrium with the link at its minimal state (the kinematics report solves it)."""
    checks = (("alpha_la_eq_deg", lambda: kinematics.knuckle_angle(cfg, cfg.alpha_la_eq)),
              ("alpha_la_static_deg",
               lambda: kinematics.knuckle_angle(cfg, cfg.alpha_la_static)),
              ("alpha_la_max_defl_deg", lambda: kinematics.end_stops(cfg)),
              ("l_sl_mm, dj_mm, ej_mm (the link's minimal state)",
               lambda: kinematics.equilibrium_arm_angle(cfg, 0.0)))
    for field, check in checks:
        try:
            check()
        except GeometryError as exc:
            msg = str(exc).removeprefix(f"{cfg.name}: ")
            where = field if field.startswith("l_sl") else f"ab_mm, bc_mm ({field})"
            raise VehicleFileError(f"{source_name(source)}: {where}: {msg}") from None


def load_vehicle_file(path: str | Path) -> VehicleFile:
    """Read, validate and geometry-check a vehicle file (VehicleFileError if bad)."""
    data, sha = read_vehicle_data(path)
    cfg = from_vehicle_data(data)
    check_geometry(cfg, path)
    return VehicleFile(configuration=cfg, path=str(path), sha256=sha)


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
