"""Time histories of a run folder (``savgs-rig run`` or ``compare``), from its recording.

A ``run`` folder (``summary.json`` naming ``recording.rrd``) gives its one run; a
``compare`` folder (``compare.json`` naming ``recording.rrd``, runs logged under
``passive/`` and ``active/``) gives both, passive drawn grey and dashed under the
active run (the thesis's Figures 4.9-4.12). Panels: body acceleration; body-to-wheel
travel y2 and strut deflection; tyre deflection y3; link angle (and its command);
link power. The passive run has no link, so the last two panels show the active run
only. The signals are read back from the recording
(:func:`savgs_rig.results.recording_reader.read_signals`), the samples the
summary's rms were computed from.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from savgs_rig.errors import UsageError
from savgs_rig.results.outputs import COMPARE, RECORDING, SUMMARY

#: panel -> ((signal, label, scale), ...), its unit.
PANELS = (
    ((("body_acc", "body acceleration", 1.0),), "m/s^2"),
    ((("susp_defl", "y2 body-to-wheel", 1e3), ("strut_defl", "strut", 1e3)), "mm"),
    ((("tyre_defl", "y3 tyre", 1e3),), "mm"),
    ((("link_angle", "link angle", 180.0 / np.pi),
      ("link_angle_cmd", "link angle command", 180.0 / np.pi)), "deg"),
    ((("link_power", "link power", 1.0),), "W"),
)


def run_kind(folder: Path) -> str | None:
    """``"compare"`` or ``"run"`` when that JSON in ``folder`` names its recording."""
    for name, kind in ((COMPARE, "compare"), (SUMMARY, "run")):
        p = folder / name
        if p.is_file():
            try:
                doc = json.loads(p.read_text())
            except (OSError, ValueError) as exc:
                raise UsageError(f"{p}: cannot read: {exc}") from None
            if isinstance(doc, dict) and doc.get("recording"):
                return kind
    return None


def has_summary(folder: Path) -> bool:
    return (folder / COMPARE).is_file() or (folder / SUMMARY).is_file()


def read_runs(folder: Path) -> tuple[str, dict[str, dict]]:
    """The folder's kind and its runs' signals: ``{run: {signal: (t [s], values)}}``."""
    from savgs_rig.results.recording_reader import read_signals

    kind = run_kind(folder)
    if kind is None:
        raise UsageError(f"{folder}: its {SUMMARY}/{COMPARE} names no {RECORDING} (written "
                         f"with --no-record?): time histories need the recording")
    prefixes = ("passive", "active") if kind == "compare" else ("",)
    runs = {}
    for p in prefixes:
        sig = read_signals(folder / RECORDING, p)
        runs[p or "run"] = {k: (t.astype(float) * 1e-9, np.asarray(v, dtype=float))
                            for k, (t, v) in sig.items()}
    return kind, runs


_STYLE = {"passive": {"color": "0.45", "ls": "--", "lw": 1.0},
          "active": {"lw": 1.2}, "run": {"lw": 1.2}}


def history_figure(runs: dict[str, dict], title: str) -> Figure:
    """The time histories of one run or of passive against active."""
    fig = Figure(figsize=(10, 11))
    axs = fig.subplots(len(PANELS), 1, sharex=True)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.05, top=0.95, hspace=0.12)
    for ax, (signals, unit) in zip(axs, PANELS, strict=True):
        drawn = False
        for run, sig in runs.items():
            for k, (key, label, scale) in enumerate(signals):
                if key not in sig:
                    continue
                t, v = sig[key]
                style = dict(_STYLE.get(run, {}))
                if run != "passive":
                    style["color"] = f"C{k}"
                    if key == "link_angle_cmd":
                        style.update(ls=":", lw=1.0)
                elif k:
                    style.update(ls=":", color="0.6")  # the panel's second passive signal
                name = label if len(runs) == 1 else f"{run}: {label}"
                ax.plot(t, v * scale, label=name, **style)
                drawn = True
        if drawn:
            ax.legend(fontsize=7, loc="upper right")
        else:
            ax.text(0.5, 0.5, "not recorded (a passive run has no link)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
        ax.set_ylabel(f"[{unit}]", fontsize=8)
        ax.axhline(0.0, color="k", lw=0.5)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=9)
    return fig
