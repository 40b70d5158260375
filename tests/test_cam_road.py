"""The cam exciter makes the road the scenario asks for, or refuses it (exit 2).

Closed forms used as references: eq. 3.69 (z_r = (h_CAM + h_e) sin theta, SPEC
section 5) and the cam's geometry written out here independently of ``roads``
(a sphere of radius r on a disc of radius R whose centre is e from the axis:
z = e sin theta + sqrt(S^2 - e^2 cos^2 theta) - sqrt(S^2 - e^2), S = R + r).
"""

import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.model import roads
from savgs_rig.results import metrics
from savgs_rig.results.summary import to_dict
from savgs_rig.scenario import ScenarioError, load_scenario

S = 0.036 + 0.020  # cam radius + tyre sphere radius [m] (the rig's, SPEC section 6)
THETA_PK = 2 * 0.3708  # eq. 3.70's peak angle


def cam_closed_form(e, theta):
    return (e * math.sin(theta) + math.sqrt(S**2 - (e * math.cos(theta))**2)
            - math.sqrt(S**2 - e**2))


def test_default_cam_follows_eq_3_69_and_a_half_cam_does_not():
    # SPEC section 5: bump height 3.479 mm from eq. 3.69; the 5 mm cam's exact road
    # peaks 0.024 % above it (validation note); a 2.5 mm cam of the same radii sits
    # about 4 % below eq. 3.69 with h_e = 0.15 mm (the brief's figure).
    full = roads.CamBump(profile="cam_geometry")
    assert full.bump_height == pytest.approx(cam_closed_form(5e-3, THETA_PK), rel=1e-12)
    formula5 = roads.CamBump(profile="eq_3_69")
    assert formula5.bump_height == pytest.approx(3.479e-3, abs=1e-6)
    assert full.bump_height / formula5.bump_height - 1 == pytest.approx(2.4e-4, abs=2e-5)
    assert roads.CamBump() == full  # the default bump is the default cam's road
    half = roads.CamBump(h_cam=2.5e-3, profile="cam_geometry")
    formula = (2.5e-3 + 0.15e-3) * math.sin(THETA_PK)
    assert half.bump_height / formula - 1 == pytest.approx(-0.042, abs=0.005)
    # Velocity is the height's derivative (central differences, 1e-6 of the peak speed).
    t = np.linspace(3.03, 3.52, 4901)  # inside the bump window (6T..7T)
    num = np.gradient(half.height(t), t)
    assert np.max(np.abs(num - half.velocity(t))[1:-1]) < 1e-6 * np.max(np.abs(num))


@pytest.mark.parametrize("override, field", [
    ("road.h_cam_m=0.05", "road.h_cam_m"),     # 50 mm eccentricity on a 36 mm disc
    ("road.h_cam_m=0.5", "road.h_cam_m"),
    ("road.h_cam_m=10", "road.h_cam_m"),
    ("road.h_e_m=0.0002", "road.h_e_m"),       # eq. 3.69's term: the cam has none
    ("road.f_r_hz=3.0", "road.theta_amp_rad"),  # 0.3708 * 2 pi * 3 = 6.99 > 6.16 rad/s
])
def test_roads_the_cam_cannot_make_are_refused(override, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario("scenarios/thesis-bump-c1.yaml", ["model=multibody", override])


def test_refusal_is_exit_2_and_the_post_still_takes_eq_3_69(tmp_path, capsys):
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--out", str(tmp_path / "a"),
                 "--no-record", "--set", "model=multibody", "--set", "road.h_cam_m=0.05"]) == 2
    assert "road.h_cam_m" in capsys.readouterr().err
    # The post drives eq. 3.69 at any height and takes h_e_m.
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml",
                              ["road.exciter=post", "road.h_cam_m=0.05", "road.h_e_m=0.0002"])
    road = runner.road_for(scn)
    assert road.profile == "eq_3_69" and road.h_e == 0.0002
    rb = runner.road_block(scn, road)
    assert rb["applied_peak_m"] == pytest.approx(0.0502 * math.sin(THETA_PK), rel=1e-12)
    assert rb["profile"] == "eq_3_69" and "cam" not in rb


@pytest.fixture(scope="module")
def half_cam_runs():
    out = {}
    for name in ("thesis-bump-c1", "thesis-bump-c2"):
        for h in (5e-3, 2.5e-3):
            for model in ("multibody", "linear"):
                scn, _, _ = load_scenario(f"scenarios/{name}.yaml", [
                    f"model={model}", "controller.type=passive", f"road.h_cam_m={h}"])
                setup, tr, _ = runner.execute(scn)
                out[name, h, model] = (runner.road_block(scn, setup.road),
                                       to_dict(metrics.rms_block(tr)), tr)
    return out


@pytest.mark.parametrize("name", ["thesis-bump-c1", "thesis-bump-c2"])
def test_half_cam_reports_its_peak_scales_and_both_models_agree(half_cam_runs, name):
    runs = half_cam_runs
    rb, _, tr = runs[name, 2.5e-3, "multibody"]
    # The summary states what was asked and what was applied.
    assert rb["h_cam_m"] == 2.5e-3 and rb["profile"] == "cam_geometry"
    assert rb["applied_peak_m"] == pytest.approx(cam_closed_form(2.5e-3, THETA_PK), rel=1e-9)
    assert rb["cam"]["eccentricity_m"] == 2.5e-3 and "default 5 mm cam" in rb["cam"]["drawing"]
    assert tr.rig_diagnostics.cam.cam_eccentricity_m == 2.5e-3
    # The rig applied that road (1 ms samples around a smooth peak: within 1e-5).
    assert np.max(tr.z_r) == pytest.approx(rb["applied_peak_m"], rel=1e-5)
    # Linear system: the rms scales with the applied peak. The half cam's profile
    # is not exactly a scaled copy (its e^2 term halves twice), measured 0.07-0.13 %
    # off; 0.5 % allowed. The old rig gave a ratio of exactly 1 (cam ignored the road).
    peak_ratio = rb["applied_peak_m"] / runs[name, 5e-3, "multibody"][0]["applied_peak_m"]
    for model in ("multibody", "linear"):
        acc_ratio = (runs[name, 2.5e-3, model][1]["body_acc"]
                     / runs[name, 5e-3, model][1]["body_acc"])
        assert acc_ratio == pytest.approx(peak_ratio, rel=5e-3), model
    # Rig and linear model on the same scenario (both follow the cam's profile): within
    # 1.5 % on every rms (measured +0.39 / +0.40 % body acceleration, -0.45 / -0.57 %
    # suspension travel, +0.10 / +0.12 % tyre deflection, C1 / C2).
    for h in (5e-3, 2.5e-3):
        rig, lin = runs[name, h, "multibody"][1], runs[name, h, "linear"][1]
        for key in ("body_acc", "susp_defl", "tyre_defl"):
            assert rig[key] == pytest.approx(lin[key], rel=0.015), (h, key)
    # The linear model drives its tyre with the same road the rig's cam made.
    lin_tr, rig_tr = runs[name, 2.5e-3, "linear"][2], tr
    z_lin = np.interp(rig_tr.t, lin_tr.t, lin_tr.z_r)
    assert np.max(np.abs(z_lin - rig_tr.z_r)) < 1e-6 * rb["applied_peak_m"]


@pytest.mark.parametrize("start", [0.5, 2.25, 6.0])
def test_a_fractional_start_starts_the_cam_from_rest(start):
    # theta_cam = theta_amp (1 - cos(2 pi f_r (t - t0))) from t0 = start T: at t0 the
    # angle and its rate are zero whatever start is (eq. 3.70 timed from t0), so the
    # road has no step; the peak is at t0 + T/2 for the thesis's cam (theta at
    # 2 theta_amp = 0.7416 rad < pi/2, the cam's own peak angle) and equals bump_height.
    from savgs_rig.model.roads import CamBump

    road = CamBump(start_periods=start, profile="eq_3_69")
    t0 = start * road.period
    assert road.cam_angle(t0) == pytest.approx(0.0, abs=1e-15)
    assert road.cam_rate(t0) == pytest.approx(0.0, abs=1e-12)
    t = t0 + np.linspace(0.0, road.period, 2001)
    assert np.max(np.abs(np.diff(road.height(t)))) < 1e-5  # smooth: no 3.5 mm step
    assert road.peak_time == pytest.approx(t0 + road.period / 2, rel=1e-12)
    assert float(road.height(road.peak_time)) == pytest.approx(road.bump_height, rel=1e-12)
