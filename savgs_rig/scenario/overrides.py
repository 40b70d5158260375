"""Loading a scenario: the file, its ``--set`` overrides, derived scenarios.

:func:`load_scenario` reads the file (``reading``), applies dotted ``KEY=VALUE``
overrides parsed as YAML data (:func:`apply_overrides`: a path naming no field is
refused), resolves a vehicle file named by ``configuration`` (relative to the
scenario file; one set on the command line is relative to the working directory)
and validates the result (``messages.validate_scenario``). :func:`with_overrides`
derives a scenario from a validated one (studies, sweeps, tuning).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from savgs_rig.errors import ScenarioError
from savgs_rig.scenario.messages import _format_error, _part, validate_scenario
from savgs_rig.scenario.models import (
    BumpRoad,
    HighwayRoad,
    Iso8608Road,
    ProfileRoad,
    Scenario,
    SineRoad,
)
from savgs_rig.scenario.reading import (
    LOAD_ERRORS,
    load_yaml,
    parse_yaml,
    quote,
    read_scenario_text,
    source_name,
    yaml_problem,
)
from savgs_rig.scenario.rules import IGNORED_BY_DESIGN
from savgs_rig.vehicle.files import is_vehicle_path


def apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    """Apply dotted ``KEY=VALUE`` overrides; values are parsed as YAML data."""
    src = source_name(source)
    data = copy.deepcopy(data)
    for item in overrides:
        shown = quote(item)
        if "=" not in item:
            raise ScenarioError(f"{src}: --set {shown}: expected KEY=VALUE")
        key, _, text = item.partition("=")
        parts = key.strip().split(".")
        if not all(parts):
            raise ScenarioError(f"{src}: --set {shown}: empty field name")
        try:
            value = load_yaml(text) if text.strip() else ""
        except LOAD_ERRORS as exc:
            _, problem = yaml_problem(exc)
            raise ScenarioError(f"{src}: --set {shown}: value is not plain YAML data "
                                f"({problem})") from None
        _check_path(parts, shown, src)
        node = data
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ScenarioError(f"{src}: --set {shown}: {_part(p)} is not a mapping")
            node = nxt
        node[parts[-1]] = value
    return data


def _check_path(parts: list[str], shown: str, src: str) -> None:
    """Reject an override whose dotted path names no scenario field."""
    model: Any = Scenario
    for i, p in enumerate(parts):
        if model is None:
            break
        fields = _known_fields(model)
        if p not in fields:
            where = ".".join(_part(x) for x in parts[: i + 1])
            raise ScenarioError(f"{src}: --set {shown}: unknown field {where}; "
                                f"valid here: {', '.join(sorted(fields))}")
        model = _sub_model(model, p)


def _known_fields(model) -> set[str]:
    if isinstance(model, tuple):  # union of road models
        out: set[str] = set()
        for m in model:  # a field's YAML name (its alias, e.g. road.class) where it has one
            out |= {f.alias or name for name, f in m.model_fields.items()}
        return out
    return set(model.model_fields)


def _sub_model(model, name):
    if isinstance(model, tuple):
        return None
    if model is Scenario and name == "road":
        return (BumpRoad, HighwayRoad, SineRoad, Iso8608Road, ProfileRoad)
    ann = model.model_fields[name].annotation
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    return None


def read_base(path: str | Path) -> tuple[str, dict]:
    """A scenario file's text and its data before overrides (read and parsed once:
    a sweep passes it to :func:`load_scenario` for each of its points)."""
    source = str(path)
    text = read_scenario_text(path)
    data = parse_yaml(text, source)
    if not isinstance(data, dict):
        validate_scenario(data, source)  # raises with the right message
    return text, _road_file_relative_to(_vehicle_relative_to(data, Path(path).parent),
                                        Path(path).parent)


def load_scenario(path: str | Path, overrides: list[str] | None = None, *,
                  base: tuple[str, dict] | None = None) -> tuple[Scenario, str, dict]:
    """Load, override and validate a scenario file.

    Returns the scenario, the file's text and the effective raw data (after
    overrides) for logging. A vehicle file the file names (``configuration: PATH``)
    is taken relative to the scenario file's folder; one from ``--set
    configuration=PATH`` relative to the working directory. ``base``: the file's
    :func:`read_base`, when already read.
    """
    source = str(path)
    src = source_name(source)
    text, data = base if base is not None else read_base(path)
    overrides = list(overrides or [])
    data = apply_overrides(data, overrides, source)
    try:
        return validate_scenario(data, source), text, data
    except ScenarioError as exc:
        # Say when the offending field came from the command line.
        msg = str(exc)[len(src) + 2:]
        for item in reversed(overrides):
            key = item.partition("=")[0].strip()
            if msg.startswith(key + ":") or msg.startswith(key + "."):
                raise ScenarioError(f"{src}: --set {quote(item)}: {msg}") from None
        raise


def _vehicle_relative_to(data: dict, folder: Path) -> dict:
    """``data`` with a relative vehicle-file ``configuration`` joined to ``folder``
    (kept relative when the scenario's path is)."""
    value = data.get("configuration")
    if isinstance(value, str) and is_vehicle_path(value) and not Path(value).is_absolute():
        data = {**data, "configuration": str(folder / value)}
    return data


def _road_file_relative_to(data: dict, folder: Path) -> dict:
    """``data`` with a relative ``road.file`` (a profile road's CSV) joined to
    ``folder``, as :func:`_vehicle_relative_to` does for a vehicle file."""
    road = data.get("road")
    if isinstance(road, dict) and road.get("type") == "profile":
        value = road.get("file")
        if isinstance(value, str) and value and not Path(value).is_absolute():
            data = {**data, "road": {**road, "file": str(folder / value)}}
    return data


def with_overrides(scn: Scenario, overrides: dict) -> Scenario:
    """A copy of ``scn`` with dotted-path fields replaced, validated again.

    Fields the scenario left unset stay unset (so the checks on explicitly set
    fields judge the derived scenario by what its author wrote). A derived
    scenario drops the settings its new controller type or model ignores
    (:data:`IGNORED_BY_DESIGN`; ``k_eq_form`` for a passive multibody run) unless
    ``overrides`` sets them: the passive run compare derives from an active
    scenario, or a plant-LQR search started from a filter-aware file, is then
    valid and records only what it applies.
    """
    data = scn.model_dump(exclude_unset=True)
    for key, value in overrides.items():
        node, obj = data, scn
        parts = key.split(".")
        for p in parts[:-1]:
            obj = getattr(obj, p)
            if p not in node:  # an unset sub-model: start from its current values
                node[p] = obj.model_dump(exclude_unset=True)
            node = node[p]
        node[parts[-1]] = value
    c = data.get("controller", {})
    for fld in IGNORED_BY_DESIGN.get(c.get("type", "passive"), ()):
        if f"controller.{fld}" not in overrides:
            c.pop(fld, None)
    if data.get("model", "linear") == "multibody" and c.get("type", "passive") == "passive" \
            and "k_eq_form" not in overrides:
        data.pop("k_eq_form", None)
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"derived scenario {quote(scn.name)} ({quote(overrides)}): "
                            f"{_format_error(exc.errors()[0])}") from None
