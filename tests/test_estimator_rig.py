"""The estimator on the MuJoCo rig (scenarios/thesis-bump-c1.yaml, shipped design): bounds
on its error against the rig's exact state, with the numbers measured when they
were set (notes/hardware-sensors.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.scenario import load_scenario

BUMP = Path(__file__).resolve().parents[1] / "scenarios" / "thesis-bump-c1.yaml"


def _run(*sets):
    scn, _, _ = load_scenario(BUMP, list(sets))
    setup, trace, _ = runner.execute(scn)
    return setup, trace


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def runs():
    return {name: _run(*sets) for name, sets in {
        "passive": ["controller.type=passive"],
        "measured": [],
        "ideal": ["controller.state=estimated"],
        "realistic": ["controller.state=estimated", "sensors=realistic"]}.items()}


def _errors(trace):
    rep = trace.diagnostics["estimator"]
    err = rep["state_estimate"] - rep["state_true"]
    return (np.sqrt(np.mean(err ** 2, axis=0)), np.sqrt(np.mean(rep["state_true"] ** 2, axis=0)),
            np.asarray(rep["predicted_std"][:4]))


def test_ideal_sensors_estimate_gives_the_measured_state_result(runs):
    """Ideal sensors, state estimated: the rig's body-acceleration rms within 1 % of
    the exact-state run's (measured 0.04704 against 0.04695 m/s^2: 0.2 %), and the
    speeds' errors below 10 % of their rms (measured 8.5 % and 8.0 %: the rig's own
    departure from the linear model, no sensor error). Before the static travel
    table the same run gave 0.05183 m/s^2 with speed errors of 0.136 m/s."""
    a_meas = _rms(runs["measured"][1].body_acc)
    a_est = _rms(runs["ideal"][1].body_acc)
    assert a_est == pytest.approx(a_meas, rel=0.01)
    err, sig, _ = _errors(runs["ideal"][1])
    assert np.all(err[2:] < 0.10 * sig[2:]), (err, sig)
    assert err[0] < 1e-9  # x1 is measured (travel minus the static travel table)


def test_realistic_sensors_error_bounded_against_signal_and_prediction(runs):
    """Realistic sensors (wheel accelerometer included), seed 0. Error rms over
    signal rms, measured: x1 13.4 %, x2 80 %, dz_s 16.7 %, dz_u 20.4 %; bounds 18 %,
    90 %, 25 %, 25 %. (Measured with the accelerometers' noise per sample from their
    filter's noise bandwidth, 0.052 m/s^2; with the Nyquist-band-limited 0.033 m/s^2
    before a review corrected it the tyre deflection's error was 53 %: it is the least
    observed state, seen only through the accelerations.) The errors of the speeds
    against the filter's predicted std (the bump tuning's, DARE): measured 1.15 and
    1.12, bound 1.5 either way. The link stays off its stops and the run keeps at
    least 15 % of the passive body acceleration rms (measured 17.6 %; ideal + measured
    20.8 %)."""
    _, tr = runs["realistic"]
    err, sig, pred = _errors(tr)
    frac = err / sig
    assert np.all(frac < [0.18, 0.90, 0.25, 0.25]), frac
    ratio = err[2:] / pred[2:]
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio
    setup = runs["realistic"][0]
    lo, hi = setup.drive_spec.link_range
    assert np.min(tr.link_angle) > lo + 0.1 and np.max(tr.link_angle) < hi - 0.1
    gain = 1 - _rms(tr.body_acc) / _rms(runs["passive"][1].body_acc)
    assert gain > 0.15, gain


@pytest.mark.parametrize("model", ["linear", "multibody"])
def test_both_loops_tell_the_filter_the_commanded_u(model, monkeypatch):
    # sim/linear.py and sim/rig/control.py pass the state feed LinkDrive.commanded_u (the
    # MPC's plan), not the drive's return value, the actuator's achieved u: on the rig
    # the physical servo's pass-through returns the pulse's speed, 0 on every step, and
    # the filter was told u = 0 (notes/hardware-sensors.md); on the linear model the
    # Python servo's mean over the step ahead, which the controller cannot know.
    from savgs_rig.control import state_feed
    from savgs_rig.control.link_drive import LinkDrive

    told, commanded, achieved = [], [], []
    applied, step = state_feed.EstimatedState.applied, LinkDrive.step

    def spy_applied(self, u):
        told.append(u)
        return applied(self, u)

    def spy_step(self, x, k):
        achieved.append(step(self, x, k))
        commanded.append(self.commanded_u)
        return achieved[-1]

    monkeypatch.setattr(state_feed.EstimatedState, "applied", spy_applied)
    monkeypatch.setattr(LinkDrive, "step", spy_step)
    path = Path(__file__).resolve().parents[1] / "scenarios" / "bump-c1-preview.yaml"
    scn, _, _ = load_scenario(path, [f"model={model}", "duration_s=3.2"])
    runner.execute(scn)
    n = min(len(told), len(commanded))
    assert n >= 700
    assert told[:n] == commanded[:n]
    assert max(abs(u) for u in told[:n]) > 1e-4          # the plan moves on the bump
    if model == "multibody":
        assert all(u == 0.0 for u in achieved)           # what the filter was told before
    else:
        assert told[:n] != achieved[:n]
