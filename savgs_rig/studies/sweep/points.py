"""A sweep file's points: the axes expanded (grid or zip), each a validated scenario.

Each point is its base scenario with the file's ``set:`` and the point's axis values
applied through the one override implementation (:func:`savgs_rig.scenario.load_scenario`,
as ``--set KEY=VALUE``: a value is written as JSON, a subset of YAML, so the type read
back is the type written) and validated at the boundary like any run. Every point is
resolved before the sweep starts; a bad one is a :class:`~savgs_rig.errors.SweepError`
naming the sweep file, the axis (or ``set`` entry) and the value.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path

from savgs_rig.errors import ScenarioError, SweepError
from savgs_rig.scenario import Scenario, load_scenario
from savgs_rig.scenario.overrides import read_base
from savgs_rig.studies.sweep.sweep_file import MAX_POINTS, SweepFile
from savgs_rig.yaml_input import quote, source_name


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, the axis values and the resolved scenario."""

    index: int
    params: dict
    scenario: Scenario


def override(key: str, value) -> str:
    """``KEY=VALUE`` for :func:`load_scenario`, the value as JSON (read back exactly)."""
    return f"{key}={json.dumps(value, allow_nan=False)}"


def expand(sf: SweepFile, source: str | Path) -> list[dict]:
    """The axis values of every point, in order (grid: the last axis fastest)."""
    src = source_name(source)
    axes = sf.axis_values()
    names = list(axes)
    if sf.mode == "zip":
        lengths = {k: len(v) for k, v in axes.items()}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{k} {n}" for k, n in lengths.items())
            raise SweepError(f"{src}: axes: mode zip needs axes of equal length, found {shown}")
        combos = list(zip(*axes.values(), strict=True))
    else:
        n = 1
        for v in axes.values():
            n *= len(v)
        if n > MAX_POINTS:
            raise SweepError(f"{src}: axes: the grid has {n} points, more than {MAX_POINTS}")
        combos = list(itertools.product(*axes.values()))
    return [dict(zip(names, c, strict=True)) for c in combos]


def resolve(sf: SweepFile, base: Path, source: str | Path) -> list[Point]:
    """Every point as a validated scenario; SweepError on the first bad one."""
    src = source_name(source)
    try:
        parsed = read_base(base)
    except ScenarioError as exc:
        raise SweepError(f"{src}: base: {exc}") from None
    fixed = []
    for key, value in sf.set.items():
        fixed.append(_checked_override(f"set.{key}", key, value, src))
    _load(base, parsed, fixed, src,
          lambda msg: _blame_set(sf, src, msg) or f"{src}: set: {msg}")
    points = []
    for i, params in enumerate(expand(sf, source)):
        items = fixed + [_checked_override(f"axes.{k}", k, v, src) for k, v in params.items()]

        def blame(msg, params=params, i=i):
            for k, v in params.items():
                if msg.startswith(f"--set {quote(override(k, v))}"):
                    return (f"{src}: axes.{k} = {quote(v)} (point {i}): "
                            f"{msg.split(': ', 1)[1]}")
            found = _blame_set(sf, src, msg, f" (point {i})")
            if found:
                return found
            shown = ", ".join(f"{k} = {quote(v)}" for k, v in params.items())
            return f"{src}: axes ({shown}; point {i}): {msg}"

        scn = _load(base, parsed, items, src, blame)
        points.append(Point(index=i, params=params, scenario=scn))
    return points


def _blame_set(sf: SweepFile, src: str, msg: str, where: str = "") -> str | None:
    """The message naming the ``set:`` entry ``msg`` (a load_scenario error) is about."""
    for k, v in sf.set.items():
        if msg.startswith(f"--set {quote(override(k, v))}"):
            return f"{src}: set.{k} = {quote(v)}{where}: {msg.split(': ', 1)[1]}"
    return None


def _checked_override(where: str, key: str, value, src: str) -> str:
    try:
        return override(key, value)
    except (TypeError, ValueError):
        raise SweepError(f"{src}: {where}: value {quote(value)} is not plain data") from None


def _load(base: Path, parsed: tuple, items: list[str], src: str, blame) -> Scenario:
    try:
        scn, _, _ = load_scenario(base, items, base=parsed)
    except ScenarioError as exc:
        msg = str(exc)
        head = source_name(base) + ": "
        if msg.startswith(head):
            msg = msg[len(head):]
        raise SweepError(blame(msg)) from None
    return scn
