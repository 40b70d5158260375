"""Scenario input: the limits a scenario file is held to and its reading.

The file is read and parsed by the package's one YAML reader (``savgs_rig.yaml_input``:
size cap before reading, regular files only, UTF-8, duplicate keys, alias and depth
limits); here its refusals become :class:`ScenarioError` naming the file. The
numeric limits the validation rules apply live here too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from savgs_rig.errors import ScenarioError
from savgs_rig.yaml_input import (  # noqa: F401 - the scenario's limits, re-exported
    LOAD_ERRORS,
    MAX_FILE_BYTES,
    MAX_SOURCE_CHARS,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    QUOTE_CHARS,
    load_yaml,
    quote,
    read_text,
    source_name,
    yaml_problem,
)
from savgs_rig.yaml_input import parse_yaml as _parse_yaml

MODELS = ("linear", "multibody")
ROAD_TYPES = ("bump", "highway", "sine", "iso8608", "profile")
CONTROLLER_TYPES = ("passive", "lqr", "lqr_filter_aware")
ACTUATORS = ("ideal", "servo_ideal", "dc_thesis", "dc_datasheet", "mg996r")
DEFAULT_CONTROL_DT_S = 1e-3  # 1 kHz unless the scenario says otherwise
MAX_NAME_CHARS = 120
MAX_SEED = 2**63 - 1         # numpy's PCG64 takes any int; 63 bits are plenty

# Physics steps a model is validated for [s].
# Multibody: notes/validation-multibody.md's timestep study covered 1e-4 .. 1e-3 s.
# Coarser than 1 ms the wishbone loop residual passes 1 um (1.5-1.7 um at 1 ms
# already, 1 ms keeps the 1 % agreement with the finer steps; coarser steps
# were not studied and fail). Finer than 1e-4 s nothing was validated (and a 6 s
# run would take over a million MuJoCo steps). The rig samples every
# MULTIBODY_SAMPLE_DT_S, so its step must divide that.
MULTIBODY_TIMESTEP_S = (1e-4, 1e-3)
MULTIBODY_SAMPLE_DT_S = 1e-3  # simulate_multibody's sample_dt, as runner runs the rig
# Linear: the ZOH discretisation is exact for any step, but the step is also the
# sample time of every signal, the control period's floor and (by default) the
# highway's hold time. 5 ms is a tenth of the period of the fastest mode of the
# shipped vehicle (wheel hop, 17-20 Hz): coarser, the trace cannot resolve wheel
# hop (rms and peaks of tyre deflection and body acceleration are undersampled).
LINEAR_MAX_TIMESTEP_S = 5e-3

MEMORY_CAP_BYTES = 2 * 1024**3  # per-step arrays of one run (memory_estimate_bytes)


def read_scenario_text(path: str | Path) -> str:
    """Read a scenario file as text.

    ScenarioError for a missing file, anything but a regular file (directory,
    FIFO, device, socket: named as such and never opened), a file larger than
    :data:`MAX_FILE_BYTES` (its size checked before reading), binary or non-UTF-8
    content.
    """
    return read_text(path, error=ScenarioError, kind="scenario file")


def parse_yaml(text: str, source: str) -> Any:
    """Parse scenario YAML; ScenarioError (naming the line) for anything refused."""
    return _parse_yaml(text, source, error=ScenarioError)
