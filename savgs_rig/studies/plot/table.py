"""A sweep's results table read back for plotting: axes, metrics, passive level, limits.

The table is ``results.csv`` (one row per point, ``param.<axis>`` columns, the
flattened summary: :mod:`savgs_rig.studies.sweep.table`) with its ``sweep.json``
manifest (the axes, their values and the mode). Two kinds of row carry the same
quantities under different columns: a simulated point's summary (``rms.body_acc``,
``constraints.susp_defl_max_m``, ...) and a ``method: exact`` point's
(``exact.rms_body_acc``, ``exact.susp_defl_max_m``, ...). :data:`METRICS` maps a
quantity to its column in either.

The passive level (the reference a carpet marks) comes from

* the rows whose ``controller`` is ``passive`` (a sweep with a ``controller.type`` axis
  or a passive point): their value, when they all agree to 1e-9 relative; when
  they differ (the passive itself varies across the sweep, e.g. over ``model``) no
  single level exists and :attr:`SweepTable.passive_note` says so;
* exact rows: their ``pc_*`` against the passive of the same configuration,
  N_ref = N / (1 - PC/100) (eq. 3.67 inverted; the same for every row to rounding,
  unless an axis changes the passive itself, a geometry or a strut field: then no
  single level, and the curves draw each point's passive).

A sweep file's ``band`` axes (a spread, such as the strut's measured stiffness and
damping) are not drawn as axes: :attr:`SweepTable.plotted` leaves them out, and
:meth:`SweepTable.band_of` gives, for each group of rows that share the plotted axes'
values, the nominal value (the row whose band values are all unset, ``null``) and the
minimum and maximum over the band axes.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from savgs_rig.errors import UsageError
from savgs_rig.studies.sweep.table import MANIFEST, RESULTS_CSV, param_column

#: quantity -> (column of a run's summary, column of an exact row, label, unit).
METRICS = {
    "body_acc": ("rms.body_acc", "exact.rms_body_acc", "rms body acceleration", "m/s^2"),
    "susp_defl": ("rms.susp_defl", "exact.rms_susp_defl",
                  "rms body-to-wheel travel y2", "m"),
    "strut_defl": ("rms.strut_defl", "exact.rms_strut_defl", "rms strut deflection", "m"),
    "tyre_defl": ("rms.tyre_defl", "exact.rms_tyre_defl", "rms tyre deflection y3", "m"),
    "link_speed_peak": ("link.speed_peak_rad_per_s", "exact.link_speed_peak",
                        "link speed peak", "rad/s"),
    "link_power_rms": ("link.power_rms_W", "exact.link_power_rms", "rms link power", "W"),
    # The SAVGS block's cap on the link speed command (a run's; the exact statistics'
    # linear loop has no cap, so exact rows have no such column and draw no panel).
    "command_cap_s": ("link.time_at_command_speed_limit_s", "exact.command_cap_s",
                      "time at the command speed cap", "s"),
    "susp_defl_max": ("constraints.susp_defl_max_m", "exact.susp_defl_max_m",
                      "allowed y2_max", "m"),
    "tyre_defl_max": ("constraints.tyre_defl_max_m", "exact.tyre_defl_max_m",
                      "allowed y3_max", "m"),
}
#: exact rows: the PC column that gives a quantity's passive level.
_EXACT_PC = {"body_acc": "exact.pc_body_acc", "susp_defl": "exact.pc_susp_defl",
             "strut_defl": "exact.pc_strut_defl", "tyre_defl": "exact.pc_tyre_defl"}
_AGREE_REL = 1e-9
#: Exact rows' passive references agree to this (N / (1 - PC/100) rounds PC's digits).
_EXACT_AGREE_REL = 1e-6


def _value(text: str):
    """A CSV cell as written by ``table.csv_text``: '' None, true/false, number, text."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


@dataclass(frozen=True)
class Axis:
    """One swept field: its name, its values in sweep order, numeric or not."""

    name: str
    values: tuple
    numeric: bool

    @property
    def log(self) -> bool:
        """Draw on a log scale: numeric, positive, spanning more than a decade."""
        if not self.numeric:
            return False
        v = np.asarray(self.values, dtype=float)
        return bool(np.all(v > 0) and v.max() / v.min() > 10.0)


@dataclass(frozen=True)
class SweepTable:
    """A sweep's table: its manifest, axes and rows (CSV values parsed)."""

    name: str
    mode: str
    axes: tuple[Axis, ...]
    rows: tuple[dict, ...]
    exact: bool
    band: tuple[str, ...] = ()

    @property
    def plotted(self) -> tuple[Axis, ...]:
        """The axes drawn as axes: all but the ``band`` axes."""
        return tuple(a for a in self.axes if a.name not in self.band)

    def subset(self, mask) -> SweepTable:
        """The same table with only the rows where ``mask`` is true."""
        rows = tuple(r for r, m in zip(self.rows, mask, strict=True) if m)
        return SweepTable(name=self.name, mode=self.mode, axes=self.axes, rows=rows,
                          exact=self.exact, band=self.band)

    def is_nominal(self) -> np.ndarray:
        """Rows whose band axes are all unset (``null``: the configuration's own value)."""
        return np.array([all(r.get(param_column(b)) is None for b in self.band)
                         for r in self.rows], dtype=bool)

    def group_keys(self) -> list[tuple]:
        """Each row's values of the plotted axes (its group under the band)."""
        return [tuple(str(r.get(param_column(a.name))) for a in self.plotted)
                for r in self.rows]

    def band_of(self, values: np.ndarray) -> dict[tuple, tuple[float, float, float]]:
        """Per group of the plotted axes: (nominal, minimum, maximum) of ``values``.

        ``values`` has one entry per row (NaN for a failed point: left out of the
        minimum and maximum). The nominal is the group's nominal row's value (NaN when
        the group has none or it failed); a group without a finite value is absent.
        """
        nominal = self.is_nominal()
        out: dict[tuple, list] = {}
        for key, v, nom in zip(self.group_keys(), values, nominal, strict=True):
            g = out.setdefault(key, [math.nan, math.inf, -math.inf])
            if np.isfinite(v):
                g[1], g[2] = min(g[1], float(v)), max(g[2], float(v))
                if nom:
                    g[0] = float(v)
        return {k: (g[0], g[1], g[2]) for k, g in out.items() if g[1] <= g[2]}

    def passive_values(self, quantity: str) -> np.ndarray:
        """Each row's passive reference of ``quantity`` (exact rows: N / (1 - PC/100),
        eq. 3.67 inverted; simulated rows: the row's own value where it is passive,
        else NaN)."""
        v = self.column(quantity)
        if self.exact:
            if quantity not in _EXACT_PC:
                return np.full(v.shape, math.nan)
            pc = np.array([_number(r.get(_EXACT_PC[quantity])) for r in self.rows])
            return v / (1.0 - pc / 100.0)
        return np.where(self.is_passive(), v, math.nan)

    def column(self, quantity: str) -> np.ndarray:
        """A quantity of :data:`METRICS` for every row (NaN where absent or failed)."""
        col = METRICS[quantity][1 if self.exact else 0]
        return np.array([_number(r.get(col)) if r.get("status") == "ok" else math.nan
                         for r in self.rows])

    def params(self, axis: Axis) -> list:
        return [r.get(param_column(axis.name)) for r in self.rows]

    def is_passive(self) -> np.ndarray:
        return np.array([r.get("controller") == "passive" for r in self.rows], dtype=bool)

    def passive_level(self, quantity: str) -> tuple[float | None, str]:
        """The passive level of ``quantity`` and a note saying where it came from."""
        v = self.column(quantity)
        if self.exact:
            if quantity not in _EXACT_PC:
                return None, "no passive level for this quantity"
            ref = self.passive_values(quantity)
            ref = ref[np.isfinite(ref)]
            if ref.size == 0:
                return None, "no passive level: no solved point"
            if np.ptp(ref) > _EXACT_AGREE_REL * np.max(np.abs(ref)):
                # An axis that changes the passive itself (a geometry, a strut field).
                return None, (f"passive differs across the sweep ({ref.min():.4g}.."
                              f"{ref.max():.4g}; each point's from its PC, eq. 3.67)")
            return float(np.median(ref)), "passive from the points' PC (eq. 3.67)"
        sel = self.is_passive() & np.isfinite(v)
        if not np.any(sel):
            return None, "no passive point in this sweep"
        p = v[sel]
        if np.ptp(p) <= _AGREE_REL * np.max(np.abs(p)):
            return float(p[0]), f"passive: {int(sel.sum())} passive point(s)"
        return None, f"passive differs across the sweep ({p.min():.4g}..{p.max():.4g})"

    def limit(self, quantity: str) -> float | None:
        """An allowed maximum (``susp_defl_max``/``tyre_defl_max``) if all rows agree."""
        v = self.column(quantity)
        v = v[np.isfinite(v)]
        if v.size == 0 or np.ptp(v) > _AGREE_REL * np.max(np.abs(v)):
            return None
        return float(v[0])


def _number(x) -> float:
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return math.nan
    return float(x)


def is_sweep_folder(folder: Path) -> bool:
    return (folder / RESULTS_CSV).is_file() and (folder / MANIFEST).is_file()


def table_from_text(csv_data: str, manifest: dict) -> SweepTable:
    """A :class:`SweepTable` from results.csv's text and the manifest's dict."""
    reader = csv.DictReader(io.StringIO(csv_data))
    rows = tuple({k: _value(v) for k, v in r.items()} for r in reader)
    axes = []
    for name, values in (manifest.get("axes") or {}).items():
        vals = tuple(values)
        numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals)
        axes.append(Axis(name, vals, numeric))
    exact = manifest.get("method") == "exact"
    band = tuple(str(b) for b in manifest.get("band") or ())
    return SweepTable(name=str(manifest.get("name", "")), mode=str(manifest.get("mode", "grid")),
                      axes=tuple(axes), rows=rows, exact=exact, band=band)


def read_sweep_table(folder: Path) -> SweepTable:
    """Read ``folder/results.csv`` and ``folder/sweep.json``; UsageError if unreadable."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
        text = (folder / RESULTS_CSV).read_text()
    except (OSError, ValueError) as exc:
        raise UsageError(f"{folder}: cannot read the sweep's table: {exc}") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("axes"), dict):
        raise UsageError(f"{folder / MANIFEST}: not a sweep manifest (no axes)")
    return table_from_text(text, manifest)
