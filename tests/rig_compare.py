"""One comparison of two rig traces' poses and diagnostics, for the lockstep tests
(passive and active): every body pose equal bit for bit, and every rig diagnostic equal
except the timings and the build's own (wall time, real-time factor, build, compile,
statics, equilibrium and cam set-up), which measure the machine, not the run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

TIMING_WORDS = ("wall", "realtime", "build", "compile", "statics", "equilibrium_s", "cam")


def assert_same_poses_and_diagnostics(tr, ref) -> None:
    assert tr.bodies.keys() == ref.bodies.keys()
    for k, b in tr.bodies.items():
        np.testing.assert_array_equal(b.pos, ref.bodies[k].pos, err_msg=k)
        np.testing.assert_array_equal(b.quat, ref.bodies[k].quat, err_msg=k)
    for f in dataclasses.fields(tr.rig_diagnostics):
        if any(w in f.name for w in TIMING_WORDS):
            continue
        a, b = getattr(tr.rig_diagnostics, f.name), getattr(ref.rig_diagnostics, f.name)
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), f.name
