"""One definition of each reported quantity, with signs that tests can see.

References: eq. 3.3 (T_SL = -F dl_Sus/d alpha_SL, link_load's convention: the
torque the actuator applies, positive along increasing link rotation), in its
linear form T = F* Gamma (``link_load.link_torque_linear``, F* = m_s g - k_eq x1 -
c_eq dx1), the static preload m_s g Gamma of about 0.031 N m at nominal (SPEC
section 4), virtual work (the work the link actuator does while turning the link
slowly equals m_s g times the body's rise, int Gamma dd), and the end-stop
positions of the rig's build (``mjcf_builder.rig_layout``) mapped by the planar
kinematics (SPEC section 2).
"""

import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.hardware import link_load
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.model.roads import CamBump
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.linear import end_stops
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC

RAMP = 0.4  # rad of link rotation from nominal, over 2 s
FLAT = CamBump(start_periods=1000.0)  # a road at rest for the whole run


def ramp_run(cfg):
    class Ramp:
        dt = 1e-3

        def update(self, t, meas):
            return cfg.nominal_link + RAMP * min(t + self.dt, 2.0) / 2.0

    return mbody.simulate_multibody(cfg, FLAT, duration=3.0, exciter="post",
                                    controller=Ramp(), record_poses=False)


@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
def test_rig_link_torque_on_a_slow_ramp_is_eq_3_3(cfg):
    # The rig's drive torque (the armature's reaction, everything included) against
    # link_load.link_torque_linear on the rig's own states: measured within 0.14 %;
    # 0.5 % allowed (the arms' share of the strut force, R changing with the arm).
    tr = ramp_run(cfg)
    gam = kin.gamma_table(cfg)
    x = np.column_stack([tr.strut_defl, tr.tyre_defl, tr.dz_s, tr.dz_u])
    u = gam(tr.link_angle) * tr.link_speed  # u = Gamma dalpha (eq. 3.25)
    expected = link_load.link_torque_linear(cfg, x, u, tr.link_angle, gam)
    assert np.all(tr.link_torque > 0.0)  # the preload turns towards larger d (link_load)
    np.testing.assert_allclose(tr.link_torque, expected, rtol=5e-3)
    # At rest at nominal: the static preload, about m_s g Gamma = 0.031 / 0.034 N m.
    assert tr.link_torque[0] == pytest.approx(link_load.static_link_torque(cfg), rel=2e-3)
    assert tr.link_torque[0] == pytest.approx(
        cfg.m_s * G_ACC * kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link), rel=2e-3)
    # Power: torque times speed, positive while the actuator lifts the body. Its
    # integral is the work against the body's weight, m_s g int Gamma dd (virtual
    # work), measured within 0.11 %; 1 % allowed.
    assert np.all(tr.link_power[100:1900] > 0.0)
    work = float(np.trapezoid(tr.link_power, tr.t))
    rise = float(kin.actuator_stroke(cfg, np.array([cfg.nominal_link + RAMP]))[0])
    assert work == pytest.approx(cfg.m_s * G_ACC * rise, rel=0.01)
    assert tr.z_s[-1] == pytest.approx(rise, rel=0.02)


@pytest.fixture(scope="module")
def bump_c1_active():
    out = {}
    for model in ("multibody", "linear"):
        scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", [f"model={model}"])
        out[model] = runner.execute(scn)[:2]
    return out


def test_rig_actuator_load_is_the_rigs_own_link_torque(bump_c1_active):
    # The actuator model on the rig is loaded with T_SL = -F dl/d alpha from the
    # measured strut force (rig_control); the rig's drive torque is the physical
    # one. They agree to 1.3e-4 N m (control-period hold) of a 0.031 N m preload;
    # a sign slip in either is off by 0.062 N m.
    _, tr = bump_c1_active["multibody"]
    load = tr.series["actuator_load_torque"]
    assert np.max(np.abs(load - tr.link_torque)) < 1e-3
    assert np.mean(tr.link_torque) == pytest.approx(0.0312, rel=0.02)  # SPEC: ~0.031 N m
    assert np.corrcoef(load, tr.link_torque)[0, 1] > 0.99
    # Power's sign convention: torque times link speed, sample by sample.
    np.testing.assert_array_equal(tr.link_power, tr.link_torque * tr.link_speed)


def test_linear_link_torque_is_eq_3_3_and_matches_the_rig(bump_c1_active):
    setup, tr = bump_c1_active["linear"]
    cfg = setup.cfg
    lm = build_linear_model(cfg, k_eq_form=setup.scenario.k_eq_form)
    x = np.column_stack([tr.strut_defl, tr.tyre_defl, tr.dz_s, tr.dz_u])
    expected = link_load.link_torque_linear(cfg, x, tr.u, tr.link_angle, kin.gamma_table(cfg),
                                            lm.k_eq, lm.c_eq)
    # Same formula on the trace's states (one control step of hold: 1.4e-4 N m).
    assert np.max(np.abs(tr.link_torque - expected)) < 1e-3
    # At rest: F* = m_s g exactly, so T = m_s g Gamma(nominal) (SPEC: 0.031 N m).
    assert tr.link_torque[0] == pytest.approx(
        cfg.m_s * G_ACC * kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link), rel=1e-3)
    # The rig on the same scenario: same mean torque within 1 % (measured 0.16 %),
    # every sample within 2e-3 N m (measured 4.2e-4).
    _, rig = bump_c1_active["multibody"]
    lin_on_rig = np.interp(rig.t, tr.t, tr.link_torque)
    assert np.mean(rig.link_torque) == pytest.approx(np.mean(tr.link_torque), rel=0.01)
    assert np.max(np.abs(rig.link_torque - lin_on_rig)) < 2e-3


@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
def test_linear_end_stops_sit_where_the_rig_has_them(cfg):
    # The arm's compression stop is the thesis's maximum-deflection angle (-10.52 /
    # -9.87 deg, SPEC section 2), its rebound stop the mirror angle; the body-to-wheel
    # travel that reaches an arm angle a is -(I_z(a) - I_z(a_eq)) (eq. 3.17). The
    # strut's compression stop is its length at the maximum-deflection angle (so it
    # switches with the arm's), its extension stop l_SD0 = 18.095 mm above: reached in
    # rebound before the arm's mirrored stop. Each flag must switch between 0.98 and
    # 1.02 of the travel found here by root finding on the kinematics.
    from scipy.optimize import brentq

    a_eq, a_max = cfg.alpha_la_eq, cfg.alpha_la_max_defl
    assert math.degrees(a_max) == pytest.approx(-10.52 if cfg is C1 else -9.87, abs=2e-3)
    lay = mb.rig_layout(cfg)
    assert lay.strut_max - lay.strut_min == pytest.approx(18.095e-3, abs=1e-9)

    def travel(a):
        return -(kin.wheel_z(cfg, a) - kin.wheel_z(cfg, a_eq))

    a_ext = brentq(lambda a: kin.strut_length(cfg, a, cfg.nominal_link) - lay.strut_max,
                   a_eq, a_eq + lay.arm_range[1])
    comp, ext, reb = travel(a_max), travel(a_ext), travel(a_eq + lay.arm_range[1])
    assert comp < 0 < ext < reb  # compression: the wheel rises towards the body
    s = np.array([0.0, 0.98 * comp, 1.02 * comp, 0.98 * ext, 1.02 * ext, 0.98 * reb,
                  1.02 * reb])
    strut, arm = end_stops(cfg, s)
    np.testing.assert_array_equal(arm, [False, False, True, False, False, False, True])
    np.testing.assert_array_equal(strut, [False, False, True, False, True, True, True])
    # With the link turned the strut's length changes (|F(d) - E(a)|): at the case-2
    # minimal state (d = 0) the strut is about 4.7 mm longer than at nominal (SPEC
    # section 2), 0.39 / 1.13 mm (C1 / C2) short of its extension stop against 5.14 /
    # 5.88 mm at nominal, so half the nominal rebound travel to the stop reaches it
    # there and not at nominal.
    assert lay.strut_max - kin.strut_length(cfg, a_eq, 0.0) < 1.5e-3
    half = np.array([0.5 * ext])
    assert not end_stops(cfg, half, np.array([cfg.nominal_link]))[0][0]
    assert end_stops(cfg, half, np.array([0.0]))[0][0]


def test_passive_bump_reaches_no_stop_on_either_model(bump_c1_active):
    for model in ("multibody", "linear"):
        _, tr = bump_c1_active[model]
        assert tr.strut_stop is not None and tr.arm_stop is not None
        assert tr.strut_stop.shape == tr.t.shape and not np.any(tr.strut_stop | tr.arm_stop)


def test_a_diverging_run_summarises_mujoco_warnings_in_one_line(capsys):
    class Broken:
        def height(self, t):
            t = np.asarray(t, float)
            return np.where(t > 0.05, np.nan, 0.0)

        def velocity(self, t):
            return np.zeros_like(np.asarray(t, float))

    with pytest.raises(mbody.SimulationDiverged) as exc:
        mbody.simulate_multibody(C1, Broken(), duration=0.2)
    msg = str(exc.value)
    assert "\n" not in msg and "t = 0.0500 s" in msg
    # Counts per warning type (d.warning[i].number), and MuJoCo printed nothing.
    assert "badqpos x" in msg and "MuJoCo warning messages" in msg
    captured = capsys.readouterr()
    assert "Nan, Inf or huge value" not in captured.out + captured.err
