"""Link actuators: the thesis's DC motor with its speed LQR, and a reduced MG996R servo.

The models live in :mod:`savgs_rig.hardware.dc_motor` and
:mod:`savgs_rig.hardware.servo`, what they share (the step call, reference
tracking, limits, end stops) in :mod:`savgs_rig.hardware.actuator_common`. This
module names them in one place for the code that picks an actuator by kind
(``control.link_drive``, the rig builder, the scenario's defaults, the sweep) and
holds the step-time benchmark of both.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.hardware.actuator_common import KGF_CM, ActuatorLimits
from savgs_rig.hardware.dc_motor import (
    DATASHEET_DC_MOTOR,
    DATASHEET_SPEED_LOOP,
    DC_ENCODER_COUNTS,
    DC_MOTORS,
    SPEED_LOOPS,
    THESIS_DC_MOTOR,
    THESIS_SPEED_LOOP,
    DcMotorParameters,
    DcMotorServo,
    SpeedLoopGain,
    design_speed_loop,
    speed_loop,
    speed_loop_metrics,
)
from savgs_rig.hardware.servo import (
    MG996R_4V8,
    MG996R_6V,
    MG996R_POSITION_BANDWIDTH,
    ServoMG996R,
)
from savgs_rig.hardware.servo import SUPPLIES as SERVO_SUPPLIES

__all__ = [
    "DATASHEET_DC_MOTOR", "DATASHEET_SPEED_LOOP", "DC_ENCODER_COUNTS", "DC_MOTORS",
    "KGF_CM", "MG996R_4V8", "MG996R_6V", "MG996R_POSITION_BANDWIDTH", "SERVO_SUPPLIES",
    "SPEED_LOOPS", "THESIS_DC_MOTOR", "THESIS_SPEED_LOOP", "ActuatorLimits",
    "DcMotorParameters", "DcMotorServo", "ServoMG996R", "SpeedLoopGain", "benchmark_steps",
    "design_speed_loop", "speed_loop", "speed_loop_metrics",
]


def benchmark_steps(n: int = 10_000, repeat: int = 5, seed: int = 0) -> dict:
    """Wall time of one actuator step [us], 1 kHz, smooth random commands.

    The best of ``repeat`` runs of ``n`` steps each. Returns ``{"servo_ideal": ...,
    "dc_thesis": ..., "dc_datasheet": ..., "dc_datasheet_saturating": ...}``; the
    last drives the datasheet motor with reference jumps that saturate its 12 V
    supply every step (the sub-step path).
    """
    import time

    rng = np.random.default_rng(seed)
    dt = 1e-3
    t = np.arange(n) * dt
    ang = (math.pi / 2 + 0.3 * np.sin(2 * math.pi * 1.3 * t)).tolist()
    spd = (0.3 * 2 * math.pi * 1.3 * np.cos(2 * math.pi * 1.3 * t)).tolist()
    torque = (0.031 + 0.01 * rng.standard_normal(n)).tolist()
    square = (math.pi / 2 + 0.5 * np.sign(np.sin(2 * math.pi * 250 * t))).tolist()
    cases = {"servo_ideal": (ServoMG996R(), ang, spd),
             "dc_thesis": (DcMotorServo(THESIS_DC_MOTOR), ang, spd),
             "dc_datasheet": (DcMotorServo(DATASHEET_DC_MOTOR), ang, spd),
             "dc_datasheet_saturating": (DcMotorServo(DATASHEET_DC_MOTOR), square,
                                         [0.0] * n)}
    out = {}
    for key, (act, a, s) in cases.items():
        step = act.step
        best = math.inf
        for _ in range(repeat):
            act.reset()
            t0 = time.perf_counter()
            for k in range(n):
                step(a[k], s[k], torque[k], dt)
            best = min(best, (time.perf_counter() - t0) / n * 1e6)
        out[key] = best
    return out
