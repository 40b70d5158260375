"""The linear time-domain runner against an independent integration of eq. 3.45."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from savgs_rig import linear_model as lmod
from savgs_rig import runner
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
