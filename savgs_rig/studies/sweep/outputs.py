"""A sweep's files: sweep.json, sweep.csv and the PNGs, moved in only when all exist."""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from pathlib import Path

from savgs_rig.studies.sweep.plots import PLOT_FILES, write_plots
from savgs_rig.studies.sweep.table import csv_value


def _write_csv(path: Path, columns: list[str], points: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for p in points:
            w.writerow([csv_value(p.get(c)) for c in columns])


def write_outputs(result: dict, out_dir: str | Path, plots: bool = True) -> list[Path]:
    """Write sweep.json, sweep.csv and the PNGs of ``result`` into ``out_dir``.

    Everything is written into a temporary directory beside ``out_dir`` first and
    moved in file by file (``os.replace``) only when all files exist, so an error
    leaves no half-written output. ``result["files"]`` is set to the names.
    """
    from savgs_rig.results.outputs import write_json_atomic

    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = ["sweep.json", "sweep.csv"]
    if plots:
        names += PLOT_FILES[result["kind"]]
    result["files"] = names
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    try:
        _write_csv(tmp / "sweep.csv", result["columns"], result["points"])
        if plots:
            write_plots(result, tmp)
        write_json_atomic(tmp / "sweep.json", result)
        missing = [n for n in names if not (tmp / n).is_file()]
        if missing:
            raise RuntimeError(f"sweep output incomplete: {', '.join(missing)} not written")
        out.mkdir(parents=True, exist_ok=True)
        for n in names[1:] + names[:1]:  # sweep.json last: its presence means complete
            os.replace(tmp / n, out / n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / n for n in names]
