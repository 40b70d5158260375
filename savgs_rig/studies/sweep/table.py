"""The results table of a sweep: one row per point, every summary metric a column.

:func:`flatten` turns a run's summary into ``section.key`` columns generically (a
metric added to the summary becomes a column without a change here); lists become
JSON text. Measured times (wall clock, real-time factor, build and settle times)
are left out: they depend on the machine and the executor, and the rows are
identical whichever executor ran them. :func:`write_table` writes ``results.csv``
(and ``results.parquet`` when pyarrow is installed) beside a ``sweep.json``
manifest, all into temporary files first and renamed in with SIGINT held, so an
interrupted sweep leaves no half-written table.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from savgs_rig.results.outputs import json_text, write_files_atomic

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
MANIFEST = "sweep.json"
TABLE_FILES = (RESULTS_CSV, RESULTS_PARQUET, MANIFEST)
#: Summary keys that are not results of the point (who ran it, when, where).
SKIPPED = ("schema", "scenario", "recording", "recording_sha256")
#: Last parts of measured-time keys (machine- and executor-dependent).
TIMING = ("build_s", "compile_s", "statics_s", "equilibrium_s", "settle_s", "realtime_factor")
#: The columns every row starts with; the axes follow as ``param.<field>``.
LEAD = ("point", "status", "error")


def _is_timing(key: str) -> bool:
    last = key.rsplit(".", 1)[-1]
    return "wall" in last or last in TIMING


def flatten(summary: dict) -> dict:
    """A summary (JSON data) as ``{dotted key: scalar}``; lists as JSON text."""
    out: dict = {}

    def walk(d: dict, prefix: str) -> None:
        for k, v in d.items():
            key = f"{prefix}{k}"
            if not prefix and k in SKIPPED:
                continue
            if isinstance(v, dict):
                walk(v, key + ".")
            elif _is_timing(key):
                continue
            elif isinstance(v, (list, tuple)):
                out[key] = json.dumps(v, allow_nan=False)
            else:
                out[key] = v
    walk(summary, "")
    return out


def param_column(axis: str) -> str:
    return f"param.{axis}"


def rows_of(points, results: dict[int, dict]) -> tuple[list[str], list[dict]]:
    """Columns and rows (in point order) of the points and their results."""
    rows, metric_cols = [], {}
    axis_cols = list(dict.fromkeys(param_column(k) for p in points for k in p.params))
    for p in points:
        r = results[p.index]
        row = {"point": p.index, "status": r["status"], "error": r["error"]}
        for k, v in p.params.items():
            row[param_column(k)] = json.dumps(v) if isinstance(v, (list, dict)) else v
        for k, v in r["metrics"].items():
            metric_cols.setdefault(k, None)
            row[k] = v
        rows.append(row)
    return [*LEAD, *axis_cols, *sorted(metric_cols)], rows


def csv_value(v) -> str:
    """One CSV cell: empty for None, true/false, floats exactly (repr), a sequence as
    its values joined by spaces. The one cell format of every sweep table (the
    engine's and ``outputs``' of the older kinds)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return " ".join(csv_value(x) for x in v)
    return str(v)


def csv_text(columns: list[str], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([csv_value(r.get(c)) for c in columns])
    return buf.getvalue()


def parquet_bytes(columns: list[str], rows: list[dict]) -> bytes | None:
    """The table as Parquet (None without pyarrow). A column of mixed types is text."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    arrays = {}
    for c in columns:
        vals = [r.get(c) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds <= {int, float} and kinds != {int} and kinds:
            vals = [None if v is None else float(v) for v in vals]
        elif len(kinds) > 1:
            vals = [None if v is None else csv_value(v) for v in vals]
        arrays[c] = pa.array(vals) if kinds else pa.array(vals, type=pa.null())
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), sink)
    return sink.getvalue().to_pybytes()


def write_table(out: Path, columns: list[str], rows: list[dict], manifest: dict,
                extra: dict[str, bytes] | None = None, stale: tuple[str, ...] = ()
                ) -> list[Path]:
    """Write results.csv, results.parquet (if pyarrow), ``extra`` and sweep.json into ``out``.

    All go through :func:`results.outputs.write_files_atomic`: written to unique
    temporary files in ``out`` first, renamed in with SIGINT held, sweep.json last
    (its presence means the table beside it is whole). ``extra`` are further files
    of the set (the plots, by name); ``stale`` names files of an earlier sweep to
    remove in the same step (plots this one does not write). Returns the paths written.
    """
    extra = dict(extra or {})
    blobs = {RESULTS_CSV: csv_text(columns, rows).encode()}
    pq_data = parquet_bytes(columns, rows)
    manifest = {**manifest, "files": [RESULTS_CSV] + ([RESULTS_PARQUET] if pq_data else [])
                + list(extra),
                "parquet": "written" if pq_data else "not written: pyarrow is not installed"}
    if pq_data is not None:
        blobs[RESULTS_PARQUET] = pq_data
    blobs.update(extra)
    blobs[MANIFEST] = (json_text(manifest) + "\n").encode()
    # The old manifest goes first: a table without its sweep.json is never taken as whole.
    remove = (MANIFEST, *(() if pq_data is not None else (RESULTS_PARQUET,)),
              *(n for n in stale if n not in blobs))
    return write_files_atomic(out, blobs, remove)
