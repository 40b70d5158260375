"""Scenario files: YAML, safely loaded, validated once with pydantic.

A scenario is data: it is read with ``yaml.safe_load`` and ``--set`` values are
parsed as YAML scalars, so nothing in a file or on the command line can make the
program run code. Errors name the file and the field path and, for closed sets,
list the valid choices.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .configuration import CONFIGURATIONS

MODELS = ("linear", "multibody")
ROAD_TYPES = ("bump", "highway", "sine")
CONTROLLER_TYPES = ("passive", "lqr", "lqr_filter_aware")
ACTUATORS = ("ideal", "servo", "dc_thesis", "dc_datasheet")
MAX_STEPS = 5e7  # physics steps in one run: about 0.4 GB of samples at most
DEFAULT_CONTROL_DT_S = 1e-3  # 1 kHz unless the scenario says otherwise


class ScenarioError(ValueError):
    """A scenario file or override is invalid; the message is one line."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BumpRoad(_Strict):
    """Eccentric-cam bump, thesis eq. 3.69-3.71.

    ``exciter: cam`` (the default) drives the rig's tyre with a physical cam of
    eccentricity ``h_cam_m`` turned along eq. 3.70 by ``theta_amp_rad``, ``f_r_hz``
    and ``start_periods``; both models then see that cam's exact profile
    (``roads.cam_road_height``), so ``h_e_m`` (eq. 3.69's term, a geometric term of
    the thesis's own cam) has no meaning there and is refused. ``exciter: post``
    drives both models with eq. 3.69 itself (``h_e_m`` default 0.15 mm). A cam the
    rig cannot have is refused: its eccentricity must stay inside the 36 mm disc,
    and the cam servo (MG996R, 6.16 rad/s no-load at 4.8 V) must be able to turn it
    at eq. 3.70's peak speed theta_amp_rad * 2 pi f_r_hz.
    """

    type: Literal["bump"]
    # Declared first so that the field checks below know the exciter.
    exciter: Literal["cam", "post"] = "cam"
    h_cam_m: float = Field(5e-3, gt=0)
    # None: 0.15 mm with the post exciter (eq. 3.69); must stay unset with the cam.
    h_e_m: float | None = Field(None, ge=0)
    f_r_hz: float = Field(1.984, gt=0)
    theta_amp_rad: float = Field(0.3708, gt=0, le=math.pi / 2, validate_default=True)
    start_periods: float = Field(6.0, ge=0)

    @field_validator("h_cam_m")
    @classmethod
    def _cam_eccentricity(cls, v, info):
        from .roads import CAM_RADIUS, TYRE_RADIUS

        if info.data.get("exciter") == "cam" and not v < CAM_RADIUS:
            raise ValueError(
                f"the cam exciter cannot make this road: a cam of {v * 1e3:g} mm "
                f"eccentricity does not fit the rig's {CAM_RADIUS * 1e3:g} mm cam disc (its "
                f"axis must lie inside the disc; tyre sphere {TYRE_RADIUS * 1e3:g} mm); "
                f"use h_cam_m < {CAM_RADIUS} m, or road.exciter=post for eq. 3.69 with any "
                f"height")
        return v

    @field_validator("h_e_m")
    @classmethod
    def _no_offset_on_the_cam(cls, v, info):
        if v is not None and info.data.get("exciter") == "cam":
            raise ValueError(
                "the cam exciter ignores it: a physical cam's road follows from its "
                "eccentricity h_cam_m and radii (the thesis's h_e is a geometric term of its "
                "own 5 mm cam, not a free offset); remove road.h_e_m, or set "
                "road.exciter=post to drive eq. 3.69 with it")
        return v

    @field_validator("theta_amp_rad")
    @classmethod
    def _cam_servo_speed(cls, v, info):
        from .actuators import MG996R_4V8

        f_r = info.data.get("f_r_hz")
        if info.data.get("exciter") == "cam" and f_r is not None:
            peak = v * 2.0 * math.pi * f_r
            limit = MG996R_4V8["no_load_speed"]
            if peak > limit:
                raise ValueError(
                    f"the cam servo cannot turn the cam that fast: eq. 3.70 peaks at "
                    f"theta_amp_rad * 2 pi f_r_hz = {peak:.3f} rad/s, above the MG996R's "
                    f"no-load {limit:.2f} rad/s (4.8 V); lower road.theta_amp_rad or "
                    f"road.f_r_hz, or use road.exciter=post")
        return v


class HighwayRoad(_Strict):
    """White-noise road velocity of intensity V = 2 pi eps_f v (eq. 3.66)."""

    type: Literal["highway"]
    eps_f_m: float = Field(4.9e-6, gt=0)
    speed_m_s: float = Field(25.0, gt=0)
    # Hold time of the noise samples [s]; None: the physics timestep. Fixing it makes
    # the road (and the rig's lift-off) independent of the step size.
    sample_dt_s: float | None = Field(None, gt=0)
    exciter: Literal["post"] = "post"


class SineRoad(_Strict):
    """Sinusoidal road height."""

    type: Literal["sine"]
    amplitude_m: float = Field(1e-3, gt=0)
    frequency_hz: float = Field(2.0, gt=0)
    exciter: Literal["post"] = "post"


RoadSpec = Annotated[BumpRoad | HighwayRoad | SineRoad, Field(discriminator="type")]


class Weights(_Strict):
    """LQR output weights of J = E[r1 y1^2 + r2 y2^2 + r3 y3^2] (eq. 3.48)."""

    r1: float = Field(ge=0)
    r2: float = Field(ge=0)
    r3: float = Field(ge=0)


class ControllerSpec(_Strict):
    type: Literal["passive", "lqr", "lqr_filter_aware"] = "passive"
    weights: Weights = Weights(r1=1.0, r2=1.0, r3=1.0)
    # Extra weight on the body velocity, as a fraction of trace(Q): moves the
    # cost's invariant zero at s = 0 into the left half plane (SPEC section 4).
    regularisation: float = Field(1e-6, ge=0)
    # Filter-aware design only (synthesis.filter_aware_lqr): weight on the link
    # angle deviation q_a [1/rad^2] and on the link speed command r_v [s^2/rad^2];
    # None takes the design's defaults (r2 Gamma^2 and r1 (c_eq Gamma/m_s)^2).
    link_stroke_weight: float | None = Field(None, gt=0)
    command_weight: float | None = Field(None, gt=0)
    cutoff_hz: float = Field(0.7, gt=0)
    link_range_deg: tuple[float, float] = (20.0, 160.0)
    actuator: Literal["ideal", "servo", "dc_thesis", "dc_datasheet"] = "servo"
    control_dt_s: float | None = Field(None, gt=0)
    # Limit on the SAVGS block's link speed command [rad/s]; None: the actuator's
    # no-load speed (no limit for the ideal actuator).
    command_speed_limit_rad_s: float | None = Field(None, gt=0)

    @field_validator("link_range_deg")
    @classmethod
    def _range(cls, v):
        lo, hi = v
        if not (0.0 <= lo < hi <= 180.0):
            raise ValueError(f"must satisfy 0 <= low < high <= 180 deg, got [{lo}, {hi}]")
        return v


class VehicleOverrides(_Strict):
    """Optional overrides of Table 3.1 values (SI units)."""

    m_s_kg: float | None = Field(None, gt=0)
    m_u_kg: float | None = Field(None, gt=0)
    k_sus_N_per_m: float | None = Field(None, gt=0)
    c_sus_Ns_per_m: float | None = Field(None, ge=0)
    k_t_N_per_m: float | None = Field(None, gt=0)
    c_t_Ns_per_m: float | None = Field(None, ge=0)


class Scenario(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    configuration: Literal["C1", "C2"]
    model: Literal["linear", "multibody"] = "linear"
    duration_s: float = Field(gt=0)
    timestep_s: float = Field(gt=0)
    seed: int = Field(0, ge=0)
    road: RoadSpec
    controller: ControllerSpec = ControllerSpec()
    vehicle: VehicleOverrides = VehicleOverrides()
    k_eq_form: Literal["simple", "full"] = "simple"

    @model_validator(mode="after")
    def _times(self):
        if self.timestep_s > self.duration_s:
            raise ValueError(f"timestep_s: must not exceed duration_s ({self.timestep_s} > "
                             f"{self.duration_s})")
        steps = self.duration_s / self.timestep_s
        if steps > MAX_STEPS:
            raise ValueError(f"timestep_s: {steps:.3g} steps for duration_s {self.duration_s} "
                             f"exceed the {MAX_STEPS:.0e} a run may take")
        cdt = self.controller.control_dt_s
        if cdt is not None:
            ratio = cdt / self.timestep_s
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ValueError(f"controller.control_dt_s: must be a whole multiple of "
                                 f"timestep_s ({cdt} / {self.timestep_s} = {ratio:.6g})")
        return self

    @property
    def control_dt(self) -> float:
        """Control period [s]: controller.control_dt_s, else the whole multiple of the
        step nearest 1 ms (every step if the step is longer)."""
        if self.controller.control_dt_s is not None:
            return self.controller.control_dt_s
        return max(1, round(DEFAULT_CONTROL_DT_S / self.timestep_s)) * self.timestep_s


_CHOICES = {
    ("configuration",): tuple(CONFIGURATIONS),
    ("model",): MODELS,
    ("road", "type"): ROAD_TYPES,
    ("controller", "type"): CONTROLLER_TYPES,
    ("controller", "actuator"): ACTUATORS,
}


def _loc_path(loc) -> str:
    # Drop the discriminator tag pydantic inserts ("road.bump.h_cam_m" -> "road.h_cam_m").
    parts = [str(p) for p in loc if str(p) not in ROAD_TYPES or p == loc[0]]
    return ".".join(parts)


def _format_error(err: dict) -> str:
    loc = tuple(err["loc"])
    path = _loc_path(loc)
    typ = err["type"]
    key = tuple(p for p in loc if p not in ROAD_TYPES)
    if typ in ("literal_error", "union_tag_invalid", "union_tag_not_found") or key in _CHOICES:
        if typ == "union_tag_not_found":
            return f"{path}.type: missing; valid: {', '.join(ROAD_TYPES)}"
        choices = _CHOICES.get(key) or _CHOICES.get(key + ("type",))
        if choices is not None and typ != "missing":
            got = err.get("input")
            if typ == "union_tag_invalid":
                got = err.get("ctx", {}).get("tag", got)
                path = f"{path}.type"
            return f"{path}: unknown value {got!r}; valid: {', '.join(choices)}"
    if typ == "extra_forbidden":
        return f"{path}: unknown field"
    if typ == "missing":
        return f"{path}: required field missing"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if not path:  # model-level check: the message names its fields
        return msg
    return f"{path}: {msg} (got {err.get('input')!r})" if "input" in err and typ != \
        "value_error" else f"{path}: {msg}"


def validate_scenario(data: Any, source: str) -> Scenario:
    """Validate raw data into a :class:`Scenario`; ScenarioError names ``source``."""
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise ScenarioError(f"{source}: expected a mapping of scenario fields, found {kind}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        more = len(exc.errors()) - 1
        tail = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
        raise ScenarioError(f"{source}: {_format_error(first)}{tail}") from None


def read_scenario_text(path: str | Path) -> str:
    """Read a scenario file as text; ScenarioError for missing or binary files."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    raw = p.read_bytes()
    if b"\x00" in raw:
        raise ScenarioError(f"{path}: not a text file (binary content)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") \
            from None


def parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError(f"{source}: malformed YAML{where}: {problem}") from None


def apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    """Apply dotted ``KEY=VALUE`` overrides; values are parsed as YAML scalars."""
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE (file {source})")
        key, _, text = item.partition("=")
        parts = key.strip().split(".")
        if not all(parts):
            raise ScenarioError(f"--set {item!r}: empty field name (file {source})")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or "not a YAML value"
            raise ScenarioError(f"--set {item!r}: value is not plain YAML data ({problem}) "
                                f"(file {source})") from None
        _check_path(parts, item, source)
        node = data
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ScenarioError(f"--set {item!r}: {p} is not a mapping (file {source})")
            node = nxt
        node[parts[-1]] = value
    return data


def _check_path(parts: list[str], item: str, source: str) -> None:
    """Reject an override whose dotted path names no scenario field."""
    model: Any = Scenario
    for i, p in enumerate(parts):
        if model is None:
            break
        fields = _known_fields(model)
        if p not in fields:
            where = ".".join(parts[: i + 1])
            raise ScenarioError(f"--set {item!r}: unknown field {where} (file {source}); "
                                f"valid here: {', '.join(sorted(fields))}")
        model = _sub_model(model, p)


def _known_fields(model) -> set[str]:
    if isinstance(model, tuple):  # union of road models
        out: set[str] = set()
        for m in model:
            out |= set(m.model_fields)
        return out
    return set(model.model_fields)


def _sub_model(model, name):
    if isinstance(model, tuple):
        return None
    if model is Scenario and name == "road":
        return (BumpRoad, HighwayRoad, SineRoad)
    ann = model.model_fields[name].annotation
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    return None


def load_scenario(path: str | Path, overrides: list[str] | None = None
                  ) -> tuple[Scenario, str, dict]:
    """Load, override and validate a scenario file.

    Returns the scenario, the file's text and the effective raw data (after
    overrides) for logging.
    """
    source = str(path)
    text = read_scenario_text(path)
    data = parse_yaml(text, source)
    if not isinstance(data, dict):
        validate_scenario(data, source)  # raises with the right message
    overrides = list(overrides or [])
    data = apply_overrides(data, overrides, source)
    try:
        return validate_scenario(data, source), text, data
    except ScenarioError as exc:
        # Say when the offending field came from the command line.
        msg = str(exc)[len(source) + 2:]
        for item in overrides:
            key = item.partition("=")[0].strip()
            if msg.startswith(key + ":") or msg.startswith(key + "."):
                raise ScenarioError(f"--set {item!r}: {msg} (file {source})") from None
        raise




def with_overrides(scn: Scenario, overrides: dict) -> Scenario:
    """A copy of ``scn`` with dotted-path fields replaced, validated again."""
    data = scn.model_dump()
    for key, value in overrides.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = value
    return Scenario.model_validate(data)
