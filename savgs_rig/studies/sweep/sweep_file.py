"""A sweep file: a base scenario, fixed overrides and axes over dotted scenario fields.

The file is data (YAML read through :mod:`savgs_rig.yaml_input`: size cap, duplicate
keys, alias limit) validated with pydantic as the scenario boundary does (strict,
frozen, no unknown key)::

    name: bandwidth-c1            # optional; default the file's stem
    base: ../highway-c1.yaml      # a scenario file, relative to this file
    set:                          # fixed overrides applied to every point
      controller.actuator: servo
    mode: grid                    # grid (every combination) or zip (axes in step)
    axes:
      controller.cutoff_hz: {log: [0.1, 5, 25]}   # 25 log-spaced values
      controller.weights.r2: {lin: [1, 10, 10]}   # 10 linear values
      configuration: [C1, C2]                     # a list of values

An axis is a dotted scenario field (as ``--set`` takes) and its values: a list, or
``{lin: [lo, hi, n]}`` / ``{log: [lo, hi, n]}`` (n points, both ends included; a log
range needs lo, hi > 0). Each point's values are applied with the one override
implementation (:func:`savgs_rig.scenario.load_scenario`); points are validated in
:mod:`~savgs_rig.studies.sweep.points`. Every error is a
:class:`~savgs_rig.errors.SweepError` naming the file and the field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, field_validator

from savgs_rig.errors import SweepError
from savgs_rig.yaml_input import (
    parse_yaml,
    read_text,
    source_name,
    validate_mapping,
    validation_message,
)

#: Most points one sweep file may expand to (a 50 x 50 carpet on two configurations
#: is 5000).
MAX_POINTS = 20_000
#: Most values of one axis.
MAX_AXIS_VALUES = 1_000

Number = StrictInt | StrictFloat


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class LinRange(_Strict):
    """``{lin: [lo, hi, n]}``: n linearly spaced values from lo to hi (both included)."""

    lin: tuple[Number, Number, StrictInt]

    @field_validator("lin")
    @classmethod
    def _count(cls, v):
        if not 1 <= v[2] <= MAX_AXIS_VALUES:
            raise ValueError(f"n must be 1..{MAX_AXIS_VALUES}, found {v[2]}")
        return v

    def values(self) -> list:
        lo, hi, n = self.lin
        if n == 1:
            return [float(lo)]
        return [float(lo + (hi - lo) * i / (n - 1)) for i in range(n)]


class LogRange(_Strict):
    """``{log: [lo, hi, n]}``: n log-spaced values from lo to hi (both included, > 0)."""

    log: tuple[Number, Number, StrictInt]

    @field_validator("log")
    @classmethod
    def _check(cls, v):
        if not 1 <= v[2] <= MAX_AXIS_VALUES:
            raise ValueError(f"n must be 1..{MAX_AXIS_VALUES}, found {v[2]}")
        if not (v[0] > 0 and v[1] > 0):
            raise ValueError(f"a log range needs lo, hi > 0, found {v[0]!r}, {v[1]!r}")
        return v

    def values(self) -> list:
        lo, hi, n = self.log
        if n == 1:
            return [float(lo)]
        a, b = math.log10(lo), math.log10(hi)
        # Ends exactly as written (10 ** log10(x) can be off by an ulp).
        return [float(lo)] + [float(10 ** (a + (b - a) * i / (n - 1)))
                              for i in range(1, n - 1)] + [float(hi)]


class SweepFile(_Strict):
    """The validated content of a sweep file (see the module's docstring)."""

    name: str | None = Field(None, min_length=1, max_length=80)
    description: str = ""
    base: str = Field(min_length=1)
    set: dict[str, Any] = Field(default_factory=dict)
    mode: Literal["grid", "zip"] = "grid"
    axes: dict[str, list[Any] | LinRange | LogRange] = Field(min_length=1)

    @field_validator("axes")
    @classmethod
    def _axes(cls, v):
        for key, spec in v.items():
            if not key or not all(key.split(".")):
                raise ValueError(f"axes: {key!r} is not a dotted field name")
            if isinstance(spec, list) and not 1 <= len(spec) <= MAX_AXIS_VALUES:
                raise ValueError(f"axes.{key}: 1..{MAX_AXIS_VALUES} values, found {len(spec)}")
        return v

    def axis_values(self) -> dict[str, list]:
        """Each axis's values, in the file's order."""
        return {k: (list(s) if isinstance(s, list) else s.values()) for k, s in self.axes.items()}


def _format_error(err: dict) -> str:
    loc = [str(p) for p in err["loc"]]
    # pydantic's union members ("list[any]", "LinRange") are not part of the field.
    if loc[:1] == ["axes"] and len(loc) > 2:
        loc = loc[:2] + [p for p in loc[3:] if not p.isdigit()]
        if err["type"] == "extra_forbidden" or err["type"] in ("list_type", "model_type"):
            return (f"{'.'.join(loc[:2])}: expected a list of values, {{lin: [lo, hi, n]}} "
                    f"or {{log: [lo, hi, n]}}")
    return validation_message(err, ".".join(loc))


def read_sweep_file(path: str | Path) -> tuple[SweepFile, Path]:
    """Read and validate a sweep file; returns it and the base scenario's path.

    Raises
    ------
    SweepError
        Naming the file and the field (or the line of bad YAML).
    """
    text = read_text(path, error=SweepError, kind="sweep file")
    data = parse_yaml(text, path, error=SweepError)
    sf = validate_mapping(SweepFile, data, path, error=SweepError, what="sweep file",
                          format_error=_format_error)
    base = Path(sf.base)
    if not base.is_absolute():
        base = Path(path).parent / base
    if not base.is_file():
        raise SweepError(f"{source_name(path)}: base: scenario file {sf.base!r} not found "
                         f"(relative to the sweep file)")
    return sf, base


def is_sweep_file(path: str | Path) -> bool:
    """Whether ``path`` reads as a mapping with a top-level ``base`` (a sweep file);
    False for anything else (a scenario, an unreadable file: the caller's loader
    then reports it)."""
    try:
        data = parse_yaml(read_text(path, error=SweepError, kind="file"), path,
                          error=SweepError)
    except SweepError:
        return False
    return isinstance(data, dict) and "base" in data
