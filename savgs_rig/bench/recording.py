"""Benchmark of the Rerun recordings: size and cost of writing an 8 s bump run.

``python -m savgs_rig.bench.recording`` prints, measured in one run: the time to
write the recording of an 8 s bump run (median of repeats), the one-off cost of
importing the Rerun SDK, the file size and what makes it up, the time to inspect
it, and the overhead relative to the run's own wall time.

If the multibody simulation (:func:`savgs_rig.sim.rig.loop.simulate_multibody`)
is available, a real passive 8 s C1 bump run is recorded and timed. Otherwise a
stand-in is used: the passive linear quarter car under the cam bump, with the
corner's bodies posed by the planar kinematics (chassis, both arms, knuckle,
wheel, link, strut, road plate: the body count of the multibody rig) and meshes
made with trimesh, and the run cost is the issue-3 target for an 8 s multibody
bump (20x faster than real time, 0.4 s), stated in the output.
"""

from __future__ import annotations

import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from savgs_rig.paths import REPO_ROOT as _REPO_ROOT
from savgs_rig.sim.trace import BodyPoses, Trace
from savgs_rig.vehicle.configuration import C1, G_ACC, Configuration

# Issue 3's speed target for the passive 8 s multibody bump: at least 20x faster
# than real time. Used as the run's cost when no multibody simulation exists.
REFERENCE_RUN_WALL_S = 8.0 / 20.0

WHEEL_RADIUS = 0.03  # [m] stand-in rig's wheel; only drawn



def linear_bump_trace(cfg: Configuration = C1, duration: float = 8.0,
                      dt: float = 1e-3) -> Trace:
    """Passive linear quarter car (SPEC section 3) under the cam bump, sampled every ``dt``.

    A stand-in for a real run in the benchmark and the README picture; the
    project's linear model is the reference implementation.

    Parameters
    ----------
    cfg : Configuration
        C1 or C2.
    duration : float
        Run length [s].
    dt : float
        Sample interval [s].
    """
    from scipy.signal import lsim

    from savgs_rig.model.roads import CamBump
    from savgs_rig.vehicle import kinematics as kin

    a, d = cfg.alpha_la_eq, cfg.nominal_link
    k, c = kin.k_eq_simple(cfg, a, d), kin.c_eq(cfg, a, d)
    ms, mu, kt, ct = cfg.m_s, cfg.m_u, cfg.k_t, cfg.c_t
    A = np.array([[0, 0, 1, -1], [0, 0, 0, 1], [-k / ms, 0, -c / ms, c / ms],
                  [k / mu, -kt / mu, c / mu, -(c + ct) / mu]])
    Bw = np.array([[0.0], [-1.0], [0.0], [ct / mu]])
    t = np.arange(int(round(duration / dt)) + 1) * dt
    road = CamBump()
    z_r, dz_r = road.height(t), road.velocity(t)
    _, _, x = lsim((A, Bw, np.eye(4), np.zeros((4, 1))), dz_r, t)
    x1, x2, dz_s, dz_u = x.T
    z_u = x2 + z_r
    z_s = x1 + z_u
    body_acc = (-k * x1 - c * (dz_s - dz_u)) / ms
    tyre_force = (ms + mu) * G_ACC - kt * x2 - ct * (dz_u - dz_r)
    return Trace(t=t, z_r=z_r, dz_r=dz_r, z_s=z_s, z_u=z_u, dz_s=dz_s, dz_u=dz_u,
                 body_acc=body_acc, susp_defl=z_s - z_u, strut_defl=x1, tyre_defl=x2,
                 tyre_force=tyre_force)


def kinematic_rig_bodies(trace: Trace, cfg: Configuration, mesh_dir) -> dict[str, BodyPoses]:
    """Pose the corner's bodies from a trace by the planar kinematics, with meshes.

    The chassis moves with z_s; the lower-arm angle follows from the wheel travel
    z_u - z_s through I_z(a) (eq. 3.17); the other bodies from the closed loop.
    World frame: x longitudinal, y outboard, z up, D at the chassis origin, the
    road surface at z = 0 in static equilibrium.

    Parameters
    ----------
    trace : Trace
        A run (its z_s, z_u, z_r and link_angle if present).
    cfg : Configuration
        The geometry.
    mesh_dir : path-like
        Directory the STL meshes are written to (their absolute paths go into
        the poses).
    """
    from savgs_rig.vehicle import kinematics as kin

    mesh_dir = Path(mesh_dir)
    meshes = _write_meshes(cfg, mesh_dir)
    a_eq = cfg.alpha_la_eq
    grid = np.linspace(cfg.alpha_la_max_defl - 0.05, a_eq + 0.2, 600)
    iz = np.array([kin.wheel_z(cfg, x) for x in grid])
    order = np.argsort(iz)
    iz0 = kin.wheel_z(cfg, a_eq)
    a = np.interp(iz0 + (trace.z_u - trace.z_s), iz[order], grid[order])
    # Trace.link_angle is already the rotation from the minimal state (nominal = pi/2).
    d = (trace.link_angle if trace.link_angle is not None
         else np.full_like(a, cfg.nominal_link))
    # Tabulate the loop on the grid and interpolate: exact solves per sample are slow.
    theta = np.interp(a, grid, [kin.knuckle_angle(cfg, x) for x in grid])
    B = np.stack([np.interp(a, grid, [kin.points(cfg, x, cfg.nominal_link).B[j] for x in grid])
                  for j in (0, 1)], axis=1)
    # D's height puts the tyre's bottom on the road (z = 0) at equilibrium.
    h = WHEEL_RADIUS - iz0
    zd = h + trace.z_s
    n = len(trace.t)

    def world(y, z):
        return np.column_stack([np.zeros(n), y, z])

    def about_x(phi):
        phi = np.asarray(phi, dtype=float) * np.ones(n)
        return np.column_stack([np.cos(phi / 2), np.sin(phi / 2), np.zeros(n), np.zeros(n)])

    A_pt = np.column_stack([cfg.ad * np.cos(a), -cfg.ad * np.sin(a)])
    C_pt = np.array([cfg.cd_y, cfg.cd_z])
    G_pt = np.array([cfg.dg_y, cfg.dg_z])
    E_pt = np.column_stack([cfg.dj * np.cos(a) - cfg.ej * np.sin(a),
                            -cfg.dj * np.sin(a) - cfg.ej * np.cos(a)])
    link_phi = cfg.alpha_sl_min - d
    F_pt = G_pt + cfg.l_sl * np.column_stack([np.cos(link_phi), np.sin(link_phi)])
    yp = np.column_stack([np.cos(theta), np.sin(theta)])
    zp = np.column_stack([-np.sin(theta), np.cos(theta)])
    I_pt = A_pt + cfg.ai_y * yp - cfg.ai_z * zp
    strut = F_pt - E_pt
    strut_phi = np.arctan2(strut[:, 1], strut[:, 0])
    upper_phi = np.arctan2(B[:, 1] - C_pt[1], B[:, 0] - C_pt[0])
    return {
        "chassis": BodyPoses(world(np.zeros(n), zd), about_x(0.0), meshes["chassis"]),
        "lower_arm": BodyPoses(world(np.zeros(n), zd), about_x(-a), meshes["lower_arm"]),
        "upper_arm": BodyPoses(world(np.full(n, C_pt[0]), zd + C_pt[1]), about_x(upper_phi),
                               meshes["upper_arm"]),
        "knuckle": BodyPoses(world(A_pt[:, 0], zd + A_pt[:, 1]), about_x(theta),
                             meshes["knuckle"]),
        "wheel": BodyPoses(world(I_pt[:, 0], zd + I_pt[:, 1]), about_x(theta), meshes["wheel"]),
        "single_link": BodyPoses(world(np.full(n, G_pt[0]), zd + G_pt[1]), about_x(link_phi),
                                 meshes["single_link"]),
        "strut_lower": BodyPoses(world(E_pt[:, 0], zd + E_pt[:, 1]), about_x(strut_phi),
                                 meshes["strut_lower"]),
        "strut_upper": BodyPoses(world(F_pt[:, 0], zd + F_pt[:, 1]), about_x(strut_phi + np.pi),
                                 meshes["strut_upper"]),
        "road": BodyPoses(world(np.full(n, I_pt[0, 0]), trace.z_r - trace.z_r[0]),
                          about_x(0.0), meshes["road"]),
    }


def _write_meshes(cfg: Configuration, mesh_dir: Path) -> dict[str, str]:
    """STL meshes in each body's frame (bodies along their local +y) [m]."""
    import trimesh

    mesh_dir.mkdir(parents=True, exist_ok=True)

    def bar(length, width=0.006, thick=0.004):
        m = trimesh.creation.box(extents=[width, length, thick])
        m.apply_translation([0, length / 2, 0])
        return m

    def along_y(mesh):
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
        return mesh

    chassis = trimesh.creation.box(extents=[0.08, 0.10, 0.004])
    chassis.apply_translation([0, 0.04, cfg.dg_z + 0.01])
    tower = trimesh.creation.box(extents=[0.02, 0.006, cfg.dg_z + 0.01])
    tower.apply_translation([0, 0.0, (cfg.dg_z + 0.01) / 2])
    bracket = trimesh.creation.box(extents=[0.02, cfg.dg_y + 0.006, 0.006])
    bracket.apply_translation([0, cfg.dg_y / 2, cfg.dg_z])
    def bar_between(p, q, width=0.008, thick=0.006):
        p, q = np.asarray(p, float), np.asarray(q, float)
        m = bar(float(np.hypot(*(q - p))), width, thick)
        phi = math.atan2(q[1] - p[1], q[0] - p[0])
        m.apply_transform(trimesh.transformations.rotation_matrix(phi, [1, 0, 0]))
        m.apply_translation([0, p[0], p[1]])
        return m

    # Knuckle frame: y' along the knuckle axis; B and I as SPEC section 2 places them.
    b_k = cfg.ab * np.array([-math.cos(cfg.theta_f), math.sin(cfg.theta_f)])
    i_k = np.array([cfg.ai_y, -cfg.ai_z])
    knuckle = trimesh.util.concatenate([bar_between([0, 0], b_k), bar_between([0, 0], i_k)])
    wheel = along_y(trimesh.creation.cylinder(radius=WHEEL_RADIUS, height=0.02, sections=48))
    parts = {
        "chassis": trimesh.util.concatenate([chassis, tower, bracket]),
        "lower_arm": bar(cfg.ad),
        "upper_arm": bar(cfg.bc),
        "knuckle": knuckle,
        "wheel": wheel,
        "single_link": bar(cfg.l_sl, 0.008, 0.005),
        "strut_lower": along_y(trimesh.creation.cylinder(radius=0.005, height=0.05)),
        "strut_upper": along_y(trimesh.creation.cylinder(radius=0.002, height=0.06)),
        "road": trimesh.creation.box(extents=[0.12, 0.06, 0.005]),
    }
    parts["strut_lower"].apply_translation([0, 0.025, 0])
    parts["strut_upper"].apply_translation([0, 0.03, 0])
    parts["road"].apply_translation([0, 0, -0.0025])
    paths = {}
    for name, mesh in parts.items():
        p = mesh_dir / f"{name}.stl"
        mesh.export(p)
        paths[name] = str(p)
    return paths


def stand_in_run(mesh_dir, cfg: Configuration = C1, dt: float = 1e-3) -> Trace:
    """Linear bump trace with kinematically posed rig bodies (see module docstring)."""
    trace = linear_bump_trace(cfg, dt=dt)
    trace.bodies = kinematic_rig_bodies(trace, cfg, mesh_dir)
    return trace


def _multibody_setup():
    """The passive 8 s C1 multibody bump scenario, or None without the multibody model."""
    try:
        from savgs_rig.scenario import load_scenario
        from savgs_rig.sim.rig import loop as multibody  # noqa: F401
    except ImportError:
        return None
    path = _REPO_ROOT / "scenarios" / "bump-c1.yaml"
    for extra in ([], ["timestep_s=0.0005"]):  # the scenario's step, else a finer one
        scn, text, _ = load_scenario(path, ["model=multibody", "controller.type=passive",
                                            *extra])
        try:
            _run(scn)
        except Exception:  # the rig's own checks (settling, divergence): try the finer step
            continue
        return scn, text
    return None


def _run(scn):
    """One run as ``savgs-rig run`` does it: (trace, summary, wall time of the run [s])."""
    from savgs_rig import runner

    t0 = time.perf_counter()
    setup, trace, _ = runner.execute(scn)
    summary = runner.summarise(setup, trace, scenario_path="scenarios/bump-c1.yaml",
                               total_wall_s=time.perf_counter() - t0)
    return trace, summary, time.perf_counter() - t0


def _import_cost_s(repeats: int = 3) -> float:
    """Median wall time of ``import rerun`` in a fresh interpreter [s]."""
    code = ("import time; t = time.perf_counter(); import rerun, rerun.blueprint; "
            "print(time.perf_counter() - t)")
    out = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout) for _ in range(repeats)]
    return statistics.median(out)


_COLD_RUN = """
import sys, tempfile, time
t0 = time.perf_counter()
mode = sys.argv[1]
from savgs_rig import runner
from savgs_rig.results import recording
from savgs_rig.scenario import load_scenario
writer = recording.RecordingWriter() if mode == "writer" else None
scn, text, _ = load_scenario(sys.argv[2], ["model=multibody", "controller.type=passive",
                                           "timestep_s=" + sys.argv[3]])
setup, trace, _ = runner.execute(scn)
summary = runner.summarise(setup, trace, scenario_path=sys.argv[2], total_wall_s=0.0)
with tempfile.TemporaryDirectory() as tmp:
    out = tmp + "/recording.rrd"
    if mode == "writer":
        writer.write_recording(out, trace, scenario_text=text, summary=summary)
        writer.close()
    elif mode == "inprocess":
        recording.write_recording(out, trace, scenario_text=text, summary=summary)
    print(time.perf_counter() - t0)
"""


def cold_runs(timestep: float, repeats: int = 3) -> dict[str, float]:
    """Wall time of a whole run in a fresh interpreter, as ``savgs-rig run`` does it [s].

    Median over ``repeats`` of each mode, interleaved: ``no_record``,
    ``inprocess`` (the SDK imported and the file written in the run's process)
    and ``writer`` (a :class:`~savgs_rig.results.recording.RecordingWriter` started with
    the run). Timed from the first import of the package to the finished file;
    interpreter start-up is left out, as the CLI's ``total_wall_s`` does.
    """
    scenario = str(_REPO_ROOT / "scenarios" / "bump-c1.yaml")
    times: dict[str, list[float]] = {"no_record": [], "inprocess": [], "writer": []}
    for _ in range(repeats):
        for mode in times:
            out = subprocess.run([sys.executable, "-c", _COLD_RUN, mode, scenario,
                                  repr(timestep)],
                                 capture_output=True, text=True, check=True).stdout
            times[mode].append(float(out.split()[-1]))
    return {mode: statistics.median(v) for mode, v in times.items()}


def size_breakdown(trace: Trace, scenario_text: str, summary: dict, tmp: Path) -> dict:
    """Bytes each part adds to a recording [B], by writing the parts one at a time.

    ``base`` is an empty recording with the blueprint; the others are what
    signals (every sample), rig (meshes and poses), and the static texts
    (scenario, summary, digests) add to it.
    """
    import rerun as rr

    from savgs_rig.results import recording as rec_mod

    def size(parts) -> int:
        out = tmp / "part.rrd"
        rec = rr.RecordingStream("savgs_rig")
        rec.save(out, default_blueprint=rec_mod.default_blueprint([""]))
        with rec:
            digests: dict = {}
            if "signals" in parts:
                rec_mod._log_signals(rec, "", trace, digests)
            if "rig" in parts:
                rec_mod._log_rig(rec, "", trace, rec_mod.POSE_RATE_HZ, digests)
            if "text" in parts:
                rec_mod._log_text(rec, rec_mod.SCENARIO_ENTITY, scenario_text)
                rec_mod._log_text(rec, rec_mod.SUMMARY_ENTITY, rec_mod.summary_json(summary))
        rec.disconnect()
        return out.stat().st_size

    base = size(())
    return {"base": base, "signals": size(("signals",)) - base, "rig": size(("rig",)) - base,
            "text": size(("text",)) - base}


def run_benchmark(repeats: int = 5, verbose: bool = True) -> dict:
    """Measure recording size and overhead for an 8 s bump run.

    Parameters
    ----------
    repeats : int
        Repeats of each timed step (medians are reported).
    verbose : bool
        Print a short report.

    Returns
    -------
    dict
        ``source``; ``run_wall_s`` (the run as ``savgs-rig run`` times it: build,
        equilibrium, simulation, summary); ``write_s`` (in-process write, SDK
        already imported); ``import_s`` (importing the SDK, once per process);
        ``cold`` (whole runs in fresh interpreters, see :func:`cold_runs`);
        ``inspect_s``; ``size_bytes`` and
        ``size_parts``; the sample counts; and the overheads in percent of
        ``run_wall_s``.
    """
    import rerun  # noqa: F401  (imported once, outside the timed writes)

    from savgs_rig.results.recording import write_recording
    from savgs_rig.results.recording_reader import inspect_recording

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        mb = _multibody_setup()
        if mb is not None:
            scn, text = mb
            runs = [_run(scn) for _ in range(repeats)]
            trace, summary, _ = runs[-1]
            run_wall = statistics.median(r[2] for r in runs)
            source = ("multibody 8 s C1 passive bump (scenarios/bump-c1.yaml, timestep "
                      f"{scn.timestep_s * 1e3:g} ms)")
            _point_meshes(trace, tmp / "meshes")
        else:
            text, summary = "name: bench\n", {"rms": {}}
            trace = stand_in_run(tmp / "meshes")
            run_wall = REFERENCE_RUN_WALL_S
            source = ("stand-in: linear 8 s C1 bump + kinematically posed bodies; run cost = "
                      "issue-3 target (20x real time)")
        out = tmp / "recording.rrd"
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            write_recording(out, trace, scenario_text=text, summary=summary)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        info = inspect_recording(out)
        inspect_s = time.perf_counter() - t0
        size = out.stat().st_size
        parts = size_breakdown(trace, text, summary, tmp)
    write_s = statistics.median(times)
    import_s = _import_cost_s()
    body = next(iter(info["runs"][""]["bodies"].values()))
    res = {
        "source": source, "run_wall_s": run_wall, "write_s": write_s, "import_s": import_s,
        "inspect_s": inspect_s, "size_bytes": size, "size_parts": parts,
        "samples": len(trace.t), "signals": len(info["rms"]),
        "bodies": len(info["runs"][""]["bodies"]), "pose_samples": body["poses"],
        "overhead_pct": 100.0 * write_s / run_wall,
        "overhead_with_import_pct": 100.0 * (write_s + import_s) / run_wall,
        "cold": (cold_runs(mb[0].timestep_s, max(1, min(repeats, 3))) if mb is not None
                 else None),
    }
    if verbose:
        print(format_benchmark(res))
    return res


def _point_meshes(trace: Trace, mesh_dir: Path) -> None:
    """Use meshes/ if it has the rig's meshes, else generate them into ``mesh_dir``."""
    from savgs_rig.sim.rig import meshes
    from savgs_rig.vehicle.configuration import get_configuration

    missing = [b for b in trace.bodies.values() if b.mesh and not (_REPO_ROOT / b.mesh).is_file()
               and not Path(b.mesh).is_file()]
    if missing:
        if not mesh_dir.is_dir():
            meshes.write_meshes(get_configuration("C1"), mesh_dir)
        for b in missing:
            b.mesh = str(mesh_dir / Path(b.mesh).name)


def format_benchmark(res: dict) -> str:
    """Text report of :func:`run_benchmark`'s result."""
    p = res["size_parts"]
    lines = [
        f"source              {res['source']}",
        f"content             {res['samples']} samples x {res['signals']} signals, "
        f"{res['bodies']} bodies x {res['pose_samples']} poses",
        f"file size           {res['size_bytes'] / 1e6:.2f} MB  (signals "
        f"{p['signals'] / 1e6:.2f}, rig meshes+poses {p['rig'] / 1e6:.2f}, texts "
        f"{p['text'] / 1e6:.2f}, empty file+blueprint {p['base'] / 1e6:.3f} MB)",
        f"run                 {res['run_wall_s'] * 1e3:.0f} ms (median)",
        f"write, in process   {res['write_s'] * 1e3:.1f} ms  = {res['overhead_pct']:.1f} % of "
        f"the run (SDK already imported)",
        f"import rerun        {res['import_s'] * 1e3:.0f} ms once per process; write + import "
        f"= {res['overhead_with_import_pct']:.0f} % of the run",
    ]
    cold = res.get("cold")
    if cold:
        base = cold["no_record"]
        inproc, helper = cold["inprocess"], cold["writer"]
        lines.append(f"fresh process       no record {base * 1e3:.0f} ms; in-process recording "
                     f"{inproc * 1e3:.0f} ms (+{100 * (inproc / base - 1):.0f} %); "
                     f"RecordingWriter {helper * 1e3:.0f} ms (+{100 * (helper / base - 1):.0f} %)")
    lines.append(f"inspect             {res['inspect_s'] * 1e3:.0f} ms")
    return "\n".join(lines)


if __name__ == "__main__":
    run_benchmark()
