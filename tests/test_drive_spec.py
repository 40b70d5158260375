"""The link drive's and the rig controller's typed parameters (DriveSpec, not the
scenario), their public read-only state, and the one actuator stroke the rig's
controller state and its trace share."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.control.design import DriveSpec, design_for
from savgs_rig.control.link_drive import LinkDrive
from savgs_rig.hardware.link_load import LinearModelTorque
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig.control import RigController, measured_state
from savgs_rig.vehicle import kinematics as kin

ROOT = Path(__file__).resolve().parents[1]


def _setup(*overrides):
    scn, _, _ = load_scenario(ROOT / "scenarios" / "thesis-bump-c1.yaml", list(overrides))
    return runner.Setup(scenario=scn, cfg=runner.configuration_for(scn), road=runner.road_for(scn))


def test_setup_builds_the_drive_spec_from_the_scenario():
    setup = _setup("controller.link_range_deg=[10,170]", "controller.actuator=ideal",
                   "controller.command_speed_limit_rad_s=3.0")
    spec = setup.drive_spec
    assert spec.link_range == pytest.approx((math.radians(10), math.radians(170)), rel=1e-15)
    assert spec.actuator == "ideal" and spec.command_speed_limit == 3.0
    assert spec.cutoff_hz == setup.scenario.controller.cutoff_hz
    assert spec.nominal_link == setup.cfg.nominal_link
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.cutoff_hz = 1.0


def test_link_drive_takes_its_spec_and_exposes_its_state_read_only():
    cfg = _setup().cfg
    lm = build_linear_model(cfg)
    design = design_for(_setup().design_spec, lm)
    spec = DriveSpec(link_range=(0.5, 2.6), cutoff_hz=2.0, actuator="ideal",
                     command_speed_limit=4.0, nominal_link=cfg.nominal_link)
    drive = LinkDrive(spec, cfg, design, lm, 1e-3)
    assert drive.block.link_range == (0.5, 2.6) and drive.block.cutoff_hz == 2.0
    assert drive.block.speed_limit == 4.0
    assert drive.link_angle == cfg.nominal_link and drive.link_speed == 0.0
    # the default load is the linear model's per-step torque (link_load)
    assert isinstance(drive.load_torque.__self__, LinearModelTorque)
    u = drive.step(np.array([1e-3, 0.0, 0.05, 0.0]), 0)
    assert drive.link_angle == drive.arrays()["link_angle"][-1]
    assert u == pytest.approx(drive.gamma_table.at(drive.link_angle) * drive.link_speed,
                              rel=1e-15)
    with pytest.raises(AttributeError):
        drive.link_angle = 0.0


def test_rig_state_and_the_traces_stroke_are_one_definition():
    setup = _setup("model=multibody")
    scn = setup.scenario
    rc = RigController(setup.cfg, setup.drive_spec, setup.design_spec,
                       control_dt=scn.control_dt, timestep=scn.timestep_s,
                       k_eq_form=scn.k_eq_form)
    angles = np.random.default_rng(1).uniform(0.0, math.pi, 50)
    # the trace's strut deflection uses kinematics.actuator_stroke; the controller
    # its stroke table's scalar path: the same numbers
    np.testing.assert_array_equal(kin.actuator_stroke(setup.cfg, angles),
                                  [rc.stroke(float(a)) for a in angles])
    meas = {"z_s": 0.01, "z_u": 0.004, "z_r": 0.001, "dz_s": 0.2, "dz_u": -0.1,
            "link_angle": 1.9, "strut_force": 5.0}
    x = rc.state(meas)
    assert x == measured_state(meas, rc.stroke)
    assert x[0] == pytest.approx(0.006 - kin.actuator_stroke(setup.cfg, 1.9), rel=1e-14)
    assert x[1:] == (0.003, 0.2, -0.1)
    rc.update(0.0, meas)       # update forms the same state
    assert rc.states[-1] == x
