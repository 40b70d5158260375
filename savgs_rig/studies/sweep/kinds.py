"""Runs a sweep by name with its options (the CLI's entry to the three studies)."""

from __future__ import annotations

from pathlib import Path

from savgs_rig.errors import SweepError
from savgs_rig.studies.sweep.bandwidth import sweep_bandwidth
from savgs_rig.studies.sweep.geometry import sweep_geometry
from savgs_rig.studies.sweep.settings import KINDS
from savgs_rig.studies.sweep.weights import sweep_weights


def run_sweep(kind: str, scn, *, out_dir: str | Path | None = None, **options) -> dict:
    """Run sweep ``kind`` ("weights", "bandwidth" or "geometry") with its options."""
    import inspect

    fns = {"weights": sweep_weights, "bandwidth": sweep_bandwidth, "geometry": sweep_geometry}
    if kind not in fns:
        raise SweepError(f"kind: unknown sweep {kind!r}; valid: {', '.join(KINDS)}")
    params = inspect.signature(fns[kind]).parameters
    allowed = [n for n, p in params.items() if n not in ("scn", "out_dir")]
    for name in options:
        if name not in allowed:
            raise SweepError(f"{name}: not an option of the {kind} sweep; valid: "
                             f"{', '.join(allowed)}")
    for name, p in params.items():
        if p.default is inspect.Parameter.empty and name != "scn" and name not in options:
            raise SweepError(f"{name}: required by the {kind} sweep")
    return fns[kind](scn, out_dir=out_dir, **options)
