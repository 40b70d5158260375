"""``savgs-rig plot RESULTS_DIR|RUN_DIR [--out DIR]``: which figures a folder gives, written.

* a sweep's folder (``results.csv`` + ``sweep.json``): the figures of
  :func:`savgs_rig.studies.plot.sweep.sweep_figures` (curves or ``bandwidth.png``,
  ``carpet.png``, for 3 or 4 axes also ``carpet_tyre_defl.png``, ``constraints.png``;
  a plot it skips is named in one line on stderr);
* a ``run`` or ``compare`` folder (``summary.json`` or ``compare.json`` naming its
  ``recording.rrd``): ``history.png`` (:mod:`.history`);
* anything else (no such folder, neither a table nor a summary): exit 2, one line.

The PNGs go into the input folder (or ``--out``), written as one set through
:func:`savgs_rig.results.outputs.write_files_atomic` under the folder's lock, so a
plot never lands half-written nor beside a sweep that is rewriting its table.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

from savgs_rig.errors import UsageError
from savgs_rig.results.outputs import FolderLock, check_folder, write_files_atomic

#: the file names of a sweep's plots (a sweep removes those it does not write).
SWEEP_PLOT_NAMES = ("curves.png", "bandwidth.png", "sensitivity.png", "carpet.png",
                    "carpet_tyre_defl.png", "constraints.png")
#: every file name ``plot`` may write.
PLOT_NAMES = (*SWEEP_PLOT_NAMES, "history.png")
PNG_DPI = 90


def png_bytes(fig, dpi: int = PNG_DPI) -> bytes:
    """A figure rendered by the Agg canvas as PNG bytes (headless; no pyplot state),
    at ``dpi`` dots per inch."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def sweep_plot_blobs(csv_data: str, manifest: dict) -> tuple[dict[str, bytes], str | None]:
    """A sweep's PNGs (by name) from its table's text and manifest, and a note naming
    what was not drawn (``sweep_figures``)."""
    from savgs_rig.studies.plot.sweep import sweep_figures
    from savgs_rig.studies.plot.table import table_from_text

    figs, note = sweep_figures(table_from_text(csv_data, manifest))
    return {name: png_bytes(f) for name, f in figs.items()}, note


def folder_figures(folder: Path) -> tuple[dict, str | None]:
    """The figures (by file name) of an input folder and a note; UsageError if none apply."""
    from savgs_rig.studies.plot import history
    from savgs_rig.studies.plot.table import is_sweep_folder, read_sweep_table

    if not folder.is_dir():
        raise UsageError(f"{folder}: no such directory")
    if is_sweep_folder(folder):
        from savgs_rig.studies.plot.sweep import sweep_figures

        return sweep_figures(read_sweep_table(folder))
    if history.has_summary(folder):
        kind, runs = history.read_runs(folder)
        title = f"{folder.name}: " + ("passive (dashed grey) against active"
                                      if kind == "compare" else "time histories")
        return {"history.png": history.history_figure(runs, title)}, None
    raise UsageError(f"{folder}: neither a sweep's results.csv + sweep.json nor a "
                     f"summary.json/compare.json: nothing to plot")


def plot_folder(folder: str | Path, out: str | Path | None = None) -> tuple[list[Path], str | None]:
    """Write the PNGs of ``folder`` into ``out`` (default the folder); paths and a note."""
    folder = Path(folder)
    figs, note = folder_figures(folder)
    target = check_folder(out if out is not None else folder, tuple(figs),
                          what="--out" if out is not None else "")
    blobs = {name: png_bytes(f) for name, f in figs.items()}
    if not blobs:
        return [], note
    target.mkdir(parents=True, exist_ok=True)
    with FolderLock(target):
        return write_files_atomic(target, blobs), note


def add_arguments(p) -> None:
    p.add_argument("folder", help="a sweep's output folder (results.csv + sweep.json) or a "
                   "run/compare folder (summary.json or compare.json + recording.rrd)")
    p.add_argument("--out", help="write the PNGs here (default: into the folder itself)")


def command(args) -> int:
    written, note = plot_folder(args.folder, args.out)
    if note:
        print(f"savgs-rig plot: {note}", file=sys.stderr)
    if written:
        print("wrote " + ", ".join(str(p) for p in written))
    return 0
