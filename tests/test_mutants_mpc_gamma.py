"""Tests that kill the surviving mutants of the MPC's link limits at Gamma(alpha)
(``HorizonQP._link_limits``, ``_gamma_positions``, ``MpcController._plan_angles``,
``LinkDrive.observe_link``); notes/mutation-testing.md, "The MPC's Gamma(alpha) limits".

Each check compares against a number from elsewhere: the same QP built without a
margin (the margin's closed form on top of it), the plan written out by hand, or
``vehicle.kinematics.gamma`` itself.
"""

import math

import numpy as np
import pytest

from savgs_rig.control.design import DesignSpec, DriveSpec, design_for
from savgs_rig.control.horizon_qp import HorizonQP
from savgs_rig.control.link_drive import LinkDrive
from savgs_rig.control.mpc import MpcController
from savgs_rig.control.qp_model import LinkActuatorModel, ideal_link, prediction_model
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1

DT = 0.004
N = 12
WIDE = (-math.radians(70), math.radians(70))
TIGHT = dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=400_000, polishing=True, verbose=False)
PULSE = np.where(np.arange(N) < 4, 0.04, 0.0)
# a speed-commanded link with a torque-speed line (stall torque given): all three rows
ACT = LinkActuatorModel(kind="ideal", max_speed=6.16, stall_torque=0.05, name="line")


def _limits():
    """gamma, slope, delta of a plan 20 deg below nominal and moving (Gamma from
    kinematics.gamma, slope by a central difference; delta any: the bounds' closed
    forms below hold for any)."""
    alpha = C1.nominal_link - math.radians(20) + np.linspace(0.0, 0.1, N)
    gam = np.array([kin.gamma(C1, C1.alpha_la_eq, a) for a in alpha], dtype=float)
    h = 1e-6
    slope = np.array([(kin.gamma(C1, C1.alpha_la_eq, a + h)
                       - kin.gamma(C1, C1.alpha_la_eq, a - h)) / (2 * h) for a in alpha])
    return gam, slope, np.linspace(-0.3, -0.2, N)


def test_the_margins_are_their_closed_forms_on_the_unmargined_bounds():
    # horizon_qp's docstring: the speed bound w0 r_k (1 - rel) - abs, the line by
    # m = w0 rel + abs on each side, the stall torque by m Ts / w0 on each side. The
    # reference is the same QP with no margin (its bounds w0 r_k, the line and Ts
    # themselves, checked in tests/test_mutants_mpc.py against the model); abs and rel
    # differ so that each enters once. Scaled units: w0 and Ts of the scaled model.
    m = prediction_model(C1, DT, ACT)
    lim = _limits()
    ab, rel = 0.03, 0.002
    bare = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE, link_gamma=lim)
    marg = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE, link_gamma=lim, speed_margin=(ab, rel))
    w0, ts = marg.model.actuator.max_speed, marg.model.actuator.stall_torque
    vb = bare.u_ineq[:N]
    r = lim[0] / m.gamma0
    assert vb == pytest.approx(w0 * r, rel=1e-12)          # not vacuous: r varies
    assert np.ptp(r) > 1e-3
    assert marg.u_ineq[:N] == pytest.approx(vb * (1 - rel) - ab, rel=1e-12)
    assert marg.l_ineq[:N] == pytest.approx(-(vb * (1 - rel) - ab), rel=1e-12)
    mg = w0 * rel + ab
    line, torque = slice(N, 2 * N), slice(2 * N, 3 * N)
    assert marg.l_ineq[line] == pytest.approx(bare.l_ineq[line] + mg, rel=1e-12)
    assert marg.u_ineq[line] == pytest.approx(bare.u_ineq[line] - mg, rel=1e-12)
    assert marg.l_ineq[torque] == pytest.approx(bare.l_ineq[torque] + mg * ts / w0, rel=1e-12)
    assert marg.u_ineq[torque] == pytest.approx(bare.u_ineq[torque] - mg * ts / w0, rel=1e-12)
    # the matrix does not depend on the margin
    assert (marg.A != bare.A).nnz == 0


@pytest.mark.parametrize("which", [0, 1, 2])
def test_each_of_gamma_slope_and_delta_must_have_n_values(which):
    m = prediction_model(C1, DT, ACT)
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)
    lim = list(_limits())
    lim[which] = lim[which][:-1]
    with pytest.raises(ValueError, match=f"^link gamma, slope and delta need {N} values each$"):
        qp.set_link_gamma(*lim)


def test_a_zero_gamma_is_refused():
    # Gamma = 0 would make the speed bound 0 and r_k = 0 divides the line's v / r_k.
    m = prediction_model(C1, DT, ACT)
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)
    gam, slope, delta = _limits()
    gam[3] = 0.0
    with pytest.raises(ValueError, match=r"^Gamma along the plan must be > 0$"):
        qp.set_link_gamma(gam, slope, delta)


@pytest.mark.parametrize("where", ["middle", "last"])
def test_a_gamma_value_missing_from_a_is_refused(where):
    # The update writes A.data at the Gamma rows' positions; a pattern entry missing
    # from A (an explicit zero dropped) must raise, not write another entry. "last":
    # the entry at A's last stored position (searchsorted then points past the end).
    m = prediction_model(C1, DT, ACT)
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)
    pos = qp._Ax_idx
    drop = int(pos[pos.size // 2]) if where == "middle" else int(pos.max())
    if where == "last":
        assert drop == qp.A.nnz - 1      # the case exists in this QP
    A = qp.A.tocoo()
    keep = np.arange(A.nnz) != drop      # CSC sorted: COO order is A.data's order
    qp.A = type(qp.A)((A.data[keep], (A.row[keep], A.col[keep])), shape=A.shape).tocsc()
    qp.A.sort_indices()
    with pytest.raises(RuntimeError, match=r"^the Gamma rows' pattern is not in A "
                                           r"\(explicit zeros lost\)$"):
        qp._gamma_positions()


def test_the_plan_moves_on_by_the_stride_with_its_last_angle_repeated():
    # MpcController._plan_angles with stride 3: the limits of the second call are
    # taken at [measured, plan[4], ..., plan[N], plan[N], plan[N]] (the first call's
    # plan of N + 1 angles moved on by 3, its last repeated), written out here.
    m = prediction_model(C1, DT, ideal_link(0.5))
    seen = []

    def hook(deltas):
        seen.append(np.array(deltas))
        g0 = m.gamma0
        return np.full(len(deltas), g0), np.zeros(len(deltas))

    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT, link_gamma=hook,
                        stride=3)
    mpc.step(np.zeros(5), preview=PULSE)
    plan = mpc.last.xi[:, 4].copy()
    assert plan.size == N + 1
    assert abs(plan[-1] - plan[-2]) > 1e-9 and abs(plan[-1] - plan[1]) > 1e-9
    mpc.step(np.array([0.0, 0.0, 0.0, 0.0, 1e-4]), preview=PULSE)
    want = np.concatenate([[1e-4], plan[4:], [plan[-1], plan[-1]]])
    assert np.array_equal(seen[1], want)


def test_observe_link_sets_the_load_s_u_to_gamma_times_the_measured_speed():
    # LinkDrive.observe_link: the next step's load torque is called with the observed
    # angle, speed and u = Gamma(angle) speed, Gamma from kinematics.gamma (the drive's
    # table: 1e-9 relative).
    lm = build_linear_model(C1)
    spec = DesignSpec(kind="lqr", weights=(1e-6, 1.0, 0.0316), regularisation=1e-6,
                      cutoff_hz=0.7)
    drive = DriveSpec(link_range=(math.radians(20), math.radians(160)), cutoff_hz=0.7,
                      actuator="ideal", command_speed_limit=None,
                      nominal_link=C1.nominal_link)
    calls = []

    def load(x, angle, speed, u):
        calls.append((angle, speed, u))
        return 0.0

    d = LinkDrive(drive, C1, design_for(spec, lm), lm, DT, load_torque=load)
    angle, speed = C1.nominal_link + 0.3, -1.7
    d.observe_link(angle, speed)
    assert (d.link_angle, d.link_speed) == (angle, speed)
    d.step(np.zeros(4), 0)
    a, s, u = calls[-1]
    assert (a, s) == (angle, speed)
    assert u == pytest.approx(kin.gamma(C1, C1.alpha_la_eq, angle) * speed, rel=1e-9)


def test_a_torque_line_without_the_torque_s_speed_slope_is_refused():
    # The torque rows need Tv (Ct - Tv Cv is the torque without the speed's part).
    import dataclasses

    m = dataclasses.replace(prediction_model(C1, DT, ACT), Tv=math.nan)
    with pytest.raises(ValueError, match="^the prediction model has no torque slope Tv$"):
        HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)


@pytest.mark.parametrize("settings, eps", [
    (dict(eps_abs=1e-4, eps_rel=3e-5, verbose=False), (1e-4, 3e-5)),
    # without eps: OSQP's defaults, eps_abs = eps_rel = 1e-3 (osqp 1.1.3;
    # tests/test_mutants_mpc.py reads them from a solver)
    (dict(verbose=False), (1e-3, 1e-3)),
])
def test_the_mpc_s_first_qp_keeps_its_speed_margin_from_the_settings(settings, eps):
    # MpcController's QP, before any solve: the speed bound w0 (1 - rel) - abs at
    # nominal Gamma (r = 1), abs, rel = SPEED_MARGIN_TOLS x (eps_abs, eps_rel).
    from savgs_rig.control.mpc import SPEED_MARGIN_TOLS

    m = prediction_model(C1, DT, ACT)
    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=settings)
    ab, rel = SPEED_MARGIN_TOLS * eps[0], SPEED_MARGIN_TOLS * eps[1]
    assert mpc.qp.speed_margin == pytest.approx((ab, rel), rel=1e-15)
    w0 = mpc.qp.model.actuator.max_speed
    assert mpc.qp.u_ineq[:N] == pytest.approx(np.full(N, w0 * (1 - rel) - ab), rel=1e-12)


def _gamma_mpc(factors, tol=None):
    """An MPC with torque rows whose link hook returns Gamma0 x factors[call] at every
    step (slope 0.01 m/rad^2, an assumption: any value; the hook's answer is what the
    QP must hold)."""
    m = prediction_model(C1, DT, ACT)
    calls = []

    def hook(deltas):
        gam = np.full(len(deltas), m.gamma0 * factors[len(calls)])
        calls.append((gam, np.full(len(deltas), 0.01), np.array(deltas)))
        return calls[-1][0], calls[-1][1]

    kw = {} if tol is None else dict(gamma_row_tol=tol)
    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT, link_gamma=hook, **kw)
    return m, mpc, calls


def _fresh(m, mpc, gam, slope, delta):
    """A QP built from scratch at these limits with the MPC's current margin."""
    return HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE, link_gamma=(gam, slope, delta),
                     speed_margin=mpc.qp.speed_margin)


def test_the_torque_rows_move_only_when_gamma_moved_by_more_than_the_tolerance():
    # MpcController.step with the default GAMMA_ROW_TOL = 1e-3 of Gamma0: Gamma at
    # nominal (0 moved: rows kept), 0.5e-3 off (speed bounds moved, the rows kept at
    # nominal), 2e-3 off (rows re-set). Against a QP built from scratch at those limits
    # (speed bounds always; the rows' matrix and bounds when re-set) and at nominal
    # (the rows while kept).
    m, mpc, calls = _gamma_mpc([1.0, 1.0005, 1.002])
    nominal = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)
    xi = np.zeros(5)
    rows = slice(N, 3 * N)
    mpc.step(xi, preview=PULSE)
    assert mpc.gamma_row_updates == 0
    assert np.array_equal(mpc.qp.link_gamma[0], np.full(N, m.gamma0))
    assert (mpc.qp.A != nominal.A).nnz == 0
    mpc.step(xi, preview=PULSE)
    assert mpc.gamma_row_updates == 0
    assert np.array_equal(mpc.qp.link_gamma[0], np.full(N, m.gamma0))
    fresh = _fresh(m, mpc, *calls[1])
    assert np.array_equal(mpc.qp.u_ineq[:N], fresh.u_ineq[:N])
    assert not np.array_equal(mpc.qp.u_ineq[:N], nominal.u_ineq[:N])
    assert (mpc.qp.A != nominal.A).nnz == 0
    mpc.step(xi, preview=PULSE)
    assert mpc.gamma_row_updates == 1
    fresh = _fresh(m, mpc, *calls[2])
    assert np.array_equal(mpc.qp.link_gamma[0], calls[2][0])
    assert (mpc.qp.A != fresh.A).nnz == 0
    assert np.array_equal(mpc.qp.u_ineq[rows], fresh.u_ineq[rows])
    assert np.array_equal(mpc.qp.l_ineq[rows], fresh.l_ineq[rows])


def test_a_zero_tolerance_re_sets_the_rows_whenever_gamma_moved():
    # gamma_row_tol 0: an unmoved Gamma keeps the rows, a move of 1e-12 re-sets them.
    m, mpc, calls = _gamma_mpc([1.0, 1.0 + 1e-12], tol=0.0)
    mpc.step(np.zeros(5), preview=PULSE)
    assert mpc.gamma_row_updates == 0
    mpc.step(np.zeros(5), preview=PULSE)
    assert mpc.gamma_row_updates == 1
    assert np.array_equal(mpc.qp.link_gamma[0], calls[1][0])


def test_every_call_that_uses_a_soft_bound_s_slack_is_counted():
    # MpcController.soft_active counts calls (tests/test_mpc_constraints.py makes one):
    # a rattle bound at 30 % of the free plan's peak of x1 binds on both of two calls
    # (its slack used each time), so the count is 2; a bound at 10 times the peak on
    # neither.
    from savgs_rig.control.horizon_qp import SoftBound

    m = prediction_model(C1, DT, ideal_link(1000.0))
    free = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT)
    free.step(np.zeros(5), preview=PULSE)
    peak = np.max(np.abs(free.last.xi[:-1, 0]))
    assert peak > 0
    for frac, count in ((0.3, 2), (10.0, 0)):
        bound = SoftBound("rattle", 1, -frac * peak, frac * peak, 1e6)
        mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT, soft=(bound,))
        for _ in range(2):
            mpc.step(np.zeros(5), preview=PULSE)
            assert mpc.last.ok and mpc.last.residuals_ok
            used = np.max(mpc.qp.slack(mpc.qp.last_z)) > 1e-9
            assert used == (count > 0)
        assert mpc.soft_active == count
