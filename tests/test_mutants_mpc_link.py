"""MpcLink.command: the state the MPC is handed and how its decision becomes the
actuator's command, per actuator model (mutation run on control/mpc_link.py: 94 of 410
mutants survived, most of them in ``command``; the runs in tests/test_mpc_run.py are too
slow for mutmut's selection).

The MPC is replaced by a spy that records what it is called with and returns a chosen
decision, so each branch is checked against the formulas the module states: xi = [x,
s(alpha)/Gamma0] (plus the gear speed, the equivalent angle's difference over the last
control step, for the torque servo model); the servo's command is the link angle of
mu + mu_offset, its u Gamma0 (Cv xi + Dv mu); a speed-commanded link turns at v
Gamma0 / Gamma(alpha), clipped to the actuator's speed (counted); the DC motor's
command adds the load droop back, d T / g, and starts from its encoder's angle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.control.design import DesignSpec, DriveSpec, MpcSpec, design_for
from savgs_rig.control.link_drive import LinkDrive
from savgs_rig.model import plant
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1

DT = 0.004
X = (1.3e-3, -2.1e-4, 0.037, -0.052)          # distinct entries: a swap shows
ANGLE = C1.nominal_link + math.radians(3.0)   # off nominal: Gamma(alpha) != Gamma0


class Spy:
    """Stands in for MpcController: records (xi, w) and returns ``decision``."""

    def __init__(self, decision: float):
        self.decision = decision
        self.calls: list[tuple] = []

    def step(self, xi, w):
        self.calls.append((tuple(xi), w))
        return self.decision


def _link(actuator, decision, spy=True, range_deg=(20, 160), **mpc_fields):
    lm = plant.build_linear_model(C1)
    spec = DesignSpec(kind="mpc", weights=(1.0, 1e4, 1e4), regularisation=1e-6,
                      cutoff_hz=0.7)
    drive = DriveSpec(link_range=tuple(math.radians(v) for v in range_deg), cutoff_hz=0.7,
                      actuator=actuator, command_speed_limit=None,
                      nominal_link=C1.nominal_link,
                      mpc=MpcSpec(horizon_s=0.04, step_s=DT, **mpc_fields))
    link = LinkDrive(drive, C1, design_for(spec, lm), lm, DT).mpc
    if spy:
        link.mpc = Spy(decision)
    return link


@pytest.mark.parametrize("actuator", ["ideal", "servo_ideal", "mg996r", "dc_thesis"])
def test_the_mpc_is_handed_the_state_and_the_equivalent_angle(actuator):
    link = _link(actuator, 0.0)
    link.command(X, ANGLE, 0)
    (xi, w), = link.mpc.calls
    assert xi[:5] == (*X, link.equivalent(ANGLE))
    # the hobby servo's default QP model (torque) carries the gear speed, 0 at the start
    assert xi[5:] == ((0.0,) if actuator == "mg996r" else ())
    assert w is None                      # no preview
    # the equivalent angle is s(alpha) / Gamma0, s the stroke integral of Gamma
    s = kin.stroke_table(C1).at(ANGLE)
    assert link.equivalent(ANGLE) == pytest.approx(s / link.model.gamma0, rel=1e-6)


def test_the_mpc_is_called_once_a_frame_and_its_decision_held():
    link = _link("mg996r", 0.01)
    for k in range(2 * link.calls_every):
        link.command(X, ANGLE, k)
    assert link.calls_every == 5           # 20 ms frames of 4 ms steps
    assert len(link.mpc.calls) == 2


def test_the_torque_servo_model_gets_the_gear_speed_of_the_last_control_step():
    link = _link("mg996r", 0.0, servo_model="torque")
    angles = ANGLE + np.radians([0.0, 0.2, 0.5, 0.9, 1.4, 2.0])
    for k, a in enumerate(angles):
        link.command(X, float(a), k)
    first, second = link.mpc.calls
    assert first[0][5] == 0.0              # no previous step: no speed
    expected = (link.equivalent(angles[5]) - link.equivalent(angles[4])) / DT
    assert second[0][:5] == (*X, link.equivalent(angles[5]))
    assert second[0][5] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("model", ["first_order", "torque"])
def test_the_servo_command_is_the_decisions_link_angle_and_its_u_the_loops_speed(model):
    mu = 0.013
    link = _link("mg996r", mu, servo_model=model)
    angle_cmd, speed_cmd, u = link.command(X, ANGLE, 0)
    m = link.model
    xi = np.array(link.mpc.calls[0][0])
    assert angle_cmd == pytest.approx(link.link_angle(mu + m.mu_offset), rel=1e-14)
    assert speed_cmd == 0.0
    v = float(m.Cv @ xi) + m.Dv * mu
    assert u == pytest.approx(m.gamma0 * v, rel=1e-12)
    assert m.Dv != 0.0 and abs(u) > 0.0


def test_a_speed_commanded_link_turns_at_the_plans_speed_through_gamma_alpha():
    v = 0.02                                     # equivalent speed [rad/s], inside the limit
    link = _link("servo_ideal", v)
    angle_cmd, speed_cmd, u = link.command(X, ANGLE, 0)
    g = kin.gamma_table(C1).at
    speed = v * link.model.gamma0 / g(ANGLE)
    assert speed_cmd == pytest.approx(speed, rel=1e-12)
    assert angle_cmd == pytest.approx(ANGLE + speed * DT, rel=1e-14)
    assert u == pytest.approx(link.model.gamma0 * v, rel=1e-14)
    assert link.clipped_steps == 0 and link.clip_max_excess == 0.0


def test_a_speed_past_the_actuators_limit_is_clipped_and_counted():
    link = _link("servo_ideal", 0.0)
    vmax = link.act.max_speed
    g = kin.gamma_table(C1).at(ANGLE)
    excess = (0.5, 2.0)
    for k, e in enumerate(excess):
        link.mpc.decision = -(vmax + e) * g / link.model.gamma0   # the link at -(vmax + e)
        angle_cmd, speed_cmd, u = link.command(X, ANGLE, k)
        assert speed_cmd == -vmax
        assert angle_cmd == pytest.approx(ANGLE - vmax * DT, rel=1e-14)
        # the commanded u is the clipped command's stroke rate, Gamma(alpha) (-vmax)
        assert u == pytest.approx(-vmax * g, rel=1e-9)
    assert link.clipped_steps == 2
    assert link.clip_max_excess == pytest.approx(max(excess), rel=1e-9)


def test_the_dc_motor_command_adds_the_load_droop_back_from_its_encoder_angle():
    v = 0.05
    link = _link("dc_thesis", v)
    act, m = link.act, link.model
    g = kin.gamma_table(C1).at(ANGLE)
    torque = 0.031
    angle_cmd, speed_cmd, u = link.command(X, ANGLE, 0, torque=torque)
    xi = np.array(link.mpc.calls[0][0])
    v_plan = float(m.Cv @ xi) + m.Dv * v
    speed = (v_plan * m.gamma0 / g + act.load_droop * torque) / act.speed_gain
    assert speed_cmd == pytest.approx(speed, rel=1e-12)
    assert angle_cmd == pytest.approx(link.actuator.measured_angle() + speed * DT, rel=1e-14)
    assert u == pytest.approx(m.gamma0 * v_plan, rel=1e-12)
    # without a measured torque: the QP's linearised torque T0 + Ct xi + Dt mu
    link2 = _link("dc_thesis", v)
    _, speed2, _ = link2.command(X, ANGLE, 0)
    t_lin = m.T0 + float(m.Ct @ xi) + m.Dt * v
    assert speed2 == pytest.approx((v_plan * m.gamma0 / g + act.load_droop * t_lin)
                                   / act.speed_gain, rel=1e-12)
    assert act.load_droop != 0.0 and m.Dt != 0.0 and t_lin != torque


class _Road:
    """A smooth road [m] of time [s]: its preview is checkable by hand."""

    @staticmethod
    def height(t):
        return 1e-3 * np.sin(3.0 * np.asarray(t)) + 2e-4 * np.asarray(t)


def test_the_preview_is_the_roads_mean_velocity_over_each_step_ahead_of_now():
    lm = plant.build_linear_model(C1)
    spec = DesignSpec(kind="mpc_preview", weights=(1.0, 1e4, 1e4), regularisation=1e-6,
                      cutoff_hz=0.7)
    drive = DriveSpec(link_range=(math.radians(20), math.radians(160)), cutoff_hz=0.7,
                      actuator="servo_ideal", command_speed_limit=None,
                      nominal_link=C1.nominal_link,
                      mpc=MpcSpec(horizon_s=0.04, step_s=DT, preview_s=0.02))
    link = LinkDrive(drive, C1, design_for(spec, lm), lm, DT, road=_Road()).mpc
    link.mpc = Spy(0.0)
    k = 7
    link.command(X, ANGLE, k)
    (_, w), = link.mpc.calls
    t = k * DT + DT * np.arange(6)                  # now, and 5 steps of 4 ms ahead
    expected = np.diff(_Road.height(t)) / DT
    assert link.preview_steps == 5 and w.shape == (10,)
    np.testing.assert_allclose(w[:5], expected, rtol=1e-12)
    assert np.all(w[5:] == 0.0)                     # zero past the preview


@pytest.mark.parametrize("range_deg", [(20, 160), (20, 100), (80, 160)])
def test_the_plans_range_is_inset_by_two_primal_tolerances(range_deg):
    # mpc_link.RANGE_MARGIN_TOLS: 2 eps (s_delta + |delta|_max) inside each end of the
    # equivalent range (the link's range through kinematics' stroke, EquivalentLink);
    # ranges whose far end is below and above nominal
    from savgs_rig.control.mpc_link import RANGE_MARGIN_TOLS

    link = _link("servo_ideal", 0.0, spy=False, range_deg=range_deg, eps=1e-4)
    d_lo, d_hi = link.link.delta_range
    inset = 2.0 * 1e-4 * (link.model.scale_x[4] + max(-d_lo, d_hi))
    assert RANGE_MARGIN_TOLS == 2.0
    assert link.mpc.delta_range == pytest.approx((d_lo + inset, d_hi - inset), rel=1e-15)
    assert d_lo == pytest.approx(link.equivalent(math.radians(range_deg[0])), rel=1e-12)
    assert d_hi == pytest.approx(link.equivalent(math.radians(range_deg[1])), rel=1e-12)


@pytest.mark.parametrize("frac", [1e-6, 1.0])
def test_the_input_weight_is_its_fraction_of_the_output_costs_trace(monkeypatch, frac):
    # controller.mpc.input_weight is a fraction of trace(Cy' W Cy) on the scaled model:
    # the output cost alone, without the body-velocity regularisation or the angle
    # weight (stage_cost's Q before them), W = diag(r1, r2, r3)
    from savgs_rig.control import mpc_link

    seen = {}
    real = mpc_link.MpcController

    def spy(*args, **kw):
        seen.update(kw)
        return real(*args, **kw)

    monkeypatch.setattr(mpc_link, "MpcController", spy)
    link = _link("servo_ideal", 0.0, spy=False, input_weight=frac, angle_weight=1e-3)
    sm = link.model.scaled()
    W = np.diag([1.0, 1e4, 1e4])                    # _link's weights
    expected = frac * float(np.trace(sm.Cy.T @ W @ sm.Cy))
    assert seen["input_weight"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("cost", ["sampled", "integrated"])
def test_the_mpc_plans_with_the_cost_its_spec_asks(cost):
    # MpcSpec.cost reaches the prediction model (control/qp_model.py: the integrated
    # cost carries its form Yg, the sampled none) and the MPC's own stage cost, and the
    # diagnostics name it (mutation: the cost dropped from prediction_model's call).
    link = _link("ideal", 0.0, spy=False, cost=cost)
    assert link.model.cost == cost
    assert (link.mpc.scaled_model.Yg is not None) == (cost == "integrated")
    assert link.diagnostics()["cost"] == cost


def test_the_mpc_refuses_a_model_kind_it_has_no_drive_for(monkeypatch):
    # servo_exact is the bound's model (its rows leave out the road's part): an MPC
    # built on it would have no drive for its gear state, so it is refused, naming it.
    from savgs_rig.control import mpc_link
    from savgs_rig.control.qp_model import servo_exact_link

    monkeypatch.setattr(mpc_link, "actuator_model", lambda *a, **k: servo_exact_link())
    with pytest.raises(ValueError, match="no link drive for the QP model kind "
                                         "'servo_exact'"):
        _link("mg996r", 0.0, spy=False)


@pytest.mark.parametrize("actuator", ["mg996r", "dc_thesis", "servo_ideal"])
def test_the_drive_reports_the_plans_u_as_its_commanded_u(actuator):
    # LinkDrive._mpc_step: commanded_u, what the state feed is told, is the plan's u
    # (MpcLink.command's third value), not the actuator's achieved one. On the rig the
    # physical servo's actuator object only passes the pulse on (sim/rig/servo_command
    # ServoPulse: the speed it returns is the command's, 0 for the MPC's positions), so
    # the achieved u there is 0: before commanded_u the rig's filter was told u = 0 on
    # every step (notes/hardware-sensors.md).
    from types import SimpleNamespace

    from savgs_rig.sim.rig.servo_command import ServoPulse

    lm = plant.build_linear_model(C1)
    spec = DesignSpec(kind="mpc", weights=(1.0, 1e4, 1e4), regularisation=1e-6,
                      cutoff_hz=0.7)
    drive = DriveSpec(link_range=(math.radians(20), math.radians(160)), cutoff_hz=0.7,
                      actuator=actuator, command_speed_limit=None,
                      nominal_link=C1.nominal_link, mpc=MpcSpec(horizon_s=0.04, step_s=DT))
    d = LinkDrive(drive, C1, design_for(spec, lm), lm, DT)
    d.mpc.mpc = Spy(0.01)
    seen = []
    command = d.mpc.command

    def record(*args, **kwargs):
        seen.append(command(*args, **kwargs))
        return seen[-1]

    d.mpc.command = record
    achieved = d.step(X, 0)
    assert d.commanded_u == seen[-1][2] and abs(d.commanded_u) > 1e-9
    # the achieved u is the actuator's: Gamma at the link's angle times its speed
    assert achieved == pytest.approx(kin.gamma_table(C1).at(d.link_angle) * d.link_speed,
                                     rel=1e-12)
    if actuator == "mg996r":
        d.use_actuator(ServoPulse(d.actuator, SimpleNamespace(name="the rig's servo")))
        assert d.step(X, 5) == 0.0            # the pulse's speed: what the rig returns
        assert d.commanded_u == seen[-1][2] and abs(d.commanded_u) > 1e-9


@pytest.mark.parametrize("torque", [0.0, 0.3, -1.0])
def test_a_clipped_dc_command_reports_the_clipped_commands_u(torque):
    # MpcLink.command on the DC motor: the command adds the droop back, (v Gamma0 /
    # Gamma + d T) / g; past the no-load speed it is clipped, and the commanded u is
    # then the clipped command's stroke rate, Gamma(alpha) (g cmd - d T) (review12: it
    # scaled the plan's u, wrong by Gamma d T (1 - vmax / |cmd|): +23 % at 1 N m).
    link = _link("dc_thesis", 0.0)
    act, m = link.act, link.model
    g = kin.gamma_table(C1).at(ANGLE)
    link.mpc.decision = 3.0 * act.max_speed * g / m.gamma0   # far past the limit
    angle_cmd, speed_cmd, u = link.command(X, ANGLE, 0, torque=torque)
    assert speed_cmd == pytest.approx(act.max_speed, rel=1e-12)
    assert link.clipped_steps == 1
    assert u == pytest.approx(g * (act.speed_gain * act.max_speed - act.load_droop * torque),
                              rel=1e-9)
