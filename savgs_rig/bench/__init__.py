"""`savgs-rig bench`: speed benchmarks, each measured as ratios within one run.

These machines are shared and noisy, so nothing here is a pass/fail test: each
benchmark returns its timings and the ratios the issues set targets for.

Layer: above ``studies`` and ``runner``; imports nothing above it (the CLI imports it).
"""

from __future__ import annotations

import importlib
import json

BENCHMARKS = {
    "linear": "savgs_rig.bench.linear",
    "multibody": "savgs_rig.bench.multibody",
    "active": "savgs_rig.bench.active",
    "recording": "savgs_rig.bench.recording",
    "sweep": "savgs_rig.bench.sweep",
    "mpc": "savgs_rig.bench.mpc",
}


def run(names: list[str]) -> dict:
    from savgs_rig.errors import UsageError

    if names == ["all"]:
        names = list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise UsageError(f"bench: unknown benchmark {unknown[0]!r}; valid: "
                         f"{', '.join(BENCHMARKS)}, all")
    out = {}
    for name in names:
        mod = importlib.import_module(BENCHMARKS[name])
        try:
            out[name] = mod.run_benchmark(verbose=False)
        except TypeError:
            out[name] = mod.run_benchmark()
    return out


def format_results(results: dict) -> str:
    lines = []
    for name, res in results.items():
        lines.append(f"[{name}]")
        for k, v in res.items():
            if isinstance(v, float):
                lines.append(f"  {k:<44}{v:.6g}")
            elif isinstance(v, (dict, list)):
                lines.append(f"  {k:<44}{json.dumps(v)[:200]}")
            else:
                lines.append(f"  {k:<44}{v}")
    return "\n".join(lines)
