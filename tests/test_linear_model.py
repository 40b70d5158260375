"""The linear equivalent model and its closed loops, against SPEC section 3 and closed forms."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from savgs_rig.control import synthesis as S
from savgs_rig.model import linear_model as L
from savgs_rig.vehicle.configuration import C1, C2

LM = {c.name: L.build_linear_model(c) for c in (C1, C2)}


@pytest.mark.parametrize("name, det", [("C1", -2.71e15), ("C2", -1.60e15)])
def test_controllability_determinant(name, det):
    # SPEC section 3 (thesis: -2.706e15 / -1.596e15); 1 % covers k_eq at the
    # equilibrium instead of the "static" lower-arm angle (< 0.05 %) and rounding.
    assert L.controllability_determinant(LM[name]) == pytest.approx(det, rel=0.01)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_observability_rank(name):
    # SPEC section 3: rank 4 with the thesis's C_p = I, and with the performance outputs.
    assert L.observability_rank(LM[name]) == 4
    assert L.observability_rank(LM[name], outputs="performance") == 4


@pytest.mark.parametrize("name, eig", [
    ("C1", [3.368e-3, 1.223e-2, 10.985, 109.17]),
    ("C2", [3.963e-3, 1.347e-2, 10.712, 108.10]),
])
def test_lyapunov_eigenvalues(name, eig):
    # SPEC section 3 (A^T P + P A = -I); 1 % as for the determinant.
    got = L.lyapunov_eigenvalues(LM[name])
    np.testing.assert_allclose(got, eig, rtol=0.01)
    P = L.lyapunov_matrix(LM[name])
    A = LM[name].A
    np.testing.assert_allclose(A.T @ P + P @ A, -np.eye(4), atol=1e-9)


def test_a_matrix_against_thesis_printout():
    # Thesis section 3.2.2 prints A_p and B_u for C1 (k_eq, c_eq at its "static"
    # angle; ours at the equilibrium angle differ by < 0.05 %): 0.2 %.
    lm = LM["C1"]
    assert lm.A[2, 0] == pytest.approx(-881.09, rel=2e-3)
    assert lm.A[2, 2] == pytest.approx(-47.565, rel=2e-3)
    assert lm.A[3, 0] == pytest.approx(2.131e3, rel=2e-3)
    assert lm.A[3, 1] == pytest.approx(-1.531e4, rel=2e-3)
    assert lm.A[3, 3] == pytest.approx(-141.84, rel=2e-3)
    np.testing.assert_allclose(lm.B_u, [-1, 0, 47.565, -115.03], rtol=2e-3)
    np.testing.assert_allclose(lm.B_w, [0, -1, 0, 5.1 / 0.19], rtol=1e-12)


def test_k_eq_forms():
    # SPEC section 2: k R^2 = 405.3 (C1), full eq. 3.29 = 409.2 N/m (0.5 %).
    assert LM["C1"].k_eq == pytest.approx(405.3, rel=5e-3)
    full = L.build_linear_model(C1, k_eq_form="full")
    assert full.k_eq == pytest.approx(409.2, rel=5e-3)
    with pytest.raises(L.LinearModelError, match="simple"):
        L.build_linear_model(C1, k_eq_form="exact")


def test_body_acceleration_row_is_newton():
    # y1 = d2z_s must equal the third row of dx/dt = A x + B_u u (eq. 3.30).
    lm = LM["C2"]
    rng = np.random.default_rng(3)
    x, u = rng.standard_normal(4), rng.standard_normal()
    assert lm.C[0] @ x + lm.D[0] * u == pytest.approx((lm.A @ x + lm.B_u * u)[2], rel=1e-13)


def _h2_by_quadrature(system, output):
    """(1/2pi) int |c (jw I - A)^-1 B_w|^2 dw: the variance for unit white noise."""
    c, A, b = system.outputs[output], system.A, system.B_w
    n = A.shape[0]

    def mag2(w):
        h = c @ np.linalg.solve(1j * w * np.eye(n) - A, b)
        return abs(h) ** 2

    # Split at the body and wheel-hop modes so quad resolves both peaks.
    edges = [0, 5, 30, 120, 400, 2000, 1e4, np.inf]
    parts = [quad(mag2, lo, hi, limit=400)[0] for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
    return sum(parts) / math.pi


@pytest.mark.parametrize("kind", ["passive", "ideal", "filtered", "filter_aware"])
def test_exact_rms_matches_frequency_domain_integral(kind):
    # Parseval: the Lyapunov variance equals (1/2pi) int |H(jw)|^2 dw; the
    # quadrature is independent of the Lyapunov solver (1e-5 relative).
    lm = LM["C1"]
    K = S.design_lqr(lm, (1e-4, 1, 1e4)).K
    system = {
        "passive": lambda: L.passive_loop(lm),
        "ideal": lambda: L.ideal_loop(lm, K),
        "filtered": lambda: L.augmented_loop(lm, K, 2.5),
        "filter_aware": lambda: L.filter_aware_loop(
            lm, S.filter_aware_lqr(lm, (1, 1e4, 1e6), 2.5).K, 2.5),
    }[kind]()
    var = L.exact_variances(system, 1.0)
    names = ["body_acc", "strut_defl", "tyre_defl"]
    if kind != "passive":
        names.append("control_u")
    if kind == "filter_aware":
        names += ["susp_defl", "link_angle_dev"]
    for name in names:
        assert var[name] == pytest.approx(_h2_by_quadrature(system, name), rel=1e-5), name


def test_passive_tyre_rms_spec_value():
    # SPEC section 5: on the stated highway the passive C1 rig's exact tyre
    # deflection rms is 2.54 mm (quoted to 3 digits: 0.5 %).
    V = 2 * math.pi * 4.9e-6 * 25.0
    rms = L.exact_rms(L.passive_loop(LM["C1"]), V)
    assert rms["tyre_defl"] == pytest.approx(2.54e-3, rel=5e-3)
    assert rms["susp_defl"] == rms["strut_defl"]
    assert rms["control_u"] is None and rms["link_speed"] is None


def test_augmented_loop_structure():
    # The absolute link angle is invisible to the plant: alpha* = alpha = c,
    # x = 0 is an equilibrium, so the 7x7 loop has an exact eigenvalue at 0;
    # the other six are the core [x, alpha* - alpha, dalpha] (built here by hand).
    lm = LM["C1"]
    K = S.design_lqr(lm, (1e-4, 1, 1e4)).K
    loop = L.augmented_loop(lm, K, 2.5)
    v0 = loop.neutral[:, 0]
    assert np.max(np.abs(loop.A @ v0)) == 0.0
    all_poles = L.loop_poles(loop, include_neutral=True)
    assert np.min(np.abs(all_poles)) < 1e-9
    g, wc = lm.gamma, 2 * math.pi * 2.5
    core = np.zeros((6, 6))
    core[:4, :4] = lm.A
    core[:4, 5] = lm.B_u * g
    core[4, :4] = -K / g
    core[4, 5] = -1.0
    core[5, 4] = wc ** 2
    core[5, 5] = -2 * 0.707 * wc
    ref = np.linalg.eigvals(core)
    np.testing.assert_allclose(np.sort_complex(L.loop_poles(loop)), np.sort_complex(ref),
                               rtol=1e-9, atol=1e-9)


def test_drift_gain_closed_form():
    # Constant road velocity w0 in steady state (SPEC section 4's neutral mode):
    # x1 = x2 = 0, x4 = w0 and u = x3 - w0 = -K3 x3 - K4 w0, so the actuator's
    # stroke grows at u/w0 = -(K3 + K4)/(1 + K3); through the filter (DC gain 1)
    # the link turns at that rate / Gamma. 1e-8 relative.
    lm = LM["C2"]
    K = S.design_lqr(lm, (1, 1e4, 1e6)).K
    expected = -(K[2] + K[3]) / (1 + K[2])
    assert L.drift_gain(L.ideal_loop(lm, K), "susp_defl") == pytest.approx(expected, rel=1e-8)
    filt = L.augmented_loop(lm, K, 2.9)
    assert L.link_drift_gain(filt) == pytest.approx(expected / lm.gamma, rel=1e-8)
    assert L.drift_gain(filt, "body_acc") == 0.0
    # The drifting outputs are not stationary; the others are.
    rms = L.exact_rms(filt, 1.0)
    assert rms["susp_defl"] == math.inf
    assert all(math.isfinite(rms[k]) for k in ("body_acc", "tyre_defl", "link_speed"))


def test_filter_aware_loop_has_no_drift():
    # Weighting the link angle stabilises the whole 7-state loop: every output
    # stationary, no structural zero pole.
    lm = LM["C1"]
    d = S.filter_aware_lqr(lm, (1, 1e4, 1e6), 2.5)
    loop = L.filter_aware_loop(lm, d.K, 2.5)
    assert loop.neutral is None and L.is_stable(loop)
    assert L.link_drift_gain(loop) == 0.0
    assert all(math.isfinite(v) for v in L.exact_rms(loop, 1.0).values())


@pytest.mark.parametrize("kind", ["ideal", "filtered"])
def test_susp_defl_is_integrated_velocity_difference(kind):
    # susp_defl = z_s - z_u must equal the integral of dz_s - dz_u (states 3, 4)
    # from rest: the trapezoidal integral of the simulated velocities, error
    # O(dt^2) ~ 1e-3 relative of the signal's range at dt = 1e-3 s.
    lm = LM["C1"]
    K = S.design_lqr(lm, (1e-4, 1, 1e4)).K
    loop = L.ideal_loop(lm, K) if kind == "ideal" else L.augmented_loop(lm, K, 2.5)
    dt = 1e-3
    t = np.arange(0, 3, dt)
    w = 0.05 * np.sin(2 * math.pi * 1.3 * t) * (t < 2)
    run = L.simulate_lti(loop, w, dt, hold="foh")
    rel = run.z[:, 2] - run.z[:, 3]
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (rel[1:] + rel[:-1]) * dt)])
    err = np.max(np.abs(run.outputs["susp_defl"] - integral))
    assert err < 1e-3 * np.ptp(run.outputs["susp_defl"])


def test_simulator_steady_sine_matches_frequency_response():
    # A sine road velocity through the passive loop: after the transient, the
    # output is |H| sin(wt + arg H). FOH is exact for a piecewise-linear input; a
    # sine departs from its chords by at most (w dt)^2/8 = 4.4e-5 of its amplitude
    # at 3 Hz, dt = 1e-3 s, so allow 1e-4 of the amplitude.
    lm = LM["C1"]
    loop = L.passive_loop(lm)
    f, dt = 3.0, 1e-3
    om = 2 * math.pi * f
    t = np.arange(0, 4.0, dt)
    run = L.simulate_lti(loop, np.sin(om * t), dt, hold="foh")
    for name in ("body_acc", "tyre_defl"):
        h = loop.outputs[name] @ np.linalg.solve(1j * om * np.eye(4) - loop.A, loop.B_w)
        ref = abs(h) * np.sin(om * t + np.angle(h))
        tail = t > 3.0
        err = np.max(np.abs(run.outputs[name][tail] - ref[tail]))
        assert err < 1e-4 * abs(h), name


def test_discrete_covariance_tends_to_continuous():
    # Held noise N(0, V/dt) has the white intensity V at low frequency: its
    # stationary variance at the samples tends to the Lyapunov value as dt -> 0
    # (error O(dt): < 0.2 % at 1e-3 s, < 0.02 % at 1e-4 s for the passive loop).
    loop = L.passive_loop(LM["C2"])
    ex = L.exact_variances(loop, 1.0)
    for dt, tol in ((1e-3, 2e-3), (1e-4, 2e-4)):
        disc = L.discrete_stationary_variances(loop, 1.0, dt)
        for k in ("body_acc", "strut_defl", "tyre_defl"):
            assert disc[k] == pytest.approx(ex[k], rel=tol), (dt, k)


def test_bad_inputs():
    lm = LM["C1"]
    with pytest.raises(L.LinearModelError, match=r"shape \(4,\)"):
        L.ideal_loop(lm, [1.0, 2.0])
    with pytest.raises(L.LinearModelError, match="cutoff_hz"):
        L.augmented_loop(lm, np.zeros(4), 0.0)
    with pytest.raises(L.LinearModelError, match="dt"):
        L.expected_mean_square_finite(L.passive_loop(lm), 1.0, 2.0, 1.0)
    with pytest.raises(L.LinearModelError, match="hold"):
        L.discretise(L.passive_loop(lm), 1e-3, hold="linear")


def test_one_filter_definition_in_rad_per_s():
    # The SAVGS low pass is defined once (model.savgs_filter, omega_c in rad/s): the
    # filtered plant at f_c [Hz] carries exactly filter_matrices(2 pi f_c), whose poles
    # have modulus 2 pi f_c and real part -zeta 2 pi f_c (eq. 3.52); the SAVGS block
    # uses the same function and constant.
    import math

    from savgs_rig.control import savgs_block
    from savgs_rig.model import savgs_filter

    lm = L.build_linear_model(C1)
    A, _, _, _ = L.filtered_plant(lm, 0.7)
    A_f, B_f, _, _ = savgs_filter.filter_matrices(2 * math.pi * 0.7)
    np.testing.assert_array_equal(A[5:7, 5:7], A_f)
    np.testing.assert_array_equal(A[5:7, 4], B_f[:, 0])
    p = np.linalg.eigvals(A_f)
    np.testing.assert_allclose(np.abs(p), 2 * math.pi * 0.7, rtol=1e-12)
    np.testing.assert_allclose(p.real, -0.707 * 2 * math.pi * 0.7, rtol=1e-12)
    assert savgs_block.filter_matrices is savgs_filter.filter_matrices
    assert savgs_block.DEFAULT_ZETA is L.DEFAULT_ZETA is savgs_filter.DEFAULT_ZETA
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(L.LinearModelError, match="omega_c"):
            savgs_filter.filter_matrices(bad)
        with pytest.raises(L.LinearModelError, match="cutoff_hz"):
            L.filtered_plant(lm, bad)


def test_extended_plant_discretisation_matches_cont2discrete():
    # sim.linear's plant goes through model.lti.zoh; scipy.signal.cont2discrete (zoh)
    # on the same continuous matrices as the independent check, 1e-12.
    from scipy import signal

    from savgs_rig.sim.linear import discretise_extended, extended_plant

    lm = L.build_linear_model(C1)
    A, Bu, Bw = extended_plant(lm)
    Ad, Bud, Bwd = discretise_extended(lm, 1e-3)
    ref = signal.cont2discrete((A, np.column_stack([Bu, Bw]), np.eye(6), np.zeros((6, 2))),
                               1e-3, method="zoh")
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.column_stack([Bud, Bwd]), ref[1], rtol=1e-10, atol=1e-15)
