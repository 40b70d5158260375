"""The scenario's messages: one line naming the file and the field.

A pydantic error becomes ``FILE: FIELD: what is wrong (got VALUE)`` (values cut to
:data:`~savgs_rig.yaml_input.QUOTE_CHARS`; closed sets list their valid choices);
:func:`validate_scenario` raises it as a :class:`ScenarioError`.
"""

from __future__ import annotations

from typing import Any

from savgs_rig.errors import ScenarioError
from savgs_rig.scenario.models import CONFIGURATION_CHOICES, Scenario
from savgs_rig.scenario.reading import (
    ACTUATORS,
    CONTROLLER_TYPES,
    MODELS,
    QUOTE_CHARS,
    ROAD_TYPES,
    quote,
)
from savgs_rig.yaml_input import validate_mapping, validation_message

_CHOICES = {
    ("configuration",): CONFIGURATION_CHOICES,
    ("model",): MODELS,
    ("road", "type"): ROAD_TYPES,
    ("controller", "type"): CONTROLLER_TYPES,
    ("controller", "actuator"): ACTUATORS,
}


def _part(p) -> str:
    s = str(p) if not isinstance(p, str) else p
    return s if len(s) <= QUOTE_CHARS else s[: QUOTE_CHARS - 3] + "..."


def _loc_path(loc) -> str:
    # Drop the discriminator tag pydantic inserts ("road.bump.h_cam_m" -> "road.h_cam_m").
    parts = [_part(p) for i, p in enumerate(loc) if i == 0 or p not in ROAD_TYPES]
    return ".".join(parts)


def _format_error(err: dict) -> str:
    loc = tuple(err["loc"])
    path = _loc_path(loc)
    typ = err["type"]
    key = tuple(p for p in loc if p not in ROAD_TYPES)
    renamed = key == ("controller", "actuator") and typ == "value_error"  # servo -> servo_ideal
    if typ in ("literal_error", "union_tag_invalid", "union_tag_not_found") or \
            (key in _CHOICES and not renamed):
        if typ == "union_tag_not_found":
            return f"{path}.type: missing; valid: {', '.join(ROAD_TYPES)}"
        choices = _CHOICES.get(key) or _CHOICES.get(key + ("type",))
        if choices is not None and typ != "missing":
            got = err.get("input")
            if typ == "union_tag_invalid":
                got = err.get("ctx", {}).get("tag", got)
                path = f"{path}.type"
            return f"{path}: unknown value {quote(got)}; valid: {', '.join(choices)}"
    return validation_message(err, path)


def validate_scenario(data: Any, source: str) -> Scenario:
    """Validate raw data into a :class:`Scenario`; ScenarioError names ``source``."""
    return validate_mapping(Scenario, data, source, error=ScenarioError, what="scenario",
                            format_error=_format_error)
