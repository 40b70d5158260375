"""Strut and rail friction on the rig (scenario field ``friction``).

Sources: the strut fit against Table 2.2's own numbers (thesis eq. 2.13-2.14) and an
independent least-squares solve (numpy.polyfit); the rig's dry friction against the
closed-form condition for sticking (a slide held by Coulomb friction F_r does not move
while the net force on it stays below F_r).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.results import metrics
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig import builder as mb
from savgs_rig.vehicle.configuration import (
    C1,
    G_ACC,
    strut_damping_from_test,
    strut_friction_from_test,
)

BUMP = "scenarios/thesis-bump-c1.yaml"


def test_strut_fit_is_the_least_squares_line_through_table_2_2():
    fit = strut_friction_from_test()
    v = np.array([lv[0] for lv in fit.levels.values()])
    f = np.array([lv[1] for lv in fit.levels.values()])
    slope, intercept = np.polyfit(v, f, 1)  # an independent least-squares solve
    assert fit.viscous_ns_per_m == pytest.approx(slope, rel=1e-12)
    assert fit.coulomb_n == pytest.approx(intercept, rel=1e-12)
    # The numbers the fit gives (documented in FrictionSpec and the README).
    assert fit.coulomb_n == pytest.approx(0.425, abs=5e-4)
    assert fit.viscous_ns_per_m == pytest.approx(28.9, abs=0.05)
    # Each level's F / v is the thesis's per-level damping (Table 2.2: 50.290, 41.099,
    # 35.4 N s/m), and their mean its 42.265.
    mean_c, per_level = strut_damping_from_test()
    for mass_g, (speed, force) in fit.levels.items():
        assert force / speed == pytest.approx(per_level[mass_g], rel=1e-12)
        assert force == pytest.approx(mass_g * 1e-3 * G_ACC, rel=1e-12)
    assert [round(c, 1) for c in per_level.values()] == [50.3, 41.1, 35.4]
    # The line explains the spread: residuals are under 0.06 N of 0.9-2.2 N loads.
    assert np.max(np.abs(f - (intercept + slope * v))) < 0.06


def test_friction_lands_on_the_compiled_model_and_in_the_summary(tmp_path):
    fr = mb.RigFriction(strut_coulomb_n=0.4, strut_viscous_ns_per_m=29.0, rail_coulomb_n=0.05)
    rig = mb.build_rig(C1, exciter="post", friction=fr)
    strut = rig.id(mb.mujoco.mjtObj.mjOBJ_TENDON, "strut")
    assert rig.model.tendon_frictionloss[strut] == 0.4
    assert rig.model.tendon_damping[strut] == 29.0
    assert rig.model.dof_frictionloss[rig.dof["chassis_z"]] == 0.05
    plain = mb.build_rig(C1, exciter="post")
    assert plain.model.tendon_frictionloss[strut] == 0.0
    assert plain.model.tendon_damping[strut] == C1.c_sus
    out = tmp_path / "o"
    assert main(["run", BUMP, "--no-record", "--out", str(out), "--set", "duration_s=1",
                 "--set", "controller.type=passive", "--set", "friction.strut=table_2_2",
                 "--set", "friction.rail_coulomb_N=0.02"]) == 0
    s = json.loads((out / "summary.json").read_text())
    fit = strut_friction_from_test()
    assert s["friction"] == {"strut": "table_2_2", "strut_coulomb_N": fit.coulomb_n,
                             "strut_viscous_Ns_per_m": fit.viscous_ns_per_m,
                             "rail_coulomb_N": 0.02, "sticks": False}
    out2 = tmp_path / "o2"
    assert main(["run", BUMP, "--no-record", "--out", str(out2), "--set", "duration_s=1",
                 "--set", "controller.type=passive"]) == 0
    assert json.loads((out2 / "summary.json").read_text())["friction"] is None


def test_the_linear_model_refuses_friction(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", BUMP, "--no-record", "--out", str(out), "--set", "model=linear",
                 "--set", "friction.strut=table_2_2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "friction" in err[0] and not out.exists()


def test_rail_friction_above_the_spring_force_change_nearly_holds_the_body():
    # Closed form: the bump moves the wheel by at most 3.48 mm, so the force the
    # suspension puts on the chassis changes by at most about k_eq * 3.48 mm + c_eq *
    # peak speed (~1.4 N + 0.5 N); a rail friction of 2 N or more would hold a real
    # chassis still. MuJoCo's dry friction is a soft constraint that creeps
    # (builder.apply_friction): measured, the chassis keeps 17 % of its free travel and
    # 5.5 % of its rms acceleration, the same at 2 and 5 N (creep, not slip: beyond the
    # threshold more friction changes nothing).
    free = runner.execute(load_scenario(BUMP, ["controller.type=passive"])[0])[1]
    held = {f: runner.execute(load_scenario(BUMP, ["controller.type=passive",
                                                   f"friction.rail_coulomb_N={f}"])[0])[1]
            for f in (2, 5)}
    for tr in held.values():
        assert metrics.rms(tr.body_acc) < 0.08 * metrics.rms(free.body_acc)
        assert np.max(np.abs(tr.z_s)) < 0.25 * np.max(np.abs(free.z_s))
    np.testing.assert_allclose(held[2].z_s, held[5].z_s, atol=1e-9)


def test_strut_friction_and_a_strut_damping_override_are_refused_together(tmp_path, capsys):
    # friction.strut replaces c_sus by the fit's viscous part: an explicit c_sus would
    # be recorded but not applied.
    assert main(["run", BUMP, "--no-record", "--out", str(tmp_path / "o"),
                 "--set", "friction.strut=table_2_2",
                 "--set", "vehicle.c_sus_Ns_per_m=40"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vehicle.c_sus_Ns_per_m" in err[0]
