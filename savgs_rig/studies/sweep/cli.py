"""``savgs-rig sweep``: its arguments, their checking and the command."""

from __future__ import annotations

from savgs_rig.errors import SweepError
from savgs_rig.studies.sweep.plots import PLOT_FILES
from savgs_rig.studies.sweep.settings import DESIGNS, GEOMETRY_FIELDS, KINDS, WEIGHT_NAMES


def add_arguments(p) -> None:
    """Arguments of ``savgs-rig sweep`` on an argparse (sub)parser ``p``."""
    p.add_argument("scenario", help="scenario YAML file (configuration, road, controller)")
    p.add_argument("kind", choices=KINDS, help="what to sweep")
    p.add_argument("--out", help="output directory (default runs/<scenario name>/sweep-<kind>)")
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
    p.add_argument("--no-plots", action="store_true", help="write JSON and CSV only")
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


def command(args) -> int:
    """``savgs-rig sweep``: run, write the files, print a table (or the JSON)."""
    import json

    from savgs_rig.errors import UsageError
    from savgs_rig.results.outputs import check_folder, default_folder
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario(args.scenario, args.overrides)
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
