"""The rig loop's parts: the link-angle convention, the measurement, the typed diagnostics."""

import json
import math
from dataclasses import fields

import mujoco
import numpy as np
import pytest

from savgs_rig.model import roads
from savgs_rig.model.roads import CamBump
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.sim.rig.feedback import Measurement
from savgs_rig.sim.rig.layout import link_angle, link_qpos
from savgs_rig.sim.trace import CamCheck, RigDiagnostics
from savgs_rig.vehicle.configuration import C1, C2


@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
def test_link_hinge_is_zero_at_nominal_and_its_range_is_the_tables(cfg):
    # The hinge is built at nominal (qpos 0 there); its range is the table's link
    # range (case 2) in the same convention; the pair of conversions are inverses.
    assert link_qpos(cfg, cfg.nominal_link) == 0.0
    rig = mb.build_rig(cfg)
    j = rig.id(mujoco.mjtObj.mjOBJ_JOINT, "link_hinge")
    lo, hi = cfg.link_range_case2
    np.testing.assert_allclose(rig.model.jnt_range[j], [lo - cfg.nominal_link,
                                                       hi - cfg.nominal_link], rtol=0, atol=0)
    x = np.linspace(lo, hi, 7)
    np.testing.assert_allclose(link_angle(cfg, link_qpos(cfg, x)), x, rtol=0, atol=1e-15)


def test_measurement_at_equilibrium_is_the_statics():
    # At the settled equilibrium: no displacement, the link at nominal (pi/2 from
    # the minimal state, SPEC section 2), the strut force the statics solved for
    # (the settled pose differs from the build pose by micrometres: 1e-3 relative).
    rig = mb.build_rig(C1)
    eq = mbody.settle(rig)
    meas = Measurement(rig, eq.sensordata, "post").measure(eq.sensordata)
    assert meas["z_s"] == 0.0 and meas["z_u"] == 0.0
    assert meas["link_angle"] == pytest.approx(math.pi / 2, abs=1e-12)
    assert meas["strut_force"] == pytest.approx(rig.statics.strut_force, rel=1e-3)


def test_measurement_cam_road_is_roads_cam_road_height():
    # The measurement's scalar cam profile against the vectorised one in roads
    # (the one definition of the cam's road), at angles over a turn.
    rig = mb.build_rig(C1, exciter="cam")
    eq = mbody.settle(rig)
    m = Measurement(rig, eq.sensordata, "cam")
    i, sd = rig.sensors["exciter_pos"].start, eq.sensordata.copy()
    theta = np.linspace(-math.pi, math.pi, 13)
    got = []
    for th in theta:
        sd[i] = th
        got.append(m.measure(sd)["z_r"])
    expected = roads.cam_road_height(theta, eccentricity=rig.layout.cam_eccentricity)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)


def test_rig_diagnostics_summary_is_the_fields_with_the_cam_flattened():
    tr = mbody.simulate_multibody(C1, CamBump(), duration=0.5, exciter="cam",
                                  record_poses=False)
    dg = tr.rig_diagnostics
    assert isinstance(dg, RigDiagnostics) and isinstance(dg.cam, CamCheck)
    s = dg.summary()
    names = [f.name for f in fields(RigDiagnostics) if f.name != "cam"]
    cam_names = [f.name for f in fields(CamCheck)]
    assert set(s) == set(names) | set(cam_names)
    assert s["cam_servo_limits"]["stall_torque_nm"] == mb.MG996R_STALL_TORQUE
    assert s["steps"] == round(0.5 / mb.DEFAULT_TIMESTEP)
    json.dumps(s)  # plain values only
    # No array among the diagnostics; the series have the trace's length.
    assert not any(isinstance(v, np.ndarray) for v in s.values())
    assert set(tr.series) == {"z_r_formula", "dz_r_formula", "loop_residual",
                              "contact_force", "tyre_spring_force", "strut_length"}
    assert all(len(v) == len(tr.t) for v in tr.series.values())
    post = mbody.simulate_multibody(C1, CamBump(), duration=0.2, record_poses=False)
    assert post.rig_diagnostics.cam is None
    assert not any(k.startswith("cam_") for k in post.rig_diagnostics.summary())
