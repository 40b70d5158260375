"""The vehicle file's fields: one corner in the thesis's units, validated strictly.

A vehicle file (``savgs_rig/vehicle/data/c1.yaml`` is the model) is YAML read by
``savgs_rig.yaml_input`` (size cap before reading, duplicate keys, alias limit) and
validated here: every field required, no other key, numbers finite (no bool or
string for a number; an int is fine), lengths and masses positive. Units are in the
keys (``ad_mm``, ``theta_f_deg``, ``m_s_kg``, ``k_sus_N_per_m``); the conversion to
SI is ``configuration.from_vehicle_data``. A bad file is a
:class:`~savgs_rig.errors.VehicleFileError` whose one line names the file and the
field.

Imports only ``errors`` and ``yaml_input``: ``configuration`` builds the shipped
C1 and C2 from their files through :func:`read_vehicle_data`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from savgs_rig.errors import VehicleFileError
from savgs_rig.yaml_input import (
    parse_yaml,
    read_text,
    validate_mapping,
    validation_message,
)

KIND = "vehicle file"
MAX_NAME_CHARS = 40  # a vehicle's name (it names the rig's MJCF files too)

_Length = Field(gt=0)

#: The geometry fields (SPEC section 2's hard points, the link's length, minimal-state
#: and nominal angles): the vehicle file's field -> the ``Configuration`` field it
#: becomes. A scenario overrides them as ``vehicle.geometry.<file field>`` (same units,
#: same rules: the whole corner revalidated by :class:`VehicleData` and
#: ``files.geometry_problem``); ``savgs-rig sweep SCENARIO geometry`` names them by
#: their ``Configuration`` field, in SI.
GEOMETRY_FIELDS = {
    "l_sl_mm": "l_sl", "alpha_sl_min_deg": "alpha_sl_min", "dg_y_mm": "dg_y",
    "dg_z_mm": "dg_z", "bc_mm": "bc", "ad_mm": "ad", "ab_mm": "ab", "theta_f_deg": "theta_f",
    "dj_mm": "dj", "ej_mm": "ej", "ai_y_mm": "ai_y", "ai_z_mm": "ai_z", "cd_y_mm": "cd_y",
    "cd_z_mm": "cd_z", "nominal_link_deg": "nominal_link",
}


def check_link_range_deg(v: tuple[float, float]) -> tuple[float, float]:
    """A link range [deg from the minimal state]: 0 <= low < high <= 180 (SPEC section 4's
    cases are 20-160 and 0-180); ValueError otherwise. Vehicle files and scenarios share it."""
    lo, hi = v
    if not (0.0 <= lo < hi <= 180.0):
        raise ValueError(f"must satisfy 0 <= low < high <= 180 deg, got [{lo:g}, {hi:g}]")
    return v


class VehicleData(BaseModel):
    """The fields of a vehicle file, in the file's units (mm, deg, kg, N/m, N s/m)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    name: str = Field(min_length=1, max_length=MAX_NAME_CHARS)
    # Geometry (SPEC section 2): planar y-z, origin at D, y outboard, z up.
    ad_mm: float = _Length
    bc_mm: float = _Length
    ab_mm: float = _Length
    theta_f_deg: float
    dj_mm: float = _Length
    ej_mm: float
    ai_y_mm: float
    ai_z_mm: float
    alpha_sl_min_deg: float
    alpha_la_eq_deg: float
    alpha_la_static_deg: float
    alpha_la_max_defl_deg: float
    cd_y_mm: float
    cd_z_mm: float
    dg_y_mm: float
    dg_z_mm: float
    l_sl_mm: float = _Length
    # Masses, strut, tyre (Table 3.1).
    m_s_kg: float = Field(gt=0)
    m_u_kg: float = Field(gt=0)
    k_sus_N_per_m: float = Field(gt=0)
    c_sus_Ns_per_m: float = Field(ge=0)
    k_t_N_per_m: float = Field(gt=0)
    c_t_Ns_per_m: float = Field(ge=0)
    l_sd0_mm: float = _Length
    # Single link (section 3.1.1, SPEC section 4) and constraints (SPEC section 5).
    nominal_link_deg: float = Field(gt=0, lt=180)
    link_range_case1_deg: tuple[float, float]
    link_range_case2_deg: tuple[float, float]
    y2_max_mm: float = _Length
    y3_max_mm: float = _Length

    @field_validator("name")
    @classmethod
    def _name(cls, v: str):
        # The name becomes part of file names (savgs_rig_<name>.xml).
        if not all(c.isascii() and (c.isalnum() or c in "-_.") for c in v):
            raise ValueError("use letters, digits, '-', '_' and '.' only")
        return v

    @field_validator("link_range_case1_deg", "link_range_case2_deg", mode="before")
    @classmethod
    def _pair(cls, v):
        # YAML gives a list; strict mode takes only a tuple (the items stay strict).
        return tuple(v) if isinstance(v, list) else v

    @field_validator("link_range_case1_deg", "link_range_case2_deg")
    @classmethod
    def _range(cls, v):
        return check_link_range_deg(v)

    @model_validator(mode="after")
    def _nominal_inside_the_ranges(self):
        for fld in ("link_range_case1_deg", "link_range_case2_deg"):
            lo, hi = getattr(self, fld)
            if not lo <= self.nominal_link_deg <= hi:
                raise ValueError(f"{fld}: [{lo:g}, {hi:g}] must contain nominal_link_deg "
                                 f"{self.nominal_link_deg:g}")
        if not self.alpha_la_max_defl_deg < self.alpha_la_eq_deg:
            raise ValueError(f"alpha_la_max_defl_deg: must be below alpha_la_eq_deg "
                             f"({self.alpha_la_max_defl_deg:g} >= {self.alpha_la_eq_deg:g}; "
                             f"the arm's angle is clockwise positive, compression negative)")
        return self


def _format_error(err: dict) -> str:
    return validation_message(err, ".".join(str(p) for p in err["loc"]))


def validate_vehicle_data(data: Any, source: str | Path) -> VehicleData:
    """Validate raw data into :class:`VehicleData`; VehicleFileError names ``source``."""
    return validate_mapping(VehicleData, data, source, error=VehicleFileError, what="vehicle",
                            format_error=_format_error)


def read_vehicle_data(path: str | Path) -> tuple[VehicleData, str]:
    """Read and validate a vehicle file: its fields and the SHA-256 of its bytes."""
    text = read_text(path, error=VehicleFileError, kind=KIND)
    data = parse_yaml(text, path, error=VehicleFileError)
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return validate_vehicle_data(data, path), sha
