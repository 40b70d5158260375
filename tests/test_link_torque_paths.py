"""The link torque's per-step paths (link_load.LinearModelTorque, MeasuredForceTorque)
against its vectorised ones (link_torque_linear, link_torque) on random inputs, and
the sign against independent numbers: at rest the actuator holds the static preload
m_s g Gamma = +0.031 N m (C1, SPEC section 4), and T_SL dalpha/dt = F* u (eq. 3.2)."""

import math

import numpy as np
import pytest

from savgs_rig.hardware import link_load
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC


@pytest.mark.parametrize("cfg", [C1, C2])
def test_linear_model_torque_scalar_equals_vectorised(cfg):
    k, c = 409.2 if cfg is C1 else 343.8, 25.0
    gam = kin.gamma_table(cfg)
    per_step = link_load.LinearModelTorque(cfg, k, c, gam).torque
    rng = np.random.default_rng(4)
    xs = rng.normal(0.0, [2e-3, 1e-3, 0.05, 0.1], size=(300, 4))
    u = rng.normal(0.0, 0.02, 300)
    angles = rng.uniform(0.0, math.pi, 300)
    vec = link_load.link_torque_linear(cfg, xs, u, angles, gam, k, c)
    scal = np.array([per_step(tuple(x), float(a), 0.0, float(ui))
                     for x, a, ui in zip(xs, angles, u, strict=True)])
    np.testing.assert_allclose(scal, vec, rtol=1e-13, atol=1e-16)
    # eq. 3.2 (independent of both): T_SL dalpha/dt = F* u with u = Gamma dalpha/dt
    rates = u / gam(angles)
    fstar = cfg.m_s * G_ACC - k * xs[:, 0] - c * (xs[:, 2] - u - xs[:, 3])
    np.testing.assert_allclose(scal * rates, fstar * u, rtol=1e-10)


def test_linear_model_torque_at_rest_is_the_positive_static_preload():
    # SPEC section 4: 0.031 N m (C1) at nominal, turning the link towards larger d
    lm_k, lm_c = kin.k_eq_simple(C1, C1.alpha_la_eq, C1.nominal_link), 21.88
    per_step = link_load.LinearModelTorque(C1, lm_k, lm_c, kin.gamma_table(C1)).torque
    t0 = per_step((0.0, 0.0, 0.0, 0.0), C1.nominal_link, 0.0, 0.0)
    assert t0 == pytest.approx(0.031, abs=5e-4)
    assert t0 == pytest.approx(link_load.static_link_torque(C1), rel=1e-9)
    # a stroke x1 > 0 (strut extended) unloads it: k_eq Gamma per metre
    t1 = per_step((1e-3, 0.0, 0.0, 0.0), C1.nominal_link, 0.0, 0.0)
    assert t0 - t1 == pytest.approx(lm_k * 1e-3 * kin.gamma(C1, C1.alpha_la_eq,
                                                             C1.nominal_link), rel=1e-9)


@pytest.mark.parametrize("cfg", [C1, C2])
def test_measured_force_torque_scalar_equals_vectorised(cfg):
    load = link_load.MeasuredForceTorque(cfg)
    rng = np.random.default_rng(9)
    forces = rng.uniform(0.0, 30.0, 300)
    angles = rng.uniform(0.0, math.pi, 300)
    vec = link_load.link_torque(cfg, cfg.alpha_la_eq, angles, forces)
    scal = []
    for f, a in zip(forces, angles, strict=True):
        load.strut_force = float(f)
        scal.append(load.torque(None, float(a), 0.0, 0.0))
    np.testing.assert_allclose(scal, vec, rtol=1e-11, atol=1e-15)
    # the sign (independent): the static strut force at nominal needs +m_s g Gamma
    load.strut_force = kin.static_strut_force(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    t = load.torque(None, cfg.nominal_link, 0.0, 0.0)
    assert t == pytest.approx(cfg.m_s * G_ACC * kin.gamma(cfg, cfg.alpha_la_eq,
                                                          cfg.nominal_link), rel=1e-9)
    assert t > 0.0
