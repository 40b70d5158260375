"""Scenario files: YAML, safely loaded, validated once with pydantic.

A scenario is data: it is read with a restricted ``yaml.SafeLoader``
(``savgs_rig.yaml_input``) and ``--set`` values are parsed as YAML scalars the same
way, so nothing in a file or on the command line can make the program run code.

The boundary: every bad input becomes a :class:`ScenarioError` whose message is
one line of at most :data:`~savgs_rig.errors.MAX_MESSAGE_CHARS` characters naming
the file and the field (values quoted in it are cut to :data:`QUOTE_CHARS`); closed
sets list their valid choices. Refused, besides wrong fields and values:

* files that are not regular files (directories, FIFOs, devices: never opened),
  larger than :data:`MAX_FILE_BYTES` (checked before reading), binary, not UTF-8;
* YAML with duplicate keys, nested deeper than :data:`MAX_YAML_DEPTH`, or whose
  aliases expand past :data:`MAX_YAML_NODES` nodes (the "billion laughs");
* non-finite numbers, bools or strings where numbers belong (strict types; an
  int is fine for a float), seeds outside 0..2^63-1;
* a ``configuration`` that is neither ``C1``/``C2`` nor a valid vehicle file
  (``savgs_rig.vehicle.files``: its fields, and a wishbone loop that closes);
* physics steps outside the range a model is validated for, control periods and
  road sample times that do not fit the step or the run, link ranges without the
  nominal link angle, settings the chosen design or model ignores, and runs whose
  per-step arrays would need more than :data:`MEMORY_CAP_BYTES`
  (:func:`memory_estimate_bytes`).

Modules, by concern: ``reading`` (limits, file reading), ``models`` (the pydantic
models), ``rules`` (checks across fields), ``messages`` (one-line errors),
``memory`` (the memory estimate), ``overrides`` (loading, ``--set``, derived
scenarios). Owns the boundary; may import every layer below ``runner``.
"""

from savgs_rig.errors import ScenarioError
from savgs_rig.scenario.memory import memory_breakdown, memory_estimate_bytes
from savgs_rig.scenario.messages import validate_scenario
from savgs_rig.scenario.models import (
    CONFIGURATION_CHOICES,
    BumpRoad,
    ControllerSpec,
    FrictionSpec,
    HighwayRoad,
    Iso8608Road,
    ProfileRoad,
    Scenario,
    SensorsSpec,
    ServoSpec,
    SineRoad,
    VehicleGeometry,
    VehicleOverrides,
    Weights,
)
from savgs_rig.scenario.overrides import apply_overrides, load_scenario, with_overrides
from savgs_rig.scenario.reading import (
    ACTUATORS,
    CONTROLLER_TYPES,
    DEFAULT_CONTROL_DT_S,
    LINEAR_MAX_TIMESTEP_S,
    MAX_FILE_BYTES,
    MAX_NAME_CHARS,
    MAX_SEED,
    MAX_SOURCE_CHARS,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    MEMORY_CAP_BYTES,
    MODELS,
    MULTIBODY_SAMPLE_DT_S,
    MULTIBODY_TIMESTEP_S,
    QUOTE_CHARS,
    ROAD_TYPES,
    parse_yaml,
    read_scenario_text,
)
from savgs_rig.scenario.rules import (
    IGNORED_BY_DESIGN,
    SERVO_FIELDS_USED,
    refuse_comfort_scale,
)

__all__ = [
    "refuse_comfort_scale",
    "ACTUATORS", "CONFIGURATION_CHOICES", "CONTROLLER_TYPES", "DEFAULT_CONTROL_DT_S",
    "IGNORED_BY_DESIGN", "SERVO_FIELDS_USED", "LINEAR_MAX_TIMESTEP_S", "MAX_FILE_BYTES",
    "MAX_NAME_CHARS",
    "MAX_SEED", "MAX_SOURCE_CHARS", "MAX_YAML_DEPTH", "MAX_YAML_NODES", "MEMORY_CAP_BYTES",
    "MODELS", "MULTIBODY_SAMPLE_DT_S", "MULTIBODY_TIMESTEP_S", "QUOTE_CHARS", "ROAD_TYPES",
    "BumpRoad", "ControllerSpec", "HighwayRoad", "Iso8608Road", "ProfileRoad", "Scenario",
    "ScenarioError",
    "SensorsSpec", "ServoSpec",
    "SineRoad",
    "FrictionSpec", "VehicleGeometry", "VehicleOverrides", "Weights", "apply_overrides",
    "load_scenario",
    "memory_breakdown",
    "memory_estimate_bytes", "parse_yaml", "read_scenario_text", "validate_scenario",
    "with_overrides",
]
