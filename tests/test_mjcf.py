"""The MJCF generator: committed models, masses, geometry, compile and step checks."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import generate
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC

ROOT = Path(__file__).resolve().parent.parent
CFGS = {"C1": C1, "C2": C2}


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("generated")
    generate.generate(out)
    return out


def test_committed_models_equal_generator_output(regenerated):
    # Golden test: models/ must be exactly what `python -m savgs_rig.sim.rig.generate` writes.
    for path in sorted((regenerated / "models").iterdir()):
        committed = ROOT / "models" / path.name
        assert committed.exists(), f"models/{path.name} is not committed"
        assert committed.read_text() == path.read_text(), (
            f"models/{path.name} differs from the generator's output; run "
            f"python -m savgs_rig.sim.rig.generate")


def test_committed_meshes_equal_generator_output(regenerated):
    # Meshes: same vertices and faces (to 1e-9 m, so a libm's last bit does not fail it).
    for path in sorted((regenerated / "meshes").iterdir()):
        committed = ROOT / "meshes" / path.name
        assert committed.exists(), f"meshes/{path.name} is not committed"
        a, b = trimesh.load(committed), trimesh.load(path)
        assert a.faces.shape == b.faces.shape and np.array_equal(a.faces, b.faces), path.name
        np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-9, err_msg=path.name)


def _model_files():
    return sorted((ROOT / "models").glob("*.xml"))


@pytest.mark.parametrize("path", _model_files(), ids=lambda p: p.name)
def test_every_model_steps_one_second_without_warning(path):
    # Menagerie's model test: compile and step each file for 1 s; any MuJoCo warning
    # (instability, constraint overflow, bad inertia) fails it.
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, int(round(1.0 / m.opt.timestep)))
    counts = {mujoco.mjtWarning(i).name: d.warning[i].number
              for i in range(int(mujoco.mjtWarning.mjNWARNING))}
    assert all(v == 0 for v in counts.values()), counts
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("name", ["C1", "C2"])
@pytest.mark.parametrize("exciter", ["cam", "post"])
def test_scene_file_matches_the_runtime_model(name, exciter):
    # The committed scene (6 significant digits) and the in-memory model (full
    # precision) are the same rig: masses to 1e-5 (6 digits), positions to 1 um, the strut's
    # free length to 0.1 um, the sensors in the same order.
    cfg = CFGS[name]
    rig = mb.build_rig(cfg, exciter=exciter)
    a = rig.model
    b = mujoco.MjModel.from_xml_path(str(ROOT / "models" / generate.scene_filename(cfg, exciter)))
    assert (a.nq, a.nv, a.nsensordata, a.neq, a.ntendon) == (b.nq, b.nv, b.nsensordata,
                                                              b.neq, b.ntendon)
    for i in range(a.nbody):
        name_i = mujoco.mj_id2name(a, mujoco.mjtObj.mjOBJ_BODY, i)
        j = mujoco.mj_name2id(b, mujoco.mjtObj.mjOBJ_BODY, name_i)
        assert a.body_mass[i] == pytest.approx(b.body_mass[j], rel=1e-5), name_i
        np.testing.assert_allclose(a.body_pos[i], b.body_pos[j], atol=1e-6, err_msg=name_i)
    for i in range(a.nsite):
        name_i = mujoco.mj_id2name(a, mujoco.mjtObj.mjOBJ_SITE, i)
        j = mujoco.mj_name2id(b, mujoco.mjtObj.mjOBJ_SITE, name_i)
        np.testing.assert_allclose(a.site_pos[i], b.site_pos[j], atol=1e-6, err_msg=name_i)
    assert a.tendon_lengthspring[0][0] == pytest.approx(b.tendon_lengthspring[0][0], abs=1e-7)
    np.testing.assert_array_equal(a.sensor_type, b.sensor_type)
    assert a.opt.timestep == b.opt.timestep == mb.DEFAULT_TIMESTEP


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_masses_add_up_to_table_3_1(name):
    # Table 3.1: m_s = 0.46 kg on the rail, m_u = 0.19 kg unsprung; the arms count half
    # each, so the tyre carries exactly (m_s + m_u) g.
    cfg = CFGS[name]
    rig = mb.build_rig(cfg, exciter="post")
    ms = rig.masses
    assert ms.sprung == pytest.approx(cfg.m_s, abs=1e-12)
    assert ms.unsprung == pytest.approx(cfg.m_u, abs=1e-12)
    m = rig.model
    car = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in
           ("chassis", "link", "lower_arm", "upper_arm", "knuckle", "wheel")]
    assert float(np.sum(m.body_mass[car])) == pytest.approx(cfg.m_s + cfg.m_u, abs=1e-12)
    # Statics: the tyre load is that weight, and the tyre spring's reference is
    # -(m_s + m_u) g / k_t (Table 3.1's static deflection y3_max = 2.19 mm).
    assert rig.statics.tyre_force == pytest.approx((cfg.m_s + cfg.m_u) * G_ACC, rel=1e-9)
    assert -rig.statics.tyre_springref == pytest.approx(cfg.y3_max, abs=0.01e-3)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_build_pose_is_the_kinematic_equilibrium_pose(name):
    # Hard points come from kinematics.points at the table's equilibrium angle: the
    # loop's two B sites coincide at qpos0, the strut's length is eq. 3.11's.
    cfg = CFGS[name]
    rig = mb.build_rig(cfg, exciter="cam")
    m = rig.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    s = rig.sensors
    gap = d.sensordata[s["loop_knuckle"]] - d.sensordata[s["loop_upper"]]
    assert np.linalg.norm(gap) < 1e-12
    assert d.ten_length[0] == pytest.approx(
        kin.strut_length(cfg, cfg.alpha_la_eq, cfg.nominal_link), abs=1e-12)
    # Wheel centre I in the world: y = I_y, z = tyre radius (exciter surface at z = 0).
    p = kin.points(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    np.testing.assert_allclose(d.sensordata[s["wheel_pos"]], [0.0, p.I[0], mb.TYRE_RADIUS],
                               atol=1e-12)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_strut_stops_are_the_thesis_travel(name):
    # The thesis's maximum-deflection arm angle gives a 71.75 mm strut for both
    # configurations (its compression stop); l_SD0 = 18.095 mm above it (Table 3.1).
    cfg = CFGS[name]
    lay = mb.rig_layout(cfg)
    assert lay.strut_min == pytest.approx(71.75e-3, abs=0.005e-3)
    assert lay.strut_max - lay.strut_min == pytest.approx(18.095e-3, abs=1e-12)
    m = mb.build_rig(cfg, exciter=None).model
    np.testing.assert_allclose(m.tendon_range[0], [lay.strut_min, lay.strut_max], atol=1e-12)
    lo, hi = m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "lower_arm_hinge")]
    assert lo == pytest.approx(cfg.alpha_la_max_defl - cfg.alpha_la_eq, abs=1e-12)


def test_upper_arm_too_short_raises_geometry_error_naming_lengths():
    # Issue 3: a geometry that cannot close gives a GeometryError naming the lengths.
    bad = C1.with_changes(bc=0.040)
    with pytest.raises(kin.GeometryError, match=r"upper arm BC = 40\.0000 mm"):
        mb.build_rig(bad)


def test_unknown_exciter_lists_choices():
    with pytest.raises(ValueError, match="valid: cam, post"):
        mb.build_spec(C1, exciter="shaker")


def test_cam_radii_reproduce_the_thesis_offset_h_e():
    # The cam lifts the tyre sphere by e sin + (sqrt(S^2 - e^2 cos^2) - sqrt(S^2 - e^2));
    # at the bump's peak the second term must be the thesis's h_e sin = 0.15 mm sin
    # to within 5 % (it sets how well the cam follows eq. 3.69).
    e, s = mb.CAM_ECCENTRICITY, mb.CAM_RADIUS + mb.TYRE_RADIUS
    th = 2 * 0.3708
    extra = math.sqrt(s**2 - (e * math.cos(th))**2) - math.sqrt(s**2 - e**2)
    assert extra == pytest.approx(0.15e-3 * math.sin(th), rel=0.05)


def test_one_mg996r_definition_and_no_unused_link_actuator():
    # SPEC section 10: the MG996R at 4.8 V, 0.17 s/60 deg (6.16 rad/s) and 9.4 kgf cm
    # (0.922 N m); the cam check and the link's servo model use the same numbers.
    from savgs_rig.hardware.actuators import ServoMG996R

    lim = ServoMG996R().limits
    assert mb.MG996R_NO_LOAD_SPEED == pytest.approx((math.pi / 3) / 0.17, rel=1e-12)
    assert mb.MG996R_STALL_TORQUE == pytest.approx(9.4 * 0.0980665, rel=1e-12)
    assert (mb.MG996R_NO_LOAD_SPEED, mb.MG996R_STALL_TORQUE) == (lim.max_speed, lim.max_torque)
    # The link is driven kinematically (qvel at control instants): no actuator in the
    # model, and the committed file says so.
    assert mb.build_rig(C1, exciter="cam").model.nu == 0
    text = (ROOT / "models" / "savgs_rig_c1.xml").read_text()
    assert "<motor" not in text and "<general" not in text and "its qvel is set" in text


def test_cam_of_another_eccentricity_is_built_with_it():
    # The cam's axis sits so that the tyre sphere rests on the disc at z = r:
    # axis height r - sqrt(S^2 - e^2); the disc's centre is e from the axis.
    e, s = 2.5e-3, mb.CAM_RADIUS + mb.TYRE_RADIUS
    rig = mb.build_rig(C1, exciter="cam", cam_eccentricity=e)
    m = rig.model
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "cam")
    disc = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "cam_disc")
    assert m.body_pos[cam][2] == pytest.approx(mb.TYRE_RADIUS - math.sqrt(s**2 - e**2), abs=1e-12)
    assert m.geom_pos[disc][0] == pytest.approx(e, abs=1e-12)
    with pytest.raises(ValueError, match="eccentricity"):
        mb.rig_layout(C1, cam_eccentricity=0.05)
