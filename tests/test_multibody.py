"""Passive runs of the MuJoCo rig against the linear quarter car and closed forms."""

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sg

from savgs_rig.model.roads import CamBump, SineRoad
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.sim.rig.layout import CONTACT_MASS
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC

CFGS = {"C1": C1, "C2": C2}
POST_BUMP = CamBump(profile="eq_3_69")  # the post drives eq. 3.69 itself
DURATION = 8.0  # the thesis's bump runs, t = 0..8 s (SPEC section 5)


def linear_reference(cfg, road, t, k_eq):
    """Passive quarter car of SPEC section 3 (A, B_w), lsim on w = road velocity.

    Returns body acceleration [m/s^2], x1 = z_s - z_u [m], x2 = z_u - z_r [m].
    """
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    c = kin.c_eq(cfg, a, d)
    ms, mu, kt, ct = cfg.m_s, cfg.m_u, cfg.k_t, cfg.c_t
    A = np.array([[0, 0, 1, -1], [0, 0, 0, 1], [-k_eq / ms, 0, -c / ms, c / ms],
                  [k_eq / mu, -kt / mu, c / mu, -(c + ct) / mu]])
    Bw = np.array([[0.0], [-1.0], [0.0], [ct / mu]])
    C = np.array([A[2], [1, 0, 0, 0], [0, 1, 0, 0]])
    _, y, _ = sg.lsim(sg.StateSpace(A, Bw, C, np.zeros((3, 1))), road.velocity(t), t)
    return y[:, 0], y[:, 1], y[:, 2]


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def post_runs():
    return {n: mbody.simulate_multibody(c, POST_BUMP, duration=DURATION, exciter="post")
            for n, c in CFGS.items()}


@pytest.fixture(scope="module")
def cam_run():
    return mbody.simulate_multibody(C1, CamBump(), duration=DURATION, exciter="cam")


@pytest.mark.parametrize("name", ["C1", "C2"])
@pytest.mark.parametrize("form", ["k_R2", "full"])
def test_passive_bump_post_agrees_with_linear_model(post_runs, name, form):
    # Issue 3 / SPEC section 6: the thesis's Simscape rig matched its linear model to
    # well under 1 %; rms body acceleration within 1 %, suspension and tyre
    # deflection within 3 %, with either form of k_eq (they differ by ~1 %).
    cfg, tr = CFGS[name], post_runs[name]
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    k = kin.k_eq_simple(cfg, a, d) if form == "k_R2" else kin.k_eq_full(cfg, a, d)
    acc, x1, x2 = linear_reference(cfg, POST_BUMP, tr.t, k)
    assert rms(tr.body_acc) == pytest.approx(rms(acc), rel=0.01)
    assert rms(tr.susp_defl) == pytest.approx(rms(x1), rel=0.03)
    assert rms(tr.tyre_defl) == pytest.approx(rms(x2), rel=0.03)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_bump_run_is_clean(post_runs, name):
    # Loop residual below 1 um (issue 3); no MuJoCo warning; the 3.5 mm bump neither
    # lifts the tyre nor reaches an end stop; the road is the post's position.
    tr = post_runs[name]
    dg = tr.rig_diagnostics
    assert dg.max_loop_residual_m < 1e-6
    assert all(v == 0 for v in dg.mujoco_warnings.values()), dg.mujoco_warnings
    # Lift-off is the contact force at zero (metrics' 1 mN rule); stops come per sample.
    assert np.min(tr.tyre_force) > 1.0
    assert not np.any(tr.strut_stop) and not np.any(tr.arm_stop)
    # The post is at eq. 3.69's height at every sample (set there, linear between).
    np.testing.assert_allclose(tr.z_r, POST_BUMP.height(tr.t), atol=1e-12)
    assert dg.steps == round(DURATION / mb.DEFAULT_TIMESTEP)
    # Deflections are zeroed at the equilibrium the run starts from.
    assert abs(tr.z_s[0]) < 1e-9 and abs(tr.z_u[0]) < 1e-9 and abs(tr.body_acc[0]) < 1e-4


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_equilibrium_is_the_table_angle(post_runs, name):
    # The free length was solved for the table's equilibrium angle with the link at
    # nominal (SPEC section 2: -0.5442 / -0.4732 deg); the settled rig sits there.
    cfg, dg = CFGS[name], post_runs[name].rig_diagnostics
    assert dg.equilibrium_lower_arm_angle_deg == pytest.approx(
        math.degrees(cfg.alpha_la_eq), abs=1e-3)
    # Link at its minimal state: eq. 3.7 read backwards with the rig's free length
    # and strut force (kinematics.equilibrium_arm_angle with the arms' share added to
    # the free length) predicts where it lands; within 0.01 deg.
    rig = mb.build_rig(cfg)
    l0 = rig.statics.free_length - rig.statics.extra_strut_force / cfg.k_sus
    expected = math.degrees(kin.equilibrium_arm_angle(cfg, 0.0, l0, bracket=(-0.3, 0.1)))
    assert dg.equilibrium_lower_arm_angle_minimal_link_deg == pytest.approx(expected,
                                                                                abs=0.01)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_static_tyre_deflection_is_load_over_kt(post_runs, name):
    # Closed form: the tyre spring carries (m_s + m_u) g (the contact body rides on
    # the exciter), deflection = load / k_t = 2.19 mm (SPEC section 5's y3_max); the
    # road carries that plus the contact body's own weight (the Trace's tyre_force is
    # the contact's normal force).
    cfg, tr = CFGS[name], post_runs[name]
    load = (cfg.m_s + cfg.m_u) * G_ACC
    spring = tr.rig_diagnostics.static_tyre_spring_force_n
    assert spring == pytest.approx(load, rel=1e-5)
    assert spring / cfg.k_t == pytest.approx(cfg.y3_max, abs=0.01e-3)
    assert tr.tyre_force[0] == pytest.approx(load + CONTACT_MASS * G_ACC, rel=1e-5)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_static_link_torque_is_eq_3_3(post_runs, name):
    # T_SL = F_Sus dl/d alpha_SL (eq. 3.3) with the static strut force, about
    # m_s g Gamma = 0.031 N m at nominal (SPEC section 4); 0.5 % covers the arms' share.
    cfg = CFGS[name]
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    expected = abs(kin.static_strut_force(cfg, a, d) * kin.dl_dd(cfg, a, d))
    assert abs(post_runs[name].rig_diagnostics.link_static_torque_nm) == pytest.approx(
        expected, rel=5e-3)


def test_cam_road_matches_eq_3_69(cam_run):
    # Issue 3: the cam's road under the tyre matches eq. 3.69: peak within 1 %, rms
    # difference under 2 % of the peak (NOTES: 36 mm cam + 20 mm sphere, 25 um).
    dg = cam_run.rig_diagnostics
    assert abs(dg.cam.cam_road_peak_error_rel) < 0.01
    assert dg.cam.cam_road_rms_diff_rel_peak < 0.02
    # The contact holds: the tyre's contact body follows the cam's surface to 1 um.
    assert dg.max_contact_penetration_change_m < 1e-6
    assert np.min(cam_run.tyre_force) > 1.0


def test_cam_servo_speed_and_torque(cam_run):
    # Eq. 3.70 peaks at 0.3708 * 2 pi f_r = 4.622 rad/s (SPEC section 6); the torque
    # (contact force times the 5 mm eccentricity, plus inertia) stays far inside an
    # MG996R's torque-speed line.
    dg = cam_run.rig_diagnostics
    assert dg.cam.cam_peak_speed_rad_s == pytest.approx(0.3708 * 2 * math.pi * 1.984, rel=1e-3)
    assert dg.cam.cam_peak_torque_nm < 0.1
    assert dg.cam.cam_servo_within_limits


def test_cam_run_agrees_with_linear_model(cam_run):
    # The linear model driven by the cam's own profile (CamBump's default, the road
    # the rig's cam makes) meets the post's bar.
    cfg = C1
    k = kin.k_eq_full(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    acc, x1, x2 = linear_reference(cfg, CamBump(), cam_run.t, k)
    assert rms(cam_run.body_acc) == pytest.approx(rms(acc), rel=0.01)
    assert rms(cam_run.susp_defl) == pytest.approx(rms(x1), rel=0.03)
    assert rms(cam_run.tyre_defl) == pytest.approx(rms(x2), rel=0.03)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_linearisation_gives_k_eq_and_c_eq(name):
    # Issue 3: mjd_transitionFD at equilibrium, reduced to the quarter car, gives k_eq
    # and c_eq within 2 %; the rig has the full eq. 3.29 (SPEC: a prototype found
    # 409.4 / 344.0 N/m), within 0.1 %, and c R^2 within 0.1 %; the tyre is k_t, c_t.
    cfg = CFGS[name]
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    lin = mbody.linearise(mb.build_rig(cfg))
    assert lin.k_eq == pytest.approx(kin.k_eq_simple(cfg, a, d), rel=0.02)
    assert lin.k_eq == pytest.approx(kin.k_eq_full(cfg, a, d), rel=1e-3)
    assert lin.c_eq == pytest.approx(kin.c_eq(cfg, a, d), rel=1e-3)
    assert lin.k_t == pytest.approx(cfg.k_t, rel=1e-3)
    assert lin.c_t == pytest.approx(cfg.c_t, rel=1e-3)
    # The reduced masses are Table 3.1's to 1 % (the arms couple them by ~1 g).
    assert lin.mass[0, 0] == pytest.approx(cfg.m_s, rel=0.01)
    assert lin.mass[1, 1] == pytest.approx(cfg.m_u, rel=0.01)


def test_held_link_controller_equals_locked_link():
    # The controller hook: a controller that keeps the link at nominal gives the
    # locked rig's run (to 1e-5 of the rms: the lock is a stiff soft constraint, the
    # held link a kinematic drive; both hold the link to ~1e-9 rad).
    class Hold:
        dt = 1e-3

        def update(self, t, meas):
            return C1.nominal_link

    road = CamBump()
    locked = mbody.simulate_multibody(C1, road, duration=4.0, record_poses=False)
    held = mbody.simulate_multibody(C1, road, duration=4.0, record_poses=False,
                                    controller=Hold())
    assert np.max(np.abs(held.body_acc - locked.body_acc)) < 1e-5 * rms(locked.body_acc)
    assert held.link_angle is not None and held.link_torque is not None


def test_slow_link_rotation_moves_body_by_gamma():
    # SPEC section 2: Gamma is the change of z_s - z_u per radian of link rotation at
    # constant strut force; a slow 0.05 rad turn on a flat road (quasi-static, the
    # loads constant) moves z_s - z_u by the integral of Gamma, within 1 %.
    dd = 0.05

    class Ramp:
        dt = 1e-3

        def update(self, t, meas):
            x = min(max((t + self.dt - 0.5) / 3.0, 0.0), 1.0)
            return C1.nominal_link + dd * x * x * (3 - 2 * x)

    flat = SineRoad(amplitude=0.0)
    tr = mbody.simulate_multibody(C1, flat, duration=6.0, controller=Ramp(),
                                  record_poses=False)
    g = kin.gamma_table(C1)
    expected = float(np.trapezoid(g(np.linspace(C1.nominal_link, C1.nominal_link + dd, 51)),
                                  dx=dd / 50))
    assert tr.susp_defl[-1] == pytest.approx(expected, rel=0.01)


def test_controller_nan_stops_the_run():
    class Bad:
        dt = 1e-3

        def update(self, t, meas):
            return float("nan") if t > 0.1 else C1.nominal_link

    with pytest.raises(mbody.ControllerError, match=r"t = 0\.10"):
        mbody.simulate_multibody(C1, CamBump(), duration=0.5, controller=Bad())


def test_divergence_raises_with_simulated_time():
    # A road that turns non-finite at 0.05 s: the run stops with the time in the message.
    class Broken:
        def height(self, t):
            t = np.asarray(t, float)
            return np.where(t > 0.05, np.nan, 0.0)

        def velocity(self, t):
            return np.zeros_like(np.asarray(t, float))

    with pytest.raises(mbody.SimulationDiverged, match=r"t = 0\.05"):
        mbody.simulate_multibody(C1, Broken(), duration=0.2)


def test_too_coarse_timestep_is_reported_not_returned():
    # At 2 ms the loop is no longer resolved (no MuJoCo warning, results wrong by
    # 200 % and more): the run must refuse rather than return them.
    with pytest.raises(mbody.SimulationDiverged, match="timestep"):
        mbody.simulate_multibody(C1, CamBump(), duration=1.0, timestep=2e-3, sample_dt=2e-3)


def test_cam_needs_a_cam_road():
    with pytest.raises(ValueError, match="exciter 'cam'"):
        mbody.simulate_multibody(C1, SineRoad(), duration=1.0, exciter="cam")


def test_trace_shapes_and_poses(post_runs):
    tr = post_runs["C1"]
    n = len(tr.t)
    assert n == round(DURATION / 1e-3) + 1 and tr.t[-1] == pytest.approx(DURATION)
    for k, v in tr.signals().items():
        assert v.shape == (n,), k
    assert set(tr.bodies) >= {"chassis", "lower_arm", "upper_arm", "knuckle", "link", "wheel",
                              "post", "strut_body", "strut_rod"}
    poses = tr.bodies["chassis"]
    assert poses.pos.shape == (round(DURATION / 0.01) + 1, 3)
    # The chassis pose moves with z_s (pose samples every 10 ms).
    np.testing.assert_allclose(poses.pos[:, 2] - poses.pos[0, 2], tr.z_s[::10], atol=1e-12)
    root = Path(__file__).resolve().parent.parent
    for b in tr.bodies.values():
        assert (root / b.mesh).exists(), b.mesh
    # The wheel pose's orientation is a unit quaternion.
    q = tr.bodies["wheel"].quat
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
