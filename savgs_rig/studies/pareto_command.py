"""``savgs-rig pareto SCENARIO``: its arguments, checks and the atomic write of its files.

``DIR/pareto.csv`` (one row per design and speed limit, :data:`pareto.COLUMNS`),
``DIR/pareto.png`` (``studies.plot.pareto``) and ``DIR/pareto.json`` (the settings, the
best gains inside each actuator's limit and the rows), written as one set through
``results.outputs.write_files_atomic`` under the folder's lock, ``pareto.json`` last.
Bad input (a road that is not a highway, the rig, a bad option value) exits 2 with one
line before anything runs.
"""

from __future__ import annotations

import math

from savgs_rig.errors import UsageError
from savgs_rig.studies import pareto

#: Option bounds (the time budget: one call within two minutes at the defaults).
MAX_SEEDS = 10
MAX_DURATION_S = 10.0
MAX_SIM_LIMITS = 12


def add_arguments(p) -> None:
    p.add_argument("scenario", help="a linear-model highway scenario (its configuration, "
                   "road, link range and seed are used; the designs are the study's)")
    p.add_argument("--out", help="output directory (default runs/<scenario name>-pareto)")
    p.add_argument("--seeds", type=int, default=pareto.SIM_SEEDS,
                   help=f"road realisations of the simulated designs (default "
                        f"{pareto.SIM_SEEDS}, at most {MAX_SEEDS})")
    p.add_argument("--duration-s", type=float, default=pareto.SIM_DURATION_S,
                   help=f"their run length [s] (default {pareto.SIM_DURATION_S:g}, a whole "
                        f"number of {pareto.SIM_STEP_S * 1e3:g} ms steps, at most "
                        f"{MAX_DURATION_S:g})")
    p.add_argument("--sim-limits", default=None, metavar="LIST",
                   help="speed limits of the simulated designs and the bound [rad/s], "
                        "comma-separated, 1..1000, or 'none' (default: 1, the MG996R's, "
                        "the DC motors', 1000)")
    p.add_argument("--exact-limits", type=int, default=pareto.EXACT_LIMITS, metavar="N",
                   help=f"log-spaced limits of the exact LQR rows (default "
                        f"{pareto.EXACT_LIMITS}, 2..200)")
    p.add_argument("--json", action="store_true", help="print pareto.json")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")


def sim_limits(text: str | None) -> tuple[float, ...] | None:
    """The ``--sim-limits`` values (None: the default; () for 'none'); UsageError."""
    if text is None:
        return None
    if text.strip() == "none":
        return ()
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--sim-limits: expected comma-separated numbers or 'none', found "
                         f"{text!r}") from None
    lo, hi = pareto.SPEED_RANGE
    bad = [v for v in vals if not (math.isfinite(v) and lo <= v <= hi)]
    if bad:
        raise UsageError(f"--sim-limits: values must be within {lo:g}..{hi:g} rad/s, found "
                         f"{bad[0]!r}")
    if len(vals) > MAX_SIM_LIMITS:
        raise UsageError(f"--sim-limits: at most {MAX_SIM_LIMITS} values, found {len(vals)}")
    return tuple(sorted(set(vals)))


def check_options(args) -> None:
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise UsageError(f"--seeds: must be 1..{MAX_SEEDS}, found {args.seeds}")
    d = args.duration_s
    n = d / pareto.SIM_STEP_S if math.isfinite(d) else 0.0
    if not (0 < d <= MAX_DURATION_S and n >= 10 and abs(n - round(n)) < 1e-9 * n):
        raise UsageError(f"--duration-s: must be a whole number (>= 10) of "
                         f"{pareto.SIM_STEP_S:g} s steps up to {MAX_DURATION_S:g} s, found {d}")
    if not 2 <= args.exact_limits <= 200:
        raise UsageError(f"--exact-limits: must be 2..200, found {args.exact_limits}")


def command(args) -> int:
    """Run ``savgs-rig pareto``; exit 0 when the files are written."""
    from savgs_rig.results.outputs import (
        FolderLock,
        check_folder,
        default_folder,
        json_text,
        write_files_atomic,
    )
    from savgs_rig.scenario import load_scenario, refuse_comfort_scale
    from savgs_rig.studies.plot.command import png_bytes
    from savgs_rig.studies.plot.pareto import pareto_figure
    from savgs_rig.studies.sweep.table import csv_text

    check_options(args)
    limits = sim_limits(args.sim_limits)
    scn, _, _ = load_scenario(args.scenario, args.overrides)
    pareto.check_scenario(scn, args.scenario)
    refuse_comfort_scale(scn, args.scenario, "pareto")
    names = (pareto.PARETO_CSV, pareto.PARETO_PNG, pareto.PARETO)
    out = check_folder(args.out, names) if args.out else \
        check_folder(default_folder(scn.name + "-pareto", "runs"), names, what="output folder")
    result = pareto.run_pareto(scn, scenario_path=args.scenario, seeds=args.seeds,
                               duration=args.duration_s, sim_limits=limits,
                               exact_n=args.exact_limits,
                               progress=None if args.json else print)
    blobs = {pareto.PARETO_CSV: csv_text(list(pareto.COLUMNS), result["rows"]).encode(),
             pareto.PARETO_PNG: png_bytes(pareto_figure(result)),
             pareto.PARETO: (json_text(result) + "\n").encode()}
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):
        written = write_files_atomic(out, blobs)
    print(json_text(result) if args.json else pareto.format_pareto(result))
    if not args.json:
        print("wrote " + ", ".join(str(p) for p in written))
    return 0
