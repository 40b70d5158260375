"""A sweep file: a base scenario, fixed overrides and axes over dotted scenario fields.

The file is data (YAML read through :mod:`savgs_rig.yaml_input`: size cap, duplicate
keys, alias limit) validated with pydantic as the scenario boundary does (strict,
frozen, no unknown key)::

    name: bandwidth-c1            # optional; default the file's stem
    base: ../highway-c1.yaml      # a scenario file, relative to this file
    set:                          # fixed overrides applied to every point
      controller.actuator: servo_ideal
    mode: grid                    # grid (every combination) or zip (axes in step)
    method: run                   # run: each point run as `savgs-rig run` does;
                                  # exact: linear highway LQR points by exact
                                  # statistics (studies/sweep/exact.py)
    axes:
      controller.cutoff_hz: {log: [0.1, 5, 25]}   # 25 log-spaced values
      controller.weights.r2: {lin: [1, 10, 10]}   # 10 linear values
      configuration: [C1, C2]                     # a list of values
    band: [vehicle.k_sus_N_per_m]   # optional: axes drawn as a spread, not as axes

``band`` names axes (grid mode only) whose values are a spread to be drawn as a band
around the nominal result rather than as axes of their own (the strut's measured
spread, say): the plots group the rows by the other axes and draw, for each group,
the minimum and maximum over the band axes, and the nominal curve from the rows whose
band values are all ``null`` (the field unset: the configuration's own value;
each band axis lists ``null``, or the file is refused).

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

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    field_validator,
    model_validator,
)

from savgs_rig.errors import SweepError
from savgs_rig.yaml_input import (
    parse_yaml,
    quote,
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


def _count(v: list) -> list:
    if not isinstance(v[2], int) or not 1 <= v[2] <= MAX_AXIS_VALUES:
        raise ValueError(f"n (the third entry) must be an integer 1..{MAX_AXIS_VALUES}, "
                         f"found {v[2]!r}")
    return v


class LinRange(_Strict):
    """``{lin: [lo, hi, n]}``: n linearly spaced values from lo to hi (both included)."""

    lin: list[Number] = Field(min_length=3, max_length=3)

    @field_validator("lin")
    @classmethod
    def _count(cls, v):
        return _count(v)

    def values(self) -> list:
        lo, hi, n = self.lin
        if n == 1:
            return [float(lo)]
        return [float(lo + (hi - lo) * i / (n - 1)) for i in range(n)]


class LogRange(_Strict):
    """``{log: [lo, hi, n]}``: n log-spaced values from lo to hi (both included, > 0)."""

    log: list[Number] = Field(min_length=3, max_length=3)

    @field_validator("log")
    @classmethod
    def _check(cls, v):
        _count(v)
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
    method: Literal["run", "exact"] = "run"
    axes: dict[str, Any] = Field(min_length=1)
    band: list[str] = Field(default_factory=list)

    @field_validator("axes")
    @classmethod
    def _axes(cls, v):
        return {key: _axis(key, spec) for key, spec in v.items()}

    @model_validator(mode="after")
    def _band(self):
        if not self.band:
            return self
        if self.mode != "grid":
            raise ValueError("band: needs mode grid (each group of the other axes spans "
                             "every combination of the band axes)")
        for key in self.band:
            if key not in self.axes:
                raise ValueError(f"band: {quote(key)} is not one of the axes "
                                 f"({', '.join(self.axes)})")
        if len(set(self.band)) != len(self.band):
            raise ValueError("band: an axis is named twice")
        if len(self.band) == len(self.axes):
            raise ValueError("band: every axis is a band axis; leave at least one to "
                             "draw the band over")
        for key in self.band:   # the nominal rows: every band axis unset
            spec = self.axes[key]
            if not (isinstance(spec, list) and None in spec):
                raise ValueError(f"band: axis {quote(key)} has no null value (the nominal "
                                 f"row: the field unset, the configuration's own value); "
                                 f"add null to its values")
        return self

    def axis_values(self) -> dict[str, list]:
        """Each axis's values, in the file's order."""
        return {k: (list(s) if isinstance(s, list) else s.values()) for k, s in self.axes.items()}


_AXIS_FORMS = "a list of values, {lin: [lo, hi, n]} or {log: [lo, hi, n]}"


def _axis(key: str, spec: Any) -> list | LinRange | LogRange:
    """One axis's values as given; ValueError naming ``axes.<key>``."""
    from pydantic import ValidationError

    where = f"axes.{key}"
    if not isinstance(key, str) or not key or not all(key.split(".")):
        raise ValueError(f"axes: {quote(key)} is not a dotted field name")
    if isinstance(spec, list):
        if not 1 <= len(spec) <= MAX_AXIS_VALUES:
            raise ValueError(f"{where}: 1..{MAX_AXIS_VALUES} values, found {len(spec)}")
        return list(spec)
    if isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in ("lin", "log"):
        model = LinRange if "lin" in spec else LogRange
        try:
            return model.model_validate(spec)
        except ValidationError as exc:
            e = exc.errors()[0]
            loc = ".".join(str(p) for p in e["loc"])
            return_msg = validation_message(e, f"{where}.{loc}")
            raise ValueError(return_msg + " (a range is [lo, hi, n])") from None
    raise ValueError(f"{where}: expected {_AXIS_FORMS}, found {quote(spec)}")


def _format_error(err: dict) -> str:
    loc = [str(p) for p in err["loc"]]
    if loc == ["axes"] and err["type"] == "value_error":
        return validation_message(err, "")  # the message names axes.<field>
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
    """False when ``path`` reads as a mapping without a top-level ``base`` (a scenario,
    say); True otherwise (a sweep file, or a file :func:`read_sweep_file` refuses
    with its own message)."""
    try:
        data = parse_yaml(read_text(path, error=SweepError, kind="file"), path,
                          error=SweepError)
    except SweepError:
        return True
    return not isinstance(data, dict) or "base" in data
