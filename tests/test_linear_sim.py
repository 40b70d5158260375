"""The linear time-domain runner against an independent integration of eq. 3.45."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from savgs_rig import runner
from savgs_rig.model import linear_model as lmod
from savgs_rig.scenario import validate_scenario


def _scenario(**over):
    data = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 8.0,
            "timestep_s": 1e-3, "road": {"type": "bump"},
            "controller": {"type": "passive"}}
    data.update(over)
    return validate_scenario(data, "test")


@pytest.mark.parametrize("config", ["C1", "C2"])
def test_passive_bump_matches_adaptive_ode_solution(config):
    # Reference: scipy's RK45 at rtol 1e-9 on eq. 3.45 with the analytic road
    # velocity of eq. 3.71. The runner's ZOH of the step-mean road velocity is
    # exact for a piecewise-linear road; against the smooth road its error is
    # O(dt^2): rms agree to 0.2 %.
    scn = _scenario(configuration=config)
    setup, trace, _ = runner.execute(scn)
    lm = lmod.build_linear_model(setup.cfg)
    road = setup.road

    def f(t, x):
        return lm.A @ x + lm.B_w * float(road.velocity(t))

    sol = solve_ivp(f, (0, 8.0), np.zeros(4), t_eval=trace.t, rtol=1e-9, atol=1e-12,
                    max_step=1e-3)
    acc = lm.A[2] @ sol.y
    for ours, ref in ((trace.body_acc, acc), (trace.strut_defl, sol.y[0]),
                      (trace.tyre_defl, sol.y[1])):
        r_ours, r_ref = np.sqrt(np.mean(ours**2)), np.sqrt(np.mean(ref**2))
        assert r_ours == pytest.approx(r_ref, rel=2e-3)
    # Passive: the body-to-wheel travel is the strut's deflection (SPEC section 3).
    np.testing.assert_allclose(trace.susp_defl, trace.strut_defl, atol=1e-12)


def test_static_tyre_force_is_total_weight():
    # At rest before the bump, the tyre carries (m_s + m_u) g (eq. 3.5).
    scn = _scenario()
    setup, trace, _ = runner.execute(scn)
    assert trace.tyre_force[0] == pytest.approx((0.46 + 0.19) * 9.81, rel=1e-12)


def test_command_speed_limit_field_caps_the_link_speed_command():
    # controller.command_speed_limit_rad_s overrides the actuator's no-load speed as
    # the SAVGS block's cap: with the DC motor (thesis set, 90 rad/s no-load) the
    # shipped bump design's link speed command then stays within 6.16 rad/s (the
    # MG996R's), which the design relies on (notes/active-results.md).
    from savgs_rig.scenario import load_scenario

    def peak_cmd_rate(extra):
        scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml",
                                  ["controller.actuator=dc_thesis", "duration_s=4.0", *extra])
        _, tr, _ = runner.execute(scn)
        return np.max(np.abs(np.diff(tr.link_angle_cmd))) / scn.controller.control_dt_s

    assert peak_cmd_rate(["controller.command_speed_limit_rad_s=6.16"]) <= 6.16 * (1 + 1e-9)
    assert peak_cmd_rate([]) > 6.16


def test_highway_noise_sample_time_is_independent_of_the_step():
    # road.sample_dt_s holds each white-noise sample N(0, V/dt_s) over dt_s, whatever
    # the physics step: at a 1 ms step and 2 ms samples the velocity comes in pairs.
    scn = _scenario(road={"type": "highway", "sample_dt_s": 2e-3}, duration_s=0.1)
    road = runner.road_for(scn)
    w = road.velocity(np.arange(100) * 1e-3)
    np.testing.assert_array_equal(w[0::2], w[1::2])
    assert road.dt == 2e-3


def test_liftoff_is_a_constraint_flag():
    # SPEC section 5: on the stated highway the mini rig's tyre lifts off (the linear
    # tyre keeps pulling: tyre force < 0). The flag counts the time the force is <= 0.
    from savgs_rig.results import metrics

    scn = _scenario(road={"type": "highway"}, duration_s=6.0, seed=1)
    setup, tr, _ = runner.execute(scn)
    c = metrics.constraints(tr, setup.cfg)
    expected = np.sum(tr.tyre_force[:-1] <= metrics.LIFTOFF_FORCE_N) * 1e-3
    assert c.tyre_liftoff_s == pytest.approx(expected) and expected > 0
    assert c.tyre_contact_ok is False
    _, bump, _ = runner.execute(_scenario())
    assert metrics.constraints(bump, setup.cfg).tyre_contact_ok is True
