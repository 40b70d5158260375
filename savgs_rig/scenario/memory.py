"""The memory estimate: bytes of the per-step arrays one run of a scenario needs.

The boundary refuses a run whose estimate passes
:data:`~savgs_rig.scenario.reading.MEMORY_CAP_BYTES` (``rules``). Takes a validated
:class:`~savgs_rig.scenario.models.Scenario` (or anything with its fields): it does
not import the models, which call it.
"""

from __future__ import annotations

import math
from typing import Any

from savgs_rig.scenario.reading import MULTIBODY_SAMPLE_DT_S

# Bytes of the per-step arrays of one run (memory_estimate_bytes). A float64 is 8 B;
# a Python float in a list 32 B (24 B object + 8 B slot).
_F8 = 8
# sim.linear.simulate_linear, per physics step (n + 1 samples):
#   t, z_r, w, S (6 columns), U, acc, dz_r, tyre_force, susp_defl = 14 float64, plus
#   2 for the temporaries while acc and tyre_force are formed, plus 6 for the peak
#   of sim.linear.end_stops' temporaries (arm angle, link angle, F and E
#   coordinates, strut length; measured: 8 s at 0.2 ms went from ratio 0.84 to 1.02).
_LINEAR_PER_STEP = (14 + 2 + 6) * _F8
# ... active, LinkDrive.fill: the index map (2 int64) and the 7 drive signals put
# on the step grid, and link_power = 10 float64 per step.
_LINEAR_ACTIVE_PER_STEP = 10 * _F8
# LinkDrive per control step: the row list (a 7-tuple, 96 B, of 5 float objects,
# 24 B each, and its 8 B slot: 224 B) and two array copies of it (arrays() in fill
# and in diagnostics, 7 float64 each).
_DRIVE_PER_CONTROL = 224 + 2 * 7 * _F8
# WhiteNoiseHighway.samples() and height(), per road sample (each call draws them
# again): the normal draws, their scaled copy, the cumulative sum and the heights
# at the samples = 4 float64.
_ROAD_PER_SAMPLE = 4 * _F8
# ... and per evaluation point of height(t)/velocity(t): t/dt, its floor, the
# int64 index, the clipped index, z_k[k], w[k] and the product = 7 float64.
_ROAD_PER_POINT = 7 * _F8
# multibody.simulate_multibody, per sample (every MULTIBODY_SAMPLE_DT_S):
#   sensordata (33 float64), and in _to_trace and the loop check t, z_s, z_u,
#   body_acc, tyre_force, susp_defl, loop residual (twice), patch, slide,
#   penetration, tyre_defl, strut_defl, z_r and dz_r formulas = 15 float64, plus
#   about 10 temporaries (the loop residual's 3-vector differences and norms).
_MB_SENSORS = 33
_MB_PER_SAMPLE = (_MB_SENSORS + 15 + 10) * _F8
# ... the cam exciter's road height and velocity from the cam angle: 2 float64.
_MB_CAM_PER_SAMPLE = 2 * _F8
# ... active: link_cmd, torque, link_angle, link_angle_cmd (and its hold's
# index arrays, 3), link_power, stroke (and 3 temporaries), strut_defl, and
# RigController.finish: the end-stop snap, the control index (and 2 temporaries),
# u_star, Gamma(angle), u, link_angle_cmd, lqr_state (4) = 26 float64.
_MB_ACTIVE_PER_SAMPLE = 26 * _F8
# RigController per control step: times (32 B), the state 4-tuple (72 B + 4 floats
# 96 B + slot 8 B), its array (4 float64), the time array (1 float64) and the drive.
_MB_PER_CONTROL = 32 + 176 + 5 * _F8 + _DRIVE_PER_CONTROL
# Per chunk (the gcd of the sample and control periods): tau, target, speed
# (3 float64) and their two lists (2 x 32 B).
_MB_PER_CHUNK = 3 * _F8 + 2 * 32
# Per pose (every 10th sample): the pose buffers (9 bodies x (3 + 4), 8 sites x 3)
# and their per-body copies in _poses (about as many again) = 174 float64.
_MB_PER_POSE = 2 * (9 * 7 + 8 * 3) * _F8


def memory_breakdown(scn: Any) -> dict[str, float]:
    """Estimated bytes of the per-step arrays one run of ``scn`` allocates, by item.

    Counted: the arrays whose length grows with the run (per physics step, sample,
    control step, road sample), each at 8 B per float64 and 32 B per Python float
    kept in a list; see the ``_*_PER_*`` constants above for which arrays. Not
    counted: fixed costs (the interpreter, numpy, MuJoCo's model and data, about
    100-150 MB) and the recording (written by a helper process). Computed in
    floats from the scenario's numbers alone, so it is cheap and never overflows.
    """
    dur, dt = scn.duration_s, scn.timestep_s
    active = scn.controller.type != "passive"
    controls = dur / scn.control_dt + 2 if active else 0.0
    out: dict[str, float] = {}
    if scn.model == "linear":
        points = dur / dt + 1
        out["linear per-step arrays"] = points * _LINEAR_PER_STEP
        if active:
            out["controller per-step arrays"] = points * _LINEAR_ACTIVE_PER_STEP
            out["controller per-control-step rows"] = controls * _DRIVE_PER_CONTROL
        road_points = points
    else:
        samples = dur / MULTIBODY_SAMPLE_DT_S + 1
        out["multibody per-sample arrays"] = samples * (
            _MB_PER_SAMPLE + (_MB_CAM_PER_SAMPLE if scn.road.exciter == "cam" else 0))
        n_sample = max(1, round(MULTIBODY_SAMPLE_DT_S / dt))
        n_ctrl = max(1, round(scn.control_dt / dt)) if active else n_sample
        chunks = dur / (math.gcd(n_sample, n_ctrl) * dt) + 1
        out["multibody per-chunk targets"] = chunks * _MB_PER_CHUNK
        out["multibody poses"] = (samples / 10 + 1) * _MB_PER_POSE
        if active:
            out["controller per-sample arrays"] = samples * _MB_ACTIVE_PER_SAMPLE
            out["controller per-control-step rows"] = controls * _MB_PER_CONTROL
        road_points = max(chunks, samples)
    if scn.road.type == "highway":
        hold = scn.road.sample_dt_s or dt
        out["road: highway samples"] = (dur / hold + 2) * _ROAD_PER_SAMPLE
        out["road: highway evaluation"] = road_points * _ROAD_PER_POINT
    return out


def memory_estimate_bytes(scn: Any) -> float:
    """Estimated peak bytes of the per-step arrays of one run (from
    :func:`memory_breakdown`; compared with :data:`MEMORY_CAP_BYTES`).

    Measured (tracemalloc peak of ``runner.execute`` + ``runner.summarise``, the
    fixed costs subtracted; tests/test_scenario_properties.py checks a linear run
    stays within 0.9..1.4, measured 1.08 for 8 s at 0.2 ms):
    estimate / measured = 1.12 (linear, filter-aware LQR, 20 s at 0.2 ms: 22.5 MB
    against 20.1 MB), 1.13 (linear passive, same), 1.17 (linear highway, active,
    30 s at 0.2 ms: 41.3 / 35.4 MB), 0.97-0.99 (multibody passive bump, 8 and 40 s:
    the measurement includes the rig's ~1 MB of fixed allocations), 0.89-1.18
    (multibody active highway post, 3 and 12 s). Process RSS adds the fixed
    costs on top.
    """
    items = memory_breakdown(scn)
    road = sum(v for k, v in items.items() if k.startswith("road:"))
    run = sum(v for k, v in items.items() if not k.startswith("road:"))
    # The road is drawn and evaluated before the trace's arrays exist and its
    # temporaries are freed by then: the peak is the larger of the two phases.
    est = float(max(run, road))
    return est if math.isfinite(est) else math.inf
