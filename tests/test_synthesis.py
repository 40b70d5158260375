"""LQR synthesis and weight grids: Riccati residuals, poles, the zero pole, errors."""

import itertools
import math

import numpy as np
import pytest
import scipy.linalg as sla

from savgs_rig.control import batched as carpet
from savgs_rig.control import synthesis as S
from savgs_rig.control import weight_grids
from savgs_rig.model import linear_model as L
from savgs_rig.vehicle.configuration import C1, C2

LM = {c.name: L.build_linear_model(c) for c in (C1, C2)}

# SPEC section 7 weight ranges: multibody carpet r2 = 1, r1 1e-10..1e-3, r3 10..1e6;
# linear carpet r1 = 1 with r2, r3 over decades.
MB_GRID = [(r1, 1.0, r3) for r1 in np.logspace(-10, -3, 8) for r3 in np.logspace(1, 6, 6)]
LIN_GRID = [(1.0, r2, r3) for r2 in np.logspace(-2, 8, 6) for r3 in np.logspace(-2, 8, 6)]


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_gain_against_scipy_care(name):
    # The gain from python-control's lqr (scaled) against scipy's CARE with the
    # cross term solved directly: K = R^-1 (B^T P + N^T); 1e-8 relative.
    lm = LM[name]
    d = S.design_lqr(lm, (1e-4, 1.0, 1e4))
    B = lm.B_u[:, None]
    P = sla.solve_continuous_are(lm.A, B, d.Q, d.R, s=d.N)
    K = np.linalg.solve(d.R, B.T @ P + d.N.T).ravel()
    np.testing.assert_allclose(d.K, K, rtol=1e-8)
    # Riccati residual of the returned P, recomputed here (relative, machine level).
    assert S.riccati_residual(lm.A, B, d.Q, d.R, d.N, d.P) < 1e-9
    assert d.riccati_residual < 1e-9


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_regularised_poles_strictly_stable_over_thesis_ranges(name):
    # SPEC section 4: with the body-velocity weight (1e-6 trace Q) every design
    # in the thesis's ranges stabilises, the former zero pole at about -1 to -6
    # 1/s (we allow -0.5..-10: the r1 = 1 carpet sits near -0.9).
    lm = LM[name]
    for w in MB_GRID + LIN_GRID:
        d = S.design_lqr(lm, w)
        assert np.all(np.isfinite(d.K)), w
        assert d.riccati_residual < 1e-6, w
        np.testing.assert_allclose(np.sort_complex(d.poles),
                                   np.sort_complex(np.linalg.eigvals(lm.A - np.outer(lm.B_u, d.K))),
                                   rtol=1e-9, atol=1e-9)
        assert -10.0 < d.poles[-1].real < -0.5, (w, d.poles[-1])


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_invariant_zero_at_origin(name):
    # SPEC section 4: (A, B_u, C, D) has a transmission zero at s = 0, the
    # Rosenbrock matrix [[A, B], [C, D]] has rank 4 of 5.
    lm = LM[name]
    M = np.block([[lm.A, lm.B_u[:, None]], [lm.C, lm.D[:, None]]])
    assert np.linalg.matrix_rank(M) == 4


@pytest.mark.parametrize("w", [(1.0, 1.0, 1.0), (1.0, 1e4, 1e6), (1e-6, 1.0, 1e3),
                               (1e-4, 1.0, 10.0)])
def test_unregularised_thesis_design_has_zero_pole(w):
    # SPEC section 4: the thesis's cost leaves a closed-loop pole at s = 0 (about
    # 1e-7 1/s in floating point): |s| < 1e-4, where the solver succeeds at all.
    for lm in LM.values():
        try:
            d = S.design_lqr(lm, w, regularisation=0.0, require_stable=False)
        except S.SynthesisError as exc:
            assert "Riccati" in str(exc)  # the other documented outcome
            continue
        assert abs(d.poles[-1]) < 1e-4, (lm.config, w, d.poles[-1])
        # The same weights regularised: the pole leaves the origin.
        assert S.design_lqr(lm, w).poles[-1].real < -0.5


def test_extreme_weights_give_gain_or_clear_error():
    # Weights 1e-30 .. 1e28 (the thesis's 1e24-1e28 included): a stabilising,
    # finite gain with a small residual, or SynthesisError; never NaN or a crash.
    values = [0.0, 1e-30, 1e-10, 1.0, 1e6, 1e24, 1e28]
    lm = LM["C1"]
    outcomes = {"gain": 0, "error": 0}
    for w in itertools.product(values, repeat=3):
        try:
            d = S.design_lqr(lm, w)
        except S.SynthesisError as exc:
            assert str(exc)
            outcomes["error"] += 1
            continue
        assert np.all(np.isfinite(d.K)) and np.all(np.isfinite(d.poles))
        assert d.poles[-1].real < 0 and d.riccati_residual < 1e-6
        outcomes["gain"] += 1
    # Both outcomes occur: a uniform scale of any size is solvable, spreads of
    # ~1e30 are not.
    assert outcomes["gain"] > 0 and outcomes["error"] > 0
    # (K[1] is ~1e-6 of the others here: compare against max |K|.)
    ref = S.design_lqr(lm, (1, 1, 1)).K
    for scale in (1e-30, 1e28):
        d = S.design_lqr(lm, (scale, scale, scale))
        assert np.max(np.abs(d.K - ref)) < 1e-6 * np.max(np.abs(ref))


def test_common_weight_scale_leaves_gain_unchanged():
    # J -> c J does not change the minimiser (1e-8 relative).
    lm = LM["C2"]
    base = S.design_lqr(lm, (1e-4, 1.0, 1e4)).K
    np.testing.assert_allclose(S.design_lqr(lm, (1e2, 1e6, 1e10)).K, base, rtol=1e-8)


@pytest.mark.parametrize("weights, match", [
    ((0.0, 0.0, 0.0), "all zero"),
    ((-1.0, 1.0, 1.0), ">= 0"),
    ((1.0, -1e-3, 1.0), ">= 0"),
    ((1.0, math.nan, 1.0), "finite"),
    ((0.0, 1.0, 1.0), "r1 must be > 0"),
    ((1.0, 1.0), "three numbers"),
])
def test_infeasible_weights_raise(weights, match):
    with pytest.raises(S.SynthesisError, match=match):
        S.design_lqr(LM["C1"], weights)
    assert issubclass(S.SynthesisError, ValueError)


def test_cross_term_psd_check():
    # Q - N R^-1 N^T >= 0 holds by construction (C^T (W - W D D^T W / D^T W D) C);
    # a deliberately indefinite one is refused (python-control issue #252).
    lm = LM["C1"]
    Q, R, N = S.output_weights(lm, (1.0, 1e4, 1e6))
    Qt = Q - N @ np.linalg.solve(R, N.T)
    assert np.min(np.linalg.eigvalsh(Qt)) > -1e-12 * np.linalg.norm(Q)
    with pytest.raises(S.SynthesisError, match="positive semidefinite"):
        carpet.solve_lqr(lm.A, lm.B_u[:, None], Q, R, 10 * N, "test")


@pytest.mark.parametrize("cutoff_hz", [0.7, 2.5])
def test_filter_aware_design(cutoff_hz):
    # Filter-aware LQR over [x, alpha*, alpha, dalpha]: small Riccati residual,
    # the whole 7-state loop asymptotically stable (the link-angle weight removes
    # the zero pole and the drift), poles equal to eig(A_aug - B_v K).
    lm = LM["C1"]
    d = S.filter_aware_lqr(lm, (1.0, 1e4, 1e6), cutoff_hz)
    assert d.K.shape == (7,) and d.kind == "filter_aware"
    assert d.riccati_residual < 1e-8
    loop = L.filter_aware_loop(lm, d.K, cutoff_hz)
    np.testing.assert_allclose(np.sort_complex(L.loop_poles(loop)), np.sort_complex(d.poles),
                               rtol=1e-8, atol=1e-8)
    assert d.poles[-1].real < 0
    with pytest.raises(S.SynthesisError, match="link_stroke_weight"):
        S.filter_aware_lqr(lm, (1.0, 1e4, 1e6), cutoff_hz, link_stroke_weight=0.0)


def test_batch_lqr_equals_design_lqr():
    # The grid's batched Hamiltonian solver must give the gains design_lqr gives
    # (1e-7 of |K|), including points it hands back to design_lqr.
    lm = LM["C1"]
    W = np.array(MB_GRID[::5] + LIN_GRID[::5] + [(1e-30, 1.0, 1e28)])
    K, solved, _ = carpet.batch_lqr(lm, W)
    for g, w in enumerate(W):
        try:
            ref = S.design_lqr(lm, w).K
        except S.SynthesisError:
            assert not solved[g] and np.all(np.isnan(K[g]))
            continue
        assert solved[g]
        assert np.max(np.abs(K[g] - ref)) < 1e-7 * np.max(np.abs(ref)), w


def test_weight_grid_matches_exact_rms():
    # Every grid value equals exact_rms of the augmented loop built one at a time
    # (1e-8 relative); stability flags equal is_stable.
    lm = LM["C2"]
    r2, r3 = np.logspace(-2, 8, 4), np.logspace(0, 8, 3)
    V = 7.7e-4
    g = weight_grids.weight_grid(lm, 1.0, r2, r3, 2.5, V=V)
    for i, j in itertools.product(range(4), range(3)):
        loop = L.augmented_loop(lm, S.design_lqr(lm, (1.0, r2[i], r3[j])).K, 2.5)
        assert g.stable[i, j] == L.is_stable(loop)
        if not g.stable[i, j]:
            assert np.isnan(g.rms["body_acc"][i, j])
            continue
        ex = L.exact_rms(loop, V)
        for k in weight_grids.GRID_OUTPUTS:
            assert g.rms[k][i, j] == pytest.approx(ex[k], rel=1e-8), (i, j, k)
        assert g.link_drift_gain[i, j] == pytest.approx(L.link_drift_gain(loop), rel=1e-8)
    assert g.passive["tyre_defl"] == pytest.approx(
        L.normalised_rms(L.passive_loop(lm))["tyre_defl"], rel=1e-12)


def test_bump_grid_matches_single_simulation():
    # The batched bump simulation against simulate_lti of one loop (FOH, same dt):
    # rms and peaks to 1e-8 relative (they agree to 1e-10..3e-9 at the
    # (1e-5, 1, 1e5) design, the spread set by the 1e-11 digits of k_eq and c_eq:
    # measured by perturbing k_sus, c_sus by 3e-11); the selection honours its
    # constraints.
    from savgs_rig.model.roads import CamBump

    lm = LM["C1"]
    # (r1, r3) = (1e-8, 1e5) is unstable through the 0.7 Hz filter: flagged, NaN.
    r1v, r3v = np.array([1e-8, 1e-5]), np.array([1e2, 1e5])
    g = weight_grids.bump_grid(lm, r1v, r3v, cutoff_hz=0.7)
    road = CamBump()
    t = np.arange(8001) * 1e-3
    assert not g.stable[0, 1] and np.isnan(g.rms["body_acc"][0, 1])
    for i, j in itertools.product(range(2), range(2)):
        loop = L.augmented_loop(lm, S.design_lqr(lm, (r1v[i], 1.0, r3v[j])).K, 0.7)
        assert g.stable[i, j] == L.is_stable(loop)
        if not g.stable[i, j]:
            continue
        run = L.simulate_lti(loop, road.velocity(t), 1e-3, hold="foh")
        for k in ("body_acc", "susp_defl", "tyre_defl", "link_speed"):
            ref = np.sqrt(np.mean(run.outputs[k] ** 2))
            assert g.rms[k][i, j] == pytest.approx(ref, rel=1e-8, abs=0.0), k
        assert g.peak_link_speed[i, j] == pytest.approx(
            np.max(np.abs(run.outputs["link_speed"])), rel=1e-8)
    # Every active design here moves the body-to-wheel travel 7-11 times more than
    # passive (rms susp_defl 0.36-0.58 mm against 0.050 mm): none is feasible.
    assert np.all(g.rms["susp_defl"][g.stable] > 5 * g.passive["susp_defl"])
    assert weight_grids.best_bump_weights(g, max_link_speed=1e3,
                                    link_range=(0.0, math.pi)) is None
    # On the equivalent spring's travel x1 all three stable designs are feasible
    # (strut_defl 0.030-0.049 mm <= 0.050 mm, tyre 9.4-12.3 um <= 12.6 um) and the
    # most comfortable is (1e-5, 1, 1e5): body_acc 0.0407 m/s^2, 31 % below passive.
    choice = weight_grids.best_bump_weights(g, max_link_speed=1e3, link_range=(0.0, math.pi),
                                      travel="strut_defl")
    assert choice.weights == (1e-5, 1.0, 1e5) and choice.feasible_points == 3
    assert choice.rms["tyre_defl"] <= g.passive["tyre_defl"]
    assert choice.rms["strut_defl"] <= g.passive["strut_defl"]
    assert choice.rms["body_acc"] == pytest.approx(g.rms["body_acc"][1, 1], rel=1e-15)
    assert choice.improvement_pct["body_acc"] == pytest.approx(
        100 * (1 - g.rms["body_acc"][1, 1] / g.passive["body_acc"]), rel=1e-12)


@pytest.mark.parametrize("cutoff_hz", [0.7, 2.5])
def test_batch_fast_path_matches_python_control_lqr_on_the_filtered_plant(cutoff_hz):
    # The engine's fast path (batched Hamiltonian, any n) on the 7-state filtered
    # plant against python-control's lqr one design at a time (1e-7 of |K|), and
    # its gains leave a relative Riccati residual below 1e-9 with all poles stable.
    import control

    lm = LM["C1"]
    designs = [S.filter_aware_weights(lm, w, cutoff_hz) for w in
               [(1.0, 1e4, 1e6), (1.0, 1.0, 1e2), (1e-3, 1e2, 1e5)]]
    A, B_v = designs[0][0], designs[0][1]
    Q = np.stack([d[2] for d in designs])
    R = np.array([d[3][0, 0] for d in designs])
    K = carpet.solve_lqr_batch(A, B_v, Q, R)
    # The fast path trusts a design only below a 1e-10 relative Riccati residual;
    # (1, 1e4, 1e6) at 0.7 Hz sits at 1.0e-10 and may be handed to the robust solve
    # (its NaN row): that one must then give the same gain.
    trusted = np.all(np.isfinite(K), axis=1)
    assert trusted.sum() >= 2
    for g in np.flatnonzero(~trusted):
        K[g] = carpet.solve_lqr(A, B_v[:, None], Q[g], np.array([[R[g]]]),
                                np.zeros((7, 1)), "fallback")[0].ravel()
    for g, d in enumerate(designs):
        s = 1.0 / max(np.linalg.norm(d[2]), d[3][0, 0])
        ref, _, _ = control.lqr(A, B_v[:, None], d[2] * s, d[3] * s)
        ref = np.asarray(ref).ravel()
        assert np.max(np.abs(K[g] - ref)) < 1e-7 * np.max(np.abs(ref))
        P = sla.solve_continuous_are(A, B_v[:, None], d[2] * s, d[3] * s)
        assert S.riccati_residual(A, B_v[:, None], d[2] * s, d[3] * s, np.zeros((7, 1)),
                                  P) < 1e-9
        assert np.max(np.linalg.eigvals(A - np.outer(B_v, K[g])).real) < 0


def test_batch_lyapunov_matches_scipy():
    # batch_lyapunov (Kronecker form) against scipy's Bartels-Stewart on each
    # stable loop core, 1e-9 of |S|.
    lm = LM["C2"]
    K, solved, _ = carpet.batch_lqr(lm, np.array(LIN_GRID[::7]))
    Ac, Bw, _ = weight_grids._core_matrices(lm, K[solved], 0.7, lm.gamma, 0.707)
    stable = np.max(np.linalg.eigvals(Ac).real, axis=1) < 0
    S_b = carpet.batch_lyapunov(Ac[stable], Bw)
    assert stable.sum() >= 3
    for A, Sg in zip(Ac[stable], S_b, strict=True):
        ref = sla.solve_continuous_lyapunov(A, -np.outer(Bw, Bw))
        assert np.max(np.abs(Sg - ref)) < 1e-9 * np.max(np.abs(ref))


def test_filter_aware_defaults_are_the_thesis_weights_in_link_units():
    # Defaults: the link stroke Gamma alpha [m] weighed like the strut deflection
    # (q_a = r2 Gamma^2), the command like the thesis's implicit weight on u through
    # the body acceleration's direct term (r_v = r1 (c_eq Gamma / m_s)^2); with r2 = 0,
    # q_a = 1e-6 trace(Q). Independent numbers: Gamma, c_eq, m_s of C1 (SPEC section 2).
    from savgs_rig.vehicle.configuration import C1

    lm = LM["C1"]
    g = lm.gamma
    w = (1e-6, 2.0, 0.03)
    _, _, Q, R, N, qa, rv = S.filter_aware_weights(lm, w, 0.7)
    assert qa == pytest.approx(2.0 * g ** 2, rel=1e-12)
    assert rv == pytest.approx(1e-6 * (lm.c_eq * g / C1.m_s) ** 2, rel=1e-12)
    assert R[0, 0] == rv and np.all(N == 0) and np.allclose(Q, Q.T, rtol=0, atol=0)
    _, _, Q0, *_ = S.filter_aware_weights(lm, (1e-6, 0.0, 0.03), 0.7)
    _, _, _, _, _, qa0, _ = S.filter_aware_weights(lm, (1e-6, 0.0, 0.03), 0.7)
    assert qa0 == pytest.approx(1e-6 * (np.trace(Q0) - qa0), rel=1e-9)
    # Q's link-angle entry carries q_a on top of the outputs' (which have none there).
    _, _, Qn, *_ = S.filter_aware_weights(lm, w, 0.7, link_stroke_weight=1e-9)
    assert Q[5, 5] - Qn[5, 5] == pytest.approx(qa - 1e-9, rel=1e-9)
    # Another Gamma changes the plant and both defaults.
    _, B2, _, _, _, qa2, rv2 = S.filter_aware_weights(lm, w, 0.7, gamma=2 * g)
    assert qa2 == pytest.approx(4 * qa) and rv2 == pytest.approx(4 * rv)
    with pytest.raises(S.SynthesisError, match="command_weight"):
        S.filter_aware_weights(lm, (0.0, 1.0, 1.0), 0.7)


def test_filter_aware_design_is_stable_and_solves_its_riccati_equation():
    lm = LM["C1"]
    d = S.filter_aware_lqr(lm, (1e-6, 1.0, 0.0316), 0.7, link_stroke_weight=1.78e-10,
                           command_weight=1.78e-14)
    A, B, Q, R, N, _, _ = S.filter_aware_weights(lm, (1e-6, 1.0, 0.0316), 0.7,
                                                 link_stroke_weight=1.78e-10,
                                                 command_weight=1.78e-14)
    K = np.asarray(d.K).ravel()
    poles = np.linalg.eigvals(A - np.outer(B, K))
    assert np.max(poles.real) < 0
    assert np.sort_complex(poles) == pytest.approx(np.sort_complex(d.poles), rel=1e-6)
    # The SPEC-documented slowest pole pair of the shipped C1 design: -0.80 +- 0.80j 1/s.
    slow = poles[np.argmax(poles.real)]
    assert slow.real == pytest.approx(-0.80, abs=0.02) and abs(slow.imag) == pytest.approx(
        0.80, abs=0.02)
    s = 1.0 / max(np.linalg.norm(Q), R[0, 0])
    P = sla.solve_continuous_are(A, B[:, None], Q * s, R * s)
    assert K == pytest.approx((B @ P) / (R[0, 0] * s), rel=1e-6)
    assert d.weights == (1e-6, 1.0, 0.0316)


def test_design_records_say_what_was_designed():
    # The records the summaries and the tuning read: weights, regularisation, kind,
    # the solver's scale and Newton steps, the filter-aware weights.
    lm = LM["C1"]
    d = S.design_lqr(lm, (1.0, 1e4, 1e6), regularisation=1e-6)
    assert (d.weights, d.regularisation, d.kind) == ((1.0, 1e4, 1e6), 1e-6, "plant")
    assert set(d.info) == {"scale", "newton_steps"} and d.info["scale"] > 0
    assert d.info["newton_steps"] >= 0
    f = S.filter_aware_lqr(lm, (1e-6, 1.0, 0.0316), 0.7, link_stroke_weight=1.78e-10,
                           command_weight=1.78e-14)
    assert (f.weights, f.regularisation, f.kind) == ((1e-6, 1.0, 0.0316), 0.0, "filter_aware")
    assert f.info["link_stroke_weight"] == 1.78e-10 and f.info["command_weight"] == 1.78e-14
    assert f.info["scale"] > 0 and f.info["newton_steps"] >= 0
    assert (f.info["cutoff_hz"], f.info["gamma"], f.info["zeta"]) == (0.7, lm.gamma, 0.707)
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(S.SynthesisError, match="regularisation must be finite and >= 0"):
            S.design_lqr(lm, (1.0, 1.0, 1.0), regularisation=bad)
        with pytest.raises(S.SynthesisError, match="regularisation must be finite and >= 0"):
            S.filter_aware_lqr(lm, (1e-6, 1.0, 0.03), 0.7, regularisation=bad)
    with pytest.raises(S.SynthesisError, match="r1 must be > 0: the body acceleration is the "
                                               "only output with a direct term in u"):
        S.design_lqr(lm, (0.0, 1.0, 1.0))
    # A regularisation on the filter-aware design weights the body velocity, as the plant
    # design's does: the gain moves.
    g = S.filter_aware_lqr(lm, (1e-6, 1.0, 0.0316), 0.7, link_stroke_weight=1.78e-10,
                           command_weight=1.78e-14, regularisation=1e-3)
    assert g.regularisation == 1e-3 and not np.allclose(g.K, f.K, rtol=1e-6, atol=0)
