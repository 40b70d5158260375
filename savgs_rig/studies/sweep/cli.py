"""``savgs-rig sweep``: its arguments, their checking and the command.

Two forms share the command: ``savgs-rig sweep SWEEP.yaml`` (a sweep file, whose top
level has ``base:``: the engine, :mod:`.engine`) and the older
``savgs-rig sweep SCENARIO weights|bandwidth|geometry`` (the three exact-statistics
studies on the linear model, :mod:`.kinds`). Each form refuses the other's options.
"""

from __future__ import annotations

from savgs_rig.errors import SweepError
from savgs_rig.studies.sweep.plots import PLOT_FILES
from savgs_rig.studies.sweep.settings import DESIGNS, GEOMETRY_FIELDS, KINDS, WEIGHT_NAMES


def add_arguments(p) -> None:
    """Arguments of ``savgs-rig sweep`` on an argparse (sub)parser ``p``."""
    p.add_argument("scenario", help="a sweep file (top-level base:) or a scenario YAML file "
                   "followed by KIND")
    p.add_argument("kind", nargs="?", choices=KINDS,
                   help="with a scenario file: what to sweep (linear model, exact statistics)")
    p.add_argument("--out", help="output directory (default runs/<sweep name>; with KIND "
                   "runs/<scenario name>/sweep-<kind>)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="sweep file: worker processes (default the number of cores; 1 runs "
                        "in this process); with --scheduler local, the LocalCluster's workers")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="sweep file: run on a Dask scheduler tcp://HOST:PORT, or 'local' "
                        "for a LocalCluster (needs the cluster extra)")
    p.add_argument("--cache", metavar="PATH",
                   help="sweep file: cache folder (default DIR/cache)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")
    p.add_argument("--design", choices=DESIGNS,
                   help="LQR design (default the scenario's controller type)")
    p.add_argument("--x", dest="x_axis", choices=WEIGHT_NAMES,
                   help="weights: first swept weight (default r2 highway, r1 bump)")
    p.add_argument("--x-values", metavar="SPEC",
                   help="weights: its values, 'a,b,c' or 'lo:hi:n' (log-spaced)")
    p.add_argument("--y", dest="y_axis", choices=WEIGHT_NAMES,
                   help="weights: second swept weight (default r3)")
    p.add_argument("--y-values", metavar="SPEC", help="weights: its values")
    p.add_argument("--fixed", dest="fixed_value", type=float, metavar="VALUE",
                   help="weights: value of the third weight (default 1)")
    p.add_argument("--cutoffs", dest="cutoffs_hz", metavar="SPEC",
                   help="bandwidth: f_c values [Hz] (default 0.1:5:25)")
    p.add_argument("--field", choices=tuple(GEOMETRY_FIELDS),
                   help="geometry: the configuration field to vary")
    p.add_argument("--values", metavar="SPEC",
                   help="geometry: its values in SI units (m, rad); 'lo:hi:n' is linear")
    p.add_argument("--carpet-points", type=int, default=12, metavar="N",
                   help="geometry: N x N weight carpet per point for the best feasible "
                        "comfort (0: off; default 12)")
    p.add_argument("--no-plots", action="store_true",
                   help="write no PNG plots (a sweep file: the table and sweep.json only; "
                        "with KIND: JSON and CSV only)")
    p.add_argument("--json", action="store_true", help="print sweep.json instead of a table")


_KIND_OPTIONS = {"weights": ("x_axis", "x_values", "y_axis", "y_values", "fixed_value"),
                 "bandwidth": ("cutoffs_hz",), "geometry": ("field", "values", "carpet_points")}


def options_from_args(args) -> dict:
    """The options of ``run_sweep`` from parsed arguments; SweepError on misuse."""
    opts = {"design": args.design}
    for kind, names in _KIND_OPTIONS.items():
        for n in names:
            v = getattr(args, n, None)
            if kind == args.kind:
                if v is not None:
                    opts[n] = v
            elif v is not None and not (n == "carpet_points" and v == 12):
                flag = "--" + {"x_axis": "x", "y_axis": "y", "fixed_value": "fixed",
                               "cutoffs_hz": "cutoffs"}.get(n, n).replace("_", "-")
                raise SweepError(f"{flag}: belongs to the {kind} sweep, not {args.kind}")
    if args.kind == "geometry":
        if "field" not in opts or "values" not in opts:
            raise SweepError("--field/--values: the geometry sweep needs both")
    opts["plots"] = not args.no_plots
    return opts


_ENGINE_ONLY = ("workers", "scheduler", "cache")
_KIND_ONLY = ("design", "x_axis", "x_values", "y_axis", "y_values", "fixed_value",
              "cutoffs_hz", "field", "values", "overrides", "json")


def _flag(name: str) -> str:
    return "--" + {"x_axis": "x", "y_axis": "y", "fixed_value": "fixed", "cutoffs_hz": "cutoffs",
                   "overrides": "set"}.get(name, name).replace("_", "-")


def command(args) -> int:
    """``savgs-rig sweep``: a sweep file through the engine, or SCENARIO KIND."""
    from savgs_rig.studies.sweep.sweep_file import is_sweep_file

    if args.kind is None:
        if not is_sweep_file(args.scenario):
            from savgs_rig.errors import UsageError

            raise UsageError(f"{args.scenario}: not a sweep file (no top-level base:); "
                             f"for a scenario give a kind: {', '.join(KINDS)}")
        return _engine_command(args)
    for n in _ENGINE_ONLY:
        if getattr(args, n, None) is not None:
            raise SweepError(f"{_flag(n)}: belongs to a sweep file's run, not to "
                             f"'sweep SCENARIO {args.kind}'")
    return _kind_command(args)


def _engine_command(args) -> int:
    from savgs_rig.studies.sweep.engine import format_manifest, run_sweep_file

    for n in _KIND_ONLY:
        v = getattr(args, n, None)
        if v not in (None, False, []):
            raise SweepError(f"{_flag(n)}: not an option of a sweep file's run (fixed "
                             f"overrides go under set: in {args.scenario})")
    if args.carpet_points != 12:
        raise SweepError("--carpet-points: not an option of a sweep file's run")
    m = run_sweep_file(args.scenario, out=args.out, workers=args.workers,
                       scheduler=args.scheduler, cache=args.cache, plots=not args.no_plots)
    print(format_manifest(m))
    if not args.no_plots and m["plots"] != "written":
        import sys

        print(f"savgs-rig sweep: plots: {m['plots']}", file=sys.stderr)
    return 0


def _kind_command(args) -> int:
    """``savgs-rig sweep SCENARIO KIND``: run, write the files, print a table (or the JSON)."""
    import json

    from savgs_rig.errors import UsageError
    from savgs_rig.results.outputs import check_folder, default_folder
    from savgs_rig.scenario import load_scenario, refuse_comfort_scale

    scn, _, _ = load_scenario(args.scenario, args.overrides)
    refuse_comfort_scale(scn, args.scenario, f"sweep SCENARIO {args.kind}")
    names = ("sweep.json", "sweep.csv", *PLOT_FILES.get(args.kind, []))
    if args.out:  # as given; checked before anything runs (OutputError: exit 2)
        out = check_folder(args.out, names)
    else:
        out = check_folder(default_folder(scn.name, "runs", f"sweep-{args.kind}"), names,
                           what="output folder")
    try:
        # The numerics (and python-control, ~1 s to import) load only when a sweep
        # runs, not when the CLI builds its parser.
        from savgs_rig.studies.sweep.format import format_result
        from savgs_rig.studies.sweep.kinds import run_sweep

        res = run_sweep(args.kind, scn, out_dir=out, **options_from_args(args))
    except SweepError as exc:
        raise UsageError(str(exc)) from None
    res["scenario"]["path"] = str(args.scenario)
    if args.json:
        from savgs_rig.results.outputs import jsonable as _jsonable

        print(json.dumps(_jsonable(res), indent=2))
    else:
        print(format_result(res))
        print(f"wrote {', '.join(str(out / f) for f in res['files'])}")
    return 0
