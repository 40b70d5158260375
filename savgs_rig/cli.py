"""The ``savgs-rig`` command line.

Exit status: 0 success, 1 a run failed (or a compare verdict failed), 2 bad
input or an output that cannot be written (one line on stderr naming the file
and the field, or the path; nothing written), 130 interrupted (Ctrl-C: nothing
of the interrupted run is committed). How outputs are committed: ``outputs``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from pathlib import Path

from savgs_rig import errors, threads
from savgs_rig.errors import UsageError
from savgs_rig.results.outputs import (
    COMPARE,
    RECORDING,
    SUMMARY,
    OutputError,
    RunOutputs,
    check_folder,
    default_folder,
    json_text,
)


def _add_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", help="output directory (default runs/<scenario name>, the name "
                   "reduced to [A-Za-z0-9._-])")
    p.add_argument("--no-record", action="store_true", help="do not write a Rerun recording")
    p.add_argument("--view", action="store_true", help="open the Rerun viewer afterwards")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")


class _Parser(argparse.ArgumentParser):
    """argparse with bad arguments as a UsageError: one line, exit 2 (not argparse's
    usage block). ``--help`` still prints the usage and exits 0."""

    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="savgs-rig", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="run a scenario: summary.json (+ recording.rrd)")
    _add_run_args(p)

    p = sub.add_parser("compare", help="run passive and active on the same road")
    _add_run_args(p)
    p.add_argument("--min-improvement", type=float, default=0.0, metavar="PCT",
                   help="required body-acceleration rms improvement over passive [%%]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--bound", metavar="BOUND_JSON", default=None,
                   help="a bound.json of this road and actuator (savgs-rig bound): report "
                        "the design's share of it (without it, computed here when cheap: "
                        "the MG996R on the bump)")
    g.add_argument("--no-bound", action="store_true",
                   help="do not compute the bound here")

    p = sub.add_parser("bound", help="offline optimum over the run, the whole road known")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", help="output directory (default runs/<scenario name>)")
    p.add_argument("--json", action="store_true", help="print bound.json")
    p.add_argument("--step-s", type=float, default=0.004, metavar="S",
                   help="QP step [s] (default 0.004, SPEC section 9)")
    p.add_argument("--cost", choices=("sampled", "integrated"), default=None,
                   help="the cost's measure: the outputs at each step's start (sampled, "
                        "SPEC section 9) or their mean square over it (integrated, what "
                        "a fine-stepped run measures); default the scenario's "
                        "controller.mpc.cost")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")

    p = sub.add_parser("breakdown", help="what each piece of hardware realism costs the "
                       "scenario's design (passive vs active per hardware setting)")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", help="output directory (default runs/<scenario name>-breakdown)")
    p.add_argument("--json", action="store_true", help="print breakdown.json")
    p.add_argument("--table", action="append", choices=("cumulative", "without", "loop_gain"),
                   help="only these tables (default all three)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")

    p = sub.add_parser("kinematics", help="kinematic and linear-model quantities")
    p.add_argument("--config", default="C1",
                   help="C1, C2 or a path to a vehicle file (savgs_rig/vehicle/data/c1.yaml "
                        "is the model)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", metavar="DIR", help="write the thesis's maps as PNG and CSV")

    p = sub.add_parser("inspect", help="summarise a .rrd recording")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("bench", help="speed benchmarks (ratios measured in one run)")
    p.add_argument("what", nargs="*", default=["linear"],
                   help="linear, multibody, active, recording, sweep, mpc, all (default linear)")
    p.add_argument("--json", action="store_true")

    sub.add_parser("generate", help="regenerate models/ and meshes/ from the tables")

    from savgs_rig.studies.sweep import add_arguments as add_sweep_arguments

    add_sweep_arguments(sub.add_parser(
        "sweep", help="run a sweep file (any scenario field, either model; cached, parallel) "
                      "or SCENARIO weights|bandwidth|geometry (linear, exact statistics)"))

    from savgs_rig.studies.optimise import add_arguments as add_optimise_arguments

    add_optimise_arguments(sub.add_parser(
        "optimise", help="search controller weights minimising rms body acceleration "
                         "under the verdict's constraints (scipy Nelder-Mead)"))

    from savgs_rig.studies.pareto_command import add_arguments as add_pareto_arguments

    add_pareto_arguments(sub.add_parser(
        "pareto", help="comfort against the link actuator's speed limit on a highway: "
                       "LQR designs (exact), MPC, preview MPC and the bound"))

    from savgs_rig.studies.plot.command import add_arguments as add_plot_arguments

    add_plot_arguments(sub.add_parser(
        "plot", help="PNG plots of a sweep's folder or of a run/compare folder"))
    return ap


def load_scenario(path: str, overrides: list[str]):
    """The scenario package's loader, imported when first used: the numerical
    libraries load after :func:`main` has limited their threads."""
    from savgs_rig.scenario import load_scenario as load

    return load(path, overrides)


def main(argv: list[str] | None = None) -> int:
    threads.limit_unless_set()   # before numpy loads (savgs_rig/threads.py)
    try:
        args = build_parser().parse_args(argv)
    except errors.InputError as exc:
        print(f"savgs-rig: error: {exc}", file=sys.stderr)
        return 2
    try:
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("savgs-rig: interrupted", file=sys.stderr)
        return 130
    except errors.InputError as exc:
        print(f"savgs-rig: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output path the checks above did not foresee
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"savgs-rig: error: {errors.one_line(where + (exc.strerror or str(exc)))}",
              file=sys.stderr)
        return 2
    except RUN_ERRORS as exc:
        print(f"savgs-rig: run failed: {errors.one_line(str(exc))}", file=sys.stderr)
        return 1


#: Failures of a run (exit status 1): the run's own errors and the numerical ones.
RUN_ERRORS = (errors.RunError, errors.SimulationDiverged, errors.ControllerError,
              errors.SynthesisError)


OUTPUT_NAMES = (SUMMARY, RECORDING, COMPARE)


def _out_dir(args, name: str) -> Path:
    """The output folder, checked before anything runs (bad: OutputError, exit 2).

    ``--out`` is used as given; the default is ``runs/<safe_name(name)>``, proved
    to resolve inside ``runs``.
    """
    if args.out:
        return check_folder(args.out, OUTPUT_NAMES)
    return check_folder(default_folder(name, "runs"), OUTPUT_NAMES, what="output folder")


def _writer(args):
    """A recording writer whose helper process imports the Rerun SDK while we simulate."""
    if args.no_record:
        return contextlib.nullcontext(None)
    from savgs_rig.results.recording import RecordingWriter

    return RecordingWriter()


def _record(writer, outs: RunOutputs, traces: dict, text: str, summaries: dict) -> dict:
    """Write the recording into a temporary file of ``outs``; the commit's file entry."""
    tmp = outs.temp(RECORDING)
    if len(traces) == 1:
        (key,) = traces
        digest = writer.write_recording(tmp, traces[key], scenario_text=text,
                                        summary=summaries[key])
    else:
        digest = writer.write_comparison_recording(tmp, traces, scenario_text=text,
                                                   summaries=summaries)
    return {RECORDING: (tmp, digest)}


def cmd_run(args) -> int:
    from savgs_rig import runner

    t0 = time.perf_counter()
    scn, text, _ = load_scenario(args.scenario, args.overrides)
    out = _out_dir(args, scn.name)
    # Writer inside the outputs: on an error or Ctrl-C the helper is killed and
    # joined first, then the temporary files are removed and the lock released.
    with RunOutputs(out) as outs, _writer(args) as writer:
        setup, trace, _ = runner.execute(scn)
        summary = runner.summarise(setup, trace, scenario_path=args.scenario,
                                   total_wall_s=time.perf_counter() - t0)
        files = {} if writer is None else _record(writer, outs, {"run": trace}, text,
                                                  {"run": summary})
        summary["diagnostics"]["total_wall_s"] = time.perf_counter() - t0
        files[SUMMARY] = summary
        written = outs.commit(files)
    print(format_summary(summary))
    print("wrote " + " and ".join(str(written[n]) for n in (SUMMARY, RECORDING)
                                  if n in written))
    if args.view and RECORDING in written:
        _view(written[RECORDING])
    return 0


def _view(path: Path) -> None:
    import subprocess

    subprocess.Popen([sys.executable, "-m", "rerun", str(path)])


def cmd_compare(args) -> int:
    from savgs_rig.studies import compare

    t0 = time.perf_counter()
    if not math.isfinite(args.min_improvement):
        raise UsageError(f"--min-improvement: must be a finite percentage, found "
                         f"{args.min_improvement}")
    scn, text, _ = load_scenario(args.scenario, args.overrides)
    out = _out_dir(args, scn.name)
    if scn.controller.type == "passive":
        raise UsageError(f"{args.scenario}: controller.type: compare needs an active "
                         "controller (lqr, lqr_filter_aware, mpc or mpc_preview), found "
                         "passive")
    with RunOutputs(out) as outs, _writer(args) as writer:
        bound = _read_bound(args.bound) if args.bound else None
        if bound is not None:   # refused before anything runs
            compare.check_bound(bound, args.bound, scn.base_configuration.name,
                                scn.controller.actuator,
                                scn.controller.ideal_speed_limit_rad_s)
            compare.check_bound_problem(bound, args.bound, scn)
        result, traces = compare.run_comparison(scn, scenario_path=args.scenario,
                                                min_improvement=args.min_improvement)
        bound_path = args.bound
        if bound is None and not args.no_bound and compare.bound_is_cheap(scn):
            bound, bound_path, why = compare.computed_bound(scn, args.scenario)
            if why:
                result["bound_not_computed"] = why
        if bound is not None:
            result["bound_share"] = compare.bound_share(result, bound, bound_path,
                                                        scn.controller.actuator,
                                                        scn.controller.ideal_speed_limit_rad_s)
        files = {} if writer is None else _record(
            writer, outs, traces, text, {"passive": result["passive"], "active": result["active"]})
        result["total_wall_s"] = time.perf_counter() - t0
        files[COMPARE] = result
        written = outs.commit(files)
    print(compare.format_comparison(result))
    print("wrote " + " and ".join(str(written[n]) for n in (COMPARE, RECORDING)
                                  if n in written))
    return 0 if result["passed"] else 1


def cmd_breakdown(args) -> int:
    from savgs_rig.studies import breakdown

    scn, _, _ = load_scenario(args.scenario, args.overrides)
    if scn.controller.type == "passive":
        raise UsageError(f"{args.scenario}: controller.type: breakdown needs an active "
                         "controller, found passive")
    name = breakdown.BREAKDOWN
    out = check_folder(args.out or default_folder(scn.name + "-breakdown", "runs"), (name,),
                       what="output folder")
    tables = tuple(args.table) if args.table else ("cumulative", "without", "loop_gain")
    with RunOutputs(out) as outs:
        result = breakdown.breakdown(scn, args.scenario, tables=tables,
                                     progress=None if args.json else print)
        written = outs.commit({name: result})
    print(json_text(result) if args.json else breakdown.format_breakdown(result))
    if not args.json:
        print(f"wrote {written[name]}")
    return 0


def _read_bound(path: str) -> dict:
    """A bound.json (``savgs-rig bound``); UsageError when unreadable or not one."""
    import json

    from savgs_rig.studies.bound import BOUND_SCHEMA

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--bound {path}: cannot read it: {exc}") from None
    if not isinstance(data, dict) or data.get("schema") != BOUND_SCHEMA:
        raise UsageError(f"--bound {path}: not a bound.json (schema {BOUND_SCHEMA})")
    return data


def cmd_bound(args) -> int:
    from savgs_rig.scenario import refuse_comfort_scale
    from savgs_rig.studies import bound

    scn, _, _ = load_scenario(args.scenario, args.overrides)
    refuse_comfort_scale(scn, args.scenario, "bound")
    if args.out:
        out = check_folder(args.out, (bound.BOUND,))
    else:
        out = check_folder(default_folder(scn.name, "runs"), (bound.BOUND,),
                           what="output folder")
    with RunOutputs(out) as outs:
        result = bound.run_bound(scn, scenario_path=args.scenario, step=args.step_s,
                                 cost=args.cost)
        written = outs.commit({bound.BOUND: result})
    print(json_text(result) if args.json else bound.format_bound(result))
    if not args.json:
        print(f"wrote {written[bound.BOUND]}")
    return 0


def cmd_kinematics(args) -> int:
    from savgs_rig.results import report

    try:
        from savgs_rig.vehicle.files import resolve_configuration
        cfg = resolve_configuration(args.config)
    except ValueError as exc:
        raise UsageError(f"--config: {exc}") from None
    plot = check_folder(args.plot, what="--plot") if args.plot else None
    data = report.kinematics_report(cfg)
    if plot is not None:
        try:
            files = report.write_maps(cfg, plot)
        except OSError as exc:
            raise OutputError(f"--plot {plot}: {exc.filename or plot}: "
                              f"{exc.strerror or exc}") from None
        data["plots"] = [str(f) for f in files]
    if args.json:
        print(json_text(data))
    else:
        print(report.format_kinematics(data))
    return 0


def cmd_inspect(args) -> int:
    from savgs_rig.results.recording_reader import (
        RecordingError,
        format_inspection,
        inspect_recording,
    )

    try:
        info = inspect_recording(args.file)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    print(json_text(info) if args.json else format_inspection(info))
    return 0


def cmd_bench(args) -> int:
    from savgs_rig import bench

    results = bench.run(args.what)
    print(json_text(results) if args.json else bench.format_results(results))
    return 0


def cmd_sweep(args) -> int:
    from savgs_rig.studies.sweep import command

    return command(args)


def cmd_optimise(args) -> int:
    from savgs_rig.studies.optimise import command

    return command(args)


def cmd_generate(args) -> int:
    from savgs_rig.sim.rig.generate import main as generate_main

    generate_main()
    return 0


def cmd_plot(args) -> int:
    from savgs_rig.studies.plot.command import command

    return command(args)


def cmd_pareto(args) -> int:
    from savgs_rig.studies.pareto_command import command

    return command(args)


_COMMANDS = {"run": cmd_run, "compare": cmd_compare, "bound": cmd_bound,
             "breakdown": cmd_breakdown,
             "kinematics": cmd_kinematics, "inspect": cmd_inspect, "bench": cmd_bench,
             "generate": cmd_generate, "sweep": cmd_sweep,
             "optimise": cmd_optimise, "plot": cmd_plot, "pareto": cmd_pareto}


def _seconds(v) -> str:
    return "not reported" if v is None else f"{v:.3g} s"


def format_summary(s: dict) -> str:
    """A short human-readable table of one summary."""
    lines = [f"{s['scenario']['name']}: {s['model']} model, {s['configuration']}, "
             f"{s['controller']}, road {s['road']['type']}, {s['duration_s']:g} s"]
    units = {"body_acc": ("m/s^2", 1.0), "susp_defl": ("mm", 1e3), "strut_defl": ("mm", 1e3),
             "tyre_defl": ("mm", 1e3), "control_u": ("mm/s", 1e3)}
    lines.append(f"  {'rms':<12}{'value':>12}  unit")
    for k, (u, f) in units.items():
        v = s["rms"].get(k)
        if v is not None:
            lines.append(f"  {k:<12}{v * f:>12.5g}  {u}")
    link = s.get("link")
    if link:
        lines.append(f"  link [{link['actuator']}]: angle {math.degrees(link['angle_min_rad']):.1f}"
                     f"..{math.degrees(link['angle_max_rad']):.1f} deg, speed peak "
                     f"{link['speed_peak_rad_per_s']:.3g} rad/s, torque peak "
                     f"{link['torque_peak_N_m']:.3g} N m, power peak {link['power_peak_W']:.3g} W")
        broken = ", ".join(link["limits_broken"]) or "none"
        lines.append(f"  link within limits: {link['within_limits']} (broken: {broken})")
    c = s["constraints"]
    lines.append(f"  constraints (rms <= y_max/3): susp {c['susp_defl_ok']}, "
                 f"tyre {c['tyre_defl_ok']}; tyre lift-off {c['tyre_liftoff_s']:.3g} s; "
                 f"end stops: strut {_seconds(c['strut_stop_s'])}, "
                 f"arm {_seconds(c['arm_stop_s'])}")
    m = s.get("mpc")
    if m:
        why = ", ".join(f"{k} x{v}" for k, v in sorted(m["fallbacks"].items())) or "none"
        lines.append(f"  mpc: {m['calls']} calls every {m['call_period_s'] * 1e3:.3g} ms, "
                     f"solve CPU median {m['solve_s_median'] * 1e3:.3g} ms, p99 "
                     f"{m['solve_s_p99'] * 1e3:.3g} ms, {m['overruns']} overruns; "
                     f"fallbacks {m['fallback_share']:.1%} ({why})")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
