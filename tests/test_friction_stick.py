"""Sticking friction on the rig (``RigFriction.stick``; notes/hardware-friction.md).

Coulomb's law (the closed form): a load below the friction level does not move the
joint at all. MuJoCo's friction is a soft constraint, so the rig's stuck joints
creep; the tests state how much, against MuJoCo's default softness, which creeps
by millimetres (builder.apply_friction).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.paths import REPO_ROOT
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import equilibrium as eqm
from savgs_rig.vehicle.configuration import CONFIGURATIONS

C1 = CONFIGURATIONS["C1"]


@pytest.fixture(scope="module")
def equilibrium():
    return eqm.settle(mb.build_rig(C1, exciter="post"))


def _push(eq, friction, force: float, seconds: float = 1.0):
    """A constant upward force [N] on the chassis from the frictionless equilibrium;
    returns (rig, data, chassis travel [m], strut length change [m])."""
    rig = mb.build_rig(C1, exciter="post", friction=friction)
    m = rig.model
    d = eqm.new_data(rig)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    d.xfrc_applied[rig.id(mujoco.mjtObj.mjOBJ_BODY, "chassis"), 2] = force
    z0, l0 = d.qpos[rig.qadr["chassis_z"]], d.sensordata[rig.sensors["strut_length"]][0]
    for _ in range(int(round(seconds / m.opt.timestep))):
        d.qpos[rig.qadr["post_z"]] = 0.0
        d.qvel[rig.dof["post_z"]] = 0.0
        mujoco.mj_step(m, d)
    return (rig, d, float(d.qpos[rig.qadr["chassis_z"]] - z0),
            float(d.sensordata[rig.sensors["strut_length"]][0] - l0))


def test_rail_friction_holds_the_chassis_against_a_load_below_it(equilibrium):
    # 1 N up on a chassis held by 2 N of rail friction: Coulomb says no motion. With
    # the sticking constraints the chassis creeps 1.09 um in 1 s (bar: 2 um); MuJoCo's
    # default softness lets it creep 1.5 mm (the frictionless rig rises 2.8 mm).
    _, _, free, _ = _push(equilibrium, None, 1.0)
    _, _, soft, _ = _push(equilibrium, mb.RigFriction(rail_coulomb_n=2.0), 1.0)
    _, _, held, _ = _push(equilibrium, mb.RigFriction(rail_coulomb_n=2.0, stick=True), 1.0)
    assert free > 2e-3
    assert soft > 0.3 * free             # the default creeps
    assert abs(held) < 2e-6


def test_strut_friction_holds_the_strut_against_a_load_below_it(equilibrium):
    # Table 2.2's fit, F_c = 0.425 N on the strut; a 0.2 N push on the chassis changes
    # the strut's force by less than F_c (checked: the friction row's force stays
    # inside +-F_c, i.e. it sticks). The stuck strut creeps 3.1 um in 1 s (bar 5 um);
    # with the default softness it moves 0.348 mm, 99 % of the frictionless 0.353 mm.
    fc = 0.425
    _, _, _, free = _push(equilibrium, None, 0.2)
    _, _, _, soft = _push(equilibrium, mb.RigFriction(strut_coulomb_n=fc), 0.2)
    rig, d, _, held = _push(equilibrium, mb.RigFriction(strut_coulomb_n=fc, stick=True), 0.2)
    rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON
    assert rows.sum() == 1 and abs(float(d.efc_force[rows][0])) < 0.99 * fc
    assert abs(free) > 3e-4 and abs(soft) > 0.9 * abs(free)
    assert abs(held) < 5e-6


def test_friction_with_the_physical_servo_keeps_the_wishbone_loop_closed():
    # The kinematic drive with these friction constraints opened the loop by up to
    # 10 um (notes/hardware-friction.md); driven through the physical servo the active
    # bump with strut (Table 2.2) and 0.05 N rail friction keeps it under 1 um
    # (measured 0.36 um), the friction recorded as sticking.
    scn, _, _ = load_scenario(REPO_ROOT / "scenarios" / "thesis-bump-c1.yaml",
                              ["controller.actuator=mg996r", "friction.strut=table_2_2",
                               "friction.rail_coulomb_N=0.05", "duration_s=4"])
    _, trace, _ = runner.execute(scn)
    assert trace.rig_diagnostics.link_control == "physical servo"
    assert float(np.max(trace.series["loop_residual"])) < 1e-6
    assert runner.friction_block(scn)["sticks"] is True
