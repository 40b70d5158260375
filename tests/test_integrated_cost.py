"""The integrated output cost of the QP (``cost="integrated"``) against numbers from
outside it: the Van Loan gram (``model.lti.gram``) against quadrature, the step's mean
square of each output (``qp_model.step_gram``, ``output_gram``) against the held-input
response integrated by Simpson's rule on a fine grid, the horizon QP's objective against
the stage cost written out along a plan, and the MPC's first move against the LQR of
the same cost.

Independent sources: ``scipy.integrate.quad_vec`` / ``scipy.integrate.simpson`` of
matrix exponentials (``scipy.linalg.expm``, or ``model.lti.zoh``'s exact step, tested
in tests/test_lti.py), the linear model's own C, D (``model.plant``), the discrete
Riccati equation's LQR (``MpcController.lqr``, checked in tests/test_mpc.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.integrate import quad_vec, simpson

from savgs_rig.control.estimator import process_noise
from savgs_rig.control.horizon_qp import HorizonQP, cost_factor
from savgs_rig.control.mpc import MpcController, stage_cost
from savgs_rig.control.qp_model import (
    dc_motor_link,
    hobby_servo_link,
    ideal_link,
    integrated_mean_squares,
    prediction_model,
    step_gram,
)
from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo
from savgs_rig.model import plant
from savgs_rig.model.lti import gram, zoh
from savgs_rig.vehicle.configuration import C1

DT = 0.004
KINDS = ("ideal", "servo", "servo_torque", "dc_speed")
TIGHT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=100_000, polishing=True, verbose=False)
RANGE = (-math.radians(70), math.radians(70))
W_ROAD = 0.01          # typical road velocity [m/s] (assumption, as the brief's 0.01 m/s)


def _actuator(kind):
    if kind == "ideal":
        return ideal_link()
    if kind == "servo":
        return hobby_servo_link(reflected_inertia=None)
    if kind == "servo_torque":
        return hobby_servo_link()
    motor = DcMotorServo(DC_MOTORS["thesis"], position_bandwidth=0.0, start=C1.nominal_link)
    return dc_motor_link(motor)


def _model(kind, dt=DT, cost="integrated"):
    return prediction_model(C1, dt, _actuator(kind), cost=cost)


def _random_z(m, rng):
    """[xi, mu, w] of typical size (the model's scales, w ~ W_ROAD)."""
    return np.concatenate([rng.normal(size=m.n) * m.scale_x, [rng.normal() * m.scale_mu],
                           [rng.normal() * W_ROAD]])


@pytest.fixture(scope="module")
def lm():
    return plant.build_linear_model(C1)


@pytest.fixture(scope="module")
def step_response(lm):
    """x(t) = Ad(t) x0 + Bd(t) [u, w] on 2001 points of one step DT (model.lti.zoh)."""
    t = np.linspace(0.0, DT, 2001)
    B = np.column_stack([lm.B_u, lm.B_w])
    Ad, Bd = zip(*(zoh(lm.A, B, float(s)) for s in t), strict=True)
    return t, np.array(Ad), np.array(Bd)


# ---- 1. the Van Loan gram ---------------------------------------------------------

def test_gram_is_the_integral_of_the_quadratic_form_along_the_free_response():
    # Reference: quad_vec of expm(A' s) Q expm(A s) over [0, dt] (epsrel 1e-13);
    # tolerance 1e-8 relative (the brief's). A random stable nonsymmetric 4x4 A (so A and
    # A' are told apart), Q positive semi-definite of rank 2; both orientations.
    rng = np.random.default_rng(11)
    A = rng.normal(size=(4, 4)) * 3.0
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(4)
    L = rng.normal(size=(4, 2))
    Q = L @ L.T
    dt = 0.7
    ref, _ = quad_vec(lambda s: sla.expm(A.T * s) @ Q @ sla.expm(A * s), 0.0, dt,
                      epsabs=0.0, epsrel=1e-13)
    ref_t, _ = quad_vec(lambda s: sla.expm(A * s) @ Q @ sla.expm(A.T * s), 0.0, dt,
                        epsabs=0.0, epsrel=1e-13)
    G = gram(A, Q, dt)
    assert np.linalg.norm(G - ref) <= 1e-8 * np.linalg.norm(ref)
    assert np.linalg.norm(gram(A.T, Q, dt) - ref_t) <= 1e-8 * np.linalg.norm(ref_t)
    assert np.array_equal(G, G.T)
    assert np.linalg.norm(ref - ref_t) > 1e-3 * np.linalg.norm(ref)   # the test can tell


def test_process_noise_is_the_road_noise_covariance_over_the_step(lm):
    # Reference: quad_vec of intensity e^(A s) Bw Bw' e^(A' s) over the period (the
    # covariance of white road velocity through the plant); 1e-8 relative.
    dt, q = 0.004, 2.5e-3
    bb = np.outer(lm.B_w, lm.B_w) * q
    ref, _ = quad_vec(lambda s: sla.expm(lm.A * s) @ bb @ sla.expm(lm.A.T * s), 0.0, dt,
                      epsabs=0.0, epsrel=1e-13)
    got = process_noise(lm, dt, q, None)
    assert np.linalg.norm(got - ref) <= 1e-8 * np.linalg.norm(ref)


# ---- 2. Yg is the step's mean of y_i(t)^2 ------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_yg_is_the_steps_mean_square_of_each_output_under_the_held_input(kind, lm,
                                                                          step_response):
    # Reference: with u = Gamma0 (Cv xi + Dv mu) and w held, x(t) = Ad(t) x0 + Bd(t)
    # [u, w] (lti.zoh at each of 2001 points), y = C x + D u (the linear model's own
    # outputs), (1/dt) int_0^dt y_i^2 by Simpson (h = 2 us against poles of ~100 1/s:
    # error ~(h lambda)^4 ~ 1e-15); tolerance 1e-9 relative (the brief's).
    m = _model(kind)
    assert m.cost == "integrated" and m.Yg.shape == (3, m.n + 2, m.n + 2)
    t, Ad, Bd = step_response
    rng = np.random.default_rng(21)
    for _ in range(3):
        z = _random_z(m, rng)
        xi, mu, w = z[:m.n], z[m.n], z[m.n + 1]
        u = m.gamma0 * (m.Cv @ xi + m.Dv * mu)
        x = Ad @ xi[:4] + Bd @ np.array([u, w])                 # (2001, 4)
        y = x @ lm.C.T + np.outer(np.full(t.size, u), lm.D)      # (2001, 3)
        ref = simpson(y ** 2, x=t, axis=0) / DT
        got = np.einsum("j,ijk,k->i", z, m.Yg, z)
        assert got == pytest.approx(ref, rel=1e-9)
        # the held-input picture at t = 0: the sampled outputs are the plant's there
        # (1e-12 relative: the same products in another order)
        assert m.Cy @ xi + m.Dy * mu == pytest.approx(lm.C @ xi[:4] + lm.D * u,
                                                      rel=1e-12, abs=1e-18)
        assert y[0] == pytest.approx(m.Cy @ xi + m.Dy * mu, rel=1e-12, abs=1e-18)


@pytest.mark.parametrize("kind", KINDS)
def test_yg_of_a_short_step_is_the_sampled_outputs_square(kind):
    # Limit: over a step dt -> 0 the mean of y^2 is y(0)^2, so Yg_i -> c_i' c_i with
    # c_i = [Cy_i, Dy_i, 0] of the same model; the difference is O(dt |A|): measured
    # 1.7e-4 at dt = 1 us (and 10x that at 10 us). Compared in typical units
    # (xi/scale_x, mu/scale_mu, w/0.01 m/s), Frobenius norm; tolerance 1e-3 relative.
    m = _model(kind, dt=1e-6)
    d = np.concatenate([m.scale_x, [m.scale_mu, W_ROAD]])
    for i in range(3):
        c = np.concatenate([m.Cy[i], [m.Dy[i], 0.0]]) * d
        Y = m.Yg[i] * np.outer(d, d)
        assert np.linalg.norm(Y - np.outer(c, c)) <= 1e-3 * np.linalg.norm(np.outer(c, c))
    # at the QP's 4 ms it is not (x2's mean square has the road's ramp in it)
    m4 = _model(kind)
    c = np.concatenate([m4.Cy[2], [m4.Dy[2], 0.0]]) * d
    assert np.linalg.norm(m4.Yg[2] * np.outer(d, d) - np.outer(c, c)) > 0.1 * np.linalg.norm(
        np.outer(c, c))


# ---- 3. scaling, the cost's name ----------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_scaled_yg_is_the_same_form_in_the_scaled_variables(kind):
    # Identity: z' Yg z = (z/d)' Yg_s (z/d), d = [scale_x, scale_mu, 1]; 1e-12 relative.
    m = _model(kind)
    s = m.scaled()
    d = np.concatenate([m.scale_x, [m.scale_mu, 1.0]])
    rng = np.random.default_rng(31)
    for _ in range(3):
        z = _random_z(m, rng)
        a = np.einsum("j,ijk,k->i", z, m.Yg, z)
        b = np.einsum("j,ijk,k->i", z / d, s.Yg, z / d)
        assert b == pytest.approx(a, rel=1e-12)
    # the weighted form is sum_i W_i Yg_i (both models)
    W = np.array([1.0, 0.5, 2.0])
    assert s.output_form(W) == pytest.approx(np.einsum("i,ijk->jk", W, s.Yg), rel=1e-14)
    assert s.cost == "integrated"
    assert _model(kind, cost="sampled").Yg is None
    assert _model(kind, cost="sampled").cost == "sampled"


def test_an_unknown_cost_is_refused():
    with pytest.raises(ValueError, match="cost"):
        prediction_model(C1, DT, ideal_link(), cost="mean")


# ---- 4. integrated_mean_squares ----------------------------------------------------

def test_integrated_mean_squares_is_the_fine_simulations_mean_square(lm):
    # Reference: the held u, w over N = 5 steps of 4 ms, each step simulated with 400
    # exact sub-steps (lti.zoh at dt/400), y = C x + D u on the 401 points, Simpson per
    # step, mean over the steps; the states at the steps' starts come from the same
    # simulation. Tolerance 1e-8 relative (the brief's). Also the mean of step_gram's
    # forms written out step by step (1e-12).
    rng = np.random.default_rng(41)
    N, sub = 5, 400
    u = rng.normal(size=N) * 0.01
    w = rng.normal(size=N) * W_ROAD
    x = rng.normal(size=4) * np.array([1e-3, 1e-4, 1e-2, 1e-2])
    Ah, Bh = zoh(lm.A, np.column_stack([lm.B_u, lm.B_w]), DT / sub)
    starts, per_step = np.empty((N, 4)), np.empty((N, 3))
    tt = np.linspace(0.0, DT, sub + 1)
    for k in range(N):
        starts[k] = x
        xs = np.empty((sub + 1, 4))
        xs[0] = x
        for j in range(sub):
            xs[j + 1] = Ah @ xs[j] + Bh @ np.array([u[k], w[k]])
        y = xs @ lm.C.T + u[k] * lm.D
        per_step[k] = simpson(y ** 2, x=tt, axis=0) / DT
        x = xs[-1]
    got = integrated_mean_squares(lm, DT, starts, u, w)
    assert got.shape == (3,)
    assert got == pytest.approx(per_step.mean(axis=0), rel=1e-8)
    Sg = step_gram(lm, DT)
    assert Sg.shape == (3, 6, 6)
    by_hand = np.zeros(3)
    for k in range(N):
        s = np.concatenate([starts[k], [u[k], w[k]]])
        by_hand += np.array([s @ Sg[i] @ s for i in range(3)])
    assert got == pytest.approx(by_hand / N, rel=1e-12)


# ---- 5. cost_factor ---------------------------------------------------------------

def test_cost_factor_reconstructs_a_semi_definite_form_and_refuses_an_indefinite_one():
    # F'F = M for a rank-3 PSD 7x7 M (atol 1e-12 of its norm: eigendecomposition
    # rounding), with one row per non-zero eigenvalue; the zero form has no rows; an
    # eigenvalue of -10 % of the largest is not a cost (ValueError).
    rng = np.random.default_rng(51)
    B = rng.normal(size=(7, 3))
    M = B @ B.T
    F = cost_factor(M)
    assert F.shape == (3, 7)
    assert np.allclose(F.T @ F, M, rtol=0.0, atol=1e-12 * np.linalg.norm(M))
    assert cost_factor(np.zeros((4, 4))).shape == (0, 4)
    with pytest.raises(ValueError, match="semi-definite"):
        cost_factor(np.diag([1.0, 0.5, -0.1]))


# ---- 6. the horizon QP's integrated cost --------------------------------------------

def _full(P):
    """The symmetric P from its stored upper triangle."""
    assert sp.tril(P, -1).nnz == 0
    return (P + sp.triu(P, 1).T).toarray()


@pytest.mark.parametrize("kind", ["ideal", "servo_torque"])
def test_horizon_qp_objective_is_the_integrated_stage_cost_along_the_plan(kind):
    # Written out from the plan (a rollout of the model under a policy, on a road w):
    # cost_scale (sum_k sum_i W_i s_k' Yg_i s_k + r_mu sum_f mu_f^2), s_k = [xi_k,
    # mu_k, w_k] unscaled with the raw model's Yg, equals 0.5 z'Pz + q'z (q =
    # cost_vector(w)) plus the road's own square cost_scale sum_k w_k^2 sum_i W_i
    # Yg_i[w, w]. Tolerance 1e-10 relative (rounding of the factor's 1e-13 cut).
    # servo_torque: 6 states, 5-step frames (N = 10: 2 decisions).
    m = _model(kind)
    Wt, r_mu, c = np.array([1.0, 0.5, 2.0]), 1e-3, 0.25
    N = 10
    qp = HorizonQP(m, N, Wt, (-0.3, 0.3), input_weight=r_mu, cost_scale=c)
    rng = np.random.default_rng(61)
    w = rng.normal(size=N) * W_ROAD
    xi0 = rng.normal(size=m.n) * m.scale_x
    z = qp.rollout(xi0, w, lambda f, x: 0.4 * (-1) ** f - 0.1 * x[2])
    n, h = m.n, m.hold
    xi = z[:qp.nx].reshape(N + 1, n) * m.scale_x
    mu_f = z[qp.nx:qp.nx + qp.F]
    mu = mu_f[np.arange(N) // h] * m.scale_mu
    s = np.column_stack([xi[:-1], mu, w])
    J = np.einsum("i,kj,ijl,kl->", Wt, s, m.Yg, s) + r_mu * np.sum(mu_f ** 2)
    road = c * np.sum(w ** 2) * float(Wt @ m.Yg[:, n + 1, n + 1])
    q = qp.cost_vector(w)
    P = _full(qp.P)
    assert 0.5 * z @ P @ z + q @ z + road == pytest.approx(c * J, rel=1e-10)
    # the road's cross term is there (a sampled cost would have none), linear in w
    assert np.max(np.abs(q)) > 0.0
    assert qp.cost_vector(-2.0 * w) == pytest.approx(-2.0 * q, rel=1e-12, abs=0.0)
    assert not np.any(qp.cost_vector(np.zeros(N)))


def test_sampled_cost_vector_is_zero_and_solve_moves_the_integrated_one():
    # The sampled cost has no road term (q = 0 for any road); with the integrated
    # cost each solve sets q to the road it is given (exact equality: same arithmetic).
    N = 10
    w = np.linspace(-1.0, 1.0, N) * W_ROAD
    sampled = HorizonQP(_model("ideal", cost="sampled"), N, (1.0, 0.5, 2.0), (-0.3, 0.3),
                        input_weight=1e-3)
    assert not np.any(sampled.cost_vector(w))
    qp = HorizonQP(_model("ideal"), N, (1.0, 0.5, 2.0), (-0.3, 0.3), input_weight=1e-3)
    assert np.any(qp.cost_vector(w))
    xi0 = np.array([1e-4, -2e-5, 1e-3, 5e-4, 0.01])
    qp.solve(xi0, w)
    assert np.array_equal(qp.q, qp.cost_vector(w))
    qp.solve(xi0, -w)
    assert np.array_equal(qp.q, qp.cost_vector(-w)) and not np.array_equal(qp.q,
                                                                           qp.cost_vector(w))


# ---- 7. the MPC's first move is the LQR of the integrated cost -----------------------

@pytest.mark.parametrize("kind", ["ideal", "dc_speed"])
def test_unconstrained_integrated_mpc_is_the_infinite_horizon_lqr(kind):
    # As tests/test_mpc.py's sampled case: a finite horizon with the discrete Riccati
    # terminal cost of the same (integrated) stage cost gives the infinite-horizon LQR's
    # first move when no constraint is active (small states, no road ahead). Tolerance
    # 1e-8 relative (OSQP at eps 1e-10 with polishing), as there.
    m = _model(kind)
    mpc = MpcController(m, 50, (1.0, 1.0, 1.0), RANGE, settings=TIGHT)
    rng = np.random.default_rng(1)
    for _ in range(3):
        xi = rng.normal(size=m.n) * m.scale_x * 1e-2
        assert mpc.step(xi) == pytest.approx(mpc.lqr(xi), rel=1e-8)
    assert not mpc.fallbacks
    # the LQR is of the integrated cost: its stage is the weighted Yg's blocks (scaled;
    # 1e-14), and its gain is not the sampled cost's (> 1 % apart)
    s = m.scaled()
    M = s.output_form((1.0, 1.0, 1.0))
    Q, R, Nx = stage_cost(s, (1.0, 1.0, 1.0), 0.0, 0.0, 0.0)
    n = m.n
    assert Q == pytest.approx(M[:n, :n], rel=1e-14)
    assert Nx == pytest.approx(M[:n, n], rel=1e-14) and R == pytest.approx(M[n, n], rel=1e-14)
    sampled = MpcController(_model(kind, cost="sampled"), 50, (1.0, 1.0, 1.0), RANGE,
                            settings=TIGHT)
    assert np.linalg.norm(mpc.K - sampled.K) > 1e-2 * np.linalg.norm(sampled.K)


# ---- 8. the plan changes; the sampled path does not ---------------------------------

def test_integrated_cost_changes_the_first_decision_on_a_preview_road():
    # The same state and preview road (a 0.05 m/s velocity ramp ahead), ideal link, 50
    # steps: the integrated cost's first decision is not the sampled one's (> 1 % of
    # the larger apart; they are the same only if the cost were ignored).
    N = 50
    xi = np.array([2e-4, -1e-5, 2e-3, -1e-3, 0.01])
    preview = np.concatenate([np.zeros(10), np.linspace(0.0, 0.05, N - 10)])
    moves = {}
    for cost in ("sampled", "integrated"):
        mpc = MpcController(_model("ideal", cost=cost), N, (1.0, 1.0, 1.0), RANGE,
                            settings=TIGHT)
        moves[cost] = mpc.step(xi, preview)
        assert mpc.last.ok and not mpc.fallbacks
    a, b = moves["sampled"], moves["integrated"]
    assert abs(a - b) > 1e-2 * max(abs(a), abs(b))


@pytest.mark.parametrize("kind", ["ideal", "servo_torque"])
def test_sampled_horizon_qp_cost_is_my_w_my_from_cy_dy(kind):
    # The sampled path unchanged: P = 2 c (My' W My + r_mu I on the decisions), My the
    # rows Cy_i xs_k + Dy_i mu_f(k) of the scaled model written out densely here
    # (1e-12 of P's largest entry); q = 0. The integrated model's P is another matrix.
    m = _model(kind, cost="sampled")
    s = m.scaled()
    N, Wt, r_mu, c = 10, np.array([1.0, 0.5, 2.0]), 1e-3, 0.25
    qp = HorizonQP(m, N, Wt, (-0.3, 0.3), input_weight=r_mu, cost_scale=c)
    n, h = m.n, m.hold
    My = np.zeros((3 * N, qp.nz))
    for i in range(3):
        for k in range(N):
            My[i * N + k, k * n:(k + 1) * n] = s.Cy[i]
            My[i * N + k, qp.nx + k // h] = s.Dy[i]
    ref = My.T @ np.diag(np.repeat(Wt, N)) @ My
    ref[qp.nx:qp.nx + qp.F, qp.nx:qp.nx + qp.F] += r_mu * np.eye(qp.F)
    ref *= 2.0 * c
    P = _full(qp.P)
    assert np.allclose(P, ref, rtol=0.0, atol=1e-12 * np.max(np.abs(ref)))
    assert not np.any(qp.q)
    integ = HorizonQP(_model(kind), N, Wt, (-0.3, 0.3), input_weight=r_mu, cost_scale=c)
    assert not np.allclose(_full(integ.P), ref, rtol=1e-3, atol=1e-3 * np.max(np.abs(ref)))


# ---- mutation-test additions --------------------------------------------------------

@pytest.mark.parametrize("kind", ["ideal", "servo_torque"])
def test_the_sampled_output_form_is_the_stage_costs_blocks(kind):
    # PredictionModel.output_form on a sampled model: c' W c with c = [Cy, Dy, 0], whose
    # [xi, mu] blocks are stage_cost's Q, N, R (no regularisation or input weight) and
    # whose road row and column are zero (the sampled cost has no road term).
    # Tolerance 1e-14 relative (the same products).
    m = _model(kind, cost="sampled").scaled()
    W = (2.0, 3.0, 5.0)
    M = m.output_form(W)
    Q, R, N = stage_cost(m, W, 0.0, 0.0, 0.0)
    n = m.n
    assert M[:n, :n] == pytest.approx(Q, rel=1e-14, abs=1e-300)
    assert M[:n, n] == pytest.approx(N, rel=1e-14, abs=1e-300)
    assert M[n, n] == pytest.approx(R, rel=1e-14)
    assert not M[n + 1].any() and not M[:, n + 1].any()


def test_the_integrated_form_follows_the_k_eq_form():
    # prediction_model(..., k_eq_form="full") builds its Gram on the full k_eq (eq. 3.29)
    # plant: it equals step_gram of that plant mapped to [xi, mu, w] and differs from the
    # simple one's (rel 1e-12; the two k_eq differ by percents).
    act = _actuator("servo_torque")
    full = prediction_model(C1, DT, act, k_eq_form="full", cost="integrated")
    simple = prediction_model(C1, DT, act, cost="integrated")
    lm_full = plant.build_linear_model(C1, k_eq_form="full")
    rng = np.random.default_rng(5)
    z = _random_z(full, rng)
    xi, mu, w = z[:full.n], z[full.n], z[full.n + 1]
    s = np.concatenate([xi[:4], [full.gamma0 * (full.Cv @ xi + full.Dv * mu), w]])
    want = np.einsum("j,ijk,k->i", s, step_gram(lm_full, DT), s)
    assert np.einsum("j,ijk,k->i", z, full.Yg, z) == pytest.approx(want, rel=1e-12)
    assert not np.allclose(full.Yg, simple.Yg, rtol=1e-6, atol=0.0)


@pytest.mark.parametrize("scale", [1e-15, 1e6])
def test_cost_factor_is_scale_free(scale):
    # cost_factor's tolerances are relative to the form's largest eigenvalue: a form of
    # any scale is reconstructed (a tiny one not dropped), and a rounding-sized negative
    # eigenvalue (-1e-15 of the largest) of a large one is not refused (atol 1e-12 of
    # the form's norm).
    rng = np.random.default_rng(9)
    V = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    lam = np.array([3.0, 1.0, 0.5, 0.2, 0.0, -1e-15]) * scale
    M = (V * lam) @ V.T
    F = cost_factor(M)
    assert F.shape[0] == 4
    assert F.T @ F == pytest.approx(M, abs=1e-12 * np.linalg.norm(M))
