"""Regenerate the committed models (``models/``) and meshes (``meshes/``).

``python -m savgs_rig.sim.rig.generate [ROOT]`` writes, for C1 and C2, Menagerie style:

- ``models/savgs_rig_c1.xml``: the rig (base and rails, car, strut, loop
  closure, link lock and actuator, sensors), built by
  :func:`savgs_rig.sim.rig.builder.build_rig` with its statics-solved free length;
- ``models/scene_c1.xml``: includes the rig, adds the eccentric cam (the
  thesis's exciter), floor and light;
- ``models/scene_post_c1.xml``: the same with the road post instead;
- the same three for C2, the part meshes in ``meshes/``, and
  ``models/README.md`` saying how each number was derived.

The files come from ``MjSpec.to_xml()`` (which prints numbers to 6 significant
digits), with comments added in front of the tuned elements. A test
regenerates them into a temporary directory and fails if they differ from the
committed ones.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from savgs_rig.paths import REPO_ROOT
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import meshes
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import CONFIGURATIONS, G_ACC, Configuration

SCENES = {"cam": "scene_{tag}.xml", "post": "scene_post_{tag}.xml"}


def rig_filename(cfg: Configuration) -> str:
    """File name of the rig model for a configuration."""
    return f"savgs_rig_{cfg.name.lower()}.xml"


def scene_filename(cfg: Configuration, exciter: str) -> str:
    """File name of the scene with ``exciter`` for a configuration."""
    return SCENES[exciter].format(tag=cfg.name.lower())


def _mm(x: float) -> str:
    return f"{x * 1e3:.5g} mm"


def _comments(cfg: Configuration, rig: mb.Rig) -> dict[tuple[str, str | None], str]:
    """Why each tuned number is what it is, keyed by (tag, name)."""
    return {**_solver_comments(rig), **_car_comments(cfg, rig), **_strut_comments(cfg, rig),
            **_exciter_comments()}


def _solver_comments(rig: mb.Rig) -> dict[tuple[str, str | None], str]:
    """The compiler, the integrator and the default classes (visual, contact, loop, stops)."""
    return {
        ("compiler", None):
            " SI units, angles in radians. Inertias are explicit (computed from the part"
            " meshes in savgs_rig/sim/rig/meshes.py), not taken from the visual geoms. ",
        ("option", None):
            f" timestep {rig.timestep:g} s: the coarsest of the timestep study"
            " (notes/validation-multibody.md) keeping the passive bump within 1 % of the"
            " linear model and the loop residual below 1 um. implicitfast integrates the"
            " strut's and tyre's damping implicitly; Newton with a tight tolerance so the"
            " loop residual is set by the constraint softness. ",
        ("default", "visual"): " Visual meshes: group 2, no collision. ",
        ("default", "collision"):
            " Tyre-exciter contact: solref (2 dt, 1) and solimp 0.99 (0.9999 made the light"
            " contact body chatter); condim 1 = frictionless, so the wheel's track change"
            " slides freely on the exciter as in the linear model. ",
        ("default", "loop"):
            " Equality constraints: solref (2 dt, 1), the stiffest MuJoCo allows, and"
            " solimp 0.9999 hold the wishbone loop to well under 1 um (the default"
            " solref/solimp sag about 3 mm). ",
        ("default", "stop"):
            " End stops (strut stroke, lower-arm travel, link range): rubber-like, 5 ms"
            " time constant. ",
    }


def _car_comments(cfg: Configuration, rig: mb.Rig) -> dict[tuple[str, str | None], str]:
    """The sprung and unsprung bodies, their hinges and the tyre."""
    st, lay, ms = rig.statics, rig.layout, rig.masses
    return {
        ("body", "chassis"):
            f" Sprung mass: Table 3.1's m_s = {cfg.m_s:g} kg on the rail is the chassis"
            f" ({ms.chassis:g} kg with the servo), the link ({ms.link:g} kg) and half of"
            f" each arm ({ms.lower_arm:g} kg each; an arm's kinetic energy lumps to half its"
            " mass at each end). D is the origin of the thesis's y-z frame. ",
        ("joint", "link_hinge"):
            " Single link at G, rotation clockwise from the nominal state (axis -x); range"
            " = SPEC's case-2 range 0-180 deg from the minimal state. Passive runs lock it"
            " (link_lock). Active runs drive it kinematically: at each control instant its"
            " qvel is set to the constant speed that reaches the commanded angle at the next"
            " one (its qpos is not touched), and the 1e6 armature keeps that speed in"
            " between; the torque the drive applies to the link is the armature's reaction,"
            " -armature * qacc (savgs_rig/sim/rig/loop.py). There is no link actuator. ",
        ("joint", "lower_arm_hinge"):
            f" Lower-arm travel: compression stop at the thesis's maximum-deflection angle"
            f" {math.degrees(cfg.alpha_la_max_defl):.4f} deg"
            f" ({math.degrees(lay.arm_range[0]):.4f} deg from equilibrium); the rebound stop"
            " mirrors it (not in the thesis). ",
        ("body", "knuckle"):
            f" Unsprung mass: Table 3.1's m_u = {cfg.m_u:g} kg is the knuckle"
            f" ({ms.knuckle:g} kg: printed plate plus hub and bearings, centre of mass 3 mm"
            f" from the wheel centre I), the wheel ({ms.wheel:g} kg) and half of each arm. ",
        ("body", "tyre_contact"):
            f" Beyond the tyre slide only this {ms.contact * 1e3:g} g contact body: the whole"
            " unsprung mass stays above the tyre spring, as in the linear model. ",
        ("joint", "tyre_slide"):
            f" Tyre compliance (thesis section 3.4: a prismatic spring-damper): k_t ="
            f" {cfg.k_t:g} N/m, c_t = {cfg.c_t:g} N s/m; springref = -(m_s + m_u) g / k_t ="
            f" {_mm(st.tyre_springref)} puts the static tyre load {st.tyre_force:.4f} N at"
            " the build pose. ",
        ("geom", "tyre"):
            f" Tyre contact sphere, radius {_mm(mb.TYRE_RADIUS)}; with the cam's"
            f" {_mm(mb.CAM_RADIUS)} it makes the cam's road follow eq. 3.69 (the thesis's"
            " h_e = 0.15 mm is the cam's geometric term e^2 sin^2(theta) / 2 (R + r)). The"
            " priority makes this geom's solref/solimp the contact's. ",
    }


def _strut_comments(cfg: Configuration, rig: mb.Rig) -> dict[tuple[str, str | None], str]:
    """The strut, the loop closure, the link lock and the sensors."""
    st, lay = rig.statics, rig.layout
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    f37 = kin.static_strut_force(cfg, a, d)
    return {
        ("spatial", "strut"):
            f" Strut: k = {cfg.k_sus:g} N/m, c = {cfg.c_sus:g} N s/m (Tables 2.1-2.2). Free"
            f" length {_mm(st.free_length)} = eq. 3.7's length plus (m_s g/|R| ="
            f" {f37:.4f} N + {st.extra_strut_force * 1e3:.3f} mN of the arms' and knuckle's"
            f" weight share, from the model's statics) / k, so the equilibrium sits at the"
            f" table's {math.degrees(a):.4f} deg. Range: compression stop at the length at"
            f" maximum deflection ({_mm(lay.strut_min)}), extension stop l_SD0 ="
            f" {_mm(cfg.l_sd0)} above it. ",
        ("connect", "upper_ball_joint"):
            " Closes the wishbone loop at B (knuckle to upper arm); a weld would remove"
            " the mechanism's freedom. ",
        ("joint", "link_lock"): " Holds the link at nominal in passive runs. ",
        ("sensor", None):
            " Everything the metrics and the controller read, so one copy of sensordata"
            " samples a step. ",
    }


def _exciter_comments() -> dict[tuple[str, str | None], str]:
    """The eccentric cam and the road post (the scenes' exciters)."""
    return {
        ("body", "cam"):
            f" Eccentric cam: eccentricity h_CAM = {_mm(mb.CAM_ECCENTRICITY)}, radius"
            f" {_mm(mb.CAM_RADIUS)}, driven along theta_CAM(t) (eq. 3.70) through qpos/qvel"
            f" (1e6 armature); axis -y so a positive angle raises the disc's centre. Axis"
            f" height: the tyre sphere rests at z = {_mm(mb.TYRE_RADIUS)}. ",
        ("geom", "cam_disc"):
            " A capsule's middle is the disc's cylinder, and sphere-capsule collision is"
            " analytic; the tyre's track change stays inside its length. ",
        ("body", "post"):
            " Road post: a plate driven along any z_r(t) through qpos/qvel (1e6 armature;"
            " a position servo lags, a mocap body chatters). Its top is the road, z = 0 at"
            " rest. ",
    }


def _clean_numbers(root: ET.Element) -> None:
    """Print numbers like -2.498e-16 (mesh re-centring round-off) as 0."""
    for el in root.iter():
        for k, v in el.attrib.items():
            parts = v.split()
            try:
                nums = [float(p) for p in parts]
            except ValueError:
                continue
            if any(abs(x) < 1e-12 and x != 0.0 for x in nums):
                el.set(k, " ".join("0" if abs(float(p)) < 1e-12 else p for p in parts))


def _annotate(xml: str, comments: dict) -> ET.Element:
    root = ET.fromstring(xml)
    _clean_numbers(root)
    for parent in list(root.iter()):
        children = list(parent)
        for child in reversed(children):
            key_name = (child.tag, child.get("name"))
            key_class = (child.tag, child.get("class")) if child.tag == "default" else None
            key_tag = (child.tag, None)
            text = comments.get(key_name) or (comments.get(key_class) if key_class else None)
            if text is None and child.get("name") is None and child.tag != "default":
                text = comments.get(key_tag)
            if text:
                parent.insert(list(parent).index(child), ET.Comment(text))
    return root


def _serialise(root: ET.Element, header: str) -> str:
    ET.indent(root, space="  ")
    body = ET.tostring(root, encoding="unicode")
    return f"<!-- {header} -->\n{body}\n"


def rig_xml(cfg: Configuration, models_dir: Path) -> str:
    """The rig's MJCF text (meshes must already be in ``models_dir/../meshes``)."""
    rig = mb.build_rig(cfg, exciter=None)
    spec = mb.build_spec(cfg, exciter=None, mesh_mode="files",
                         free_length=rig.statics.free_length,
                         tyre_springref=rig.statics.tyre_springref)
    spec.modelfiledir = str(models_dir)
    root = _annotate(spec.to_xml(), _comments(cfg, rig))
    header = (f"savgs-rig {cfg.name}: the quarter-car rig with the SAVGS single link, generated"
              " by savgs_rig.sim.rig.generate from savgs_rig/vehicle/configuration.py (do not"
              " edit; run python -m savgs_rig.sim.rig.generate). See models/README.md.")
    return _serialise(root, header)


def scene_xml(cfg: Configuration, exciter: str, models_dir: Path) -> str:
    """A scene including the rig with ``exciter`` under the tyre, as MJCF text."""
    rig = mb.build_rig(cfg, exciter=None)
    spec = mb.build_spec(cfg, exciter=exciter, mesh_mode="files", car=False)
    spec.modelfiledir = str(models_dir)
    exc = _annotate(spec.to_xml(), _comments(cfg, rig))
    tag = cfg.name.lower()
    root = ET.Element("mujoco", {"model": f"scene_{exciter}_{tag}"})
    root.append(ET.Element("include", {"file": rig_filename(cfg)}))
    root.append(ET.Element("statistic", {"center": "0 0.06 0.03", "extent": "0.3"}))
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "headlight", {"diffuse": "0.6 0.6 0.6", "ambient": "0.3 0.3 0.3",
                                     "specular": "0 0 0"})
    ET.SubElement(vis, "global", {"azimuth": "150", "elevation": "-20"})
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", {"type": "2d", "name": "groundplane", "builtin": "checker",
                                     "rgb1": "0.25 0.3 0.35", "rgb2": "0.2 0.25 0.3",
                                     "width": "300", "height": "300"})
    ET.SubElement(asset, "material", {"name": "groundplane", "texture": "groundplane",
                                      "texrepeat": "8 8", "reflectance": "0.1"})
    for el in exc.find("asset") if exc.find("asset") is not None else []:
        asset.append(el)
    wb = ET.SubElement(root, "worldbody")
    ET.SubElement(wb, "light", {"pos": "0.2 0.3 0.6", "dir": "-0.3 -0.4 -1",
                                "directional": "true"})
    z_floor = meshes.RAIL_Z[0] - 0.010
    ET.SubElement(wb, "geom", {"name": "floor", "class": "visual", "type": "plane",
                               "size": "0.4 0.4 0.01", "pos": f"0 0.06 {z_floor:g}",
                               "material": "groundplane"})
    for el in exc.find("worldbody"):
        wb.append(el)
    sensor = exc.find("sensor")
    if sensor is not None:
        root.append(sensor)
    what = {"cam": "the eccentric cam of the thesis (the default exciter for the bump)",
            "post": "the road post (a plate driven along any road height z_r(t))"}[exciter]
    header = (f"savgs-rig {cfg.name} scene: the rig on {what}; generated by"
              " savgs_rig.sim.rig.generate (do not edit). Load this file, e.g."
              f" python -m mujoco.viewer --mjcf=models/{scene_filename(cfg, exciter)}")
    return _serialise(root, header)


def readme(cfgs: list[Configuration]) -> str:
    """models/README.md: how each number in the models was derived."""
    lines = [
        "# Models",
        "",
        "Generated by `python -m savgs_rig.sim.rig.generate` (`savgs_rig/sim/rig/generate.py`)",
        "from `savgs_rig/vehicle/configuration.py` through `savgs_rig/sim/rig/builder.py`: do not",
        "edit by hand;",
        "`tests/test_mjcf.py` fails when these files differ from what the generator writes.",
        "The simulations build the same model in memory (full precision); these files print",
        "numbers to MuJoCo's 6 significant digits.",
        "",
        "| file | contents |",
        "|---|---|",
    ]
    for cfg in cfgs:
        lines += [
            f"| `{rig_filename(cfg)}` | {cfg.name} rig: base, car, strut, loop, link, sensors |",
            f"| `{scene_filename(cfg, 'cam')}` | includes the rig, adds the eccentric cam |",
            f"| `{scene_filename(cfg, 'post')}` | includes the rig, adds the road post |",
        ]
    lines += [
        "",
        "Frames: world x longitudinal (all suspension hinges turn about it), y outboard, z up;",
        "the thesis's y-z plane with the lower-arm pivot D at the origin of the car's frame.",
        "The rig is built at its static equilibrium (lower arm at the table's angle, link at",
        "nominal): every hinge coordinate is zero there. The exciter's surface is at z = 0.",
        "",
        "## How each number was derived",
        "",
        "| number | value | source |",
        "|---|---|---|",
    ]
    for cfg in cfgs:
        rig = mb.build_rig(cfg, exciter=None)
        st, lay, ms = rig.statics, rig.layout, rig.masses
        a, d = cfg.alpha_la_eq, cfg.nominal_link
        n = cfg.name
        lines += [
            f"| {n} hard points A-I | {_mm(cfg.ad)} lower arm, ... | SPEC section 2 tables,"
            " `kinematics.points(cfg, alpha_la_eq, nominal)` |",
            f"| {n} strut k, c | {cfg.k_sus:g} N/m, {cfg.c_sus:g} N s/m | thesis Tables 2.1-2.2 |",
            f"| {n} strut free length | {_mm(st.free_length)} | eq. 3.7 with the static force"
            f" {st.strut_force:.4f} N solved from the model's statics (m_s g/|R| ="
            f" {kin.static_strut_force(cfg, a, d):.4f} N plus {st.extra_strut_force * 1e3:.3f}"
            " mN from the arms' and knuckle's weight) |",
            f"| {n} strut range | {_mm(lay.strut_min)} to {_mm(lay.strut_max)} | length at the"
            f" thesis's maximum-deflection angle {math.degrees(cfg.alpha_la_max_defl):.4f} deg,"
            f" plus the stroke l_SD0 = {_mm(cfg.l_sd0)} (Table 3.1) |",
            f"| {n} lower-arm range | +-{math.degrees(lay.arm_range[1]):.4f} deg from"
            " equilibrium | compression: the thesis's maximum deflection; rebound: mirrored |",
            f"| {n} masses | chassis {ms.chassis:g}, link {ms.link:g}, arms {ms.lower_arm:g}"
            f" each, knuckle {ms.knuckle:g}, wheel {ms.wheel:g}, contact {ms.contact:g} kg |"
            f" Table 3.1: m_s = {cfg.m_s:g} kg, m_u = {cfg.m_u:g} kg, arms counted half each |",
            f"| {n} tyre | k_t {cfg.k_t:g} N/m, c_t {cfg.c_t:g} N s/m, springref"
            f" {_mm(st.tyre_springref)} | Table 3.1; springref = -(m_s + m_u) g / k_t,"
            f" g = {G_ACC} |",
        ]
    lines += [
        "| tyre sphere, cam radius | 20 mm, 36 mm | the cam lifts a sphere by e sin(theta) +"
        " sqrt(S^2 - e^2 cos^2 theta) - sqrt(S^2 - e^2), S = R + r; the last terms equal the"
        " thesis's h_e sin(theta) = 0.15 mm sin(theta) at the bump's peak for S = 56.3 mm |",
        "| cam eccentricity | 5 mm | h_CAM, thesis section 3.3.2; a scenario's road.h_cam_m"
        " builds a cam of that eccentricity (same radii) |",
        "| equality solref, solimp | (2 dt, 1), 0.9999 | stiffest allowed; loop residual under"
        " 1 um (NOTES-libraries.md, measured here) |",
        "| contact solref, solimp, condim | (2 dt, 1), 0.99, 1 | clean contact for a light"
        " contact body; frictionless so the track change slides freely |",
        "| exciter and link armature | 1e6 | prescribed motion: exciters through qpos/qvel,"
        " the link through qvel at control instants |",
        "| timestep | 5e-4 s | timestep study, notes/validation-multibody.md |",
        "",
    ]
    return "\n".join(lines)


def generate(root: Path = REPO_ROOT, cfgs: list[Configuration] | None = None) -> list[Path]:
    """Write meshes and models under ``root``; return the files written."""
    root = Path(root)
    cfgs = list(CONFIGURATIONS.values()) if cfgs is None else cfgs
    mesh_dir, models_dir = root / "meshes", root / "models"
    models_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for i, cfg in enumerate(cfgs):
        written += meshes.write_meshes(cfg, mesh_dir, common=(i == 0))
    for cfg in cfgs:
        files = {rig_filename(cfg): rig_xml(cfg, models_dir)}
        for ex in mb.EXCITERS:
            files[scene_filename(cfg, ex)] = scene_xml(cfg, ex, models_dir)
        for name, text in files.items():
            path = models_dir / name
            path.write_text(text)
            written.append(path)
    path = models_dir / "README.md"
    path.write_text(readme(cfgs))
    written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    """Regenerate under ROOT (default: the repository); print the files written.

    ``python -m savgs_rig.sim.rig.generate [ROOT] [--vehicle PATH ...]`` passes its
    arguments (``--vehicle``: build the models of these vehicle files instead of C1
    and C2; a bad file: one line on stderr, status 2); a caller such as the
    ``savgs-rig generate`` command calls ``main()`` for the repository.
    """
    import argparse

    from savgs_rig.errors import InputError
    from savgs_rig.vehicle.files import load_vehicle_file

    parser = argparse.ArgumentParser(prog="python -m savgs_rig.sim.rig.generate")
    parser.add_argument("root", nargs="?", type=Path, default=REPO_ROOT)
    parser.add_argument("--vehicle", action="append", default=None, metavar="PATH",
                        help="a vehicle file (repeatable); default: C1 and C2")
    args = parser.parse_args([] if argv is None else argv)
    try:
        cfgs = None if args.vehicle is None else \
            [load_vehicle_file(p).configuration for p in args.vehicle]
    except InputError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    for path in generate(args.root, cfgs):
        print(path.relative_to(args.root))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
